"""Lab habits (issue 21, point 8): the operator's name and notes on the Subject page, in session.json and the
report; the strip of markers seen / missing on the trial page during a take. (Try it live's degrees:
tests/test_app_try_live.py.)"""
from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip("pytestqt")

import handcal.app.pages.trial_page as trial_page  # noqa: E402
from tests.helpers_sim_clock import WAIT_MS, record_take, step  # noqa: E402
from tests.helpers_wizard import enter_subject, open_wizard, shots_at_sizes, walk_to_trials  # noqa: E402



def test_operator_and_notes_go_to_session_json_and_the_report(qtbot, qapp, tmp_path):
    from handcal.app.services.session_store import SessionStore
    from handcal.calibration.output.report import _devices_html, device_facts

    w = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"), duration_scale=0.6)
    c = w.controller
    try:
        enter_subject(w)
        p = w.subject_page
        p.operator_edit.setText("  A. Kovač ")
        p.notes_edit.setPlainText("Room 21 °C.\nGlove size M, <new> velcro.")
        shots_at_sizes(w, "habits_subject", tmp_path)
        walk_to_trials(w, qtbot)                       # Next from the subject page, on to the first take
        record_take(w.trial_pages["static"], c, qtbot)
        meta = json.loads((c.sessions.folder / "session.json").read_text(encoding="utf-8"))
        assert meta["operator"] == "A. Kovač" and meta["notes"] == "Room 21 °C.\nGlove size M, <new> velcro."
        facts = device_facts(SimpleNamespace(calibration={}, session_path=c.sessions.folder))
        html = _devices_html(facts)
        assert "<td>Operator</td>" in html and "A. Kovač" in html
        assert "Room 21 °C.<br>Glove size M, &lt;new&gt; velcro." in html      # escaped, line breaks kept
        # a continued session keeps them (nothing typed on the later start)
        later = SessionStore(tmp_path / "data", recover=False)
        later.open_for_resume(c.sessions.folder)
        assert (later.operator, later.notes) == ("A. Kovač", meta["notes"])
    finally:
        c.shutdown()


def test_marker_strip_shows_what_the_tracker_sees_during_a_take(qtbot, qapp, tmp_path):
    w = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"), duration_scale=0.6)
    c = w.controller
    try:
        walk_to_trials(w, qtbot)
        page = w.trial_pages["static"]
        page.record_btn.click()
        step(c, trial_page.COUNTDOWN_S + 0.05)
        qtbot.waitUntil(lambda: c.takes.recording, timeout=WAIT_MS)
        step(c, 1.0)
        page.poll()
        strip = page.marker_strip
        assert not strip.isHidden() and list(strip.seen) == list(c.expected_markers())
        # the strip is what the newest frames in the tracker's buffer hold, marker by marker
        _, pts = c.devices.tracker.buffer.latest(int(trial_page.MARKER_STRIP_WINDOW_S * c.devices.tracker.rate_hz))
        seen_now = np.isfinite(pts).all(axis=2).mean(axis=0) >= 0.8
        names = list(c.devices.tracker.names)
        assert strip.seen == {lab: bool(seen_now[names.index(lab)]) for lab in strip.seen}
        assert strip.summary().endswith(f"of {len(strip.seen)} markers seen")
        painted = strip.repaints
        page.poll()
        assert strip.repaints == painted            # nothing changed: no repaint
        c.devices.tracker.occlusion = 0.9                   # the cameras lose most markers
        step(c, 0.5)
        page.poll()
        _, pts = c.devices.tracker.buffer.latest(int(trial_page.MARKER_STRIP_WINDOW_S * c.devices.tracker.rate_hz))
        seen_now = np.isfinite(pts).all(axis=2).mean(axis=0) >= 0.8
        assert strip.seen == {lab: bool(seen_now[names.index(lab)]) for lab in strip.seen}
        assert not all(strip.seen.values()) and strip.repaints > painted
        assert strip.toolTip().startswith("Missing now: ")
        shots_at_sizes(w, "habits_marker_strip", tmp_path)
    finally:
        c.shutdown()


def test_marker_strip_marks_a_hidden_marker(qtbot, qapp, tmp_path):
    """A marker the tracker does not see is red, the others green; when it shows again, green."""
    from handcal.app.marker_strip import MarkerStrip
    strip = MarkerStrip()
    qtbot.addWidget(strip)
    strip.resize(780, 20)
    labels = ("CAP", "MCP2", "MCP3")
    assert strip.set_seen(dict.fromkeys(labels, True))
    assert strip.set_seen({"CAP": True, "MCP2": False, "MCP3": True})
    assert strip.summary() == "2 of 3 markers seen" and strip.toolTip() == "Missing now: MCP2"
    img = strip.grab().toImage()
    x = [int(img.width() * f) for f in (0.2, 0.55, 0.95)]          # inside the three chips, above their text
    colours = [img.pixelColor(xi, 3) for xi in x]
    assert colours[1].red() > 180 and colours[1].green() < 80         # MCP2 red
    assert colours[0].green() > 120 and colours[0].red() < 80         # CAP green
    assert not strip.set_seen({"CAP": True, "MCP2": False, "MCP3": True})   # the same: no repaint
