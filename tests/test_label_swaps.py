"""Labelling errors: the simulator's swaps, and handcal.devices.label_swaps finding and undoing them (truth: the
simulator's own clean take, never the detector's output)."""
import numpy as np
import pytest

from handcal.devices.label_swaps import SwapFindings, unswap_labels, unswap_session
from handcal.core.notices import Warnings
from handcal.devices.simulator.glove_model import GloveModel
from handcal.devices.simulator.label_swaps import DURATION_S, SWAP_PAIRS, apply_swaps, draw_swaps, LabelSwap
from handcal.devices.simulator.session import simulate_trial
from handcal.devices.simulator.subject import VirtualSubject


def _take(kind="flexion", seed=3, duration=8.0, occlusion=0.02, swaps=0.0, hand=190.0, nominal=True):
    subj = VirtualSubject(seed, hand, 0.447 * hand, nominal=nominal)
    return simulate_trial(subj, GloveModel(seed, seed), kind, duration, seed * 1000 + 7,
                          np.random.default_rng([seed, 7, 3301]), occlusion, label_swaps=swaps)


def _same(a, b):
    """Same samples, NaN in the same places."""
    return np.array_equal(np.isnan(a), np.isnan(b)) and np.allclose(a[np.isfinite(a)], b[np.isfinite(b)])


def _swapped(m, a, b, start, end):
    return m.with_points(apply_swaps(m.points, m.labels, [LabelSwap(a, b, start, end)]))


def test_simulator_draws_neighbour_swaps_of_the_stated_length():
    rng = np.random.default_rng(5)
    swaps = [s for _ in range(200) for s in draw_swaps(1200, 60.0, rng)]
    assert 1.5 < len(swaps) / 200 < 2.5                 # about twice per take
    assert {(s.a, s.b) for s in swaps} == set(SWAP_PAIRS)
    dur = np.array([(s.end - s.start) / 60.0 for s in swaps])
    assert dur.min() >= DURATION_S[0] - 1 / 60 and dur.max() <= DURATION_S[1] + 1 / 60


def test_a_take_with_swaps_is_the_same_take_outside_them():
    clean, dirty = _take(), _take(swaps=3.0)
    assert dirty.label_swaps
    assert _same(apply_swaps(dirty.markers.points, dirty.markers.labels, dirty.label_swaps), clean.markers.points)


@pytest.mark.parametrize("pair", SWAP_PAIRS)
def test_a_known_swap_is_found_and_undone(pair):
    clean = _take().markers
    dirty = _swapped(clean, *pair, 200, 236)
    fixed, found = unswap_labels(dirty)
    assert _same(fixed.points, clean.points)
    assert [(r.a, r.b, r.start, r.end, r.action) for r in found.runs] == [(*pair, 200, 236, "undone")]
    assert "swapped back" in found.describe() and pair[0] in found.describe()


def test_the_simulators_swaps_are_all_undone_on_small_and_large_hands():
    for hand, seed in ((140.0, 11), (230.0, 12)):
        for kind in ("flexion", "abad", "pip_dip_fe"):
            clean = _take(kind, seed, 10.0, 0.05, 0.0, hand, nominal=False).markers
            dirty = _take(kind, seed, 10.0, 0.05, 3.0, hand, nominal=False).markers
            fixed, found = unswap_labels(dirty)
            right = np.isfinite(fixed.points) & np.isfinite(clean.points)
            assert np.allclose(fixed.points[right], clean.points[right])          # nothing wrong...
            assert not (np.isfinite(fixed.points) & ~np.isfinite(clean.points)).any()
            lost = (np.isnan(fixed.points) & np.isfinite(clean.points)).any(-1).mean()
            assert lost < 0.01                                                    # ...little left out


@pytest.mark.parametrize("kind", ["static", "flexion", "abad", "mcp_fe", "thumb_circumduction"])
def test_a_clean_take_reports_none(kind):
    m = _take(kind, seed=4, occlusion=0.05, nominal=False).markers
    fixed, found = unswap_labels(m)
    assert found.runs == () and found.describe() == ""
    assert _same(fixed.points, m.points)
    w = Warnings()
    unswap_session({kind: m}, w)
    assert not w.of_topic("label_swaps")


def test_nan_where_which_is_which_cannot_be_told():
    clean = _take(occlusion=0.0).markers             # the only gaps: the ones made here
    dirty = _swapped(clean, "PIP3", "PIP4", 200, 230)
    pts = dirty.points.copy()
    i3, i4 = dirty.index("PIP3"), dirty.index("PIP4")
    pts[180:190, [i3, i4]] = np.nan                  # long gaps either side: an island of its own
    pts[240:250, [i3, i4]] = np.nan
    for lab in ("MCP3", "DIP3", "MCP4", "DIP4"):     # and no chain to tell the two states apart
        pts[185:245, dirty.index(lab)] = np.nan
    fixed, found = unswap_labels(dirty.with_points(pts))
    assert np.isnan(fixed.points[190:240, [i3, i4]]).all()
    assert [(r.start, r.end, r.action) for r in found.runs] == [(190, 240, "missing")]
    assert "not certain" in found.describe()
    outside = np.r_[0:180, 250:clean.n_frames]
    assert _same(fixed.points[outside], clean.points[outside])


def test_a_marker_hidden_during_the_swap_keeps_it():
    clean = _take(occlusion=0.0).markers
    dirty = _swapped(clean, "DIP4", "DIP5", 300, 330)
    pts = dirty.points.copy()
    pts[310:314, dirty.index("DIP4")] = np.nan       # slot DIP4 (holding DIP5's marker) hidden a moment
    ref = clean.points.copy()
    ref[310:314, dirty.index("DIP5")] = np.nan       # so the real DIP5 is what was missing
    fixed, found = unswap_labels(dirty.with_points(pts))
    assert _same(fixed.points, ref)
    assert all(r.action == "undone" for r in found.runs)


def test_findings_count_frames():
    f = SwapFindings((), 60.0)
    assert f.frames("undone") == 0 and f.describe() == ""


def test_unswap_session_warns_per_take():
    clean = _take().markers
    w = Warnings()
    out = unswap_session({"a": _swapped(clean, "TIP2", "TIP3", 100, 130), "b": clean}, w)
    lines = [n.message for n in w.of_topic("label_swaps")]
    assert len(lines) == 1 and lines[0].startswith("a: labels swapped by the tracker: TIP2<->TIP3")
    assert _same(out["a"].points, clean.points)
