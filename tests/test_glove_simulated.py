"""End to end on the virtual glove: lag, fit against the TRUE angles, validation RMS per sensor.

The product's targets (glove vs truth on the validation trials): fingers <= 2.5 deg, thumb <= 3 deg.
Run with -s to see the per-sensor table.
"""
import json

import numpy as np
import pytest

from test_glove_synthetic import make_table

sim = pytest.importorskip("handcal.devices.simulator.session")


def _session(seed, scale):
    from handcal.devices.simulator.glove_model import GloveModel
    from handcal.devices.simulator.subject import VirtualSubject
    from handcal.hand_model.angles import ANGLE_COLUMNS

    subject, glove = VirtualSubject(seed), GloveModel(seed, seed)
    cal, val = [], []
    for k, (name, kind, validation, dur) in enumerate(sim.session_plan(scale)):
        tr = sim.simulate_trial(subject, glove, kind, dur, seed * 1000 + k,
                                np.random.default_rng([seed, k, 3301]), 0.02, 0.0, name)
        (val if validation else cal).append(
            (name, tr.glove, make_table(tr.markers.time_s, ANGLE_COLUMNS, tr.true_angles_deg)))
    return glove, cal, val


@pytest.mark.parametrize("seed", [0, 3])
def test_calibrated_glove_against_truth_meets_targets(seed, tmp_path):
    from handcal.calibration.output.calibration_file import build_calibration, load_calibration, save_calibration
    from handcal.calibration.glove.fit import fit_glove
    from handcal.calibration.glove.lag import estimate_lag
    from handcal.calibration.checks.validation import glove_validation, table4
    from handcal.devices.glove_5dt import MODEL_14, SENSOR_TARGET, SENSORS_5DT14
    from handcal.core.records import GloveInfo, Subject

    glove_model, cal, val = _session(seed, 0.5)
    lag, est = estimate_lag(cal)
    assert abs(lag - glove_model.lag_s) < 0.005
    gc = fit_glove(cal, lag)
    assert set(gc.sensors) == set(SENSORS_5DT14), gc.skipped
    data = build_calibration(
        subject=Subject("SIM", "right", 190.0, 85.0), glove=GloveInfo(MODEL_14, None, SENSORS_5DT14),
        glove_calibration=gc, hand_model={"format": "handcal-hand-model", "version": 1},
        hand_model_provenance={}, calibrated_against={"fingers": "truth", "thumb": "truth"},
        calibration_trials=[c[0] for c in cal], validation_trials=[v[0] for v in val], lag=est)
    loaded = load_calibration(save_calibration(tmp_path / "calibration.json", data))
    stats = glove_validation(loaded, val)
    print(f"\nseed {seed}: lag {lag * 1000:.1f} ms (true {glove_model.lag_s * 1000:.1f})")
    for s in SENSORS_5DT14:
        c, st = gc.sensors[s], stats[s]
        print(f"  {s:13s} {c.model_type:9s} cv {c.cv_rms_deg:5.2f}  val mean {st.mean_deg:+5.2f} "
              f"sd {st.sd_deg:4.2f} rms {st.rms_deg:4.2f} n {st.n}")
    print(table4({SENSOR_TARGET[s]: st for s, st in stats.items()}, "reference").render())
    for s, st in stats.items():
        assert st.n > 1000
        assert st.rms_deg <= (3.0 if s.startswith("thumb") else 2.5), (s, st)
    json.dumps(data, allow_nan=False)
