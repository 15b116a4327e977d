"""Lab habits (issue 21, point 8): the operator's name and notes on the Subject page, in session.json and the
report; the strip of markers seen / missing on the trial page during a take. (Try it live's degrees:
tests/test_app_try_live.py.)"""
from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("pytestqt")
from PySide6 import QtWidgets  # noqa: E402

import app.pages.trial_page as trial_page  # noqa: E402
from tests.helpers_sim_clock import WAIT_MS, record_take, step  # noqa: E402
from tests.helpers_wizard import enter_subject, next_page, open_wizard, save_shot, walk_to_trials  # noqa: E402


def _shots(w, name, tmp_path):
    for size, tag in (((1280, 800), "1280"), ((1024, 700), "1024"), ((1280, 800), "resized")):
        w.resize(*size)
        QtWidgets.QApplication.processEvents()
        save_shot(w, f"{name}_{tag}", tmp_path)


def test_operator_and_notes_go_to_session_json_and_the_report(qtbot, qapp, tmp_path):
    from app.services.session_store import SessionStore
    from calibration.report import _devices_html, device_facts

    w = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"), duration_scale=0.6)
    c = w.controller
    try:
        enter_subject(w)
        p = w.subject_page
        p.operator_edit.setText("  A. Kovač ")
        p.notes_edit.setPlainText("Room 21 °C.\nGlove size M, <new> velcro.")
        _shots(w, "habits_subject", tmp_path)
        walk_to_trials(w, qtbot)                       # Next from the subject page, on to the first take
        record_take(w.trial_pages["static"], c, qtbot)
        meta = json.loads((c.session_folder / "session.json").read_text(encoding="utf-8"))
        assert meta["operator"] == "A. Kovač" and meta["notes"] == "Room 21 °C.\nGlove size M, <new> velcro."
        facts = device_facts(SimpleNamespace(calibration={}, session_path=c.session_folder))
        html = _devices_html(facts)
        assert "<td>Operator</td>" in html and "A. Kovač" in html
        assert "Room 21 °C.<br>Glove size M, &lt;new&gt; velcro." in html      # escaped, line breaks kept
        # a continued session keeps them (nothing typed on the later start)
        later = SessionStore(tmp_path / "data", recover=False)
        later.open_for_resume(c.session_folder)
        assert (later.operator, later.notes) == ("A. Kovač", meta["notes"])
    finally:
        c.shutdown()
