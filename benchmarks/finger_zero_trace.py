"""The reference fingers' zero traced with the simulator's truth (issue 24; a diagnostic, never used by the
estimator): per take, each finger's raw MCP f-e, PIP and DIP readings (`reference._raw_of_takes`, as
`static_reference` reads them) against the truth.

1. The resting test: per take that leaves the fingers alone (a closing static, the thumb's takes; and any other
   take either test takes), the MCP f-e and PIP spread (10th-90th percentile, the shipped test's figure), their
   change within 0.5 s and frame to frame (90th percentiles of |change|, the candidate speed test's), the
   truth's spread, and whether the shipped test (`reference._finger_rest_medians`) and the candidate
   (`speed_rests`, measured here and not adopted) take it.
2. The static's own offset: per take, median(raw) - median(truth) (the constant the zero must remove), less its
   mean over the zero's takes (static, extended, resting), mean over subjects x fingers +- the standard error
   over the subjects' means; for the personalised model as shipped (`--variants shipped`) and with its PIP/DIP
   fits' straight gauge (the static markers held at joint angles 0) dropped (`gauge0`) or weighted five times
   (`gauge5`). The personalised fit merges every static take, so the first and the closing static play the
   same part in it; only the zero reads the first alone.
3. The zero less the session's mean offset (what the benchmark's error per frame carries), RMS over subjects x
   fingers, the resting takes chosen by either test.

    .venv/bin/python benchmarks/finger_zero_trace.py [--subjects 0:140 2:190] [--levels nominal noisy]
                                                     [--variants shipped gauge0] [--per-subject]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import read_angle_csv  # noqa: E402
from accuracy_levels import simulated_sessions  # noqa: E402

SPEED_STEP_S, SPEED_RATIO, SPEED_FLOOR_DEG = 0.5, 3.0, 3.0   # the candidate speed test (`speed_rests`)
GAUGE = {"shipped": None, "gauge0": 0.0, "gauge5": 1.0}


def figures(v: np.ndarray, w: int) -> tuple[float, float, float]:
    """(spread, change within w frames, frame-to-frame change) of one reading (N,) deg, NaN frames kept in time."""
    ok = v[np.isfinite(v)]
    step, diff = np.abs(v[w:] - v[:-w]), np.abs(np.diff(v))
    return (float(np.percentile(ok, 90) - np.percentile(ok, 10)), float(np.nanpercentile(step, 90)),
            float(np.nanpercentile(diff, 90)))


def personalised(session, variant: str):
    """The session's PersonalisedModel, its PIP/DIP fits' static gauge weighted by `variant` (GAUGE)."""
    import handcal.calibration.cor.planar as planar
    from handcal.calibration.personalised.personalise import personalise

    w = GAUGE[variant]
    if w is None:
        return personalise(session)
    orig = planar.PlanarJointFit._fit_bundle

    def bundle(self, x, wt, g0, phi0, xs=None, static_weight=0.2, max_iter=60):
        return orig(self, x, wt, g0, phi0, None if w == 0.0 else xs, w or static_weight, max_iter)
    planar.PlanarJointFit._fit_bundle = bundle
    try:
        return personalise(session)
    finally:
        planar.PlanarJointFit._fit_bundle = orig


def mean_se(pairs) -> str:
    """'mean +- SE' of [(subject, deg)]: the SE over the subjects' means (a subject's fingers share its hand
    frame's drift, so they are not independent samples)."""
    by = defaultdict(list)
    for spec, v in pairs:
        by[spec].append(v)
    m = np.array([np.mean(v) for v in by.values()])
    return f"{np.mean([v for _, v in pairs]):+.2f} ± {np.std(m, ddof=1) / np.sqrt(m.size) if m.size > 1 else np.nan:.2f}"


def speed_rests(ref, zero: dict, r: dict, rate: float, mcp: str, pip: str) -> bool:
    """The candidate speed test (measured here, not adopted): the finger rests in a take if its MCP f-e and PIP
    medians lie near the static's (as `reference._finger_rest_medians`) and both change within SPEED_STEP_S at
    the take's rate by at most SPEED_RATIO times their own frame-to-frame change or SPEED_FLOOR_DEG (90th
    percentiles of |change|, as the thumb's `reference._changes_slowly`; a gap keeps its time)."""
    v = np.rad2deg(np.stack([r[mcp], r[pip]], 1))
    seen = np.isfinite(v).all(1)
    if seen.sum() < ref.EXTENDED_MIN_FRAMES:
        return False
    near = np.abs(np.median(v[seen], axis=0) - np.rad2deg([zero[mcp], zero[pip]]))
    if near[0] > ref.FINGER_REST_NEAR_DEG or near[1] > ref.FINGER_REST_PIP_NEAR_DEG:
        return False
    w = int(min(max(1, round(SPEED_STEP_S * rate)), v.shape[0] - 1))
    steps, diffs = np.abs(v[w:] - v[:-w]), np.abs(np.diff(v, axis=0))
    steps, diffs = steps[np.isfinite(steps).all(1)], diffs[np.isfinite(diffs).all(1)]
    if steps.shape[0] < 2 or diffs.shape[0] < 2:
        return False
    bound = np.maximum(SPEED_RATIO * np.percentile(diffs, 90, axis=0), SPEED_FLOOR_DEG)
    return bool((np.percentile(steps, 90, axis=0) <= bound).all())


