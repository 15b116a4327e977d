"""The "Try it live" page: the calibrated glove beside the mocap hand on the simulator, after a calibration.

The calibration is that of a processed simulated session of the wizard's own virtual subject (same seed,
size and side, so the same glove donning); the wizard continues that session (`resume_session`), processes
and exports it, then the page runs on the stepped simulator: the 2-D drawing follows the glove samples,
the per-joint difference between the calibrated glove and the live marker angles is small, and the stream
button starts a real LSL outlet (kept on 127.0.0.1 by tests/lsl_loopback.cfg) that a test inlet reads.
"""
from __future__ import annotations

import os
import time

import numpy as np
import pytest

pytest.importorskip("pytestqt")

from PySide6 import QtWidgets  # noqa: E402

from handcal.app.style import apply_style  # noqa: E402
from tests.helpers_sim_clock import WAIT_MS, pause, step  # noqa: E402
from tests.helpers_wizard import simulator_session  # noqa: E402
from tests.helpers_wizard import save_shot  # noqa: E402

HANG_S = 60.0


@pytest.fixture(scope="module")
def simulated_session(tmp_path_factory):
    from handcal.devices.simulator.subject import VirtualSubject
    # the wizard's simulated subject: seed 0 with the entered size and side (DeviceManager._simulation_pair);
    # no warm-up drift: the live simulated glove does not warm, so a calibration of a warming glove would read
    # it a drift's worth off (docs/drift.md, what the simulator does not model yet)
    return simulator_session(tmp_path_factory, "session", seed=0, subject=VirtualSubject(0, 190.0, 85.0, "right"),
                             duration_scale=0.3, validation_repeats=1, occlusion=0.0, drift=0.0)


@pytest.fixture
def calibrated(qtbot, qapp, tmp_path, simulated_session):
    """A controller on the simulator (paused) that processed and exported the simulated session, and the
    wizard opened at the Try-it-live page (its start page here)."""
    from handcal.app.controller import WizardController
    from handcal.app.wizard import CalibrationWizard
    apply_style(qapp)
    c = WizardController(tmp_path / "data", simulate=True, speed=float("inf"), validation_repeats=1,
                         glove_enumerator=lambda: [], recover=False)
    c.set_subject("SIM000", "right", 190.0, 85.0)
    c.devices.set_glove("simulated")
    c.devices.set_tracker("simulated")
    pause(c)
    step(c, 0.5)
    assert len(c.resume_session(simulated_session)) == 10     # 7 movements, 2 validation takes, static_end
    c.processing.run()
    c.processing.export()
    w = CalibrationWizard(c)
    w.setStartId(w.page_ids["try_live"])
    qtbot.addWidget(w, before_close_func=lambda w: w.controller.shutdown())   # closing then asks nothing
    w.resize(1280, 800)
    page = w.try_live_page
    yield c, page, w
    page.leave()
    c.shutdown()


def _run(c, page, qtbot, seconds, dt=0.25):
    for _ in range(int(round(seconds / dt))):
        step(c, dt)
        page.poll()


