"""One place decides each input's valid range (handcal.core.input_ranges); every layer says it in its words."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from handcal.app.cli.main import main
from handcal.core.errors import InputError
from handcal.core.records import Subject
from handcal.devices.files.session_io import load_session
from handcal.hand_model import HandModel
from handcal.core.input_ranges import HAND_LENGTH_MM, PALM_WIDTH_MM, RATE_HZ, hand_problems

SAMPLE = Path(__file__).resolve().parents[1] / "assets" / "sample_session"

BAD = [  # (hand length, palm width, the field at fault)
    (99.0, 85.0, "hand_length_mm"), (300.5, 85.0, "hand_length_mm"), ("big", 85.0, "hand_length_mm"),
    (190.0, 49.0, "palm_width_mm"), (190.0, 151.0, "palm_width_mm"), (120.0, 121.0, "palm_width_mm"),
    (float("nan"), 85.0, "hand_length_mm"), (True, 85.0, "hand_length_mm"),
]


def test_the_ranges():
    assert HAND_LENGTH_MM.problem(100.0) is None and HAND_LENGTH_MM.problem(300.0) is None
    assert "100-300 mm" in HAND_LENGTH_MM.problem(99.9) and "50-150 mm" in PALM_WIDTH_MM.problem(151)
    assert RATE_HZ.problem(60.0) is None and RATE_HZ.problem(0.0) and RATE_HZ.problem(-1) and RATE_HZ.problem("x")
    assert hand_problems(190.0, 85.0) == {}


@pytest.mark.parametrize("length,width,field", BAD)
def test_records_and_hand_model_say_the_same(length, width, field):
    problem = hand_problems(length, width)[field]
    with pytest.raises(InputError) as rec:
        Subject("S01", "right", length, width)
    assert str(rec.value) == f"subject.{field}: {problem}"
    with pytest.raises(ValueError) as hm:
        HandModel.anthropometric(length, width)
    assert str(hm.value) == f"{field}: {problem}"


def test_session_json_and_cli_say_the_same(tmp_path, capsys):
    session = tmp_path / "s"
    shutil.copytree(SAMPLE, session)
    meta = json.loads((session / "session.json").read_text())
    meta["subject"]["hand_length_mm"] = 350
    (session / "session.json").write_text(json.dumps(meta))
    problem = HAND_LENGTH_MM.problem(350)
    with pytest.raises(InputError) as err:
        load_session(session)
    assert str(err.value).endswith(f"subject.hand_length_mm: {problem}")
    assert main(["angles", str(session), "--method", "reference", "-o", str(tmp_path / "out")]) == 2
    line = capsys.readouterr().err.strip()
    assert line.endswith(f"subject.hand_length_mm: {problem}") and "\n" not in line
    assert not (tmp_path / "out").exists()
    meta["subject"]["hand_length_mm"] = 190
    meta["tracker"]["rate_hz"] = -60
    (session / "session.json").write_text(json.dumps(meta))
    with pytest.raises(InputError) as err:
        load_session(session)
    assert RATE_HZ.problem(-60) in str(err.value)
    assert main(["labels", str(SAMPLE / "static.c3d"), "--rate", "0"]) == 2
    assert capsys.readouterr().err.strip() == f"handcal: --rate: {RATE_HZ.problem(0.0)}"
