"""The joint fit over time (`handcal.calibration.angles.best_angles`) against the reference method, both levels.

The subjects of `accuracy_levels.py` (a child's 140 mm to a large adult's 230 mm), each simulated at the
nominal and the noisy level without label swaps; every session is personalised once, its reference angles
computed by `trial_angles` (the NaN contract applied) and the same trials by the joint fit (each variant of
--variants). RMS of estimate − truth (degrees) over every
non-static take, pooled over the subjects, per column; the time of each method.
Variants: "best" the method (the joint fit with the DIP-PIP coupling prior; the fingers' PIP and DIP from it),
"alldigits" every chain angle of every digit from it (MCP f-e, the thumb), "nocoupling" the joint fit alone, "couplingonly" the coupling prior on the per-frame chain (no drift, the chain's constants
fixed): what each part brings, "undamped" the method's Gauss-Newton without its line search and at 15
iterations (as before 2026-12-24), "nogain" the method with the coupling curve's gain fixed at 1 (before its refit;
"couplingonly" and "undamped" fix it too), "nomcp" the method with the fingers' PIP and DIP refitted only
(refit (1, 2), the default until 2026-12-24), "mcpmoves" the fingers' MCP f-e refitted only in the takes that
move it (mcp_fe, flexion). --glove: also the glove calibrated by `handcal process` on the reference
angles and with `--fingers best`, applied to the validation takes.

    .venv/bin/python benchmarks/best_angles_levels.py [--subjects 0:140 1:170 2:190 3:210 4:230]
                                                      [--levels nominal noisy] [--variants best nocoupling couplingonly] [--jobs 1] [--glove]
                                                      [--before DIR]
--before DIR: also the method `best` of the source tree DIR (`git archive COMMIT | tar -x -C DIR`), run in a
process of its own on the same simulated sessions ("best (before)"; its time is its session_best_angles alone).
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
from _common import errors, map_jobs, read_angle_csv, run  # noqa: E402
from accuracy_levels import DEFAULT_SUBJECTS, rms, simulate  # noqa: E402
from handcal.hand_model.digits import FINGERS  # noqa: E402

# name: (session_best_angles keywords); "best": the method (joint fit + the coupling prior: the fingers' PIP
# and DIP); "alldigits": every chain angle of every digit (MCP f-e and the thumb too) from the joint fit;
# "nocoupling": the joint fit alone; "couplingonly": the coupling prior on the per-frame angles (no drift, the
# chain constants fixed): what each part brings; "undamped": the method with the Gauss-Newton of before
# 2026-12-24 (no line search, 15 iterations); "nogain": the method with the coupling curve's gain fixed at 1 (as
# before its refit, 2026-12-24; "couplingonly" and "undamped" fix it too); "nomcp": the method with the fingers'
# PIP and DIP refitted only, their MCP f-e the reference's (refit (1, 2), the default until 2026-12-24)
VARIANTS = {"best": {},
            "alldigits": {"digits": ("index", "middle", "ring", "little", "thumb"), "refit": (0, 1, 2)},
            "nocoupling": {"use_coupling": False},
            "couplingonly": {"fit": ("drift_sd_mm", 1e-4, "global_sd", (1e-4,) * 6)},
            "undamped": {"fit": ("line_search", False, "max_iter", 15)},
            "nogain": {"fit": ()},
            "nomcp": {"refit": (1, 2)},
            "mcpmoves": {}}
# "mcpmoves": the fingers' MCP f-e refitted only in the takes that move it (MCP_MOVES), the others' PIP and DIP
# alone; the fits are the same whichever angles a take keeps, so it is read from the "best" and "nomcp" tables
MCP_MOVES = ("mcp_fe", "flexion")


def _kw(v):
    from handcal.calibration.angles.drift_fit import DriftChainFit

    kw = dict(VARIANTS[v])
    if "fit" in kw:
        a = kw["fit"]
        kw["fit"] = DriftChainFit(**dict(zip(a[::2], a[1::2])))
    return kw


def _errors(tables: dict, session: Path) -> dict:
    truth = Path(str(session) + ".truth")
    out = defaultdict(list)
    for name, t in tables.items():
        if name.startswith("static"):
            continue
        tt, tr = read_angle_csv(truth / f"{name}.angles.csv")
        est = {c: t.values[:, i] for i, c in enumerate(t.columns)}
        for k, d in errors(t.time_s, est, tt, tr).items():
            out[k].append(d)
    return {k: np.concatenate(v) for k, v in out.items()}


GLOVE_RUNS = {"glove on reference": ("reference", "reference"), "glove on best": ("best", "reference")}


def _glove(session: Path, fingers: str, thumb: str, tag: str) -> dict:
    """{column: errors} of the glove calibrated by `handcal process --fingers F --thumb T`, on the validation takes."""
    import json

    truth = Path(str(session) + ".truth")
    cal = session.with_name(session.name + f".{tag}.cal")
    run("process", session, "-o", cal, "--fingers", fingers, "--thumb", thumb)
    meta = json.loads((session / "session.json").read_text())
    out = defaultdict(list)
    for trial in meta["trials"]:
        if not trial.get("validation") or not trial.get("glove"):
            continue
        csv = session.with_name(session.name + f".{tag}.{trial['name']}.glove.csv")
        run("apply", cal / "calibration.json", session / trial["glove"], "-o", csv)
        tt, tr = read_angle_csv(truth / f"{trial['name']}.angles.csv")
        et, est = read_angle_csv(csv)
        for k, d in errors(et, est, tt, tr).items():
            out[k].append(d)
    return {k: np.concatenate(v) for k, v in out.items()}


# `best` by an earlier source tree (--before): the same session, personalised and read as `_one` does here
BEFORE_SCRIPT = """
import json, sys, time
from pathlib import Path
import numpy as np
from handcal.calibration.angles.best_angles import session_best_angles
from handcal.calibration.angles.session_angles import trial_angles
from handcal.calibration.personalised.personalise import personalise
from handcal.devices.files.session_io import load_session
s = load_session(Path(sys.argv[1]))
pers = personalise(s)
ref = trial_angles(s, "reference", personalised=pers)
t0 = time.perf_counter()
best = session_best_angles(s, pers, ref)
dt = time.perf_counter() - t0
out = Path(sys.argv[2])
out.mkdir(parents=True, exist_ok=True)
for name, t in best.items():
    np.savez(out / (name + ".npz"), time_s=t.time_s, values=t.values, columns=np.array(t.columns))
