"""Reference angles and the personalised model on a simulated session against the simulator's truth."""
import json

import numpy as np
import pytest

from handcal.calibration.angles.angle_table import AngleTable
from handcal.calibration.angles.session_angles import trial_angles
from handcal.calibration.personalised.personalise import personalise
from handcal.calibration.personalised.personalised_model import PersonalisedModel
from handcal.core.errors import InputError
from handcal.hand_model.digits import FINGERS

SCALE = 0.5


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    from handcal.devices.simulator import simulate_session
    from handcal.devices.files.session_io import load_session

    folder = tmp_path_factory.mktemp("h3sim") / "S"
    res = simulate_session(folder, seed=0, duration_scale=SCALE, occlusion=0.02, validation_repeats=1)
    session = load_session(folder)
    pm = personalise(session)
    return session, res.truth_folder, pm


def rms_by_column(tab, truth):
    return {c: float(np.sqrt(np.nanmean((tab.column(c) - truth.column(c)) ** 2))) for c in tab.columns}


def test_personalised_lengths_match_geometry(sim):
    session, truth, pm = sim
    geo = json.loads((truth / "geometry.json").read_text())["segment_lengths_mm"]
    for f in FINGERS:
        # the middle phalanx trades with where the DIP marker sits along it when the DIP moves little
        for k, (seg, tol) in enumerate((("proximal", 2.5), ("middle", 4.0))):
            assert abs(pm.model.fingers[f].lengths[k] - geo[f][seg]) < tol, (f, seg)
        assert pm.lengths_table[f]["proximal"]["cor"] is not None
    for k, seg in enumerate(("metacarpal", "proximal")):
        assert abs(pm.model.thumb.lengths[k] - geo["thumb"][seg]) < 5.0, seg
    assert pm.provenance["index.mcp"].startswith("centre-of-rotation (mcp_fe")
    # the PIP/DIP chain on pip_dip_fe joined with the other takes of CHAIN_KINDS
    assert pm.provenance["index.pip_dip"] == "centre-of-rotation (pip_dip_fe, flexion)"
    assert pm.provenance["index.dip_marker_offset"].startswith("static markers")


def test_personalised_model_roundtrip(sim):
    _, _, pm = sim
    back = PersonalisedModel.from_dict(json.loads(json.dumps(pm.to_dict())))
    assert np.allclose(back.centres.mcp["ring"], pm.centres.mcp["ring"])
    assert np.allclose(back.centres.finger_fits["little"].params_, pm.centres.finger_fits["little"].params_)


def test_reference_angles_against_truth(sim):
    session, truth, pm = sim
    tabs = trial_angles(session, "reference", trials=["flexion_v1", "abad_v1"], personalised=pm)
    worst = {}
    for name, tab in tabs.items():
        t = AngleTable.read_csv(truth / f"{name}.angles.csv")
        assert tab.n_frames == t.n_frames
        r = rms_by_column(tab, t)
        for c, v in r.items():
            worst[c] = max(worst.get(c, 0.0), v)
    print("reference RMS (deg):", {c: round(v, 1) for c, v in worst.items()})
    fe = [worst[f"{f}_mcp_fe"] for f in FINGERS]
    ab = [worst[f"{f}_mcp_abad"] for f in FINGERS]
    pip = [worst[f"{f}_pip_fe"] for f in FINGERS]
    dip = [worst[f"{f}_dip_fe"] for f in FINGERS]
    assert max(fe) < 2.5 and max(ab) < 3.0
    assert np.median(pip) < 3.0 and max(pip) < 5.0
    # the simulator's skin drift limits DIP (see report), and the marker model's parameter errors scale with the
    # DIP range: 5 deg held while the simulated coupling was the paper's (DIP below 35 deg); the subject's
    # coupling is now drawn over the range people span (this one's DIP reaches 60-80 deg)
    assert np.median(dip) < 6.0
    assert worst["thumb_cmc_fe"] < 4.0 and worst["thumb_cmc_abad"] < 4.0


