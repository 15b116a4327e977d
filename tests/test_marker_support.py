"""handcal.calibration.checks.marker_support: what a marker set allows, from the spec's table of which method needs which
markers (docs/markers.md): the reference method every marker of a digit, IK one DIP marker per finger and
the thumb chain, both the hand frame from three dorsum markers."""
import pytest

from handcal.calibration.checks.marker_support import marker_support
from handcal.hand_model.angles import ANGLE_COLUMNS, THUMB_COLUMNS, finger_columns
from handcal.hand_model.digits import FINGERS
from handcal.hand_model.marker_labels import REDUCED_LABELS, SPEC_LABELS


def _without(*prefixes):
    return [lab for lab in SPEC_LABELS if not lab.startswith(prefixes)]


def test_full_sets_compute_every_angle():
    for labels, method in ((SPEC_LABELS, "reference"), (REDUCED_LABELS, "ik")):
        s = marker_support([lab.lower() for lab in labels], method)           # any case
        assert s.level == "full" and not s.lost and set(s.computable) == set(ANGLE_COLUMNS)
        assert s.headline().startswith("Every angle can be computed")
        assert s.usable_labels == tuple(labels)


def test_no_dip_markers_leaves_knuckle_flexion_for_the_reference_method():
    s = marker_support(_without("DIP"), "reference")
    assert s.level == "reduced" and s.missing == ("DIP2", "DIP3", "DIP4", "DIP5")
    for f in FINGERS:
        abad, mcp, pip, dip = finger_columns(f)
        assert mcp in s.computable and abad in s.computable                # from PIP and TIP
        assert pip in s.lost and dip in s.lost
    assert all(c in s.computable for c in THUMB_COLUMNS)
    text = s.headline()
    assert "knuckle (MCP) flexion" in text and "no DIP markers" in text and "middle-joint" not in text, text
    assert s.digit_lines()[0] == "Index: spread, knuckle (MCP) flexion only (no DIP2)"
    # inverse kinematics rests on the DIP markers: no finger angle at all, the thumb's only
    ik = marker_support(_without("DIP"), "ik")
    assert ik.level == "reduced" and set(ik.computable) == set(THUMB_COLUMNS)
    assert "thumb angles only" in ik.headline() and "no DIP markers" in ik.headline()


def test_no_hand_frame_allows_nothing():
    s = marker_support(_without("DIP", "MCP"), "reference")                 # only CAP on the dorsum
    assert s.level == "none" and s.computable == () and s.hand_frame == ()
    assert "hand frame needs three markers" in s.headline() and "there is CAP" in s.headline()
    # a dorsum cluster carries the frame instead of the missing MCP markers
    s = marker_support(_without("DIP", "MCP"), "reference", dorsum=("dorsum:a", "dorsum:b"))
    assert s.level == "reduced" and len(s.hand_frame) == 3


def test_one_missing_marker_names_what_it_costs():
    s = marker_support([lab for lab in SPEC_LABELS if lab not in ("CAP", "PIP2")], "reference")
    assert s.level == "reduced" and s.missing == ("CAP", "PIP2")
    assert set(s.lost) == {"index_mcp_fe", "index_pip_fe", "index_dip_fe"}
    assert "no PIP2, so index: spread only; every other angle" in s.headline(), s.headline()
    assert s.to_dict()["level"] == "reduced"


def test_unknown_method_is_refused():
    with pytest.raises(ValueError, match="method"):
        marker_support(SPEC_LABELS, "live")
