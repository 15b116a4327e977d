"""How well could *any* per-frame reference method do on the simulated subject? An oracle bound.

The oracle knows everything the simulator knows except the skin drift and the tracker noise: the true
joint centres, segment lengths, every marker's attachment, roll fraction and slide. For every frame it
fits the finger's four angles (MCP ab-ad, MCP f-e, PIP, DIP) to the PIP, DIP and TIP markers by least
squares through the simulator's own marker model, in the true hand frame; and the thumb's five (CMC f-e,
CMC ab-ad, the metacarpal's opposition, MCP, IP) to the MCP1, IP1 and TIP1 markers (the chain handcal's
reference reads) the same way, about the true CMC centre and axes. No estimator that works frame
by frame from these markers can expect to beat it; `benchmarks/accuracy.py` measures the real one.

Three zeros, as a real method would have to choose one:
  none     the oracle's model is exact, so it needs no zero (a real method cannot do this: its model
           is fitted, and the static trial is what ties its zero to the subject's);
  static   every angle relative to the static trial's median (the paper's choice);
  averaged PIP/DIP relative to the mean of the static, mcp_fe and abad medians (handcal's choice,
           `docs/reference-method.md`); the thumb's MCP/IP and its metacarpal direction (the CMC pair's
           zero) averaged over the static and the extended takes in which they rest near the static pose,
           by the criteria of handcal's reference (`_thumb_zero`, written here, not imported); the rest
           relative to the static trial.

    .venv/bin/python benchmarks/reference_floor.py [--seeds 0 1 2] [--drift-scale 1.0]
    .venv/bin/python benchmarks/reference_floor.py --budget [SEED:HAND_MM ...]

--budget first checks the oracle: with no noise, drift or slide it must read every column within 0.01 deg
(it exits with an error otherwise), then prints the error budget's stages per column, both levels.

Prints per-column RMS (degrees) pooled over every non-static trial, and the finger RMS pooled over the
same columns as accuracy.py's "reference fingers RMS" (target 1.5 deg), and the thumb's.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from handcal.devices.simulator import kinematics as kin  # noqa: E402
from handcal.devices.simulator.movements import Movement  # noqa: E402
from handcal.devices.simulator.session import TRIAL_GAP_S, session_plan  # noqa: E402
from handcal.devices.simulator.subject import VirtualSubject  # noqa: E402
from handcal.devices.simulator.tracker_model import NOISE_MM, frame_times  # noqa: E402
from handcal.core.trial_kinds import EXTENDED_KINDS, ZERO_KINDS  # noqa: E402
from handcal.hand_model.angles import ANGLE_COLUMNS, THUMB_COLUMNS  # noqa: E402
from handcal.hand_model.digits import FINGERS  # noqa: E402
from handcal.hand_model.marker_labels import FINGER_CHAIN, SPEC_LABELS, THUMB_CHAIN  # noqa: E402


def _fit_chain(subject, q, measured_hand, labels, cols, iterations: int) -> None:
    """Gauss-Newton (numerical Jacobian) of q[:, cols] (in place) to the markers `labels` of measured_hand."""
    N = q.shape[0]
    idx = [SPEC_LABELS.index(lab) for lab in labels]
    y = measured_hand[:, idx].reshape(N, -1)
    for _ in range(iterations):
        m0 = kin.markers_hand(subject, q)[:, idx].reshape(N, -1)
        J = np.empty(m0.shape + (len(cols),))
        for j, c in enumerate(cols):
            q2 = q.copy()
            q2[:, c] += 1e-6
            J[..., j] = (kin.markers_hand(subject, q2)[:, idx].reshape(N, -1) - m0) / 1e-6
        JtJ = np.einsum("nki,nkj->nij", J, J) + 1e-9 * np.eye(len(cols))
        q[:, cols] += np.linalg.solve(JtJ, np.einsum("nki,nk->ni", J, y - m0)[..., None])[..., 0]


def oracle_angles(subject, q_true, measured_hand, iterations: int = 6) -> np.ndarray:
    """q_true (N, 21) rad (the start), measured_hand (N, 21, 3) mm -> q (N, 21) with each finger's four angles
    fitted to its PIP, DIP and TIP markers and the thumb's five (CMC f-e, ab-ad, opposition, MCP, IP) to
    MCP1, IP1 and TIP1 (each chain's markers move with its own angles only)."""
    q = np.array(q_true, dtype=float, copy=True)
    for fi, f in enumerate(FINGERS):
        _fit_chain(subject, q, measured_hand, FINGER_CHAIN[f], [4 * fi + j for j in range(4)], iterations)
    _fit_chain(subject, q, measured_hand, THUMB_CHAIN, [kin.THUMB0 + j for j in range(5)], iterations)
    return q


# the criteria of handcal's reference (calibration/angles/reference.py, `_thumb_rest_zero`) as they were when the
# oracle was written (d70f09e), deg; copied, so that the oracle does not move when the estimator does (the
# reference has told rest by speed since: the oracle's zero is the older, stricter one)
THUMB_REST_SPREAD_DEG = 12.0    # MCP and IP move less than this (10th-90th percentile) over the take
THUMB_REST_NEAR_DEG = 12.0      # ... and their medians lie within this of the static's
THUMB_REST_U_SPREAD_DEG = 2.0   # the metacarpal's direction strays less than this (90th percentile)
THUMB_REST_U_NEAR_DEG = 8.0     # ... from a median within this of the static's
EXTENDED_MIN_FRAMES = 30


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _thumb_zero(subject, est, q_est, kinds) -> dict[str, float]:
    """{thumb column: zero (deg)} as handcal's reference takes it, from the oracle's own readings: MCP and IP the
    mean of the static's median and of every extended take's (mcp_fe, abad, not validation) in which both rest
    near it; the CMC pair the angles (`docs/angles.md`: azimuth about e_fe and polar angle from it) of the mean
    metacarpal direction over the static and the extended takes in which the metacarpal rests near the static's.
    est: per take (frames, columns) deg (`kin.spec_angles`), q_est: per take (frames, 21) rad, kinds: per take
    (kind, validation); take 0 is the static."""
    i_m, i_i = ANGLE_COLUMNS.index("thumb_mcp_fe"), ANGLE_COLUMNS.index("thumb_ip_fe")
    meds = [np.median(est[0][:, [i_m, i_i]], axis=0)]
    dirs = []
    for e, q, (kind, val) in zip(est, q_est, kinds):
        u = _unit(np.diff(kin.joint_centres(subject, q)["thumb"][:, :2], axis=1)[:, 0])
        med = _unit(np.median(u, axis=0))
        if not dirs:
            dirs.append(med)
            continue
        if kind not in EXTENDED_KINDS or val or e.shape[0] < EXTENDED_MIN_FRAMES:
            continue
        v = e[:, [i_m, i_i]]
        spread = np.percentile(v, 90, axis=0) - np.percentile(v, 10, axis=0)
        if (spread <= THUMB_REST_SPREAD_DEG).all() and (np.abs(np.median(v, axis=0) - meds[0]) <= THUMB_REST_NEAR_DEG).all():
            meds.append(np.median(v, axis=0))
        stray = np.degrees(np.arccos(np.clip(u @ med, -1, 1)))
        if np.percentile(stray, 90) <= THUMB_REST_U_SPREAD_DEG and \
                np.degrees(np.arccos(np.clip(med @ dirs[0], -1, 1))) <= THUMB_REST_U_NEAR_DEG:
            dirs.append(med)
    u0z = _unit(np.mean(dirs, axis=0))
    t = subject.thumb
    e_fe, u0 = t["e_fe"], t["u0"]
    e_ab = _unit(np.cross(e_fe, u0))
    e3 = np.cross(e_fe, e_ab)
    a0 = np.arctan2(u0z @ e_ab, -(u0z @ e3))
    b0 = np.arccos(np.clip(u0z @ e_fe, -1, 1)) - np.arccos(np.clip(u0 @ e_fe, -1, 1))
    mcp, ip = np.mean(meds, axis=0)
    return {"thumb_cmc_fe": float(np.degrees(a0)), "thumb_cmc_abad": float(np.degrees(b0)),
            "thumb_mcp_fe": float(mcp), "thumb_ip_fe": float(ip)}


def seed_errors(seed: int, drift_scale: float, hand_mm: float = 190.0, level: str = "nominal",
                stage: str = "all", start_sd_rad: float = 0.0) -> dict[str, list[np.ndarray]]:
    """{zero mode: [per-trial (frames, columns) errors in degrees]} for one nominal subject of `hand_mm`, its
    markers disturbed at `level` (`handcal.devices.simulator.skin_model`) up to `stage`: 'exact' (nothing: the
    oracle's check, it must read the truth), 'noise' (the tracker's noise alone), 'drift' (and every slow drift:
    the subject's and the level's), 'all' (and the level's systematic slide across the joints, which the
    oracle's marker model does not know). The fit starts from the true angles, or (start_sd_rad > 0) from
    them disturbed by that much, to show that it converges rather than echoes its start."""
    from handcal.devices.simulator.skin_model import SkinMotion

    subject = VirtualSubject(seed, hand_mm, 85.0 * hand_mm / 190.0, nominal=True)
    subject.drift.amp = subject.drift.amp * (0.0 if stage in ("exact", "noise") else drift_scale)
    skin = SkinMotion(level, seed)
    if stage != "all":
        skin.slide_mm = np.zeros_like(skin.slide_mm)
    if stage in ("exact", "noise"):
        skin.drift = None
    noise_mm = 0.0 if stage == "exact" else skin.noise_mm
    t_session = 0.0
    est, q_est, truth, kinds = [], [], [], []
    for k, (_name, kind, validation, duration) in enumerate(session_plan()):
        t = frame_times(duration)
        q = Movement(kind, duration, seed * 1000 + k, subject).angles(t)
        hand = skin.apply(kin.markers_hand(subject, q, t_session + t), q, t_session + t, subject)
        hand = hand + np.random.default_rng([seed, k, 5]).normal(0.0, noise_mm, hand.shape)
        t_session += duration + TRIAL_GAP_S
        start = q + np.random.default_rng([seed, k, 6]).normal(0.0, start_sd_rad, q.shape)
        q_est.append(oracle_angles(subject, start, hand, iterations=6 if start_sd_rad == 0 else 10))
        est.append(kin.spec_angles(q_est[-1]))
        truth.append(kin.spec_angles(q))
        kinds.append((kind, validation))
    static = np.median(est[0], axis=0)
    pipdip = np.array([c.endswith(("pip_fe", "dip_fe")) for c in ANGLE_COLUMNS])
    zero_set = [np.median(e, axis=0) for e, (kind, val) in zip(est, kinds) if kind in ZERO_KINDS and not val]
    averaged = np.where(pipdip, np.mean(zero_set, axis=0), static)
    for c, z in _thumb_zero(subject, est, q_est, kinds).items():
        averaged[ANGLE_COLUMNS.index(c)] = z
    zeros = {"none": np.zeros_like(static), "static": static, "averaged": averaged}
    out = {m: [] for m in zeros}
    for e, tr, (kind, _) in zip(est, truth, kinds):
        if kind == "static":
            continue
        for m, z in zeros.items():
            out[m].append(e - z - tr)
    return out


def _pooled(E) -> dict:
    """{column: RMS deg} of errors E (frames, columns), plus the fingers' and the thumb's pooled."""
    out = {c: float(np.sqrt(np.nanmean(E[:, i] ** 2))) for i, c in enumerate(ANGLE_COLUMNS)}
    fingers = [i for i, c in enumerate(ANGLE_COLUMNS) if c.split("_")[0] in FINGERS]
    thumb = [ANGLE_COLUMNS.index(c) for c in THUMB_COLUMNS]
    out["fingers pooled"] = float(np.sqrt(np.nanmean(E[:, fingers] ** 2)))
    out["thumb pooled"] = float(np.sqrt(np.nanmean(E[:, thumb] ** 2)))
    return out


def budget(subjects, level: str, drift_scale: float = 1.0, stages=("noise", "drift", "all")) -> dict:
    """{stage: {column: RMS deg}} of the oracle (zero 'averaged') pooled over subjects [(seed, hand mm)],
    the stages cumulative: noise, drift, all."""
    return {stage: _pooled(np.concatenate([e for s, h in subjects
                                           for e in seed_errors(s, drift_scale, h, level, stage)["averaged"]]))
            for stage in stages}


CHECK_TOL_DEG = 0.01


def check_exact(subjects, start_sd_rad: float = 0.05) -> dict:
    """{zero mode: {'fingers', 'thumb': the worst such column's RMS deg}} of the oracle on markers without noise,
    drift or slide, its fit started start_sd_rad off the truth (per angle and frame); raises SystemExit if the
    fit itself (zero 'none') reads any column further than CHECK_TOL_DEG from the truth."""
    errs = [seed_errors(s, 1.0, h, "nominal", "exact", start_sd_rad) for s, h in subjects]
    worst = {}
    for m in ("none", "averaged"):
        P = _pooled(np.concatenate([e for r in errs for e in r[m]]))
        worst[m] = {"fingers": max(P[c] for c in ANGLE_COLUMNS if c.split("_")[0] in FINGERS),
                    "thumb": max(P[c] for c in THUMB_COLUMNS)}
    if not max(worst["none"].values()) <= CHECK_TOL_DEG:
        raise SystemExit(f"reference_floor: the oracle reads {max(worst['none'].values()):.4f} deg off the truth on "
                         f"exact markers (expected under {CHECK_TOL_DEG}): its fit or marker model is not the "
                         "simulator's")
    return worst


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--drift-scale", type=float, default=1.0, help="scale of the simulated skin drift")
    ap.add_argument("--budget", nargs="*", default=None, metavar="SEED:HAND_MM",
                    help="the error budget instead: the oracle at both levels, stage by stage (noise, drift, "
                         "slide), per column, for these subjects (default 0:140 2:190 4:230)")
    args = ap.parse_args()
    if args.budget is not None:
        subjects = [(int(x.split(":")[0]), float(x.split(":")[1])) for x in (args.budget or ["0:140", "2:190", "4:230"])]
        t0 = time.time()
        worst = check_exact(subjects[:1])
        print(f"Check (subject {subjects[0]}, no noise, drift or slide, the fit started 0.05 rad off): worst column, "
              f"fingers / thumb, {worst['none']['fingers']:.4f} / {worst['none']['thumb']:.4f} deg with no zero, "
              f"{worst['averaged']['fingers']:.4f} / {worst['averaged']['thumb']:.4f} deg with the zero as handcal's "
              f"({time.time() - t0:.0f} s)")
        print(f"Oracle (the simulator's own marker model, true geometry, PIP/DIP zero averaged, thumb zero over its "
              f"resting epochs), subjects {subjects}; RMS vs truth (deg) over every non-static take; stages cumulative")
        res = {lv: budget(subjects, lv, args.drift_scale) for lv in ("nominal", "noisy")}
        cols = [c for c in ANGLE_COLUMNS if c.split("_")[0] in FINGERS] + ["fingers pooled"] \
            + list(THUMB_COLUMNS) + ["thumb pooled"]
        print("| column | " + " | ".join(f"{lv} {st}" for lv in res for st in res[lv]) + " |")
        print("|" + "---|" * (1 + sum(len(v) for v in res.values())))
        for c in cols:
            print(f"| {c} | " + " | ".join(f"{res[lv][st][c]:.2f}" for lv in res for st in res[lv]) + " |")
        print(f"({time.time() - t0:.0f} s)")
        return
    pooled = {}
    for s in args.seeds:
        for m, errs in seed_errors(s, args.drift_scale).items():
            pooled.setdefault(m, []).extend(errs)
    fingers = [i for i, c in enumerate(ANGLE_COLUMNS) if c.split("_")[0] in FINGERS]
    print(f"Oracle reference method, nominal subjects, seeds {args.seeds}, drift x{args.drift_scale:g}, "
          f"noise {NOISE_MM} mm; RMS vs truth (deg) over every non-static trial")
    modes = list(pooled)
    print(f"  {'angle':<20}" + "".join(f"{m:>10}" for m in modes))
    E = {m: np.concatenate(v) for m, v in pooled.items()}
    thumb = [ANGLE_COLUMNS.index(c) for c in THUMB_COLUMNS]
    for i in fingers + thumb:
        print(f"  {ANGLE_COLUMNS[i]:<20}" + "".join(f"{np.sqrt(np.mean(E[m][:, i] ** 2)):10.2f}" for m in modes))
    print(f"  {'fingers pooled':<20}" + "".join(f"{np.sqrt(np.mean(E[m][:, fingers] ** 2)):10.2f}" for m in modes)
          + "   (accuracy.py's target: 1.5)")
    print(f"  {'thumb pooled':<20}" + "".join(f"{np.sqrt(np.mean(E[m][:, thumb] ** 2)):10.2f}" for m in modes))


if __name__ == "__main__":
    main()
