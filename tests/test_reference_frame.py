"""The hand (dorsum) frame from the static trial and its per-frame pose."""
import numpy as np
import pytest

from handcal.calibration.personalised.hand_frame import DorsumFrame, to_hand
from handcal.core.errors import InputError
from handcal.devices.markers import MarkerData
from handcal.hand_model.geometry import kabsch
from handcal.hand_model.marker_labels import DORSUM_LABELS

HL = 190.0
# a right hand's dorsum markers in the hand frame of design.md: CAP, MCP2, MCP5 span the plane z = 11
DORSUM = np.array([[26.6, 0.0, 11.0], [84.9, 21.3, 11.0], [HL * 0.446, 0.0, 11.0], [77.7, -17.5, 11.0],
                   [69.9, -34.2, 11.0]])


def rotz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def moving_static(n=120, noise=0.1, seed=0):
    """The static pose held while the whole hand drifts and turns in the lab."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 1, n)
    r = np.stack([rotz(0.3 * np.sin(2 * np.pi * k)) @ np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]]) for k in t])
    p = np.stack([np.array([400.0, 100.0, 900.0]) + 30 * np.array([np.sin(6 * k), np.cos(4 * k), k]) for k in t])
    lab = np.einsum("nij,kj->nki", r, DORSUM) + p[:, None]
    return MarkerData(DORSUM_LABELS, lab + rng.normal(0, noise, lab.shape), 60.0), r, p


def test_frame_recovers_hand_axes_while_the_hand_moves():
    md, r, p = moving_static()
    f = DorsumFrame.fit(md, HL)
    assert np.abs(f.template_ - DORSUM).max() < 0.3
    R, t = f.poses(md)
    back = to_hand(md.points, R, t)
    assert np.sqrt(np.mean((back - DORSUM) ** 2)) < 0.2
    # lab -> hand rotation is the inverse of the simulated hand -> lab rotation
    assert np.abs(np.einsum("nij,njk->nik", R, r) - np.eye(3)).max() < 0.02


def test_poses_nan_with_fewer_than_three_markers():
    md, _, _ = moving_static(n=10)
    pts = md.points.copy()
    pts[3, :3] = np.nan                        # only two dorsum markers left in frame 3
    pts[5, :2] = np.nan                        # three left in frame 5
    R, t = DorsumFrame.fit(md, HL).poses(md.with_points(pts))
    assert np.isnan(R[3]).all() and np.isnan(t[3]).all()
    assert np.isfinite(R[5]).all()


def test_a_dorsum_marker_never_seen_still_gives_the_frame_from_the_others():
    md, r, _ = moving_static(n=40)
    pts = md.points.copy()
    pts[:, 1] = np.nan                          # MCP2 never seen: CAP, MCP3, MCP4, MCP5 carry the frame
    f = DorsumFrame.fit(MarkerData(DORSUM_LABELS, pts, 60.0, source="static.c3d"), HL)
    assert f.labels == ("CAP", "MCP3", "MCP4", "MCP5")
    assert "CAP, MCP3, MCP4, MCP5" in f.describe()
    R, _ = f.poses(md)
    # the axes are those of the full frame within a degree or so (the palm plane through four markers)
    ang = np.degrees(np.arccos(np.clip((np.trace(np.einsum("nij,njk->nik", R, r), axis1=1, axis2=2) - 1) / 2, -1, 1)))
    assert ang.max() < 2.0


def test_too_few_or_collinear_dorsum_markers_is_an_input_error():
    md, _, _ = moving_static(n=10)
    pts = md.points.copy()
    pts[:, :2] = np.nan                         # CAP and MCP2 never seen: MCP3-MCP5 lie almost on a line
    with pytest.raises(InputError, match="static.c3d: hand frame: MCP3, MCP4, MCP5 lie nearly on a line"):
        DorsumFrame.fit(MarkerData(DORSUM_LABELS, pts, 60.0, source="static.c3d"), HL)
    sub = MarkerData(DORSUM_LABELS[:2], md.points[:, :2], 60.0, source="static.c3d")
    with pytest.raises(InputError, match=r"static.c3d: marker labels MCP3, MCP4, MCP5 not in the file"):
        DorsumFrame.fit(sub, HL)


def test_kabsch_exact_and_roundtrip():
    rng = np.random.default_rng(4)
    tpl = rng.normal(0, 30, (5, 3))
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    lab = (tpl - 7.0) @ q                       # tpl = q lab + 7
    R, t = kabsch(tpl, lab[None])
    assert np.allclose(R[0], q, atol=1e-9) and np.allclose(t[0], 7.0)
    f = DorsumFrame.fit(moving_static(n=10)[0], HL)
    g = DorsumFrame.from_dict(f.to_dict())
    assert np.allclose(g.template_, f.template_)
