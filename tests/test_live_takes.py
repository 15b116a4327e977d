"""Live angles take by take against the simulator's truth (issue 21): every take of a session as the wizard
showed it (`--method live`), the quality gate's judging of those lines, and the zero's words."""
from dataclasses import replace

import numpy as np
import pytest

from handcal.calibration.angles.angle_table import AngleTable
from handcal.calibration.live.live_angles import live_trial_angles
from handcal.calibration.checks.trial_quality import check_live_angles, check_trial
from handcal.hand_model.angles import ANGLE_COLUMNS


def _simulate(tmp_path_factory, seed, hand_length_mm):
    from handcal.devices.files.session_io import load_session
    from handcal.devices.simulator import VirtualSubject, simulate_session

    folder = tmp_path_factory.mktemp("live_takes") / "S"
    sub = VirtualSubject(seed, hand_length_mm=hand_length_mm, palm_width_mm=0.45 * hand_length_mm)
    res = simulate_session(folder, seed=seed, subject=sub, duration_scale=0.5, occlusion=0.02, validation_repeats=1)
    return load_session(folder), res.truth_folder


@pytest.fixture(scope="module")
def small_hand(tmp_path_factory):
    """A child's hand (145 mm): the small levers where the live PIP/DIP used to flip branch."""
    return _simulate(tmp_path_factory, 7, 145.0)


@pytest.fixture(scope="module")
def adult_hand(tmp_path_factory):
    return _simulate(tmp_path_factory, 3, 200.0)


@pytest.fixture(scope="module")
def large_hand(tmp_path_factory):
    return _simulate(tmp_path_factory, 2, 230.0)


def _truth(truth, name):
    return AngleTable.read_csv(truth / f"{name}.angles.csv").values


def _rms_and_step(tab, truth, col):
    j = ANGLE_COLUMNS.index(col)
    v, t = tab.values[:, j], truth[:, j]
    d = v - t
    ok = np.isfinite(d)
    step = np.abs(np.diff(v))
    return (float(np.sqrt(np.mean(d[ok] ** 2))) if ok.any() else np.nan,
            float(np.nanmax(step)) if np.isfinite(step).any() else np.nan, float(ok.mean()),
            float(np.nanmax(np.abs(np.diff(t)))))


# the knuckle take runs on MCP centres guessed under the static MCP markers until it ends: its PIP lines
# (held straight) read up to ~7 deg off at deep knuckle flexion on a child's hand (benchmarks/live_takes.py)
PIP_IN_MCP_TAKE_DEG = 8.0
# a DIP shown (its markers judged able to give it within 4 deg SD) can still drift ~5 deg with the skin
DIP_DEG = 6.0


@pytest.mark.parametrize("hand", ["small_hand", "adult_hand"])
@pytest.mark.parametrize("take", ["static", "mcp_fe", "pip_dip_fe"])
def test_takes_before_their_centres_are_known(request, hand, take):
    """The takes recorded before the centres they need: each finger angle shown is within 5 deg RMS of the
    truth, and no line steps more than the hand moved between frames plus a few degrees; an angle not shown
    says why."""
    session, truth = request.getfixturevalue(hand)
    why = {}
    tab = live_trial_angles(session, take, why=why)
    tv = _truth(truth, take)
    shown = 0
    for f in ("index", "middle", "ring", "little"):
        for j in ("mcp_fe", "pip_fe", "dip_fe"):
            col = f"{f}_{j}"
            rms, step, frac, tstep = _rms_and_step(tab, tv, col)
            if col in why:
                assert frac == 0.0 and "not shown" in why[col]
                continue
            shown += 1
            assert frac > 0.9, col
            limit = PIP_IN_MCP_TAKE_DEG if take == "mcp_fe" and j == "pip_fe" else DIP_DEG if j == "dip_fe" else 5.0
            assert rms < limit, (take, col, rms)
            assert step < tstep + 12.0, (take, col, step, tstep)
    assert shown >= (7 if hand == "small_hand" else 9)    # a child's DIPs: too short for the skin markers