def test_digit_without_markers_gives_nan(sim, tmp_path):
    session, _, pm = sim
    from handcal.calibration.angles.reference import reference_trial, static_reference
    from handcal.devices.files.session_io import load_trial_markers

    st = load_trial_markers(session, session.trial("static"))
    m = load_trial_markers(session, session.trial("abad_v1"))
    keep = [lab for lab in m.labels if lab not in ("PIP4", "DIP4", "TIP4")]
    tab = reference_trial(m.subset(keep), pm, static_reference(st, pm))
    assert np.isnan(tab.column("ring_pip_fe")).all() and np.isnan(tab.column("ring_little_abad")).all()
    assert np.isfinite(tab.column("index_pip_fe")).mean() > 0.9


def test_missing_static_is_an_input_error(sim):
    import dataclasses

    session, _, pm = sim
    no_static = dataclasses.replace(session, trials=tuple(t for t in session.trials if t.kind != "static"))
    with pytest.raises(InputError, match=r"session\.json.*'static'"):
        trial_angles(no_static, "reference", personalised=pm)


def test_angle_table_csv_roundtrip(tmp_path):
    tab = AngleTable(np.arange(3) / 60.0, ("index_mcp_fe", "index_pip_fe"),
                     np.array([[1.0, np.nan], [2.0, 3.0], [4.5, 5.25]]), np.array([0.0, 0.5]))
    p = tmp_path / "t.csv"
    tab.to_csv(p)
    text = p.read_text().splitlines()
    assert text[0] == "time_s,index_mcp_fe,index_pip_fe" and text[1].endswith(",nan")
    back = AngleTable.read_csv(p)
    assert back.columns == tab.columns
    assert np.allclose(back.values, tab.values, equal_nan=True)
    assert not [q for q in tmp_path.iterdir() if q.name.startswith(".")]
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,a\n0.0,1,2\n")
    with pytest.raises(InputError, match="bad.csv: row 2"):
        AngleTable.read_csv(bad)


def test_quality_of_simulated_calibration_trials(sim):
    from handcal.calibration.checks.trial_quality import check_trial
    from handcal.devices.files.session_io import load_trial_markers

    session, _, pm = sim
    names = ["mcp_fe", "pip_dip_fe", "thumb_circumduction", "flexion_v1"]
    tabs = trial_angles(session, "reference", trials=names, personalised=pm)
    good = check_trial("mcp_fe", load_trial_markers(session, session.trial("mcp_fe")), tabs["mcp_fe"])
    assert good.ok, good.messages
    assert check_trial("pip_dip_fe", load_trial_markers(session, session.trial("pip_dip_fe")), tabs["pip_dip_fe"]).ok
    # open-and-close the hand is not an MCP-only movement: the PIP joints did not stay straight
    bad = check_trial("mcp_fe", load_trial_markers(session, session.trial("flexion_v1")), tabs["flexion_v1"])
    assert not bad.ok and any("must stay straight" in m for m in bad.messages)


def test_left_hand_session(tmp_path):
    from handcal.devices.simulator import VirtualSubject, simulate_session
    from handcal.devices.files.session_io import load_session

    folder = tmp_path / "L"
    res = simulate_session(folder, seed=4, subject=VirtualSubject(4, side="left"), duration_scale=0.35,
                           occlusion=0.0, validation_repeats=1)
    session = load_session(folder)
    assert session.subject.side == "left"
    tab = trial_angles(session, "reference", trials=["flexion_v1"])["flexion_v1"]
    t = AngleTable.read_csv(res.truth_folder / "flexion_v1.angles.csv")
    for f in FINGERS:
        assert np.sqrt(np.nanmean((tab.column(f"{f}_mcp_fe") - t.column(f"{f}_mcp_fe")) ** 2)) < 3.0
    assert np.sqrt(np.nanmean((tab.column("index_middle_abad") - t.column("index_middle_abad")) ** 2)) < 4.0


