"""Live angles against the simulator's truth; the same as the reference method; any block size; both sides."""
from dataclasses import replace

import numpy as np
import pytest

from handcal.calibration.live.live_angles import LiveAngleEstimator, LiveGeometry, live_trial_angles
from handcal.hand_model.angles import ANGLE_COLUMNS
from handcal.hand_model.digits import FINGERS

FINGER_COLS = [j for j, c in enumerate(ANGLE_COLUMNS) if c.split("_")[0] in FINGERS]


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    from handcal.devices.files.session_io import load_session
    from handcal.devices.simulator import VirtualSubject, simulate_session

    folder = tmp_path_factory.mktemp("live") / "S"
    res = simulate_session(folder, seed=1, subject=VirtualSubject(1, nominal=True), duration_scale=0.5,
                           occlusion=0.02, validation_repeats=1)
    return load_session(folder), res.truth_folder


def _truth(truth, name):
    from handcal.calibration.angles.angle_table import AngleTable

    return AngleTable.read_csv(truth / f"{name}.angles.csv").values


def _feed(est, markers, block):
    pts = markers.points
    return np.concatenate([est.update(pts[i:i + block], markers.labels) for i in range(0, len(pts), block)])


def _only(session, *names):
    return replace(session, trials=tuple(session.trial(n) for n in names))


def test_static_take_alone_gives_fingers_within_a_few_degrees(sim):
    session, truth = sim
    geo = LiveGeometry.from_session(_only(session, "static"), "reference")
    err = []
    for name in ("mcp_fe", "flexion", "abad_v1", "flexion_v1"):
        tab = live_trial_angles(session, name, geometry=geo)
        d = (tab.values - _truth(truth, name))[:, FINGER_COLS]
        err.append(d[np.isfinite(d)])
    rms = float(np.sqrt(np.mean(np.concatenate(err) ** 2)))
    print(f"live fingers RMS, static take only: {rms:.2f} deg")
    assert rms < 4.0                     # benchmarks/accuracy.py: 2.7-3.3 on full-length sessions


def test_every_take_brings_it_to_the_reference_method(sim):
    from handcal.calibration.angles.session_angles import trial_angles
    from handcal.calibration.personalised.personalise import personalise

    session, truth = sim
    calib = replace(session, trials=tuple(t for t in session.trials if not t.validation))
    pers = personalise(calib)
    geo = LiveGeometry.from_session(calib, "reference", personalised=pers)
    live = live_trial_angles(session, "flexion_v1", geometry=geo)
    offline = trial_angles(session, "reference", trials=["flexion_v1"], personalised=pers)["flexion_v1"]
    d = np.abs(live.values - offline.values)
    assert np.nanmedian(d) < 0.01                   # complete frames: the same solve
    seen = np.isfinite(d).any(axis=0)
    assert seen.sum() >= 20 and np.all(np.nanmedian(d[:, seen], axis=0) < 0.01)   # every column: the same zero
    assert np.nanpercentile(d, 99) < 2.0             # gaps: the last complete frame, not both sides
    err = (live.values - _truth(truth, "flexion_v1"))[:, FINGER_COLS]
    assert np.sqrt(np.nanmean(err ** 2)) < 3.0
    assert "knuckle (MCP) centres" in geo.description


def test_flat_static_pose_reads_zero(sim):
    session, _ = sim
    geo = LiveGeometry.from_session(_only(session, "static"), "reference")
    why = {}
    tab = live_trial_angles(session, "static", geometry=geo, why=why)
    shown = [j for j, c in enumerate(ANGLE_COLUMNS) if c not in why and not c.startswith("thumb_cmc")]
    med = np.nanmedian(tab.values[:, shown], axis=0)
    assert np.isfinite(med).all()
    # the thumb's base waits for its centre (no circle take yet): said, not drawn
    assert {"thumb_cmc_fe", "thumb_cmc_abad"} <= set(why) and "thumb circle" in why["thumb_cmc_fe"]
    assert np.isnan(tab.values[:, [ANGLE_COLUMNS.index(c) for c in why]]).all()
    assert np.abs(med).max() < 1.0, dict(zip(ANGLE_COLUMNS, np.round(med, 1)))
    # the old anthropometric one-marker IK read PIP 37-51 deg here; per frame it stays near zero too
    assert np.nanpercentile(np.abs(tab.values[:, FINGER_COLS]), 95) < 3.0