def zero_by_test(ref, zero: dict, raws: dict, marks: dict, trials, static, finger: str) -> dict:
    """{'spread' | 'speed': {column: rad}} the finger's MCP f-e, PIP and DIP zero as `static_reference` forms it,
    its resting takes chosen by the shipped spread test (`reference._finger_rest_medians`) or the candidate
    speed test (`speed_rests`)."""
    from handcal.core.trial_kinds import EXTENDED_KINDS, FINGER_REST_KINDS
    from handcal.hand_model.angles import finger_columns

    mcp, pip, dip = finger_columns(finger)[1:4]
    rest = [t for t in trials if t.kind in FINGER_REST_KINDS and t.name != static.name]
    ext = [t for t in trials if t.kind in EXTENDED_KINDS]
    med = lambda v: [float(np.median(v[np.isfinite(v)]))] if np.isfinite(v).sum() >= ref.EXTENDED_MIN_FRAMES else []
    base = {col: [zero[col]] + [m for t in ext for m in med(raws[t.name][col])] for col in (pip, dip)}
    spread = ref._finger_rest_medians(zero, [raws[t.name] for t in rest])
    speed = {mcp: [], pip: [], dip: []}
    for t in rest:
        r = raws[t.name]
        if speed_rests(ref, zero, r, marks[t.name].rate_hz, mcp, pip):
            both = np.isfinite(r[mcp]) & np.isfinite(r[pip])
            speed[mcp].append(float(np.median(r[mcp][both])))
            for col in (pip, dip):
                speed[col] += med(r[col])
    return {test: {mcp: float(np.mean([zero[mcp]] + m[mcp])),
                   **{col: float(np.mean(base[col] + m[col])) for col in (pip, dip)}}
            for test, m in (("spread", spread), ("speed", speed))}


