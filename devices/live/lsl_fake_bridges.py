"""Fakes of the vendors' LSL tracker bridges: each outlet laid out as that bridge's public source builds it.

Written from the bridges' published source and documentation (`docs/devices.md` has the table), not
from their code. Used by the fake tracker (`python -m handcal.devices.live.lsl_fake_tracker --bridge NAME`) and the
tests; nothing here runs in a lab.

    BRIDGES                                         names: qualisys, optitrack, phasespace, vicon
    FakeBridge(bridge, labels, rate_hz, ...)        .infos() -> [pylsl.StreamInfo] (the outlets it makes)
                                                    .samples(points_mm) -> [(k, channels) per outlet]

points_mm (k, n, 3) mm, NaN where the tracker lost the marker; each bridge then sends what it sends:

| bridge | stream | a marker's channels | units | a lost marker |
|---|---|---|---|---|
| qualisys | `Qualisys`, `Mocap`, float32, nominal 0 | `<m>_X/_Y/_Z` (marker, type PositionX, unit meters) | m, 6 digits | NaN |
| optitrack | `OptiTrack`, `Mocap`, float32, nominal = config fps (240) | `<m>_X/_Y/_Z`, per marker set, `all` repeating them | m | 0, 0, 0 |
| phasespace | `PhaseSpace`, `Mocap`, float32, OWL rate | `<m>_X/_Y/_Z` + `<m>_Conf` (type Confidence); default `Marker<id>` | m | last position, _Conf -1 |
| vicon | `ViconMarkers`, `MoCap`, double64, Vicon rate | `<subject>:<m>:X/Y/Z` (mm) + `:Valid` (bool) | mm | NaN, Valid 0 |

Besides the markers: Qualisys 6-DOF bodies (`<body>_X/_Y/_Z` + Euler `_R/_P/_H` degrees, `object`
child); OptiTrack and PhaseSpace rigid bodies (8 channels: position, quaternion `_A.._D`, `_Conf`);
PhaseSpace's last channel `TriggerTTL`; Vicon's segments in a second stream `ViconSegments` (7 per
segment: `<subject>:<segment>:X/Y/Z` mm, `QX/QY/QZ/QW` quaternion), no markers.
"""
from __future__ import annotations

import numpy as np

from handcal.core.options import check_choice
from handcal.devices.live.lsl_clock import import_pylsl

BRIDGES = ("qualisys", "optitrack", "phasespace", "vicon")
BODY = "Hand"                   # the one rigid body / segment each fake sends besides the markers
BODY_MARKERS = ("CAP", "MCP2", "MCP5")   # its position: the mean of these (if present)


def _channel(chans, **values) -> None:
    ch = chans.append_child("channel")
    for key, value in values.items():
        ch.append_child_value(key, value)