def test_block_size_does_not_change_the_angles(sim):
    from handcal.devices.files.session_io import load_trial_markers

    session, _ = sim
    geo = LiveGeometry.from_session(_only(session, "static", "mcp_fe"), "reference")
    m = load_trial_markers(session, session.trial("flexion"))
    a = _feed(LiveAngleEstimator(190, 85, geometry=geo), m, 1)
    b = _feed(LiveAngleEstimator(190, 85, geometry=geo), m, 4)
    c = _feed(LiveAngleEstimator(190, 85, geometry=geo), m, 13)
    assert np.array_equal(np.isnan(a), np.isnan(b)) and np.array_equal(np.isnan(a), np.isnan(c))
    assert np.nanmax(np.abs(a - b)) < 0.05 and np.nanmax(np.abs(a - c)) < 0.05


def test_left_hand_reads_like_right(sim):
    from handcal.devices.files.session_io import load_trial_markers

    session, _ = sim
    st = load_trial_markers(session, session.trial("static"))
    fl = load_trial_markers(session, session.trial("flexion"))
    right = LiveAngleEstimator(190, 85, "right", st)
    left = LiveAngleEstimator(190, 85, "left", st.mirrored())
    a = right.update(fl.points[100:130], fl.labels)
    b = left.update(fl.mirrored().points[100:130], fl.labels)
    assert np.isfinite(a[:, FINGER_COLS]).mean() > 0.8             # less the angles not shown (see _judge)
    assert right.untrusted == left.untrusted
    assert np.allclose(a, b, equal_nan=True, atol=1e-6)


def test_before_the_static_pose(sim):
    """No zero yet: nothing is drawn until the hand is held still for half a second, then the angles are
    measured from that pose (the truth's zero is the static pose, which that still hand is)."""
    from handcal.calibration.live.live_angles import ZERO_S
    from handcal.devices.files.session_io import load_trial_markers

    ZERO_FRAMES = round(ZERO_S * 60)                    # at the 60 Hz counted without the frames' times

    session, truth = sim
    est = LiveAngleEstimator.from_session(_only(session))        # nothing recorded yet
    assert not est.geometry.has_static and "No zero yet" in est.geometry.zero_text
    fl = load_trial_markers(session, session.trial("flexion"))
    assert np.isnan(est.update(fl.points[:200], fl.labels)).all()   # moving: no zero taken from it
    assert not est.geometry.has_static
    st = load_trial_markers(session, session.trial("static"))
    est = LiveAngleEstimator.from_session(_only(session))
    first = np.concatenate([est.update(st.points[i:i + 4], st.labels) for i in range(0, ZERO_FRAMES + 8, 4)])
    assert est.geometry.provisional and "provisional" in est.geometry.zero_text
    assert np.isnan(first[:ZERO_FRAMES - 4]).all()
    later = np.concatenate([est.update(st.points[i:i + 4], st.labels) for i in range(ZERO_FRAMES + 8, 400, 4)])
    d = (later - _truth(truth, "static")[ZERO_FRAMES + 8:400])[:, FINGER_COLS]
    assert np.isfinite(d).mean() > 0.5
    assert np.sqrt(np.nanmean(d ** 2)) < 3.0
    # the static take itself as `--method live` shows it: the window before the zero redrawn on it
    tab = live_trial_angles(_only(session, "static"), "static")
    assert np.isfinite(tab.values[:ZERO_FRAMES, ANGLE_COLUMNS.index("index_mcp_fe")]).all()
    steps = np.abs(np.diff(tab.values[:, FINGER_COLS], axis=0))
    assert np.nanmax(steps) < 10.0


def test_update_geometry_after_a_take(sim):
    session, _ = sim
    est = LiveAngleEstimator.from_session(_only(session, "static"))
    first = est.description
    geo = est.update_geometry(_only(session, "static", "mcp_fe", "pip_dip_fe"))
    assert est.geometry is geo and geo.trials == ("static", "mcp_fe", "pip_dip_fe")
    assert est.description != first and "finger joint (PIP, DIP) centres" in est.description