def test_little_dip_in_the_knuckle_take(adult_hand, large_hand):
    """The issue's case: PIP/DIP held straight while the knuckles bend deep; the little DIP read 34-122 deg
    stepping 88 deg between frames. Now either within 5 deg RMS with no step beyond the truth's by more than 6,
    or not shown and said why (the 200-mm hand's little finger: its DIP and nail markers are too close)."""
    shown = 0
    for session, truth in (adult_hand, large_hand):
        why = {}
        tab = live_trial_angles(session, "mcp_fe", why=why)
        rms, step, frac, tstep = _rms_and_step(tab, _truth(truth, "mcp_fe"), "little_dip_fe")
        if "little_dip_fe" in why:
            assert frac == 0.0 and "too close together" in why["little_dip_fe"]
            continue
        shown += 1
        assert frac > 0.9 and rms < 5.0 and step < tstep + 6.0, (rms, step, tstep)
    assert shown >= 1


def test_validation_take_after_every_calibration_take(small_hand):
    session, truth = small_hand
    why = {}
    tab = live_trial_angles(session, "flexion_v1", why=why)
    tv = _truth(truth, "flexion_v1")
    for col in ("index_mcp_fe", "index_pip_fe", "little_mcp_fe", "little_pip_fe", "thumb_mcp_fe"):
        rms, step, frac, tstep = _rms_and_step(tab, tv, col)
        assert col not in why and rms < 5.0 and step < tstep + 12.0, (col, rms, step)


def test_gate_says_what_the_live_view_got_wrong(small_hand):
    """A live line that jumps or leaves the joint's range is named in plain words; the take itself stays
    usable (report.ok), and a clean live view adds nothing."""
    from handcal.devices.files.session_io import load_trial_markers

    session, _ = small_hand
    markers = load_trial_markers(session, session.trial("mcp_fe"))
    why = {}
    live = live_trial_angles(session, "mcp_fe", why=why)
    clean = check_trial("mcp_fe", markers, live=live, live_untrusted=why)
    assert not [m for m in clean.live if "jumped" in m or "beyond" in m], clean.live
    bad = live.values.copy()
    j = ANGLE_COLUMNS.index("little_mcp_fe")
    bad[300:303, j] += 88.0                                        # a branch flip for three frames
    bad[500, ANGLE_COLUMNS.index("ring_mcp_fe")] = 150.0
    broken = AngleTable(live.time_s, live.columns, bad, np.zeros(len(live.columns)))
    report = check_trial("mcp_fe", markers, live=broken, live_untrusted=why)
    text = " ".join(report.live)
    assert "Little knuckle (MCP) flexion jumped 2 times by more than 10° between two frames" in text
    assert "Ring knuckle (MCP) flexion read" in text and "beyond what the joint can do" in text
    assert all(m in report.messages for m in report.live)


def test_gate_lists_angles_not_shown():
    t = np.arange(60) / 60.0
    values = np.zeros((60, len(ANGLE_COLUMNS)))
    j = ANGLE_COLUMNS.index("little_dip_fe")
    values[:, j] = np.nan
    live = AngleTable(t, ANGLE_COLUMNS, values, np.zeros(len(ANGLE_COLUMNS)))
    why = {"little_dip_fe": "Little end joint (DIP) flexion: not shown, its markers ..."}
    msgs, fig = check_live_angles("pip_dip_fe", live, 60.0, why)
    assert fig["live_not_shown"] == ["little_dip_fe"] and msgs == []        # not shown is not wrong
    from handcal.devices.markers import MarkerData

    m = MarkerData(("CAP",), np.zeros((60, 1, 3)), 60.0)
    rep = check_trial("pip_dip_fe", m, live=live, live_untrusted=why)     # the plots say it; the gate counts it
    assert rep.live == () and rep.figures["live_not_shown"] == ["little_dip_fe"]


def test_zero_is_said_in_words(small_hand):
    from handcal.calibration.live.live_angles import LiveGeometry

    session, _ = small_hand
    only = lambda *names: replace(session, trials=tuple(session.trial(n) for n in names))
    assert "No zero yet" in LiveGeometry.from_session(only()).zero_text
    assert LiveGeometry.from_session(only("static")).zero_text == "Zero: the static pose."
    text = LiveGeometry.from_session(only("static", "mcp_fe", "pip_dip_fe")).zero_text
    assert text == "Zero: the static pose, finger joints averaged with “Knuckles (MCP)”."     # the step list's words
    text = LiveGeometry.from_session(only("static", "mcp_fe", "abad")).zero_text
    assert text == "Zero: the static pose, finger joints averaged with “Knuckles (MCP)” and “Spread fingers”.", text


