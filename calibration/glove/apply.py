"""Raw glove samples -> joint angles with a calibration (the CLI's ``apply`` and ``stream``).

``apply_calibration(calibration, glove, source)`` -> (AngleTable, out_of_range (n, s) bool):
time_s = glove time - lag_s (the tracker's clock); columns = the calibrated angle of each sensor, in
the order of the calibration's ``glove.sensors`` (degrees), then ``<finger>_dip_fe`` = the subject's DIP-PIP
coupling of the calibrated PIP for every finger whose PIP is calibrated (``dip_coupling``: the curve fitted to
the session's reference angles, else the hand model's coupling, else the paper's Eq. 5 c; clipped to the hand
model's DIP limits); out_of_range[:, j] flags samples
of the j-th calibrated sensor (same order, ``calibrated_sensors(calibration)``) outside the raw range
seen while calibrating (they are still converted).

``CalibrationApplier(calibration, sensors, source)`` is the same made ready once for a glove with these
columns: its models, couplings and a table of every model over the glove's 4096 integer counts are
built in the constructor, so a live block of one or two samples costs a few table look-ups
(``handcal.calibration.live.stream``). ``apply_calibration`` runs through it too: a sample gives the same numbers
whether it comes alone or in a whole file.
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

from handcal.calibration.output.calibration_file import calibration_source
from handcal.core.errors import InputError
from handcal.hand_model.angles import DIP_COUPLING

N_COUNTS = 4096      # the 12-bit A/D: integer counts 0..4095 are looked up, anything else is computed


def dip_coupling(calibration: Mapping, finger: str):
    """(hand_model.DipCoupling, (low, high) DIP limits deg) of one finger: the calibration's fitted
    ``dip_coupling`` curve, else its hand model's coupling (curve or c), else the paper's c; limits from the
    hand model (default -90...180: no clipping)."""
    from handcal.hand_model.coupling import DipCoupling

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
        where = calibration_source(calibration)
        raise InputError(where, f"$.dip_coupling.{finger}: {exc}") from None
    return DipCoupling.proportional(DIP_COUPLING[finger], "paper"), tuple(lim)


def calibrated_sensors(calibration: dict) -> tuple[str, ...]:
    """The calibrated sensors, in the glove's sensor order."""
    order = list(calibration["glove"]["sensors"])
    cal = calibration["sensors"]
    return tuple(sorted(cal, key=lambda s: order.index(s) if s in order else len(order)))


def broken_sensors(calibration: Mapping) -> dict:
    """{sensor: {"angle", "reason"}} of the sensors the calibration lists as broken (`broken_sensors`; {} for
    files made before it existed or without any)."""
    return {s: dict(b) for s, b in (calibration.get("broken_sensors") or {}).items()}


def _check_sensors(calibration, sensors, source):
    cal_source = calibration_source(calibration)
    cal = set(calibration["sensors"])
    skipped = set(calibration.get("skipped_sensors") or {})      # no model: their columns are not read
    for s in sensors:
        if s not in cal and s not in skipped:
            raise InputError(source, f"sensor {s!r} of the glove file is not calibrated in {cal_source} "
                                     f"(expected the sensors {', '.join(calibrated_sensors(calibration))})")
    for s in calibrated_sensors(calibration):
        if s not in sensors:
            raise InputError(source, f"sensor {s!r} calibrated in {cal_source} is missing from the glove file "
                                     f"(it has {', '.join(sensors)})")


