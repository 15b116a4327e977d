"""Files mode with another lab's labels: the mapping table, a labels problem (never a redo), a window of a
longer take, a plain CSV in metres without a time column, and what the import checks find.

The lab's file is a simulated static take (the wizard's subject: same size and side) under the labels a
lab's own marker set might use (`R_Index_PIP`, `hand_top`, a `pillow` marker), written as a plain CSV in
metres, without a time column, one second of another movement before it and half a second after.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pytestqt")

from PySide6 import QtWidgets  # noqa: E402

from tests.helpers_sim_clock import WAIT_MS, pass_glove_check, pause, record_take  # noqa: E402
from tests.helpers_wizard import next_page, open_wizard, run_paused, simulator_session, to_devices  # noqa: E402
from tests.helpers_wizard import save_shot  # noqa: E402

SPEED = float("inf")
FINGERS = {"2": "Index", "3": "Middle", "4": "Ring", "5": "Little", "1": "Thumb"}
LAB_NAMES = {"CAP": "hand_top", **{f"{j}{d}": f"R_{FINGERS[d]}_{j.title() if j == 'TIP' else j}"
                                   for d in "2345" for j in ("MCP", "PIP", "DIP", "TIP")},
             "CMC1": "R_Thumb_CMC", "MCP1": "R_Thumb_MCP", "IP1": "R_Thumb_IP", "TIP1": "R_Thumb_Tip"}


@pytest.fixture(scope="module")
def lab_session(tmp_path_factory) -> Path:
    from handcal.devices.simulator.subject import VirtualSubject
    return simulator_session(tmp_path_factory, "lab_session", subject=VirtualSubject(0, 190.0, 85.0, "right"),
                             duration_scale=0.6, validation_repeats=0, occlusion=0.0)


def _lab_csv(lab_session: Path, dst: Path, seconds: float):
    """`seconds` of the static take under the lab's labels, 1 s of knuckle bending before it and 0.5 s
    after, in metres, no time column. -> (path, static MarkerData under spec labels, window (start, end) s)."""
    from handcal.devices.files.marker_csv import write_marker_csv
    from handcal.devices.markers import MarkerData
    from handcal.devices.files.session_io import read_markers
    static = read_markers(lab_session / "static.c3d")
    static = MarkerData(static.labels, static.points[:int(round(seconds * static.rate_hz)) + 1], static.rate_hz)
    move = read_markers(lab_session / "mcp_fe.c3d")
    rate = static.rate_hz
    lead, tail = int(rate), int(0.5 * rate)
    pts = np.concatenate([move.points[:lead], static.points, move.points[lead:lead + tail]])
    pillow = np.tile([[[400.0, -250.0, 80.0]]], (pts.shape[0], 1, 1))      # a marker on the arm rest
    labels = tuple(LAB_NAMES[lab] for lab in static.labels) + ("pillow",)
    write_marker_csv(dst, MarkerData(labels, np.concatenate([pts, pillow], axis=1), rate), time_column=False,
                     decimals=7, unit_scale=1000.0)
    return dst, static, (lead / rate, (lead + static.n_frames - 0.5) / rate)     # half a frame to spare


def _shot(w, name, tmp_path, small=False):
    QtWidgets.QApplication.processEvents()            # the layout after the last change
    save_shot(w, name, tmp_path)
    if small:                                         # and at the smallest size the wizard is used at
        size = w.size()
        w.resize(1024, 700)
        QtWidgets.QApplication.processEvents()
        save_shot(w, name + "_1024", tmp_path)
        w.resize(size)
        QtWidgets.QApplication.processEvents()


def test_mapping_table_fixes_a_take_whose_labels_do_not_map(qtbot, qapp, tmp_path, lab_session):
    from handcal.devices.files.c3d_io import write_c3d
    from handcal.devices.markers import MarkerData
    from handcal.hand_model.marker_labels import SPEC_LABELS
    from handcal.devices.files.session_io import load_session, read_markers

    (tmp_path / "lab").mkdir()
    csv, static, window = _lab_csv(lab_session, tmp_path / "lab" / "take01.csv", 5.0 * 0.6)   # the step's 3 s
    w = open_wizard(qtbot, qapp, tmp_path, speed=SPEED, duration_scale=0.6)
    c = w.controller
    try:
        dp = to_devices(w, qtbot, tracker="files")
        run_paused(w, qtbot)
        # the lab exports plain CSV in metres, 60 Hz, without times: said once, on the Devices page
        dp.units.setCurrentIndex(dp.units.findData("m"))
        dp.csv_rate.setText("60")
        dp.csv_rate.editingFinished.emit()
        assert (c.devices.files_units, c.devices.files_csv_rate_hz) == ("m", 60.0)
        assert "none - the files must use handcal's labels" in dp.map_text.text()
        qtbot.waitUntil(dp.isComplete, timeout=WAIT_MS)
        next_page(w, qtbot)
        pass_glove_check(w, qtbot)                      # the glove is live: checked before the first take
        next_page(w, qtbot)
        # before the first take: a lab file with the lab's usual labels is checked (all there)
        w.markers_page.check_marker_file(lab_session / "static.c3d").use_btn.click()
        next_page(w, qtbot)
        page = w.trial_pages["static"]
        assert w.currentPage() is page
        record_take(page, c, qtbot)
        # the static pose is a part of the lab's longer take
        page.files_box.window_start.setText(f"{window[0]:g}")
        page.files_box.window_end.setText(f"{window[1]:.4f}")
        page.files_box.choose_marker_file(csv)
        st = c.takes.trials["static"]
        # labels that do not map: a labels problem, shown with its fix, never "redo the movement"
        assert st.labels_problem and st.report is None and st.marker_error is None
        assert c.takes.needs_marker_file("static")
        assert page.files_box.labels_msg.isVisible() and page.files_box.fix_labels_btn.isVisible()
        assert "CAP, MCP2, MCP3, MCP4, MCP5 not in the file" in page.files_box.labels_msg.text()
        assert "R_Index_PIP" in page.files_box.labels_msg.toolTip()
        assert "no need to redo" in page.quality.text() and "redo this recording" not in page.quality.text()
        assert page.keep.isHidden() and not page.isComplete() and page.files_box.reimport_btn.isHidden()
        _shot(w, "labelmap_04_static_labels_problem", tmp_path, small=True)
        dlg = page.files_box.fix_label_map()
        assert dlg is not None and dlg.isVisible()
        # suggestions filled in from the words of the labels; the capitate marker's name says nothing
        assert dlg.choice("R_Index_PIP") == "PIP2" and dlg.choice("R_Little_Tip") == "TIP5"
        assert dlg.choice("R_Thumb_IP") == "IP1" and dlg.choice("R_Thumb_CMC") == "CMC1"
        assert dlg.choice("hand_top") is None and dlg.choice("pillow") is None
        assert "needs CAP" in dlg.summary.text()
        row = dlg.labels.index("R_Index_PIP")
        assert dlg.table.item(row, 1).text() == "100 %" and dlg.table.item(row, 3).text().startswith("words")
        _shot(dlg, "labelmap_dialog_suggested", tmp_path)
        dlg.set_choice("pillow", "PIP3")                        # a label taken twice cannot be used
        assert not dlg.use_btn.isEnabled() and "PIP3 is chosen for R_Middle_PIP, pillow" in dlg.problem.text()
        dlg.set_choice("pillow", None)
        dlg.set_choice("hand_top", "CAP")
        assert dlg.use_btn.isEnabled() and "21 of handcal's 21" in dlg.summary.text()
        assert dlg.table.item(dlg.labels.index("hand_top"), 3).text() == "edited"
        _shot(dlg, "labelmap_dialog_edited", tmp_path)
        expected = {spec: lab for spec, lab in LAB_NAMES.items()}
        assert dlg.result_map() == expected
        dlg.use_btn.click()                                      # saved, and the same file imported again
        assert c.devices.files_label_map() == expected
        st = c.takes.trials["static"]
        assert st.labels_problem is None and st.marker_error is None, (st.labels_problem, st.marker_error)
        assert st.report is not None and st.report.ok, st.report and st.report.messages
        assert not page.files_box.labels_msg.isVisible() and page.isComplete()
        qtbot.waitUntil(lambda: "Recording looks good" in page.quality.text(), timeout=WAIT_MS)
        assert not page.files_box.marker_warn.isVisible()                  # the window is as long as the glove take
        _shot(w, "labelmap_04_static_imported", tmp_path, small=True)
        imported = read_markers(c.sessions.folder / st.trial.markers)
        assert imported.labels[:21] == SPEC_LABELS and "pillow" in imported.labels
        assert imported.n_frames == static.n_frames            # only the window: the static pose itself
        np.testing.assert_allclose(imported.points[:, :21], static.points, rtol=0, atol=1e-3)
        session = load_session(c.sessions.folder)
        saved = session.trial(st.trial.name)
        assert saved.extra["markers_window_s"] == pytest.approx([window[0], round(window[1], 4)])
        wiz = session.extra["wizard"]
        assert wiz["files_label_map"] == expected and wiz["files_units"] == "m" and wiz["files_csv_rate_hz"] == 60.0
        # the next take, from a mirrored hand (the other side's file?): imported, and said in the file box
        next_page(w, qtbot)
        page = w.trial_pages["mcp_fe"]
        record_take(page, c, qtbot)
        move = read_markers(lab_session / "mcp_fe.c3d").mirrored()
        n = int(round(page.step.duration_s * move.rate_hz)) + 1
        mirrored = tmp_path / "lab" / "take02.c3d"
        write_c3d(mirrored, MarkerData(tuple(LAB_NAMES[lab] for lab in move.labels), move.points[:n], move.rate_hz))
        page.files_box.choose_marker_file(mirrored)
        st = c.takes.trials["mcp_fe"]
        assert st.marker_error is None and st.labels_problem is None and st.trial.markers
        assert page.files_box.marker_notes.isVisible() and "left hand" in page.files_box.marker_notes.text()
        assert page.files_box.marker_notes.text().startswith("Checked at import:")
        _shot(w, "labelmap_05_mcp_fe_import_notes", tmp_path, small=True)
        # the Devices page shows the edited map
        w.go_to("devices")
        assert w.currentPage() is dp
        dp.poll()
        assert dp.preset.currentData() == "__edited__" and "CAP \u2190 hand_top" in dp.map_text.text()
        # any lab file can be checked there: the table starts from the map in use
        dlg = dp.check_marker_file(csv)
        assert dlg.start.currentData() == "current" and dlg.choice("hand_top") == "CAP"
        assert dlg.result_map() == expected
        dlg.reject()
        # a preset chosen there replaces the edited map
        dp.preset.setCurrentIndex(dp.preset.findData("qualisys-dfki-glove"))
        dp.poll()
        from handcal.devices.labels import PRESETS
        assert c.devices.files_labels_map is None and c.devices.files_labels_preset == "qualisys-dfki-glove"
        assert c.devices.files_label_map() == dict(PRESETS["qualisys-dfki-glove"])
        assert dp.preset.findData("__edited__") < 0 and "CAP \u2190 hand_top" in dp.map_text.text()
    finally:
        c.shutdown()


def test_import_checks_units_and_side_and_a_labels_problem_is_not_a_redo(tmp_path, lab_session):
    """Controller only: a file a unit factor off is refused with the fix named, a mirrored hand is said at
    import, and a take without hand-frame labels is a labels problem before any quality gate."""
    from handcal.app.controller import WizardController
    from handcal.devices.files.c3d_io import write_c3d
    from handcal.devices.files.marker_csv import write_marker_csv
    from handcal.devices.markers import MarkerData
    from handcal.devices.files.session_io import read_markers

    c = WizardController(tmp_path / "data", simulate=True, speed=SPEED, validation_repeats=0,
                         glove_enumerator=lambda: [], recover=False, duration_scale=0.6)
    try:
        c.set_subject("S04", "right", 190, 85)
        c.devices.set_glove("simulated")
        c.devices.set_tracker("files")
        clock = pause(c)
        clock.step(0.5)
        for name in ("static", "mcp_fe"):
            c.devices.set_movement(c.takes.trials[name].step.kind)
            c.start_recording(name)
            clock.step(c.takes.trials[name].step.duration_s)
            c.stop_recording()
        static = read_markers(lab_session / "static.c3d")
        metres = tmp_path / "static_m.csv"
        write_marker_csv(metres, static, unit_scale=1000.0, decimals=7)
        st = c.markers.import_file("static", metres)                 # read as mm: 1000 times too small
        assert st.marker_error and "metres" in st.marker_error and "choose its units" in st.marker_error
        assert "\n" not in st.marker_error and c.takes.needs_marker_file("static")
        c.devices.set_files_reading("m")
        st = c.markers.import_file("static", metres)
        assert st.marker_error is None and st.report is not None and st.report.ok, (st.marker_error, st.report)
        assert st.marker_notes == ()                                 # the right size, labels in order
        # a mirrored hand (the file of the other side): said at import, not blamed on the movement
        move = read_markers(lab_session / "mcp_fe.c3d")
        mirrored = tmp_path / "mcp_fe_mirrored.c3d"
        write_c3d(mirrored, move.mirrored())
        st = c.markers.import_file("mcp_fe", mirrored)
        assert st.marker_error is None and any("left hand" in n for n in st.marker_notes), st.marker_notes
        # only finger markers: no hand frame for lack of labels -> a labels problem, no quality report
        fingers = tmp_path / "fingers_only.c3d"
        keep = [i for i, lab in enumerate(move.labels) if lab.startswith(("PIP", "DIP", "TIP"))]
        write_c3d(fingers, MarkerData(tuple(move.labels[i] for i in keep), move.points[:, keep], move.rate_hz))
        before = c.takes.trials["mcp_fe"].trial
        st = c.markers.import_file("mcp_fe", fingers)
        assert st.labels_problem and "not in the file" in st.labels_problem and st.marker_error is None
        assert st.trial == before                                   # the earlier import stays
        with pytest.raises(Exception, match="CSV rate"):
            c.devices.set_files_reading("m", "fast")
    finally:
        c.shutdown()