def test_try_it_live_draws_the_calibrated_glove_beside_the_markers(calibrated, qtbot, tmp_path):
    c, page, w = calibrated
    w.show()                                         # enter: the geometry is built in a worker
    qtbot.waitUntil(lambda: page.live is not None or "Cannot" in page.status.text(), timeout=WAIT_MS)
    assert page.live is not None, page.status.text()
    assert "calibration.json" in page.status.text() and "glove and markers" in page.status.text()
    assert c.devices.simulated_hand.movement_kind == "flexion"
    if os.environ.get("QT_QPA_PLATFORM") == "offscreen":
        assert page.hands3d is None and page.tabs.count() == 2      # no OpenGL: the 2-D drawing, the degrees
    _run(c, page, qtbot, 1.0)
    first = dict(page.glove_sketch.angles)
    img1 = page.glove_sketch.grab().toImage()
    _run(c, page, qtbot, 1.5)
    second = dict(page.glove_sketch.angles)
    img2 = page.glove_sketch.grab().toImage()
    # the drawing follows the glove: its angles are the newest calibrated sample, and they moved
    _, newest = page.live.glove.buffer.latest(1)
    assert list(second.values()) == pytest.approx(list(newest[-1]), nan_ok=True)
    moved = [k for k in first if np.isfinite(first[k]) and np.isfinite(second[k]) and abs(first[k] - second[k]) > 5]
    assert len(moved) >= 4, (first, second)
    assert img1 != img2
    assert page.mocap_sketch.angles and np.isfinite(page.mocap_sketch.angles["index_pip_fe"])
    _run(c, page, qtbot, 4.0)
    rms = page.view.rms
    finite = np.array([v for v in rms.values() if np.isfinite(v)])
    # glove - markers over the last 5 s of flexing: the calibration works (measured: median 2.0, max 7.4 deg)
    assert len(finite) >= 15 and np.median(finite) < 4.0 and finite.max() < 12.0, rms
    assert set(page.bars.order) == set(rms) and page.bars.order[0] == "thumb_cmc_fe"
    assert "markers: median" in page.diff_note.text() and "glove samples" in page.diff_note.toolTip()
    QtWidgets.QApplication.processEvents()
    save_shot(w, "try_live_1280", tmp_path)
    w.resize(1024, 700)
    QtWidgets.QApplication.processEvents()
    assert (w.width(), w.height()) == (1024, 700)
    save_shot(w, "try_live_1024", tmp_path)
    from tests.test_app_ui import clipped
    assert not clipped(w)                        # the difference bars, their note and the stream box all fit


def test_stream_button_publishes_the_calibrated_glove(calibrated, qtbot, tmp_path):
    pylsl = pytest.importorskip("pylsl")
    c, page, w = calibrated
    w.show()
    qtbot.waitUntil(lambda: page.live is not None, timeout=WAIT_MS)
    name = f"handcal try-live test {os.getpid()}"
    page.stream_name.setText(name)
    page.stream_btn.click()
    assert c.outputs.angle_stream is not None, page.stream_status.text()
    assert page.stream_btn.text() == "Stop stream" and not page.stream_name.isEnabled()
    found = pylsl.resolve_byprop("name", name, 1, HANG_S)
    assert found, "hang guard: the stream was not found"
    info = found[0]
    assert info.type() == "JointAngles" and info.channel_count() == len(page.live.columns)
    inlet = pylsl.StreamInlet(info, max_buflen=60, recover=False)
    inlet.open_stream(timeout=HANG_S)
    full = inlet.info(timeout=HANG_S)
    ch = full.desc().child("channels").child("channel")
    labels = []
    while not ch.empty():
        labels.append(ch.child_value("label"))
        ch = ch.next_sibling()
    assert tuple(labels) == page.live.columns
    values, stamps = [], []
    end = time.monotonic() + HANG_S
    while len(stamps) < 60:
        assert time.monotonic() < end, f"hang guard: {len(stamps)} samples"
        step(c, 0.1)
        page.poll()
        v, ts = inlet.pull_chunk(timeout=0.1)
        values += v
        stamps += ts
    assert f"Streaming '{name}'" in page.stream_status.text() and "samples sent" in page.stream_status.text()
    # the stream carries the same numbers as the page's calibrated glove, sample for sample, with the same
    # spacing (a simulator stepped faster than real time is anchored on the LSL clock at its first block)
    tb, vb = page.live.glove.buffer.latest(page.live.glove.buffer.capacity)
    values, stamps = np.array(values), np.array(stamps)
    gap = np.where(np.isnan(vb) & np.isnan(values[0]), 0.0, np.abs(vb - values[0]))
    i0 = int(np.argmin(gap.sum(axis=1)))
    n = min(len(values), tb.size - i0)
    assert n >= 50, (n, i0, tb.size)
    np.testing.assert_allclose(values[:n], vb[i0:i0 + n], rtol=0, atol=1e-9, equal_nan=True)
    np.testing.assert_allclose(np.diff(stamps[:n]), np.diff(tb[i0:i0 + n]), rtol=0, atol=1e-6)
    QtWidgets.QApplication.processEvents()
    save_shot(w, "try_live_streaming", tmp_path)
    assert "can read this stream's name and description, which hold the subject's id" in page.stream_network.text()
    page.stream_btn.click()
    assert c.outputs.angle_stream is None and page.stream_btn.text() == "Start stream"
    assert page.stream_status.text() == "Not streaming."
    del inlet
    # the same choice as `handcal stream --anonymous`: no subject id in the name, source id or description
    subject = c.sessions.subject.id
    page.stream_name.setText(f"handcal {subject}")
    page.stream_anonymous.setChecked(True)
    assert page.stream_name.text() == "handcal"
    page.stream_btn.click()
    assert c.outputs.angle_stream is not None and c.outputs.angle_stream.anonymous, page.stream_status.text()
    assert "the subject's id is left out" in page.stream_network.text()
    found = [i for i in pylsl.resolve_byprop("type", "JointAngles", 2, 5.0) if i.name() == "handcal"]
    assert found, "hang guard: the anonymous stream was not found"
    inlet = pylsl.StreamInlet(found[0], max_buflen=60, recover=False)
    xml = inlet.info(timeout=HANG_S).as_xml()
    assert subject not in xml and subject not in found[0].source_id()
    QtWidgets.QApplication.processEvents()
    save_shot(w, "try_live_streaming_anonymous", tmp_path)
    page.stream_btn.click()
    del inlet


