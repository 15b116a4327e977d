"""Eq. 10 beyond its fitted range when its singularity sits at the range's edge (issue 24, the noisy level's
relative ab-ad columns: middle-ring 23 deg RMS on the 140 mm subject, index-middle 28 deg on the 230 mm one).

A spread sensor sits near the bottom of its response at rest; flexing the neighbouring MCPs pulls its
counts a little lower (the simulator's cross-talk), while the marker angles read a few degrees of skin
error that grows with the flexion. Eq. 10 fitted to that puts its singularity next to the smallest count
seen (the robust fit's bound, 1e-4 of the range), and a validation take that flexed a few counts further
was extrapolated with the tangent there: tens of degrees per count (65-138 deg read for a true 0)."""
from __future__ import annotations

import numpy as np

from handcal.calibration.glove.models import END_CHORD, LogLinear
from handcal.devices.glove_5dt import SENSORS_5DT14
from handcal.devices.simulator.glove_model import GloveModel
from handcal.hand_model.angles import ANGLE_COLUMNS


def test_eq10_beyond_a_singularity_at_the_range_edge_goes_on_with_the_end_chord():
    """Known answer: k4 at 1e-4 of the range below the smallest count; past it the angle goes on with the
    mean slope of the outer END_CHORD of the range (the tangent there is 1e4 times steeper)."""
    m = LogLinear()
    lo, hi = 700.0, 1200.0
    m.raw_range_ = (lo, hi)
    m.k_, m.sign_, m.fallback_ = (-10.0, 0.02, -0.7, lo - 1e-4 * (hi - lo)), 1, None
    f = lambda r: m._eval(np.asarray(r, dtype=float), m.k_, 1)[0]
    inner = lo + END_CHORD * (hi - lo)
    chord = (f([lo])[0] - f([inner])[0]) / (lo - inner)
    probe = np.array([699.0, 690.0, 680.0])
    ang, flag = m.predict(probe)
    np.testing.assert_allclose(ang, f([lo])[0] + chord * (probe - lo), rtol=0, atol=1e-9)
    assert flag.all()
    assert abs(chord) < 0.2 and abs(m.k_[1] + m.k_[2] / (lo - m.k_[3])) > 10.0     # chord vs tangent, deg/count
    hi_probe = m.predict(np.array([1210.0]))[0][0]          # the far end: chord ~ tangent there
    assert abs(hi_probe - (f([hi])[0] + 10.0 * (m.k_[1] + m.k_[2] / (hi - m.k_[3])))) < 0.01


def test_spread_sensor_flexed_past_its_calibration_stays_near_its_end_value():
    """Simulated middle-ring sensor, eight gloves: fitted on an abad take (0-12 deg) and an MCP flexion take
    (0-80 deg, true ab-ad 0, marker angle +4 deg at full flexion), then read on a take flexing to 95 deg.
    Measured (five of the gloves read past their range): the angle moved from its value at the range's end
    by up to 13.0 deg (seed 1, 1.1 counts past), 10.5 (seed 7, 4.3 counts) and 4.6 (seed 6, 10.3 counts)
    with the tangent; at most 0.65 with the chord."""
    col = {c: i for i, c in enumerate(ANGLE_COLUMNS)}
    s = SENSORS_5DT14.index("middle_ring")
    t = np.linspace(0.0, 20.0, 1500)
    wave = lambda amp: amp / 2 - amp / 2 * np.cos(2 * np.pi * t / 4)
    growth, past = [], []
    for seed in range(8):
        glove = GloveModel(seed, seed)
        rng = np.random.default_rng(seed)
        abad = np.zeros((t.size, len(ANGLE_COLUMNS)))
        abad[:, col["middle_ring_abad"]] = wave(12.0)
        flex = np.zeros((t.size, len(ANGLE_COLUMNS)))
        further = np.zeros((t.size, len(ANGLE_COLUMNS)))
        for f in ("middle", "ring"):
            flex[:, col[f"{f}_mcp_fe"]] = wave(80.0)
            further[:, col[f"{f}_mcp_fe"]] = wave(95.0)
        r1, r2 = glove.raw(abad, rng)[0][:, s], glove.raw(flex, rng)[0][:, s]
        y1 = abad[:, col["middle_ring_abad"]] + rng.normal(0.0, 0.5, t.size)
        y2 = 4.0 * wave(80.0) / 80.0 + rng.normal(0.0, 0.5, t.size)        # true 0 + the skin's error
        m = LogLinear().fit(np.r_[r1, r2], np.r_[y1, y2])
        r3 = glove.counts_of_bend(glove.bend(further))[:, s]
        beyond = r3 < m.raw_range_[0]
        if not beyond.any():
            continue
        at_end = m.predict(np.array([m.raw_range_[0]]))[0][0]
        ang, flag = m.predict(r3[beyond])
        assert flag.all()
        growth.append(float(np.max(np.abs(ang - at_end))))
        past.append(float(m.raw_range_[0] - r3.min()))
    assert len(growth) >= 4 and max(past) > 4.0, (growth, past)
    assert max(growth) < 1.0, growth
