"""handcal is installed as ONE `handcal` namespace (pyproject.toml: package-dir {"handcal" = "."}).

(a) the pyproject `packages` list is exactly the folders with an __init__.py, and the package data keeps the
calibration file's JSON Schema; (b) a wheel built from the checkout, unpacked beside a lab's own packages
named `app`, `devices`, `calibration`, `hand_model` and `core`, runs handcal (labels, simulate, process) from
the wheel while the lab's packages keep their values.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
TOP = ("core", "hand_model", "devices", "calibration", "app")
SCHEMA = "calibration/output/schema/calibration.schema.json"


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))


def _packages_on_disk() -> list[str]:
    found = []
    for top in TOP:
        for init in (ROOT / top).rglob("__init__.py"):
            if "__pycache__" not in init.parts:
                found.append("handcal." + ".".join(init.parent.relative_to(ROOT).parts))
    return sorted(found)


def test_the_packages_list_is_every_folder_with_an_init():
    setup = _pyproject()["tool"]["setuptools"]
    assert setup["package-dir"] == {"handcal": "."}
    listed = setup["packages"]
    assert len(listed) == len(set(listed)), "a package is listed twice"
    assert sorted(listed) == _packages_on_disk()


def test_the_package_data_keeps_the_schema():
    data = _pyproject()["tool"]["setuptools"]["package-data"]
    here = ROOT / "calibration" / "output"
    kept = {p.relative_to(here).as_posix() for pat in data.get("handcal.calibration.output", []) for p in here.glob(pat)}
    assert Path(SCHEMA).relative_to("calibration/output").as_posix() in kept, kept


# ------------------------------------------------------------------ (b) the installed layout
_SHADOWS = ("app", "devices", "calibration", "hand_model", "core")

_SCRIPT = r'''
import importlib, json, os, sys
from pathlib import Path

SITE, SHADOW, ROOT, OUT = (Path(p).resolve() for p in sys.argv[1:5])
# the venv that runs the tests may hold an editable install of a checkout (a meta-path finder and a path hook);
# a lab's environment has none: take them out so only TMP/site can provide handcal
sys.meta_path[:] = [f for f in sys.meta_path if not getattr(f, "__module__", "").startswith("__editable__")]
sys.path[:] = [p for p in sys.path if "__editable__" not in p]
sys.path_importer_cache.clear()

shadows = {n: importlib.import_module(n) for n in %(shadows)r}
import handcal
from handcal.app.cli.main import main

codes = {}
codes["labels"] = main(["labels", str(ROOT / "assets" / "sample_session" / "static.c3d")])
codes["simulate"] = main(["simulate", "--seed", "1", "--duration-scale", "0.3", str(OUT / "session")])
codes["process"] = main(["process", "-o", str(OUT / "calibration"), str(OUT / "session")])

from handcal.calibration.output.calibration_file import load_calibration, validate_calibration, SCHEMA_PATH
validate_calibration(load_calibration(OUT / "calibration" / "calibration.json"))

ours = {}
for name, mod in list(sys.modules.items()):
    if name == "handcal" or name.startswith("handcal."):
        where = getattr(mod, "__file__", None) or next(iter(getattr(mod, "__path__", [])), None)
        ours[name] = str(Path(where).resolve()) if where else None
print(json.dumps({
    "codes": codes,
    "markers": {n: getattr(m, "MARKER", None) for n, m in shadows.items()},
    "marker_files": {n: str(Path(m.__file__).resolve()) for n, m in shadows.items()},
    "submarkers": {"core.errors": sys.modules["core.errors"].MARKER,
                   "devices.live": sys.modules["devices.live"].MARKER},
    "handcal_path": [str(Path(p).resolve()) for p in handcal.__path__],
    "schema": str(Path(SCHEMA_PATH).resolve()),
    "ours": ours,
}))
'''


def _build_wheel(src: Path, dist: Path) -> tuple[Path, str]:
    """The wheel of `src` -> (path, how it was built). --no-build-isolation first (no index needed); the venv's
    setuptools 65.5 has no bdist_wheel of its own (that needs the `wheel` package, or setuptools >= 70.1),
    so where it fails for that reason the wheel is built the ordinary way, in an isolated build environment."""
    base = [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(dist)]
    env = {**os.environ, "PIP_DISABLE_PIP_VERSION_CHECK": "1"}
    run = subprocess.run(base + ["--no-build-isolation", str(src)], capture_output=True, text=True, env=env,
                         timeout=300)
    how = "pip wheel --no-build-isolation"
    if run.returncode != 0 and "bdist_wheel" in run.stdout + run.stderr:
        run = subprocess.run(base + [str(src)], capture_output=True, text=True, env=env, timeout=300)
        how = "pip wheel (isolated: this environment's setuptools cannot build a wheel without `wheel`)"
    assert run.returncode == 0, f"{how} failed:\n{run.stdout[-3000:]}\n{run.stderr[-3000:]}"
    wheels = list(dist.glob("handcal-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0], how


def test_an_installed_wheel_runs_beside_a_labs_own_app_and_devices(tmp_path):
    probe = subprocess.run([sys.executable, "-m", "pip", "wheel", "--help"], capture_output=True, text=True)
    if probe.returncode != 0:
        pytest.skip(f"`pip wheel` is not available in this environment ({probe.stderr.strip()[:200]})")
    # build from a copy of the checkout: a build writes build/ and handcal.egg-info into the source folder
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".git", "build", "*.egg-info", "__pycache__",
                                                             ".venv", ".pytest_cache", ".hypothesis", "out"))
    wheel, how = _build_wheel(src, tmp_path / "dist")
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
        zf.extractall(tmp_path / "site")
    assert f"handcal/{SCHEMA}" in names, f"{how}: the schema is not in the wheel"
    tops = {n.split("/")[0] for n in names}
    assert tops == {"handcal", wheel.name.split("-py")[0] + ".dist-info"}, tops    # nothing else at the top

    shadow = tmp_path / "shadow"
    for name in _SHADOWS:
        (shadow / name).mkdir(parents=True)
        (shadow / name / "__init__.py").write_text(f"MARKER = 'lab-{name}'\n", encoding="utf-8")
    (shadow / "core" / "errors.py").write_text("MARKER = 'lab-core.errors'\n", encoding="utf-8")
    (shadow / "devices" / "live.py").write_text("MARKER = 'lab-devices.live'\n", encoding="utf-8")
    script = tmp_path / "run_installed.py"
    script.write_text(_SCRIPT % {"shadows": _SHADOWS + ("core.errors", "devices.live")}, encoding="utf-8")
    out = tmp_path / "out"
    out.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP")}
    env.update(PYTHONPATH=os.pathsep.join([str(shadow), str(tmp_path / "site")]), HANDCAL_SOUND="0",
               QT_QPA_PLATFORM="offscreen", PYTHONDONTWRITEBYTECODE="1")
    run = subprocess.run([sys.executable, str(script), str(tmp_path / "site"), str(shadow), str(ROOT), str(out)],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=240)
    assert run.returncode == 0, f"{run.stdout[-3000:]}\n{run.stderr[-3000:]}"
    import json
    got = json.loads(run.stdout.strip().splitlines()[-1])

    assert got["codes"] == {"labels": 0, "simulate": 0, "process": 0}, got["codes"]
    assert got["markers"] == {n: f"lab-{n}" for n in _SHADOWS + ("core.errors", "devices.live")}
    assert got["submarkers"] == {"core.errors": "lab-core.errors", "devices.live": "lab-devices.live"}
    assert all(Path(f).is_relative_to(shadow.resolve()) for f in got["marker_files"].values())
    site = (tmp_path / "site").resolve()
    assert got["handcal_path"] == [str(site / "handcal")], got["handcal_path"]
    assert Path(got["schema"]).is_relative_to(site)
    stray = {n: f for n, f in got["ours"].items() if f is None or not Path(f).is_relative_to(site)}
    assert not stray, f"handcal modules not from the wheel: {stray}"
    assert len(got["ours"]) > 50
    for f in ("session/session.json", "session/static.c3d", "session/static.glove.csv",
              "calibration/calibration.json", "calibration/report.html"):
        assert (out / f).is_file(), f