@pytest.mark.display
@pytest.mark.skipif(os.environ.get("QT_QPA_PLATFORM", "") in ("offscreen", "minimal")
                    or not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")),
                    reason="needs a real display with OpenGL")
def test_try_it_live_3d_hands_with_a_real_display(calibrated, qtbot, tmp_path):
    from handcal.app.gl_view import gl_available
    if not gl_available():
        pytest.skip("no OpenGL context")
    c, page, w = calibrated
    w.show()
    qtbot.waitUntil(lambda: page.live is not None, timeout=WAIT_MS)
    assert page.tabs.tabText(0) == "3-D hands"
    page.tabs.setCurrentIndex(0)
    assert page.hands3d is not None
    _run(c, page, qtbot, 1.0)

    def both_drawn():                    # the markers' angles may come a poll later on a busy machine
        if page.live is None:            # the live view stopped: say why now, not after the hang guard
            pytest.fail(page.status.text())
        _run(c, page, qtbot, 0.25)
        return all(v.mesh is not None for v in page.hands3d)
    qtbot.waitUntil(both_drawn, timeout=WAIT_MS)
    qtbot.wait(100)
    save_shot(w, "try_live_3d", tmp_path)


def test_try_it_live_lists_each_joints_absolute_angle_in_degrees(calibrated, qtbot, tmp_path):
    """For a goniometer check: the calibrated glove's own angle per joint (not a difference), beside the
    markers'; Hold freezes the numbers while the hand moves on."""
    c, page, w = calibrated
    w.show()
    qtbot.waitUntil(lambda: page.live is not None, timeout=WAIT_MS)
    _run(c, page, qtbot, 3.0)
    page.tabs.setCurrentIndex(page.tabs.count() - 1)
    table = page.degrees
    names = [table.item(r, 0).text() for r in range(table.rowCount())]
    assert table.rowCount() == len(page.live.columns) and "Index PIP" in names
    view = page.view
    pip = names.index("Index PIP")
    assert table.item(pip, 0).toolTip() == "Index middle joint (PIP) flexion"
    assert table.item(pip, 1).text() == f"{view.glove['index_pip_fe']:.1f}"         # absolute, as calibrated
    assert table.item(pip, 2).text() == f"{view.mocap['index_pip_fe']:.1f}"
    # absolute angles while the hand opens and closes: the glove's index PIP spans tens of degrees, and
    # stays near the markers' own absolute angle (not a difference near zero)
    seen = []
    for _ in range(16):
        _run(c, page, qtbot, 0.25)
        seen.append((float(table.item(pip, 1).text()), float(table.item(pip, 2).text())))
    glove, markers = np.array(seen).T
    assert glove.max() - glove.min() > 30.0 and glove.max() > 40.0, seen
    assert np.abs(glove - markers).max() < 15.0, seen
    page.hold.setChecked(True)
    held = [table.item(r, 1).text() for r in range(table.rowCount())]
    _run(c, page, qtbot, 1.0)
    assert [table.item(r, 1).text() for r in range(table.rowCount())] == held
    for size, tag in (((1280, 800), "1280"), ((1024, 700), "1024"), ((1280, 800), "resized")):
        w.resize(*size)
        QtWidgets.QApplication.processEvents()
        save_shot(w, f"try_live_degrees_{tag}", tmp_path)


