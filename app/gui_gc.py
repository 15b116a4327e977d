"""Python's cyclic garbage collector runs on the GUI thread only, from a timer, between events.

CPython runs its cyclic collector in whichever thread allocates past a threshold: a device thread, the
live-geometry worker, a background stream search, anywhere in the GUI's own code (a take being saved, a
paint). Reference cycles keep Qt objects that Python owns alive after their window is gone: pyqtgraph's
plot menus, a 3-D view's items with their OpenGL buffers and timers. The collector then runs their C++
destructors in that thread, or in the middle of whatever the GUI thread was doing (house rule 5,
`docs/house-rules.md`: no Qt off the GUI thread). `collect_on_gui_thread()` turns the automatic collector
off and collects from a timer of the GUI thread instead.

    collect_on_gui_thread()      # once the QApplication exists (run_wizard; tests/conftest.py); idempotent
    collect_now()                # a full collection here and now (the tests, after each Qt test)
"""
from __future__ import annotations

import gc

from PySide6 import QtCore

INTERVAL_MS = 1000         # the youngest generation each second: a full collection every 100 s or so
_timer: QtCore.QTimer | None = None


def collect_on_gui_thread() -> bool:
    """From now on the cyclic collector runs only on the GUI thread (the QApplication's), every
    INTERVAL_MS (`collect_due`). What start-up made is frozen first (`gc.freeze()`: never garbage, and a
    full collection need not walk it). False if no QApplication exists or this is not its thread
    (nothing is changed)."""
    global _timer
    app = QtCore.QCoreApplication.instance()
    if app is None or QtCore.QThread.currentThread() != app.thread():
        return False
    if _timer is not None:
        return True
    gc.collect()
    gc.freeze()
    gc.disable()
    _timer = QtCore.QTimer(app)
    _timer.timeout.connect(collect_due)
    _timer.start(INTERVAL_MS)
    return True


def collect_due() -> int:
    """Collect the youngest generation (cheap: what was made since the last tick), or an older one once
    its count of younger collections is over its threshold; the number of unreachable objects found."""
    counts, limits = gc.get_count(), gc.get_threshold()
    older = [g for g in range(1, len(limits)) if limits[g] and counts[g] > limits[g]]
    return gc.collect(older[-1] if older else 0)


def collect_now() -> int:
    """A full collection on this thread now; the number of unreachable objects found."""
    return gc.collect()