def test_lost_marker_on_a_curled_finger_is_bridged(sim):
    """The PIP marker of the curled middle finger hidden for 0.4 s (longer than gap filling bridges): the
    reference angles stay on the right branch (no 180 deg ab-ad jump), within a few degrees of the truth,
    and those frames count as filled."""
    from handcal.calibration.angles.reference import reference_trial, static_reference
    from handcal.devices.files.session_io import load_trial_markers

    session, truth, pm = sim
    st = load_trial_markers(session, session.trial("static"))
    m = load_trial_markers(session, session.trial("flexion_v1"))
    t = AngleTable.read_csv(truth / "flexion_v1.angles.csv")
    pip = t.column("middle_pip_fe") + t.column("middle_mcp_fe")
    k = int(np.argmax(pip))                                   # the most curled frame
    gap = slice(max(k - 12, 1), k + 12)
    pts = m.points.copy()
    pts[gap, m.index("PIP3")] = np.nan
    zero = static_reference(st, pm)
    tab = reference_trial(m.with_points(pts), pm, zero)
    seen = reference_trial(m, pm, zero)                      # the same frames with the marker seen
    for col in ("middle_mcp_abad", "middle_mcp_fe", "middle_pip_fe", "middle_dip_fe"):
        err = tab.column(col)[gap] - seen.column(col)[gap]
        assert np.isfinite(err).all() and np.abs(err).max() < 3.0, (col, np.abs(err).max())
        assert np.abs(tab.column(col)[gap] - t.column(col)[gap]).max() < 10.0, col
    assert tab.filled_fraction[tab.columns.index("middle_pip_fe")] > 0
    assert tab.filled_fraction[tab.columns.index("index_pip_fe")] < tab.filled_fraction[tab.columns.index("middle_pip_fe")]


def _resampled(p, t_from, t_to):
    """{label: (M,3)} the points p {label: (N,3)} at times t_from (N,) s linearly resampled to t_to (M,) s."""
    return {lab: np.stack([np.interp(t_to, t_from, v[:, j]) for j in range(3)], 1) for lab, v in p.items()}


def test_a_gap_at_240_hz_is_bridged_as_the_same_gap_at_60_hz(sim):
    """Known answer: the curled middle finger's PIP marker hidden for the same 0.18 s (11 frames at 60 Hz,
    47 at 240) of the same movement (its 60 Hz frames resampled to 240 Hz, so every fourth frame is a 60 Hz
    one): the prior's sd grows per second, so the bridged angles at the shared frames are the 60 Hz ones
    (0.000 deg apart). Counted per frame (main's code) the 240 Hz prior weakened 4x faster: 0.40 deg apart."""
    from handcal.calibration.angles.reference import hand_points
    from handcal.calibration.personalised.joint_centres import digit_tracks
    from handcal.devices.files.session_io import load_trial_markers
    from handcal.hand_model.marker_labels import FINGER_LABELS

    session, _, pm = sim
    m = load_trial_markers(session, session.trial("flexion_v1"))
    labs = FINGER_LABELS["middle"][1:]
    p = hand_points(m, pm.frame, labs)
    seen = np.all([np.isfinite(p[lab]).all(1) for lab in labs], axis=0)
    curl = digit_tracks(pm.centres, p, m.n_frames)["middle"].phi[:, 1]
    ks = [k for k in np.argsort(-np.nan_to_num(curl, nan=-np.inf)) if 30 <= k < m.n_frames - 30 and seen[k - 30:k + 31].all()]
    assert ks, "no fully seen second around a curl"
    w = slice(ks[0] - 30, ks[0] + 31)
    t60 = np.arange(61) / 60.0
    t240 = np.arange(241) / 240.0
    p60 = {lab: p[lab][w].copy() for lab in labs}
    p240 = _resampled(p60, t60, t240)
    gap60, gap240 = slice(25, 36), slice(4 * 25 - 3, 4 * 35 + 4)    # the same last / next seen frame in time
    p60["PIP3"][gap60] = np.nan
    p240["PIP3"][gap240] = np.nan
    a = digit_tracks(pm.centres, p60, 61, 12, 60.0)["middle"]
    b = digit_tracks(pm.centres, p240, 241, 48, 240.0)["middle"]
    assert a.estimated[gap60].all() and b.estimated[gap240].all()
    d = np.rad2deg(np.abs(a.phi - b.phi[::4]))
    assert np.isfinite(d).all() and d.max() < 0.02, d.max()


