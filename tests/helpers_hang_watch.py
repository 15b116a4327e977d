"""The native stacks of a hung test, for the CI log (no tests here; tests/conftest.py uses it).

pytest's faulthandler (pyproject.toml: `faulthandler_timeout`) prints the Python stacks of a test that
runs too long, then ends its worker. A hang inside C (a C++ destructor the garbage collector ran, a lock,
OpenGL) shows there only as the Python line that entered it. `HangWatch` keeps a small child process of
its own (it keeps time while this one holds the GIL) that prints, with gdb, every thread's native stack
(and Python's, where gdb has CPython's extension) to stderr when one test has run `after_s`; nothing
where gdb is missing (or not on Linux).

    watch = HangWatch.start(after_s=540.0)    # None without gdb
    watch.test_started(nodeid); ...; watch.test_ended()
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys

_CHILD = r"""
import os, select, subprocess, sys, time
pid, after_s, gdb = int(sys.argv[1]), float(sys.argv[2]), sys.argv[3]
deadline, name, buf = None, "", b""
while True:
    wait = None if deadline is None else max(0.0, deadline - time.monotonic())
    if select.select([0], [], [], wait)[0]:
        data = os.read(0, 4096)
        if not data:
            break
        buf += data
        while b"\n" in buf:
            line, buf = buf.split(b"\n", 1)
            name = line.decode(errors="replace")
            deadline = time.monotonic() + after_s if name else None
    elif deadline is not None:
        deadline = None
        sys.stderr.write(f"\nhang watch: {name} has run {after_s:g} s; native stacks of process {pid}:\n")
        sys.stderr.flush()
        try:
            subprocess.run([gdb, "-p", str(pid), "-batch", "-iex", "set auto-load safe-path /",
                            "-ex", "thread apply all bt", "-ex", "thread apply all py-bt"],
                           stdin=subprocess.DEVNULL, stdout=sys.stderr, stderr=subprocess.STDOUT, timeout=300)
        except Exception as exc:
            sys.stderr.write(f"hang watch: gdb failed: {exc}\n")
        sys.stderr.flush()
"""


class HangWatch:
    def __init__(self, proc: subprocess.Popen):
        self._proc = proc

    @classmethod
    def start(cls, after_s: float) -> HangWatch | None:
        gdb = shutil.which("gdb")
        if gdb is None or not sys.platform.startswith("linux"):
            return None
        proc = subprocess.Popen([sys.executable, "-c", _CHILD, str(os.getpid()), str(after_s), gdb],
                                stdin=subprocess.PIPE, stdout=subprocess.DEVNULL)
        try:                                   # Yama's ptrace_scope 1: let that child attach to us
            import ctypes
            ctypes.CDLL(None).prctl(0x59616D61, proc.pid, 0, 0, 0)       # PR_SET_PTRACER
        except (OSError, AttributeError):
            pass
        return cls(proc)

    def _say(self, line: str) -> None:
        try:
            self._proc.stdin.write(line.encode() + b"\n")
            self._proc.stdin.flush()
        except OSError:                        # the watch is gone: the tests go on without it
            pass

    def test_started(self, nodeid: str) -> None:
        self._say(nodeid.replace("\n", " ") or "?")

    def test_ended(self) -> None:
        self._say("")
