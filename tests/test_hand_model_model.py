"""Personalisation, provenance, limits and the versioned JSON form of the hand model."""
import json
import subprocess
import sys

import numpy as np
import pytest

from handcal.hand_model import HandModel, JointLimits, finger_fk, thumb_markers
from handcal.hand_model.digits import FINGERS
from handcal.hand_model.sampling import personalised_model, random_thumb_q


def test_with_finger_and_thumb_replace_and_mark_provenance():
    m = HandModel.anthropometric(204, 90)
    m2 = m.with_finger("index", lengths=[50.0, 30.0, 20.0], mcp=[90.0, 20.0, 1.0])
    assert m2 is not m and m.fingers["index"].lengths[0] == pytest.approx(0.245 * 204)
    assert m2.fingers["index"].provenance["lengths"] == "measured"
    assert m2.fingers["index"].provenance["mcp"] == "measured"
    assert m2.fingers["index"].provenance["coupling"] == "paper"
    assert m2.fingers["middle"] is m.fingers["middle"]
    J, _ = finger_fk(m2, "index", np.zeros((1, 4)))
    np.testing.assert_allclose(J[0, -1], [190.0, 20.0, 1.0])
    m3 = m2.with_thumb(provenance="sphere-fit", cmc=[10.0, 15.0, -2.0])
    assert m3.thumb.provenance["cmc"] == "sphere-fit" and m3.thumb.provenance["lengths"] == "anthropometric"
    flat = m3.flat_provenance()
    assert flat["index.lengths"] == "measured" and flat["thumb.cmc"] == "sphere-fit" and len(flat) == 4 * 5 + 7
    with pytest.raises(ValueError, match="unknown field"):
        m.with_finger("index", length=[1, 2, 3])
    with pytest.raises(ValueError, match="unknown finger"):
        m.with_finger("pinky", lengths=[1, 2, 3])
    with pytest.raises(ValueError, match="perpendicular"):
        m.with_thumb(w0=m.thumb.u0)
    with pytest.raises(ValueError):
        m.with_finger("ring", base_rotation=np.diag([1.0, 1, -1]))


def test_limits_degrees_to_radians():
    lim = JointLimits.default()
    np.testing.assert_allclose(lim.finger[2], np.deg2rad([0, 105]))
    np.testing.assert_allclose(lim.thumb[1], np.deg2rad([0, 50]))
    np.testing.assert_allclose(lim.thumb[2], np.deg2rad([-30, 60]))
    lim2 = JointLimits.from_degrees(finger={"pip": (0, 110)})
    np.testing.assert_allclose(lim2.finger[2], np.deg2rad([0, 110]))
    with pytest.raises(ValueError):
        JointLimits.from_degrees(thumb={"wrist": (0, 1)})


@pytest.mark.parametrize("side", ["right", "left"])
def test_json_round_trip(side):
    m = personalised_model(np.random.default_rng(5), 199, 87, side)
    m = m.with_limits(JointLimits.from_degrees(finger={"abad": (-25, 22)}))
    d = json.loads(json.dumps(m.to_dict()))
    assert d["format"] == "handcal-hand-model" and d["version"] == 1
    m2 = HandModel.from_dict(d)
    assert m2.side == side and m2.hand_length_mm == 199
    for f in FINGERS:
        for k in ("mcp", "base_rotation", "lengths", "dip_marker_offset"):
            np.testing.assert_allclose(getattr(m2.fingers[f], k), getattr(m.fingers[f], k), rtol=0, atol=1e-12)
        assert dict(m2.fingers[f].provenance) == dict(m.fingers[f].provenance)
    np.testing.assert_allclose(m2.limits.finger, m.limits.finger, atol=1e-15)
    q = random_thumb_q(m, np.random.default_rng(1), 20)
    a, b = thumb_markers(m, q), thumb_markers(m2, q)
    for k in a:
        np.testing.assert_allclose(a[k], b[k], atol=1e-9)


def test_from_dict_rejects_unknown_format_version_and_bad_fields():
    d = HandModel.anthropometric(204, 90).to_dict()
    with pytest.raises(ValueError, match="version"):
        HandModel.from_dict({**d, "version": 2})
    with pytest.raises(ValueError, match="format"):
        HandModel.from_dict({**d, "format": "something-else"})
    bad = json.loads(json.dumps(d))
    del bad["fingers"]["ring"]["lengths"]
    with pytest.raises(ValueError, match="lengths"):
        HandModel.from_dict(bad)
    bad = json.loads(json.dumps(d))
    bad["thumb"]["cmc"] = [1, 2]
    with pytest.raises(ValueError, match="cmc"):
        HandModel.from_dict(bad)
    with pytest.raises(ValueError, match="side"):
        HandModel.from_dict({**d, "side": "both"})


def test_import_is_light_and_independent():
    code = ("import sys, hand_model, handcal.hand_model.ik, handcal.hand_model.fk\n"
            "print(','.join(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('trimesh', 'devices', 'calibration', 'app', 'scipy'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
