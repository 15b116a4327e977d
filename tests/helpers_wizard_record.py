"""Child process of the wizard crash test: drive the wizard (offscreen, simulator) into a recording,
then keep recording until killed.

    python tests/helpers_wizard_record.py <data_root> <side_file_prefix>

Subject S01 -> Devices (simulated) -> Glove check -> Markers -> the static pose page -> Record (the journal:
<data_root>/S01/<session>/.recording/static). From the static page on, a sink on each source (added
before the recorder's, so every block the recorder gets is dumped first) appends every block unbuffered
to <prefix>.emitted.<kind>.bin (float64 rows [t, values...]), which survives SIGKILL.
"""
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

from helpers_record import emission_dump  # noqa: E402  (same folder as this script)
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from tests.helpers_sim_clock import hurried  # noqa: E402
from tests.helpers_wizard import enter_subject, next_page  # noqa: E402


def main(data_root: str, prefix: str) -> None:
    from PySide6 import QtWidgets
    import handcal.app.pages.trial_page as trial_page
    from handcal.app.main import build_wizard

    trial_page.COUNTDOWN_S = 0.3                      # the test kills us once ~2 s are journalled
    qapp = QtWidgets.QApplication.instance() or QtWidgets.QApplication([])
    w = build_wizard(simulate=True, data_root=data_root, speed=1.0, validation_repeats=1,
                     glove_enumerator=lambda: [], duration_scale=20.0)   # static take: 100 s, never auto-stops
    w.show()
    c = w.controller

    def until(cond, timeout=120.0):
        end = time.monotonic() + timeout
        while not cond():
            if time.monotonic() > end:
                raise SystemExit(f"helper: timed out waiting on {cond}")
            qapp.processEvents()
            time.sleep(0.01)

    class bot:                                        # pytest-qt's waitUntil, for tests/helpers_wizard.py
        @staticmethod
        def waitUntil(cond, timeout):
            until(cond, timeout / 1000)

    enter_subject(w)
    next_page(w, bot)
    assert w.currentPage() is w.devices_page
    next_page(w, bot)                                 # the simulated devices run
    assert w.currentPage() is w.glove_check_page
    with hurried(c):
        next_page(w, bot)                             # fists, spreading, one movement at a time (~90 s x 1/12)
    assert w.currentPage() is w.markers_page
    next_page(w, bot)
    page = w.trial_pages["static"]
    until(lambda: w.currentPage() is page)
    dump = emission_dump(prefix)
    c.devices.tracker.add_sink(dump("markers"))               # before the recorder's sinks
    c.devices.glove.add_sink(dump("glove"))
    page.record_btn.click()
    until(lambda: c.takes.recording)
    while True:                                       # the GUI keeps running until SIGKILL
        qapp.processEvents()
        time.sleep(0.01)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
