"""Why the reference thumb's resting test failed at the noisy level (issue 24 point 4): per take, the thumb's
raw MCP and IP readings (`reference.raw_angles`, masked, as `static_reference` reads them) against the
simulator's truth (diagnostic only): their spread over the take (10th-90th percentile, the old test's figure),
their change within `THUMB_REST_STEP_S` and from frame to frame (90th percentiles of |change|, the
new test's figures), and whether `reference._thumb_rest_zero`'s test takes the take as resting. Deg.

    .venv/bin/python benchmarks/thumb_rest.py [--subjects 0:140 2:190 4:230] [--levels nominal noisy]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import read_angle_csv  # noqa: E402
from accuracy_levels import simulated_sessions  # noqa: E402

COLS = ("thumb_mcp_fe", "thumb_ip_fe")


def figures(v: np.ndarray, w: int) -> tuple[float, float, float]:
    """(spread, change within w frames, frame-to-frame change) of one reading (N,) deg."""
    v = v[np.isfinite(v)]
    return (float(np.percentile(v, 90) - np.percentile(v, 10)), float(np.percentile(np.abs(v[w:] - v[:-w]), 90)),
            float(np.percentile(np.abs(np.diff(v)), 90)))


def main():
    import handcal.calibration.angles.reference as ref
    from handcal.calibration.angles.determinacy import digit_modes
    from handcal.calibration.personalised.personalise import personalise
    from handcal.devices.files.session_io import load_session, load_trial_markers

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", nargs="+", default=["0:140", "2:190", "4:230"], metavar="SEED:HAND_MM")
    ap.add_argument("--levels", nargs="+", default=["nominal", "noisy"], choices=("nominal", "noisy"))
    args = ap.parse_args()
    t0, load0 = time.time(), os.getloadavg()[0]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for lv, spec, path in simulated_sessions(args.levels, args.subjects, Path(tmp)):
            s = load_session(path)
            pers = personalise(s)
            c = pers.centres
            static = [t for t in s.trials if t.kind == "static"][0]
            modes = digit_modes(load_trial_markers(s, static), "skin")
            raws, rates = {}, {}
            for t in s.trials:
                if not t.markers or t.validation:
                    continue
                m = load_trial_markers(s, t)
                rates[t.name] = m.rate_hz
                p = ref.hand_points(m, pers.frame, ref.DIGIT_LABELS)
                gap = ref.max_gap_frames_of(m)
                raws[t.name] = ref._masked(ref.proximal_angles(ref.raw_angles(
                    ref.digit_tracks(c, p, m.n_frames, gap, m.rate_hz), c.mcp["ring"]), p, c, modes, gap), m, modes)
            zero = {k: float(np.nanmedian(raws[static.name][k])) for k in COLS}
            for t in s.trials:
                if t.name not in raws:
                    continue
                r = raws[t.name]
                _, truth = read_angle_csv(Path(str(path) + ".truth") / f"{t.name}.angles.csv")
                rests = t.name != static.name and bool(ref._thumb_rest_zero(dict(zero), [r], [rates[t.name]]))
                w = int(round(ref.THUMB_REST_STEP_S * rates[t.name]))
                cells = []
                for col in COLS:
                    sp, step, jit = figures(np.rad2deg(r[col]), w)
                    tsp = figures(truth[col], w)[0]
                    cells.append(f"{sp:.1f} / {step:.1f} / {jit:.1f} / {tsp:.1f}")
                rows.append(f"| {lv} | {spec} | {t.name} ({t.kind}) | " + " | ".join(cells)
                            + f" | {'yes' if rests else '-'} |")
    print(f"subjects {' '.join(args.subjects)}, no label swaps; {time.time() - t0:.0f} s, load average "
          f"{load0:.1f} -> {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores\n")
    print(f"MCP and IP per take: spread (10th-90th percentile) / change within {w} frames / frame-to-frame change "
          "(90th percentiles of |change|) / the truth's spread, deg; 'rests': `_thumb_rest_zero` takes it\n")
    print("| level | subject | take | MCP | IP | rests |")
    print("|---|---|---|---|---|---|")
    print("\n".join(rows))


if __name__ == "__main__":
    main()
