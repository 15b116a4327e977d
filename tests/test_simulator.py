"""The virtual subject, its movements, tracker and glove: the ground truth must be what it claims."""
import numpy as np
import pytest

from handcal.devices.simulator import kinematics as kin
from handcal.devices.simulator.glove_model import GloveModel
from handcal.devices.simulator.movements import DEFAULT_DURATIONS, HELD_DURATIONS, Movement
from handcal.devices.simulator.session import session_plan, simulate_trial
from handcal.devices.simulator.subject import DEFAULT_HEIGHTS, VirtualSubject, default_height
from handcal.devices.simulator.tracker_model import frame_times, sample_markers
from handcal.core.trial_kinds import MOVEMENT_KINDS, TRIAL_KINDS
from handcal.hand_model.angles import ANGLE_COLUMNS
from handcal.hand_model.digits import FINGERS
from handcal.hand_model.marker_labels import SPEC_LABELS


@pytest.fixture(scope="module")
def subject():
    return VirtualSubject(3)


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _signed(a, b, axis):
    """Signed angle from a to b about axis (all (N,3))."""
    return np.arctan2(np.sum(np.cross(a, b) * axis, -1), np.sum(a * b, -1))


def _rodrigues(axis, ang, v):
    axis = _unit(axis)
    return (v * np.cos(ang)[:, None] + np.cross(axis, v) * np.sin(ang)[:, None]
            + axis * np.sum(axis * v, -1, keepdims=True) * (1 - np.cos(ang))[:, None])


def angles_from_centres(centres, static_centres, static_markers):
    """angles.md, written out independently: joint centres (hand frame) -> {column: deg}."""
    cap, m2, m5 = (static_markers[SPEC_LABELS.index(lab)] for lab in ("CAP", "MCP2", "MCP5"))
    n = _unit(np.cross(m2 - cap, m5 - cap))
    n = n if n[2] > 0 else -n
    out = {}
    for f in FINGERS:
        c, c0 = centres[f], static_centres[f][0]
        d = [_unit(c[:, j + 1] - c[:, j]) for j in range(3)]
        d0 = [_unit(c0[j + 1] - c0[j]) for j in range(3)]
        proj = _unit(d[0] - np.sum(d[0] * n, -1, keepdims=True) * n)
        proj0 = _unit(d0[0] - np.dot(d0[0], n) * n)
        out[f"{f}_mcp_abad"] = _signed(np.broadcast_to(proj0, proj.shape), proj, np.broadcast_to(n, proj.shape))
        out[f"{f}_mcp_fe"] = np.arcsin(-d[0] @ n) - np.arcsin(-d0[0] @ n)
        lat = _unit(np.cross(np.broadcast_to(n, d[0].shape), d[0]))
        lat0 = _unit(np.cross(n, d0[0]))
        for name, j in (("pip_fe", 0), ("dip_fe", 1)):
            static = _signed(d0[j][None], d0[j + 1][None], lat0[None])
            out[f"{f}_{name}"] = _signed(d[j], d[j + 1], lat) - static
    t, t0 = centres["thumb"], static_centres["thumb"][0]
    C = t0[0]
    u, u0 = _unit(t[:, 1] - t[:, 0]), _unit(t0[1] - t0[0])
    P = static_centres["ring"][0][0] - 20.0 * n
    e_fe = _unit(C - P)
    e_ab = _unit(np.cross(e_fe, u0))
    g, h = u0 @ e_fe, np.cross(e_ab, u0) @ e_fe
    rho, beta = np.hypot(g, h), np.arctan2(h, g)
    alpha = np.arccos(np.clip((u @ e_fe) / rho, -1, 1))
    cands = np.stack([beta - alpha, beta + alpha], 1)
    cands = (cands + np.pi) % (2 * np.pi) - np.pi
    b = cands[np.arange(len(u)), np.argmin(np.abs(cands), 1)]
    w = _rodrigues(np.broadcast_to(e_ab, u.shape), b, np.broadcast_to(u0, u.shape))
    wp = w - (w @ e_fe)[:, None] * e_fe
    up = u - (u @ e_fe)[:, None] * e_fe
    out["thumb_cmc_fe"] = _signed(wp, up, np.broadcast_to(e_fe, u.shape))
    out["thumb_cmc_abad"] = b

    def between(p, q):
        return np.arccos(np.clip(np.sum(p * q, -1), -1, 1))
    v, v0 = _unit(t[:, 2] - t[:, 1]), _unit(t0[2] - t0[1])
    d, d0 = _unit(t[:, 3] - t[:, 2]), _unit(t0[3] - t0[2])
    out["thumb_mcp_fe"] = between(u, v) - between(u0, v0)
    out["thumb_ip_fe"] = between(v, d) - between(v0, d0)
    out = {k: np.degrees(v) for k, v in out.items()}
    out["index_middle_abad"] = out["index_mcp_abad"] - out["middle_mcp_abad"]
    out["middle_ring_abad"] = out["middle_mcp_abad"] - out["ring_mcp_abad"]
    out["ring_little_abad"] = out["ring_mcp_abad"] - out["little_mcp_abad"]
    return out


