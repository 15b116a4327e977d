"""A tracker bridge that drops its outlet and makes a new one (as QTM does between captures): how much
of the new outlet's data is lost before `LslMarkerSource` is connected to it again.

Each run starts the fake Qualisys bridge (`python -m handcal.devices.live.lsl_fake_tracker --bridge qualisys`, 60 Hz,
in a child process), opens a source on it, lets the bridge drop its outlet after 2 s and make a new one
0.5 s later, and counts the frames the new outlet sent (its log) before the first one that reached the
source. LSL sends nothing from before an inlet connects, so those frames are the loss. Target (from the
spec): the new outlet is found again within about 0.5 s.

Run: `LSLAPICFG=tests/lsl_loopback.cfg python benchmarks/lsl_reconnect.py [--runs 5]`. Real time:
~5 s a run. Loopback only: a lab network adds a multicast round trip to each resolve.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def one_run(folder: Path) -> float:
    from handcal.devices.live.lsl_markers import LslMarkerSource

    sid = f"handcal-bench-reconnect-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    log = folder / f"{sid}.bin"
    proc = subprocess.Popen([sys.executable, "-m", "handcal.devices.live.lsl_fake_tracker", "--bridge", "qualisys",
                             "--source-id", sid, "--log", str(log), "--drop-at-s", "2", "--drop-for-s", "0.5"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        assert proc.stdout.readline().strip() == f"ready {sid}"
        src = LslMarkerSource(source_id=sid, timeout=30)
        src.start()
        try:
            assert src.wait_connected(30)
            assert proc.stdout.readline().strip() == "dropped"
            recreated = float(proc.stdout.readline().split()[1])
            end = time.monotonic() + 30
            while (src.newest_time is None or src.newest_time < recreated + 1.0) and time.monotonic() < end:
                time.sleep(0.02)
            t, _ = src.buffer.latest(src.buffer.seq)
        finally:
            src.stop()
    finally:
        proc.terminate()
        proc.wait(30)
    rows = np.frombuffer(log.read_bytes(), dtype="<f8")
    rows = rows[: rows.size // 64 * 64].reshape(-1, 64)
    sent_after = rows[rows[:, 0] > recreated, 0]
    got_after = t[t > recreated]
    return float(np.sum(sent_after < got_after[0] - 1e-6)) / 60.0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=5)
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        lost = [one_run(Path(tmp)) for _ in range(args.runs)]
    ms = np.array(lost) * 1e3
    print(f"new outlet's data lost before reconnecting ({args.runs} runs, 60 Hz): median {np.median(ms):.0f} ms, "
          f"max {ms.max():.0f} ms (each: {', '.join(f'{x:.0f}' for x in ms)} ms); target ~500 ms")
    print(f"machine load: {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
