"""simulate_session: a loadable session folder, the truth beside it, deterministic per seed."""
import json

import numpy as np
import pytest

session_io = pytest.importorskip("handcal.devices.files.session_io")
glove_csv = pytest.importorskip("handcal.devices.files.glove_csv")

from handcal.core.errors import InputError  # noqa: E402
from handcal.devices.glove_5dt import SENSORS_5DT14  # noqa: E402
from handcal.devices.simulator.glove_model import GloveModel  # noqa: E402
from handcal.devices.simulator.session import simulate_session, truth_folder  # noqa: E402
from handcal.core.trial_kinds import MOVEMENT_KINDS  # noqa: E402
from handcal.hand_model.angles import ANGLE_COLUMNS  # noqa: E402
from handcal.hand_model.marker_labels import SPEC_LABELS  # noqa: E402


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    root = tmp_path_factory.mktemp("sim")
    res = simulate_session(root / "s1", seed=1, duration_scale=0.12, validation_repeats=1, occlusion=0.05)
    return root, res


def test_session_loads_with_every_kind_and_truth_outside(simulated):
    root, res = simulated
    folder = root / "s1"
    assert res.truth_folder == root / "s1.truth" == truth_folder(folder)
    assert not any(p.suffix == ".json" and p.name != "session.json" for p in folder.iterdir())
    assert not list(folder.glob("*.angles.csv"))
    session = session_io.load_session(folder)
    assert {t.kind for t in session.trials} == set(MOVEMENT_KINDS)        # the held poses only when asked
    assert {t.name for t in session.trials if t.validation} == {"flexion_v1", "abad_v1"}
    assert session.subject.side == "right" and session.glove.sensors == SENSORS_5DT14
    nan_fraction = []
    for trial in session.trials:
        markers = session_io.load_trial_markers(session, trial)
        glove = session_io.load_trial_glove(session, trial)
        assert tuple(lab.upper() for lab in markers.labels) == SPEC_LABELS and markers.rate_hz == 60.0
        with open(res.truth_folder / f"{trial.name}.angles.csv") as fh:
            header = fh.readline().strip().split(",")
        truth = np.loadtxt(res.truth_folder / f"{trial.name}.angles.csv", delimiter=",", skiprows=1, ndmin=2)
        assert header == ["time_s", *ANGLE_COLUMNS]
        assert truth.shape[0] == markers.n_frames
        assert np.allclose(truth[:, 0], markers.time_s, atol=1e-4)
        assert glove.sensors == SENSORS_5DT14 and np.all(glove.raw == np.round(glove.raw))
        assert glove.time_s.min() >= 0 and glove.time_s.max() < markers.n_frames / 60.0 + 0.02
        nan_fraction.append(np.isnan(markers.points).any(-1).mean())
        assert markers.points.shape[0] == markers.n_frames          # no dropped rows
    assert 0.03 < np.mean(nan_fraction) < 0.07


def test_geometry_json(simulated):
    _, res = simulated
    geo = json.loads((res.truth_folder / "geometry.json").read_text())
    assert geo["format"] == "handcal-simulation-truth" and geo["version"] == 1
    assert geo["lag_s"] == GloveModel(1, 1).lag_s and 0.02 <= geo["lag_s"] <= 0.06
    assert set(geo["joint_centres"]) == {"index", "middle", "ring", "little", "thumb"}
    assert set(geo["marker_heights_mm"]) == set(SPEC_LABELS)
    assert set(geo["glove_offsets"]) == set(SENSORS_5DT14)
    assert geo["segment_lengths_mm"]["thumb"]["metacarpal"] > 30


def test_same_seed_same_files_other_donning_other_offsets(simulated, tmp_path):
    root, res = simulated
    again = simulate_session(tmp_path / "s1", seed=1, duration_scale=0.12, validation_repeats=1, occlusion=0.05)
    for name in ("flexion.glove.csv", "abad.c3d"):
        assert (tmp_path / "s1" / name).read_bytes() == (root / "s1" / name).read_bytes(), name
    assert (again.truth_folder / "mcp_fe.angles.csv").read_bytes() == (res.truth_folder / "mcp_fe.angles.csv").read_bytes()
    other = simulate_session(tmp_path / "s2", seed=1, duration_scale=0.12, validation_repeats=1,
                             occlusion=0.05, donning_seed=7)
    g1 = json.loads((res.truth_folder / "geometry.json").read_text())
    g2 = json.loads((other.truth_folder / "geometry.json").read_text())
    assert g1["glove_offsets"] != g2["glove_offsets"] and g1["lag_s"] == g2["lag_s"]
    assert g1["joint_centres"] == g2["joint_centres"]
    a = glove_csv.read_glove_csv(tmp_path / "s1" / "static.glove.csv")
    b = glove_csv.read_glove_csv(tmp_path / "s2" / "static.glove.csv")
    assert np.abs(a.raw.mean(0) - b.raw.mean(0)).mean() > 30
    with pytest.raises(InputError):
        simulate_session(tmp_path / "s1", seed=1, duration_scale=0.12)


def test_a_plan_gives_the_trials_it_names(tmp_path):
    plan = (("static", "static", False, 2.0), ("flexion", "flexion", False, 3.0), ("flexion_2", "flexion", False, 2.5),
            ("abad_v1", "abad", True, 2.0))
    res = simulate_session(tmp_path / "p", seed=2, plan=plan, duration_scale=0.5)
    session = session_io.load_session(tmp_path / "p")
    assert [(t.name, t.kind, t.validation) for t in session.trials] == [p[:3] for p in plan]
    truth = json.loads((res.truth_folder / "geometry.json").read_text())["trials"]
    for name, _, _, duration in plan:
        assert truth[name]["duration_s"] == pytest.approx(0.5 * duration)
        assert session_io.load_trial_markers(session, name).n_frames == pytest.approx(60 * 0.5 * duration, abs=1)
    with pytest.raises(InputError, match="repeat"):
        simulate_session(tmp_path / "q", plan=plan + (("flexion", "flexion", True, 2.0),))
