"""The back-end packages import no Qt: they must run without a display."""
import subprocess
import sys


def test_backend_imports_no_qt():
    code = (
        "import sys, pkgutil, importlib\n"
        "import hand_model, calibration, devices\n"
        "for pkg in (hand_model, calibration, devices):\n"
        "    for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + '.'):\n"
        "        importlib.import_module(m.name)\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('PySide6', 'pyqtgraph', 'PyQt5', 'PyQt6', 'shiboken6'))\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"Qt pulled in by the back-end: {out.stdout}"