print(json.dumps({"seconds": dt}))
"""


class _Table:
    def __init__(self, path):
        d = np.load(path)
        self.time_s, self.values, self.columns = d["time_s"], d["values"], [str(c) for c in d["columns"]]


def _before(session: Path, tree: str) -> tuple[dict, float]:
    """({column: errors}, seconds of session_best_angles) of the method `best` of the source tree `tree`."""
    import json
    import subprocess

    from _common import source_tree

    path, _ = source_tree(tree)
    out = session.with_name(session.name + ".before_best")
    proc = subprocess.run([sys.executable, "-c", BEFORE_SCRIPT, str(session), str(out)], capture_output=True,
                          text=True, cwd=tree, env={**os.environ, "PYTHONPATH": path})
    if proc.returncode != 0:
        raise RuntimeError(f"best of {tree} failed: {proc.stderr.strip()[-2000:]}")
    secs = json.loads(proc.stdout.strip().splitlines()[-1])["seconds"]
    return _errors({p.stem: _Table(p) for p in sorted(out.glob("*.npz"))}, session), secs


def _one(job):
    seed, hand, level, work, variants, glove, before = job
    from handcal.calibration.angles.best_angles import session_best_angles
    from handcal.calibration.angles.session_angles import trial_angles
    from handcal.calibration.personalised.personalise import personalise
    from handcal.devices.files.session_io import load_session

    session = simulate(seed, hand, level, 0.0, Path(work))
    s = load_session(session)
    t0 = time.perf_counter()
    pers = personalise(s)
    t1 = time.perf_counter()
    ref = trial_angles(s, "reference", personalised=pers)
    t2 = time.perf_counter()
    res = {"reference": (_errors(ref, session), t2 - t0)}
    tables = {}
    for v in sorted(variants, key=lambda v: v == "mcpmoves"):
        t3 = time.perf_counter()
        if v == "mcpmoves":
            for w in ("best", "nomcp"):
                tables[w] = tables[w] if w in tables else session_best_angles(s, pers, ref, **_kw(w))
            tables[v] = {n: tables["best" if s.trial(n).kind in MCP_MOVES else "nomcp"][n] for n in ref}
        else:
            tables[v] = session_best_angles(s, pers, ref, **_kw(v))
        res[v] = (_errors(tables[v], session), time.perf_counter() - t3)
    if before:
        res["best (before)"] = _before(session, before)
    if glove:
        for i, (name, (fingers, thumb)) in enumerate(GLOVE_RUNS.items()):
            t3 = time.perf_counter()
            res[name] = (_glove(session, fingers, thumb, f"g{i}"), time.perf_counter() - t3)
    return (seed, hand, level), res, t1 - t0


def pooled(results, level, method):
    cols = defaultdict(list)
    for (_seed, _hand, lv), res, _ in results:
        if lv == level:
            for k, d in res[method][0].items():
                cols[k].append(d)
    return {k: np.concatenate(v) for k, v in cols.items()}


def group(cols, digits):
    ds = [d for k, d in cols.items() if k.split("_")[0] in digits]
    return rms(np.concatenate(ds)) if ds else float("nan")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", nargs="+", default=list(DEFAULT_SUBJECTS), metavar="SEED:HAND_MM")
    ap.add_argument("--levels", nargs="+", default=["nominal", "noisy"], choices=("nominal", "noisy"))
    ap.add_argument("--variants", nargs="+", default=["best", "couplingonly"], choices=tuple(VARIANTS))
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--glove", action="store_true", help="also the glove calibrated on each (handcal process)")
    ap.add_argument("--before", default=None, metavar="DIR",
                    help="also `best` by this source tree (an export of an earlier commit), on the same sessions")
    args = ap.parse_args()
    subjects = [(int(s.split(":")[0]), float(s.split(":")[1])) for s in args.subjects]
    t0, load0 = time.time(), os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        before = str(Path(args.before).resolve()) if args.before else None
        jobs = [(s, h, lv, tmp, args.variants, args.glove, before) for lv in args.levels for s, h in subjects]
        results = map_jobs(_one, jobs, args.jobs)
    print(f"subjects (seed:hand mm) {' '.join(args.subjects)}, no label swaps; {len(jobs)} sessions in "
          f"{time.time() - t0:.0f} s, load average {load0:.1f} -> {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    methods = (["reference"] + list(args.variants) + (["best (before)"] if args.before else [])
               + (list(GLOVE_RUNS) if args.glove else []))
    print("\n### Pooled (RMS deg) and time (s per session: reference = personalise + trial_angles; "
          "joint fit = its own time on top)\n")
    print("| level | " + " | ".join(f"{m} fingers | {m} thumb | {m} s" for m in methods) + " |")
    print("|" + "---|" * (1 + 3 * len(methods)))
    for lv in args.levels:
        cells = []
        for m in methods:
            p = pooled(results, lv, m)
            secs = np.mean([res[m][1] for (_, _, l), res, _ in results if l == lv])
            cells += [f"{group(p, FINGERS):.2f}", f"{group(p, ('thumb',)):.2f}", f"{secs:.1f}"]
        print(f"| {lv} | " + " | ".join(cells) + " |")
    print("\n### Per column (RMS deg): " + " / ".join(methods) + "\n")
    print("| column | " + " | ".join(args.levels) + " |")
    print("|" + "---|" * (1 + len(args.levels)))
    pools = {(lv, m): pooled(results, lv, m) for lv in args.levels for m in methods}
    for k in sorted({k for p in pools.values() for k in p}):
        print(f"| {k} | " + " | ".join(" / ".join(f"{rms(pools[(lv, m)][k]):.2f}" if k in pools[(lv, m)] else "-"
                                                  for m in methods)
                                     for lv in args.levels) + " |")
    print("\n### Per subject (fingers / thumb, RMS deg): " + ", ".join(methods) + "\n")
    for (seed, hand, lv), res, _ in results:
        print(f"- seed {seed}, {hand:.0f} mm, {lv}: " + ", ".join(
            f"{group(res[m][0], FINGERS):.2f} / {group(res[m][0], ('thumb',)):.2f}" for m in methods))


if __name__ == "__main__":
    main()
