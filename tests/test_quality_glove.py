"""The quality gate judges the take's duration and its glove, in plain words."""
import re

import numpy as np
import pytest

from handcal.calibration.checks.trial_quality import check_trial
from handcal.devices.glove import GloveData

INTERNAL = re.compile(r"\b\w+_(fe|abad)\b|\b(mcp_fe|pip_dip_fe|thumb_\w+|index_\w+|middle_\w+|ring_\w+|little_\w+)\b"
                      r"|\b(index|middle|ring|little|thumb) (mcp|pip|dip|cmc|ip) (fe|abad)\b|\bdeg\b")


def test_the_internal_name_pattern_catches_the_old_messages():
    assert INTERNAL.search("index pip fe moved 20 deg") and INTERNAL.search("(mcp_fe: good.)")


@pytest.fixture(scope="module")
def takes():
    from handcal.devices.simulator.glove_model import GloveModel
    from handcal.devices.simulator.session import simulate_trial
    from handcal.devices.simulator.subject import VirtualSubject
    from handcal.calibration.angles.marker_angles import marker_chain_angles

    subj, glove = VirtualSubject(3, nominal=True), GloveModel(3, 3)
    rng = np.random.default_rng(1)
    st = simulate_trial(subj, glove, "static", 5.0, 30, rng, occlusion=0.0)
    out = {"static": st}
    for kind in ("mcp_fe", "flexion"):
        tr = simulate_trial(subj, glove, kind, 15.0, 31, rng, occlusion=0.0)
        out[kind] = (tr, marker_chain_angles(st.markers, tr.markers))
    return out


def _cut(tr, seconds):
    m, g = tr.markers, tr.glove
    n = int(seconds * m.rate_hz)
    keep = g.time_s < seconds
    from handcal.devices.markers import MarkerData
    return (MarkerData(m.labels, m.points[:n], m.rate_hz),
            GloveData(g.time_s[keep], g.sensors, g.raw[keep]))


def test_good_take_with_its_glove_passes(takes):
    tr, ang = takes["mcp_fe"]
    r = check_trial("mcp_fe", tr.markers, ang, glove=tr.glove, expected_duration_s=15.0)
    assert r.ok, r.messages
    assert r.messages[0] == "Knuckle bending (MCP): good."
    assert r.figures["glove_range_counts"]["index_near"] > 200


def test_take_stopped_after_one_second_is_too_short_not_a_range_problem(takes):
    tr, _ = takes["mcp_fe"]
    from handcal.calibration.angles.marker_angles import marker_chain_angles

    m, g = _cut(tr, 1.0)
    r = check_trial("mcp_fe", m, marker_chain_angles(takes["static"].markers, m), glove=g,
                    expected_duration_s=15.0)
    assert not r.ok
    assert r.messages[0].startswith("Redo: too short: 1.0 s of the 15 s this movement needs")
    text = " ".join(r.messages)
    assert "further" not in text and "glove did not follow" not in text
    # the suggested duration is what counts: a full take at a shorter (test) protocol passes
    assert check_trial("mcp_fe", tr.markers, takes["mcp_fe"][1], glove=tr.glove, expected_duration_s=20.0).ok
    assert not check_trial("mcp_fe", tr.markers, takes["mcp_fe"][1], expected_duration_s=40.0).ok


def test_flat_and_saturated_sensors_fail_the_take(takes):
    tr, ang = takes["flexion"]
    raw = tr.glove.raw.copy()
    j_flat = tr.glove.sensors.index("middle_far")
    j_sat = tr.glove.sensors.index("ring_near")
    raw[:, j_flat] = 812.0 + np.random.default_rng(0).choice([0.0, 6.0], raw.shape[0])
    raw[raw.shape[0] // 3:, j_sat] = 4095.0
    g = GloveData(tr.glove.time_s, tr.glove.sensors, raw)
    r = check_trial("flexion", tr.markers, ang, glove=g, expected_duration_s=15.0)
    assert not r.ok
    text = " ".join(r.messages)
    assert "Middle finger middle-joint sensor (changed 6 counts while the Middle finger middle joint (PIP) " \
           "flexion moved" in text
    assert "Ring knuckle sensor (67% of the readings at its limit)" in text
    assert not INTERNAL.search(text), text


def test_a_sensor_the_movement_does_not_move_may_stay_flat(takes):
    tr, ang = takes["mcp_fe"]
    raw = tr.glove.raw.copy()
    raw[:, tr.glove.sensors.index("thumb_far")] = 700.0          # mcp_fe does not move the thumb
    r = check_trial("mcp_fe", tr.markers, ang, glove=GloveData(tr.glove.time_s, tr.glove.sensors, raw))
    assert r.ok, r.messages


def test_messages_never_show_internal_names(takes):
    tr, ang = takes["mcp_fe"]
    from handcal.calibration.angles.angle_table import AngleTable

    bent = ang.values.copy()
    for c in ("index_pip_fe", "middle_pip_fe"):
        bent[:, ang.columns.index(c)] += np.linspace(0, 40, bent.shape[0])
    r = check_trial("mcp_fe", tr.markers, AngleTable(ang.time_s, ang.columns, bent), glove=tr.glove)
    assert not r.ok
    for kind in ("static", "mcp_fe", "pip_dip_fe", "thumb_mcp_ip_fe", "thumb_circumduction", "abad", "flexion"):
        for msg in check_trial(kind, tr.markers, AngleTable(ang.time_s, ang.columns, bent * 0.1),
                               glove=tr.glove, expected_duration_s=60.0).messages + r.messages:
            assert not INTERNAL.search(msg), msg
