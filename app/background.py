"""Blocking back-end calls (an LSL stream search, opening a stream, building a geometry) off the GUI thread.

    job = Background(controller.devices.find_lsl_streams, 1.0)
    ... in the page's timer:  if job.done(): value = job.result()     (raises what the call raised)

Only plain Python crosses the thread: the call gets no Qt object and the page reads its result on
the GUI thread, from its own timer (house rule 5, `docs/house-rules.md`).
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

_POOL = ThreadPoolExecutor(max_workers=2, thread_name_prefix="handcal-background")


class Background:
    """One call running on a worker thread; `done()`, then `result()` (its value or its exception)."""

    def __init__(self, fn, *args, **kwargs):
        self._future = _POOL.submit(fn, *args, **kwargs)

    def done(self) -> bool:
        return self._future.done()

    def result(self):
        return self._future.result()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the call ended (tests, shutdown); True if it did."""
        try:
            self._future.exception(timeout)
        except TimeoutError:
            return False
        return True
