"""No dead ends (issue 21, point 4): before the first take the Markers page says what the markers allow for
the chosen method (a lab file checked in files mode, the stream's labels live), and blocks, or asks for
consent to a reduced calibration; after a take, a labels problem a map cannot fix says so and what to do.

The lab's files are the C3D files of a simulated session with markers left out."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("pytestqt")
from PySide6 import QtWidgets  # noqa: E402

from tests.helpers_sim_clock import WAIT_MS, pass_glove_check, record_take  # noqa: E402
from tests.helpers_wizard import next_page, open_wizard, run_paused, save_shot, simulator_session  # noqa: E402
from tests.helpers_wizard import shots_at_sizes, to_devices, use_lsl_stream  # noqa: E402

SPEED = float("inf")


@pytest.fixture(scope="module")
def lab_session(tmp_path_factory) -> Path:
    return simulator_session(tmp_path_factory, "lab_check", duration_scale=0.6, validation_repeats=0)


def _export_without(src: Path, dst: Path, drop, seconds=None) -> Path:
    """The lab's file of a take with the markers whose labels start with `drop` left out."""
    from handcal.devices.files.c3d_io import write_c3d
    from handcal.devices.markers import MarkerData
    from handcal.devices.files.session_io import read_markers
    m = read_markers(src)
    keep = [i for i, lab in enumerate(m.labels) if not lab.startswith(tuple(drop))]
    n = m.points.shape[0] if seconds is None else int(round(seconds * m.rate_hz)) + 1
    dst.parent.mkdir(parents=True, exist_ok=True)
    write_c3d(dst, MarkerData(tuple(m.labels[i] for i in keep), m.points[:n, keep], m.rate_hz))
    return dst



def _to_markers(w, qtbot, tracker="files"):
    to_devices(w, qtbot, tracker=tracker)
    run_paused(w, qtbot)
    qtbot.waitUntil(w.devices_page.isComplete, timeout=WAIT_MS)
    next_page(w, qtbot)
    pass_glove_check(w, qtbot)
    next_page(w, qtbot)
    assert w.currentPage() is w.markers_page
    return w.markers_page


def test_files_without_mcp_and_dip_markers_block_and_without_dip_ask_first(qtbot, qapp, tmp_path, lab_session):
    w = open_wizard(qtbot, qapp, tmp_path, speed=SPEED, duration_scale=0.6)
    c = w.controller
    nxt = w.button(QtWidgets.QWizard.NextButton)
    try:
        mp = _to_markers(w, qtbot)
        mp.poll()
        assert not mp.isComplete() and not nxt.isEnabled()          # nothing checked yet: nothing known
        assert "Check a lab file's labels first" in mp.support.text()
        # a lab file without the MCP and DIP markers: no hand frame, no angle; the map cannot be used
        bad = _export_without(lab_session / "static.c3d", tmp_path / "lab" / "no_mcp_dip.c3d", ("MCP", "DIP"))
        dlg = mp.check_marker_file(bad)
        assert not dlg.use_btn.isEnabled() and "cannot be used" in dlg.problem.text()
        assert "it needs three markers on the back of the hand" in dlg.summary.text()
        save_shot(dlg, "check_dialog_no_hand_frame", tmp_path)
        dlg.reject()
        mp.poll()
        assert not mp.isComplete() and not nxt.isEnabled()
        # a lab file without the DIP markers: a reduced calibration, said plainly; Next only once agreed
        no_dip = _export_without(lab_session / "static.c3d", tmp_path / "lab" / "no_dip.c3d", ("DIP",))
        dlg = mp.check_marker_file(no_dip)
        assert dlg.use_btn.isEnabled() and "Reduced calibration" in dlg.summary.text()
        dlg.use_btn.click()
        mp.poll()
        text = mp.support.text()
        assert text.startswith("no_dip.c3d: Reduced calibration") and "knuckle (MCP) flexion" in text, text
        assert "no DIP markers" in text and "Index: spread, knuckle (MCP) flexion only (no DIP2)" in \
            mp.support_detail.text()
        assert not mp.agree.isHidden() and not mp.agree.isChecked()
        w.devices_page._show_files_map()             # the Devices page says it under the files map too
        assert w.devices_page.files_support.text().startswith("Checked with no_dip.c3d: Reduced calibration")
        w.refresh_steps()
        assert not mp.isComplete() and not nxt.isEnabled()
        shots_at_sizes(w, "check_markers_reduced", tmp_path)
        mp.agree.setChecked(True)
        assert mp.isComplete() and nxt.isEnabled()
        assert c.expected_markers() == tuple(lab for lab in c.required_markers() if not lab.startswith("DIP"))
        # the reduced set agreed, the take's file without DIP markers imports without a labels problem
        mp.full.setChecked(False)                      # another method: asked again
        mp.reduced.setChecked(True)
        mp.poll()
        assert "thumb angles only" in mp.support.text() and not mp.agree.isChecked() and not mp.isComplete()
        mp.full.setChecked(True)
        mp.poll()
        mp.agree.setChecked(True)
        next_page(w, qtbot)
        page = w.trial_pages["static"]
        record_take(page, c, qtbot)
        seconds = 0.6 * 5.0
        page.files_box.choose_marker_file(_export_without(lab_session / "static.c3d", tmp_path / "lab" / "take1.c3d",
                                                ("DIP",), seconds))
        st = c.takes.trials["static"]
        assert st.labels_problem is None and st.marker_error is None and st.report is not None
        assert not any("DIP" in m for m in st.report.messages), st.report.messages
        meta = json.loads((c.sessions.folder / "session.json").read_text())
        check = meta["wizard"]["marker_check"]
        assert check["level"] == "reduced" and check["reduced_accepted"] is True
        assert check["checked_file"] == "no_dip.c3d" and "DIP2" in check["missing"]
    finally:
        c.shutdown()