class CalibrationApplier:
    """A calibration ready to apply to raw counts (n, len(sensors)) of a glove with columns ``sensors``.

    ``applier(time_s (n,), raw (n, S))`` -> (time_s - lag_s (n,), degrees (n, len(columns)),
    out_of_range (n, len(flag_sensors)) bool). ``columns``: the calibrated angles, then the coupled DIPs;
    ``flag_sensors``: the calibrated sensors in the glove's order. InputError (naming ``source``) when the
    glove's sensors are not the calibration's (a sensor the calibration skipped may be in the glove file:
    its counts are not read).

    Broken sensors (`broken_sensors` of the calibration): their angle is a column of NaN among the calibrated
    ones (glove order), and so is the DIP of a finger whose PIP sensor is broken (after the coupled DIPs);
    ``left_out`` {column: why} names them. No model reads a broken sensor (the calibration file's check).

    A sample whose counts are all integers in 0..4095 is looked up in tables made by the models
    themselves on those counts; any other sample (NaN, fractional, out of the A/D's range) is computed
    by the models. Both give the model's number, element by element.
    """

    def __init__(self, calibration: dict, sensors, source: str = "glove csv"):
        from handcal.calibration.glove.models import model_from_dict

        self.sensors = tuple(sensors)
        _check_sensors(calibration, self.sensors, source)
        self.lag_s = float(calibration["lag_s"])
        self.flag_sensors = calibrated_sensors(calibration)
        col = {s: i for i, s in enumerate(self.sensors)}
        self.models = {}
        for s in self.flag_sensors:
            entry = calibration["sensors"][s]
            self.models[s] = model_from_dict({**entry["model"], "raw_range": entry["raw_range"]})
        self._own = np.array([col[s] for s in self.flag_sensors], dtype=np.intp)
        # neighbour terms of the cross-talk models: (output column, glove column, model, neighbour index)
        self._terms = [(j, col[nb], m, k) for j, (s, m) in enumerate(self.models.items())
                       if m.type_name == "crosstalk" for k, nb in enumerate(m.neighbours)]
        columns = [calibration["sensors"][s]["angle"] for s in self.flag_sensors]
        # broken sensors (`broken_sensors`): their angle is a column of NaN, in the glove's order among the others,
        # so a glove with a broken sensor gives the same columns as a whole one
        order = list(calibration["glove"]["sensors"])
        broken = {s: b for s, b in broken_sensors(calibration).items() if b.get("angle") and b["angle"] not in columns}
        self.left_out: dict[str, str] = {}          # angle column -> why it is NaN
        if broken:
            rank = lambda s: order.index(s) if s in order else len(order)
            both = sorted([*self.flag_sensors, *broken], key=rank)
            columns = [calibration["sensors"][s]["angle"] if s in calibration["sensors"] else broken[s]["angle"]
                       for s in both]
            self._place = np.array([both.index(s) for s in self.flag_sensors], dtype=np.intp)
            for s, b in broken.items():
                self.left_out[b["angle"]] = f"sensor {s} is broken: {b.get('reason') or 'broken'}"
        else:
            self._place = None
        pips = {calibration["sensors"][s]["angle"]: j for j, s in enumerate(self.flag_sensors)}
        # (PIP column among the models' outputs, DipCoupling, (lo, hi) deg); None: the PIP sensor is broken (NaN)
        self._dips = []
        self._n_sensor_columns = len(columns)
        for finger in DIP_COUPLING:
            pip, dip = f"{finger}_pip_fe", f"{finger}_dip_fe"
            if dip in columns:
                continue
            if pip in pips:
                curve, lim = dip_coupling(calibration, finger)
                self._dips.append((pips[pip], curve, lim))
                columns.append(dip)
            elif pip in self.left_out:
                self._dips.append(None)
                columns.append(dip)
                self.left_out[dip] = f"inferred from {pip}: {self.left_out[pip]}"
        self.columns = tuple(columns)
        self._used = np.unique(np.concatenate([self._own, [c for _, c, _, _ in self._terms]])).astype(np.intp)
        self._tables()

    # -- the models, once over every count
    def _base(self, model):
        return model.base_ if model.type_name == "crosstalk" else model

    def _tables(self):
        counts = np.arange(N_COUNTS, dtype=float)
        own = [self._base(m).predict(counts) for m in self.models.values()]
        self._own_deg = np.array([a for a, _ in own]).reshape(len(own), N_COUNTS)
        self._own_out = np.array([f for _, f in own], dtype=bool).reshape(len(own), N_COUNTS)
        terms = [m.neighbour_term(k, counts) for _, _, m, k in self._terms]
        self._term_deg = [a for a, _ in terms]
        self._term_out = [f for _, f in terms]
        self._rows = np.arange(len(own), dtype=np.intp)

    # -- per sample
    def _computed(self, raw):
        """The models on raw (n, S) counts, any values -> (deg (n, n_cal), out (n, n_cal))."""
        deg = np.empty((raw.shape[0], len(self.models)))
        out = np.empty(deg.shape, dtype=bool)
        for j, m in enumerate(self.models.values()):
            deg[:, j], out[:, j] = self._base(m).predict(raw[:, self._own[j]])
        for j, c, m, k in self._terms:
            term, flag = m.neighbour_term(k, raw[:, c])
            deg[:, j] = deg[:, j] + term
            out[:, j] |= flag
        return deg, out

    def _looked_up(self, idx):
        """The same on integer counts idx (n, S) in 0..4095."""
        own = idx[:, self._own]
        deg = self._own_deg[self._rows, own]
        out = self._own_out[self._rows, own]
        for (j, c, _, _), td, tf in zip(self._terms, self._term_deg, self._term_out):
            deg[:, j] = deg[:, j] + td[idx[:, c]]
            out[:, j] |= tf[idx[:, c]]
        return deg, out

    def sensor_angles(self, raw):
        """raw (n, S) counts -> (deg (n, len(flag_sensors)), out_of_range (n, len(flag_sensors)) bool)."""
        raw = np.asarray(raw, dtype=float).reshape(-1, len(self.sensors))
        used = raw[:, self._used]
        with np.errstate(invalid="ignore"):
            exact = (used >= 0) & (used < N_COUNTS) & (used == np.floor(used))
        if exact.all():
            return self._looked_up(raw.astype(np.intp))
        rows = exact.all(axis=1)
        idx = np.where(np.isfinite(raw) & (raw >= 0) & (raw < N_COUNTS), raw, 0).astype(np.intp)
        deg, out = self._looked_up(idx)
        other = ~rows
        deg[other], out[other] = self._computed(raw[other])
        return deg, out

    def __call__(self, time_s, raw):
        time_s = np.asarray(time_s, dtype=float).reshape(-1)
        deg, out = self.sensor_angles(raw)
        n = deg.shape[0]
        dips = [np.full((n, 1), np.nan) if d is None else
                np.clip(np.rad2deg(d[1](np.deg2rad(deg[:, d[0]]))), d[2][0], d[2][1])[:, None] for d in self._dips]
        if self._place is not None:          # broken sensors: NaN columns among the calibrated ones
            full = np.full((n, self._n_sensor_columns), np.nan)
            full[:, self._place] = deg
            deg = full
        if dips:
            deg = np.hstack([deg, *dips])
        return time_s - self.lag_s, deg, out


