"""Publishing on Lab Streaming Layer: the `JointAngles` outlet of `handcal stream`, and a marker
outlet in the tracker bridges' layout (for the fake tracker that tests and demos use).

    JointAnglesOutlet(name, columns, rate_hz, source_id, meta)   .push(t_lsl (k,), degrees (k, n))
    marker_stream_info(name, labels, rate_hz, source_id, unit="mm")   a pylsl.StreamInfo
    MarkerOutlet(source, name, source_id, unit="mm")              a sink: every block of a marker
                                                                  StreamSource goes out as it comes

Time stamps pushed are LSL seconds (`handcal.devices.live.lsl_clock`). Channels are double64 for joint angles
(the numbers `handcal apply` writes, unrounded) and float32 for markers (as the bridges send them).
"""
from __future__ import annotations

from typing import Mapping

import numpy as np

from handcal.core.options import check_choice
from handcal.devices.live.lsl_clock import clock_map, import_pylsl
from handcal.core.units import UNIT_TO_MM

JOINT_ANGLES_TYPE = "JointAngles"
MOCAP_TYPE = "MoCap"
UNIT_NAMES = {"mm": "millimeters", "cm": "centimeters", "m": "meters"}


def append_tree(elem, mapping: Mapping) -> None:
    """Append `mapping` under an LSL XML element: nested mappings become children, the rest text."""
    for key, value in mapping.items():
        if isinstance(value, Mapping):
            append_tree(elem.append_child(str(key)), value)
        elif value is not None:
            elem.append_child_value(str(key), str(value))


class JointAnglesOutlet:
    """An LSL outlet of type `JointAngles`: one double64 channel per angle, label = angle name,
    unit degrees; `meta` (nested mapping, e.g. subject and calibration) goes into the description."""

    def __init__(self, name: str, columns, rate_hz: float, source_id: str, meta: Mapping | None = None):
        pylsl = import_pylsl()
        self.columns = tuple(columns)
        self.name = name
        info = pylsl.StreamInfo(name, JOINT_ANGLES_TYPE, len(self.columns), float(rate_hz), pylsl.cf_double64,
                                source_id)
        chans = info.desc().append_child("channels")
        for col in self.columns:
            ch = chans.append_child("channel")
            ch.append_child_value("label", col)
            ch.append_child_value("unit", "degrees")
            ch.append_child_value("type", "JointAngle")
        append_tree(info.desc(), meta or {})
        self.info = info
        self._outlet = pylsl.StreamOutlet(info, chunk_size=0, max_buffered=360)

    def push(self, t_lsl, values) -> None:
        """k samples: t_lsl (k,) LSL seconds, values (k, n_columns) degrees (NaN allowed)."""
        t = np.asarray(t_lsl, dtype=np.float64).reshape(-1)
        if t.size == 0:
            return
        v = np.ascontiguousarray(values, dtype=np.float64).reshape(t.size, len(self.columns))
        self._outlet.push_chunk(v, t.tolist())

    def have_consumers(self) -> bool:
        return bool(self._outlet.have_consumers())

    def wait_for_consumers(self, timeout: float) -> bool:
        return bool(self._outlet.wait_for_consumers(timeout))

    def close(self) -> None:
        self._outlet = None


def marker_stream_info(name: str, labels, rate_hz: float, source_id: str, unit: str = "mm", meta=None):
    """A `MoCap` StreamInfo of 3·n float32 channels laid out as the bridges do: per marker channels
    `<label>_X`, `_Y`, `_Z` with `marker`, `type` (PositionX...) and `unit`."""
    pylsl = import_pylsl()
    check_choice(unit, UNIT_NAMES, what="unit ")
    info = pylsl.StreamInfo(name, MOCAP_TYPE, 3 * len(labels), float(rate_hz), pylsl.cf_float32, source_id)
    chans = info.desc().append_child("channels")
    for lab in labels:
        for axis in "XYZ":
            ch = chans.append_child("channel")
            ch.append_child_value("label", f"{lab}_{axis}")
            ch.append_child_value("marker", lab)
            ch.append_child_value("type", f"Position{axis}")
            ch.append_child_value("unit", UNIT_NAMES[unit])
    append_tree(info.desc(), meta or {"acquisition": {"manufacturer": "handcal", "model": "simulated tracker"}})
    return info


class MarkerOutlet:
    """Publish a marker StreamSource on LSL (attach as a sink): every block (k, n, 3) mm goes out in
    `unit`, NaN for missing, stamped with the source's time stamps on the LSL clock."""

    def __init__(self, source, name: str, source_id: str, unit: str = "mm", labels=None):
        pylsl = import_pylsl()
        self.labels = tuple(labels) if labels is not None else tuple(source.names)
        self.info = marker_stream_info(name, self.labels, source.rate_hz, source_id, unit)
        self._outlet = pylsl.StreamOutlet(self.info)
        self._scale = 1.0 / UNIT_TO_MM[unit]
        self._map = clock_map()
        self.pushed = 0

    def __call__(self, t, points) -> None:
        k = len(t)
        values = np.asarray(points, dtype=np.float64).reshape(k, -1) * self._scale
        self._outlet.push_chunk(values.astype(np.float32), self._map.to_lsl(t).tolist())
        self.pushed += k

    def close(self) -> None:
        """Take the outlet off the network now (liblsl destroys it), not whenever it is collected."""
        self._outlet = None

    def have_consumers(self) -> bool:
        return bool(self._outlet.have_consumers())

    def wait_for_consumers(self, timeout: float) -> bool:
        return bool(self._outlet.wait_for_consumers(timeout))