def test_digit_without_markers_is_nan(sim):
    from handcal.devices.files.session_io import load_trial_markers

    session, _ = sim
    est = LiveAngleEstimator.from_session(_only(session, "static"))
    fl = load_trial_markers(session, session.trial("flexion"))
    keep = [lab for lab in fl.labels if lab not in ("PIP3", "DIP3", "TIP3")]
    out = est.update(fl.subset(keep).points[:50], tuple(keep))
    for c in ("middle_mcp_fe", "middle_pip_fe", "middle_dip_fe", "index_middle_abad"):
        assert np.isnan(out[:, ANGLE_COLUMNS.index(c)]).all()
    assert np.isfinite(out[:, ANGLE_COLUMNS.index("index_pip_fe")]).mean() > 0.9


def test_reduced_marker_set_uses_the_ik_zeroed_on_the_static(sim):
    from handcal.app.protocol import IK_MARKERS
    from handcal.devices.files.session_io import load_trial_markers

    session, truth = sim
    st = load_trial_markers(session, session.trial("static"))
    keep = [lab for lab in IK_MARKERS + ("MCP1",) if st.has(lab)]
    est = LiveAngleEstimator(session.subject.hand_length_mm, session.subject.palm_width_mm, "right",
                             st.subset(keep), marker_set="ik")
    flat = _feed(est, st.subset(keep), 4)
    assert np.abs(np.nanmedian(flat[:, FINGER_COLS], axis=0)).max() < 2.0
    rms = {}
    for name in ("mcp_fe", "abad_v1", "flexion_v1"):
        m = load_trial_markers(session, session.trial(name)).subset(keep)
        est2 = LiveAngleEstimator(190, 85, "right", geometry=est.geometry)
        err = (_feed(est2, m, 4) - _truth(truth, name))[:, FINGER_COLS]
        rms[name] = float(np.sqrt(np.nanmean(err ** 2)))
    print("live IK fingers RMS (reduced set, static only):", {k: round(v, 2) for k, v in rms.items()})
    # one marker per finger: fine while PIP stays extended, rough in a fist (the elbow twins); the former
    # live IK, without a zero: 15.0, 14.0 and 10.2 deg
    assert rms["mcp_fe"] < 6.0 and rms["abad_v1"] < 6.0 and rms["flexion_v1"] < 11.0
    # what the plot cannot tell yet is said under it, for the reduced set only
    assert "Reduced marker set" in est.description and "(PIP)" in est.description
    full = LiveAngleEstimator(session.subject.hand_length_mm, session.subject.palm_width_mm, "right", st,
                              marker_set="reference")
    assert "Reduced marker set" not in full.description


def test_the_marker_set_follows_the_markers_when_not_given(sim):
    from handcal.app.protocol import IK_MARKERS
    from handcal.devices.files.session_io import load_trial_markers

    session, _ = sim
    st = load_trial_markers(session, session.trial("static"))
    keep = [lab for lab in IK_MARKERS if st.has(lab)]
    assert LiveAngleEstimator(190, 85, "right", st).marker_set == "reference"
    assert LiveAngleEstimator(190, 85, "right", st.subset(keep)).marker_set == "ik"
    est = LiveAngleEstimator(190, 85)                             # no static: the stream decides
    fl = load_trial_markers(session, session.trial("flexion")).subset(keep)
    est.update(st.subset(keep).points[:40], keep)                 # held still: the provisional zero
    out = est.update(fl.points[:20], fl.labels)
    assert est.marker_set == "ik" and np.isfinite(out[:, ANGLE_COLUMNS.index("index_mcp_fe")]).all()


def test_reduced_set_takes_the_dip_coupling_from_the_model(sim):
    from dataclasses import replace as dc_replace

    from handcal.app.protocol import IK_MARKERS
    from handcal.devices.files.session_io import load_trial_markers

    session, _ = sim
    st = load_trial_markers(session, session.trial("static"))
    keep = [lab for lab in IK_MARKERS + ("MCP1",) if st.has(lab)]
    geo = LiveGeometry.from_static(st.subset(keep), 190, 85, "right", "ik")
    paper = geo.model.fingers["middle"].coupling
    personal = dc_replace(geo, model=geo.model.with_finger("middle", coupling=0.8))
    fl = load_trial_markers(session, session.trial("flexion")).subset(keep)
    pip, dip = ANGLE_COLUMNS.index("middle_pip_fe"), ANGLE_COLUMNS.index("middle_dip_fe")
    for g, c in ((geo, paper), (personal, 0.8)):
        out = _feed(LiveAngleEstimator(190, 85, geometry=g), fl, 4)
        bent = out[:, pip] > 20
        assert bent.sum() > 50
        assert np.allclose(out[bent, dip], c * out[bent, pip], atol=1e-6)


