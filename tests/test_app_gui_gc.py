"""Reference cycles are collected on the GUI thread only (handcal.app.gui_gc), never in a worker thread that
happens to allocate: a cycle holding a QObject left behind while a worker allocates is destroyed by the
GUI thread's timer."""
from __future__ import annotations

import gc
import threading

import pytest

pytest.importorskip("pytestqt")

from PySide6 import QtCore  # noqa: E402

from tests.helpers_sim_clock import WAIT_MS  # noqa: E402


class _Cycle:
    """A reference cycle holding a Python-owned QObject; says which thread destroyed it."""

    def __init__(self, where: list):
        self.me = self
        self.obj = QtCore.QObject()
        self.where = where

    def __del__(self):
        self.where.append(threading.current_thread())


def test_a_cycle_holding_a_qobject_dies_on_the_gui_thread_not_in_a_worker(qapp, qtbot):
    from handcal.app.gui_gc import collect_on_gui_thread
    assert collect_on_gui_thread() and not gc.isenabled()
    where: list = []
    _Cycle(where)

    def allocate():                      # far past every threshold: the interpreter would collect here
        junk = []
        for _ in range(50 * sum(gc.get_threshold())):
            junk.append([[]])
        junk.clear()

    worker = threading.Thread(target=allocate, name="allocating-worker")
    worker.start()
    worker.join()
    assert where == []                   # not collected in the worker
    qtbot.waitUntil(lambda: bool(where), timeout=WAIT_MS)
    assert where == [threading.main_thread()]