def left_out_columns(calibration: dict) -> dict:
    """{why: [angle columns]} of the columns `apply` leaves NaN because their sensor is broken (one entry per
    broken sensor: its angle, and the DIP inferred from it)."""
    out: dict = {}
    for s, b in broken_sensors(calibration).items():
        angle = b.get("angle")
        if not angle:
            continue
        why = f"sensor {s} is broken ({b.get('reason') or 'broken_sensors'})"
        cols = out.setdefault(why, [angle])
        if angle.endswith("_pip_fe") and not any(e.get("angle") == angle.replace("_pip_fe", "_dip_fe")
                                                 for e in calibration["sensors"].values()):
            cols.append(angle.replace("_pip_fe", "_dip_fe"))
    return out


def glove_angles(calibration: dict, glove, source: str = "glove csv"):
    """-> (time_s (n,) tracker clock, {sensor: angle (n,) deg}, {sensor: out_of_range (n,)})."""
    applier = CalibrationApplier(calibration, glove.sensors, source)
    deg, out = applier.sensor_angles(glove.raw)
    names = applier.flag_sensors
    return (glove.time_s - applier.lag_s, {s: deg[:, j] for j, s in enumerate(names)},
            {s: out[:, j] for j, s in enumerate(names)})


def apply_calibration(calibration: dict, glove, source: str = "glove csv"):
    """-> (AngleTable on the tracker clock, out_of_range (n, len(calibrated_sensors)) bool)."""
    from handcal.calibration.angles.angle_table import AngleTable

    applier = CalibrationApplier(calibration, glove.sensors, source)
    time_s, values, out = applier(glove.time_s, glove.raw)
    table = AngleTable(time_s=time_s, columns=applier.columns, values=values,
                       filled_fraction=np.zeros(len(applier.columns)))
    return table, out
