"""The wizard's services (app/services) are plain Python: importing every one pulls in no Qt."""
import subprocess
import sys


def test_services_import_no_qt():
    code = (
        "import sys, pkgutil, importlib\n"
        "import handcal.app.services as pkg\n"
        "names = [m.name for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + '.')]\n"
        "for n in names:\n"
        "    importlib.import_module(n)\n"
        "import handcal.app.controller\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('PySide6', 'pyqtgraph', 'PyQt5', 'PyQt6', 'shiboken6'))\n"
        "print(len(names), ','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    n, bad = out.stdout.strip().split(" ", 1) if " " in out.stdout.strip() else (out.stdout.strip(), "")
    assert int(n) >= 8, f"expected the eight service modules, found {n}"
    assert bad == "", f"Qt pulled in by handcal.app.services or the controller: {bad}"
