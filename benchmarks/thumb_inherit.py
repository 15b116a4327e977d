"""What the glove's thumb inherits from the reference thumb angles it is calibrated on (issue 24 point 4).

For simulated subjects at one or both levels (no label swaps):
1. the reference error of every thumb column decomposed, over the calibration takes (what the glove is fitted
   on) and over the validation takes (where both are judged): estimate − truth = a + g · truth (the session's
   offset a and gain g, least squares over the takes pooled) + one offset per take + the remainder;
2. the glove thumb (thumb_cmc_fe, thumb_cmc_abad, thumb_ip_fe: the columns of the sensors thumb_near,
   thumb_index, thumb_far) on the validation takes, calibrated on the reference angles as `handcal process`
   does, and again with one reference column of the calibration takes replaced, as a *diagnostic only*: by
   the truth ("truth:COL"), by itself less the session's a + g · truth ("debias:COL"), less the per-take
   offsets too ("detake:COL"; COL "all": every thumb column), and with the personalised CMC centre replaced by
   the simulator's true one mapped into the session's hand frame ("true_cmc"; the thumb's MCP/IP fit then
   redone about it). What a column's substitution gains is what the glove inherits from that column's error.

The substitutions use the simulator's truth and are never part of an estimator. RMS against the truth, deg.

    .venv/bin/python benchmarks/thumb_inherit.py [--subjects 0:140 2:190 4:230] [--levels nominal noisy]
                                                 [--variants base truth:thumb_cmc_fe ... true_cmc]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import errors, read_angle_csv  # noqa: E402
from accuracy_levels import rms, simulate  # noqa: E402

THUMB = ("thumb_cmc_fe", "thumb_cmc_abad", "thumb_mcp_fe", "thumb_ip_fe")
GLOVE_THUMB = ("thumb_cmc_fe", "thumb_cmc_abad", "thumb_ip_fe")
DORSUM = ("CAP", "MCP2", "MCP3", "MCP4", "MCP5")
VARIANTS = ("base", "truth:all", "truth:thumb_cmc_fe", "truth:thumb_cmc_abad", "truth:thumb_ip_fe",
            "truth:thumb_mcp_fe", "debias:thumb_cmc_fe", "debias:thumb_cmc_abad", "debias:thumb_ip_fe", "debias:all",
            "detake:all", "true_cmc")


def truth_of(session: Path) -> dict:
    meta = json.loads((session / "session.json").read_text())
    return {t["name"]: read_angle_csv(Path(str(session) + ".truth") / f"{t['name']}.angles.csv") for t in meta["trials"]}


def decompose(tables: dict, truth: dict, validation: set, col: str, which: str) -> dict:
    """{total, a, gain %, gain part, take, rest: RMS deg} of column col's error over the calibration takes
    ('calib', the static ones included: the glove sees them) or the validation takes ('valid')."""
    es, xs, take = [], [], []
    for k, (name, tab) in enumerate(tables.items()):
        if (name in validation) != (which == "valid"):
            continue
        tt, tr = truth[name]
        x = np.interp(tab.time_s, tt, tr[col])
        e = tab.column(col) - x
        ok = np.isfinite(e)
        es.append(e[ok]), xs.append(x[ok]), take.append(np.full(ok.sum(), k))
    e, x, take = map(np.concatenate, (es, xs, take))
    a, g = np.linalg.lstsq(np.column_stack([np.ones_like(x), x]), e, rcond=None)[0]
    r = e - a - g * x
    off = np.zeros_like(r)
    for k in np.unique(take):
        off[take == k] = r[take == k].mean()
    return {"total": rms(e), "a": float(a), "gain %": 100 * float(g), "gain part": rms(a + g * x - e.mean()),
            "take": rms(off), "rest": rms(r - off)}


def _modify(variant: str, truth: dict, validation: set, tables: dict):
    """tab -> tab: the reference table of one take with the variant's substitution (diagnostic)."""
    from handcal.calibration.angles.angle_table import AngleTable

    kind, _, col = variant.partition(":")
    if kind in ("base", "true_cmc"):
        return lambda name, tab: tab
    cols = THUMB if col == "all" else (col,)
    fits = {}
    for c in cols:
        if kind in ("debias", "detake"):
            es, xs = [], []
            for name, tab in tables.items():
                if name not in validation:
                    tt, tr = truth[name]
                    x = np.interp(tab.time_s, tt, tr[c])
                    ok = np.isfinite(tab.column(c))
                    es.append(tab.column(c)[ok] - x[ok]), xs.append(x[ok])
            x = np.concatenate(xs)
            fits[c] = np.linalg.lstsq(np.column_stack([np.ones_like(x), x]), np.concatenate(es), rcond=None)[0]

    def modify(name, tab):
        tt, tr = truth[name]
        vals = tab.values.copy()
        for c in cols:
            j = tab.columns.index(c)
            x = np.interp(tab.time_s, tt, tr[c])
            if kind == "truth":
                vals[:, j] = np.where(np.isfinite(vals[:, j]), x, np.nan)
                continue
            a, g = fits[c]
            y = (vals[:, j] - a) / (1 + g)
            vals[:, j] = y - np.nanmean(y - x) if kind == "detake" else y
        return AngleTable(tab.time_s, tab.columns, vals, tab.filled_fraction, tab.filled, tab.flags)
    return modify


