"""Raw glove samples -> joint angles with a calibration (the CLI's ``apply``).

``apply_calibration(calibration, glove, source)`` -> (AngleTable, out_of_range (n, s) bool):
time_s = glove time - lag_s (the tracker's clock); columns = the calibrated angle of each sensor, in
the order of the calibration's ``glove.sensors`` (degrees), then ``<finger>_dip_fe`` = the subject's DIP-PIP
coupling of the calibrated PIP for every finger whose PIP is calibrated (``dip_coupling``: the curve fitted to
the session's reference angles, else the hand model's coupling, else the paper's Eq. 5 c; clipped to the hand
model's DIP limits); out_of_range[:, j] flags samples
of the j-th calibrated sensor (same order, ``calibrated_sensors(calibration)``) outside the raw range
seen while calibrating (they are still converted).
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

from devices.errors import InputError
from hand_model.angles import DIP_COUPLING


def dip_coupling(calibration: Mapping, finger: str):
    """(hand_model.DipCoupling, (low, high) DIP limits deg) of one finger: the calibration's fitted
    ``dip_coupling`` curve, else its hand model's coupling (curve or c), else the paper's c; limits from the
    hand model (default -90...180: no clipping)."""
    from hand_model.coupling import DipCoupling

    hm = calibration.get("hand_model") or {}
    lim = (hm.get("limits") or {}).get("finger", {}).get("dip", (-90.0, 180.0))
    entry = (calibration.get("dip_coupling") or {}).get(finger) or {}
    g = (hm.get("fingers") or {}).get(finger) or {}
    try:
        if entry.get("curve"):
            return DipCoupling.from_dict(entry["curve"]), tuple(lim)
        if g.get("coupling_curve"):
            return DipCoupling.from_dict(g["coupling_curve"]), tuple(lim)
        if "coupling" in g:
            return DipCoupling.proportional(float(g["coupling"])), tuple(lim)
    except ValueError as exc:
        where = getattr(calibration, "source", "calibration")
        raise InputError(where, f"$.dip_coupling.{finger}: {exc}") from None
    return DipCoupling.proportional(DIP_COUPLING[finger], "paper"), tuple(lim)


def calibrated_sensors(calibration: dict) -> tuple[str, ...]:
    """The calibrated sensors, in the glove's sensor order."""
    order = list(calibration["glove"]["sensors"])
    cal = calibration["sensors"]
    return tuple(sorted(cal, key=lambda s: order.index(s) if s in order else len(order)))


def _check_sensors(calibration, glove, source):
    cal_source = getattr(calibration, "source", "calibration")
    cal = set(calibration["sensors"])
    for s in glove.sensors:
        if s not in cal:
            raise InputError(source, f"sensor {s!r} of the glove file is not calibrated in {cal_source} "
                                     f"(expected the sensors {', '.join(calibrated_sensors(calibration))})")
    for s in calibrated_sensors(calibration):
        if s not in glove.sensors:
            raise InputError(source, f"sensor {s!r} calibrated in {cal_source} is missing from the glove file "
                                     f"(it has {', '.join(glove.sensors)})")


def glove_angles(calibration: dict, glove, source: str = "glove csv"):
    """-> (time_s (n,) tracker clock, {sensor: angle (n,) deg}, {sensor: out_of_range (n,)})."""
    from calibration.glove_models import model_from_dict

    _check_sensors(calibration, glove, source)
    angles, flags = {}, {}
    for s in calibrated_sensors(calibration):
        entry = calibration["sensors"][s]
        model = model_from_dict({**entry["model"], "raw_range": entry["raw_range"]})
        if model.type_name == "crosstalk":
            ang, flag = model.predict(glove.raw, sensors=glove.sensors, own=s)
        else:
            ang, flag = model.predict(glove.column(s))
        angles[s], flags[s] = ang, flag
    return glove.time_s - float(calibration["lag_s"]), angles, flags


def apply_calibration(calibration: dict, glove, source: str = "glove csv", dip: bool = True):
    """-> (AngleTable on the tracker clock, out_of_range (n, len(calibrated_sensors)) bool)."""
    from calibration.angle_table import AngleTable

    time_s, angles, flags = glove_angles(calibration, glove, source)
    sensors = calibrated_sensors(calibration)
    columns = [calibration["sensors"][s]["angle"] for s in sensors]
    values = [angles[s] for s in sensors]
    if dip:
        for finger in DIP_COUPLING:
            pip = f"{finger}_pip_fe"
            if pip in columns and f"{finger}_dip_fe" not in columns:
                curve, (lo, hi) = dip_coupling(calibration, finger)
                p = values[columns.index(pip)]
                columns.append(f"{finger}_dip_fe")
                values.append(np.clip(np.rad2deg(curve(np.deg2rad(p))), lo, hi))
    n = glove.n_samples
    vals = np.column_stack(values) if values else np.zeros((n, 0))
    table = AngleTable(time_s=time_s, columns=tuple(columns), values=vals,
                       filled_fraction=np.zeros(len(columns)))
    out = np.column_stack([flags[s] for s in sensors]) if sensors else np.zeros((n, 0), bool)
    return table, out
