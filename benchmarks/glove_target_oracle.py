"""Which part of the reference angles' error the glove inherits: the glove fitted on targets with a part of it taken out.

A diagnosis, not an estimator: the parts are computed with the simulator's truth. Each subject is simulated once per
level (no label swaps) and processed once per mode (`process_session`, defaults, validated against the reference); in
every glove fit (`fit_glove`, the lag and the warm-up drift as the session reads them) each calibration take's target
columns have a part of their error e = reference - truth taken out:
- `none`: nothing (the shipped fit);
- `offsets`: per column, e = a_take + b1 y + b2 y^2 (y the true angle; one b1, b2 over the takes) fitted over the takes,
  and a_take - mean(a_take) taken out: the takes' offsets relative to each other after an error shared by the takes as
  a function of the angle; what a per-take nuisance of the glove fit (`fit_sensor(target_drift=True)`) could remove;
- `offsets0`: all of a_take (their mean too: no session can tell that from the curve's level);
- `angle`: the shared b1 y + b2 y^2 only;
- `mean`: each take's mean error (which holds the takes' mean angle times any gain error);
- `truth`: all of it (the glove calibrated on the true angles).
Printed per level: the glove's RMS against the truth (deg) over the validation takes, the fingers (and the fingers
without the DIPs, which come from the PIPs through the coupling) and the thumb, pooled over the subjects.

    .venv/bin/python benchmarks/glove_target_oracle.py [--subjects 5:150 6:200 7:170 8:220] [--levels nominal noisy]
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import errors, read_angle_csv  # noqa: E402
from accuracy_levels import simulate  # noqa: E402

MODES = ("none", "offsets", "offsets0", "angle", "mean", "truth")


def part_out(pairs, truth_dir: Path, mode: str) -> list:
    """The pairs [(take, GloveData, AngleTable)] with the part `mode` of each target column's error taken out."""
    if mode == "none":
        return list(pairs)
    truths = []
    for name, _, tab in pairs:
        tt, tr = read_angle_csv(truth_dir / f"{name}.angles.csv")
        truths.append({c: np.interp(tab.time_s, tt, tr[c]) for c in tab.columns if c in tr})
    values = [np.array(tab.values, dtype=float) for _, _, tab in pairs]
    for j, c in enumerate(pairs[0][2].columns):
        if any(c not in tr for tr in truths):
            continue
        es = [v[:, j] - tr[c] for v, tr in zip(values, truths)]
        if mode == "truth":
            parts = es
        elif mode == "mean":
            parts = [np.full(e.size, np.nanmean(e)) for e in es]
        else:
            oks = [np.isfinite(e) for e in es]
            E = np.concatenate([e[ok] for e, ok in zip(es, oks)])
            Y = np.concatenate([tr[c][ok] for tr, ok in zip(truths, oks)])
            K = np.concatenate([np.full(ok.sum(), k) for k, ok in enumerate(oks)])
            A = np.column_stack([(K == k).astype(float) for k in range(len(es))] + [Y, Y * Y])
            coef = np.linalg.lstsq(A, E, rcond=None)[0]
            a, b1, b2 = coef[:len(es)], coef[-2], coef[-1]
            if mode == "offsets":
                parts = [np.full(e.size, a[k] - a.mean()) for k, e in enumerate(es)]
            elif mode == "offsets0":
                parts = [np.full(e.size, a[k]) for k, e in enumerate(es)]
            else:
                parts = [b1 * tr[c] + b2 * tr[c] ** 2 for tr in truths]
        for v, p in zip(values, parts):
            v[:, j] -= p
    return [(n, g, dataclasses.replace(tab, values=v)) for (n, g, tab), v in zip(pairs, values)]


def evaluate(session_dir: Path, mode: str) -> dict:
    """{column: errors (n,) deg} of the glove against the truth on the validation takes, fitted in `mode`."""
    import handcal.calibration.glove.fit as glove_fit
    from handcal.calibration.glove.apply import apply_calibration
    from handcal.calibration.pipeline import ProcessOptions, process_session
    from handcal.devices.files.session_io import load_session, load_trial_glove

    truth_dir = Path(str(session_dir) + ".truth")
    shipped = glove_fit.fit_glove

    def fit(pairs, lag_s, **kw):
        return shipped(part_out(pairs, truth_dir, mode), lag_s, **kw)

    glove_fit.fit_glove = fit          # process_session imports fit_glove when it runs
    try:
        result = process_session(session_dir, ProcessOptions(validate_against="reference"))
    finally:
        glove_fit.fit_glove = shipped
    session = load_session(session_dir)
    out: dict[str, list] = {}
    for t in session.trials:
        if t.validation and t.glove:
            table, _ = apply_calibration(result.calibration, load_trial_glove(session, t), source=t.name)
            tt, truth = read_angle_csv(truth_dir / f"{t.name}.angles.csv")
            for c, d in errors(table.time_s, {c: table.column(c) for c in table.columns}, tt, truth).items():
                out.setdefault(c, []).append(d)
    return {c: np.concatenate(v) for c, v in out.items()}


def rms(errs: list, keep) -> float:
    d = np.concatenate([v for e in errs for c, v in e.items() if keep(c)])
    return float(np.sqrt(np.mean(d * d)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", nargs="+", default=["5:150", "6:200", "7:170", "8:220"], metavar="SEED:HAND_MM")
    ap.add_argument("--levels", nargs="+", default=["nominal", "noisy"], choices=("nominal", "noisy"))
    ap.add_argument("--modes", nargs="+", default=list(MODES), choices=MODES)
    args = ap.parse_args()
    t0 = time.perf_counter()
    print(f"# {time.strftime('%Y-%m-%d %H:%M')} load average {os.getloadavg()[0]:.2f}; subjects {' '.join(args.subjects)}")
    with tempfile.TemporaryDirectory(prefix="glove_oracle_") as work:
        for lv in args.levels:
            res = {m: [] for m in args.modes}
            for spec in args.subjects:
                seed, hand = int(spec.split(":")[0]), float(spec.split(":")[1])
                session = simulate(seed, hand, lv, 0.0, Path(work))
                for m in args.modes:
                    res[m].append(evaluate(session, m))
            print(f"\n## {lv}: glove RMS against the truth (deg), pooled over {len(args.subjects)} subjects")
            print("| part taken out | fingers | fingers without DIP | thumb |\n|---|---|---|---|")
            for m in args.modes:
                print(f"| {m} | {rms(res[m], lambda c: not c.startswith('thumb')):.2f} | "
                      f"{rms(res[m], lambda c: not c.startswith('thumb') and not c.endswith('_dip_fe')):.2f} | "
                      f"{rms(res[m], lambda c: c.startswith('thumb')):.2f} |")
    print(f"\n# {time.perf_counter() - t0:.0f} s; load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
