"""The back end (core, hand_model, devices, calibration) and the CLI (app.cli) import no Qt: they run without a display."""
import subprocess
import sys

QT = ("PySide6", "pyqtgraph", "PyQt5", "PyQt6", "shiboken6")


def _qt_pulled_in_by(packages) -> list[str]:
    code = (
        "import sys, pkgutil, importlib\n"
        f"for name in {tuple(packages)!r}:\n"
        "    pkg = importlib.import_module(name)\n"
        "    for m in pkgutil.walk_packages(pkg.__path__, name + '.'):\n"
        "        importlib.import_module(m.name)\n"
        f"bad = sorted(m for m in sys.modules if m.split('.')[0] in {QT!r})\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return [m for m in out.stdout.strip().split(",") if m]


def test_backend_imports_no_qt():
    bad = _qt_pulled_in_by(["handcal.core", "handcal.hand_model", "handcal.devices", "handcal.calibration"])
    assert not bad, f"Qt pulled in by the back end: {bad}"


def test_the_cli_imports_no_qt():
    bad = _qt_pulled_in_by(["handcal.app.cli"])
    assert not bad, f"Qt pulled in by the CLI: {bad}"


def test_the_wizard_is_seen_importing_qt():
    """The check itself: the wizard's package does pull Qt in, and this test sees it."""
    assert "PySide6" in _qt_pulled_in_by(["handcal.app.pages"])
