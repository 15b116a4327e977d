"""The live plot when the zero changes (issue 21, point 2): the window is drawn again on the new zero, so no
line steps where it changed; a joint whose angle is not shown says so; the page says what the zero is."""
import numpy as np
import pytest


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    from handcal.devices.files.session_io import load_session
    from handcal.devices.simulator import VirtualSubject, simulate_session

    folder = tmp_path_factory.mktemp("live_zero") / "S"
    res = simulate_session(folder, seed=4, subject=VirtualSubject(4, hand_length_mm=185.0, palm_width_mm=83.0),
                           duration_scale=0.5, occlusion=0.02, validation_repeats=1)
    return load_session(folder), res.truth_folder


def _push(tracker, markers, t0, lo, hi):
    """Frames lo..hi of a take into the fake tracker's buffer, in its label order, at times t0 + k / 60."""
    idx = [markers.labels.index(lab) if lab in markers.labels else -1 for lab in tracker.names]
    pts = np.full((hi - lo, len(tracker.names), 3), np.nan)
    for j, i in enumerate(idx):
        if i >= 0:
            pts[:, j] = markers.points[lo:hi, i]
    tracker.buffer.append(t0 + np.arange(lo, hi) / 60.0, pts)


def test_new_zero_redraws_the_window_without_a_step(qtbot, sim):
    from dataclasses import replace

    from handcal.app.live_plots.page import JointPlots
    from handcal.calibration.angles.angle_table import AngleTable
    from handcal.calibration.live.live_angles import LiveAngleEstimator, LiveGeometry
    from handcal.devices.files.session_io import load_trial_markers
    from tests.test_app_fakes import FakeStream

    session, truth = sim
    cols = ("index_mcp_fe", "middle_pip_fe", "ring_pip_fe", "little_pip_fe")
    tracker = FakeStream("markers", rate_hz=60.0)
    est = LiveAngleEstimator(185.0, 83.0, "right", marker_set="reference")     # nothing recorded yet
    plots = JointPlots(cols, angle_every=1)
    qtbot.addWidget(plots)
    plots.resize(1000, 500)
    plots.show()
    plots.attach(None, tracker, est)
    st = load_trial_markers(session, session.trial("static"))
    for k in range(0, 240, 4):                                  # 4 s of the static pose, 15 Hz
        _push(tracker, st, 0.0, k, k + 4)
        plots.poll()
    assert est.geometry.provisional and len(plots.zero_changes) == 1
    y = plots.angles.y[-plots.angles.n:]
    j = [est.columns.index(c) for c in cols]
    # the frames before the zero was found are drawn on it too: a flat line from the start, near the truth's 0
    assert np.isfinite(y[:30, j]).mean() > 0.9
    assert np.nanmax(np.abs(y[:, j])) < 6.0                     # the skin drifts a few degrees in 4 s
    # the static take recorded: the geometry swapped in from the worker's side; the window is drawn again
    geo = LiveGeometry.from_session(replace(session, trials=(session.trial("static"),)))
    before = plots.angles.y[-plots.angles.n:].copy()
    est.set_geometry(geo)
    _push(tracker, st, 0.0, 240, 244)
    plots.poll()
    after = plots.angles.y[-plots.angles.n:]
    assert len(plots.zero_changes) == 2
    assert not np.allclose(before[:, j], after[:-4, j], equal_nan=True)     # redrawn, not kept
    steps = np.abs(np.diff(after[:, j], axis=0))
    assert np.nanmax(steps) < 3.0                                # a still hand: no step anywhere in the window
    tv = AngleTable.read_csv(truth / "static.angles.csv").values[:244, j]
    assert np.sqrt(np.nanmean((after[:, j] - tv) ** 2)) < 3.0


def test_joint_plot_says_when_its_angle_is_not_shown(qtbot, sim):
    from handcal.app.live_plots.page import JointPlots
    from handcal.calibration.live.live_angles import LiveAngleEstimator, LiveGeometry
    from dataclasses import replace
    from handcal.devices.files.session_io import load_trial_markers
    from tests.test_app_fakes import FakeStream

    session, _ = sim
    geo = LiveGeometry.from_session(replace(session, trials=(session.trial("static"),)))
    est = LiveAngleEstimator(185.0, 83.0, "right", geometry=geo)
    tracker = FakeStream("markers", rate_hz=60.0)
    plots = JointPlots(("thumb_cmc_fe", "thumb_cmc_abad"), angle_every=1)
    qtbot.addWidget(plots)
    plots.attach(None, tracker, est)
    m = load_trial_markers(session, session.trial("thumb_circumduction"))
    _push(tracker, m, 0.0, 0, 60)
    plots.poll()
    assert "thumb_cmc_fe" in est.untrusted
    assert plots.joint_plots[0].note_text == "not shown before the thumb circles"
    assert "thumb circle" in plots.joint_plots[0].note.textItem.toPlainText()
    assert np.isnan(plots.joint_plots[0].angle_curve.getData()[1]).all()


def test_live_view_says_what_the_zero_is_and_when_it_changed(tmp_path, sim):
    from handcal.app.services.live_view import LiveView
    from handcal.calibration.live.live_angles import LiveGeometry
    from dataclasses import replace
    from handcal.core.records import Subject

    session, _ = sim
    view = LiveView(lambda: Subject("S", "right", 185.0, 83.0), lambda: "reference", lambda: None)
    est = view.estimator()
    assert view.text().startswith("No zero yet")
    est.set_geometry(LiveGeometry.from_session(replace(session, trials=(session.trial("static"),))))
    text = view.text()
    assert text.startswith("Zero: the static pose; changed at ") and "(lines redrawn on it). " in text
