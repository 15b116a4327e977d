"""How much of a take a SIGKILL costs: kill a recording process at a random moment, recover, compare.

Each round starts `tests/helpers_record.py` (a TrialRecorder journaling a 100 Hz tracker and a 75 Hz glove
replayed in real time; every block is also dumped, unbuffered, before the recorder gets it), kills it with
SIGKILL after a random 2-6 s, runs `handcal.devices.live.recorder.recover`, and reports per stream the source time between
the last sample the sources emitted and the last one recovered. The flusher runs every `--flush` s (the
recorder's default 0.25 s), so the loss should stay near that plus the fsync and scheduling delays.

Run: `python benchmarks/crash_loss.py [--rounds 10] [--flush 0.25] [--mode replay|sim]`. Wall-clock timing:
the figures depend on the machine's load; the test (tests/test_recorder_crash.py) checks only what must
hold on any machine (every row on disk before the kill is recovered exactly).
"""
from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import numpy as np  # noqa: E402


def one_round(tmp: Path, wait_s: float, flush_s: float, mode: str) -> dict:
    from handcal.devices.live.recorder import read_journal_rows, recover
    from test_recorder import _read_back, make_session

    folder = make_session(tmp / "sess")
    child = subprocess.Popen([sys.executable, str(ROOT / "tests" / "helpers_record.py"), str(folder), mode,
                              str(flush_s)], env=dict(os.environ, PYTHONUNBUFFERED="1"),
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    time.sleep(wait_s)
    child.send_signal(signal.SIGKILL)
    child.wait()
    assert recover(folder) == ["crash"], "nothing to recover"
    session, _, m, g = _read_back(folder, "crash")
    origin = session.extra["recordings"]["crash"]["origin_source_clock_s"]
    em, _ = read_journal_rows(Path(f"{folder}.emitted.markers.bin"), 1 + 3 * len(m.labels))
    eg, _ = read_journal_rows(Path(f"{folder}.emitted.glove.bin"), 1 + len(g.sensors))
    last_m = origin + (m.n_frames - 1) / m.rate_hz if m.n_frames else -np.inf
    last_g = origin + g.time_s[-1] if g.n_samples else -np.inf
    return {"markers_lost_s": float(em[-1, 0] - last_m), "glove_lost_s": float(eg[-1, 0] - last_g),
            "markers_recovered": m.n_frames, "glove_recovered": g.n_samples}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--rounds", type=int, default=10)
    p.add_argument("--flush", type=float, default=0.25, help="the recorder's flush interval (s)")
    p.add_argument("--mode", choices=("replay", "sim"), default="replay")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    rng = random.Random(args.seed)
    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    lost = {"markers_lost_s": [], "glove_lost_s": []}
    for i in range(args.rounds):
        with tempfile.TemporaryDirectory() as tmp:
            r = one_round(Path(tmp), rng.uniform(2.0, 6.0), args.flush, args.mode)
        for k in lost:
            lost[k].append(r[k])
        print(f"round {i + 1}: markers lost {r['markers_lost_s'] * 1e3:.0f} ms ({r['markers_recovered']} frames "
              f"recovered), glove lost {r['glove_lost_s'] * 1e3:.0f} ms ({r['glove_recovered']} samples)")
    for k, v in lost.items():
        v = np.array(v) * 1e3
        print(f"{k.split('_')[0]}: lost median {np.median(v):.0f} ms, max {v.max():.0f} ms over {v.size} kills "
              f"(flush interval {args.flush * 1e3:.0f} ms)")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
