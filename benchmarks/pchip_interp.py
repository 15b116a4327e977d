"""The glove spline's PCHIP: `handcal.devices.interp.pchip` (numpy) against scipy.interpolate.PchipInterpolator,
where it is used.

Where: `MonotoneSpline.predict` (calibration/glove/models.py), the only caller; `handcal process` fits the
spline candidate of every sensor and predicts held-out folds and the fitted samples with it, `apply` and
`stream` predict every count 0..4095 once per sensor (CalibrationApplier's tables). The calls timed here are
the ones `handcal process` of a simulated session makes (captured from `pchip`: knots and query points).
Both variants build the curve from the knots on every call, as predict does (PchipInterpolator(x, y)(clip(xq)));
scipy is also shown evaluating an interpolator built beforehand (the best a cached curve could do). Interleaved,
best of the repeats; the max |difference| in degrees. Then the one-off `import scipy.interpolate` in a fresh
process (the processing path imports no scipy module), and `handcal process SESSION` end to end in a fresh
process with either (the scipy variant patched into devices.interp for the run, its import included), interleaved.

Run: .venv/bin/python benchmarks/pchip_interp.py [--seed 0] [--repeats 7]
"""
from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common  # noqa: E402  (benchmarks/_common.py, beside this script)


def captured_calls(session: Path, out: Path):
    """[(x, y, xq)] of every `pchip` call of `handcal process session` run in this process."""
    from handcal.app.cli.main import main
    from handcal.devices import interp

    calls = []
    original = interp.pchip

    def spy(x, y, xq):
        calls.append((np.array(x, float), np.array(y, float), np.array(xq, float)))
        return original(x, y, xq)

    interp.pchip = spy
    try:
        with open(os.devnull, "w") as quiet, contextlib.redirect_stdout(quiet), contextlib.redirect_stderr(quiet):
            main(["process", str(session), "-o", str(out)])
    finally:
        interp.pchip = original
    return calls


def variants():
    from scipy.interpolate import PchipInterpolator

    from handcal.devices.interp import pchip

    def scipy_pchip(x, y, xq):
        x = np.asarray(x, float)
        return PchipInterpolator(x, np.asarray(y, float))(np.clip(np.asarray(xq, float), x[0], x[-1]))

    return {"numpy (ours)": pchip, "PchipInterpolator": scipy_pchip}


def time_all(calls, repeats: int) -> dict:
    fns = variants()
    from scipy.interpolate import PchipInterpolator

    built = [(PchipInterpolator(x, y), np.clip(xq, x[0], x[-1])) for x, y, xq in calls]
    names = list(fns) + ["PchipInterpolator, built beforehand"]
    best = {k: np.inf for k in names}
    for r in range(repeats):
        for k in (names if r % 2 == 0 else names[::-1]):
            t = time.perf_counter()
            if k in fns:
                for x, y, xq in calls:
                    fns[k](x, y, xq)
            else:
                for f, q in built:
                    f(q)
            best[k] = min(best[k], time.perf_counter() - t)
    return best


CLI_PROBE = ("import sys, time\n"
             "t, c = time.perf_counter(), time.process_time()\n"
             "if sys.argv[1] == 'scipy':\n"
             "    import numpy as np\n"
             "    from scipy.interpolate import PchipInterpolator\n"
             "    from handcal.devices import interp\n"
             "    def pchip(x, y, xq):\n"
             "        x = np.asarray(x, float)\n"
             "        return PchipInterpolator(x, np.asarray(y, float))(np.clip(np.asarray(xq, float), x[0], x[-1]))\n"
             "    interp.pchip = pchip\n"
             "from handcal.app.cli.main import main\n"
             "try:\n"
             "    main(['process', sys.argv[2], '-o', sys.argv[3]])\n"
             "except SystemExit:\n"
             "    pass\n"
             "print(time.perf_counter() - t, time.process_time() - c, file=sys.stderr)")


def cli_cost(session: Path, work: Path, repeats: int) -> dict:
    return _common.probe_cost(CLI_PROBE, {"numpy (ours)": "ours", "PchipInterpolator": "scipy"}, session, work,
                              repeats)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    from handcal.devices.simulator import simulate_session

    print(f"load average before: {open('/proc/loadavg').read().split()[:3]}")
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        simulate_session(work / "S", seed=args.seed)
        calls = captured_calls(work / "S", work / "cal")
        sizes = np.array([c[2].size for c in calls])
        knots = np.array([c[0].size for c in calls])
        print(f"`handcal process` of the seed-{args.seed} session: {len(calls)} pchip calls, "
              f"{knots.min()}-{knots.max()} knots, {sizes.min()}-{sizes.max()} query points "
              f"(median {int(np.median(sizes))}, {sizes.sum()} in all)")
        fns = variants()
        dx = max(float(np.max(np.abs(fns["numpy (ours)"](*c) - fns["PchipInterpolator"](*c)))) for c in calls)
        best = time_all(calls, args.repeats)
        print(f"all {len(calls)} calls, best of {args.repeats}:")
        for k, v in best.items():
            print(f"  {k:>36}: {v * 1e3:.2f} ms")
        print(f"  max |difference|: {dx:.1e} deg")
        print("one call by size (13 knots), ms:")
        x = np.cumsum(np.r_[0.0, np.full(12, 150.0)])
        y = np.cumsum(np.r_[0.0, np.linspace(6.0, 1.0, 12)])
        for n in (1, 100, 1000, 4096, 20000):
            xq = np.linspace(x[0] - 50, x[-1] + 50, n)
            b = time_all([(x, y, xq)] * max(1, 20000 // n), args.repeats)
            print(f"  {n:>6} points: " + ", ".join(f"{k} {v / max(1, 20000 // n) * 1e3:.3f}" for k, v in b.items()))
        med, low = _common.import_cost("scipy.interpolate", "numpy, handcal.calibration.glove.models", args.repeats)
        print(f"import scipy.interpolate in a fresh process (after numpy and the glove models): median {med * 1e3:.0f} ms, "
              f"min {low * 1e3:.0f} ms over {args.repeats}")
        r = max(3, args.repeats // 2)
        cli = cli_cost(work / "S", work, r)
        print(f"`handcal process SESSION` in a fresh process (imports included), best of {r}:")
        for k, (wall, cpu) in cli.items():
            print(f"  {k:>36}: wall {wall:.3f} s, CPU {cpu:.3f} s")
    print(f"load average after: {open('/proc/loadavg').read().split()[:3]}")


if __name__ == "__main__":
    main()
