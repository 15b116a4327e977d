"""The glove's zero from its own counts in the static pose, against the zero its target angles give it.

Every angle is 0 in the static pose by definition; the glove is calibrated sensor by sensor on the reference
angles, whose zero is averaged over the static, extended and rest moments under the markers' skin drift, and the
curves inherit that zero's error (`docs/error-budget.md`, "What the glove inherits"). `ProcessOptions(glove_zero=
"static")` (the default since 2026-12-24 night) moves every sensor's curve but the finger spread sensors' to read
0 at the counts the glove gave in the session's static takes (`fit.pinned_to_zero`). This processes each simulated
session (`accuracy_levels.py`'s, no label swaps) once per variant on the same files, applies each calibration to
the validation takes' glove files (as `handcal apply` does) and prints the glove's RMS against the simulator's
truth per column, pooled, per subject, the columns worse than the first variant by more than 0.1 deg, and the CPU
time of `process_session`. Variants: `target` (`glove_zero="target"`, as before: the level from the target),
`static` (pinned at the static takes, `static` and the closing `static_end`, weighted by how far the drift model
moved them: the default), and benchmark only: `unweighted` (the takes' plain mean), `all` (the finger spread
sensors pinned too, `fit.ZERO_KEEPS_TARGET`), `first` (pinned at the first static take alone), `last` (at
`static_end` alone), `weighted` (`glove_zero="weighted"`: each curve moved by a share of the pin's shift,
weighed by the session's own uncertainties of the static takes' reading and of the reference zero, `fit.pin_weight`),
`weighted_nofloor` (as `weighted`, the pin's error its static takes' disagreement alone, without the floor for the
glove's noise), `weighted_old` (`weighted` before 2026-12-25: each finger column's zero SE from its own epochs
alone, not pooled over the four fingers) and `weighted_se` (as `weighted`, each static take's mean's standard
error by batch means in place of its sd in sP; tried, not adopted: `docs/benchmarks.md`, "The glove zero weight's
uncertainties checked"), `weighted_mcp_whole` (the finger MCP f-e sensors pinned whole, the rest as `weighted`) and
`weighted_wstar` (a bound: the finger MCP f-e and PIP sensors moved by the share the truth called for on the held-out
four, `W_STAR`; `docs/benchmarks.md`, "What the glove zero's pin shares, traced").

    .venv/bin/python benchmarks/glove_zero.py [--subjects 0:140 1:170 2:190 3:210 4:230] \\
        [--levels nominal noisy] [--variants target static unweighted all first last settled weighted weighted_nofloor weighted_old
         weighted_se weighted_mcp_whole weighted_wstar] [--jobs 2]
"""
from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import (map_levels, pooled_rms, print_glove_table, print_per_subject, print_run_footer,  # noqa: E402
                     print_run_header, squared_errors, glove_parser)
from accuracy_levels import DEFAULT_SUBJECTS, simulate  # noqa: E402
from glove_oracle import glove_errors, truth_tables  # noqa: E402

VARIANTS = ("target", "static", "unweighted", "all", "first", "last", "settled", "weighted", "weighted_nofloor",
            "weighted_old", "weighted_se", "weighted_mcp_whole", "weighted_wstar")
# `weighted_wstar`, a bound read from the truth: the share w* = E[e_T c] / E[c^2] per finger column kind and level
# that `zero_pin_trace.py` measured on the held-out four (5:150 6:200 7:170 8:220) themselves (in-sample)
W_STAR = {"nominal": {"_mcp_fe": 1.55, "_pip_fe": 0.66}, "noisy": {"_mcp_fe": 1.15, "_pip_fe": 0.69}}
W_STAR_CODES = {"_mcp_fe": -1.0, "_pip_fe": -2.0}     # carried to `fit.pin_weight` in sT's place
READING_BLOCKS = 10    # `weighted_se`: a static take's mean reading's standard error from this many blocks' means
DISAGREE_DEG = 1.0     # `settled`: the static takes disagreeing by more than this, `static_end` alone
WORSE_DEG = 0.1


def take_se(sc, glove) -> tuple:
    """`weighted_se`: a take's (mean reading, that mean's standard error by batch means: the sd of READING_BLOCKS
    consecutive blocks' means over sqrt(READING_BLOCKS)) deg, in place of `fit._take_reading`'s (mean, sd)."""
    if any(s not in glove.sensors for s in sc.inputs):
        return float("nan"), float("nan")
    a = sc.predict_glove(glove)[0]
    a = a[np.isfinite(a)]
    if a.size < READING_BLOCKS:
        return (float(np.mean(a)), float(np.std(a))) if a.size else (float("nan"), float("nan"))
    means = np.array([b.mean() for b in np.array_split(a, READING_BLOCKS)])
    return float(np.mean(a)), float(np.std(means, ddof=1) / np.sqrt(READING_BLOCKS))


def _finger_kind(column: str) -> str:
    """'_mcp_fe' or '_pip_fe' for a finger's MCP f-e or PIP column, else ''."""
    if column.startswith("thumb"):
        return ""
    return next((k for k in ("_mcp_fe", "_pip_fe") if column.endswith(k)), "")