@pytest.mark.parametrize("kind", TRIAL_KINDS)
def test_true_angles_recomputed_from_joint_centres(subject, kind):
    move = Movement(kind, {**DEFAULT_DURATIONS, **HELD_DURATIONS}[kind] * 0.5, seed=11, subject=subject)
    t = frame_times(move.duration_s)
    q = move.angles(t)
    centres = kin.joint_centres(subject, q)
    zero = np.zeros((1, kin.N_DOF))
    got = angles_from_centres(centres, kin.joint_centres(subject, zero), kin.markers_hand(subject, zero)[0])
    truth = kin.spec_angles(q)
    for j, col in enumerate(ANGLE_COLUMNS):
        assert np.max(np.abs(got[col] - truth[:, j])) < 1e-6, col
    assert np.ptp(truth, axis=0).max() > 20.0 or kind in ("static", "fist", "grasp_cylinder")     # held still


def test_static_centres_match_fk_and_bones_differ_from_anthropometry():
    s = VirtualSubject(5)
    fk = kin.joint_centres(s, np.zeros((1, kin.N_DOF)))
    sc = s.static_centres()
    for d in ("index", "middle", "ring", "little", "thumb"):
        assert np.allclose(fk[d][0], np.array([sc[d][j] for j in sc[d]]), atol=1e-9)
    dev_f = np.concatenate([s.fingers[f]["lengths"] - s.buchholz["lengths"][f] for f in FINGERS])
    dev_t = s.thumb["lengths"] - s.buchholz["lengths"]["thumb"]
    assert 0.8 < np.mean(np.abs(dev_f)) < 6.0 and np.max(np.abs(dev_f)) <= 7.0 + 1e-9
    assert np.max(np.abs(dev_t)) <= 8.0 + 1e-9 and np.mean(dev_t) < 0
    mcp_off = [np.linalg.norm(s.fingers[f]["mcp"][:2] - s.buchholz["centres"][f][:2]) for f in FINGERS]
    assert 0.3 < np.mean(mcp_off) < 6.0
    for lab in SPEC_LABELS:
        assert abs(s.markers[lab].height - default_height(lab)) <= 2.0 + 1e-9
    nominal = VirtualSubject(5, nominal=True)
    dev_n = np.concatenate([nominal.fingers[f]["lengths"] - nominal.buchholz["lengths"][f] for f in FINGERS])
    assert np.max(np.abs(dev_n)) <= 3.5 + 1e-9
    assert set(DEFAULT_HEIGHTS) <= {lab.rstrip("2345") for lab in SPEC_LABELS}


def test_skin_marker_rolls_over_joint(subject):
    """A marker over the PIP joint stays about its height from the centre but turns with ~half the angle."""
    q = np.zeros((2, kin.N_DOF))
    q[1, kin.dof("index_pip")] = np.radians(90.0)
    c = kin.joint_centres(subject, q)["index"]
    mk = kin.markers_hand(subject, q)[:, SPEC_LABELS.index("PIP2")]
    att = subject.markers["PIP2"]
    r = np.linalg.norm(mk - c[:, 1], axis=1)
    assert np.all(np.abs(r - att.height) < 4.0)
    # direction of the marker from the PIP centre turned by beta * 90 deg (+- slide effects)
    dvec = _unit(mk - c[:, 1])
    turned = np.degrees(np.arccos(np.clip(dvec[0] @ dvec[1], -1, 1)))
    assert 0.3 * 90 < turned < 0.85 * 90          # half the angle plus the slide
    # the DIP marker is not fixed to the middle phalanx: it moves relative to it when the DIP bends
    q2 = np.zeros((2, kin.N_DOF))
    q2[1, kin.dof("index_dip")] = np.radians(40.0)
    c2 = kin.joint_centres(subject, q2)["index"]
    m2 = kin.markers_hand(subject, q2)[:, SPEC_LABELS.index("DIP2")]
    assert np.allclose(c2[0, :3], c2[1, :3])
    assert np.linalg.norm(m2[1] - m2[0]) > 1.0


