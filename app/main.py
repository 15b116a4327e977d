"""Entry point of the wizard: `run_wizard(simulate=None, data_root=None) -> exit code`.

simulate=None: simulated devices when no 5DT glove is found on USB; True: always simulated.
The window says plainly when it runs on simulated devices (banner and title).
"""
from __future__ import annotations

import logging
import sys


def build_wizard(simulate: bool | None = None, data_root=None, speed: float = 1.0, validation_repeats: int = 2,
                 glove_enumerator=None, duration_scale: float = 1.0):
    """Create the controller and the wizard (a QApplication must exist). Returns the wizard."""
    from app.controller import WizardController
    from app.wizard import CalibrationWizard
    controller = WizardController(data_root, simulate=simulate, speed=speed,
                                  validation_repeats=validation_repeats, glove_enumerator=glove_enumerator,
                                  duration_scale=duration_scale)
    return CalibrationWizard(controller)


def run_wizard(simulate: bool | None = None, data_root=None) -> int:
    """Open the calibration wizard; returns 0 when it finished or was quit normally."""
    from PySide6 import QtWidgets
    from app.style import apply_style
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication(sys.argv[:1])
    app.setApplicationName("handcal")
    apply_style(app)
    wizard = build_wizard(simulate, data_root)
    c = wizard.controller
    if c.default_glove == "simulated":
        print("handcal: no 5DT glove found or --simulate given: running on SIMULATED devices", file=sys.stderr)
    wizard.show()
    app.exec()
    c.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(run_wizard("--simulate" in sys.argv or None))
