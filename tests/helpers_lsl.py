"""A fake LSL tracker bridge in a child process, for the LSL tests (no tests here)."""
from __future__ import annotations

import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@contextmanager
def lsl_bridge(source_id: str, log: Path, *args: str, hang_s: float = 60.0):
    """`python -m handcal.devices.live.lsl_fake_tracker --source-id <source_id> --log <log> <args...>` (the simulator's
    tracker as an LSL outlet; every frame it sends logged to `log`): entered once the child says it is
    ready, terminated on exit. hang_s: a guard against a hang when it is stopped."""
    proc = subprocess.Popen([sys.executable, "-m", "handcal.devices.live.lsl_fake_tracker", "--source-id", source_id,
                             *args, "--log", str(log)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert line.strip() == f"ready {source_id}", proc.stderr.read() if proc.poll() is not None else line
        yield proc
    finally:
        proc.terminate()
        proc.wait(hang_s)
