"""A fake LSL tracker bridge in a child process, for the LSL tests (no tests here).

    with fake_tracker(source_id, "--bridge", "qualisys") as child:   # started; ready once entered
        ... child.readline(60)                                       # a later line it printed
    # ended for certain here, whatever happened: SIGTERM, then SIGKILL (`FakeTracker.stop`)

The child's stdout is read by a thread of its own (a line is awaited with a time limit, never forever)
and its stderr goes to a file (liblsl logs there: an unread pipe could fill and block the child).
"""
from __future__ import annotations

import queue
import subprocess
import sys
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HANG_S = 60.0             # a guard against a hang (start, a line awaited), not a speed requirement
TERM_S = 15.0             # SIGTERM, then SIGKILL this long after (the child ends within 5 s by itself)


class FakeTracker:
    """`python -m handcal.devices.live.lsl_fake_tracker --source-id <source_id> <args...>`, running once made
    (it said `ready <source_id>`; else it is stopped and AssertionError says what it wrote)."""

    def __init__(self, source_id: str, *args: str, ready_s: float = HANG_S):
        self.source_id = source_id
        self._err = tempfile.TemporaryFile(mode="w+")
        self.proc = subprocess.Popen([sys.executable, "-m", "handcal.devices.live.lsl_fake_tracker",
                                      "--source-id", source_id, *args], cwd=ROOT, stdin=subprocess.DEVNULL,
                                     stdout=subprocess.PIPE, stderr=self._err, text=True)
        self._lines: queue.Queue = queue.Queue()
        self._reader = threading.Thread(target=self._read, name=f"fake-tracker-{source_id}", daemon=True)
        self._reader.start()
        try:
            line = self.readline(ready_s)
            assert line.strip() == f"ready {source_id}", f"{line!r}; stderr: {self.stderr()}"
        except BaseException:
            self.stop()
            raise

    def _read(self) -> None:
        for line in self.proc.stdout:
            self._lines.put(line)
        self._lines.put("")                      # end of output

    def readline(self, timeout_s: float = HANG_S) -> str:
        """The next line the child printed ("" once it ended); AssertionError after timeout_s without one."""
        try:
            return self._lines.get(timeout=timeout_s)
        except queue.Empty:
            raise AssertionError(f"hang guard: the fake tracker printed nothing for {timeout_s:g} s; "
                                 f"stderr: {self.stderr()}") from None

    def stderr(self) -> str:
        self._err.flush()
        self._err.seek(0)
        return self._err.read()[-2000:]

    def stop(self) -> int:
        """End the child for certain (SIGTERM; SIGKILL after TERM_S) and wait for it; its exit code."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(TERM_S)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._reader.join(TERM_S)                 # at the end of the child's output
        if not self._reader.is_alive():
            self.proc.stdout.close()
        self._err.close()
        return self.proc.returncode


@contextmanager
def fake_tracker(source_id: str, *args: str, ready_s: float = HANG_S):
    """A FakeTracker for the `with` block, stopped on leaving it (an exception, a failed assertion too)."""
    child = FakeTracker(source_id, *args, ready_s=ready_s)
    try:
        yield child
    finally:
        child.stop()


@contextmanager
def lsl_bridge(source_id: str, log: Path, *args: str, hang_s: float = HANG_S):
    """The simulator's tracker as an LSL outlet (`fake_tracker(source_id, *args, "--log", log)`: every frame
    it sends logged to `log`), for the `with` block. hang_s: a guard against a hang while it starts."""
    with fake_tracker(source_id, *args, "--log", str(log), ready_s=hang_s) as child:
        yield child.proc
