"""Known answers for the reference thumb's zero (issue 24 point 4, docs/error-budget.md "The thumb, traced").

The simulator's own subject and movements without noise or skin drift; only the static take's nail marker
TIP1 sits 1.5 mm dorsal of where it belongs (what a millimetre or two of slow skin drift does to one take).
The static alone then sets the thumb IP zero about 3.1 deg off and every take inherits it; averaged over
the static and the extended takes in which the thumb rests (mcp_fe, abad), a third of it is left."""
import numpy as np
import pytest

from handcal.hand_model.angles import ANGLE_COLUMNS
from helpers_clean_takes import clean_takes

SHIFT_MM = 1.5
DURATIONS = {"static": 6.0, "mcp_fe": 12.0, "abad": 12.0, "pip_dip_fe": 12.0, "thumb_mcp_ip_fe": 12.0,
             "thumb_circumduction": 14.0}
# measured on this data: IP at rest 3.10 deg off with the static alone, 1.04 with the resting epochs (the
# shift's effect over three epochs); in thumb_mcp_ip_fe IP RMS 2.61 / 0.69 (0.85 without the shift)
REST_IP_TOL_DEG = 1.5
MOVING_IP_TOL_DEG = 1.2


@pytest.fixture(scope="module")
def takes():
    return clean_takes(DURATIONS, "TIP1", lambda sub: SHIFT_MM * sub.thumb["M0"][:, 2])   # dorsal of the straight thumb


def _ip_error(data, truth, pers, zero, kind):
    from handcal.calibration.angles.reference import reference_trial

    e = reference_trial(data[kind], pers, zero).column("thumb_ip_fe") - truth[kind][:, ANGLE_COLUMNS.index("thumb_ip_fe")]
    return float(np.nanmean(e)), float(np.sqrt(np.nanmean(e ** 2)))


def test_thumb_zero_averages_resting_epochs(takes, monkeypatch):
    """A static take whose thumb markers sit off: read within tolerance with the resting epochs, outside
    with the static alone (the method before)."""
    import handcal.calibration.angles.reference as reference

    data, truth, pers = takes
    ext = [data["mcp_fe"], data["abad"]]
    zero = reference.static_reference(data["static"], pers, ext)
    rest_mean, _ = _ip_error(data, truth, pers, zero, "pip_dip_fe")        # the thumb rests in it, not a zero epoch
    _, moving_rms = _ip_error(data, truth, pers, zero, "thumb_mcp_ip_fe")
    assert abs(rest_mean) < REST_IP_TOL_DEG and moving_rms < MOVING_IP_TOL_DEG

    monkeypatch.setattr(reference, "_thumb_rest_zero", lambda ref, extended_raw, rates_hz=None: {})
    alone = reference.static_reference(data["static"], pers, ext)
    before_mean, _ = _ip_error(data, truth, pers, alone, "pip_dip_fe")
    _, before_rms = _ip_error(data, truth, pers, alone, "thumb_mcp_ip_fe")
    assert abs(before_mean) > REST_IP_TOL_DEG + 1.0 and before_rms > MOVING_IP_TOL_DEG + 1.0