def test_cli_angles_method_live_gives_what_the_plot_showed(sim, tmp_path, capsys):
    from handcal.calibration.angles.angle_table import AngleTable
    from handcal.app.cli.main import main
    from handcal.devices.files.session_io import load_trial_markers

    session, _ = sim
    out = tmp_path / "live"
    assert main(["angles", str(session.path), "--method", "live", "-o", str(out),
                 "--trial", "static", "--trial", "abad"]) == 0
    err = capsys.readouterr().err
    assert "handcal: warning: static: Thumb base (CMC) flexion: not shown until the thumb circle take" in err
    got = AngleTable.read_csv(out / "abad.csv")
    # the wizard while recording abad (a take that fits no centre of its own: no refit as it goes) had the
    # takes before it; its plot fed the estimator in blocks
    before = [t.name for t in session.trials[:[t.name for t in session.trials].index("abad")] if not t.validation]
    geo = LiveGeometry.from_session(_only(session, *before), "reference")
    m = load_trial_markers(session, session.trial("abad"))
    shown = _feed(LiveAngleEstimator(190, 85, geometry=geo), m, 4)
    assert got.values.shape == shown.shape
    assert np.allclose(got.values, shown, atol=1e-3, equal_nan=True)      # the CSV keeps 4 decimals
    assert sorted(p.name for p in out.iterdir()) == ["abad.csv", "static.csv"]


def test_reduced_set_abad_in_a_fist_is_not_thrown_by_a_millimetre_of_skin():
    """Known answer: one DIP marker placed by the model's own kinematics (rigid marker, so PIP/MCP are the
    closed form's exact answer) with ab-ad 0 in a fist, moved 0.6 mm sideways (a skin marker's play): the raw
    azimuth turns by ~4-10 deg there (the marker is nearly over the MCP axis); the live ab-ad is shrunk by
    its precision, as offline, and reads within 1.5 deg. An extended finger at 8 deg ab-ad, the same 0.6 mm:
    its azimuth is precise, read within 1.5 deg of 8. The same whatever the block size."""
    from handcal.calibration.live.live_angles import _ik_block
    from handcal.hand_model.fk import finger_marker

    geo = LiveGeometry.default(190.0, 85.0, "ik")
    model = geo.model
    k = 12
    qs = {"fist": np.tile(np.deg2rad([0.0, 75.0, 95.0, 0.0]), (k, 1)),
          "open": np.tile(np.deg2rad([8.0, 5.0, 40.0, 0.0]), (k, 1))}
    for name, q in qs.items():
        hand = np.full((k, 7, 3), np.nan)
        for i, f in enumerate(FINGERS):
            g = model.fingers[f]
            qq = q.copy()
            qq[:, 3] = g.dip(qq[:, 2])
            lat = g.base_rotation[:, 1]
            hand[:, i] = finger_marker(model, f, qq) + 0.6 * lat * np.sign(np.arange(k) % 2 - 0.5)[:, None]
        outs = []
        for block in (1, 4, k):
            out = np.full((k, len(ANGLE_COLUMNS)), np.nan)
            state = {f: name == "fist" for f in FINGERS}           # the branch, carried across the blocks
            for s in range(0, k, block):
                part = np.full((min(block, k - s), len(ANGLE_COLUMNS)), np.nan)
                _ik_block(geo, hand[s:s + block], part, state)
                out[s:s + block] = part
            outs.append(out)
        for o in outs[1:]:
            np.testing.assert_allclose(o, outs[0], atol=1e-9, equal_nan=True)
        for f in FINGERS:
            ab = outs[0][:, ANGLE_COLUMNS.index(f"{f}_mcp_abad")]
            want = np.rad2deg(q[0, 0])
            assert np.abs(ab - want).max() < 1.5, (name, f, ab)


