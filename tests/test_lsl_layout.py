"""Marker layout of an LSL stream description: labels, triplets, units, rigid bodies, label maps."""
import numpy as np
import pytest

from handcal.core.errors import InputError
from handcal.devices.live.lsl_markers import channels_from_xml, map_marker_labels, marker_layout


def _xml(channels, bare=False):
    if bare:       # a bridge that writes label/unit directly under channels
        body = "".join(f"<label>{c['label']}</label><unit>{c.get('unit', '')}</unit>" for c in channels)
    else:
        body = "".join("<channel>" + "".join(f"<{k}>{v}</{k}>" for k, v in c.items()) + "</channel>"
                       for c in channels)
    return f"<?xml version='1.0'?><info><name>s</name><desc><channels>{body}</channels></desc></info>"


def _qualisys(markers, unit="meters"):
    """As the Qualisys LSL app writes it: label, marker, type PositionX, unit "meters" per channel."""
    return [{"label": f"{m}_{a}", "marker": m, "type": f"Position{a}", "unit": unit} for m in markers for a in "XYZ"]


def test_qualisys_layout_with_a_rigid_body_left_out():
    chans = _qualisys(["CAP", "MCP2", "R_HEAD"])
    chans += [{"label": f"Head_{a}", "object": "Head", "type": f"Position{a}", "unit": "meters"} for a in "XYZ"]
    chans += [{"label": f"Head_{a}", "object": "Head", "type": f"Orientation{a}", "unit": "degrees"} for a in "RPH"]
    lay = marker_layout(channels_from_xml(_xml(chans)), len(chans), "Q")
    assert lay.labels == ("CAP", "MCP2", "R_HEAD")
    assert lay.columns.tolist() == [[0, 1, 2], [3, 4, 5], [6, 7, 8]]
    assert np.all(lay.scale_to_mm == 1000.0) and not lay.generic and lay.unit == "meters" and lay.unit_stated
    assert lay.ignored == ("Head_X", "Head_Y", "Head_Z", "Head_R", "Head_P", "Head_H")
    values = np.round((np.arange(15, dtype=float)[None] + 1) * 12.3456789 / 1000, 6)   # QTM: mm / 1000, 6 digits
    np.testing.assert_allclose(lay.points(values)[0], values[0, :9].reshape(3, 3) * 1000, rtol=0, atol=1e-9)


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
    with pytest.raises(InputError, match=r"channel 2 'CAP_Y': unit 'inch'"):
        marker_layout([{"label": "CAP_X"}, {"label": "CAP_Y", "unit": "inch"}, {"label": "CAP_Z"}], 3, "s")
    with pytest.raises(InputError, match="lists 3 channels but the stream has 6"):
        marker_layout([{"label": f"CAP_{a}"} for a in "XYZ"], 6, "s")
    with pytest.raises(InputError, match="no marker positions among the 2 channels"):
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


def test_a_repeated_marker_name_keeps_the_first_group_and_says_so():
    # OptiTrack: the named set, then Motive's `all` set repeating the same names, then a rigid body
    names = ["CAP", "TIP2"]
    chans = _qualisys(names) + _qualisys(names)
    chans += [{"label": f"Hand_{a}", "object": "Hand", "type": f"Orientation{a}", "unit": "quaternion"} for a in "ABCD"]
    lay = marker_layout(channels_from_xml(_xml(chans)), len(chans), "O")
    assert lay.labels == ("CAP", "TIP2") and lay.columns.tolist() == [[0, 1, 2], [3, 4, 5]]
    assert any("2 marker names appear more than once (CAP, TIP2): the first channels" in n for n in lay.notes)
    # a lone stray axis after a full group is also the second group's, never a refusal
    lay = marker_layout([{"label": f"CAP_{a}"} for a in "XYZX"], 4, "s")
    assert lay.labels == ("CAP",) and lay.ignored == ("CAP_X",)


def test_marker_set_prefixes_are_dropped_when_the_description_lists_the_sets():
    from handcal.devices.live.lsl_markers import layout_from_xml

    chans = _qualisys(["hand_CAP", "hand_TIP2"]) + _qualisys(["all_CAP", "all_TIP2"]) + _qualisys(["other_X1"])
    body = "".join("<channel>" + "".join(f"<{k}>{v}</{k}>" for k, v in c.items()) + "</channel>" for c in chans)
    sets = "".join(f"<object><label>{n}</label><class>MarkerSet</class></object>" for n in ("hand", "all"))
    xml = (f"<?xml version='1.0'?><info><desc><setup><objects>{sets}</objects></setup>"
           f"<channels>{body}</channels></desc></info>")
    lay = layout_from_xml(xml, len(chans), "O")
    assert lay.labels == ("CAP", "TIP2", "other_X1") and lay.columns.tolist()[:2] == [[0, 1, 2], [3, 4, 5]]
    assert any("without their marker set's prefix (all, hand)" in n for n in lay.notes)
    assert any("2 marker names appear more than once" in n for n in lay.notes)
    # without the sets in the description, names are kept as they are
    assert marker_layout(channels_from_xml(xml), len(chans), "O").labels[0] == "hand_CAP"