def test_dorsum_is_nearly_rigid_and_drift_is_small(subject):
    move = Movement("flexion", 12.0, seed=2, subject=subject)
    t = frame_times(12.0)
    q = move.angles(t)
    with_drift = kin.markers_hand(subject, q, t + 100.0)
    without = kin.markers_hand(subject, q)
    dorsum = [SPEC_LABELS.index(lab) for lab in ("CAP", "MCP2", "MCP3", "MCP4", "MCP5")]
    static = kin.markers_hand(subject, np.zeros((1, kin.N_DOF)))[0]
    assert np.max(np.linalg.norm(with_drift[:, dorsum] - static[dorsum], axis=-1)) < 1.0
    drift = np.linalg.norm(with_drift - without, axis=-1)
    assert 0.2 < np.sqrt(np.mean(drift ** 2)) < 1.5
    assert np.max(np.abs(np.diff(subject.drift(t), axis=0))) < 0.02    # smooth: < 0.02 mm per frame


@pytest.mark.parametrize("fraction", [0.02, 0.05])
def test_markers_nan_exactly_in_occlusion_mask(fraction):
    rng = np.random.default_rng(1)
    pts = rng.normal(0, 100, (1200, len(SPEC_LABELS), 3))
    measured, mask = sample_markers(pts, rng, occlusion=fraction, labels=SPEC_LABELS)
    assert measured.shape == pts.shape
    assert np.array_equal(np.isnan(measured).any(-1), mask)
    assert np.array_equal(np.isnan(measured).all(-1), mask)
    assert abs(mask.mean() - fraction) < 0.4 * fraction
    assert mask.any(0).sum() > len(SPEC_LABELS) // 2
    ok = ~mask
    assert 0.07 < np.std(measured[ok] - pts[ok]) < 0.13


def test_movements_uneven_with_pauses_and_hand_moves(subject):
    for kind in ("mcp_fe", "pip_dip_fe", "flexion", "abad"):
        move = Movement(kind, 20.0, seed=4, subject=subject)
        t = np.arange(0, 20.0, 0.01)
        q = np.degrees(move.angles(t))
        main = {"mcp_fe": kin.dof("index_mcp"), "pip_dip_fe": kin.dof("index_pip"),
                "flexion": kin.dof("middle_pip"), "abad": kin.dof("index_abad")}[kind]
        smooth = np.convolve(q[:, main], np.ones(15) / 15, mode="same")     # tremor out
        speed = np.abs(np.gradient(smooth, t))
        inner = (t > 1.5) & (t < 18.5)
        still = speed[inner] < 3.0                # deg/s
        edges = np.flatnonzero(np.diff(np.r_[0, still.astype(int), 0]))
        runs = edges[1::2] - edges[0::2]
        assert runs.size and runs.max() * 0.01 >= 0.3, kind          # at least one pause >= 0.3 s
        moving = speed[inner][~still]
        assert np.percentile(moving, 90) > 2.5 * np.percentile(moving, 25), kind  # uneven speed
        R, p = move.pose(t)
        assert 20.0 < np.ptp(p, axis=0).max() < 150.0
        rel = np.einsum("ji,njk->nik", R[0], R)
        ang = np.degrees(np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1)))
        assert 10.0 < ang.max() < 45.0


