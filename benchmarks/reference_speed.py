"""Speed of the reference method on a simulated 3-minute session: personalise() and the reference angles of
every trial (trial_angles, loading and gap handling included), best of --repeats, plus cProfile call
counts of the hot functions.

    .venv/bin/python benchmarks/reference_speed.py [--seed 0] [--repeats 3] [--session DIR] [--profile]

Targets (2-core machine): personalise <= 0.8 s, reference trial_angles of the whole session <= 0.4 s.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

TARGETS = {"personalise": 0.8, "reference trial_angles": 0.4}


def best_of(fn, repeats):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def profile_counts(fn, names):
    import cProfile
    import pstats

    pr = cProfile.Profile()
    pr.enable()
    fn()
    pr.disable()
    st = pstats.Stats(pr).stats
    counts = {}
    for (file, _, func), (_cc, nc, *_rest) in st.items():
        if func in names and "calibration" in file:
            counts[func] = counts.get(func, 0) + nc
    return counts


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--session", type=Path, default=None, help="an existing session folder (default: simulate one)")
    ap.add_argument("--profile", action="store_true", help="also print cProfile call counts")
    args = ap.parse_args()

    from handcal.calibration.angles.session_angles import trial_angles
    from handcal.calibration.personalised.personalise import personalise
    from handcal.devices.files.session_io import load_session

    with tempfile.TemporaryDirectory() as tmp:
        folder = args.session
        if folder is None:
            from handcal.devices.simulator import simulate_session

            folder = Path(tmp) / "S"
            simulate_session(folder, seed=args.seed)
        session = load_session(folder)
        n_trials = sum(1 for t in session.trials if t.markers)
        personalise(session)                                    # warm-up: imports, caches
        t_pers, pm = best_of(lambda: personalise(session), args.repeats)
        trial_angles(session, "reference", personalised=pm)
        t_ref, tabs = best_of(lambda: trial_angles(session, "reference", personalised=pm), args.repeats)
        n = sum(t.n_frames for t in tabs.values())
        print(f"session {folder} ({n_trials} trials, {n} frames at 60 Hz = {n / 60:.0f} s), best of {args.repeats}:")
        for name, t in (("personalise", t_pers), ("reference trial_angles", t_ref)):
            ok = "OK" if t <= TARGETS[name] else "MISSED"
            print(f"  {name:<24} {t:6.3f} s   (target <= {TARGETS[name]} s)  {ok}")
        if args.profile:
            hot = {"_fit_bundle", "chain_jacobian", "chain_rows", "solve_angles", "digit_tracks", "gamage_lasenby",
                   "chang_pollard", "kabsch", "fit"}
            print("  call counts, personalise:", profile_counts(lambda: personalise(session), hot))
            print("  call counts, trial_angles:",
                  profile_counts(lambda: trial_angles(session, "reference", personalised=pm), hot))


if __name__ == "__main__":
    main()