def test_reduced_set_reads_a_straight_finger_straight_then_follows_it_flexing():
    """Known answer: each DIP marker placed by the model's kinematics with the skin-aware marker the
    estimator assumes (its roll/slide, `ik_angles.centres_marker_model`), first the finger straight with the marker jittering
    0.3 mm along it (skin play: the reach r is stationary in PIP there, so the former closed form read
    PIP 5-25 deg), then the finger flexed well past the twin zone (PIP 70 deg, MCP 30 deg): PIP within
    4 deg of 0, then within 2 deg of 70 (and MCP within 2 deg of 30). The same whatever the block size."""
    from handcal.calibration.angles.ik_angles import centres_marker_model
    from handcal.calibration.live.live_angles import _ik_block
    from handcal.hand_model.fk import finger_marker

    geo = LiveGeometry.default(190.0, 85.0, "ik")
    model = geo.model
    n_flat, n_flex = 40, 20
    q = np.zeros((n_flat + n_flex, 4))
    q[n_flat:, 1:3] = np.deg2rad([30.0, 70.0])
    hand = np.full((q.shape[0], 7, 3), np.nan)
    for i, f in enumerate(FINGERS):
        g = model.fingers[f]
        qq = q.copy()
        qq[:, 3] = g.dip(qq[:, 2])
        m = finger_marker(model, f, qq, *centres_marker_model(geo.centres, f))
        along = (m - g.mcp) / np.linalg.norm(m - g.mcp, axis=1, keepdims=True)
        jitter = 0.3 * np.sin(np.arange(q.shape[0]) * 1.7)[:, None]
        hand[:, i] = m + np.where(np.arange(q.shape[0])[:, None] < n_flat, jitter, 0.0) * along
    outs = []
    for block in (1, 4, q.shape[0]):
        out = np.full((q.shape[0], len(ANGLE_COLUMNS)), np.nan)
        state = {f: False for f in FINGERS}                    # the branch, carried across the blocks
        for s in range(0, q.shape[0], block):
            part = np.full((min(block, q.shape[0] - s), len(ANGLE_COLUMNS)), np.nan)
            _ik_block(geo, hand[s:s + block], part, state)
            out[s:s + block] = part
        outs.append(out)
    for o in outs[1:]:
        np.testing.assert_allclose(o, outs[0], atol=1e-9, equal_nan=True)
    out = outs[0]
    for f in FINGERS:
        pip = out[:, ANGLE_COLUMNS.index(f"{f}_pip_fe")]
        mcp = out[:, ANGLE_COLUMNS.index(f"{f}_mcp_fe")]
        assert np.abs(pip[:n_flat]).max() < 4.0, (f, pip[:n_flat].round(1))
        assert np.abs(pip[n_flat:] - 70.0).max() < 2.0, (f, pip[n_flat:].round(1))
        assert np.abs(mcp[n_flat:] - 30.0).max() < 2.0, (f, mcp[n_flat:].round(1))