def test_mcp_abad_stays_defined_when_the_finger_points_down(sim):
    """At high MCP flexion the proximal phalanx's projection on the palm is short; ab-ad is read from the
    finger's flexion plane, so it does not jump there."""
    session, truth, pm = sim
    tab = trial_angles(session, "reference", trials=["flexion_v1"], personalised=pm)["flexion_v1"]
    t = AngleTable.read_csv(truth / "flexion_v1.angles.csv")
    flexed = t.column("index_mcp_fe") > 60
    assert flexed.sum() > 20
    for f in FINGERS:
        err = tab.column(f"{f}_mcp_abad")[flexed] - t.column(f"{f}_mcp_abad")[flexed]
        err = err[np.isfinite(err)]
        # the static trial's skin drift leaves some degrees here (docs/reference-method.md, finger planes)
        assert np.sqrt(np.mean(err ** 2)) < 6.0 and np.abs(err).max() < 10.0, f


def test_pip_dip_zero_averages_static_and_extended_trials(sim):
    """The PIP/DIP zero is the mean of the static's and each extended-finger trial's medians; other columns
    keep the static alone (a trial too short to count is ignored). A resting take joins them
    (`test_pip_dip_zero_counts_the_resting_takes`)."""
    from handcal.devices.files.session_io import load_trial_markers
    from handcal.calibration.angles.reference import raw_angles, static_reference, hand_points
    from handcal.hand_model.marker_labels import DIGIT_LABELS
    from handcal.calibration.personalised.joint_centres import digit_tracks

    session, _, pm = sim
    st = load_trial_markers(session, session.of_kind("static")[0])
    ab = load_trial_markers(session, session.of_kind("abad", validation=False)[0])
    alone, both = static_reference(st, pm), static_reference(st, pm, [ab])
    from handcal.calibration.angles.reference import _masked

    tr = digit_tracks(pm.centres, hand_points(ab, pm.frame, DIGIT_LABELS), ab.n_frames)
    # the medians over the frames whose markers determine the angle (gaps beyond the fill limit left out)
    r = _masked(raw_angles(tr, pm.centres.mcp["ring"]), ab, None)
    for kind in ("_pip_fe", "_dip_fe"):
        # the zero's standard error over two epochs, the epochs' variance pooled over the four fingers (each
        # finger's half their difference squared, one degree of freedom each); one epoch: not measured
        half = [0.5 * abs(alone[f + kind] - np.nanmedian(r[f + kind])) for f in FINGERS]
        for f in FINGERS:
            assert both["_zero_se"][f + kind] == pytest.approx(np.sqrt(np.mean(np.square(half))), abs=1e-9)
            assert both["_zero_epochs"][f + kind] == pytest.approx([alone[f + kind], np.nanmedian(r[f + kind])])
            assert np.isnan(alone["_zero_se"][f + kind])
    for f in FINGERS:
        for col in (f"{f}_pip_fe", f"{f}_dip_fe"):
            assert both[col] == pytest.approx(0.5 * (alone[col] + np.nanmedian(r[col])), abs=1e-9)
        assert both[f"{f}_mcp_fe"] == alone[f"{f}_mcp_fe"]
    from handcal.devices.markers import MarkerData

    few = MarkerData(ab.labels, ab.points[:10], ab.rate_hz, ab.filled[:10], ab.source)
    short = static_reference(st, pm, [few])
    assert all(short[f"{f}_dip_fe"] == alone[f"{f}_dip_fe"] for f in FINGERS)


