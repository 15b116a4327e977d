"""Why the glove's finger PIP and DIP read worse than the oracle glove's: each cause measured by substitution.

For simulated sessions the session is processed as usual (the glove calibrated on the reference angles), and
then one thing at a time is replaced by the simulator's truth, the rest left as processed (the truth is used
here only, never by an estimator):
- `coupling on truth`: each finger's DIP-PIP coupling refitted (the same `coupling_fit.fit_finger`) on the
  *true* PIP and DIP of the same takes, the glove as processed;
- `coupling at true PIP`: the session's coupling applied to the true PIP (its error alone, no glove);
- `truth coupling at true PIP`: the coupling refitted on truth applied to the true PIP (the coupling's floor:
  the subject's DIP scatter about any curve of PIP);
- `glove on true PIP`: the glove's sensors fitted on the reference angles with every `<finger>_pip_fe`
  replaced by the truth (`pipeline.compute_angles` patched), the coupling as processed;
- `glove on true angles`: every angle the glove is fitted on replaced by the truth, the coupling as
  processed (the oracle glove of `glove_oracle.py`, whose coupling is also the session's: `personalise`
  fits it on its own reference angles, not through the patched `compute_angles`);
- `glove and coupling on true angles`: both (the glove's own floor);
- `lag`: the estimated lag against the simulator's.
It also prints, per finger, the reference angles of the coupling's takes against the truth (gain, offset,
RMS) and the fitted coupling's DIP at PIP 45 and 90 deg, session against truth; the candidates' CV scores
(session and truth fits), the PIP range the coupling was fitted on against the validation takes' true and glove
PIP (how far it is applied past it); the reference angles' changes over 0.5 s against the truth's (the gain the
coupling fitted on changes inherits) and the reference DIP's missing share; and per subject every variant's
RMS per column (in the table's order).

    .venv/bin/python benchmarks/glove_dip_trace.py [--subjects 0:140 2:190 4:230] [--skin noisy]
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import errors, run  # noqa: E402
from glove_oracle import truth_coupling, truth_tables  # noqa: E402
from handcal.hand_model.digits import FINGERS  # noqa: E402


def _on(tab, t_s, col):
    return np.interp(t_s, tab.time_s, tab.column(col), left=np.nan, right=np.nan)


def _truth_like(ref, truth, cols=None):
    """ref's AngleTable with the columns `cols` (None: all) replaced by the truth at its times."""
    from handcal.calibration.angles.angle_table import AngleTable

    vals = ref.values.copy()
    for j, c in enumerate(ref.columns):
        if (cols is None or c in cols) and c in truth.columns:
            vals[:, j] = np.where(np.isfinite(vals[:, j]) | (cols is None), _on(truth, ref.time_s, c), np.nan)
    return AngleTable(ref.time_s, ref.columns, vals, ref.filled_fraction)


def _process(session, patch_cols=None, truth=None, all_truth=False):
    import handcal.calibration.pipeline as pipeline

    if patch_cols is None and not all_truth:
        return pipeline.process_session(session)
    real = pipeline.compute_angles

    def patched(s, method, *a, trials=None, **k):
        tabs = real(s, method, *a, trials=trials, **k)
        return {n: _truth_like(t, truth[n], None if all_truth else patch_cols) for n, t in tabs.items()}

    pipeline.compute_angles = patched
    try:
        return pipeline.process_session(session)
    finally:
        pipeline.compute_angles = real


def _validation(session, cal, truth):
    from handcal.calibration.glove.apply import apply_calibration
    from handcal.devices.files.session_io import load_session, load_trial_glove

    s = load_session(session)
    out = defaultdict(list)
    tabs = {}
    for t in s.trials:
        if not t.validation or not t.glove:
            continue
        tab, _ = apply_calibration(cal, load_trial_glove(s, t))
        tabs[t.name] = tab
        est = {c: tab.values[:, j] for j, c in enumerate(tab.columns)}
        for k, d in errors(tab.time_s, est, truth[t.name].time_s,
                           {c: truth[t.name].column(c) for c in truth[t.name].columns}).items():
            out[k].append(d)
    return {k: np.concatenate(v) for k, v in out.items()}, tabs