def test_reduced_set_takes_no_provisional_zero_from_a_fist():
    """Known answer (the simulator's hand, reduced marker set, before any static take): a fist held still is
    not taken as the zero (the reduced set's zero is the model's straight finger: a fist read as straight gave
    PIP -6..+16 deg in that fist): the fingers are NaN with the reason in `untrusted`; once the hand is held
    still with the fingers straight, that is the provisional zero and the fist read again follows the truth
    (PIP within 12 deg: 95-110 deg flexed)."""
    from handcal.calibration.live.live_angles import ZERO_S
    from handcal.devices.simulator import VirtualSubject
    from handcal.devices.simulator.kinematics import spec_angles
    from handcal.devices.simulator.live import SimulatedHand
    from handcal.hand_model.marker_labels import REDUCED_LABELS, SPEC_LABELS

    ZERO_FRAMES = round(ZERO_S * 60)                    # at the 60 Hz counted without the frames' times

    sub = VirtualSubject(0, hand_length_mm=190.0, palm_width_mm=85.0, nominal=True)
    hand = SimulatedHand(sub, seed=0, kind="fist")
    hand.set_movement("static", 3.0)
    hand.set_movement("fist", 5.0)
    t = np.arange(0.0, 7.0, 1.0 / 60.0)
    pts = hand.markers_lab(t)[:, [SPEC_LABELS.index(lab) for lab in REDUCED_LABELS]]
    truth = spec_angles(hand.angles(t))
    est = LiveAngleEstimator(sub.hand_length_mm, sub.palm_width_mm, "right", marker_set="ik")
    pip = [ANGLE_COLUMNS.index(f"{f}_pip_fe") for f in FINGERS]
    n = int(3.0 * 60)
    first = np.concatenate([est.update(pts[i:i + 4], REDUCED_LABELS) for i in range(0, n, 4)])
    assert first.shape[0] > 3 * ZERO_FRAMES and np.isnan(first[:, pip]).all()
    assert not est.geometry.has_static
    assert {f"{f}_pip_fe" for f in FINGERS} <= set(est.untrusted)
    assert "bent" in est.untrusted["index_pip_fe"]
    later = np.concatenate([est.update(pts[i:i + 4], REDUCED_LABELS) for i in range(n, t.size, 4)])
    assert est.geometry.provisional and not est.untrusted
    fist = slice(int(6.0 * 60) - n, None)
    d = later[fist][:, pip] - truth[n:][fist][:, pip]
    assert np.isfinite(d).all() and np.abs(d).max() < 12.0, np.abs(d).max(0)


def test_reduced_set_follows_a_finger_bending_on_through_its_farthest_reach():
    """Known answer (the simulator's hand, reduced marker set, its own truth): held still straight (the
    provisional zero), then whole-hand flexions. A finger bending from straight passes PIP values whose
    straight twin fits the one marker as well; the marker coming back nearer after its farthest reach while
    turning palmward takes the flexed twin (`_reach_passage`). Without it (the branch by the reach alone) the
    PIP read 17.7 deg RMS over the flexions, 37.5 on the frames bending through 30-60 deg; with it 10.1 and
    18.4. The same in blocks of 1, 4 or 7 frames."""
    from handcal.devices.simulator import VirtualSubject
    from handcal.devices.simulator.kinematics import spec_angles
    from handcal.devices.simulator.live import SimulatedHand
    from handcal.hand_model.marker_labels import REDUCED_LABELS, SPEC_LABELS

    sub = VirtualSubject(4, hand_length_mm=220.0, palm_width_mm=85.0 * 220.0 / 190.0, nominal=True)
    hand = SimulatedHand(sub, seed=4, kind="static")
    hand.set_movement("flexion", 2.0)
    t = np.arange(0.0, 14.0, 1.0 / 60.0)
    pts = hand.markers_lab(t)[:, [SPEC_LABELS.index(lab) for lab in REDUCED_LABELS]]
    truth = spec_angles(hand.angles(t))
    pip = [ANGLE_COLUMNS.index(f"{f}_pip_fe") for f in FINGERS]
    est = LiveAngleEstimator(sub.hand_length_mm, sub.palm_width_mm, "right", marker_set="ik")
    n = 120                                                         # 2 s held still: the provisional zero
    for i in range(0, n, 4):
        est.update(pts[i:i + 4], REDUCED_LABELS)
    assert est.geometry.provisional
    outs = []
    for block in (4, 1, 7):
        other = LiveAngleEstimator(sub.hand_length_mm, sub.palm_width_mm, "right", geometry=est.geometry)
        outs.append(np.concatenate([other.update(pts[i:i + block], REDUCED_LABELS) for i in range(n, t.size, block)]))
    for o in outs[1:]:
        np.testing.assert_allclose(o, outs[0], atol=1e-9, equal_nan=True)
    d = outs[0][:, pip] - truth[n:, pip]
    bending = (np.gradient(truth[n:, pip], axis=0) > 0) & (truth[n:, pip] > 30.0) & (truth[n:, pip] < 60.0)
    assert np.isfinite(d).mean() > 0.9
    assert np.sqrt(np.nanmean(d ** 2)) < 12.0
    assert np.sqrt(np.nanmean(d[bending] ** 2)) < 25.0