def test_confidence_and_valid_flags_make_a_marker_missing():
    # PhaseSpace: X, Y, Z, Conf per marker (occluded: the last position repeated, Conf -1), then TriggerTTL
    chans = []
    for m in ("Marker0", "Marker1"):
        chans += [{"label": f"{m}_{a}", "marker": m, "type": f"Position{a}", "unit": "meters"} for a in "XYZ"]
        chans.append({"label": f"{m}_Conf", "marker": m, "type": "Confidence"})
    chans.append({"label": "TriggerTTL", "type": "Trigger", "unit": "boolean"})
    lay = marker_layout(channels_from_xml(_xml(chans)), 9, "P")
    assert lay.labels == ("Marker0", "Marker1") and lay.conf_columns.tolist() == [3, 7] and lay.default_names
    assert lay.ignored == ("TriggerTTL",)
    v = np.array([[0.1, 0.2, 0.3, 1.0, 0.4, 0.5, 0.6, 2.0, 0.0],
                  [0.1, 0.2, 0.3, -1.0, 0.4, 0.5, 0.6, 0.0, 1.0]])
    pts = lay.points(v)
    assert np.isfinite(pts[0]).all() and np.isnan(pts[1]).all()
    # Vicon: Subject:Marker:X/Y/Z in mm plus Subject:Marker:Valid
    chans = [{"label": f"S:CAP:{a}", "unit": "mm"} for a in "XYZ"] + [{"label": "S:CAP:Valid", "unit": "bool"}]
    lay = marker_layout(channels_from_xml(_xml(chans)), 4, "V")
    assert lay.labels == ("S:CAP",) and lay.valid_columns.tolist() == [3]
    pts = lay.points(np.array([[1.0, 2.0, 3.0, 1.0], [1.0, 2.0, 3.0, 0.0]]))
    assert pts[0, 0].tolist() == [1.0, 2.0, 3.0] and np.isnan(pts[1]).all()


def test_a_segment_stream_has_no_marker_positions():
    # Vicon's ViconSegments: X, Y, Z (mm) and a quaternion per segment: not markers
    chans = [{"label": f"S:Hand:{a}", "unit": "mm"} for a in "XYZ"]
    chans += [{"label": f"S:Hand:{q}", "unit": "quaternion"} for q in ("QX", "QY", "QZ", "QW")]
    with pytest.raises(InputError, match=r"no marker positions among the 7 channels \(only rigid bodies or "
                                         r"segments with an orientation: S:HAND"):
        marker_layout(channels_from_xml(_xml(chans)), 7, "V")


@pytest.mark.parametrize("scale, unit", [(0.001, "m"), (1.0, "mm")])
def test_a_stream_without_units_is_read_by_its_values(scale, unit):
    from handcal.devices.live.lsl_markers import guess_unit

    chans = [{"label": f"{m}_{a}"} for m in ("CAP", "TIP2") for a in "XYZ"]
    lay = marker_layout(channels_from_xml(_xml(chans)), 6, "u")
    assert not lay.unit_stated
    hand_mm = np.array([[500.0, 300.0, 900.0, 560.0, 410.0, 880.0]])    # two markers of a hand, 110 mm apart
    guessed, said = guess_unit(lay, hand_mm * scale)
    assert guessed.unit == unit and ("metres" if unit == "m" else "mm") in said
    np.testing.assert_allclose(guessed.points(hand_mm * scale)[0].ravel(), hand_mm[0])


def test_a_unit_given_once_for_the_stream_holds_for_every_channel():
    chans = "".join(f"<channel><label>{m}_{a}</label></channel>" for m in ("CAP", "TIP2") for a in "XYZ")
    xml = f"<?xml version='1.0'?><info><desc><unit>meters</unit><channels>{chans}</channels></desc></info>"
    lay = marker_layout(channels_from_xml(xml), 6, "s")
    assert lay.unit_stated and np.all(lay.scale_to_mm == 1000.0)
    bare = "".join(f"<label>{m}_{a}</label>" for m in ("CAP", "TIP2") for a in "XYZ") + "<unit>cm</unit>"
    xml = f"<?xml version='1.0'?><info><desc><channels>{bare}</channels></desc></info>"
    assert np.all(marker_layout(channels_from_xml(xml), 6, "s").scale_to_mm == 10.0)