def trace(session: Path) -> dict:
    """{variant: {column: errors (N,)}} and the per-finger lines of one session."""
    from handcal.calibration.glove.apply import dip_coupling

    truth = truth_tables(session)
    res = _process(session)
    cal, pers = res.calibration, res.personalised
    out = {}
    out["as processed"], tabs = _validation(session, cal, truth)
    tfits = truth_coupling(session, truth, pers)
    cal2 = json.loads(json.dumps(cal))
    for f in FINGERS:
        cal2["dip_coupling"][f] = tfits[f].to_dict()
    out["coupling on truth"], _ = _validation(session, cal2, truth)
    # the couplings alone, at the true PIP of the validation takes
    for name, curves in (("coupling at true PIP", {f: dip_coupling(cal, f)[0] for f in FINGERS}),
                         ("truth coupling at true PIP", {f: tfits[f].curve_ for f in FINGERS})):
        e = {}
        for f in FINGERS:
            ds = []
            for n in tabs:
                pip, dip = truth[n].column(f"{f}_pip_fe"), truth[n].column(f"{f}_dip_fe")
                ds.append(np.rad2deg(curves[f](np.deg2rad(pip))) - dip)
            e[f"{f}_dip_fe"] = np.concatenate(ds)
        out[name] = e
    pipcols = {f"{f}_pip_fe" for f in FINGERS}
    r_pip = _process(session, pipcols, truth)
    out["glove on true PIP"], _ = _validation(session, r_pip.calibration, truth)
    r_all = _process(session, None, truth, all_truth=True)
    out["glove on true angles"], _ = _validation(session, r_all.calibration, truth)
    cal3 = json.loads(json.dumps(r_all.calibration))
    for f in FINGERS:
        cal3["dip_coupling"][f] = tfits[f].to_dict()
    out["glove and coupling on true angles"], _ = _validation(session, cal3, truth)
    geo = json.loads((Path(str(session) + ".truth") / "geometry.json").read_text())
    lines = [f"{session.name}: lag {1000 * res.lag_s:.1f} ms (truth {1000 * geo['lag_s']:.1f}); on true angles "
             f"{1000 * r_all.lag_s:.1f} ms"]
    ref = res.angles["reference"]
    for f in FINGERS:
        c = pers.coupling[f]
        for j in ("pip", "dip"):
            col = f"{f}_{j}_fe"
            x = np.concatenate([_on(truth[n], ref[n].time_s, col) for n in c.trials_])
            y = np.concatenate([ref[n].column(col) for n in c.trials_])
            ok = np.isfinite(x) & np.isfinite(y)
            b, a = np.polyfit(x[ok], y[ok], 1)
            lines.append(f"  {col} reference vs truth on {', '.join(c.trials_)}: gain {b:.3f} offset {a:+.2f} "
                         f"RMS {np.sqrt(np.mean((y[ok] - x[ok]) ** 2)):.2f} resid {np.std(y[ok] - a - b * x[ok]):.2f}")
        p = np.array([45.0, 90.0])
        lines.append(f"  {f} coupling {c.model_} {c.params_}: DIP(45, 90) {np.round(c.predict(p), 1)} truth-fit "
                     f"{tfits[f].model_} {np.round(tfits[f].predict(p), 1)}")
        cand = ", ".join(f"{k} {v:.2f}" for k, v in c.candidates_.items())
        tcand = ", ".join(f"{k} {v:.2f}" for k, v in tfits[f].candidates_.items())
        vpip = np.concatenate([truth[n].column(f"{f}_pip_fe") for n in tabs])
        gpip = np.concatenate([tabs[n].column(f"{f}_pip_fe") for n in tabs])
        hi = c.pip_range_deg_[1] if c.pip_range_deg_ else np.nan
        lines.append(f"  {f} CV {cand} | truth-fit CV {tcand} | fitted PIP {np.round(c.pip_range_deg_, 1)}; "
                     f"validation true PIP 98% {np.nanpercentile(vpip, 98):.1f}, beyond fitted "
                     f"{100 * np.nanmean(vpip > hi):.0f}%, glove PIP 98% {np.nanpercentile(gpip, 98):.1f}")
        # the reference DIP's changes over 0.5 s against the truth's (what the coupling is fitted on)
        gx, gy, tx, ty = [], [], [], []
        for n in c.trials_:
            tt = ref[n].time_s
            lag = max(1, int(round(0.5 / np.median(np.diff(tt)))))
            for col, acc_r, acc_t in ((f"{f}_pip_fe", gx, tx), (f"{f}_dip_fe", gy, ty)):
                r, t = ref[n].column(col), _on(truth[n], tt, col)
                acc_r.append(r[lag:] - r[:-lag])
                acc_t.append(t[lag:] - t[:-lag])
        gx, gy, tx, ty = map(np.concatenate, (gx, gy, tx, ty))
        ok = np.isfinite(gx) & np.isfinite(gy) & np.isfinite(tx) & np.isfinite(ty)
        g = lambda a, b, ok=ok: float(a[ok] @ b[ok] / (b[ok] @ b[ok]))
        miss = [float(np.mean(~np.isfinite(ref[n].column(f"{f}_dip_fe")))) for n in c.trials_]
        lines.append(f"  {f} changes over 0.5 s on {', '.join(c.trials_)}: ref/true PIP {g(gx, tx):.3f}, "
                     f"ref/true DIP {g(gy, ty):.3f}, true dDIP/dPIP {g(ty, tx):.3f}, ref dDIP/dPIP {g(gy, gx):.3f}; "
                     f"true PIP range {np.nanpercentile(_on(truth[c.trials_[0]], ref[c.trials_[0]].time_s, f'{f}_pip_fe'), [2, 98]).round(1)}, "
                     f"ref DIP missing {np.round(miss, 2)}")
    return out, lines


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", nargs="+", default=["0:140", "2:190", "4:230"], metavar="SEED:HAND_MM")
    ap.add_argument("--skin", default="noisy", choices=("nominal", "noisy"))
    ap.add_argument("--work", default=None, help="folder for the sessions (default: a temporary one)")
    args = ap.parse_args()
    pooled = defaultdict(lambda: defaultdict(list))
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(args.work or tmp)
        for spec in args.subjects:
            seed, hand = int(spec.split(":")[0]), float(spec.split(":")[1])
            session = work / f"s{seed}_{int(hand)}_{args.skin}"
            if not (session / "session.json").exists():
                run("simulate", session, "--seed", seed, "--nominal", "--hand-length", hand, "--skin", args.skin,
                    "--label-swaps", 0)
            res, lines = trace(session)
            print("\n".join(lines), flush=True)
            print(f"  {session.name} RMS: " + "; ".join(
                f"{k.split('_')[0]} {k.split('_')[1]} " + " / ".join(
                    f"{np.sqrt(np.mean(res[v][k] ** 2)):.2f}" for v in res if k in res[v])
                for k in sorted(res["as processed"]) if k.split("_")[0] in FINGERS and k.endswith(("pip_fe", "dip_fe"))),
                flush=True)
            for v, cols in res.items():
                for k, d in cols.items():
                    pooled[v][k].append(d)
    rms = lambda d: float(np.sqrt(np.mean(d ** 2))) if d.size else float("nan")
    variants = list(pooled)
    print(f"\nsubjects {' '.join(args.subjects)}, {args.skin}; RMS vs truth (deg), validation takes, pooled")
    print("| column | " + " | ".join(variants) + " |")
    print("|---" * (len(variants) + 1) + "|")
    cols = sorted({k for v in pooled.values() for k in v if k.split("_")[0] in FINGERS and k.endswith(("pip_fe", "dip_fe"))})
    for k in cols:
        print(f"| {k} | " + " | ".join(f"{rms(np.concatenate(pooled[v][k])):.2f}" if k in pooled[v] else "-"
                                      for v in variants) + " |")
    print("\nmean (estimate - truth, deg), same takes")
    print("| column | " + " | ".join(variants) + " |")
    print("|---" * (len(variants) + 1) + "|")
    for k in cols:
        print(f"| {k} | " + " | ".join(f"{np.mean(np.concatenate(pooled[v][k])):+.2f}" if k in pooled[v] else "-"
                                      for v in variants) + " |")
    fing = lambda v: rms(np.concatenate([d for k, ds in pooled[v].items() if k.split("_")[0] in FINGERS for d in ds]))
    print("| fingers pooled (all columns) | " + " | ".join(
        f"{fing(v):.2f}" if "glove" in v or v in ("as processed", "coupling on truth") else "-" for v in variants) + " |")


if __name__ == "__main__":
    main()
