"""OpenSim's own inverse kinematics on an exported model (tests and benchmarks/opensim_ik.py; needs `opensim`).

    time_s, angles = opensim_ik(model.osim, trial.trc, out_dir, start_s=0, end_s=4)   # angles {coordinate: deg}
    rms = angle_rms(angles, time_s, table, columns)                                   # deg, over the columns
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np


def require_opensim():
    """The opensim module; the test skips without it, except where CI (or HANDCAL_REQUIRE_OPENSIM) says it
    must be there (`.ci/setup.sh test` installs it)."""
    import pytest

    if os.environ.get("CI") or os.environ.get("HANDCAL_REQUIRE_OPENSIM"):
        import opensim
    else:
        opensim = pytest.importorskip("opensim")
    _quiet(opensim)
    return opensim


def _quiet(osim) -> None:
    """No opensim.log in the working folder (OpenSim writes one there by default), errors only."""
    osim.Logger.removeFileSink()
    osim.Logger.setLevelString("error")


def opensim_ik(model_path, trc_path, out_dir, start_s: float = 0.0, end_s: float = 1e9):
    """opensim.InverseKinematicsTool on the TRC with every model marker weighted 1 -> (time (N,) s,
    {coordinate: (N,) deg for rotational, m for translational})."""
    import opensim as osim

    _quiet(osim)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    model = osim.Model(str(model_path))
    tool = osim.InverseKinematicsTool()
    tool.setModel(model)
    tool.setMarkerDataFileName(str(trc_path))
    tasks = osim.IKTaskSet()
    markers = model.getMarkerSet()
    for i in range(markers.getSize()):
        task = osim.IKMarkerTask()
        task.setName(markers.get(i).getName())
        task.setWeight(1.0)
        task.setApply(True)
        tasks.cloneAndAppend(task)
    tool.set_IKTaskSet(tasks)
    tool.setStartTime(float(start_s))
    tool.setEndTime(float(end_s))
    out = out_dir / (Path(trc_path).stem + "_ik.mot")
    tool.setOutputMotionFileName(str(out))
    tool.set_report_errors(False)
    tool.setResultsDir(str(out_dir))
    if not tool.run():
        raise RuntimeError(f"OpenSim IK failed on {trc_path}")
    table = osim.TimeSeriesTable(str(out))
    labels = list(table.getColumnLabels())
    values = table.getMatrix().to_numpy()
    return np.array(table.getIndependentColumn()), {c: values[:, j] for j, c in enumerate(labels)}


def angle_rms(angles: dict, time_s, table, columns) -> float:
    """RMS (deg) over `columns` of OpenSim's angles minus an AngleTable's (sampled at OpenSim's times; frames
    where either is NaN left out)."""
    errs = []
    for c in columns:
        ref = np.interp(time_s, table.time_s, table.column(c), left=np.nan, right=np.nan)
        errs.append(angles[c] - ref)
    e = np.concatenate(errs)
    return float(np.sqrt(np.nanmean(e ** 2)))