def test_pip_dip_zero_counts_the_resting_takes(sim):
    """A take that leaves the fingers alone is one more epoch of the PIP/DIP zero: the zero is the mean of the
    static's, the extended trial's and the resting take's medians for each finger that rests in it (on the
    old code the resting take set the MCP f-e zero only)."""
    from handcal.devices.files.session_io import load_trial_markers
    from handcal.calibration.angles.reference import _masked, raw_angles, static_reference, hand_points
    from handcal.hand_model.marker_labels import DIGIT_LABELS
    from handcal.calibration.personalised.joint_centres import digit_tracks

    session, _, pm = sim
    st = load_trial_markers(session, session.of_kind("static")[0])
    ab = load_trial_markers(session, session.of_kind("abad", validation=False)[0])
    th = load_trial_markers(session, session.of_kind("thumb_mcp_ip_fe")[0])
    alone, ext, both = static_reference(st, pm), static_reference(st, pm, [ab]), static_reference(st, pm, [ab], rest=[th])
    med = lambda m, col: np.nanmedian(_masked(raw_angles(digit_tracks(pm.centres, hand_points(m, pm.frame, DIGIT_LABELS),
                                                                      m.n_frames), pm.centres.mcp["ring"]), m, None)[col])
    rested = 0
    for f in FINGERS:
        if both[f"{f}_mcp_fe"] == alone[f"{f}_mcp_fe"]:
            continue                                      # not seen resting in the thumb's take
        rested += 1
        for col in (f"{f}_pip_fe", f"{f}_dip_fe"):
            assert both[col] == pytest.approx((alone[col] + med(ab, col) + med(th, col)) / 3.0, abs=1e-9)
            assert both[col] != pytest.approx(ext[col], abs=1e-6)
    assert rested >= 3


def _finger_plane_frames(rng, n, centre, lateral, psi):
    """Markers (n,3,3) of a finger in vertical planes of azimuth psi (n,) through centre, the three markers
    at `lateral` (3,) mm from the plane, the chain flexing (in-plane distances and heights vary)."""
    mcp, pip = rng.uniform(0, 1.4, n), rng.uniform(0, 1.6, n)
    dip = 0.5 * pip
    seg = np.array([45.0, 25.0, 15.0])
    ang = np.stack([mcp, mcp + pip, mcp + pip + dip], 1)
    along = np.cumsum(seg * np.cos(ang), 1)
    down = np.cumsum(seg * np.sin(ang), 1)
    u = np.stack([np.cos(psi), np.sin(psi), 0 * psi], 1)
    v = np.stack([-np.sin(psi), np.cos(psi), 0 * psi], 1)
    m = (centre + along[..., None] * u[:, None] + lateral[None, :, None] * v[:, None]
         - down[..., None] * np.array([0.0, 0.0, 1.0]))
    return m + rng.normal(0, 0.3, m.shape)


