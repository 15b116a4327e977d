"""The same glove put on the same virtual subject again: `redon_glove(glove, donning)`.

A donning moves every sensor relative to the first one (`GloveModel`'s donning): its offset (counts), its gain
(the fibre's bend per joint degree: how the glove sits over the joint) and its bend onset (the pre-bend, degrees),
drawn over the range re-donning moves them:
    offset  + N(0, OFFSET_SD) counts          gain  x exp(N(0, GAIN_LOG_SD))          pre-bend + N(0, ONSET_SD) deg
Occasionally (probability BEYOND_P, or `beyond=True`) the glove sits so differently that one to three sensors
have slid off their joint: the curve's shape changes (bend onset theta0 and width), the gain moves by 30-70 %
and the pre-bend by 8-14 degrees: beyond what a markerless method can fix. `changes` says what was drawn.
"""
from __future__ import annotations

import copy

import numpy as np

from handcal.devices.glove_5dt import SENSORS_5DT14

OFFSET_SD = 120.0
GAIN_LOG_SD = 0.06
ONSET_SD = 2.0
BEYOND_P = 0.1


def redon_glove(glove, donning: int, *, beyond: bool | None = None):
    """A copy of `glove` (a GloveModel, its first donning) put on again: the `donning`-th time (>= 2).

    -> GloveModel with `.donning` and `.changes` {"offset_counts", "gain_ratio", "prebend_deg" (14,) lists,
    "slipped": {sensor: what}}. Same glove: lag, quantisation, noise, hysteresis and cross-talk unchanged."""
    donning = int(donning)
    if donning < 2:
        raise ValueError(f"donning {donning} (expected 2 or more: the first donning is the GloveModel itself)")
    rng = np.random.default_rng([int(glove.seed), donning, 2210])
    g = copy.copy(glove)
    n = len(SENSORS_5DT14)
    d_off = rng.normal(0.0, OFFSET_SD, n)
    ratio = np.exp(np.clip(rng.normal(0.0, GAIN_LOG_SD, n), -2.5 * GAIN_LOG_SD, 2.5 * GAIN_LOG_SD))
    d_pre = np.clip(rng.normal(0.0, ONSET_SD, n), -2.5 * ONSET_SD, 2.5 * ONSET_SD)
    is_beyond = bool(rng.random() < BEYOND_P) if beyond is None else bool(beyond)
    theta0, width = glove.theta0.copy(), glove.width.copy()
    slipped = {}
    if is_beyond:
        k = int(rng.integers(1, 4))
        for s in rng.choice(n, size=k, replace=False):
            up = rng.random() < 0.5
            ratio[s] = rng.uniform(1.3, 1.7) if up else rng.uniform(0.45, 0.7)
            d_pre[s] = rng.choice([-1.0, 1.0]) * rng.uniform(8.0, 14.0)
            width[s] *= rng.uniform(1.6, 2.2)
            theta0[s] += rng.uniform(6.0, 12.0)
            slipped[SENSORS_5DT14[s]] = (f"slid off its joint: gain x{ratio[s]:.2f}, pre-bend {d_pre[s]:+.1f} deg, "
                                         f"bend onset +{theta0[s] - glove.theta0[s]:.1f} deg, width x"
                                         f"{width[s] / glove.width[s]:.2f}")
    g.offset = np.clip(glove.offset + d_off, 100.0, 1500.0)
    g.gain = glove.gain * ratio
    g.prebend = glove.prebend + d_pre
    g.theta0, g.width = theta0, width
    g.donning = donning
    g.changes = {"donning": donning, "offset_counts": (g.offset - glove.offset).tolist(),
                 "gain_ratio": ratio.tolist(), "prebend_deg": d_pre.tolist(), "beyond": is_beyond,
                 "slipped": slipped}
    return g


def simulate_donning(folder, seed: int, donning: int, *, glove_only: bool = True, beyond: bool | None = None,
                     subject=None, calibration: str | None = None, occlusion: float = 0.02,
                     duration_scale: float = 1.0, held_poses: bool = True):
    """The subject's `donning`-th donning of the glove as a session folder, truth beside it (`simulate_session`).

    glove_only: a re-donning session (`session.REDON_PLAN` glove only, plus two validation takes whose truth the
    benchmark reads); else a full calibration session of that donning (with the held poses when held_poses).
    The subject and the glove are those of `seed` (its first donning: `simulate_session(folder, seed)`)."""
    from handcal.devices.simulator.glove_model import GloveModel
    from handcal.devices.simulator.session import REDON_PLAN, REDON_VALIDATION, simulate_session

    glove = redon_glove(GloveModel(seed, seed), donning, beyond=beyond)
    plan = (REDON_PLAN + REDON_VALIDATION) if glove_only else None
    return simulate_session(folder, seed=seed, subject=subject, occlusion=occlusion, duration_scale=duration_scale,
                            glove=glove, glove_only=glove_only, plan=plan, held_poses=held_poses,
                            calibration=calibration)
