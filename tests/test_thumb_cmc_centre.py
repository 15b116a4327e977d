"""Known answers for the thumb's CMC centre (issue 24 point 4, docs/error-budget.md "The thumb, traced").

A straight thumb whose four skin markers drift slowly (0.6 mm, 0.01-0.12 Hz, each on its own, in the thumb's
frame, plus 0.1 mm tracker noise) circles about a known centre on a 20 deg cone (the circumduction) and swings
40 deg in the plane holding the metacarpal (the abad take): the circumduction alone leaves the centre's
position along the cone's axis to the drift; pooled with the swing (each take's markers their own radii) it
is fixed. And a few frames whose hand pose went wrong (the thumb 15 mm off) are left out instead of moving the
centre."""
import numpy as np

from cor_synthetic import C0, OFFS, cone_points, rot
from handcal.calibration.cor.sphere import SphereFit, takes_as_markers

# measured on these draws: RMS 0.54 mm from the circumduction alone (weighted, as before), 0.27 mm pooled
POOLED_SHARE = 0.75
PERSONALISED_SHARE = 0.7     # the simulator's subjects below: 0.59


def _drifting(r, seed, amp_mm=0.6, hz=60.0):
    """(N, 4, 3) markers OFFS on a body turned by r (N, 3, 3) about C0, each drifting in the body's frame."""
    rng = np.random.default_rng(seed)
    t = np.arange(r.shape[0]) / hz
    f = rng.uniform(0.01, 0.12, (2, len(OFFS), 3))
    ph = rng.uniform(0, 2 * np.pi, (2, len(OFFS), 3))
    drift = amp_mm * np.sin(2 * np.pi * f[None] * t[:, None, None, None] + ph[None]).sum(1) / np.sqrt(2)
    return C0 + np.einsum("nij,npj->npi", r, OFFS[None] + drift) + rng.normal(0, 0.1, (r.shape[0], len(OFFS), 3))


def _circumduction(n=1200):
    t = np.linspace(0, 8 * np.pi, n)
    return rot([0, 0, 1], 0.35 * np.sin(t)) @ rot([0, 1, 0], -0.35 * (1 - np.cos(t)))


def _swing(n=1080):
    return rot([0, 0, 1], 0.4 * (1 - np.cos(np.linspace(0, 6 * np.pi, n))))


def test_takes_as_markers_gives_each_take_its_columns():
    a, b = np.ones((3, 2, 3)), 2 * np.ones((4, 1, 3))
    s = takes_as_markers([a, b])
    assert s.shape == (7, 3, 3)
    assert (s[:3, :2] == 1).all() and np.isnan(s[:3, 2]).all() and (s[3:, 2] == 2).all() and np.isnan(s[3:, :2]).all()


def test_pooled_takes_fix_the_centre_along_the_cone_axis():
    alone, pooled = [], []
    for s in range(10):
        c, a = _drifting(_circumduction(), 2 * s), _drifting(_swing(), 2 * s + 1)
        alone.append(SphereFit().fit(c).centre_ - C0)
        pooled.append(SphereFit(weighted=False).fit(takes_as_markers([c, a])).centre_ - C0)   # as personalise
    rms = lambda e: float(np.sqrt((np.array(e) ** 2).sum(1).mean()))
    assert rms(pooled) < POOLED_SHARE * rms(alone)


def test_frames_far_off_their_spheres_are_left_out():
    pts = cone_points(C0, OFFS)
    bad = np.arange(100, 800, 200)
    out = pts[bad].mean(1) - C0                         # four frames whose hand pose was wrong: the thumb
    pts[bad] += 15.0 * (out / np.linalg.norm(out, axis=1, keepdims=True))[:, None]      # 15 mm further out
    kept = SphereFit().fit(pts)
    assert kept.n_outliers_ == bad.size and np.linalg.norm(kept.centre_ - C0) < 0.5
    assert SphereFit.from_dict(kept.to_dict()).n_outliers_ == bad.size
    every = SphereFit(outlier_floor_mm=np.inf).fit(pts)  # nothing left out: what the fit did before
    assert every.n_outliers_ == 0 and np.linalg.norm(every.centre_ - C0) > 1.0


def _kabsch(a, b):
    """R, t with b ~ R a + t (rows of points)."""
    ca, cb = a.mean(0), b.mean(0)
    u, _, vt = np.linalg.svd((a - ca).T @ (b - cb))
    r = vt.T @ np.diag([1.0, 1.0, np.sign(np.linalg.det(vt.T @ u.T))]) @ u.T
    return r, cb - r @ ca


def test_personalise_pools_the_abad_take_for_the_cmc(monkeypatch):
    """The simulator's subjects with their own skin drift (no tracker noise): the CMC centre personalise fits
    from the circumduction and abad takes against the one from the circumduction alone (what it did before),
    the true centre carried into the fitted hand frame by the static dorsum markers. Measured on seeds 0-3:
    1.52, 1.69, 0.88, 1.18 mm alone (RMS 1.35); 0.99, 0.35, 0.93, 0.83 mm pooled (RMS 0.80)."""
    import handcal.calibration.personalised.personalise as personalise
    from handcal.devices.markers import MarkerData
    from handcal.devices.simulator import kinematics as kin
    from handcal.devices.simulator.movements import Movement
    from handcal.devices.simulator.subject import VirtualSubject
    from handcal.devices.simulator.tracker_model import frame_times
    from handcal.hand_model.marker_labels import SPEC_LABELS

    dorsum = ("CAP", "MCP2", "MCP3", "MCP4", "MCP5")
    errs = {"alone": [], "pooled": []}
    for seed in range(4):
        hand = (140.0, 170.0, 190.0, 210.0)[seed]
        sub = VirtualSubject(seed, hand, 85.0 * hand / 190.0, nominal=True)
        data = {}
        for i, (kind, dur) in enumerate({"static": 6.0, "thumb_circumduction": 20.0, "abad": 18.0}.items()):
            t = frame_times(dur)
            m = kin.markers_hand(sub, Movement(kind, dur, 100 + i, sub).angles(t), None if i == 0 else 60.0 * i + t)
            data[kind] = MarkerData(SPEC_LABELS, m, 60.0)
        for name, alone in (("alone", True), ("pooled", False)):
            with monkeypatch.context() as m:
                if alone:                       # the circumduction alone, weighted: the fit before
                    m.setattr(personalise, "CMC_TAKES", personalise.CMC_TAKES[:1])
                    m.setattr(personalise, "CMC_WEIGHTED", True)
                pers = personalise.personalise(data, hand_length_mm=hand, palm_width_mm=85.0 * hand / 190.0)
            r, t = _kabsch(np.array([data["static"].get(lab)[0] for lab in dorsum]),
                           pers.frame.static_points(data["static"], dorsum))
            errs[name].append(np.linalg.norm(pers.centres.cmc - (r @ sub.thumb["cmc"] + t)))
    rms = {k: float(np.sqrt(np.mean(np.square(v)))) for k, v in errs.items()}
    assert rms["pooled"] < PERSONALISED_SHARE * rms["alone"]