def _kabsch(a, b):
    """R, t with b ≈ R a + t (rows of points)."""
    ca, cb = a.mean(0), b.mean(0)
    u, _, vt = np.linalg.svd((a - ca).T @ (b - cb))
    r = vt.T @ np.diag([1.0, 1.0, np.sign(np.linalg.det(vt.T @ u.T))]) @ u.T
    return r, cb - r @ ca


def session_figures(session: Path, variants) -> tuple[dict, dict]:
    """({variant: {column: glove errors (N,) deg}}, {(which, column): decomposition}) of one session."""
    import handcal.calibration.personalised.personalise as personalise
    import handcal.calibration.pipeline as pipeline
    from handcal.calibration.glove.apply import apply_calibration
    from handcal.devices.files.session_io import load_session, load_trial_glove

    truth = truth_of(session)
    geo = json.loads((Path(str(session) + ".truth") / "geometry.json").read_text())
    s = load_session(session)
    validation = {t.name for t in s.trials if t.validation}
    real_pers, real_angles, real_cmc = personalise.personalise, pipeline.compute_angles, personalise._cmc_centre
    cache, state = {}, {}

    def true_cmc(fitting, data):
        real_cmc(fitting, data)
        r, t = _kabsch(np.array([geo["static_markers_hand_frame"][lab] for lab in DORSUM]),
                       fitting.frame.static_points(data["static"], DORSUM))
        fitting.centres.cmc = r @ np.array(geo["joint_centres"]["thumb"]["cmc"]) + t

    def pers(*a, **k):
        key = ("pers", state["cmc"])
        if key not in cache:
            cache[key] = real_pers(*a, **k)
        return cache[key]

    def angles(sess, method, *a, trials=None, **k):
        key = (method, tuple(trials) if trials else None, state["cmc"])
        if key not in cache:
            cache[key] = real_angles(sess, method, *a, trials=trials, **k)
        tabs = cache[key]
        if method != "reference":
            return tabs
        return {n: state["modify"](n, tab) for n, tab in tabs.items()}

    out, dec = {}, {}
    personalise.personalise, pipeline.compute_angles = pers, angles
    try:
        for v in ["base"] + [v for v in variants if v != "base"]:
            state["cmc"] = v == "true_cmc"
            personalise._cmc_centre = true_cmc if state["cmc"] else real_cmc
            state["modify"] = lambda n, tab: tab
            if v != "base" and not state["cmc"]:
                state["modify"] = _modify(v, truth, validation, cache[("reference", None, False)])
            res = pipeline.process_session(session)
            e = defaultdict(list)
            for t in s.trials:
                if t.validation and t.glove:
                    tab, _ = apply_calibration(res.calibration, load_trial_glove(s, t))
                    tt, tr = truth[t.name]
                    for k, d in errors(tab.time_s, {c: tab.values[:, j] for j, c in enumerate(tab.columns)},
                                       tt, tr).items():
                        e[k].append(d)
            out[v] = {k: np.concatenate(d) for k, d in e.items()}
            if v == "base":
                tabs = cache[("reference", None, False)]
                dec = {(w, c): decompose(tabs, truth, validation, c, w) for w in ("calib", "valid") for c in THUMB}
    finally:
        personalise.personalise, pipeline.compute_angles = real_pers, real_angles
        personalise._cmc_centre = real_cmc
    return out, dec


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", nargs="+", default=["0:140", "2:190", "4:230"], metavar="SEED:HAND_MM")
    ap.add_argument("--levels", nargs="+", default=["nominal", "noisy"], choices=("nominal", "noisy"))
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS))
    args = ap.parse_args()
    t0, load0 = time.time(), os.getloadavg()[0]
    glove = {lv: defaultdict(lambda: defaultdict(list)) for lv in args.levels}
    lines = []
    with tempfile.TemporaryDirectory() as tmp:
        for lv in args.levels:
            for spec in args.subjects:
                seed, hand = int(spec.split(":")[0]), float(spec.split(":")[1])
                g, dec = session_figures(simulate(seed, hand, lv, 0.0, Path(tmp)), args.variants)
                for v, cols in g.items():
                    for c, d in cols.items():
                        glove[lv][v][c].append(d)
                for (w, c), d in dec.items():
                    lines.append(f"| {lv} | {spec} | {w} | {c} | " + " | ".join(
                        f"{d[k]:+.2f}" if k in ("a", "gain %") else f"{d[k]:.2f}" for k in d) + " |")
    print(f"subjects {' '.join(args.subjects)}, no label swaps; {time.time() - t0:.0f} s, load average "
          f"{load0:.1f} -> {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores\n")
    print("### The reference thumb's error decomposed (deg; gain in % of the true angle)\n")
    print("| level | subject | takes | column | total | session offset a | gain % | gain part | per-take offsets | "
          "within take |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    print("\n".join(lines))
    print("\n### The glove thumb on the validation takes, calibrated on substituted reference angles (RMS deg, "
          "pooled over the subjects)\n")
    print("| level | variant | glove thumb | " + " | ".join(GLOVE_THUMB) + " |")
    print("|---|---|---|" + "---|" * len(GLOVE_THUMB))
    for lv, by_v in glove.items():
        for v, cols in by_v.items():
            e = {c: np.concatenate(cols[c]) for c in GLOVE_THUMB if c in cols}
            print(f"| {lv} | {v} | {rms(np.concatenate(list(e.values()))):.2f} | "
                  + " | ".join(f"{rms(d):.2f}" for d in e.values()) + " |")


if __name__ == "__main__":
    main()