def main():
    import handcal.calibration.angles.reference as ref
    from handcal.calibration.angles.determinacy import digit_modes
    from handcal.core.trial_kinds import EXTENDED_KINDS, FINGER_REST_KINDS
    from handcal.devices.files.session_io import load_session, load_trial_markers
    from handcal.hand_model.angles import finger_columns
    from handcal.hand_model.digits import FINGERS

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", nargs="+", default=["0:140", "2:190"], metavar="SEED:HAND_MM")
    ap.add_argument("--levels", nargs="+", default=["nominal", "noisy"], choices=("nominal", "noisy"))
    ap.add_argument("--per-subject", action="store_true", help="print the statics' difference per subject")
    ap.add_argument("--variants", nargs="+", default=["shipped"], choices=tuple(GAUGE))
    args = ap.parse_args()
    t0, load0 = time.time(), os.getloadavg()[0]
    rest_rows = []
    offs = defaultdict(list)          # (variant, level, take kind, column kind) -> [deg]
    per_subject = []
    moving = defaultdict(list)        # (level, kind) -> [(MCP, PIP change within 0.5 s, taken by either test)]
    zero_err = defaultdict(list)      # (level, test, column kind) -> [deg] the zero less the session's mean offset
    with tempfile.TemporaryDirectory() as tmp:
        for lv, spec, path in simulated_sessions(args.levels, args.subjects, Path(tmp)):
            s = load_session(path)
            trials = [t for t in s.trials if t.markers and not t.validation]
            static = [t for t in trials if t.kind == "static"][0]
            modes = digit_modes(load_trial_markers(s, static), "skin")
            marks = {t.name: load_trial_markers(s, t) for t in trials}
            truth = {t.name: read_angle_csv(Path(str(path) + ".truth") / f"{t.name}.angles.csv")[1]
                     for t in trials}
            zero_takes = [t for t in trials if t.kind in EXTENDED_KINDS + FINGER_REST_KINDS]
            for variant in args.variants:
                pers = personalised(s, variant)
                raws = dict(zip(marks, ref._raw_of_takes(list(marks.values()), pers, modes)))
                zero = {k: float(np.nanmedian(v)) for k, v in raws[static.name].items()
                        if not k.startswith("_") and np.isfinite(v).any()}
                for f in FINGERS:
                    cols = finger_columns(f)[1:4]
                    o = {t.name: [float(np.nanmedian(np.rad2deg(raws[t.name][c])) - np.median(truth[t.name][c]))
                                  for c in cols] for t in zero_takes}
                    mean = np.mean(list(o.values()), axis=0)
                    for t in zero_takes:
                        kind = f"static {t.name} (the session's)" if t.name == static.name else \
                               f"static {t.name} (resting)" if t.kind == "static" else t.kind
                        for c, v in zip(("MCP", "PIP", "DIP"), np.array(o[t.name]) - mean):
                            offs[(variant, lv, kind, c)].append((spec, v))
                    others = [t.name for t in zero_takes if t.kind == "static" and t.name != static.name]
                    for c, v in zip(("MCP", "PIP", "DIP"), np.array(o[static.name]) - np.mean([o[n] for n in others], axis=0)):
                        offs[(variant, lv, "the session's static less the other static", c)].append((spec, v))
                        per_subject.append(f"| {variant} | {lv} | {spec} | {f} | {c} | {v:+.2f} |")
                    if variant != args.variants[0]:
                        continue
                    for test, z in zero_by_test(ref, zero, raws, marks, trials, static, f).items():
                        for c, col in zip(("MCP", "PIP", "DIP"), cols):
                            e = np.concatenate([np.rad2deg(raws[t.name][col]) - truth[t.name][col]
                                                for t in trials if t.kind != "static"])
                            zero_err[(lv, test, c)].append(np.rad2deg(z[col]) - float(np.nanmean(e)))
                    for t in trials:
                        if t.name == static.name:
                            continue
                        r, rate = raws[t.name], marks[t.name].rate_hz
                        w = int(round(SPEED_STEP_S * rate))
                        mcp, pip = np.rad2deg(r[cols[0]]), np.rad2deg(r[cols[1]])
                        if np.isfinite(mcp).sum() < ref.EXTENDED_MIN_FRAMES:
                            continue
                        fm, fp = figures(mcp, w), figures(pip, w)
                        old = bool(ref._finger_rest_medians(zero, [r])[cols[0]])
                        new = speed_rests(ref, zero, r, rate, cols[0], cols[1])
                        tm, tp = (figures(truth[t.name][c], w)[0] for c in cols[:2])
                        if t.kind not in FINGER_REST_KINDS:
                            moving[(lv, t.kind)].append((fm[1], fp[1], old or new))
                        if t.kind in FINGER_REST_KINDS or old or new:
                            rest_rows.append(
                                f"| {lv} | {spec} | {t.name} ({t.kind}) | {f} | {fm[0]:.1f} / {fm[1]:.1f} / {fm[2]:.1f}"
                                f" / {tm:.1f} | {fp[0]:.1f} / {fp[1]:.1f} / {fp[2]:.1f} / {tp:.1f} | "
                                f"{'yes' if old else '-'} | {'yes' if new else '-'} |")
    print(f"subjects {' '.join(args.subjects)}, no label swaps; {time.time() - t0:.0f} s, load average "
          f"{load0:.1f} -> {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores\n")
    print("1. Per take that leaves the fingers alone (and any other either test takes): MCP f-e and PIP spread "
          "(10th-90th percentile) / change within 0.5 s / frame-to-frame change (90th percentiles of |change|) / "
          "the truth's spread, deg; whether the shipped test (`_finger_rest_medians`: spread < 5 deg) and the candidate (`speed_rests`) take it\n")
    print("| level | subject | take | finger | MCP f-e | PIP | spread test | speed test |")
    print("|---|---|---|---|---|---|---|---|")
    print("\n".join(rest_rows))
    print("\nThe other takes (not resting takes in a session; MCP f-e / PIP change within 0.5 s, 10th percentile "
          "over subjects x fingers, deg; how many of them either test would take):\n")
    for (lv, kind), v in sorted(moving.items()):
        a = np.array([x[:2] for x in v])
        print(f"- {lv} {kind}: {np.percentile(a[:, 0], 10):.1f} / {np.percentile(a[:, 1], 10):.1f}, "
              f"taken {sum(x[2] for x in v)} of {len(v)}")
    print("\n2. Per take, median(raw) - median(truth) less its mean over the zero's takes, deg: mean over subjects x "
          "fingers +- its standard error over the subjects' means\n")
    print("| variant | level | take | MCP f-e | PIP | DIP |")
    print("|---|---|---|---|---|---|")
    keys = sorted({k[:3] for k in offs}, key=lambda k: (k[0], k[1], k[2]))
    for k in keys:
        cells = [mean_se(offs[k + (c,)]) for c in ("MCP", "PIP", "DIP")]
        print(f"| {k[0]} | {k[1]} | {k[2]} | " + " | ".join(cells) + " |")
    print("\n3. The zero less the session's mean offset (mean over the non-static, non-validation takes' frames of "
          "raw - truth, what the zero must remove), RMS over subjects x fingers (mean), deg: resting takes by the "
          "shipped spread test and by the candidate speed test\n")
    print("| level | test | MCP f-e | PIP | DIP |")
    print("|---|---|---|---|---|")
    for lv in args.levels:
        for test in ("spread", "speed"):
            cells = [f"{np.sqrt(np.mean(np.square(zero_err[(lv, test, c)]))):.2f} ({np.mean(zero_err[(lv, test, c)]):+.2f})"
                     for c in ("MCP", "PIP", "DIP")]
            print(f"| {lv} | {test} | " + " | ".join(cells) + " |")
    if args.per_subject:
        print("\n| variant | level | subject | finger | column | the session's static less the other, deg |")
        print("|---|---|---|---|---|---|")
        print("\n".join(per_subject))


if __name__ == "__main__":
    main()
