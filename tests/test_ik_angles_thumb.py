"""Thumb IK on a simulated session: the refined least-squares IK with the skin-aware marker model against
the truth, and against the former closed form (markers fixed to the phalanges)."""
import numpy as np
import pytest

from handcal.calibration.angles.angle_table import AngleTable

THUMB = ("thumb_cmc_fe", "thumb_cmc_abad", "thumb_mcp_fe", "thumb_ip_fe")


@pytest.fixture(scope="module")
def sim(tmp_path_factory):
    from handcal.calibration.personalised.personalise import personalise
    from handcal.devices.files.session_io import load_session
    from handcal.devices.simulator import simulate_session

    folder = tmp_path_factory.mktemp("thumbik") / "S"
    res = simulate_session(folder, seed=1, duration_scale=0.5, occlusion=0.02, validation_repeats=1)
    session = load_session(folder)
    return session, res.truth_folder, personalise(session)


def _thumb_rms(sim, thumb_method):
    from handcal.calibration.angles.ik_angles import ik_static, ik_trial
    from handcal.devices.gapfill import fill_gaps
    from handcal.devices.files.session_io import load_trial_markers

    session, truth, pm = sim
    zero = ik_static(fill_gaps(load_trial_markers(session, session.trial("static"))), pm, thumb_method=thumb_method)
    d = {c: [] for c in THUMB}
    for tr in session.trials:
        if tr.kind == "static" or not tr.markers:
            continue
        tab = ik_trial(fill_gaps(load_trial_markers(session, tr)), pm, zero, thumb_method=thumb_method)
        t = AngleTable.read_csv(truth / f"{tr.name}.angles.csv")
        for c in THUMB:
            e = tab.column(c) - np.interp(tab.time_s, t.time_s, t.column(c))
            d[c].append(e[np.isfinite(e)])
    return {c: float(np.sqrt(np.mean(np.concatenate(v) ** 2))) for c, v in d.items()}


def test_refined_thumb_ik_against_truth(sim):
    """Every non-static trial (seed 1, half-length trials). Measured: refined 0.9 / 0.9 / 2.5 / 3.7 deg RMS
    (CMC f-e, CMC ab-ad, MCP, IP); the closed form 9.3 / 7.2 / 14.2 / 11.9. What is left is the markers'
    slow soft-tissue drift (without it the refined IK is within ~0.8 deg)."""
    refined, closed = _thumb_rms(sim, "refined"), _thumb_rms(sim, "closed")
    print("thumb IK RMS (deg): refined", {c: round(v, 2) for c, v in refined.items()},
          "closed", {c: round(v, 2) for c, v in closed.items()})
    assert refined["thumb_cmc_fe"] < 1.5 and refined["thumb_cmc_abad"] < 1.5
    assert refined["thumb_mcp_fe"] < 3.2 and refined["thumb_ip_fe"] < 4.5
    for c in THUMB:
        assert refined[c] < 0.5 * closed[c], c


def test_thumb_marker_model_comes_from_the_planar_fit(sim):
    from handcal.calibration.angles.ik_angles import thumb_marker_model

    _, _, pm = sim
    (r1, r2), (s1, s2) = thumb_marker_model(pm)
    p = pm.centres.thumb_fit.params_
    assert (r1, r2, s1, s2) == (p[4], p[7], p[10], p[11])
    assert 0.0 <= r1 <= 1.0 and 0.0 <= r2 <= 1.0


def test_unknown_thumb_method_is_rejected(sim):
    from handcal.calibration.angles.ik_angles import ik_trial
    from handcal.devices.files.session_io import load_trial_markers

    session, _, pm = sim
    with pytest.raises(ValueError):
        ik_trial(load_trial_markers(session, session.trial("abad_v1")), pm,
                 {"finger": {f: np.zeros(4) for f in ("index", "middle", "ring", "little")}, "thumb": np.zeros(5)},
                 thumb_method="magic")
