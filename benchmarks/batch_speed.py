"""Wall time of `handcal batch` on a 9-session study: parallel against the same sessions one after another,
and an unchanged rerun against the first run.

    .venv/bin/python benchmarks/batch_speed.py [--sessions 9] [--jobs 2] [--scale 1.0] [--repeat 1]

The study: `--sessions` simulated sessions (seeds 1…, the simulator's default protocol, trial durations
x`--scale`) in `<subject>/visit1` folders. Measured in one run, each in a fresh process (start-up included):
- `loop`: `handcal process` on each session, one after another (the shell loop a study needs without batch);
- `jobs1`: `handcal batch --jobs 1` (the same work in one process, one session after another);
- `jobsN`: `handcal batch --jobs N` into a new folder;
- `rerun`: `handcal batch --jobs N` again on the unchanged study (nothing to redo).
The three first are interleaved repeat by repeat so they see the same load; the machine's load average (1 min)
is printed beside each figure, since the machine may be shared. Targets (issue #25): jobsN <= 0.65 x loop
on 2 cores; rerun <= 0.2 x jobsN.
"""
from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import ROOT  # noqa: E402


CPU = [0.0]            # CPU seconds (user + sys) of the children run so far


def _cli(*args) -> float:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "handcal.app.cli.main", *map(str, args)], capture_output=True, text=True,
                          cwd=ROOT)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    CPU[0] += (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode != 0:
        raise RuntimeError(f"handcal {' '.join(map(str, args))} failed ({proc.returncode}): {proc.stderr.strip()}")
    return wall


def make_study(root: Path, n: int, scale: float) -> list[Path]:
    from handcal.devices.simulator import VirtualSubject, simulate_session

    sessions = []
    for seed in range(1, n + 1):
        folder = root / f"S{seed:02d}" / "visit1"
        simulate_session(folder, seed=seed, subject=VirtualSubject(seed), duration_scale=scale)
        shutil.rmtree(Path(str(folder) + ".truth"))          # a study holds sessions only
        sessions.append(folder)
    return sessions


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sessions", type=int, default=9)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=1)
    a = ap.parse_args(argv)
    cores = len(os.sched_getaffinity(0))
    with tempfile.TemporaryDirectory(prefix="handcal-batch-bench-") as tmp:
        tmp = Path(tmp)
        sessions = make_study(tmp / "study", a.sessions, a.scale)
        _cli("process", sessions[0], "-o", tmp / "warm")          # bytecode caches, as an installed handcal has them
        print(f"{a.sessions} sessions (trial durations x{a.scale:g}), {cores} cores available, batch --jobs {a.jobs}")
        figures = {k: [] for k in ("loop", "jobs1", "jobsN", "rerun")}
        for r in range(a.repeat):
            for key in ("loop", "jobs1", "jobsN"):
                load = os.getloadavg()[0]
                cpu0 = CPU[0]
                out = tmp / f"{key}{r}"
                if key == "loop":
                    wall = sum(_cli("process", s, "-o", out / s.relative_to(tmp / "study")) for s in sessions)
                elif key == "jobs1":
                    wall = _cli("batch", tmp / "study", "-o", out, "--jobs", 1)
                else:
                    wall = _cli("batch", tmp / "study", "-o", out, "--jobs", a.jobs)
                cpu = CPU[0] - cpu0
                if key == "jobsN":
                    figures["rerun"].append((_cli("batch", tmp / "study", "-o", out, "--jobs", a.jobs),
                                             os.getloadavg()[0]))
                figures[key].append((wall, load))
                print(f"  repeat {r + 1}: {key:<6} {wall:7.1f} s wall, {cpu:6.1f} s CPU ({cpu / wall:.2f} cores busy; "
                      f"load average {load:.1f} at its start)", flush=True)
                shutil.rmtree(out)
        best = {k: min(v) for k, v in figures.items()}
        print(f"loop of handcal process : {best['loop'][0]:6.1f} s  (load {best['loop'][1]:.1f})")
        print(f"batch --jobs 1          : {best['jobs1'][0]:6.1f} s  (load {best['jobs1'][1]:.1f})")
        print(f"batch --jobs {a.jobs:<11}: {best['jobsN'][0]:6.1f} s  (load {best['jobsN'][1]:.1f})  "
              f"= {best['jobsN'][0] / best['loop'][0]:.2f} x the loop, {best['jobsN'][0] / best['jobs1'][0]:.2f} x "
              f"--jobs 1 (target <= 0.65 x the loop)")
        print(f"unchanged rerun         : {best['rerun'][0]:6.1f} s  (load {best['rerun'][1]:.1f})  "
              f"= {best['rerun'][0] / best['jobsN'][0]:.3f} x the first run (target <= 0.2)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
