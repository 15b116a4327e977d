"""Accuracy at both levels of skin and tracker disturbance, with and without labelling errors, per column.

Subjects over the hands labs calibrate (a child's 140 mm to a large adult's 230 mm), each simulated at the
nominal level (0.1 mm noise, small skin motion) and the noisy level (`handcal simulate --skin noisy`: 0.1-0.3 mm
noise, markers sliding across their joints and drifting 0.5-1.5 mm), each once clean and once with the
tracker swapping neighbouring labels about twice per take (`--label-swaps 2`). Every session is processed
by this tree and, with --before DIR, by a source tree DIR too (an export of an earlier commit: `git archive
COMMIT | tar -x -C DIR`), the same simulated data for both. RMS against the simulator's truth, degrees.

    .venv/bin/python benchmarks/accuracy_levels.py [--subjects 0:140 1:170 2:190 3:210 4:230]
                                                   [--swaps 2] [--levels nominal noisy] [--before DIR] [--jobs 1]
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
from _common import errors, map_jobs, read_angle_csv, run  # noqa: E402
from handcal.hand_model.digits import FINGERS  # noqa: E402

METHODS = ("reference", "ik", "glove")
DEFAULT_SUBJECTS = ("0:140", "1:170", "2:190", "3:210", "4:230")
# the targets: (label, method, digits, suffix or 'worst', nominal, noisy)
TARGETS = (("angles (fingers)", "reference", FINGERS, None, 0.8, 2.0),
           ("DIP", "reference", FINGERS, "_dip_fe", 1.2, None),
           ("worst column", "reference", FINGERS + ("thumb",), "worst", 1.5, 3.5),
           ("thumb", "reference", ("thumb",), None, 0.8, 2.0),
           ("IK fingers", "ik", FINGERS, None, None, None),
           ("glove fingers", "glove", FINGERS, None, 0.6, 1.4),
           ("glove thumb", "glove", ("thumb",), None, 0.8, 1.8))


def simulate(seed: int, hand: float, skin: str, swaps: float, work: Path) -> Path:
    session = work / f"s{seed}_{int(hand)}_{skin}_sw{int(swaps * 10)}"
    run("simulate", session, "--seed", seed, "--nominal", "--hand-length", hand, "--skin", skin,
        "--label-swaps", swaps)
    return session


def simulated_sessions(levels, subjects, work: Path, swaps: float = 0.0):
    """(level, subject "SEED:HAND_MM", session folder) of every level x subject, levels outer, each simulated
    into `work` (`simulate`) when its turn comes."""
    for lv in levels:
        for spec in subjects:
            seed, hand = int(spec.split(":")[0]), float(spec.split(":")[1])
            yield lv, spec, simulate(seed, hand, lv, swaps, work)


def evaluate(session: Path, tree: str | None, tag: str) -> dict:
    """{method: {column: errors (N,) deg}} of one session processed by `tree` (None: this one)."""
    truth_dir = Path(str(session) + ".truth")
    out_base = session.with_name(session.name + f".{tag}")
    run("process", session, "-o", out_base.with_name(out_base.name + ".cal"), root=tree)
    meta = json.loads((session / "session.json").read_text())
    out: dict[str, dict[str, list]] = {m: defaultdict(list) for m in METHODS}
    for method in ("reference", "ik"):
        adir = out_base.with_name(out_base.name + f".{method}")
        run("angles", session, "--method", method, "-o", adir, root=tree)
        for trial in meta["trials"]:
            if trial["kind"] == "static":
                continue
            tt, truth = read_angle_csv(truth_dir / f"{trial['name']}.angles.csv")
            et, est = read_angle_csv(adir / f"{trial['name']}.csv")
            for k, d in errors(et, est, tt, truth).items():
                out[method][k].append(d)
    cal = out_base.with_name(out_base.name + ".cal") / "calibration.json"
    for trial in meta["trials"]:
        if not trial.get("validation") or not trial.get("glove"):
            continue
        outcsv = out_base.with_name(out_base.name + f".{trial['name']}.glove.csv")
        run("apply", cal, session / trial["glove"], "-o", outcsv, root=tree)
        tt, truth = read_angle_csv(truth_dir / f"{trial['name']}.angles.csv")
        et, est = read_angle_csv(outcsv)
        for k, d in errors(et, est, tt, truth).items():
            out["glove"][k].append(d)
    return {m: {k: np.concatenate(v) for k, v in cols.items()} for m, cols in out.items()}


def _one(job):
    seed, hand, skin, swaps, work, trees = job
    session = simulate(seed, hand, skin, swaps, Path(work))
    return (seed, hand, skin, swaps), {tag: evaluate(session, tree, tag) for tag, tree in trees}


def rms(d) -> float:
    return float(np.sqrt(np.mean(d ** 2))) if d.size else float("nan")


def figure(cols: dict, digits, suffix) -> tuple[float, str]:
    """(RMS, what): pooled over the digits' columns (ending in suffix), or the worst column."""
    keep = {k: d for k, d in cols.items() if k.split("_")[0] in digits and d.size}
    if suffix == "worst":
        k = max(keep, key=lambda c: rms(keep[c]))
        return rms(keep[k]), k
    ds = [d for k, d in keep.items() if suffix is None or k.endswith(suffix)]
    return (rms(np.concatenate(ds)) if ds else float("nan")), ""