def _job(job) -> dict:
    seed, hand, level, work, variants = job
    import handcal.calibration.glove.fit as fit
    from handcal.calibration.pipeline import ProcessOptions, process_session

    session = simulate(seed, hand, level, 0.0, Path(work))
    truth = truth_tables(session)
    out = {"label": f"{seed}:{hand:g}", "sq": {}, "cpu_s": {}}
    import handcal.calibration.pipeline as pipeline
    from handcal.calibration.angles.reference import zero_standard_errors

    pin, weigh, reading, target_se = fit.pinned_to_zero, fit.pin_weight, fit._take_reading, pipeline._target_zero_se

    def unpooled(pers, against):
        """`weighted_old`: each column's zero SE from its own epochs alone (`reference.zero_standard_errors`)."""
        zero = pers.reference_zero or {}
        se = zero_standard_errors(zero.get("_zero_epochs", {}), pool=False)
        got = target_se(pers, against)
        return {c: float(np.rad2deg(se[c])) if c in se else v for c, v in got.items()}

    def settled(cal, pairs, takes, recorded=None, **kw):
        """Per sensor: `static_end` alone where the two static takes' readings disagree by more than DISAGREE_DEG
        (a warm-up the drift model left in the early take), else as the default."""
        both, end = pin(cal, pairs, takes, recorded=recorded), pin(cal, pairs, ["static_end"], recorded=recorded)
        pick = {}
        for s, sc in cal.sensors.items():
            r = [fit.static_reading(sc, pairs, {n}) for n in ("static", "static_end")]
            pick[s] = end.sensors[s] if "static_end" in takes and abs(r[0] - r[1]) > DISAGREE_DEG else both.sensors[s]
        return dataclasses.replace(both, sensors=pick)

    for v in variants:
        use = {"first": lambda n: n != "static_end", "last": lambda n: n == "static_end"}.get(v, lambda n: True)
        spread = () if v == "all" else fit.ZERO_KEEPS_TARGET
        if v == "weighted_nofloor":      # the pin's error its takes' disagreement alone, no floor for the noise
            fit.pin_weight = lambda r, sds, se, weigh=weigh, **kw: weigh(r, np.zeros_like(sds), se, **kw)
        if v == "weighted_se":
            fit._take_reading = take_se
        if v == "weighted_old":
            pipeline._target_zero_se = unpooled
        if v == "weighted_mcp_whole":    # the finger MCP f-e columns' sT not stated: their pin whole
            pipeline._target_zero_se = lambda pers, against: {
                c: x for c, x in target_se(pers, against).items() if not _finger_kind(c) == "_mcp_fe"}
        if v == "weighted_wstar":        # the finger MCP f-e and PIP columns at W_STAR (a truth bound), coded in sT
            pipeline._target_zero_se = lambda pers, against: {
                c: W_STAR_CODES.get(_finger_kind(c), x) for c, x in target_se(pers, against).items()}
            fit.pin_weight = lambda r, sds, se, weigh=weigh, **kw: (
                W_STAR[level]["_mcp_fe"] if se == -1.0 else W_STAR[level]["_pip_fe"] if se == -2.0
                else weigh(r, sds, se, **kw))
        fit.pinned_to_zero = settled if v == "settled" else pin if v.startswith("weighted") else (
            lambda cal, pairs, takes, recorded=None, use=use, spread=spread, v=v, **kw: pin(
                cal, pairs, [n for n in takes if use(n)], keep=spread, recorded=None if v == "unweighted" else recorded))
        t0 = time.process_time()
        try:
            res = process_session(session, ProcessOptions(glove_zero="weighted" if v.startswith("weighted") else v if v == "target" else "static"))
        finally:
            fit.pinned_to_zero, fit.pin_weight, fit._take_reading, pipeline._target_zero_se = pin, weigh, reading, target_se
        out["cpu_s"][v] = time.process_time() - t0
        out["sq"][v] = squared_errors(glove_errors(session, res.calibration, truth))
    return out


def main(argv=None) -> int:
    ap = glove_parser(__doc__, DEFAULT_SUBJECTS)
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS[:2]), choices=VARIANTS)
    args = ap.parse_args(argv)

    variants = tuple(dict.fromkeys(["target", *args.variants]))
    t0 = print_run_header(args.subjects)
    res = map_levels(_job, args.levels, args.subjects, (variants,), args.jobs, "glove_zero_")
    for level, rows in res.items():
        cols = list(rows[0]["sq"][variants[0]])
        fingers = [c for c in cols if not c.startswith("thumb")]
        print(f"\n## {level}: glove RMS against the truth (deg), pooled over {len(rows)} subjects\n")
        print_glove_table(cols, variants, lambda v, cs, rows=rows: pooled_rms(rows, v, cs))
        for v in variants[1:]:
            worse = [f"{c} {pooled_rms(rows, 'target', [c]):.2f} -> {pooled_rms(rows, v, [c]):.2f}" for c in cols
                     if pooled_rms(rows, v, [c]) > pooled_rms(rows, "target", [c]) + WORSE_DEG]
            print(f"\n{v}: columns worse than target by more than {WORSE_DEG} deg: {', '.join(worse) or 'none'}")
        print_per_subject(rows, variants, fingers)
    print_run_footer(t0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
