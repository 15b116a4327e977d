"""Plausibility checks: each a warning (an error only where nothing sensible can follow), and the warnings'
way to the CLI's stderr and the report."""
import json
import shutil

import numpy as np
import pytest

from handcal.calibration.angles.angle_table import AngleTable
from handcal.app.cli.main import main
from handcal.calibration.checks.plausibility import (flag_angles, glove_checks, hand_scale, identical_digits, knuckle_order,
                                      marker_kind, take_durations)
from handcal.devices.files.c3d_io import read_c3d, write_c3d
from handcal.devices.glove import GloveData
from handcal.core.notices import Notice, Warnings
from handcal.devices.files.session_io import load_session, load_trial_markers
from handcal.hand_model.angles import ANGLE_COLUMNS


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    folder = tmp_path_factory.mktemp("plaus") / "s"
    assert main(["simulate", str(folder), "--seed", "6", "--duration-scale", "0.3", "--nominal"]) == 0
    return folder


def _msgs(w, topic):
    return [n.message for n in w if n.topic == topic]


def test_warnings_collector_keeps_order_drops_repeats_and_prints_lines():
    w = Warnings()
    w.warn("a.c3d: one  thing", topic="x", fraction=0.5)
    w.note("labels: CAP <- c", topic="labels")
    w.warn("a.c3d: one thing", topic="x")
    assert w.count == 2 and [n.kind for n in w] == ["warning", "note"]
    assert w.lines() == ["handcal: warning: a.c3d: one thing", "handcal: note: labels: CAP <- c"]
    assert w.to_list()[0] == {"kind": "warning", "topic": "x", "message": "a.c3d: one thing", "fraction": 0.5}
    assert Notice("m").line() == "handcal: warning: m"


def test_hand_size_ratio_and_marker_kind_on_the_simulator(sim):
    s = load_session(sim)
    st = load_trial_markers(s, "static")
    ratio, n = hand_scale(st, s.subject.hand_length_mm, s.subject.palm_width_mm)
    assert 0.85 < ratio < 1.2 and n > 100
    kind, evidence = marker_kind([load_trial_markers(s, t) for t in ("mcp_fe", "pip_dip_fe", "flexion")])
    assert kind == "skin" and "mm" in evidence
    # a hand half the stated size: a warning, not an error
    w = Warnings()
    from handcal.calibration.checks.plausibility import scale_check
    scale_check(st.with_points(st.points * 0.6), s.subject.hand_length_mm, s.subject.palm_width_mm, "static.c3d", w)
    assert len(_msgs(w, "size")) == 1 and "wrong subject" in _msgs(w, "size")[0]


def test_swapped_finger_labels_and_identical_digits_are_said(sim, tmp_path, capsys):
    folder = tmp_path / "s"
    shutil.copytree(sim, folder)
    meta = json.loads((folder / "session.json").read_text())
    for t in meta["trials"]:
        p = folder / t["markers"]
        m = read_c3d(p)
        labels = list(m.labels)
        i, j = labels.index("PIP3"), labels.index("PIP4")
        labels[i], labels[j] = labels[j], labels[i]          # middle and ring PIP markers swapped
        pts = m.points.copy()
        pts[:, labels.index("TIP5")] = pts[:, labels.index("TIP4")] + np.array([0.0, -18.0, 0.0])
        write_c3d(p, type(m)(tuple(labels), pts, m.rate_hz))
    capsys.readouterr()
    assert main(["angles", str(folder), "--method", "reference", "--trial", "flexion"]) == 0
    err = capsys.readouterr().err
    assert "labels along the knuckles: PIP3 lies on the little-finger side of PIP4" in err
    assert "TIP4 and TIP5 move identically" in err


def test_take_shorter_than_its_movement_and_glove_checks(sim):
    s = load_session(sim)
    w = Warnings()
    m = load_trial_markers(s, "mcp_fe")
    take_durations(s, {"mcp_fe": m.window(0, 2.0)}, w)
    assert _msgs(w, "duration") == ["mcp_fe: the take lasts 2.0 s, shorter than a mcp_fe movement needs (4 s)"]
    t = np.arange(200) / 75.0
    raw = np.column_stack([1000 + 300 * np.sin(t), np.full(200, 1500.0), np.where(t > 1, 4095.0, 3000 + t)])
    w = Warnings()
    glove_checks({"flexion": GloveData(t, ("moving", "still", "saturated"), raw)}, w)
    text = " | ".join(_msgs(w, "glove"))
    assert "still: never moved" in text and "saturated: sits at its upper limit (4095)" in text
    # the takes it read are the calibration takes: said so, not listed (the report showed eight names, some
    # code names: "never moved in static, Knuckle bending (MCP), ..., abad, flexion, ...")
    assert "still: never moved in the calibration takes (raw 1500-1500)" in text, text
    assert "moving" not in text


