"""Files mode, the back-end of the mapping table: survey a lab file, take the suggested map, keep it with the
session; a take whose labels do not map is a labels problem (no quality gate, no redo); a window of a take."""
from __future__ import annotations

import json
import time

import numpy as np
import pytest

SPEED = 25.0
DIGIT = {"2": "Index", "3": "Middle", "4": "Ring", "5": "Little", "1": "Thumb"}


def _lab_name(spec: str) -> str:
    """Another lab's names: dorsum markers prefixed, digit markers in words (R_Index_PIP, R_Thumb_IP)."""
    if spec == "CAP" or spec in ("MCP2", "MCP3", "MCP4", "MCP5"):
        return f"Sub01:{spec}"
    return f"R_{DIGIT[spec[-1]]}_{spec[:-1].capitalize()}"


@pytest.fixture(scope="module")
def lab_static(tmp_path_factory):
    from handcal.devices.simulator.session import simulate_session
    folder = tmp_path_factory.mktemp("lab") / "lab"
    simulate_session(folder, duration_scale=0.6, validation_repeats=0)
    return folder / "static.c3d"


def test_mapping_table_back_end(tmp_path, lab_static):
    from handcal.app.controller import WizardController
    from handcal.devices.files.c3d_io import write_c3d
    from handcal.devices.markers import MarkerData
    from handcal.hand_model.marker_labels import SPEC_LABELS
    from handcal.devices.files.session_io import read_markers

    lab = read_markers(lab_static)
    names = tuple(_lab_name(s) for s in SPEC_LABELS)
    exported = tmp_path / "take01.c3d"
    both = np.concatenate([lab.points, lab.points])                  # the lab recorded twice as long
    write_c3d(exported, MarkerData(names, both, lab.rate_hz))
    c = WizardController(tmp_path / "data", simulate=True, speed=SPEED, validation_repeats=0,
                         glove_enumerator=lambda: [], recover=False)
    try:
        c.set_subject("S03", "right", 190, 85)
        c.devices.set_glove("simulated")
        c.devices.set_tracker("files")
        c.start_recording("static")
        time.sleep(0.3)
        c.stop_recording()
        # without a map only the prefixed dorsum labels match: a labels problem, not a quality failure
        st = c.markers.import_file("static", exported)
        assert st.labels_problem and st.marker_error is None and st.report is None and not st.accepted
        assert "not in the file" in st.labels_problem and "R_Index_Pip" in st.labels_problem
        assert st.trial.markers is None and c.takes.needs_marker_file("static")
        # the table: the file's labels beside ours, suggestions filled in
        sv = c.devices.survey_marker_file(exported)
        assert sv.n_frames == 2 * lab.n_frames and len(sv.labels) == 21
        assert dict(sv.suggestion.mapping) == dict(zip(SPEC_LABELS, names))
        assert sv.spec_of("R_Thumb_Ip") == "IP1" and sv.hand_frame[:4] == ("CAP", "MCP2", "MCP3", "MCP4")
        kept = c.devices.set_files_label_map(sv.suggestion.to_map())
        assert kept["PIP2"] == "R_Index_Pip"
        meta = json.loads((c.sessions.folder / "session.json").read_text())
        assert meta["wizard"]["files_label_map"]["IP1"] == "R_Thumb_Ip"
        with pytest.raises(Exception, match="label map.NOPE"):
            c.devices.set_files_label_map({"NOPE": "x"})
        # with the map, and only the second half of the lab's file (the static pose of this take)
        half = lab.n_frames / lab.rate_hz
        st = c.markers.import_file("static", exported, window_s=(half, 2 * half))
        assert st.labels_problem is None and st.marker_error is None and st.report is not None
        imported = read_markers(c.sessions.folder / st.trial.markers)
        assert imported.labels[:21] == SPEC_LABELS and imported.n_frames in (lab.n_frames, lab.n_frames - 1)
        assert st.trial.extra["markers_window_s"] == [half, 2 * half]
        c.devices.set_files_label_map(None)
        assert c.devices.files_label_map() == {}
    finally:
        c.shutdown()
