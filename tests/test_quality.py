"""Trial quality checks: range of motion, gaps, protocol, plain-words Redo advice."""
import numpy as np

from handcal.calibration.angles.angle_table import AngleTable
from handcal.calibration.checks.trial_quality import check_trial
from handcal.devices.markers import MarkerData
from handcal.hand_model.angles import ANGLE_COLUMNS
from handcal.hand_model.digits import FINGERS
from handcal.hand_model.marker_labels import SPEC_LABELS


def markers(n=300, missing=None):
    pts = np.random.default_rng(0).normal(0, 1, (n, len(SPEC_LABELS), 3)) + 100.0
    if missing:
        for lab, frac in missing.items():
            pts[: int(frac * n), SPEC_LABELS.index(lab)] = np.nan
    return MarkerData(SPEC_LABELS, pts, 60.0)


def table(n=300, **ranges):
    t = np.arange(n) / 60.0
    v = np.zeros((n, len(ANGLE_COLUMNS)))
    s = 0.5 * (1 - np.cos(2 * np.pi * 3 * t / t[-1]))
    for c, amp in ranges.items():
        v[:, ANGLE_COLUMNS.index(c)] = amp * s
    return AngleTable(t, ANGLE_COLUMNS, v)


def test_good_mcp_trial_passes():
    r = check_trial("mcp_fe", markers(), table(**{f"{f}_mcp_fe": 70.0 for f in FINGERS}))
    assert r.ok and r.messages[0] == "Knuckle bending (MCP): good."
    assert r.figures["range_deg"]["index_mcp_fe"] > 60


def test_too_little_motion_and_broken_protocol_say_why():
    amps = {f"{f}_mcp_fe": 70.0 for f in FINGERS}
    amps["index_mcp_fe"] = 20.0
    amps["middle_pip_fe"] = 40.0
    r = check_trial("mcp_fe", markers(), table(**amps))
    assert not r.ok
    text = " ".join(r.messages)
    assert "Redo: bend the knuckles" in text and "Index knuckle (MCP) flexion moved 20°" in text
    assert "must stay straight" in text and "Middle finger middle joint (PIP) flexion moved" in text
    assert "Index middle joint (PIP)" not in text


def test_marker_gaps_and_absent_markers():
    r = check_trial("thumb_circumduction", markers(missing={"TIP1": 0.5, "IP1": 1.0}),
                    table(thumb_cmc_fe=40.0, thumb_cmc_abad=30.0))
    assert not r.ok
    text = " ".join(r.messages)
    assert "IP1 were never seen" in text and "TIP1 (50% missing)" in text
    assert r.figures["missing_pct"]["TIP1"] == 50.0


def test_thumb_protocol_and_no_angles():
    r = check_trial("thumb_mcp_ip_fe", markers(), table(thumb_mcp_fe=50, thumb_ip_fe=60, thumb_cmc_fe=25))
    assert not r.ok and any("base of the thumb (CMC) must stay still" in m for m in r.messages)
    r = check_trial("pip_dip_fe", markers(), None)
    assert r.ok and any("only the marker gaps" in m for m in r.messages)
