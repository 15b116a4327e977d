"""Which part of its target angles' error the glove inherits: the glove calibrated on the truth plus one component.

Each subject of `accuracy_levels.py` is simulated once per level (no label swaps) and processed as usual (the
real glove, calibrated on the reference angles; and the real glove calibrated on `best` for the fingers). Then
the session is processed again with every angle table the pipeline computes from the markers replaced by the
simulator's truth plus one component of the target's error e = target − truth (`glove_oracle.glove_calibrated_on`,
the DIP coupling refitted on the same modified tables as `glove_oracle.truth_coupling` does), and the calibrated
glove is scored on the validation takes against the truth. Every modified table keeps the target's NaN and
flag pattern, so truth + e *is* the target and must reproduce the real glove (the mechanism's check).

The components of e, per take and column (`decompose`; means and slopes over the finite, unflagged samples):
S the session's constant (mean of e over every take), T the take's constant minus S, G the take's gain (e − its
take mean regressed on the true angle minus its take mean: the slope's part), W the slow rest (what is left,
a centred NaN-aware moving mean over `--window` s, default 10 s: over two 4.5-s movement cycles), F the fast
rest. S + T + G + W + F = e sample by sample. Variants: truth, truth + e, truth + each component, truth + e
minus each component (its complement), and with `--pairs` the pairs S+T (the take's whole constant), T+G, G+W,
W+F and e without T+W, T+G, T+G+W, S+T (what a per-take nuisance in the glove fit could absorb: the take's
offset, slow drift, gain); `--only` computes only the variants named (truth and truth + e always).

With `best` as the target (`--best`): the finger columns' target is `best` (patched `session_best_angles`,
`--fingers best` as `glove_target.py` runs it: the lag, the glove drift, the thumb and the DIP coupling read on
the real reference), e = best − truth on the calibration takes, decomposed alike. With `--best` the reference
glove is also processed with its DIP coupling fitted on `best`'s PIP and DIP ("coupling on best", a proposal;
`best` has the reference's NaN pattern, thinner than the tables `personalise` fits the coupling on).

Printed per level: RMS (deg) per glove column pooled over the subjects for every variant, the fingers and the
thumb pooled, the excess over truth in quadrature (sqrt(RMS² − RMS_truth²), signed), how the singles add up,
per subject the fingers, and the RMS of each component in the targets themselves (calibration takes).

    .venv/bin/python benchmarks/glove_inherit.py [--subjects 0:140 1:170 2:190 3:210 4:230]
                                                 [--levels nominal noisy] [--window 10] [--pairs] [--best]
                                                 [--only VARIANT ...] [--jobs 1]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import map_levels, print_glove_table  # noqa: E402
from accuracy_levels import DEFAULT_SUBJECTS, simulate  # noqa: E402
from glove_oracle import glove_calibrated_on, glove_errors, truth_tables  # noqa: E402

COMPONENTS = ("S", "T", "G", "W", "F")
NAMES = {"S": "session constant", "T": "per-take constant", "G": "per-take gain", "W": "slow within take",
         "F": "fast rest"}
PAIRS = (("S", "T"), ("T", "G"), ("G", "W"), ("W", "F"))
# e without what a per-take nuisance in the glove fit could absorb: the take's offset and slow drift, its gain
NUISANCES = (("T", "W"), ("T", "G"), ("T", "G", "W"), ("S", "T"))


def variants(pairs: bool) -> dict:
    """{variant name: components added to the truth}."""
    out = {"truth": (), "+e": COMPONENTS}
    out.update({f"+{c}": (c,) for c in COMPONENTS})
    out.update({f"e-{c}": tuple(x for x in COMPONENTS if x != c) for c in COMPONENTS})
    if pairs:
        out.update({f"+{a}{b}": (a, b) for a, b in PAIRS})
        out.update({"e-" + "".join(n): tuple(x for x in COMPONENTS if x not in n) for n in NUISANCES})
    return out


def _moving_mean(x: np.ndarray, ok: np.ndarray, n: int) -> np.ndarray:
    """(N, C) centred mean over `n` samples of x where ok (edges: the samples there are); 0 where none."""
    from scipy.ndimage import uniform_filter1d

    num = uniform_filter1d(np.where(ok, x, 0.0), n, axis=0, mode="constant")
    den = uniform_filter1d(ok.astype(float), n, axis=0, mode="constant")
    return np.divide(num, den, out=np.zeros_like(num), where=den > 1e-9)


def decompose(target: dict, truth: dict, window_s: float, wide: dict | None = None) -> dict:
    """{trial: {component: (N, C) deg}} of e = target − truth (target's columns; the truth taken at the target's
    samples) for every trial of `target` ({name: AngleTable}); the components (COMPONENTS) sum to e on every
    finite sample and are 0 elsewhere. Means and slopes read the target's finite samples not flagged. wide:
    optional {name: AngleTable} of the same values on more samples (`personalise`'s own reference tables, which
    the NaN contract has not thinned yet): e, and so every component, is then defined on those samples too."""
    wide = wide or {}
    e, ok, th, fins = {}, {}, {}, {}
    for n, tab in target.items():
        tt = truth[n]
        th[n] = np.column_stack([np.interp(tab.time_s, tt.time_s, tt.column(c)) for c in tab.columns])
        v = tab.values
        if n in wide:
            w = wide[n].values[:, [wide[n].columns.index(c) for c in tab.columns]]
            v = np.where(np.isfinite(v), v, w)
        e[n] = v - th[n]
        fins[n] = np.isfinite(e[n])
        fin = np.isfinite(tab.values)
        ok[n] = fin & ~tab.flags if tab.flags is not None else fin
        e[n] = np.where(fins[n], e[n], 0.0)
    tot = sum(np.where(ok[n], e[n], 0.0).sum(0) for n in e)
    cnt = sum(ok[n].sum(0) for n in e)
    S = np.divide(tot, cnt, out=np.zeros_like(tot), where=cnt > 0)
    out = {}
    for n, tab in target.items():
        m = ok[n]
        k = np.maximum(m.sum(0), 1)
        c_t = np.where(m, e[n], 0.0).sum(0) / k
        th_c = th[n] - np.where(m, th[n], 0.0).sum(0) / k
        r = e[n] - c_t
        sxx = np.where(m, th_c ** 2, 0.0).sum(0)
        g = np.divide(np.where(m, r * th_c, 0.0).sum(0), sxx, out=np.zeros_like(sxx), where=sxx > 1e-9)
        gain = g * th_c
        r = r - gain
        dt = float(np.median(np.diff(tab.time_s)))
        slow = _moving_mean(r, m, max(1, int(round(window_s / dt))))
        parts = {"S": np.broadcast_to(S, r.shape), "T": np.broadcast_to(c_t - S, r.shape), "G": gain, "W": slow,
                 "F": r - slow}
        out[n] = {c: np.where(fins[n], v, 0.0) for c, v in parts.items()}
    return out


def modified(target: dict, truth: dict, parts: dict, add) -> dict:
    """{trial: AngleTable}: the truth plus the components `add` of `parts` (`decompose`) for the trials of
    `target` ({name: AngleTable}), with the target's time, columns, NaN pattern, filled fraction and mask and
    flags (the same columns as the decomposed tables, in the same order)."""
    from handcal.calibration.angles.angle_table import AngleTable

    out = {}
    for n, tab in target.items():
        tt = truth[n]
        v = np.column_stack([np.interp(tab.time_s, tt.time_s, tt.column(c)) for c in tab.columns])
        v = v + sum((parts[n][c] for c in add), np.zeros_like(v))
        out[n] = AngleTable(tab.time_s, tab.columns, np.where(np.isfinite(tab.values), v, np.nan),
                            tab.filled_fraction, tab.filled, tab.flags)
    return out


def _sq(err: dict) -> dict:
    return {c: [float(np.sum(d * d)), int(d.size)] for c, d in err.items()}


def _sizes(parts: dict, trials) -> dict:
    """{component: {column index: [sum of squares, n]}} over `trials` (finite samples: nonzero-or-set mask)."""
    return {c: np.array([sum(float(np.sum(parts[n][c][:, j] ** 2)) for n in trials)
                         for j in range(next(iter(parts.values()))[c].shape[1])]).tolist()
            for c in COMPONENTS}


def evaluate(job) -> dict:
    """{"label", "skin", "s", "ref": {variant: sq}, "best": {variant: sq}, "size": {...}}; sq: {column: [sum of
    squared errors, n]} of the glove on the validation takes against the truth."""
    seed, hand, skin, work, window_s, pairs, with_best, only = job
    from handcal.calibration.angles.methods import BEST, REFERENCE
    from handcal.calibration.pipeline import ProcessOptions, process_session
    from handcal.devices.files.session_io import load_session

    t0 = time.perf_counter()
    session = simulate(seed, hand, skin, 0.0, Path(work))
    truth = truth_tables(session)
    # the glove's coupling as the reference's (the decomposition refits it on each variant's tables; `real` is then
    # what truth + e reproduces; glove_coupling.py measures the shipped default, reference+best)
    opt_ref = ProcessOptions(validate_against=REFERENCE, glove_coupling=REFERENCE)
    real = process_session(session, opt_ref)
    ref = real.angles[REFERENCE]
    out = {"label": f"{seed}:{hand:g}", "skin": skin, "ref": {"real": _sq(glove_errors(session, real.calibration,
                                                                                          truth))}}
    out["ref"]["oracle"] = _sq(glove_calibrated_on(session, truth, truth, opt_ref))
    wide = real.personalised.reference_tables        # what the session's coupling was fitted on
    assert all(wide[n].columns == ref[n].columns and wide[n].n_frames == ref[n].n_frames for n in wide)
    parts = decompose(ref, truth, window_s, wide)
    calib = [t.name for t in load_session(session).trials if not t.validation and t.glove and t.name in ref]
    var = {k: v for k, v in variants(pairs).items() if not only or k in (*only, "truth", "+e")}
    for name, add in var.items():
        out["ref"][name] = _sq(glove_calibrated_on(session, modified(ref, truth, parts, add), truth, opt_ref,
                                                   coupling_on=modified(wide, truth, parts, add)))
    cols = list(next(iter(ref.values())).columns)
    out["size"] = {"ref": {"cols": cols, "sq": _sizes(parts, calib),
                           "n": int(sum(ref[n].n_frames for n in calib))}}
    if with_best:
        opt_best = ProcessOptions(calibrate_against={"fingers": BEST, "thumb": REFERENCE}, glove_coupling=REFERENCE,
                                  validate_against=REFERENCE)
        real_b = process_session(session, opt_best)
        best = real_b.angles[BEST]
        out["best"] = {"real": _sq(glove_errors(session, real_b.calibration, truth))}
        bparts = decompose(best, truth, window_s)
        # the proposal "the DIP coupling fitted on best's PIP and DIP" (the reference glove otherwise as it is)
        out["ref"]["coupling on best"] = _sq(glove_calibrated_on(session, ref, truth, opt_ref, coupling_on=best))
        for name, add in var.items():
            out["best"][name] = _sq(glove_calibrated_on(session, ref, truth, opt_best,
                                                        best=modified(best, truth, bparts, add),
                                                        refit_coupling=False))
        out["size"]["best"] = {"cols": list(next(iter(best.values())).columns), "sq": _sizes(bparts, list(best)),
                               "n": int(sum(best[n].n_frames for n in best))}
    out["s"] = time.perf_counter() - t0
    return out


def pooled(res, key, variant, cols) -> float:
    s = sum(r[key][variant][c][0] for r in res for c in cols if c in r[key][variant])
    n = sum(r[key][variant][c][1] for r in res for c in cols if c in r[key][variant])
    return float(np.sqrt(s / n)) if n else float("nan")


def excess(x: float, base: float) -> float:
    """sqrt(x² − base²), signed (negative: below the base)."""
    d = x * x - base * base
    return float(np.sign(d) * np.sqrt(abs(d)))


def report(res, key: str, title: str, var: dict) -> None:
    """Print the per-column table, the pooled excess table and how the components add up (`main`'s tables)."""
    names = [v for v in ("real", "oracle", "coupling on best", *var) if v in res[0][key]]
    cols = list(dict.fromkeys(c for r in res for c in r[key]["truth"]))
    fingers = [c for c in cols if not c.startswith("thumb")]
    thumb = [c for c in cols if c.startswith("thumb")]
    print(f"\n### {title}: glove RMS against the truth (deg), pooled over {len(res)} subjects")
    sensors = [c for c in fingers if not c.endswith("_dip_fe")]      # the DIP: the coupling's, from the PIP
    groups = (("glove fingers", fingers), ("glove thumb", thumb), ("finger sensors (no DIP)", sensors))
    print_glove_table(cols, names, lambda v, cs: pooled(res, key, v, cs), groups[2:])
    print(f"\n{title}, pooled: excess over truth in quadrature, sqrt(RMS² − RMS_truth²) (deg, signed)")
    print("| variant | fingers RMS | fingers excess | thumb RMS | thumb excess | no-DIP RMS | no-DIP excess | "
          "per subject fingers |")
    print("|---" * 8 + "|")
    for v in names:
        row = []
        for _, cs in groups:
            x, b = pooled(res, key, v, cs), pooled(res, key, "truth", cs)
            row += [f"{x:.2f}", f"{excess(x, b):+.2f}"]
        subj = ", ".join(f"{r['label']} {pooled([r], key, v, fingers):.2f}" for r in res)
        print(f"| {v} | " + " | ".join(row) + f" | {subj} |")
    for g, cs in groups:
        if not all(f"+{c}" in var and f"e-{c}" in var for c in COMPONENTS):
            break
        b, full = pooled(res, key, "truth", cs), pooled(res, key, "+e", cs)
        single = sum(pooled(res, key, f"+{c}", cs) ** 2 - b * b for c in COMPONENTS)
        compl = sum(full ** 2 - pooled(res, key, f"e-{c}", cs) ** 2 for c in COMPONENTS)
        print(f"- {g}: excess² of truth+e {full * full - b * b:.3f} deg²; sum of the singles' excess² "
              f"{single:.3f}; sum of what each component's removal saves (e − it) {compl:.3f}")


def sizes(res, key: str, title: str) -> None:
    cols = res[0]["size"][key]["cols"]
    print(f"\n{title}: RMS of each component of e in the targets themselves (deg; calibration takes, every "
          "sample, pooled over the subjects; finite samples only)")
    glove_cols = [c for c in res[0][key]["truth"] if c in cols]
    print("| column | " + " | ".join(f"{c} ({NAMES[c]})" for c in COMPONENTS) + " |")
    print("|---" * (len(COMPONENTS) + 1) + "|")
    for c in glove_cols:
        j = cols.index(c)
        vals = [np.sqrt(sum(r["size"][key]["sq"][k][j] for r in res) / sum(r["size"][key]["n"] for r in res))
                for k in COMPONENTS]
        print(f"| {c} | " + " | ".join(f"{v:.2f}" for v in vals) + " |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", nargs="+", default=list(DEFAULT_SUBJECTS), metavar="SEED:HAND_MM")
    ap.add_argument("--levels", nargs="+", default=["nominal", "noisy"], choices=("nominal", "noisy"))
    ap.add_argument("--window", type=float, default=10.0, help="the slow part's moving-mean window (s)")
    ap.add_argument("--pairs", action="store_true", help="also the pairs S+T, T+G, G+W, W+F")
    ap.add_argument("--best", action="store_true", help="also the decomposition with best as the finger target")
    ap.add_argument("--only", nargs="+", default=(), metavar="VARIANT",
                    help="only these variants (truth and +e always), e.g. e-TW e-TGW")
    ap.add_argument("--jobs", type=int, default=1)
    args = ap.parse_args()
    t0 = time.perf_counter()
    print(f"# {time.strftime('%Y-%m-%d %H:%M')} load average {os.getloadavg()[0]:.2f}; subjects "
          f"{' '.join(args.subjects)}; slow window {args.window:g} s")
    by_level = map_levels(evaluate, args.levels, args.subjects, (args.window, args.pairs, args.best,
                                                                     tuple(args.only)), args.jobs,
                          "gloveinherit_")
    var = {k: v for k, v in variants(args.pairs).items() if not args.only or k in (*args.only, "truth", "+e")}
    for skin, res in by_level.items():
        print(f"\n## {skin}")
        report(res, "ref", f"{skin}, target the reference", var)
        sizes(res, "ref", f"{skin}, the reference")
        if args.best:
            report(res, "best", f"{skin}, finger target best", var)
            sizes(res, "best", f"{skin}, best")
        print("- s per subject: " + ", ".join(f"{r['label']} {r['s']:.0f}" for r in res))
    print(f"\n# {time.perf_counter() - t0:.0f} s; load average at the end {os.getloadavg()[0]:.2f}")
    print(json.dumps({"load_end": os.getloadavg()}))


if __name__ == "__main__":
    main()
