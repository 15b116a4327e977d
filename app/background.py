"""Blocking back-end calls (an LSL stream search, opening a stream, building a geometry) off the GUI thread.

    job = controller.background.run(controller.devices.find_lsl_streams, 1.0)
    ... in the page's timer:  if job.done(): value = job.result()     (raises what the call raised)
    controller.shutdown() -> controller.background.shutdown(): the calls not started are cancelled, the running
                             ones waited for (bounded), the pool's threads joined

Only plain Python crosses the thread: the call gets no Qt object and the page reads its result on
the GUI thread, from its own timer (house rule 5, `docs/house-rules.md`). Each wizard has its own pool
(`app.controller.WizardController`), so no worker outlives the window it served.
"""
from __future__ import annotations

import threading
from concurrent.futures import Future, ThreadPoolExecutor, wait

WORKERS = 2
SHUTDOWN_WAIT_S = 10.0          # a guard: the slowest call (opening an LSL stream) gives up after 5 s


class Background:
    """One call on a worker thread of a `BackgroundPool`; `done()`, then `result()` (its value or its exception).
    A call cancelled before it started (the wizard closed) is never done: the page polling it shows nothing
    more."""

    def __init__(self, future: Future):
        self._future = future

    def done(self) -> bool:
        return self._future.done() and not self._future.cancelled()

    def cancelled(self) -> bool:
        return self._future.cancelled()

    def result(self):
        return self._future.result()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the call ended (tests, shutdown); True if it did (or was cancelled before it started)."""
        return self._future.cancelled() or not wait([self._future], timeout).not_done


class BackgroundPool:
    """The worker threads of one wizard (`WORKERS` of them, started on demand)."""

    def __init__(self, workers: int = WORKERS):
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="handcal-background")
        self._jobs: list[Future] = []
        self._lock = threading.Lock()
        self._closed = False

    def run(self, fn, *args, **kwargs) -> Background:
        """`fn(*args, **kwargs)` on a worker; after `shutdown` the job is cancelled at once (it never runs)."""
        with self._lock:
            if self._closed:
                future = Future()
                future.cancel()
                future.set_running_or_notify_cancel()
                return Background(future)
            future = self._pool.submit(fn, *args, **kwargs)
            self._jobs = [j for j in self._jobs if not j.done()] + [future]
        return Background(future)

    @property
    def pending(self) -> int:
        """How many calls are queued or running."""
        with self._lock:
            return sum(1 for j in self._jobs if not j.done())

    def shutdown(self, timeout_s: float = SHUTDOWN_WAIT_S) -> bool:
        """Cancel the calls not started, wait up to `timeout_s` for the running ones, then join the pool's
        threads; True if none is left running (a call still running after `timeout_s` keeps its thread: a
        Python thread cannot be stopped from outside). Again after the first: waits for what is left."""
        with self._lock:
            self._closed = True
            jobs = list(self._jobs)
        self._pool.shutdown(wait=False, cancel_futures=True)
        # (`wait` would sit out its timeout on a future cancelled before it ran: those are left out)
        if wait([j for j in jobs if not j.cancelled()], timeout_s).not_done:
            return False
        self._pool.shutdown(wait=True)            # the workers are idle: they end at once
        return True
