"""The glove's sensor order as found at the glove check: `glove.sensor_map` (`docs/glove-5dt.md`).

A sensor map says, for a name a value is read under, the sensor that value really comes from (a
permutation of the glove's sensor names; names it leaves out are what they say). The glove source
applies it to every block it emits (`handcal.devices.live.sources.StreamSource.set_sensor_map`), so the ring buffer,
the recorded `<take>.glove.csv` and every consumer see the corrected columns:

    order = sensor_order(mapping, names)         # (n,) int: corrected[:, j] = read[:, order[j]]
    corrected = read[:, order]
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

from handcal.core.errors import InputError


def check_sensor_map(mapping, sensors, where: str = "glove.sensor_map") -> dict[str, str]:
    """`mapping` (read name -> real sensor) validated against the glove's `sensors`: both sides sensor names,
    every name once on each side (a reordering). Identity entries are dropped. InputError naming the entry."""
    if mapping is None:
        return {}
    if not isinstance(mapping, Mapping):
        raise InputError(where, f"{type(mapping).__name__} (expected an object: name read under -> real sensor)")
    sensors = tuple(sensors)
    for k, v in mapping.items():
        for side, name in (("name", k), ("sensor", v)):
            if not isinstance(name, str) or name not in sensors:
                raise InputError(f"{where}.{k}", f"{side} {name!r} is not one of the glove's sensors")
    if sorted(mapping) != sorted(mapping.values()):
        raise InputError(where, "is not a reordering (every sensor named once on each side)")
    return {str(k): str(v) for k, v in mapping.items() if k != v}


def sensor_order(mapping, sensors) -> np.ndarray:
    """(n,) int column indices: the corrected column of sensor j is the read column order[j]."""
    sensors = tuple(sensors)
    m = check_sensor_map(mapping, sensors)
    order = np.arange(len(sensors))
    for read, real in m.items():
        order[sensors.index(real)] = sensors.index(read)
    return order


def compose(first: Mapping, then: Mapping, sensors) -> dict[str, str]:
    """The single map equal to applying `first`, then `then` to the corrected columns (as `sensor_order`)."""
    sensors = tuple(sensors)
    o1, o2 = sensor_order(first, sensors), sensor_order(then, sensors)
    order = o1[o2]
    return {sensors[order[j]]: sensors[j] for j in range(len(sensors)) if order[j] != j}


def invert(mapping: Mapping) -> dict[str, str]:
    """The map that undoes `mapping`."""
    return {v: k for k, v in mapping.items()}


def use_calibration_order(source, calibration_glove: Mapping | None) -> bool:
    """A live glove that reads the hardware's order (`StreamSource.reads_hardware_order`, the 5DT over USB)
    takes the order a calibration was made in (its `glove.sensor_map`), so its models see the columns they
    were fitted on; a replay or a simulated glove is left as it is. True if the source's order changed."""
    if not source.reads_hardware_order:
        return False
    wanted = check_sensor_map((calibration_glove or {}).get("sensor_map") or {}, source.names)
    if wanted == source.sensor_map:
        return False
    source.set_sensor_map(wanted)
    return True