def test_block_size_does_not_change_the_angles_with_times(sim):
    """The frame rate measured from the times (after RATE_INTERVALS frames) switches at the same frame
    whatever the block size: the angles are the same in blocks of 1, 4 or 13 frames, and at the take's
    own 60 Hz the same as without times (to 1e-9 deg: the measured rate's last bit reaches the gap prior)."""
    from handcal.devices.files.session_io import load_trial_markers

    session, _ = sim
    geo = LiveGeometry.from_session(_only(session, "static", "mcp_fe"), "reference")
    m = load_trial_markers(session, session.trial("flexion"))
    t = m.time_s * 60.0 / 240.0                                  # the same frames read as a 240 Hz stream
    outs = []
    for block in (1, 4, 13):
        est = LiveAngleEstimator(190, 85, geometry=geo)
        outs.append(np.concatenate([est.update(m.points[i:i + block], m.labels, t[i:i + block])
                                    for i in range(0, m.n_frames, block)]))
        assert est.rate_hz_ == pytest.approx(240.0)
    for o in outs[1:]:
        assert np.array_equal(np.isnan(outs[0]), np.isnan(o)) and np.nanmax(np.abs(outs[0] - o)) < 0.05
    at60 = _feed(LiveAngleEstimator(190, 85, geometry=geo), m, 4)
    est = LiveAngleEstimator(190, 85, geometry=geo)
    own = np.concatenate([est.update(m.points[i:i + 4], m.labels, m.time_s[i:i + 4]) for i in range(0, m.n_frames, 4)])
    assert est.rate_hz_ == pytest.approx(60.0)       # 60.000000000000014 from the times: the gap prior's last bit
    assert np.array_equal(np.isnan(own), np.isnan(at60)) and np.nanmax(np.abs(own - at60)) < 1e-9


def test_a_gap_at_240_hz_is_bridged_as_the_same_gap_at_60_hz(sim):
    """Known answer: the middle PIP marker hidden for the same 0.18 s (11 frames at 60 Hz, 47 at 240) of the
    same movement (a fully seen second of the flexion take around its most curled PIP, resampled to 240 Hz so
    every fourth frame is a 60 Hz one), streamed with its times: the prior toward the last complete frame
    weakens per second, so the middle finger's angles at the shared frames are the 60 Hz ones (0.000 deg
    apart). Counted per frame (main's code) the 240 Hz pull weakened 4x faster: 0.85 deg apart."""
    from handcal.devices.files.session_io import load_trial_markers

    session, _ = sim
    geo = LiveGeometry.from_session(_only(session, "static", "mcp_fe"), "reference")
    m = load_trial_markers(session, session.trial("flexion"))
    cols = [ANGLE_COLUMNS.index(f"middle_{j}") for j in ("mcp_fe", "pip_fe", "dip_fe")]
    pip = _feed(LiveAngleEstimator(190, 85, geometry=geo), m, 4)[:, cols[1]]
    seen = np.isfinite(m.points).all(axis=(1, 2))
    ks = [k for k in np.argsort(-np.nan_to_num(pip, nan=-np.inf)) if 40 <= k <= m.n_frames - 21 and seen[k - 40:k + 21].all()]
    assert ks, "no fully seen second around a curl"
    p60 = m.points[ks[0] - 40:ks[0] + 21].copy()
    t60, t240 = np.arange(61) / 60.0, np.arange(241) / 240.0
    p240 = np.stack([np.interp(t240, t60, p60[:, i, j]) for i in range(p60.shape[1]) for j in range(3)], 1)
    p240 = p240.reshape(241, p60.shape[1], 3)
    gap60, gap240 = slice(35, 46), slice(4 * 35 - 3, 4 * 45 + 4)   # the same last complete frame in time
    p60[gap60, m.index("PIP3")] = np.nan
    p240[gap240, m.index("PIP3")] = np.nan
    out = {}
    for rate, pts, t in ((60.0, p60, t60), (240.0, p240, t240)):
        est = LiveAngleEstimator(190, 85, geometry=geo)
        step = int(rate / 15)
        out[rate] = np.concatenate([est.update(pts[i:i + step], m.labels, t[i:i + step])
                                    for i in range(0, t.size, step)])[:, cols]
        assert est.rate_hz_ == pytest.approx(rate)
    d = np.abs(out[60.0] - out[240.0][::4])
    assert np.isfinite(d[gap60]).all() and np.nanmax(d) < 0.02, np.nanmax(d)