def pool(results, tag, skin, swaps):
    merged = {m: defaultdict(list) for m in METHODS}
    for (_seed, _hand, sk, sw), by_tag in results:
        if sk == skin and sw == swaps:
            for m, cols in by_tag[tag].items():
                for k, d in cols.items():
                    merged[m][k].append(d)
    return {m: {k: np.concatenate(v) for k, v in cols.items()} for m, cols in merged.items()}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", nargs="+", default=list(DEFAULT_SUBJECTS), metavar="SEED:HAND_MM")
    ap.add_argument("--swaps", type=float, default=2.0, help="label swaps per take in the swapped runs (0: none)")
    ap.add_argument("--levels", nargs="+", default=["nominal", "noisy"], choices=("nominal", "noisy"))
    ap.add_argument("--before", default=None, metavar="DIR", help="also process with this source tree")
    ap.add_argument("--jobs", type=int, default=1)
    args = ap.parse_args()
    subjects = [(int(s.split(":")[0]), float(s.split(":")[1])) for s in args.subjects]
    trees = [("after", None)] + ([("before", str(Path(args.before).resolve()))] if args.before else [])
    swaps = [0.0] + ([args.swaps] if args.swaps > 0 else [])
    t0 = time.time()
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        jobs = [(s, h, lv, sw, tmp, trees) for lv in args.levels for sw in swaps for s, h in subjects]
        results = map_jobs(_one, jobs, args.jobs)
    print(f"subjects (seed:hand mm) {' '.join(args.subjects)}, nominal deviations, coupling wide, occlusion 2 %; "
          f"{len(jobs)} sessions in {time.time() - t0:.0f} s, load average {load0:.1f} -> {os.getloadavg()[0]:.1f} "
          f"on {os.cpu_count()} cores")
    tags = [t for t, _ in trees]
    pooled = {(tag, lv, sw): pool(results, tag, lv, sw) for tag in tags for lv in args.levels for sw in swaps}
    print("\n### Targets (RMS deg, pooled over the subjects)\n")
    head = "| figure | target nominal / noisy | " + " | ".join(
        f"{tag} {lv}{' swaps' if sw else ''}" for tag in tags for lv in args.levels for sw in swaps) + " |"
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for label, m, digits, suf, tn, tz in TARGETS:
        cells = []
        for tag in tags:
            for lv in args.levels:
                for sw in swaps:
                    v, what = figure(pooled[(tag, lv, sw)][m], digits, suf)
                    cells.append(f"{v:.2f}" + (f" ({what})" if what else ""))
        tgt = f"{tn if tn is not None else '-'} / {tz if tz is not None else '-'}"
        print(f"| {label} ({m}) | {tgt} | " + " | ".join(cells) + " |")
    if len(swaps) > 1:
        print("\n### With swaps minus without (same subjects, same takes), RMS deg; target: every figure within 0.2\n")
        for tag in tags:
            for lv in args.levels:
                worst = ("-", 0.0)
                for m in METHODS:
                    a, b = pooled[(tag, lv, swaps[1])][m], pooled[(tag, lv, 0.0)][m]
                    for k in b:
                        if k in a and a[k].size and b[k].size:
                            dd = rms(a[k]) - rms(b[k])
                            if abs(dd) > abs(worst[1]):
                                worst = (f"{m} {k}", dd)
                figs = []
                for label, m, digits, suf, *_ in TARGETS:
                    figs.append(f"{label} {figure(pooled[(tag, lv, swaps[1])][m], digits, suf)[0] - figure(pooled[(tag, lv, 0.0)][m], digits, suf)[0]:+.2f}")
                print(f"- {tag}, {lv}: " + ", ".join(figs) + f"; worst column {worst[0]} {worst[1]:+.2f}")
    print("\n### Per column (RMS deg): reference / IK / glove\n")
    for sw in swaps:
        combos = [(tag, lv) for lv in args.levels for tag in tags]
        print(f"\n{'with' if sw else 'without'} label swaps\n")
        head = "| column | " + " | ".join(f"{tag} {lv}" for tag, lv in combos) + " |"
        print(head)
        print("|" + "---|" * (len(combos) + 1))
        cols = sorted({k for c in pooled.values() for k in c["reference"]})
        for k in cols:
            cells = []
            for tag, lv in combos:
                p = pooled[(tag, lv, sw)]
                cells.append(" / ".join(f"{rms(p[m][k]):.2f}" if k in p[m] and p[m][k].size else "-" for m in METHODS))
            print(f"| {k} | " + " | ".join(cells) + " |")
    print("\n### Per subject (reference fingers / reference thumb / glove fingers / glove thumb, RMS deg)\n")
    for (seed, hand, lv, sw), by_tag in results:
        for tag in tags:
            e = by_tag[tag]
            v = [figure(e["reference"], FINGERS, None)[0], figure(e["reference"], ("thumb",), None)[0],
                 figure(e["glove"], FINGERS, None)[0], figure(e["glove"], ("thumb",), None)[0]]
            print(f"- seed {seed}, {hand:.0f} mm, {lv}, swaps {sw:g}, {tag}: " + " / ".join(f"{x:.2f}" for x in v))


if __name__ == "__main__":
    main()
