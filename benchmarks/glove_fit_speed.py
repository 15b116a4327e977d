"""Time of estimate_lag and fit_glove on the pipeline's own inputs of a simulated session (best of 3).

    .venv/bin/python benchmarks/glove_fit_speed.py                  # seed 0, default session
    .venv/bin/python benchmarks/glove_fit_speed.py --seeds 0 1 2 3 4 --duration-scale 1

For each seed a session is simulated (``handcal simulate``), ``process_session`` is run up to the glove
fit to capture exactly the (trial, GloveData, AngleTable) pairs it hands to ``estimate_lag`` and
``fit_glove``, and both are then timed on those pairs. The lag found is compared with the simulator's
true lag (``<session>.truth/geometry.json``). Targets: estimate_lag <= 0.3 s, fit_glove <= 0.8 s.
``--cold-cv`` also times fit_glove with every CV fold fitted from scratch (``warm_cv=False``, the way
before the folds started from the fit on all CV samples) on the same pairs, and says whether both chose
the same models. ``--plan issue10`` uses the 16-trial session of ``process_scaling.py`` instead.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import run  # noqa: E402


class _Captured(Exception):
    pass


def capture_pairs(session_folder):
    """The calibration pairs process_session passes to estimate_lag (pipeline stopped at fit_glove)."""
    import handcal.calibration.glove.fit as glove_fit
    import handcal.calibration.glove.lag as lag
    from handcal.calibration.pipeline import process_session

    seen = {}
    real_lag, real_fit = lag.estimate_lag, glove_fit.fit_glove

    def fake_lag(pairs, *a, **kw):
        seen["pairs"] = list(pairs)
        return real_lag(pairs, *a, **kw)

    def fake_fit(pairs, *a, **kw):
        seen.setdefault("pairs", list(pairs))
        raise _Captured()

    lag.estimate_lag, glove_fit.fit_glove = fake_lag, fake_fit
    try:
        process_session(session_folder)
    except _Captured:
        pass
    finally:
        lag.estimate_lag, glove_fit.fit_glove = real_lag, real_fit
    return seen["pairs"]


CPU = {}      # fn -> best CPU time (process_time) of its best_of runs: less disturbed by other jobs


def best_of(n, fn):
    best, cpu, out = float("inf"), float("inf"), None
    for _ in range(n):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        best, cpu = min(best, time.perf_counter() - t0), min(cpu, time.process_time() - c0)
    CPU[fn] = cpu
    return best, out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--duration-scale", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--cold-cv", action="store_true", help="also time fit_glove(warm_cv=False)")
    ap.add_argument("--plan", choices=("default", "issue10"), default="default")
    args = ap.parse_args(argv)

    from handcal.calibration.glove.fit import fit_glove
    from handcal.calibration.glove.lag import estimate_lag

    with tempfile.TemporaryDirectory() as tmp:
        for seed in args.seeds:
            s = Path(tmp) / f"seed{seed}"
            if args.plan == "issue10":
                from process_scaling import PLAN
                from handcal.devices.simulator.session import simulate_session

                simulate_session(s, seed=seed, plan=PLAN, duration_scale=args.duration_scale)
            else:
                run("simulate", s, "--seed", seed, "--duration-scale", args.duration_scale)
            true_lag = json.loads((Path(str(s) + ".truth") / "geometry.json").read_text())["lag_s"]
            pairs = capture_pairs(s)
            n_glove = sum(g.n_samples for _, g, _ in pairs)
            lag_fn = lambda: estimate_lag(pairs)          # noqa: E731, B023  (called at once, in this iteration)
            t_lag, (lag_s, est) = best_of(args.repeat, lag_fn)
            fit_fn = lambda: fit_glove(pairs, lag_s)      # noqa: E731, B023  (called at once, in this iteration)
            t_fit, gc = best_of(args.repeat, fit_fn)
            print(f"seed {seed}: {len(pairs)} trials, {n_glove} glove samples; "
                  f"estimate_lag {t_lag:.3f} s ({CPU[lag_fn]:.3f} s CPU), fit_glove {t_fit:.3f} s "
                  f"({CPU[fit_fn]:.3f} s CPU) (best of {args.repeat}); "
                  f"lag {1000 * lag_s:.1f} ms (true {1000 * true_lag:.1f}, error {1000 * (lag_s - true_lag):+.1f}); "
                  f"{len(gc.sensors)} sensors fitted")
            if args.cold_cv:
                cold_fn = lambda: fit_glove(pairs, lag_s, warm_cv=False)      # noqa: E731, B023  (called at once, in this iteration)
                t_cold, gcold = best_of(args.repeat, cold_fn)
                same = all(gcold.sensors[k].model_type == v.model_type for k, v in gc.sensors.items())
                print(f"  fit_glove with every CV fold from scratch {t_cold:.3f} s ({CPU[cold_fn]:.3f} s CPU); "
                      f"{'the same' if same else 'NOT the same'} models chosen")
    print(f"machine: {os.cpu_count()} cores; targets estimate_lag <= 0.3 s, fit_glove <= 0.8 s "
          f"(duration scale {args.duration_scale:g})")


if __name__ == "__main__":
    main()