class FakeBridge:
    """One bridge's outlet(s) for `labels` (marker names as the lab's marker set calls them).

    nominal_rate_hz: what the stream says (None: the bridge's own choice for `rate_hz`, the rate
    frames come at: Qualisys 0, OptiTrack its shipped config value 240, the others `rate_hz`).
    all_set (OptiTrack): Motive also sends the marker set `all`, repeating the markers' names.
    set_prefix (OptiTrack): marker names come as `<set>_<marker>` (whether Motive prefixes them is
    unconfirmed; the bridge itself takes the names as they come).
    default_names (PhaseSpace): markers named `Marker<id>` (no names typed into the bridge).
    """

    def __init__(self, bridge: str, labels, rate_hz: float, source_id: str, *, nominal_rate_hz: float | None = None,
                 all_set: bool = True, default_names: bool = False, subject: str = "Hand01",
                 name: str | None = None, set_prefix: bool = False):
        check_choice(bridge, BRIDGES, what="bridge ")
        self.bridge = bridge
        self.labels = tuple(f"Marker{i}" for i in range(len(labels))) if default_names else tuple(labels)
        self.rate_hz = float(rate_hz)
        self.source_id = source_id
        default_nominal = {"qualisys": 0.0, "optitrack": 240.0}.get(bridge, self.rate_hz)
        self.nominal_rate_hz = float(default_nominal if nominal_rate_hz is None else nominal_rate_hz)
        self.all_set = bool(all_set)
        self.set_prefix = bool(set_prefix)
        self.subject = subject
        self.name = name or {"qualisys": "Qualisys", "optitrack": "OptiTrack", "phasespace": "PhaseSpace",
                             "vicon": "ViconMarkers"}[bridge]
        self._body_idx = [i for i, lab in enumerate(labels) if lab in BODY_MARKERS] or [0]
        self._last = None                # PhaseSpace: the last position of every marker (m)

    # ------------------------------------------------------------ layout
    def infos(self) -> list:
        """The StreamInfo of every outlet the bridge makes (Vicon: markers, then segments)."""
        return getattr(self, f"_info_{self.bridge}")()

    def _info_qualisys(self):
        pylsl = import_pylsl()
        info = pylsl.StreamInfo(self.name, "Mocap", 3 * len(self.labels) + 6, self.nominal_rate_hz,
                                pylsl.cf_float32, self.source_id)
        chans = info.desc().append_child("channels")
        setup = info.desc().append_child("setup")
        markers = setup.append_child("markers")
        objects = setup.append_child("objects")
        for m in self.labels:
            markers.append_child("marker").append_child_value("label", m)
            for a in "XYZ":
                _channel(chans, label=f"{m}_{a}", marker=m, type=f"Position{a}", unit="meters")
        obj = objects.append_child("object")
        obj.append_child_value("class", "Rigid")
        obj.append_child_value("label", BODY)
        for a in "XYZ":
            _channel(chans, label=f"{BODY}_{a}", object=BODY, type=f"Position{a}", unit="meters")
        for a in "RPH":                  # QTM's default Euler order: roll, pitch, yaw (heading)
            _channel(chans, label=f"{BODY}_{a}", object=BODY, type=f"Orientation{a}", unit="degrees")
        info.desc().append_child("acquisition").append_child_value("manufacturer", "Qualisys")
        return [info]

    def _optitrack_markers(self):
        sets = ("hand",) + (("all",) if self.all_set else ())
        return tuple(f"{st}_{m}" if self.set_prefix else m for st in sets for m in self.labels)

    def _info_optitrack(self):
        pylsl = import_pylsl()
        mrk = self._optitrack_markers()
        info = pylsl.StreamInfo(self.name, "Mocap", 3 * len(mrk) + 8, self.nominal_rate_hz, pylsl.cf_float32,
                                self.source_id)
        objs = info.desc().append_child("setup").append_child("objects")
        for set_name in ("hand",) + (("all",) if self.all_set else ()):
            obj = objs.append_child("object")
            obj.append_child_value("label", set_name)
            obj.append_child_value("class", "MarkerSet")
        chans = info.desc().append_child("channels")
        for m in mrk:
            for a in "XYZ":
                _channel(chans, label=f"{m}_{a}", marker=m, type=f"Position{a}", unit="meters")
        self._rigid_channels(chans)
        info.desc().append_child("acquisition").append_child_value("manufacturer", "NaturalPoint")
        return [info]

    @staticmethod
    def _rigid_channels(chans) -> None:
        for a in "XYZ":
            _channel(chans, label=f"{BODY}_{a}", object=BODY, type=f"Position{a}", unit="meters")
        for a in "ABCD":
            _channel(chans, label=f"{BODY}_{a}", object=BODY, type=f"Orientation{a}", unit="quaternion")
        _channel(chans, label=f"{BODY}_Conf", object=BODY, type="Confidence")

    def _info_phasespace(self):
        pylsl = import_pylsl()
        info = pylsl.StreamInfo(self.name, "Mocap", 4 * len(self.labels) + 8 + 1, self.nominal_rate_hz,
                                pylsl.cf_float32, self.source_id)
        mrks = info.desc().append_child("setup").append_child("markers")
        for i, m in enumerate(self.labels):
            mk = mrks.append_child("marker")
            mk.append_child_value("label", m)
            mk.append_child_value("id", str(i))
        chans = info.desc().append_child("channels")
        for m in self.labels:
            for a in "XYZ":
                _channel(chans, label=f"{m}_{a}", marker=m, type=f"Position{a}", unit="meters")
            _channel(chans, label=f"{m}_Conf", marker=m, type="Confidence")
        self._rigid_channels(chans)
        _channel(chans, label="TriggerTTL", type="Trigger", unit="boolean")
        info.desc().append_child("acquisition").append_child_value("manufacturer", "PhaseSpace")
        return [info]

    def _info_vicon(self):
        pylsl = import_pylsl()
        out = []
        for kind, width in (("markers", 4), ("segments", 7)):
            names = self.labels if kind == "markers" else (BODY,)
            info = pylsl.StreamInfo(self.name if kind == "markers" else "ViconSegments", "MoCap",
                                    width * len(names), self.nominal_rate_hz, pylsl.cf_double64,
                                    f"vicon_{kind}_{self.source_id}")
            chans = info.desc().append_child("channels")
            for m in names:
                for a in "XYZ":
                    _channel(chans, label=f"{self.subject}:{m}:{a}", unit="mm")
                if kind == "markers":
                    _channel(chans, label=f"{self.subject}:{m}:Valid", unit="bool")
                else:
                    for q in ("QX", "QY", "QZ", "QW"):
                        _channel(chans, label=f"{self.subject}:{m}:{q}", unit="quaternion")
            acq = info.desc().append_child("acquisition")
            acq.append_child_value("device", "Vicon")
            acq.append_child_value("nominal_srate", f"{self.nominal_rate_hz:.6f}")
            out.append(info)
        return out

    # ------------------------------------------------------------ samples
    def samples(self, points_mm) -> list[np.ndarray]:
        """Frames (k, n, 3) mm (NaN = lost) -> the values each outlet sends, (k, channel_count) each."""
        p = np.asarray(points_mm, dtype=np.float64)
        lost = np.isnan(p).any(axis=2)
        body = np.nanmean(p[:, self._body_idx], axis=1) if len(p) else np.zeros((0, 3))
        return getattr(self, f"_samples_{self.bridge}")(p, lost, body)

    def _samples_qualisys(self, p, lost, body):
        k = len(p)
        m = np.round(p / 1000.0, 6)                  # QTM's mm -> m, 6 digits; a lost marker is NaN
        m[lost] = np.nan
        euler = np.zeros((k, 3))
        return [np.hstack([m.reshape(k, -1), np.round(body / 1000.0, 6), euler])]

    def _samples_optitrack(self, p, lost, body):
        k = len(p)
        m = p / 1000.0
        m[lost] = 0.0                                # NatNet leaves a lost marker at the origin
        mk = m.reshape(k, -1)
        parts = [mk, mk] if self.all_set else [mk]
        rigid = np.hstack([body / 1000.0, np.tile([0.0, 0.0, 0.0, 1.0], (k, 1)), np.full((k, 1), 0.0005)])
        return [np.hstack(parts + [rigid])]

    def _samples_phasespace(self, p, lost, body):
        k, n = p.shape[:2]
        m = p / 1000.0
        out = np.empty((k, n, 4))
        last = self._last if self._last is not None else np.zeros((n, 3))
        seen = np.where(lost, -1, np.arange(k)[:, None])
        seen = np.maximum.accumulate(seen, axis=0)      # the frame each marker was last seen in (-1: before)
        held = np.take_along_axis(m, np.maximum(seen, 0)[:, :, None], axis=0)
        out[:, :, :3] = np.where((seen < 0)[:, :, None], last[None], held)
        last = out[-1, :, :3] if k else last
        self._last = last
        out[:, :, 3] = np.where(lost, -1.0, 1.0)
        rigid = np.hstack([body / 1000.0, np.tile([1.0, 0.0, 0.0, 0.0], (k, 1)), np.ones((k, 1))])
        return [np.hstack([out.reshape(k, -1), rigid, np.zeros((k, 1))])]

    def _samples_vicon(self, p, lost, body):
        k, n = p.shape[:2]
        out = np.empty((k, n, 4))
        out[:, :, :3] = p
        out[lost, :3] = np.nan
        out[:, :, 3] = np.where(lost, 0.0, 1.0)
        seg = np.hstack([body, np.tile([0.0, 0.0, 0.0, 1.0], (k, 1))])
        return [out.reshape(k, -1), seg]
