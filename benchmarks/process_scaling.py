"""Wall time of `handcal process` (start-up included) on the issue-10 session and on one 10x longer.

    .venv/bin/python benchmarks/process_scaling.py [--repeat 5] [--compare OTHER_CHECKOUT]

The session: 165 s at 60 Hz in 16 trials, the wizard protocol's kinds (static 10 s, the others 11 s)
plus two more `flexion` and one more `abad` calibration trial (11 s each), and four `flexion` (9 s) and
two `abad` (10 s) validation trials (`PLAN`, simulator seed 3); then the same plan with every duration
x10. Each figure is the best of --repeat runs of the CLI in a fresh process (the machine may be shared:
the best run is the one least disturbed). --compare runs another checkout's `handcal` (e.g. a worktree
of the commit before a change; same virtualenv) on the same session folders, interleaved run by run
with this one, so both figures see the same load. CPU time (user + sys of the child) is printed too.
Python writes its bytecode caches as a user's install would (PYTHONDONTWRITEBYTECODE is dropped), and
one untimed run per checkout warms them.
"""
from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import ROOT  # noqa: E402
from handcal.core.trial_kinds import TRIAL_KINDS  # noqa: E402

PLAN = ((("static", "static", False, 10.0),)
        + tuple((k, k, False, 11.0) for k in TRIAL_KINDS[1:])
        + (("flexion_2", "flexion", False, 11.0), ("flexion_3", "flexion", False, 11.0),
           ("abad_2", "abad", False, 11.0))
        + tuple((f"flexion_v{i}", "flexion", True, 9.0) for i in range(1, 5))
        + tuple((f"abad_v{i}", "abad", True, 10.0) for i in (1, 2)))
SEED = 3


def make_session(folder: Path, scale: float) -> None:
    from handcal.devices.simulator.session import simulate_session

    simulate_session(folder, seed=SEED, plan=PLAN, duration_scale=scale)


def run_process(root: Path, session: Path, out: Path) -> tuple[float, float]:
    """(wall s, child CPU s) of one `handcal process` from checkout `root`."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "handcal.app.cli.main", "process", str(session), "-o", str(out)],
                          capture_output=True, text=True, cwd=root, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"handcal process ({root}) failed ({proc.returncode}): {proc.stderr.strip()}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="runs per figure (best kept; default 5)")
    ap.add_argument("--repeat-x10", type=int, default=2, help="runs of the 10x session (default 2)")
    ap.add_argument("--compare", type=Path, default=None, help="another checkout to time side by side")
    args = ap.parse_args(argv)
    roots = {"this": ROOT} | ({"compare": args.compare.resolve()} if args.compare else {})
    with tempfile.TemporaryDirectory() as tmp:
        best = {}
        for scale, reps in ((1.0, args.repeat), (10.0, args.repeat_x10)):
            s = Path(tmp) / f"scale{scale:g}"
            make_session(s, scale)
            if scale == 1.0:
                for name, root in roots.items():       # warm the bytecode caches (untimed)
                    run_process(root, s, Path(tmp) / f"warm-{name}")
            for i in range(reps):
                for name, root in roots.items():
                    w, c = run_process(root, s, Path(tmp) / f"out-{name}-{scale:g}-{i}")
                    old = best.get((name, scale), (float("inf"), float("inf")))
                    best[(name, scale)] = (min(old[0], w), min(old[1], c))
        dur = sum(d for *_, d in PLAN)
        print(f"session: {len(PLAN)} trials, {dur:g} s at 60 Hz (x10: {10 * dur:g} s); best of {args.repeat} "
              f"(x10: {args.repeat_x10}); {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f}")
        for name, root in roots.items():
            (w1, c1), (w10, c10) = best[(name, 1.0)], best[(name, 10.0)]
            print(f"{name} ({root}): x1 {w1:.2f} s wall ({c1:.2f} s CPU), x10 {w10:.2f} s wall ({c10:.2f} s CPU), "
                  f"ratio {w10 / w1:.1f}; targets x1 <= 3 s {'OK' if w1 <= 3 else 'MISSED'}, "
                  f"x10 <= 10 x (x1) {'OK' if w10 <= 10 * w1 else 'MISSED'}")


if __name__ == "__main__":
    main()
