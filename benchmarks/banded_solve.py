"""The IK smoother's banded solve: `ik_robust.solve_pentadiagonal` (numpy, block cyclic reduction) against
`scipy.linalg.solveh_banded` (LAPACK pbtrf/pbtrs, symmetric positive definite banded), on the systems the
session finger IK builds.

How it is called: `ik_robust._smooth` makes ONE system per trial, all the trial's fingers one after the other
(M = 4 fingers x N frames; `estimate_finger`, one finger, M = N), so there are not many small systems but one
per trial. The systems timed here are the ones the IK of a simulated session builds (captured from
`_smooth`, `smoothing_system`), cut or repeated along time to N = 200 ... 20,000 frames. Both solvers get the
same system; solveh_banded's time includes packing its (3, M) band array (what a caller would have to do), and
is also shown with check_finite=False. Every size is timed with both interleaved (A B B A ...), best of the
repeats. Printed: the time of each, their ratio, the max |difference| of the solutions (rad) and relative to
max |x|.

Then the whole session: the sum over its trials of both, against the one-off cost of `import scipy.linalg` in
a fresh process (the processing path, `handcal process` and `handcal angles`, imports no scipy module), timed
in fresh interpreters, interleaved with a baseline that imports only numpy and the IK module; and
`handcal angles SESSION --method ik` end to end in a fresh process with either solver (solveh_banded patched
into `ik_robust` for the run, its import included), interleaved.

Run: .venv/bin/python benchmarks/banded_solve.py [--seed 0] [--repeats 7]
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common  # noqa: E402  (benchmarks/_common.py, beside this script)

SIZES = (200, 600, 1200, 2400, 4800, 9600, 19200)


def captured_series(seed: int):
    """[(y (4, N), var (4, N), fin (4, N), accel_sd)] of every `_smooth` call of the session finger IK of a
    simulated session (one per non-static trial)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from ik_throughput import session_ik, session_inputs

    from handcal.calibration.angles import ik_robust

    calls = []
    original = ik_robust._smooth

    def spy(y, var, fin, accel_sd):
        calls.append((y.copy(), var.copy(), fin.copy(), float(accel_sd)))
        return original(y, var, fin, accel_sd)

    with tempfile.TemporaryDirectory() as tmp:
        pers, zero, trials = session_inputs(seed, Path(tmp))
    ik_robust._smooth = spy
    try:
        session_ik(pers, zero, trials)
    finally:
        ik_robust._smooth = original
    return calls