def test_thumb_zero_ignores_takes_where_the_thumb_moves_or_is_held_bent(takes):
    """A take in which the thumb flexes, or is held still but bent, is no sample of the MCP/IP zero (its
    metacarpal rests: it is one of the metacarpal direction's); one in which the metacarpal circles is none of
    the direction's; a take too short to count changes nothing."""
    from handcal.calibration.angles.reference import static_reference
    from handcal.devices.markers import MarkerData

    data, _, pers = takes
    alone = static_reference(data["static"], pers)
    moving = static_reference(data["static"], pers, [data["thumb_mcp_ip_fe"]])
    m = data["thumb_mcp_ip_fe"]
    tip = m.index("TIP1")
    bent_frame = int(np.argmax(np.linalg.norm(m.points[:, tip] - data["static"].points[0, tip], axis=1)))
    held = MarkerData(m.labels, np.repeat(m.points[bent_frame:bent_frame + 1], 300, axis=0), m.rate_hz)
    bent = static_reference(data["static"], pers, [held])
    few = MarkerData(data["mcp_fe"].labels, data["mcp_fe"].points[:10], 60.0)
    short = static_reference(data["static"], pers, [few])
    circling = static_reference(data["static"], pers, [data["thumb_circumduction"]])
    for z in (moving, bent, short):
        for col in ("thumb_mcp_fe", "thumb_ip_fe"):
            assert z[col] == alone[col]
    for z in (circling, short):
        assert np.array_equal(z["_thumb_u0"], alone["_thumb_u0"])
    assert not np.array_equal(moving["_thumb_u0"], alone["_thumb_u0"])


DRIFT_MM = 3.5        # peak of the extended takes' slow nail-marker drift: one period over the 12 s take (0.08 Hz)
JITTER_MM = 0.2       # the tracker's noise on the thumb's markers in those takes, SD per coordinate
# measured on this data: IP spread 14.4 and 14.9 deg (10th-90th percentile) in the two takes; IP at rest 1.03
# deg off with them (as with drift-free takes, 1.04), 3.09 with the static alone (the spread test before)


def test_thumb_zero_counts_resting_takes_whose_markers_drift(takes):
    """Extended takes in which the thumb rests while its nail marker drifts slowly (3.5 mm, 0.08 Hz) under
    the tracker's jitter: the IP reading spreads by more than 12 deg over each take (the spread test before
    2026-12-24 refused them and left the static's 3 deg offset), yet changes little within half a second;
    they count, and the zero is read as with drift-free takes."""
    from handcal.calibration.angles.reference import (
        DIGIT_LABELS, _masked, digit_tracks, hand_points, max_gap_frames_of, raw_angles, static_reference)
    from handcal.devices.markers import MarkerData
    from handcal.devices.simulator.subject import VirtualSubject
    from handcal.hand_model.marker_labels import SPEC_LABELS, THUMB_LABELS

    data, truth, pers = takes
    dorsal = VirtualSubject(3, 190.0, 85.0, nominal=True).thumb["M0"][:, 2]    # as the fixture's static shift
    rng = np.random.default_rng(7)
    c = pers.centres
    drifting = []
    for kind in ("mcp_fe", "abad"):
        m = data[kind]
        pts = m.points.copy()
        n = pts.shape[0]
        pts[:, SPEC_LABELS.index("TIP1")] += DRIFT_MM * np.sin(2 * np.pi * np.arange(n) / n)[:, None] * dorsal
        for lab in THUMB_LABELS:
            pts[:, SPEC_LABELS.index(lab)] += rng.normal(0.0, JITTER_MM, (n, 3))
        m = MarkerData(m.labels, pts, m.rate_hz)
        p = hand_points(m, pers.frame, DIGIT_LABELS)
        ip = _masked(raw_angles(digit_tracks(c, p, m.n_frames, max_gap_frames_of(m)), c.mcp["ring"]),
                     m, None)["thumb_ip_fe"]
        assert np.rad2deg(np.nanpercentile(ip, 90) - np.nanpercentile(ip, 10)) > 12.0   # beyond the old bound
        drifting.append(m)
    zero = static_reference(data["static"], pers, drifting)
    rest_mean, _ = _ip_error(data, truth, pers, zero, "pip_dip_fe")
    assert abs(rest_mean) < REST_IP_TOL_DEG


