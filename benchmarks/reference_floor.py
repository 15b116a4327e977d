"""How well could *any* per-frame reference method do on the simulated subject? An oracle bound.

The oracle knows everything the simulator knows except the skin drift and the tracker noise: the true
joint centres, segment lengths, every marker's attachment, roll fraction and slide. For every frame it
fits the finger's four angles (MCP ab-ad, MCP f-e, PIP, DIP) to the PIP, DIP and TIP markers by least
squares through the simulator's own marker model, in the true hand frame. No estimator that works frame
by frame from these markers can expect to beat it; `benchmarks/accuracy.py` measures the real one.

Three zeros, as a real method would have to choose one:
  none     the oracle's model is exact, so it needs no zero (a real method cannot do this: its model
           is fitted, and the static trial is what ties its zero to the subject's);
  static   every angle relative to the static trial's median (the paper's choice);
  averaged PIP/DIP relative to the mean of the static, mcp_fe and abad medians (handcal's choice,
           `docs/reference-method.md`), the rest relative to the static trial.

    .venv/bin/python benchmarks/reference_floor.py [--seeds 0 1 2] [--drift-scale 1.0]

Prints per-column RMS (degrees) pooled over every non-static trial, and the finger RMS pooled over the
same columns as accuracy.py's "reference fingers RMS" (target 1.5 deg).
"""
from __future__ import annotations

import argparse

import numpy as np

from handcal.devices.simulator import kinematics as kin  # noqa: E402
from handcal.devices.simulator.movements import Movement  # noqa: E402
from handcal.devices.simulator.session import TRIAL_GAP_S, session_plan  # noqa: E402
from handcal.devices.simulator.subject import VirtualSubject  # noqa: E402
from handcal.devices.simulator.tracker_model import NOISE_MM, frame_times  # noqa: E402
from handcal.core.trial_kinds import ZERO_KINDS  # noqa: E402
from handcal.hand_model.angles import ANGLE_COLUMNS  # noqa: E402
from handcal.hand_model.digits import FINGERS  # noqa: E402
from handcal.hand_model.marker_labels import FINGER_CHAIN, SPEC_LABELS  # noqa: E402



def oracle_angles(subject, q_true, measured_hand, iterations: int = 6) -> np.ndarray:
    """q_true (N, 21) rad (start and thumb), measured_hand (N, 21, 3) mm -> q (N, 21) with the finger
    angles fitted to each finger's PIP, DIP and TIP markers (Gauss-Newton, numerical Jacobian)."""
    q = q_true.copy()
    N = q.shape[0]
    for fi, f in enumerate(FINGERS):
        idx = [SPEC_LABELS.index(lab) for lab in FINGER_CHAIN[f]]
        cols = [4 * fi + j for j in range(4)]
        y = measured_hand[:, idx].reshape(N, -1)
        for _ in range(iterations):
            m0 = kin.markers_hand(subject, q)[:, idx].reshape(N, -1)
            J = np.empty(m0.shape + (4,))
            for j, c in enumerate(cols):
                q2 = q.copy()
                q2[:, c] += 1e-6
                J[..., j] = (kin.markers_hand(subject, q2)[:, idx].reshape(N, -1) - m0) / 1e-6
            JtJ = np.einsum("nki,nkj->nij", J, J) + 1e-9 * np.eye(4)
            q[:, cols] += np.linalg.solve(JtJ, np.einsum("nki,nk->ni", J, y - m0)[..., None])[..., 0]
    return q