def test_the_glove_warnings_name_every_sensor_once():
    """Every 5DT sensor still and saturated: each warning names its sensor (the code name, for the command line;
    its plain name where the operator reads it) and, in plain words, says "sensor" once ("glove sensor Ring MCP
    sensor: never moved" said it twice: the plain name holds it)."""
    from handcal.calibration.vocabulary import plain_words, sensor_short
    from handcal.devices.glove_5dt import SENSORS_5DT14

    t = np.arange(200) / 75.0
    w = Warnings()
    glove_checks({"flexion": GloveData(t, SENSORS_5DT14, np.full((t.size, len(SENSORS_5DT14)), 4095.0))}, w)
    msgs = _msgs(w, "glove")
    assert len(msgs) == 2 * len(SENSORS_5DT14), msgs                     # never moved, and at its upper limit
    for s in SENSORS_5DT14:
        said = [m for m in msgs if m.split(":")[0].split()[-1] == s]
        assert len(said) == 2 and any("never moved" in m for m in said) and any("upper limit" in m for m in said), \
            (s, msgs)
        for m in said:
            plain = plain_words(m)
            assert plain.startswith(f"glove {sensor_short(s)}: ") and plain.count("sensor") == 1, plain


def test_out_of_range_and_too_fast_angles_are_flagged_not_smoothed():
    n = 120
    t = np.arange(n) / 60.0
    v = np.zeros((n, len(ANGLE_COLUMNS)))
    j = ANGLE_COLUMNS.index("index_pip_fe")
    v[:, j] = 40 * np.sin(t)
    v[50:55, j] = 151.0                                  # beyond any PIP and reached in one frame
    k = ANGLE_COLUMNS.index("thumb_mcp_fe")
    v[80:, k] = 25.0                                      # a 25 deg step in 1/60 s
    tab = AngleTable(t, ANGLE_COLUMNS, v)
    w = Warnings()
    out = flag_angles(tab, "flexion", w, "reference")
    np.testing.assert_array_equal(out.values, tab.values)
    assert out.flags[50:55, j].all() and out.flags[55, j] and not out.flags[:50, j].any()
    assert out.flags[80, k] and out.flags[:, k].sum() == 1
    text = " | ".join(n.message for n in w)
    assert "flexion: reference: index_pip_fe: 5 samples (4.2 %) outside the joint's range -30 to 130 deg" in text
    assert "flexion: reference: 3 frame-to-frame steps faster than a hand moves in index_pip_fe (2), " \
           "thumb_mcp_fe (1) (up to 122 deg in one frame" in text


def test_knuckle_order_of_a_plain_static_is_quiet(sim):
    from handcal.calibration.personalised.hand_frame import DorsumFrame

    s = load_session(sim)
    st = load_trial_markers(s, "static")
    w = Warnings()
    knuckle_order(DorsumFrame.fit(st, 190.0), st, "static.c3d", w)
    identical_digits([st, load_trial_markers(s, "flexion")], w)
    assert w.count == 0


def test_process_prints_warnings_and_the_report_lists_them(sim, tmp_path, capsys):
    folder = tmp_path / "s"
    shutil.copytree(sim, folder)
    p = folder / "flexion.c3d"
    m = read_c3d(p)
    pts = m.points.copy()
    pts[100:160, m.index("TIP3")] = np.nan                 # 1 s gap of a fingertip in a calibration take
    write_c3d(p, m.with_points(pts))
    capsys.readouterr()
    out = tmp_path / "cal"
    assert main(["process", str(folder), "-o", str(out)]) == 0
    err = capsys.readouterr().err
    line = [x for x in err.splitlines() if "middle_dip_fe" in x and "TIP3" in x]
    assert line and line[0].startswith("handcal: warning: flexion, reference angles:") and "1.0 s" in line[0]
    html = (out / "report.html").read_text()
    assert "<h2>Warnings" in html and "TIP3 missing longer than the 0.2 s fill limit" in html
    assert "flagged (%)" in html
