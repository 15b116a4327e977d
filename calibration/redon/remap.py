"""A calibration's sensor models carried to a new donning of the glove, their curve shapes kept.

A donning moves sensor j's counts by an affine map and its angle by a constant (`docs/redon.md`): the counts R'
of the new donning read as the counts  R = a_j + b_j R'  of the donning the models were fitted on (b_j > 0), and
the model's angle is shifted by c_j degrees. `remap_entry(entry, maps, own)` gives the calibration-file sensor
entry whose model computes exactly  model_old(a + b R') + c  on the new counts, in the model's own type
(loglinear, spline, crosstalk: its neighbours' counts mapped with their own maps), so `apply` and `stream`
read it unchanged. maps: sensor -> (a, b, c).
"""
from __future__ import annotations

import copy
import math
from typing import Mapping


def _range(r, a, b):
    lo, hi = (float(r[0]) - a) / b, (float(r[1]) - a) / b
    return [lo, hi]


def _loglinear(p: dict, a: float, b: float, c: float) -> dict:
    k1, k2, k3, k4 = (float(p[k]) for k in ("k1", "k2", "k3", "k4"))
    out = dict(p)
    out["k1"] = k1 + c + k2 * a + (k3 * math.log(b) if k3 != 0.0 else 0.0)
    out["k2"] = k2 * b
    out["k4"] = (k4 - a) / b
    return out


def _monotone(p: dict, a: float, b: float, c: float) -> dict:
    out = dict(p)
    out["knots_raw"] = [(float(x) - a) / b for x in p["knots_raw"]]
    out["knots_angle"] = [float(y) + c for y in p["knots_angle"]]
    out["slope_low"], out["slope_high"] = float(p["slope_low"]) * b, float(p["slope_high"]) * b
    return out


def remap_model(model: dict, raw_range, maps: Mapping, own: str) -> tuple[dict, list]:
    """(model dict {"type", "params", "notes"}, raw_range) of one sensor `own` -> the same for the new donning."""
    a, b, c = (float(v) for v in maps[own])
    if not b > 0:
        raise ValueError(f"{own}: gain map {b!r} (expected > 0)")
    t = model["type"]
    out = copy.deepcopy(model)
    if t == "loglinear":
        out["params"] = _loglinear(model["params"], a, b, c)
    elif t == "spline":
        out["params"] = _monotone(model["params"], a, b, c)
    elif t == "crosstalk":
        p = copy.deepcopy(model["params"])
        base = p["base"]
        p["base"] = {**base, "raw_range": _range(base["raw_range"], a, b)}
        if base["type"] == "loglinear":
            p["base"]["params"] = _loglinear(base["params"], a, b, c)
        elif base["type"] == "spline":
            p["base"]["params"] = _monotone(base["params"], a, b, c)
        else:
            raise ValueError(f"{own}: crosstalk base of type {base['type']!r}")
        # coef (R_j - center_j) / scale_j with R_j = a_j + b_j R'_j  ==  coef (R'_j - center'_j) / scale'_j
        for j, nb in enumerate(p["neighbours"]):
            aj, bj, _ = (float(v) for v in maps.get(nb, (0.0, 1.0, 0.0)))
            p["center"][j] = (float(p["center"][j]) - aj) / bj
            p["scale"][j] = float(p["scale"][j]) / bj
            p["neighbour_ranges"][j] = _range(p["neighbour_ranges"][j], aj, bj)
        out["params"] = p
    else:
        raise ValueError(f"{own}: model type {t!r} cannot be carried to a new donning")
    return out, _range(raw_range, a, b)


def remap_entry(entry: dict, maps: Mapping, own: str) -> dict:
    """A calibration file's `sensors[own]` entry for the new donning (its validation figures, which belonged to
    the earlier donning, are dropped: null)."""
    model, rr = remap_model(entry["model"], entry["raw_range"], maps, own)
    return {**copy.deepcopy(entry), "model": model, "raw_range": rr, "validation": None}


def old_counts(maps: Mapping, sensor: str, new_counts):
    """The counts of the earlier donning that new counts read as (a + b R')."""
    a, b, _ = maps[sensor]
    return a + b * new_counts


def new_counts(maps: Mapping, sensor: str, old):
    """The inverse: counts of the new donning at which the earlier donning read `old`."""
    a, b, _ = maps[sensor]
    return (old - a) / b