def seed_errors(seed: int, drift_scale: float, hand_mm: float = 190.0, level: str = "nominal",
                stage: str = "all") -> dict[str, list[np.ndarray]]:
    """{zero mode: [per-trial (frames, columns) errors in degrees]} for one nominal subject of `hand_mm`, its
    markers disturbed at `level` (`handcal.devices.simulator.skin_model`) up to `stage`: 'noise' (the tracker's
    noise alone), 'drift' (and every slow drift: the subject's and the level's), 'all' (and the level's
    systematic slide across the joints, which the oracle's marker model does not know)."""
    from handcal.devices.simulator.skin_model import SkinMotion

    subject = VirtualSubject(seed, hand_mm, 85.0 * hand_mm / 190.0, nominal=True)
    subject.drift.amp = subject.drift.amp * (0.0 if stage == "noise" else drift_scale)
    skin = SkinMotion(level, seed)
    if stage != "all":
        skin.slide_mm = np.zeros_like(skin.slide_mm)
    if stage == "noise":
        skin.drift = None
    t_session = 0.0
    est, truth, kinds = [], [], []
    for k, (_name, kind, validation, duration) in enumerate(session_plan()):
        t = frame_times(duration)
        q = Movement(kind, duration, seed * 1000 + k, subject).angles(t)
        hand = skin.apply(kin.markers_hand(subject, q, t_session + t), q, t_session + t, subject)
        hand = hand + np.random.default_rng([seed, k, 5]).normal(0.0, skin.noise_mm, hand.shape)
        t_session += duration + TRIAL_GAP_S
        est.append(kin.spec_angles(oracle_angles(subject, q, hand)))
        truth.append(kin.spec_angles(q))
        kinds.append((kind, validation))
    static = np.median(est[0], axis=0)
    pipdip = np.array([c.endswith(("pip_fe", "dip_fe")) for c in ANGLE_COLUMNS])
    zero_set = [np.median(e, axis=0) for e, (kind, val) in zip(est, kinds) if kind in ZERO_KINDS and not val]
    averaged = np.where(pipdip, np.mean(zero_set, axis=0), static)
    zeros = {"none": np.zeros_like(static), "static": static, "averaged": averaged}
    out = {m: [] for m in zeros}
    for e, tr, (kind, _) in zip(est, truth, kinds):
        if kind == "static":
            continue
        for m, z in zeros.items():
            out[m].append(e - z - tr)
    return out


def budget(subjects, level: str, drift_scale: float = 1.0) -> dict:
    """{stage: {column: RMS deg}} of the oracle (zero 'averaged') pooled over subjects [(seed, hand mm)],
    the stages cumulative: noise, drift, all."""
    out = {}
    for stage in ("noise", "drift", "all"):
        errs = [e for s, h in subjects for e in seed_errors(s, drift_scale, h, level, stage)["averaged"]]
        E = np.concatenate(errs)
        out[stage] = {c: float(np.sqrt(np.nanmean(E[:, i] ** 2))) for i, c in enumerate(ANGLE_COLUMNS)}
        fingers = [i for i, c in enumerate(ANGLE_COLUMNS) if c.split("_")[0] in FINGERS]
        out[stage]["fingers pooled"] = float(np.sqrt(np.nanmean(E[:, fingers] ** 2)))
    return out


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
        print(f"Oracle (the simulator's own marker model, true geometry, PIP/DIP zero averaged), subjects "
              f"{subjects}; RMS vs truth (deg) over every non-static take; stages cumulative")
        res = {lv: budget(subjects, lv, args.drift_scale) for lv in ("nominal", "noisy")}
        cols = [c for c in ANGLE_COLUMNS if c.split("_")[0] in FINGERS] + ["fingers pooled"]   # (fingers only)
        print("| column | " + " | ".join(f"{lv} {st}" for lv in res for st in res[lv]) + " |")
        print("|" + "---|" * (1 + sum(len(v) for v in res.values())))
        for c in cols:
            print(f"| {c} | " + " | ".join(f"{res[lv][st][c]:.2f}" for lv in res for st in res[lv]) + " |")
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
    for i in fingers:
        print(f"  {ANGLE_COLUMNS[i]:<20}" + "".join(f"{np.sqrt(np.mean(E[m][:, i] ** 2)):10.2f}" for m in modes))
    print(f"  {'fingers pooled':<20}" + "".join(f"{np.sqrt(np.mean(E[m][:, fingers] ** 2)):10.2f}" for m in modes)
          + "   (accuracy.py's target: 1.5)")


if __name__ == "__main__":
    main()