def test_try_it_live_rezero_on_this_pose(calibrated, qtbot, tmp_path):
    """'Re-zero on this pose' (issue 26.4): with the hand held in the static pose the offsets are fitted again and
    said; while the hand opens and closes it is refused, naming the joint that moved."""
    c, page, w = calibrated
    w.show()
    qtbot.waitUntil(lambda: page.live is not None, timeout=WAIT_MS)
    _run(c, page, qtbot, 3.0)                       # flexion: the hand moves
    page.rezero_btn.click()
    assert page.rezero_status.text().startswith("Not re-zeroed") and "moved" in page.rezero_status.text()
    c.devices.set_movement("static")
    _run(c, page, qtbot, 3.0)
    page.rezero_btn.click()
    assert page.rezero_status.text().startswith("Re-zeroed on the static pose"), page.rezero_status.text()
    _run(c, page, qtbot, 1.0)
    assert abs(page.view.glove["index_mcp_fe"]) < 3.0 and abs(page.view.glove["index_pip_fe"]) < 3.0
    for size, tag in (((1280, 800), "1280"), ((1024, 700), "1024")):
        w.resize(*size)
        QtWidgets.QApplication.processEvents()
        save_shot(w, f"try_live_rezero_{tag}", tmp_path)


@pytest.mark.parametrize("size", [(220, 275), (300, 300), (400, 480)])
def test_the_hand_sketchs_captions_lie_over_no_part_of_the_hand(qtbot, size):
    """'from above' and 'from the thumb's side' each on a line of their own: at 1024 x 700 (a sketch about
    220 x 275 px) 'from above' was written over the middle finger."""
    from PySide6 import QtGui

    from handcal.app.hand_sketch import HandSketch
    from handcal.hand_model.angles import ANGLE_COLUMNS

    sketch = HandSketch("Markers")
    qtbot.addWidget(sketch)
    sketch.resize(*size)
    sketch.set_angles({c: 0.0 for c in ANGLE_COLUMNS})             # a flat hand: the fingers reach highest
    img = sketch.grab().toImage().convertToFormat(QtGui.QImage.Format.Format_RGB32)
    assert set(sketch.last_layout) == {"from above", "top view", "from the thumb's side", "side view"}
    for caption in ("from above", "from the thumb's side"):
        r = sketch.last_layout[caption].toAlignedRect()
        coloured = [(x, y) for y in range(r.top(), r.bottom() + 1) for x in range(r.left(), r.right() + 1)
                    if QtGui.QColor(img.pixel(x, y)).hsvSaturation() > 40]   # text is grey, the hand is not
        assert not coloured, (size, caption, len(coloured))