def _still_hand_at(rate_hz, seconds):
    from handcal.devices.simulator import VirtualSubject
    from handcal.devices.simulator.live import SimulatedHand
    from handcal.hand_model.marker_labels import REDUCED_LABELS, SPEC_LABELS

    hand = SimulatedHand(VirtualSubject(0, hand_length_mm=190.0, palm_width_mm=85.0, nominal=True), seed=0,
                         kind="static")
    t = np.arange(0.0, seconds, 1.0 / rate_hz)
    return t, hand.markers_lab(t)[:, [SPEC_LABELS.index(lab) for lab in REDUCED_LABELS]], REDUCED_LABELS


@pytest.mark.parametrize("rate_hz", [60.0, 240.0])
def test_provisional_zero_waits_half_a_second_at_any_frame_rate(rate_hz):
    """Known answer: a hand held still (straight) streamed at 60 or 240 Hz with its times gets its
    provisional zero after half a second of frames (30 or 120); counted in 60 Hz frames (main's code) the
    240 Hz one took it after 30 frames, 0.125 s."""
    t, pts, labels = _still_hand_at(rate_hz, 1.0)
    est = LiveAngleEstimator(190.0, 85.0, "right", marker_set="ik")
    first = None
    for i in range(0, t.size, 2):
        est.update(pts[i:i + 2], labels, t[i:i + 2])
        if est.geometry.provisional and first is None:
            first = i + 2
    assert est.rate_hz_ == pytest.approx(rate_hz)
    assert first == round(0.5 * rate_hz), first


def test_reduced_set_direction_cue_at_240_hz_reads_as_at_60():
    """Known answer: the movement of `test_reduced_set_follows_a_finger_bending_on_through_its_farthest_reach`
    streamed at 60 and 240 Hz (with its times): the direction cue looks back PASS_WINDOW_S at either rate,
    so the PIP RMS against the truth is within 1 deg of the 60 Hz one (10.1 / 10.1 deg; bending through 30-60:
    18.4 / 18.5). Counted in 60 Hz frames (main's code) the 240 Hz stream's cue looked back 0.075 s and the
    PIP read 17.7 deg RMS, 37.5 bending: as without the cue."""
    from handcal.devices.simulator import VirtualSubject
    from handcal.devices.simulator.kinematics import spec_angles
    from handcal.devices.simulator.live import SimulatedHand
    from handcal.hand_model.marker_labels import REDUCED_LABELS, SPEC_LABELS

    sub = VirtualSubject(4, hand_length_mm=220.0, palm_width_mm=85.0 * 220.0 / 190.0, nominal=True)
    pip = [ANGLE_COLUMNS.index(f"{f}_pip_fe") for f in FINGERS]
    rms = {}
    for rate in (60.0, 240.0):
        hand = SimulatedHand(sub, seed=4, kind="static")
        hand.set_movement("flexion", 2.0)
        t = np.arange(0.0, 14.0, 1.0 / rate)
        pts = hand.markers_lab(t)[:, [SPEC_LABELS.index(lab) for lab in REDUCED_LABELS]]
        truth = spec_angles(hand.angles(t))
        est = LiveAngleEstimator(sub.hand_length_mm, sub.palm_width_mm, "right", marker_set="ik")
        step = int(rate / 15)
        out = np.concatenate([est.update(pts[i:i + step], REDUCED_LABELS, t[i:i + step])
                              for i in range(0, t.size, step)])
        assert est.geometry.provisional
        moving = t >= 2.0
        d = out[moving][:, pip] - truth[moving][:, pip]
        bending = (np.gradient(truth[moving][:, pip], axis=0) > 0) & (truth[moving][:, pip] > 30.0) & (
            truth[moving][:, pip] < 60.0)
        rms[rate] = (np.sqrt(np.nanmean(d ** 2)), np.sqrt(np.nanmean(d[bending] ** 2)))
    print("PIP RMS (all, bending 30-60) at 60 / 240 Hz:", rms)
    assert abs(rms[240.0][0] - rms[60.0][0]) < 1.0 and abs(rms[240.0][1] - rms[60.0][1]) < 2.0
