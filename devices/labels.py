"""Marker label matching: spec labels (`shared/spec/markers.md`), label maps, named presets.

A label map goes spec label -> label used in the file (session.json `labels`). Matching is
case-insensitive. `apply_label_map` returns the spec labels found (spec spelling, spec order) first,
then every other label of the file unchanged, in file order: nothing recorded is dropped.
"""
from __future__ import annotations

from types import MappingProxyType
from typing import Mapping

import numpy as np

from devices.errors import InputError
from devices.markers import SPEC_LABELS, MarkerData

_SPEC_BY_UPPER = {lab.upper(): lab for lab in SPEC_LABELS}

# DFKI's marker glove (shared/data/qualisys-dfki-grasp, layout in glove_marker_layout.png).
# hand_top sits on the dorsum over metacarpal III, distal of the capitate: it stands in for CAP
# (the session-format example); the hand frame's marker offsets are measured in the static trial.
# <finger>_middle is over the PIP joint, <finger>_tip on the distal phalanx (nail side),
# thumb_middle over the thumb MCP joint. Unmapped (kept as extra labels): hand_left, hand_right
# (proximal dorsum, radial/ulnar: not over the metacarpal heads, so not MCP2/MCP5), and the arm,
# back and pillow markers. The glove has nothing for MCP2-MCP5, DIP2-DIP5, CMC1 or IP1.
QUALISYS_DFKI_GLOVE: Mapping[str, str] = MappingProxyType({
    "CAP": "hand_top",
    "PIP2": "index_middle", "PIP3": "middle_middle", "PIP4": "ring_middle", "PIP5": "little_middle",
    "TIP2": "index_tip", "TIP3": "middle_tip", "TIP4": "ring_tip", "TIP5": "little_tip",
    "MCP1": "thumb_middle", "TIP1": "thumb_tip",
})

PRESETS: Mapping[str, Mapping[str, str]] = MappingProxyType({"qualisys-dfki-glove": QUALISYS_DFKI_GLOVE})


def spec_label(label: str) -> str | None:
    """The spec spelling of `label` (case-insensitive), or None if it is not a spec label."""
    return _SPEC_BY_UPPER.get(str(label).upper())


def check_label_map(labels_map: Mapping | None, where: str) -> dict[str, str]:
    """Validate a spec-label -> file-label map; return it with keys in spec spelling."""
    if labels_map is None:
        return {}
    if not isinstance(labels_map, Mapping):
        raise InputError(where, f"{type(labels_map).__name__} (expected an object of spec label -> file label)")
    out: dict[str, str] = {}
    seen: dict[str, str] = {}
    for key, value in labels_map.items():
        spec = spec_label(key)
        if spec is None:
            raise InputError(f"{where}.{key}", f"not a marker label of the spec (expected one of "
                                               f"{', '.join(SPEC_LABELS)})")
        if spec in out:
            raise InputError(f"{where}.{key}", f"{spec} is mapped twice")
        if not isinstance(value, str) or not value.strip():
            raise InputError(f"{where}.{key}", f"{value!r} (expected the marker's label in the files)")
        up = value.strip().upper()
        if up in seen:
            raise InputError(f"{where}.{key}", f"{value!r} is already the file label of {seen[up]}")
        seen[up] = spec
        out[spec] = value.strip()
    return out


def apply_label_map(markers: MarkerData, labels_map: Mapping | None = None, where: str | None = None) -> MarkerData:
    """Rename file labels to spec labels and order them: spec labels (spec order), then the rest (file order).

    A spec label is found under its mapped file label if the map has it, else under its own name;
    both case-insensitive. Raises InputError if the file has a label twice (ignoring case) or a
    mapped spec label also appears under its own name.
    """
    where = where or markers.source or "markers"
    lmap = check_label_map(labels_map, "labels")
    upper = [lab.upper() for lab in markers.labels]
    if len(set(upper)) != len(upper):
        dup = next(lab for lab in markers.labels if upper.count(lab.upper()) > 1)
        raise InputError(where, f"label {dup!r} appears more than once (labels are matched ignoring case)")
    pos = {u: i for i, u in enumerate(upper)}
    order, names = [], []
    for spec in SPEC_LABELS:
        if spec in lmap:
            i = pos.get(lmap[spec].upper())
            own = pos.get(spec.upper())
            if own is not None and lmap[spec].upper() != spec.upper():
                raise InputError(where, f"label {markers.labels[own]!r} is in the file, but the label map "
                                        f"takes {spec} from {lmap[spec]!r}")
        else:
            i = pos.get(spec.upper())
        if i is not None:
            order.append(i)
            names.append(spec)
    used = set(order)
    for i, lab in enumerate(markers.labels):
        if i not in used:
            order.append(i)
            names.append(lab)
    idx = np.asarray(order, dtype=int)
    return MarkerData(tuple(names), markers.points[:, idx], markers.rate_hz, markers.filled[:, idx],
                      markers.source, dict(markers.extra))


def check_labels(markers: MarkerData, required, where: str | None = None) -> None:
    """Raise InputError naming every label of `required` that `markers` lacks (case-insensitive)."""
    missing = [lab for lab in required if not markers.has(lab)]
    if missing:
        where = where or markers.source or "markers"
        have = ", ".join(markers.labels) if markers.labels else "none"
        raise InputError(where, f"missing marker label{'s' if len(missing) > 1 else ''} "
                                f"{', '.join(missing)} (the file has {have})")