def test_a_take_file_a_map_cannot_fix_says_so_once(qtbot, qapp, tmp_path, lab_session):
    w = open_wizard(qtbot, qapp, tmp_path, speed=SPEED, duration_scale=0.6)
    c = w.controller
    try:
        mp = _to_markers(w, qtbot)
        mp.check_marker_file(lab_session / "static.c3d").use_btn.click()     # the lab's full set
        mp.poll()
        assert mp.isComplete() and "Every angle can be computed" in mp.support.text()
        next_page(w, qtbot)
        page = w.trial_pages["static"]
        record_take(page, c, qtbot)
        # this take's export lost the MCP and DIP markers: the file has no other label to map from
        page.files_box.choose_marker_file(_export_without(lab_session / "static.c3d", tmp_path / "lab" / "t.c3d",
                                                ("MCP", "DIP"), 3.0))
        st = c.takes.trials["static"]
        assert st.labels_problem and not st.labels_fixable
        shown = page.files_box.labels_msg.text()
        named = [lab for lab in shown.replace(",", " ").replace(".", " ").split() if lab[:3] in ("MCP", "DIP")]
        assert named and len(named) == len(set(named)), shown                 # each label once
        assert page.files_box.fix_labels_btn.isHidden() and page.files_box.choose_btn.isEnabled()
        assert "no other labels to take them from" in page.quality.text() and "Fix labels" not in page.quality.text()
        shots_at_sizes(w, "check_take_labels_unfixable", tmp_path)
    finally:
        c.shutdown()


def test_lsl_stream_lacking_markers_is_said_and_asked_before_the_first_take(qtbot, qapp, tmp_path, monkeypatch):
    """The issue's stream: CAP and PIP2 under other names, not mapped. The Devices page says what that costs,
    the Markers page asks; agreed, the live check and the quality gate expect only the markers there are."""
    import os
    import uuid

    import handcal.app.pages.trial_page as trial_page
    from tests.helpers_lsl import lsl_bridge

    sid = f"handcal-test-check-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    monkeypatch.setattr(trial_page, "COUNTDOWN_S", 0.3)
    with lsl_bridge(sid, tmp_path / "sent.bin", "--name", "lab hand markers", "--movement", "static",
                    "--rename", "CAP=hand_top", "--rename", "PIP2=R_Index_PIP", hang_s=60.0):
        w = open_wizard(qtbot, qapp, tmp_path, speed=1.0, duration_scale=0.3)
        c = w.controller
        try:
            dp = use_lsl_stream(w, qtbot, sid)
            qtbot.waitUntil(lambda: "CAP, PIP2" in dp.lsl.labels.text(), timeout=WAIT_MS)
            assert "no PIP2, so index: spread only" in dp.lsl.labels.text(), dp.lsl.labels.text()
            shots_at_sizes(w, "check_lsl_devices", tmp_path)
            next_page(w, qtbot)
            pass_glove_check(w, qtbot, stepped=False)
            next_page(w, qtbot)
            mp = w.markers_page
            mp.poll()
            assert "Reduced calibration (20 of 23 angles)" in mp.support.text() and not mp.agree.isHidden()
            assert not mp.isComplete()
            shots_at_sizes(w, "check_lsl_markers", tmp_path)
            mp.agree.setChecked(True)
            qtbot.waitUntil(mp.isComplete, timeout=WAIT_MS)          # CAP and PIP2 are not waited for
            assert "CAP" not in c.markers_seen() and "PIP2" not in c.markers_seen()
            next_page(w, qtbot)
            page = w.trial_pages["static"]
            page.record_btn.click()
            qtbot.waitUntil(lambda: c.takes.recording, timeout=WAIT_MS)
            qtbot.waitUntil(lambda: not c.takes.recording and c.takes.trials["static"].trial is not None,
                            timeout=WAIT_MS)
            st = c.takes.trials["static"]
            assert st.report is not None
            assert not any("CAP" in m or "PIP2" in m for m in st.report.messages), st.report.messages
        finally:
            c.shutdown()