def test_thumb_zero_ignores_a_moving_thumb_under_jitter(takes):
    """The thumb's own flexion take under the same jitter: its frame-to-frame noise does not raise the
    resting test's bound to the flexion's speed; no sample of the MCP/IP zero."""
    from handcal.calibration.angles.reference import static_reference
    from handcal.devices.markers import MarkerData
    from handcal.hand_model.marker_labels import SPEC_LABELS, THUMB_LABELS

    data, _, pers = takes
    m = data["thumb_mcp_ip_fe"]
    pts = m.points.copy()
    rng = np.random.default_rng(8)
    for lab in THUMB_LABELS:
        pts[:, SPEC_LABELS.index(lab)] += rng.normal(0.0, JITTER_MM, (pts.shape[0], 3))
    alone = static_reference(data["static"], pers)
    moving = static_reference(data["static"], pers, [MarkerData(m.labels, pts, m.rate_hz)])
    for col in ("thumb_mcp_fe", "thumb_ip_fe"):
        assert moving[col] == alone[col]


@pytest.mark.parametrize("rate", [60.0, 240.0])
def test_thumb_rest_is_judged_over_half_a_second_at_any_frame_rate(rate):
    """A thumb flexing slowly (IP +-10 deg at 0.3 Hz, up to 19 deg/s) is no resting epoch at 60 or 240 Hz: over
    half a second it moves 9 deg (over 30 frames at 240 Hz, an eighth of a second, only 2.3); a thumb whose
    reading drifts 3 deg at 0.05 Hz rests at both rates."""
    from handcal.calibration.angles.reference import _thumb_rest_zero

    t = np.arange(0.0, 12.0, 1.0 / rate)
    ref = {"thumb_mcp_fe": 0.0, "thumb_ip_fe": 0.0, "_thumb_u0": np.full(3, np.nan)}
    def take(ip_deg):
        return {"thumb_mcp_fe": np.zeros(t.size), "thumb_ip_fe": np.deg2rad(ip_deg), "_thumb_u": np.full((t.size, 3), np.nan)}
    moving = take(10.0 * np.sin(2 * np.pi * 0.3 * t))
    resting = take(2.0 + 3.0 * np.sin(2 * np.pi * 0.05 * t))
    assert _thumb_rest_zero(ref, [moving], [rate]) == {}
    z = _thumb_rest_zero(ref, [resting], [rate])
    assert np.rad2deg(z["thumb_ip_fe"]) == pytest.approx(np.rad2deg(np.median(resting["thumb_ip_fe"])) / 2, abs=0.01)


def test_the_metacarpal_rests_when_its_direction_turns_slowly():
    """The metacarpal's rest direction (u0) by the same speed test: a direction drifting 3 deg at 0.05 Hz (its
    90th-percentile stray from the median over 2 deg: the spread test before refused it) is a resting epoch; one
    swinging +-20 deg at 0.3 Hz, as in the abad take, is not."""
    from handcal.calibration.angles.reference import _thumb_rest_zero

    rate = 60.0
    t = np.arange(0.0, 12.0, 1.0 / rate)
    u0 = np.array([1.0, 0.0, 0.0])
    ref = {"thumb_mcp_fe": np.nan, "thumb_ip_fe": np.nan, "_thumb_u0": u0}

    def take(angle_deg):
        a = np.deg2rad(angle_deg)
        return {"thumb_mcp_fe": np.full(t.size, np.nan), "thumb_ip_fe": np.full(t.size, np.nan),
                "_thumb_u": np.stack([np.cos(a), np.sin(a), np.zeros(t.size)], axis=1)}
    drifting = take(2.0 + 3.0 * np.sin(2 * np.pi * 0.05 * t))
    swinging = take(20.0 * np.sin(2 * np.pi * 0.3 * t))
    assert "_thumb_u0" not in _thumb_rest_zero(ref, [swinging], [rate])
    u = _thumb_rest_zero(ref, [drifting], [rate])["_thumb_u0"]
    med = np.median(np.deg2rad(2.0 + 3.0 * np.sin(2 * np.pi * 0.05 * t)))
    assert np.rad2deg(np.arctan2(u[1], u[0])) == pytest.approx(np.rad2deg(med) / 2, abs=0.05)
