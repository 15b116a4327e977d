"""Live angles take by take, as the wizard's plot showed them, against the simulator's truth.

For N simulated subjects drawn over the range people span (hand length 140-230 mm: a child to a large adult;
palm width 0.42-0.48 of it), every take of the session goes through `handcal.calibration.live.live_angles.live_trial_angles`
(`handcal angles --method live`): the estimator rests on the takes recorded before it, the static take
itself on nothing (no zero yet). Per take and angle: RMS error against the truth (degrees, the frames shown),
the largest step between consecutive frames (degrees; the truth's own largest step beside it: what the hand
moved), and the share of frames not shown (NaN: not seen, or judged untrustworthy). `--compare REV` runs the
same subjects through the code of a git revision (exported to a temporary folder, run in a subprocess) in the
same run, so before and after are measured on the same machine and subjects.

    .venv/bin/python benchmarks/live_takes.py [--subjects 6] [--seed 100] [--compare 4a2b7a8] [--all]

Targets (issue 21): every take, every angle shown: RMS <= 5 deg, no step above what the hand moved plus a few
degrees (STEP_MARGIN_DEG).
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RMS_TARGET_DEG = 5.0
STEP_MARGIN_DEG = 3.0          # a step may exceed the truth's largest step by this (noise, a marker returning)


def draw_subjects(n: int, seed: int) -> list[tuple[int, float, float]]:
    """[(seed, hand length mm, palm width mm)]: lengths spread evenly over 140-230 mm (shuffled), widths
    0.42-0.48 of the length."""
    rng = np.random.default_rng(seed)
    hl = np.linspace(140.0, 230.0, n) + rng.uniform(-5, 5, n) * (n > 1)
    hl = np.clip(hl, 140.0, 230.0)
    pw = hl * rng.uniform(0.42, 0.48, n)
    return [(seed + i, float(h), float(p)) for i, (h, p) in enumerate(zip(hl, pw))]


def measure(work: Path, subjects) -> dict:
    """{subject key: {take: {column: [rms, max step, truth max step, share NaN]}}}."""
    sys.path.insert(0, str(ROOT))
    from handcal.calibration.angles.angle_table import AngleTable
    from handcal.calibration.live.live_angles import live_trial_angles
    from handcal.devices.files.session_io import load_session
    from handcal.devices.simulator import VirtualSubject, simulate_session

    out = {}
    for seed, hl, pw in subjects:
        folder = work / f"s{seed}_{hl:.0f}"
        if not (folder / "session.json").exists():
            simulate_session(folder, seed=seed, subject=VirtualSubject(seed, hand_length_mm=hl, palm_width_mm=pw))
        s = load_session(folder)
        truth = Path(str(folder) + ".truth")
        res = {}
        for tr in s.trials:
            tab = live_trial_angles(s, tr)
            tv = AngleTable.read_csv(truth / f"{tr.name}.angles.csv")
            cols = {}
            for j, c in enumerate(tab.columns):
                v = tab.values[:, j]
                ref = tv.values[:, tv.columns.index(c)]
                d = v - ref
                ok = np.isfinite(d)
                dv = np.abs(np.diff(v))
                cols[c] = [float(np.sqrt(np.mean(d[ok] ** 2))) if ok.any() else None,
                           float(np.nanmax(dv)) if np.isfinite(dv).any() else None,
                           float(np.nanmax(np.abs(np.diff(ref)))), float(1.0 - ok.mean())]
            res[tr.name] = cols
        out[f"{seed} ({hl:.0f} mm)"] = res
    return out


def run_revision(rev: str, work: Path, subjects) -> dict:
    """measure() on the code of git revision `rev` (exported with git archive), in a subprocess."""
    tree = Path(tempfile.mkdtemp(prefix="live_takes_rev_"))
    arch = subprocess.run(["git", "-C", str(ROOT), "archive", rev], capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(tree)], input=arch, check=True)
    from _common import source_tree

    path, _ = source_tree(tree)
    code = (f"import sys, json; sys.path.insert(0, {path!r}); sys.path.insert(0, {str(ROOT / 'benchmarks')!r});"
            f"import live_takes as lt; lt.ROOT = __import__('pathlib').Path({str(tree)!r});"
            f"print(json.dumps(lt.measure(__import__('pathlib').Path({str(work)!r}), {subjects!r})))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tree,
                          env={"PYTHONPATH": path, "PATH": "/usr/bin:/bin", "QT_QPA_PLATFORM": "offscreen"})
    if proc.returncode != 0:
        raise RuntimeError(f"revision {rev}: {proc.stderr.strip()[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def summary(res: dict) -> dict:
    """{take: {column: (worst rms, worst step - truth step, worst NaN share)}} over subjects."""
    out = {}
    for subj in res.values():
        for take, cols in subj.items():
            t = out.setdefault(take, {})
            for c, (rms, step, tstep, nan) in cols.items():
                w = t.setdefault(c, [np.nan, np.nan, 0.0])
                if rms is not None:
                    w[0] = np.nanmax([w[0], rms])
                if step is not None:
                    w[1] = np.nanmax([w[1], step - tstep])
                w[2] = max(w[2], nan)
    return out


def count_misses(res: dict) -> tuple[int, int, int]:
    """(take x angle x subject cells with RMS > target, with a step > truth + margin, cells with a value)."""
    n_rms = n_step = n = 0
    for subj in res.values():
        for cols in subj.values():
            for rms, step, tstep, _ in cols.values():
                if rms is None:
                    continue
                n += 1
                n_rms += rms > RMS_TARGET_DEG
                n_step += step is not None and step > tstep + STEP_MARGIN_DEG
    return n_rms, n_step, n


def print_tables(runs: dict, show_all: bool) -> None:
    names = list(runs)
    sums = {k: summary(v) for k, v in runs.items()}
    takes = list(next(iter(sums.values())))
    print("\nper take and angle, worst over the subjects: RMS deg / largest step beyond the truth's deg / "
          "most frames not shown")
    head = "  ".join(f"{n:>22}" for n in names)
    for take in takes:
        print(f"\n{take}\n  {'angle':<20} {head}")
        cols = list(sums[names[-1]][take])
        for c in cols:
            cells = []
            bad = False
            for n in names:
                rms, step, nan = sums[n].get(take, {}).get(c, (np.nan, np.nan, 1.0))
                bad |= (rms > RMS_TARGET_DEG) or (step > STEP_MARGIN_DEG)
                cells.append(f"{rms:6.1f} /{step:6.1f} /{100 * nan:4.0f}%")
            if show_all or bad:
                print(f"  {c:<20} " + "  ".join(f"{x:>22}" for x in cells))
    print("\nper take, over every angle and subject: cells off target (RMS > 5 deg | step > truth + "
          f"{STEP_MARGIN_DEG:.0f} deg) / worst RMS / worst step beyond the truth / angle-subject cells not shown")
    print(f"  {'take':<20} " + "  ".join(f"{n:>34}" for n in names))
    for take in takes:
        cells = []
        for n in names:
            nr = ns = hid = 0
            wr = ws = 0.0
            for subj in runs[n].values():
                for rms, step, tstep, _nan in subj.get(take, {}).values():
                    if rms is None:
                        hid += 1
                        continue
                    nr += rms > RMS_TARGET_DEG
                    ns += step is not None and step > tstep + STEP_MARGIN_DEG
                    wr = max(wr, rms)
                    ws = max(ws, (step or 0.0) - tstep)
            cells.append(f"{nr:3d} | {ns:3d} / {wr:5.1f} / {ws:5.1f} / {hid:3d}")
        print(f"  {take:<20} " + "  ".join(f"{x:>34}" for x in cells))
    print("\nsummary: cells (take x angle x subject) off target")
    for n in names:
        r, s, tot = count_misses(runs[n])
        worst_rms = max((v[0] for t in sums[n].values() for v in t.values() if v[0] == v[0]), default=np.nan)
        worst_step = max((v[1] for t in sums[n].values() for v in t.values() if v[1] == v[1]), default=np.nan)
        print(f"  {n:<12} RMS > {RMS_TARGET_DEG:.0f} deg: {r} of {tot};  step > truth + {STEP_MARGIN_DEG:.0f} deg: "
              f"{s} of {tot};  worst RMS {worst_rms:.1f} deg, worst step beyond the truth {worst_step:.1f} deg")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", type=int, default=6)
    ap.add_argument("--seed", type=int, default=100)
    ap.add_argument("--compare", help="a git revision to measure beside this tree (e.g. the branch's base)")
    ap.add_argument("--all", action="store_true", help="every angle, not only those off target")
    ap.add_argument("--work", type=Path, help="keep the simulated sessions here (default: a temporary folder)")
    args = ap.parse_args()
    subjects = draw_subjects(args.subjects, args.seed)
    print("subjects (seed, hand length mm, palm width mm):",
          ", ".join(f"{s} {h:.0f}/{p:.0f}" for s, h, p in subjects))
    with tempfile.TemporaryDirectory() as tmp:
        work = args.work or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        runs = {}
        if args.compare:
            runs[f"before {args.compare}"] = run_revision(args.compare, work, subjects)
        runs["this tree"] = measure(work, subjects)
        print_tables(runs, args.all)


if __name__ == "__main__":
    main()