def test_movement_ranges_and_coupling(subject):
    q = {k: np.degrees(Movement(k, DEFAULT_DURATIONS[k], seed=6, subject=subject).angles(np.arange(0, DEFAULT_DURATIONS[k], 0.02)))
         for k in MOVEMENT_KINDS}
    i = kin.dof
    assert 70 < q["mcp_fe"][:, i("index_mcp")].max() < 90 and q["mcp_fe"][:, i("index_pip")].max() < 4
    assert 85 < q["pip_dip_fe"][:, i("ring_pip")].max() < 110
    held = q["pip_dip_fe"][:, i("ring_mcp")][q["pip_dip_fe"][:, i("ring_pip")] > 20]
    assert 20 < held.min() and held.max() < 40
    pip, dip = q["pip_dip_fe"][:, i("index_pip")], q["pip_dip_fe"][:, i("index_dip")]
    c = subject.held_coupling["index"]["ratio"]
    assert 0.2 <= c <= 1.0 and c != subject.coupling["index"]     # MCP held: not the free-flexion coupling
    resid = dip - c * pip
    assert np.corrcoef(pip, dip)[0, 1] > 0.95 and np.std(resid) > 0.3
    fpip, fdip = q["flexion"][:, i("index_pip")], q["flexion"][:, i("index_dip")]
    big = fpip > 40
    assert abs(np.median(fdip[big] / fpip[big]) - subject.coupling["index"]) < 0.3
    thumb = q["thumb_mcp_ip_fe"]
    assert thumb[:, i("thumb_mcp")].max() > 40 and thumb[:, i("thumb_ip")].max() > 55
    assert np.abs(thumb[:, [i("thumb_cmc_fe"), i("thumb_cmc_abad")]]).max() < 2
    circ = q["thumb_circumduction"]
    assert np.ptp(circ[:, i("thumb_cmc_fe")]) > 30 and np.ptp(circ[:, i("thumb_cmc_abad")]) > 30
    assert np.abs(circ[:, i("thumb_ip")]).max() < 7
    ab = q["abad"]
    assert 12 < ab[:, i("index_abad")].max() < 18 and -18 < ab[:, i("little_abad")].min() < -12
    assert 38 < ab[:, i("thumb_cmc_abad")].max() < 50
    st = q["static"]
    assert np.abs(st).max() < 1.0


def test_glove_counts_integers_in_range_monotone_and_low_sensitivity_when_straight(subject):
    glove = GloveModel(2, 0)
    tr = simulate_trial(subject, glove, "flexion", 16.0, seed=9, rng=np.random.default_rng(0))
    raw = tr.glove.raw
    assert np.all(raw == np.round(raw)) and raw.min() >= 0 and raw.max() <= 4095
    steps = glove.step
    assert np.all((raw % steps) == 0) or np.all(raw[raw < 4095] % np.broadcast_to(steps, raw.shape)[raw < 4095] == 0)
    t = tr.glove.time_s
    dt = np.diff(t)
    assert 70 < 1.0 / np.median(dt) < 80 and dt.std() > 0.0005 and dt.min() > 0
    q = kin.spec_angles(tr.movement.angles(t - glove.lag_s))
    for sensor, col in (("index_near", "index_mcp_fe"), ("middle_far", "middle_pip_fe"), ("thumb_far", "thumb_ip_fe")):
        x, y = q[:, ANGLE_COLUMNS.index(col)], tr.glove.column(sensor)
        rank = np.corrcoef(np.argsort(np.argsort(x)), np.argsort(np.argsort(y)))[0, 1]
        assert rank > 0.95, sensor
        lo, hi = x < 10, x > 50
        slope_lo = np.polyfit(x[lo], y[lo], 1)[0]
        slope_hi = np.polyfit(x[hi], y[hi], 1)[0]
        assert slope_lo < 0.7 * slope_hi, sensor
    # the thumb-index spread straightens as the thumb adducts
    b = q[:, ANGLE_COLUMNS.index("thumb_cmc_abad")]
    assert np.corrcoef(b, tr.glove.column("thumb_index"))[0, 1] < -0.9


def test_glove_hysteresis_and_resolution():
    glove = GloveModel(0, 0)
    x = np.r_[np.linspace(0, 60, 300), np.linspace(60, 0, 300)][:, None] * np.ones((1, 14))
    y, _ = glove.hysteresis(x)
    up, down = y[:300], y[300:][::-1]
    gap = (down - up)[50:250].mean(0)
    assert np.allclose(gap, 2 * glove.hysteresis_deg, atol=0.05)
    assert np.all((5 <= glove.step) & (glove.step <= 8))
    levels = 4096 / glove.step
    assert np.all(np.log2(levels) < 10)


