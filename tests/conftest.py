"""Test set-up: Qt offscreen unless a real display is present (xvfb-run gives one); LSL on 127.0.0.1; the
Qt objects a test left destroyed on the GUI thread after it (`_destroy_what_the_test_left`); the stacks
of a hung test printed (`pytest_runtest_protocol`)."""
import gc
import os
import sys

import pytest

if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

# Lab Streaming Layer stays on 127.0.0.1 in every test (and in every child process a test starts):
# liblsl reads LSLAPICFG when it is first used. Forced, so a developer's own config cannot leak tests
# onto the lab network (test_lsl_config checks that liblsl really read this file).
os.environ["LSLAPICFG"] = os.path.join(os.path.dirname(os.path.abspath(__file__)), "lsl_loopback.cfg")


def _uses_qt(item) -> bool:
    return bool({"qapp", "qtbot"} & set(getattr(item, "fixturenames", ())))


@pytest.fixture(autouse=True)
def _qt_garbage_on_the_gui_thread(request):
    """Tests with a QApplication (qapp, qtbot): Python's cyclic collector runs on the GUI thread only
    (handcal.app.gui_gc), never in a device or worker thread (`pytest_runtest_protocol` below destroys
    what the test left)."""
    if _uses_qt(request.node):
        request.getfixturevalue("qapp")
        from handcal.app.gui_gc import collect_on_gui_thread
        collect_on_gui_thread()
        yield
    elif not gc.isenabled():
        # a test without Qt after one with it: the Qt test's leftovers were destroyed after it, this one
        # makes no Qt object, and no event loop would run the collector's timer: the automatic collector
        # runs during it (a long numerical test's cycles are not kept until the end)
        gc.enable()
        try:
            yield
        finally:
            gc.disable()
    else:
        yield


def _destroy_what_the_test_left(item) -> None:
    """After a Qt test (its windows closed by pytest-qt, its fixtures torn down, their values let go), what
    it left is destroyed here, on the GUI thread, with no thread of its own running: the windows' deferred
    deletes, then the reference cycles (pyqtgraph's menus, 3-D items, their OpenGL buffers and timers).
    Nothing of one test is destroyed during the next. After another test: the collection that is due."""
    gui_gc = sys.modules.get("handcal.app.gui_gc")
    if gui_gc is None:
        return
    if not _uses_qt(item):
        gui_gc.collect_due()             # no event loop runs the collector's timer in a test without Qt
        return
    from PySide6 import QtCore
    QtCore.QCoreApplication.sendPostedEvents(None, QtCore.QEvent.Type.DeferredDelete)
    QtCore.QCoreApplication.processEvents()
    gui_gc.collect_now()


_hang_watch = None


@pytest.hookimpl(wrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """Around each test: a test running 0.9 x `faulthandler_timeout` (pyproject.toml) gets its native stacks
    printed (tests/helpers_hang_watch.py) before pytest's faulthandler prints the Python ones and ends the
    worker; after it, `_destroy_what_the_test_left`."""
    global _hang_watch
    if _hang_watch is None:
        from tests.helpers_hang_watch import HangWatch
        limit = float(item.config.getini("faulthandler_timeout") or 0.0)
        _hang_watch = (HangWatch.start(0.9 * limit) if limit > 0 else None) or False
    if _hang_watch:
        _hang_watch.test_started(item.nodeid)
    try:
        return (yield)
    finally:
        try:
            _destroy_what_the_test_left(item)
        finally:
            if _hang_watch:
                _hang_watch.test_ended()
