"""Known answers for the reference thumb's zero (issue 24 point 4, docs/error-budget.md "The thumb, traced").

The simulator's own subject and movements without noise or skin drift; only the static take's nail marker
TIP1 sits 1.5 mm dorsal of where it belongs (what a millimetre or two of slow skin drift does to one take).
The static alone then sets the thumb IP zero about 3.1 deg off and every take inherits it; averaged over
the static and the extended takes in which the thumb rests (mcp_fe, abad), a third of it is left."""
import numpy as np
import pytest

from handcal.hand_model.angles import ANGLE_COLUMNS

SHIFT_MM = 1.5
DURATIONS = {"static": 6.0, "mcp_fe": 12.0, "abad": 12.0, "pip_dip_fe": 12.0, "thumb_mcp_ip_fe": 12.0,
             "thumb_circumduction": 14.0}
# measured on this data: IP at rest 3.10 deg off with the static alone, 1.04 with the resting epochs (the
# shift's effect over three epochs); in thumb_mcp_ip_fe IP RMS 2.61 / 0.69 (0.85 without the shift)
REST_IP_TOL_DEG = 1.5
MOVING_IP_TOL_DEG = 1.2


@pytest.fixture(scope="module")
def takes():
    from handcal.calibration.personalised.personalise import personalise
    from handcal.devices.markers import MarkerData
    from handcal.devices.simulator import kinematics as kin
    from handcal.devices.simulator.movements import Movement
    from handcal.devices.simulator.subject import VirtualSubject
    from handcal.devices.simulator.tracker_model import frame_times
    from handcal.hand_model.marker_labels import SPEC_LABELS

    sub = VirtualSubject(3, 190.0, 85.0, nominal=True)
    data, truth = {}, {}
    for i, (kind, dur) in enumerate(DURATIONS.items()):
        q = Movement(kind, dur, 100 + i, sub).angles(frame_times(dur))
        m = kin.markers_hand(sub, q, None)                  # no drift, no noise
        if kind == "static":
            m[:, SPEC_LABELS.index("TIP1")] += SHIFT_MM * sub.thumb["M0"][:, 2]     # dorsal of the straight thumb
        data[kind] = MarkerData(SPEC_LABELS, m, 60.0)
        truth[kind] = kin.spec_angles(q)
    return data, truth, personalise(data, hand_length_mm=190.0, palm_width_mm=85.0)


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

    monkeypatch.setattr(reference, "_thumb_rest_zero", lambda ref, extended_raw: {})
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