def test_take_refits_its_own_centres_as_it_goes(adult_hand):
    """The thumb circle take needs the CMC centre it measures: its base angles are not drawn until the take
    so far has fitted it (every 4 s), then drawn within 5 deg of the truth (`--method live` mirrors it)."""
    from handcal.calibration.live.live_angles import REFIT_EVERY_S, REFIT_LATENCY_S

    session, truth = adult_hand
    why = {}
    tab = live_trial_angles(session, "thumb_circumduction", why=why)
    tv = _truth(truth, "thumb_circumduction")
    for col in ("thumb_cmc_fe", "thumb_cmc_abad"):
        j = ANGLE_COLUMNS.index(col)
        v = tab.values[:, j]
        shown = np.isfinite(v)
        assert col not in why and shown.mean() > 0.3, (col, why.get(col))
        first = tab.time_s[np.flatnonzero(shown)[0]]
        assert first >= 0.0 and shown[tab.time_s > first + 0.5].mean() > 0.9
        assert np.sqrt(np.mean((v[shown] - tv[shown, j]) ** 2)) < 5.0, col
        # drawn from the first refit on, its window drawn again back to the take's start
        assert first < REFIT_EVERY_S + REFIT_LATENCY_S + 0.1 or not shown[:10].any()


def test_live_view_refits_during_a_take(adult_hand, tmp_path):
    """The wizard's side: LiveView.tick refits from the frames the estimator kept and swaps the geometry in;
    end_take hands the take's angles to the gate and stops any refit landing later."""
    import shutil
    from dataclasses import replace as dc_replace

    from handcal.app.services.live_view import LiveView
    from handcal.calibration.live.live_angles import IN_PROGRESS, LiveGeometry
    from handcal.devices.files.session_io import load_trial_markers, save_session

    session, _ = adult_hand
    folder = tmp_path / "S"
    shutil.copytree(session.path, folder)
    names = [t.name for t in session.trials]
    keep = dc_replace(session, trials=tuple(session.trials[:names.index("thumb_circumduction")]))
    save_session(folder, keep)
    sub = session.subject
    from handcal.core.records import Subject
    view = LiveView(lambda: Subject("S", sub.side, sub.hand_length_mm, sub.palm_width_mm), lambda: "reference",
                    lambda: folder)
    est = view.estimator()
    assert view.wait(60)
    view.begin_take("thumb_circumduction", 60.0)
    m = load_trial_markers(session, session.trial("thumb_circumduction"))
    refits = 0
    for i in range(0, m.n_frames, 4):
        est.update(m.points[i:i + 4], m.labels)
        if view.tick():
            refits += 1
            assert view.wait(60)
    assert refits >= 1 and IN_PROGRESS in est.geometry.trials
    assert "thumb_cmc_fe" not in est.untrusted
    values, columns, why, rate = view.end_take()
    assert values.shape == (m.n_frames, len(columns)) and rate == 60.0
    assert np.isfinite(values[:, columns.index("thumb_cmc_fe")]).mean() > 0.3
    assert view.end_take() is None and est.take_markers() is None
    assert isinstance(LiveGeometry.from_session(folder), LiveGeometry)


def test_a_take_takes_its_own_provisional_zero(small_hand):
    """Before any static take a still pose held between takes is a provisional zero; Record drops it, and the
    take's own first still half second (the static take's pose) is the zero."""
    from handcal.calibration.live.live_angles import ZERO_S, LiveAngleEstimator
    from handcal.devices.files.session_io import load_trial_markers

    session, _ = small_hand
    est = LiveAngleEstimator(145.0, 65.0, "right", marker_set="reference")
    st = load_trial_markers(session, session.trial("static"))
    ZERO_FRAMES = round(ZERO_S * 60)        # at the 60 Hz counted without the frames' times
    est.update(st.points[:2 * ZERO_FRAMES], st.labels)
    assert est.geometry.provisional and "last held still" in est.geometry.zero_text
    est.begin_take()
    assert not est.geometry.has_static and "No zero yet" in est.geometry.zero_text
    for i in range(0, 2 * ZERO_FRAMES, 4):
        est.update(st.points[100 + i:104 + i], st.labels)
    assert est.geometry.provisional and "at the start of this recording" in est.geometry.zero_text
    assert est.take_markers().n_frames == 2 * ZERO_FRAMES
