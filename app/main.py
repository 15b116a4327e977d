"""Entry point of the wizard: `run_wizard(simulate=None, data_root=None) -> exit code`.

simulate=None: simulated devices when no 5DT glove is found on USB; True: always simulated.
The window says plainly when it runs on simulated devices (banner and title).

Environment: HANDCAL_QUIT_AFTER_MS=<ms> closes the wizard that long after it is shown and prints
`handcal: window title: <title>` on stdout (a smoke test of start-up, e.g. on a machine without a display
with QT_QPA_PLATFORM=offscreen).
"""
from __future__ import annotations

import logging
import os
import sys

QUIT_AFTER_ENV = "HANDCAL_QUIT_AFTER_MS"


def build_wizard(simulate: bool | None = None, data_root=None, speed: float = 1.0, validation_repeats: int = 2,
                 glove_enumerator=None, duration_scale: float = 1.0, hid_module=None, recover: bool = True,
                 held_poses: bool = False):
    """Create the controller and the wizard (a QApplication must exist). Returns the wizard.

    hid_module: a stand-in for hidapi's `hid` module (handcal.devices.live.fake_hid.FakeHidModule in tests).
    recover: recover unfinished recordings of earlier runs at start (the Subject page says so)."""
    from handcal.app.controller import WizardController
    from handcal.app.wizard import CalibrationWizard
    controller = WizardController(data_root, simulate=simulate, speed=speed,
                                  validation_repeats=validation_repeats, glove_enumerator=glove_enumerator,
                                  duration_scale=duration_scale, hid_module=hid_module, recover=recover,
                                  held_poses=held_poses)
    return CalibrationWizard(controller)


def _quit_after_ms() -> int | None:
    text = os.environ.get(QUIT_AFTER_ENV, "").strip()
    if not text:
        return None
    try:
        return max(0, int(float(text)))
    except ValueError:
        print(f"handcal: {QUIT_AFTER_ENV}={text!r} ignored (expected milliseconds)", file=sys.stderr)
        return None


def configure_logging() -> None:
    """Log lines on stderr: handcal's own from INFO, other libraries' from WARNING (PyOpenGL said at INFO, on
    every start with a display, that it runs without its accelerator module)."""
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("handcal").setLevel(logging.INFO)


def run_wizard(simulate: bool | None = None, data_root=None, held_poses: bool = False) -> int:
    """Open the calibration wizard; returns 0 when it finished or was quit normally."""
    from PySide6 import QtCore, QtWidgets
    from handcal.app.gui_gc import collect_on_gui_thread
    from handcal.app.style import apply_style
    configure_logging()
    if QtWidgets.QApplication.instance() is None:
        # GL views in different windows share one context group (pyqtgraph caches its shader programs)
        QtCore.QCoreApplication.setAttribute(QtCore.Qt.ApplicationAttribute.AA_ShareOpenGLContexts)
    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication(sys.argv[:1])
    app.setApplicationName("handcal")
    collect_on_gui_thread()              # Qt objects in reference cycles die on the GUI thread, between events
    apply_style(app)
    wizard = build_wizard(simulate, data_root, held_poses=held_poses)
    c = wizard.controller
    if c.default_glove == "simulated":
        print("handcal: no 5DT glove found or --simulate given: running on SIMULATED devices", file=sys.stderr)
    for r in c.sessions.recoveries:
        print(f"handcal: {r.session}: " + (f"recovery failed: {r.error}" if r.error else
                                           f"recovered unfinished recording(s) {', '.join(r.trials)}"),
              file=sys.stderr)
    quit_ms = _quit_after_ms()
    if quit_ms is not None:
        def _quit():
            print(f"handcal: window title: {wizard.windowTitle()}", flush=True)
            wizard.reject()
            app.quit()
        QtCore.QTimer.singleShot(quit_ms, _quit)
    wizard.show()
    app.exec()
    c.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(run_wizard("--simulate" in sys.argv or None))