def test_finger_plane_fit_finds_the_centre_across_the_hand_and_the_lateral_offsets():
    """The static pose cannot tell the markers' lateral offsets from the plane's azimuth; flexed frames
    (the markers at other proportions of distance from the centre) can. Start 2 mm off with static-pose
    offsets."""
    from handcal.calibration.personalised.joint_centres import finger_azimuth, fit_finger_plane, lateral_offsets

    rng = np.random.default_rng(3)
    centre, lateral = np.array([80.0, 20.0, 0.0]), np.array([0.8, -0.6, 1.2])
    m = _finger_plane_frames(rng, 2000, centre, lateral, np.radians(rng.uniform(-12, 12, 2000)))
    static = _finger_plane_frames(rng, 1, centre, lateral, np.zeros(1))[0]
    start = centre + np.array([0.0, 2.0, 0.0])
    lat0 = lateral_offsets(start, static)
    c, lat = fit_finger_plane(start, lat0, m)
    assert np.allclose(c[[0, 2]], start[[0, 2]])
    # a sideways shift of the centre with the same shift of every offset is (nearly) the same set of planes:
    # only the offsets relative to the centre are determined, and those are found
    assert np.abs(lat + (c[1] - centre[1]) - lateral).max() < 0.3
    assert np.abs(lat0 + (start[1] - centre[1]) - lateral).max() > 1.0
    # the azimuth of the most flexed frames: now unbiased, before a few degrees off
    flexed = np.linalg.norm(m[:, 2, :2] - centre[:2], axis=1) < 50
    test = _finger_plane_frames(rng, 400, centre, lateral, np.zeros(400))
    far = np.linalg.norm(test[:, 2, :2] - centre[:2], axis=1) < 50
    assert flexed.any() and far.sum() > 20
    err_new = np.degrees(finger_azimuth(c, *test[far].transpose(1, 0, 2), lat))
    err_old = np.degrees(finger_azimuth(start, *test[far].transpose(1, 0, 2), lat0))
    assert abs(err_new.mean()) < 0.2 and abs(err_old.mean()) > 1.0


def test_finger_plane_fit_keeps_the_start_without_enough_frames():
    from handcal.calibration.personalised.joint_centres import fit_finger_plane

    rng = np.random.default_rng(4)
    centre, lateral = np.array([80.0, 20.0, 0.0]), np.zeros(3)
    m = _finger_plane_frames(rng, 20, centre, lateral, np.zeros(20))
    c, lat = fit_finger_plane(centre + 1.0, np.ones(3), m)
    assert np.allclose(c, centre + 1.0) and np.allclose(lat, 1.0)
    # a finger that never moves out of its straight pose: the offsets stay where the static put them
    still = np.repeat(m[:1], 200, axis=0) + rng.normal(0, 0.3, (200, 3, 3))
    c2, lat2 = fit_finger_plane(centre, np.zeros(3), still)
    assert np.all(np.isfinite(c2)) and np.all(np.isfinite(lat2))


def test_zero_standard_errors_pool_each_kind_over_the_fingers():
    """Known answers: a finger column's epoch variance pooled over the four fingers' columns of its kind (sum of
    squared deviations over the sum of n - 1), over its own n; unpooled, its own sd over sqrt(n); the thumb alone."""
    from handcal.calibration.angles.reference import zero_standard_errors

    ep = {"index_mcp_fe": [0.0, 2.0], "middle_mcp_fe": [1.0, 1.0, 1.0, 1.0], "ring_mcp_fe": [5.0],
          "little_mcp_fe": [0.0, 1.0, 2.0], "index_pip_fe": [3.0, 3.0], "thumb_ip_fe": [0.0, 0.0, 3.0]}
    pooled = (2.0 + 0.0 + 2.0) / (1 + 3 + 2)             # squared deviations 2, 0, (ring: none), 2 over 6 dof
    se = zero_standard_errors(ep)
    assert se["index_mcp_fe"] == pytest.approx(np.sqrt(pooled / 2))
    assert se["middle_mcp_fe"] == pytest.approx(np.sqrt(pooled / 4))     # its own epochs agree exactly: not 0
    assert se["ring_mcp_fe"] == pytest.approx(np.sqrt(pooled / 1))       # one epoch: the pooled spread's
    assert se["little_mcp_fe"] == pytest.approx(np.sqrt(pooled / 3))
    assert se["index_pip_fe"] == 0.0                                     # PIPs pool with PIPs only
    assert se["thumb_ip_fe"] == pytest.approx(np.std([0.0, 0.0, 3.0], ddof=1) / np.sqrt(3))
    alone = zero_standard_errors(ep, pool=False)
    assert alone["index_mcp_fe"] == pytest.approx(1.0) and alone["middle_mcp_fe"] == 0.0
    assert np.isnan(alone["ring_mcp_fe"])
