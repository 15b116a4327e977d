"""`handcal batch`: every session of a study, one row each; a failing session is a row with its error, an
unchanged rerun redoes nothing, `--jobs 1` writes the same files as the pool; bad input exits 2 writing nothing."""
from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import pytest

from handcal.app.cli.main import main


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """Three short simulated sessions (two subjects, one with two visits) and one broken session."""
    root = tmp_path_factory.mktemp("study") / "study"
    for rel, seed in (("S01/visit1", 11), ("S01/visit2", 12), ("S02/visit1", 13)):
        assert main(["simulate", str(root / rel), "--seed", str(seed), "--duration-scale", "0.25"]) == 0
    bad = root / "S03" / "visit1"
    shutil.copytree(root / "S02" / "visit1", bad)
    meta = json.loads((bad / "session.json").read_text())
    meta["trials"] = [t for t in meta["trials"] if t["kind"] != "static"]     # no static trial: process fails
    (bad / "session.json").write_text(json.dumps(meta))
    return root


def _rows(out: Path) -> list[dict]:
    with open(out / "summary.csv", newline="") as f:
        return list(csv.DictReader(f))


def _files(folder: Path) -> dict:
    """{relative path: text} of every output, the calibration's `created` stamp left out (it is the clock)."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if not p.is_file():
            continue
        text = p.read_text(encoding="utf-8")
        if p.name == "calibration.json":
            d = json.loads(text)
            d.pop("created")
            text = json.dumps(d, sort_keys=True)
        elif p.name == "report.html":
            import re
            text = re.sub(r"Made [^<]* by handcal", "Made - by handcal", text)
        out[p.relative_to(folder).as_posix()] = text
    return out


def test_batch_rows_failure_rerun_and_jobs(study, tmp_path, capsys):
    out2 = tmp_path / "out2"
    assert main(["batch", str(study), "-o", str(out2), "--jobs", "2"]) == 0
    cap = capsys.readouterr()
    progress = [line for line in cap.out.splitlines() if line.startswith("[")]
    assert len(progress) == 4                                   # one line per session
    assert "S03/visit1" in cap.err and "warning" in cap.err
    rows = _rows(out2)
    assert [r["session"] for r in rows] == ["S01/visit1", "S01/visit2", "S02/visit1", "S03/visit1"]
    good, bad = rows[:3], rows[3]
    assert all(r["status"] == "ok" and r["verdict"] in ("PASS", "CHECK", "FAIL") for r in good)
    assert [r["subject"] for r in good] == ["SIM011", "SIM012", "SIM013"]
    assert bad["status"].startswith("error: ") and "static" in bad["status"] and bad["verdict"] == ""
    assert "\n" not in bad["status"]
    header = list(rows[0])
    assert header[:4] == ["session", "subject", "date", "verdict"] and header[-2:] == ["warnings", "status"]
    assert "index_near_rms_deg" in header
    assert all(float(good[0][c]) > 0 for c in header if c.endswith("_rms_deg") and good[0][c])
    for r in good:
        assert (out2 / r["session"] / "calibration.json").is_file() and (out2 / r["session"] / "report.html").is_file()
    assert not (out2 / "S03" / "visit1" / "calibration.json").exists()
    page = (out2 / "summary.html").read_text()
    assert "<th>Index MCP</th>" in page and "S01/visit1/report.html" in page and "<script" not in page
    assert "index_near" not in page                              # plain names, not the code's

    # an unchanged rerun processes nothing (the failed session is tried again) and writes the same summary
    before = {p: p.stat().st_mtime_ns for p in out2.rglob("calibration.json")}
    assert main(["batch", str(study), "-o", str(out2)]) == 0
    cap = capsys.readouterr()
    assert sum(line.startswith("[") and "up to date" in line for line in cap.out.splitlines()) == 3
    assert "1 processed, 3 up to date, 1 failed" in cap.out
    assert {p: p.stat().st_mtime_ns for p in out2.rglob("calibration.json")} == before
    assert _rows(out2) == rows

    # --jobs 1 (one after another in this process) gives the same files as the pool
    out1 = tmp_path / "out1"
    assert main(["batch", str(study), "-o", str(out1), "--jobs", "1"]) == 0
    capsys.readouterr()
    assert _files(out1) == _files(out2)


def test_changed_input_is_redone(study, tmp_path, capsys):
    s = tmp_path / "study"
    shutil.copytree(study / "S01", s / "S01")
    out = tmp_path / "out"
    assert main(["batch", str(s), "-o", str(out), "--jobs", "1"]) == 0
    capsys.readouterr()
    glove = s / "S01" / "visit2" / "flexion.glove.csv"
    glove.write_bytes(glove.read_bytes() + b"\n")              # one byte more in one input file
    assert main(["batch", str(s), "-o", str(out), "--jobs", "1"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert any("S01/visit1: up to date" in line for line in lines)
    assert any("S01/visit2: ok" in line for line in lines)


@pytest.mark.parametrize("case", ["empty", "inside", "itself", "jobs"])
def test_bad_input_exit_2_nothing_written(study, tmp_path, capsys, case):
    before = sorted(p for p in study.rglob("*"))
    if case == "empty":
        (tmp_path / "nothing" / "here").mkdir(parents=True)
        args, words = ["batch", str(tmp_path / "nothing"), "-o", str(tmp_path / "o")], "no session folder"
    elif case == "inside":
        args, words = ["batch", str(study), "-o", str(study / "S01" / "visit1" / "out")], "inside the session"
    elif case == "itself":
        args, words = ["batch", str(study), "-o", str(study)], "study folder itself"
    else:
        args, words = ["batch", str(study), "-o", str(tmp_path / "o"), "--jobs", "0"], "--jobs"
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err and "Traceback" not in err
    assert sorted(p for p in study.rglob("*")) == before
    assert not (tmp_path / "o").exists()
