"""Marker layout of an LSL stream description: labels, triplets, units, rigid bodies, label maps."""
import numpy as np
import pytest

from devices.errors import InputError
from devices.lsl_markers import channels_from_xml, map_marker_labels, marker_layout


def _xml(channels, bare=False):
    if bare:       # a bridge that writes label/unit directly under channels
        body = "".join(f"<label>{c['label']}</label><unit>{c.get('unit', '')}</unit>" for c in channels)
    else:
        body = "".join("<channel>" + "".join(f"<{k}>{v}</{k}>" for k, v in c.items()) + "</channel>"
                       for c in channels)
    return f"<?xml version='1.0'?><info><name>s</name><desc><channels>{body}</channels></desc></info>"


def _qualisys(markers, unit="millimeters"):
    """As the Qualisys LSL app writes it: label, marker, type PositionX, unit per channel."""
    return [{"label": f"{m}_{a}", "marker": m, "type": f"Position{a}", "unit": unit} for m in markers for a in "XYZ"]


def test_qualisys_layout_with_a_rigid_body_left_out():
    chans = _qualisys(["CAP", "MCP2", "R_HEAD"])
    chans += [{"label": f"Head_{a}", "object": "Head", "type": f"Position{a}", "unit": "millimeters"} for a in "XYZ"]
    chans += [{"label": f"Head_{a}", "object": "Head", "type": f"Orientation{a}", "unit": "degrees"} for a in "RPH"]
    lay = marker_layout(channels_from_xml(_xml(chans)), len(chans), "Q")
    assert lay.labels == ("CAP", "MCP2", "R_HEAD")
    assert lay.columns.tolist() == [[0, 1, 2], [3, 4, 5], [6, 7, 8]]
    assert np.all(lay.scale_to_mm == 1.0) and not lay.generic
    assert lay.ignored == ("Head_X", "Head_Y", "Head_Z", "Head_R", "Head_P", "Head_H")
    values = np.arange(15, dtype=float)[None] + 1
    assert np.array_equal(lay.points(values)[0], values[0, :9].reshape(3, 3))


@pytest.mark.parametrize("fmt", ["{m}.{a}", "{m} {a}", "{m}_{al}", "{m}:{a}", "{m}-pos{a}"])
def test_label_variants_and_order_by_axis_not_position(fmt):
    # channels deliberately in Z, X, Y order for the second marker
    order = [("TIP2", "X"), ("TIP2", "Y"), ("TIP2", "Z"), ("MCP1", "Z"), ("MCP1", "X"), ("MCP1", "Y")]
    chans = [{"label": fmt.format(m=m, a=a, al=a.lower())} for m, a in order]
    lay = marker_layout(channels_from_xml(_xml(chans)), 6, "v")
    assert lay.labels == ("TIP2", "MCP1")
    assert lay.columns.tolist() == [[0, 1, 2], [4, 5, 3]]


@pytest.mark.parametrize("unit, scale", [("m", 1000.0), ("meters", 1000.0), ("cm", 10.0), ("mm", 1.0), ("", 1.0),
                                         ("Millimeters", 1.0)])
def test_units(unit, scale):
    chans = [{"label": f"CAP_{a}", "unit": unit} for a in "XYZ"]
    lay = marker_layout(channels_from_xml(_xml(chans)), 3, "u")
    assert np.all(lay.scale_to_mm == scale)
    assert lay.points(np.array([[0.1, 0.2, 0.3]]))[0, 0] == pytest.approx(np.array([0.1, 0.2, 0.3]) * scale)


def test_bare_channel_labels_and_missing_samples():
    chans = [{"label": f"{m}_{a}", "unit": "mm"} for m in ("a", "b") for a in "xyz"]
    lay = marker_layout(channels_from_xml(_xml(chans, bare=True)), 6, "bare")
    assert lay.labels == ("a", "b")
    pts = lay.points(np.array([[0.0, 0.0, 0.0, 1.0, np.nan, 2.0], [0.0, 1.0, 0.0, 1.0, 2.0, 3.0]]))
    assert np.isnan(pts[0, 0]).all()              # an exact (0, 0, 0) is how bridges send an occluded marker
    assert np.isnan(pts[0, 1]).all()                # one NaN coordinate: the marker is missing
    assert pts[1, 0].tolist() == [0.0, 1.0, 0.0]  # one zero coordinate is a real position
    assert not np.isnan(lay.points(np.zeros((1, 6)), zero_is_missing=False)).any()


def test_no_description_gives_generic_labels_or_a_clear_error():
    lay = marker_layout([], 9, "plain")
    assert lay.generic and lay.labels == ("M001", "M002", "M003")
    with pytest.raises(InputError, match="plain: no channel labels .* 10 channels"):
        marker_layout([], 10, "plain")


def test_bad_descriptions_are_named():
    with pytest.raises(InputError, match=r"s: channel 4 'CAP_X': marker 'CAP' has two X channels"):
        marker_layout([{"label": f"CAP_{a}"} for a in "XYZX"], 4, "s")
    with pytest.raises(InputError, match=r"channel 2 'CAP_Y': unit 'inch'"):
        marker_layout([{"label": "CAP_X"}, {"label": "CAP_Y", "unit": "inch"}, {"label": "CAP_Z"}], 3, "s")
    with pytest.raises(InputError, match="lists 3 channels but the stream has 6"):
        marker_layout([{"label": f"CAP_{a}"} for a in "XYZ"], 6, "s")
    with pytest.raises(InputError, match="no marker channels among the 2 channels"):
        marker_layout([{"label": "EMG1"}, {"label": "EMG2"}], 2, "s")
    lay = marker_layout([{"label": "CAP_X"}, {"label": "CAP_Y"}] + [{"label": f"TIP1_{a}"} for a in "XYZ"], 5, "s")
    assert lay.labels == ("TIP1",) and lay.ignored == ("CAP_X", "CAP_Y")       # incomplete triplet left out


def test_label_mapping_is_the_files_mode_mapping():
    labels = ("hand_top", "index_tip", "TIP1", "pillow")
    names, order = map_marker_labels(labels, {"CAP": "hand_top", "TIP2": "Index_Tip"})
    assert names == ("CAP", "TIP2", "TIP1", "pillow")
    assert [labels[i] for i in order] == ["hand_top", "index_tip", "TIP1", "pillow"]
    names, order = map_marker_labels(("tip1", "cap"))
    assert names == ("CAP", "TIP1") and order.tolist() == [1, 0]
    with pytest.raises(InputError, match="appears more than once"):
        map_marker_labels(("CAP", "cap"), where="LSL stream 'x'")
