"""No fit uses a sample flagged implausible; label swaps are said per take by `process`."""
import json

import numpy as np

from handcal.calibration.angles.angle_table import AngleTable
from handcal.calibration.pipeline import _left_out_line, _target_table
from handcal.calibration.checks.plausibility import without_flagged


def _table(pip):
    t = np.arange(pip.size) / 60.0
    cols = ("index_mcp_fe", "index_pip_fe", "thumb_ip_fe")
    vals = np.column_stack([np.zeros_like(pip), pip, np.zeros_like(pip)])
    return AngleTable(t, cols, vals)


def test_without_flagged_nans_out_of_range_and_fast_steps():
    pip = np.linspace(0, 60, 120)
    pip[30] = 150.0                                   # outside PIP's -30..130 (and two impossible steps)
    tab, n = without_flagged(_table(pip))
    j = tab.columns.index("index_pip_fe")
    assert np.isnan(tab.values[30, j]) and n[j] >= 1
    assert np.isfinite(np.delete(tab.values[:, j], [29, 30, 31])).all()
    assert n[tab.columns.index("index_mcp_fe")] == 0


def test_the_glove_targets_leave_flagged_samples_out_and_count_them():
    pip = np.linspace(0, 60, 120)
    pip[50:53] = -80.0
    ref = _table(pip)
    left = {}
    target = _target_table(ref, None, {"fingers": "reference", "thumb": "reference"}, left)
    assert np.isnan(target.column("index_pip_fe")[50:53]).all()
    assert left["index_pip_fe"] >= 3 and left["index_mcp_fe"] == 0
    line = _left_out_line(left, [("t", None, target)])
    assert line.startswith("glove fit: ") and "left out" in line and "index_pip_fe" in line
    assert _left_out_line({"index_pip_fe": 0}, [("t", None, target)]) is None


def test_process_says_the_swaps_of_each_take(tmp_path):
    from handcal.calibration.pipeline import process_session
    from handcal.devices.simulator import simulate_session

    sim = simulate_session(tmp_path / "s", seed=2, duration_scale=0.3, label_swaps=2.0)
    truth = json.loads((sim.truth_folder / "geometry.json").read_text())["trials"]
    res = process_session(sim.session_folder)
    said = {n.message.split(":")[0] for n in res.warnings.of_topic("label_swaps")}
    swapped = {name for name, t in truth.items() if t["label_swaps"]}
    assert swapped and said == swapped
    rows = {r[0]: r[-1] for r in res.tables["gaps"]["rows"]}
    assert all(rows[n] for n in swapped) and not any(rows[n] for n in set(rows) - swapped)
