"""Bad input through the CLI: exit 2, one line naming the file and the problem, nothing changed.

Table-driven over the cases of the robustness issue; each case mutates a copy of a small simulated
session (or of its calibration file) and runs one `handcal` command in-process.
"""
from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from handcal.app.cli.main import main
from handcal.devices.markers import MarkerData


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A small simulated session and its calibration file, made once."""
    root = tmp_path_factory.mktemp("bad_input")
    session = root / "session"
    assert main(["simulate", str(session), "--seed", "5", "--duration-scale", "0.2"]) == 0
    assert main(["process", str(session), "-o", str(root / "cal")]) == 0
    return session, root / "cal" / "calibration.json"


def _snapshot(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


# -- mutations: each takes the session copy (and calibration copy) and returns (args, expected words)
def _json_edit(fn):
    def mutate(s: Path, cal: Path):
        meta = json.loads((s / "session.json").read_text())
        fn(meta)
        (s / "session.json").write_text(json.dumps(meta))
    return mutate


def _trial(meta, name):
    return next(t for t in meta["trials"] if t["name"] == name)


def _rewrite_c3d(s: Path, name: str, fn):
    from handcal.devices.files.c3d_io import read_c3d, write_c3d

    m = read_c3d(s / name)
    write_c3d(s / name, fn(m))


def _drop_label(m, label):
    keep = [lab for lab in m.labels if lab.upper() != label]
    return m.subset(keep)


def _nan_label(m, label):
    pts = m.points.copy()
    pts[:, m.index(label)] = np.nan
    return m.with_points(pts)


def _edit_glove(s: Path, name: str, fn):
    p = s / name
    lines = p.read_text().splitlines()
    p.write_text("\n".join(fn(lines)) + "\n")


def _set_cell(lines, row, col, value):
    cells = lines[row].split(",")
    cells[col] = value
    lines[row] = ",".join(cells)
    return lines


def _drop_column(lines, col):
    return [",".join(c for i, c in enumerate(line.split(",")) if i != col) for line in lines]


def _cal_edit(fn):
    def mutate(s: Path, cal: Path):
        data = json.loads(cal.read_text())
        fn(data)
        cal.write_text(json.dumps(data))
    return mutate


PROCESS = ["process", "{s}", "-o", "{out}"]
ANGLES = ["angles", "{s}", "--method", "reference", "-o", "{out}"]
APPLY = ["apply", "{cal}", "{s}/flexion_v1.glove.csv", "-o", "{out}"]

CASES = {
    "truncated C3D": (lambda s, c: (s / "static.c3d").write_bytes((s / "static.c3d").read_bytes()[:3000]),
                      ANGLES, ["static.c3d"]),
    "not a C3D": (lambda s, c: (s / "mcp_fe.c3d").write_text("this is not a c3d file\n" * 40), ANGLES, ["mcp_fe.c3d"]),
    "C3D without a required label": (lambda s, c: _rewrite_c3d(s, "static.c3d", lambda m: _drop_label(m, "CAP")),
                                     ANGLES, ["static.c3d", "CAP"]),
    "dorsum markers NaN throughout": (lambda s, c: _rewrite_c3d(s, "static.c3d",
                                                                lambda m: _nan_label(_nan_label(m, "MCP2"), "CAP")),
                                      ANGLES, ["static.c3d", "CAP", "MCP2", "hand frame"]),
    "labels not in the file": (lambda s, c: _rewrite_c3d(s, "static.c3d", lambda m: MarkerData(
        tuple(f"M{i}" for i in range(len(m.labels))), m.points, m.rate_hz)), ANGLES,
                               ["static.c3d", "not in the file", "M0", "labels"]),
    "markers in metres, file says mm": (lambda s, c: [_rewrite_c3d(s, f"{k}.c3d", lambda m: m.with_points(m.points / 1000))
                                                      for k in ("static", "mcp_fe", "pip_dip_fe")], ANGLES,
                                        ["static.c3d", "metres"]),
    "a hand of the other side": (_json_edit(lambda m: m["subject"].update(side="left")), ANGLES,
                                 ["session.json", "subject.side", "right hand"]),
    "unknown label preset": (_json_edit(lambda m: m.update(labels="no-such-preset")), ANGLES,
                             ["session.json", "labels", "no-such-preset", "qualisys-dfki-glove"]),
    "window outside the take": (_json_edit(lambda m: _trial(m, "static").update(window_s=[500, 510])), ANGLES,
                                ["session.json", "window_s", "static.c3d"]),
    "glove non-numeric cell": (lambda s, c: _edit_glove(s, "flexion.glove.csv", lambda l: _set_cell(l, 5, 3, "abc")),
                               PROCESS, ["flexion.glove.csv", "row"]),
    "glove missing column": (lambda s, c: _edit_glove(s, "flexion.glove.csv", lambda l: _drop_column(l, 4)),
                             PROCESS, ["flexion.glove.csv", "index_near"]),
    "glove duplicated time_s": (lambda s, c: _edit_glove(s, "flexion.glove.csv",
                                                         lambda l: _set_cell(l, 3, 0, l[2].split(",")[0])),
                                PROCESS, ["flexion.glove.csv", "time_s"]),
    "glove decreasing time_s": (lambda s, c: _edit_glove(s, "flexion.glove.csv", lambda l: _set_cell(l, 4, 0, "0.0")),
                                PROCESS, ["flexion.glove.csv", "time_s"]),
    "glove no rows": (lambda s, c: _edit_glove(s, "flexion.glove.csv", lambda l: l[:1]), PROCESS, ["flexion.glove.csv"]),
    "session.json not JSON": (lambda s, c: (s / "session.json").write_text("{ not json"), PROCESS, ["session.json"]),
    "session.json lacks a field": (_json_edit(lambda m: m["subject"].pop("hand_length_mm")), PROCESS,
                                   ["session.json", "hand_length_mm"]),
    "unknown trial kind": (_json_edit(lambda m: _trial(m, "mcp_fe").update(kind="wiggle")), PROCESS,
                           ["session.json", "wiggle"]),
    "trial file outside (../)": (_json_edit(lambda m: _trial(m, "mcp_fe").update(markers="../x.c3d")), PROCESS,
                                 ["session.json", "../x.c3d"]),
    "trial file outside (absolute)": (_json_edit(lambda m: _trial(m, "mcp_fe").update(markers="/etc/passwd")),
                                      PROCESS, ["session.json", "/etc/passwd"]),
    "subject id with a separator": (_json_edit(lambda m: m["subject"].update(id="S01/../../x")), PROCESS,
                                    ["session.json", "S01/../../x"]),
    "calibration unknown version": (_cal_edit(lambda d: d.update(version=99)), APPLY, ["calibration.json", "version"]),
    "calibration failing the schema": (_cal_edit(lambda d: d.pop("lag_s")), APPLY, ["calibration.json", "lag_s"]),
    "calibration missing a sensor": (_cal_edit(lambda d: d["sensors"].pop("index_far")), APPLY,
                                     ["index_far"]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_input_gives_one_line_and_exit_2(case, base, tmp_path, capsys):
    mutate, command, words = CASES[case]
    session, cal = base
    s = tmp_path / "session"
    shutil.copytree(session, s)
    c = tmp_path / "calibration.json"
    shutil.copy(cal, c)
    mutate(s, c)
    before_s, before_c = _snapshot(s), c.read_bytes()
    out = tmp_path / "out"
    args = [a.format(s=s, cal=c, out=out) for a in command]
    capsys.readouterr()
    rc = main(args)
    err = capsys.readouterr().err
    assert rc == 2, f"{case}: exit {rc}, stderr: {err!r}"
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, f"{case}: expected one line, got {err!r}"
    assert "Traceback" not in err
    for w in words:
        assert w.lower() in lines[0].lower(), f"{case}: {w!r} not named in {lines[0]!r}"
    assert not out.exists(), f"{case}: partial output left at {out}"
    assert _snapshot(s) == before_s and c.read_bytes() == before_c, f"{case}: an input file was changed"


def test_usage_error_is_one_line(capsys):
    assert main(["angles"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "session" in err[0]


def test_missing_session_folder(tmp_path, capsys):
    assert main(["process", str(tmp_path / "nope")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nope" in err[0]