def resized(series, n: int):
    """The series (y, var, fin) cut or repeated along time to n frames."""
    reps = -(-n // series[0].shape[-1])
    return tuple(np.tile(a, (1, reps))[:, :n] for a in series)


def solvers():
    from scipy.linalg import solveh_banded

    from handcal.calibration.angles.ik_robust import solve_pentadiagonal

    def scipy_solve(d0, d1, d2, b, check_finite=True):
        m = d0.size
        ab = np.zeros((3, m))
        ab[2], ab[1, 1:], ab[0, 2:] = d0, d1, d2
        return solveh_banded(ab, b, overwrite_ab=True, check_finite=check_finite)

    return {"numpy (ours)": solve_pentadiagonal,
            "solveh_banded": scipy_solve,
            "solveh_banded, check_finite=False": lambda *a: scipy_solve(*a, check_finite=False)}


def time_all(systems, repeats: int) -> dict:
    """{solver: best total seconds over `systems`}, the solvers interleaved (order reversed every repeat)."""
    fns = solvers()
    names = list(fns)
    best = {k: np.inf for k in names}
    for r in range(repeats):
        for k in (names if r % 2 == 0 else names[::-1]):
            t = time.perf_counter()
            for s in systems:
                fns[k](*s)
            best[k] = min(best[k], time.perf_counter() - t)
    return best


def differences(system):
    fns = solvers()
    x = {k: f(*system) for k, f in fns.items()}
    ref = x["solveh_banded"]
    dx = float(np.max(np.abs(x["numpy (ours)"] - ref)))
    return dx, dx / float(np.max(np.abs(ref)))




CLI_PROBE = ("import sys, time\n"
             "t, c = time.perf_counter(), time.process_time()\n"
             "if sys.argv[1] == 'scipy':\n"
             "    import numpy as np\n"
             "    from scipy.linalg import solveh_banded\n"
             "    from handcal.calibration.angles import ik_robust\n"
             "    def solve(d0, d1, d2, b):\n"
             "        ab = np.zeros((3, d0.size))\n"
             "        ab[2], ab[1, 1:], ab[0, 2:] = d0, d1, d2\n"
             "        return solveh_banded(ab, b, overwrite_ab=True)\n"
             "    ik_robust.solve_pentadiagonal = solve\n"
             "from handcal.app.cli.main import main\n"
             "try:\n"
             "    main(['angles', sys.argv[2], '--method', 'ik', '-o', sys.argv[3]])\n"
             "except SystemExit:\n"
             "    pass\n"
             "print(time.perf_counter() - t, time.process_time() - c, file=sys.stderr)")


def cli_cost(seed: int, repeats: int) -> dict:
    """{variant: (best wall s, best CPU s)} of `handcal angles SESSION --method ik` in a fresh process, with
    the numpy solver or with solveh_banded patched in (its import included), interleaved."""
    from handcal.devices.simulator import simulate_session

    with tempfile.TemporaryDirectory() as tmp:
        simulate_session(Path(tmp) / "S", seed=seed)
        return _common.probe_cost(CLI_PROBE, {"numpy (ours)": "ours", "solveh_banded": "scipy"}, Path(tmp) / "S",
                                  tmp, repeats)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    from handcal.calibration.angles.ik_robust import smoothing_system

    print(f"load average before: {open('/proc/loadavg').read().split()[:3]}")
    calls = captured_series(args.seed)
    longest = max(calls, key=lambda c: c[0].shape[-1])
    accel = longest[3]
    print(f"{len(calls)} smoother systems captured from the session IK (seed {args.seed}), "
          f"{min(c[0].shape[-1] for c in calls)}-{longest[0].shape[-1]} frames x {longest[0].shape[0]} fingers")
    names = list(solvers())
    for fingers in (4, 1):
        print(f"\n{fingers} finger(s) per system (M = {fingers} x N), the longest trial cut/repeated; "
              f"best of {args.repeats}, ms:")
        print(f"  {'N':>6} " + " ".join(f"{k:>34}" for k in names) + "  ours/scipy  max|dx| rad  (rel.)")
        for n in SIZES:
            y, var, fin = resized(tuple(a[:fingers] for a in longest[:3]), n)
            system = smoothing_system(y, var, fin, accel)
            inner = max(1, 20000 // n)                    # several solves per timing at the small sizes
            best = time_all([system] * inner, args.repeats)
            dx, rel = differences(system)
            print(f"  {n:>6} " + " ".join(f"{best[k] / inner * 1e3:>34.3f}" for k in names)
                  + f"  {best[names[0]] / best[names[1]]:>10.2f}  {dx:.1e}  ({rel:.1e})")
    systems = [smoothing_system(*c) for c in calls]
    best = time_all(systems, args.repeats)
    dx = max(differences(s)[0] for s in systems)
    med, low = _common.import_cost("scipy.linalg", "numpy, handcal.calibration.angles.ik_robust", args.repeats)
    print(f"\nthe whole session ({len(systems)} trials, as `handcal angles --method ik` solves them), best of "
          f"{args.repeats}:")
    for k in names:
        print(f"  {k:>34}: {best[k] * 1e3:.2f} ms")
    print(f"  max |dx| over the session's systems: {dx:.1e} rad")
    print(f"  import scipy.linalg in a fresh process (after numpy and ik_robust): median {med * 1e3:.0f} ms, "
          f"min {low * 1e3:.0f} ms over {args.repeats}")
    cli = cli_cost(args.seed, max(3, args.repeats // 2))
    print(f"`handcal angles SESSION --method ik` of the seed-{args.seed} session in a fresh process (imports "
          f"included), best of {max(3, args.repeats // 2)}:")
    for k, (wall, cpu) in cli.items():
        print(f"  {k:>34}: wall {wall:.3f} s, CPU {cpu:.3f} s")
    print(f"load average after: {open('/proc/loadavg').read().split()[:3]}")


if __name__ == "__main__":
    main()
