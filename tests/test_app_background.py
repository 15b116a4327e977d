"""The pages' background pool (`app.background.BackgroundPool`): closing the wizard cancels the calls not started,
waits (bounded) for the running ones and joins the pool's threads, so no worker outlives the window."""
from __future__ import annotations

import threading
import time

from handcal.app.background import BackgroundPool


def _slow(seen: list, started: threading.Event, seconds: float = 0.3):
    """A call that records its thread, says it started, and takes `seconds`."""
    seen.append(threading.current_thread())
    started.set()
    time.sleep(seconds)
    return "found"


def test_shutdown_joins_the_running_call_and_cancels_the_queued_one():
    pool = BackgroundPool(workers=1)
    seen, started = [], threading.Event()
    running = pool.run(_slow, seen, started)
    queued = pool.run(lambda: "never runs")
    assert started.wait(5.0) and pool.pending == 2
    assert pool.shutdown(5.0)
    assert running.done() and running.result() == "found"          # waited for, its value kept
    assert queued.cancelled() and not queued.done() and queued.wait(0)
    assert not seen[0].is_alive() and pool.pending == 0              # the worker joined
    late = pool.run(lambda: "never runs")                             # after shutdown: cancelled, no error
    assert late.cancelled() and not late.done()


def test_shutdown_gives_up_on_a_call_that_outlives_its_wait():
    pool = BackgroundPool(workers=1)
    release = threading.Event()
    job = pool.run(release.wait, 30.0)
    t0 = time.monotonic()
    assert not pool.shutdown(0.2)                      # bounded: it returns, saying a call still runs
    assert time.monotonic() - t0 < 2.0 and not job.done()
    release.set()
    assert pool.shutdown(5.0) and job.done()           # again: waits for what is left


def test_closing_the_wizard_waits_for_the_stream_search_it_started(qtbot, qapp, tmp_path, monkeypatch):
    from tests.helpers_wizard import open_wizard, to_devices

    w = open_wizard(qtbot, qapp, tmp_path)
    c = w.controller
    dp = to_devices(w, qtbot)
    seen, started = [], threading.Event()
    monkeypatch.setattr(c.devices, "find_lsl_streams", lambda *a: _slow(seen, started, 0.5) and [])
    dp.refresh_streams()
    assert started.wait(5.0) and dp.lsl_busy
    w.reject()                                         # nothing recorded: closes without asking
    assert c.shut_down and not seen[0].is_alive()      # the search ended before the window went
