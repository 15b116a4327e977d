"""Known answers for the reference fingers' MCP f-e zero (issue 24, docs/error-budget.md "MCP f-e traced").

The simulator's own subject and movements without noise or skin drift; only the static take's middle PIP marker
PIP3 sits 1 mm dorsal of where it belongs (what a millimetre of slow skin drift does to one take). The static
alone then sets the middle MCP f-e zero about 1 deg off and every take inherits it; averaged over the static
and the three takes that leave the fingers alone (a closing static, the thumb's two takes), a quarter is left.
The same takes join the PIP/DIP zero, which the extended takes' slight PIP flexion biased
(`test_pip_zero_is_not_the_extended_takes_flexion`)."""
import numpy as np
import pytest

from handcal.hand_model.angles import ANGLE_COLUMNS
from helpers_clean_takes import clean_takes

SHIFT_MM = 1.0
DURATIONS = {"static": 6.0, "mcp_fe": 12.0, "abad": 12.0, "pip_dip_fe": 12.0, "thumb_mcp_ip_fe": 12.0,
             "thumb_circumduction": 14.0, "flexion": 12.0, "static_end": 6.0}
# measured on this data: the middle MCP f-e in flexion 1.04 deg off on average with the static alone, 0.21 with
# the resting takes; the other fingers 0.13-0.22 either way
OFF_TOL_DEG = 0.4


@pytest.fixture(scope="module")
def takes():
    # PIP3 dorsal (the static finger lies along x)
    return clean_takes(DURATIONS, "PIP3", lambda sub: np.array([0.0, 0.0, SHIFT_MM]))


def _mean_error(data, truth, pers, zero, name, col="middle_mcp_fe"):
    from handcal.calibration.angles.reference import reference_trial

    e = reference_trial(data[name], pers, zero).column(col) - truth[name][:, ANGLE_COLUMNS.index(col)]
    return float(np.nanmean(e))


def test_mcp_zero_averages_the_takes_that_leave_the_fingers_alone(takes):
    """A static take whose PIP3 marker sits off: the middle MCP f-e read within tolerance with the resting
    takes, outside it with the static alone (the method before); the other fingers barely move."""
    from handcal.calibration.angles.reference import static_reference

    data, truth, pers = takes
    ext = [data["mcp_fe"], data["abad"]]
    rest = [data["static_end"], data["thumb_mcp_ip_fe"], data["thumb_circumduction"]]
    alone = static_reference(data["static"], pers, ext)
    zero = static_reference(data["static"], pers, ext, rest=rest)
    before = _mean_error(data, truth, pers, alone, "flexion")
    after = _mean_error(data, truth, pers, zero, "flexion")
    assert abs(before) > 2 * OFF_TOL_DEG, before
    assert abs(after) < OFF_TOL_DEG and abs(after) < abs(before) / 2, (before, after)
    for f in ("index", "ring", "little"):
        assert abs(np.rad2deg(zero[f"{f}_mcp_fe"] - alone[f"{f}_mcp_fe"])) < 0.3


def test_mcp_zero_ignores_takes_where_the_finger_moves_or_is_held_bent(takes):
    """A take in which the MCP flexes, or is held still but bent, is no sample of the zero; neither is one too
    short to count."""
    from handcal.calibration.angles.reference import static_reference
    from handcal.devices.markers import MarkerData
    from handcal.hand_model.digits import FINGERS

    data, _, pers = takes
    alone = static_reference(data["static"], pers)
    m = data["mcp_fe"]
    tip = m.index("TIP3")
    bent_frame = int(np.argmax(np.linalg.norm(m.points[:, tip] - data["static"].points[0, tip], axis=1)))
    held = MarkerData(m.labels, np.repeat(m.points[bent_frame:bent_frame + 1], 300, axis=0), m.rate_hz)
    few = MarkerData(m.labels, data["static_end"].points[:10], 60.0)
    for rest in ([data["mcp_fe"]], [data["flexion"]], [held], [few]):
        z = static_reference(data["static"], pers, rest=rest)
        for f in FINGERS:
            assert z[f"{f}_mcp_fe"] == alone[f"{f}_mcp_fe"]


def test_pip_zero_is_not_the_extended_takes_flexion(takes):
    """The extended takes hold PIP a few degrees flexed (the simulator's mcp_fe 0-3 deg, abad 0-2 deg); without
    noise or drift the static's own median is the exact PIP zero. With the static and the two extended takes
    alone (the old zero) a finger's zero is off by a third of their true flexion; with the three resting takes
    joining them by a sixth (known answer from the truth), the resting takes (PIP at the static's) diluting it."""
    from handcal.calibration.angles.reference import static_reference

    data, truth, pers = takes
    ext = [data["mcp_fe"], data["abad"]]
    rest = [data["static_end"], data["thumb_mcp_ip_fe"], data["thumb_circumduction"]]
    alone = static_reference(data["static"], pers)
    old = static_reference(data["static"], pers, ext)
    zero = static_reference(data["static"], pers, ext, rest=rest)
    for f in ("index", "ring", "little"):                  # the middle's static PIP3 marker is shifted (above)
        col = f"{f}_pip_fe"
        flex = sum(float(np.median(truth[k][:, ANGLE_COLUMNS.index(col)])) for k in ("mcp_fe", "abad"))
        assert flex > 1.0, (f, flex)                      # the data can tell a third from a sixth
        got_old = np.rad2deg(old[col] - alone[col])
        got = np.rad2deg(zero[col] - alone[col])
        assert got_old == pytest.approx(flex / 3.0, abs=0.15), (f, got_old, flex)
        assert got == pytest.approx(flex / 6.0, abs=0.1), (f, got, flex)