def test_glove_lag_applied(subject):
    glove = GloveModel(4, 0)
    tr = simulate_trial(subject, glove, "mcp_fe", 20.0, seed=3, rng=np.random.default_rng(2))
    t = tr.glove.time_s
    y = tr.glove.column("middle_near")
    # best shift s: the counts at t follow the angles at t - s
    shifts = np.arange(0.0, 0.1, 0.002)
    errs = []
    for s in shifts:
        x = kin.spec_angles(tr.movement.angles(t - s))
        b = glove.counts_of_bend(glove.hysteresis(glove.bend(x))[0])[:, 6]
        errs.append(np.mean((b - y) ** 2))
    best = shifts[int(np.argmin(errs))]
    assert abs(best - glove.lag_s) <= 0.004, (best, glove.lag_s)
    assert 0.02 <= glove.lag_s <= 0.06


def test_donning_changes_offsets_not_glove():
    a, b, a2 = GloveModel(1, 0), GloveModel(1, 1), GloveModel(1, 0)
    assert np.array_equal(a.offset, a2.offset) and np.array_equal(a.prebend, a2.prebend)
    assert np.abs(a.offset - b.offset).mean() > 30
    assert np.abs(a.raw_at_zero() - b.raw_at_zero()).mean() > 30
    assert a.lag_s == b.lag_s and np.array_equal(a.theta0, b.theta0)


def test_same_seed_same_trial_different_seed_different(subject):
    g = GloveModel(0, 0)
    r1 = simulate_trial(subject, g, "abad", 5.0, seed=1, rng=np.random.default_rng(7))
    r2 = simulate_trial(subject, g, "abad", 5.0, seed=1, rng=np.random.default_rng(7))
    r3 = simulate_trial(subject, g, "abad", 5.0, seed=2, rng=np.random.default_rng(7))
    assert np.array_equal(r1.markers.points, r2.markers.points, equal_nan=True)
    assert np.array_equal(r1.glove.raw, r2.glove.raw) and np.array_equal(r1.glove.time_s, r2.glove.time_s)
    assert not np.allclose(r1.true_angles_deg, r3.true_angles_deg)


def test_left_hand_is_mirrored_right_hand():
    right, left = VirtualSubject(8), VirtualSubject(8, side="left")
    g = GloveModel(0, 0)
    r = simulate_trial(right, g, "flexion", 4.0, seed=1, rng=np.random.default_rng(3), occlusion=0.0)
    lft = simulate_trial(left, g, "flexion", 4.0, seed=1, rng=np.random.default_rng(3), occlusion=0.0)
    assert np.allclose(lft.markers.mirrored().points, r.markers.points, atol=1.0)
    assert not np.allclose(lft.markers.points, r.markers.points, atol=10.0)
    assert np.array_equal(lft.true_angles_deg, r.true_angles_deg)


def test_session_plan_is_about_three_minutes():
    plan = session_plan()
    kinds = {p[1] for p in plan}
    assert kinds == set(MOVEMENT_KINDS) and plan[0][1] == "static"        # the held poses only when asked
    assert sum(p[2] for p in plan) == 4
    assert 150 < sum(p[3] for p in plan) < 210


def test_coupling_drawn_over_the_range_people_span():
    """Free-flexion DIP/PIP ratios over at least 0.3-1.0 between subjects, some non-linear, pip_dip_fe
    coupled differently; 'paper' is the paper's +/-15 %; a number overrides every finger."""
    subs = [VirtualSubject(s, nominal=True) for s in range(40)]
    means = [np.mean(list(v.coupling.values())) for v in subs]
    assert min(means) < 0.4 and max(means) > 0.9
    assert any(c["shape"] != 0 for v in subs for c in v.free_coupling.values())
    assert any(c["shape"] == 0 for v in subs for c in v.free_coupling.values())
    assert all(v.held_coupling[f]["ratio"] != v.free_coupling[f]["ratio"] for v in subs[:5] for f in v.coupling)
    paper = VirtualSubject(0, nominal=True, coupling="paper")
    for f, c0 in {"index": 0.32, "middle": 0.36, "ring": 0.16, "little": 0.25}.items():
        assert 0.85 * c0 <= paper.coupling[f] <= 1.15 * c0
        assert paper.held_coupling[f] == paper.free_coupling[f]
    fixed = VirtualSubject(0, nominal=True, coupling=0.8)
    assert all(v == 0.8 for v in fixed.coupling.values())
    # the coupling has its own random stream: every other quantity of a seed is unchanged
    assert np.allclose(fixed.fingers["index"]["lengths"], paper.fingers["index"]["lengths"])
    assert fixed.markers["DIP2"] == paper.markers["DIP2"]
    with pytest.raises(ValueError):
        VirtualSubject(0, coupling=-1.0)
