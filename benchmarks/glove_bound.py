"""What the glove fingers can reach when calibrated on the best angles these markers allow (issue 24; measurement only).

Per subject and level the session is simulated as `best_oracle.py` simulates it (`best_oracle.simulate`) and the
glove calibrated three ways, each scored on the validation takes against the simulator's truth
(`glove_oracle.glove_errors`):

    shipped   `process_session` as shipped (ProcessOptions())
    oracle    the finger columns' target replaced by `best_oracle`'s stage `model+coupling` `best` (the joint fit
              with the model personalised on the subject's exact markers (no drift or noise, the slide kept:
              `best_oracle.model_without`) and the true DIP-PIP coupling, on the
              session's recorded markers: everything a session could in principle measure given as truth), on
              every calibration take the glove fit reads (the static ones too) and on the DIP coupling's points;
              the thumb's columns as shipped
    oracle PIP/DIP  the same with only the PIP and DIP f-e columns from the oracle (the MCP f-e and ab-ad targets
              as shipped; until 2026-12-25 the oracle's exact model had no slide and its MCP f-e read worse)
    oracle model  the target from `best_oracle`'s stage `model` instead: the model personalised on the exact
              markers, the session's own coupling prior (refitted on `best` as shipped): what a session that knew
              its hand model would measure, coupling included
    coupling on truth, coupling on oracle model  the glove fit's targets as shipped, only the DIP coupling's
              points from the truth or from the oracle model's `best`
    model: finger fits, model: MCP centres, model: frame  `best` with one part of the session's personalised model
              (its fingers' PIP/DIP chains, its MCP centres, its hand frame) from the exact markers' personalisation,
              the rest the session's (a diagnostic: the parts are fitted in their own hand frames, so a mixed model
              is slightly inconsistent; ring_little_abad reads worse in each), target and coupling points both
    truth     the same with the simulator's truth in place of the oracle's `best` (the glove alone)

Each patched table keeps the shipped table's time, columns, NaN pattern, filled fraction, mask and flags (`patched`):
the glove fit's tables are the pipeline's reference tables, the DIP coupling's those `pipeline.glove_coupling` fits
on (the mean of the reference and `best` on the coupling's takes, the reference elsewhere; captured from the
shipped run). `glove_oracle.glove_calibrated_on` runs the pipeline on them (patched `compute_angles`; the coupling
refitted on the patched coupling tables; lag, drift and zero read as `process` reads them, the zero's weights the
session's reference zero's). The check "reference": the same patch with the shipped tables as the source must
reproduce `shipped` to the digit (the patched target reaches the glove fit and its coupling). The patched runs use
validate_against / glove_coupling 'reference' (neither reaches the calibration: the coupling is refitted); the
check covers that too.

    .venv/bin/python benchmarks/glove_bound.py [--subjects 0:140 1:170 2:190 3:210 4:230] [--levels noisy]
                                               [--jobs 1]
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import (glove_parser, map_levels, pooled_rms, print_glove_table, print_run_footer,  # noqa: E402
                     print_run_header, squared_errors)
from accuracy_levels import DEFAULT_SUBJECTS  # noqa: E402
from best_angles_levels import _errors  # noqa: E402
from best_oracle import model_without, simulate, stage_personalised  # noqa: E402
from glove_oracle import glove_calibrated_on, glove_errors, truth_tables  # noqa: E402
from handcal.hand_model.digits import FINGERS  # noqa: E402

VARIANTS = ("shipped", "reference (check)", "oracle best", "oracle PIP/DIP", "oracle model", "coupling on truth",
            "coupling on oracle model", "session best (control)", "process: fingers on best", "model: finger fits",
            "model: MCP centres", "model: frame", "truth")
DEFAULT_VARIANTS = ("shipped", "reference (check)", "oracle best", "oracle PIP/DIP", "truth")
FLEXION = ("_pip_fe", "_dip_fe")          # "oracle PIP/DIP": only these finger columns from the oracle


def patched(tables: dict, source: dict, only: tuple = ()) -> dict:
    """{trial: AngleTable}: each table of `tables` with its finger columns (every column not the thumb's) read from
    `source` ({trial: AngleTable}; linearly interpolated at the table's times unless on the same samples), NaN where
    the table is NaN; time, the thumb's columns, filled fraction, mask and flags as the table's. A trial or column
    `source` lacks is kept as it is; only: when given, just the finger columns ending so (e.g. FLEXION)."""
    from handcal.calibration.angles.angle_table import AngleTable

    out = {}
    for n, tab in tables.items():
        src = source.get(n)
        if src is None:
            out[n] = tab
            continue
        v = tab.values.copy()
        same = src.n_frames == tab.n_frames and np.array_equal(src.time_s, tab.time_s)
        for j, c in enumerate(tab.columns):
            if c.startswith("thumb") or c not in src.columns or (only and not c.endswith(only)):
                continue
            x = src.column(c)
            v[:, j] = x if same else np.interp(tab.time_s, src.time_s, x, left=np.nan, right=np.nan)
        v[~np.isfinite(tab.values)] = np.nan
        out[n] = AngleTable(tab.time_s, tab.columns, v, tab.filled_fraction, tab.filled, tab.flags)
    return out


def _nan_added(tables: dict, new: dict) -> int:
    """Finger samples finite in `tables` that the patch left NaN (the source has none there)."""
    return int(sum(np.sum(np.isfinite(t.values) & ~np.isfinite(new[n].values)) for n, t in tables.items()))


def evaluate(job) -> dict:
    """{"label", "sq": {variant: squared_errors}, "best": oracle best's fingers RMS (non-static takes), "nan": ...,
    "s"}: one subject at one level."""
    seed, hand, level, work, variants = job
    import handcal.calibration.personalised.personalise as personalise_mod
    from handcal.calibration.angles.best_angles import session_best_angles
    from handcal.calibration.angles.methods import REFERENCE
    from handcal.calibration.angles.session_angles import trial_angles
    from handcal.calibration.pipeline import ProcessOptions, process_session
    from handcal.devices.files.session_io import load_session

    t0 = time.perf_counter()
    work = Path(work)
    folder = simulate(seed, hand, level, work / f"s{seed}_{int(hand)}_{level}")
    exact = simulate(seed, hand, level, work / f"s{seed}_{int(hand)}_{level}_exact", model_without())
    truth = truth_tables(folder)

    # (a) as shipped, the tables the glove's DIP coupling is fitted on captured (pipeline.glove_coupling's call)
    real, seen = personalise_mod.coupling_on_tables, {}

    def capture(trials, tables, personalised, angles="reference angles"):
        seen[angles] = dict(tables)
        return real(trials, tables, personalised, angles)

    personalise_mod.coupling_on_tables = capture
    try:
        res = process_session(folder)
    finally:
        personalise_mod.coupling_on_tables = real
    coupling_tables = seen["the mean of the reference and best angles"]
    reference = dict(res.angles[REFERENCE])
    sq = {"shipped": squared_errors(glove_errors(folder, res.calibration, truth))}

    # the targets, each computed only when a variant asks for it
    import dataclasses
    from functools import cache

    s = load_session(folder)
    pers = personalise_mod.personalise(s)
    exact_pers = cache(lambda: personalise_mod.personalise(load_session(exact)))

    def best_on(p, kw=None):
        return session_best_angles(s, p, trial_angles(s, "reference", personalised=pers), **(kw or {}))

    def mixed(**parts):
        """`best` with the session's model, parts of its centres from the exact markers' personalisation."""
        c = dataclasses.replace(pers.centres, **{k: getattr(exact_pers().centres, k) for k in parts})
        return best_on(dataclasses.replace(pers, centres=c, reference_zero=None, reference_tables={}))

    sources = {"oracle best": cache(lambda: best_on(*stage_personalised(seed, hand, pers, exact_pers(), "true"))),
               "oracle model": cache(lambda: best_on(*stage_personalised(seed, hand, pers, exact_pers(), None))),
               "session best (control)": cache(lambda: best_on(dataclasses.replace(pers, reference_zero=None,
                                                                                   reference_tables={}))),
               "model: finger fits": cache(lambda: mixed(finger_fits=True)),
               "model: MCP centres": cache(lambda: mixed(mcp=True)),
               "model: frame": cache(lambda: best_on(dataclasses.replace(pers, frame=exact_pers().frame,
                                                                         reference_zero=None, reference_tables={}))),
               "truth": lambda: truth}
    # variant: (the glove fit's finger target, only these columns, the DIP coupling's points); None: as shipped
    plan = {"reference (check)": (None, (), None), "oracle best": ("oracle best", (), "oracle best"),
            "oracle PIP/DIP": ("oracle best", FLEXION, "oracle best"),
            "oracle model": ("oracle model", (), "oracle model"),
            "coupling on truth": (None, (), "truth"), "coupling on oracle model": (None, (), "oracle model"),
            "session best (control)": ("session best (control)", (), "session best (control)"),
            "model: finger fits": ("model: finger fits", (), "model: finger fits"),
            "model: MCP centres": ("model: MCP centres", (), "model: MCP centres"),
            "model: frame": ("model: frame", (), "model: frame"), "truth": ("truth", (), "truth")}
    cheap = ProcessOptions(validate_against=REFERENCE, glove_coupling=REFERENCE)
    nan = {}
    for name in variants:
        if name == "shipped":
            continue
        if name == "process: fingers on best":
            on_best = process_session(folder, ProcessOptions(calibrate_against={"fingers": "best",
                                                                                "thumb": "reference"}))
            sq[name] = squared_errors(glove_errors(folder, on_best.calibration, truth))
            continue
        src, only, csrc = plan[name]
        tabs = patched(reference, reference if src is None else sources[src](), only)
        coup = patched(coupling_tables, coupling_tables if csrc is None else sources[csrc]())
        nan[name] = _nan_added(reference, tabs)
        sq[name] = squared_errors(glove_calibrated_on(folder, tabs, truth, cheap, coupling_on=coup))
    best = sources["oracle best"]()
    own = {c: d for c, d in _errors(best, folder).items() if c.split("_")[0] in FINGERS}
    return {"label": f"{seed}:{hand:g}", "sq": sq, "best": squared_errors(own), "nan": nan,
            "s": time.perf_counter() - t0}


def _gap_shares(rows, cols, a: str, b: str) -> dict:
    """{column: deg²} each column's share of the pooled fingers' RMS² difference a − b (they sum to it)."""
    n = sum(r["sq"][a][c][1] for r in rows for c in cols)
    return {c: sum(r["sq"][a][c][0] - r["sq"][b][c][0] for r in rows) / n for c in cols}


def main():
    ap = glove_parser(__doc__, DEFAULT_SUBJECTS)
    ap.add_argument("--variants", nargs="+", default=list(DEFAULT_VARIANTS), choices=VARIANTS)
    ap.set_defaults(levels=["noisy"], jobs=1)
    args = ap.parse_args()
    variants = ["shipped", "reference (check)", "oracle best",
                *(v for v in args.variants if v not in ("shipped", "reference (check)", "oracle best"))]
    t0 = print_run_header(args.subjects)
    by_level = map_levels(evaluate, args.levels, args.subjects, (tuple(variants),), args.jobs,
                          "glovebound_")
    for level, rows in by_level.items():
        cols = list(rows[0]["sq"]["shipped"])
        fingers = [c for c in cols if not c.startswith("thumb")]
        thumb = [c for c in cols if c.startswith("thumb")]
        print(f"\n## {level}: glove RMS against the truth (deg), validation takes, pooled over {len(rows)} subjects")
        print_glove_table(cols, variants, lambda v, cs, rows=rows: pooled_rms(rows, v, cs))
        print("\nper subject (fingers / thumb): " + "; ".join(
            f"{r['label']} " + ", ".join(f"{v} {pooled_rms([r], v, fingers):.2f} / {pooled_rms([r], v, thumb):.2f}"
                                         for v in variants) for r in rows))
        gap = max(abs(pooled_rms([r], "reference (check)", [c]) - pooled_rms([r], "shipped", [c]))
                  for r in rows for c in cols)
        print(f"check: the patch with the shipped tables as its source reproduces shipped: largest per-column "
              f"difference {gap:.2e} deg ({'to the digit' if gap < 5e-3 else 'NOT REPRODUCED'})")
        print("glove fingers pooled, 3 digits: " + ", ".join(f"{v} {pooled_rms(rows, v, fingers):.3f}"
                                                           for v in variants))
        shares = _gap_shares(rows, fingers, "shipped", "oracle best")
        print(f"shipped² − oracle best² of the glove fingers {sum(shares.values()):+.3f} deg², per column: " + ", ".join(
            f"{c} {v:+.3f}" for c, v in sorted(shares.items(), key=lambda kv: -kv[1])))
        brows = [{"sq": {"best": r["best"]}} for r in rows]
        print("oracle best's own fingers RMS vs truth (non-static takes, as best_oracle.py pools its model+coupling): "
              f"pooled {pooled_rms(brows, 'best', list(rows[0]['best'])):.2f}; " + ", ".join(
                  f"{r['label']} {pooled_rms([b], 'best', list(r['best'])):.2f}" for r, b in zip(rows, brows)))
        print("finger samples the patch left NaN (source NaN where the reference is finite): " + "; ".join(
            f"{r['label']} " + ", ".join(f"{k} {n}" for k, n in r["nan"].items()) for r in rows))
        print("s per subject: " + ", ".join(f"{r['label']} {r['s']:.0f}" for r in rows))
    print_run_footer(t0)


if __name__ == "__main__":
    main()
