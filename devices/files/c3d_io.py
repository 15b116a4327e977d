"""C3D marker files (`docs/session-files.md`): read_c3d / write_c3d with ezc3d (imported lazily).

Points are mm (`POINT:UNITS` "mm"; files in "m" or "cm" are converted), `POINT:RATE` Hz, a missing
sample is written as residual -1 (coordinates 0) and reads back as NaN.

ezc3d 1.7 crashes the process (segfault) on some corrupted parameter sections, and silently reads a
file whose data section is truncated as a shorter trial. So every file is first checked here in
pure Python (`check_c3d_structure`): header key, processor type, the parameter section record by
record, and the file length against the header's frame count. Only a file that passes goes to ezc3d.
"""
from __future__ import annotations

import os
import struct
from pathlib import Path

import numpy as np

from handcal.core.atomic import atomic_path
from handcal.core.errors import InputError
from handcal.core.units import C3D_UNIT_NAMES, UNIT_TO_MM
from handcal.devices.markers import MarkerData

_PROCESSORS = {84: "intel", 85: "dec", 86: "mips"}


class _Layout:
    """What the structural check found: parameters as {(GROUP, NAME): (type, dims, raw bytes)}."""

    def __init__(self, processor: str, params: dict, n_frames: int):
        self.processor = processor
        self.params = params
        self.n_frames = n_frames


def _float(raw: bytes, processor: str) -> float:
    if processor == "mips":
        return struct.unpack(">f", raw)[0]
    if processor == "dec":  # VAX F-float: swap the 16-bit words, then divide by 4
        return struct.unpack("<f", bytes((raw[2], raw[3], raw[0], raw[1])))[0] / 4.0
    return struct.unpack("<f", raw)[0]


def _int16(raw: bytes, processor: str, signed: bool = True) -> int:
    fmt = (">" if processor == "mips" else "<") + ("h" if signed else "H")
    return struct.unpack(fmt, raw)[0]


def check_c3d_structure(path) -> _Layout:
    """Validate header, parameter section and data length of a C3D file; raise InputError naming it."""
    path = Path(path)
    try:
        size = os.path.getsize(path)
        with open(path, "rb") as fh:
            head = fh.read(512)
            if size < 512 or len(head) < 512:
                if size >= 2 and head[1] == 0x50:
                    raise InputError(path, f"truncated C3D file ({size} bytes, the header alone is 512)")
                raise InputError(path, f"not a C3D file ({size} bytes; expected a 512-byte header first)")
            if head[1] != 0x50 or head[0] < 1:
                raise InputError(path, "not a C3D file (expected the key byte 0x50 and a parameter block number "
                                       "at the start)")
            pstart = (head[0] - 1) * 512
            if pstart + 4 > size:
                raise InputError(path, f"truncated C3D file (the parameter section at byte {pstart} is missing)")
            fh.seek(pstart)
            pfirst = fh.read(4)
            processor = _PROCESSORS.get(pfirst[3] if len(pfirst) == 4 else -1)
            if processor is None:
                raise InputError(path, f"not a C3D file (unknown processor type "
                                       f"{pfirst[3] if len(pfirst) == 4 else None!r}, expected 84, 85 or 86)")
            nblocks = pfirst[2]
            if nblocks < 1:
                raise InputError(path, "not a C3D file (the parameter section has 0 blocks)")
            pend = pstart + nblocks * 512
            if pend > size:
                raise InputError(path, f"truncated C3D file (the parameter section needs {pend} bytes, "
                                       f"the file has {size})")
            fh.seek(pstart)
            section = fh.read(nblocks * 512)
    except OSError as exc:
        raise InputError(path, f"cannot read C3D file ({exc.strerror or exc})") from None

    params = _walk_parameters(path, section, processor)

    def need(group, name, types):
        p = params.get((group, name))
        if p is None or p[0] not in types:
            raise InputError(path, f"not a usable C3D file (parameter {group}:{name} missing or of the wrong type)")
        return p

    def int_value(p, signed=True):
        typ, dims, raw = p
        if len(raw) < abs(typ) or typ == -1:
            raise InputError(path, "not a usable C3D file (an integer parameter is empty)")
        if typ == 1:
            return raw[0]
        if typ == 2:
            return _int16(raw[:2], processor, signed)
        return int(_float(raw[:4], processor))

    used = int_value(need("POINT", "USED", (1, 2)), signed=False)
    header_points = _int16(head[2:4], processor, signed=False)
    if used != header_points:
        raise InputError(path, f"not a usable C3D file (POINT:USED {used} differs from the header's {header_points})")
    scale_p = need("POINT", "SCALE", (4,))
    scale = _float(scale_p[2][:4], processor) if len(scale_p[2]) >= 4 else np.nan
    if not np.isfinite(scale):
        raise InputError(path, "not a usable C3D file (POINT:SCALE is not a number)")
    rate_p = need("POINT", "RATE", (4,))
    rate = _float(rate_p[2][:4], processor) if len(rate_p[2]) >= 4 else np.nan
    if not (np.isfinite(rate) and rate > 0):
        raise InputError(path, f"not a usable C3D file (POINT:RATE {rate!r}, expected a positive rate in Hz)")
    have = 0
    for key in ["LABELS"] + [f"LABELS{k}" for k in range(2, 10)]:
        p = params.get(("POINT", key))
        if p is not None and p[0] == -1:  # char array (length, count) or one string (length,)
            have += p[1][1] if len(p[1]) >= 2 else (1 if len(p[1]) == 1 and p[1][0] > 0 else 0)
    if have < used:
        raise InputError(path, f"not a usable C3D file (POINT:LABELS names {have} of {used} points)")
    data_start = _int16(head[16:18], processor, signed=False)
    if ("POINT", "DATA_START") in params:
        data_start = int_value(params[("POINT", "DATA_START")], signed=False) or data_start
    if data_start < 1 or (data_start - 1) * 512 < pend:
        raise InputError(path, f"not a usable C3D file (data start block {data_start} overlaps the parameters)")
    analog_per_frame = _int16(head[4:6], processor, signed=False)
    first = _int16(head[6:8], processor, signed=False)
    last = _int16(head[8:10], processor, signed=False)
    n_frames = last - first + 1 if last >= first else 0
    if ("TRIAL", "ACTUAL_END_FIELD") in params:  # long trials: two int16 words form a 32-bit frame number
        typ, dims, raw = params[("TRIAL", "ACTUAL_END_FIELD")]
        start_p = params.get(("TRIAL", "ACTUAL_START_FIELD"))
        if typ == 2 and len(raw) >= 4 and start_p and start_p[0] == 2 and len(start_p[2]) >= 4:
            end = _int16(raw[0:2], processor, False) + 65536 * _int16(raw[2:4], processor, False)
            beg = _int16(start_p[2][0:2], processor, False) + 65536 * _int16(start_p[2][2:4], processor, False)
            if end >= beg and end - beg + 1 > n_frames:
                n_frames = end - beg + 1
    word = 4 if scale < 0 else 2
    frame_bytes = (4 * used + analog_per_frame) * word
    need_bytes = (data_start - 1) * 512 + n_frames * frame_bytes
    if size < need_bytes:
        have_frames = max(0, (size - (data_start - 1) * 512)) // frame_bytes if frame_bytes else 0
        raise InputError(path, f"truncated C3D file ({size} bytes hold {have_frames} of the header's "
                               f"{n_frames} frames)")
    return _Layout(processor, params, n_frames)


def _walk_parameters(path: Path, section: bytes, processor: str) -> dict:
    """Walk the parameter records; every offset and size must stay inside the section."""
    end = len(section)
    pos = 4
    groups: dict[int, str] = {}
    pending: list[tuple[int, str, tuple]] = []
    bad = InputError(path, "not a C3D file (corrupted parameter section)")
    for _ in range(100000):
        if pos + 2 > end:
            raise bad
        nchars = abs(struct.unpack("b", section[pos:pos + 1])[0])
        if nchars == 0:
            break
        gid = struct.unpack("b", section[pos + 1:pos + 2])[0]
        if gid == 0:
            raise bad
        name_end = pos + 2 + nchars
        if name_end + 2 > end:
            raise bad
        try:
            name = section[pos + 2:name_end].decode("ascii").strip().upper()
        except UnicodeDecodeError:
            raise bad from None
        offset = _int16(section[name_end:name_end + 2], processor, signed=True)
        body = name_end + 2
        if gid < 0:
            if body + 1 > end:
                raise bad
            desc_end = body + 1 + section[body]
            groups[-gid] = name
        else:
            if body + 2 > end:
                raise bad
            typ = struct.unpack("b", section[body:body + 1])[0]
            if typ not in (-1, 1, 2, 4):
                raise bad
            ndims = section[body + 1]
            if ndims > 7 or body + 2 + ndims > end:
                raise bad
            dims = tuple(section[body + 2:body + 2 + ndims])
            count = int(np.prod(dims)) if ndims else 1
            data_at = body + 2 + ndims
            data_end = data_at + abs(typ) * count
            if data_end + 1 > end:
                raise bad
            desc_end = data_end + 1 + section[data_end]
            pending.append((gid, name, (typ, dims, section[data_at:data_end])))
        if desc_end > end:
            raise bad
        if offset == 0:
            break
        nxt = name_end + offset
        if nxt < desc_end or nxt > end:
            raise bad
        pos = nxt
    else:
        raise bad
    params = {}
    for gid, name, value in pending:
        if gid not in groups:
            raise bad
        params[(groups[gid], name)] = value
    return params


def read_c3d(path, *, unit_scale: float = 1.0, rate_hz: float | None = None) -> MarkerData:
    """Markers of a C3D file: labels as in the file, (frames, n, 3) mm, NaN where the residual is negative.
    POINT:UNITS mm / cm / m are converted; a file with empty POINT:UNITS is scaled by unit_scale (mm per
    file unit, `tracker.units`). rate_hz: not used (POINT:RATE; the arguments of every marker reader,
    `handcal.devices.files.marker_files`)."""
    path = Path(path)
    check_c3d_structure(path)
    import ezc3d
    try:
        c3d = ezc3d.c3d(str(path))
    except (OSError, RuntimeError, ValueError, IndexError) as exc:
        raise InputError(path, f"not a usable C3D file ({' '.join(str(exc).split())[:120]})") from None
    prm = c3d["parameters"]["POINT"]
    used = int(np.asarray(prm["USED"]["value"]).ravel()[0])
    labels = list(prm["LABELS"]["value"]) if "LABELS" in prm else []
    k = 2
    while len(labels) < used and f"LABELS{k}" in prm:
        labels += list(prm[f"LABELS{k}"]["value"])
        k += 1
    labels = [str(lab).strip() for lab in labels[:used]]
    if len(set(lab.upper() for lab in labels)) != len(labels):
        dup = sorted({lab for lab in labels if sum(x.upper() == lab.upper() for x in labels) > 1})
        raise InputError(path, f"label {dup[0]!r} appears more than once in POINT:LABELS")
    units_v = prm["UNITS"]["value"] if "UNITS" in prm else []
    unit = (str(units_v[0]) if len(units_v) else "").strip().lower()
    if unit and unit not in C3D_UNIT_NAMES:
        raise InputError(path, f"POINT:UNITS {unit!r} (expected mm, cm or m)")
    rate = float(np.asarray(prm["RATE"]["value"]).ravel()[0])
    data = c3d["data"]["points"]  # (4, n, frames)
    points = np.ascontiguousarray(np.transpose(data[:3], (2, 1, 0)), dtype=float)
    resid = c3d["data"]["meta_points"]["residuals"] if "meta_points" in c3d["data"] else None
    if resid is not None and resid.size:
        points[np.transpose(resid[0], (1, 0)) < 0] = np.nan
    points[~np.isfinite(points).all(axis=2)] = np.nan
    points *= UNIT_TO_MM[C3D_UNIT_NAMES[unit]] if unit else float(unit_scale)
    return MarkerData(tuple(labels), points, rate, source=str(path), extra={"units_stated": bool(unit)})


def write_c3d(path, markers: MarkerData) -> None:
    """Write markers to a C3D file atomically: mm, POINT:RATE, labels; a missing sample gets residual -1."""
    import ezc3d
    pts = np.asarray(markers.points, float)
    n_frames, n = pts.shape[:2]
    missing = ~np.isfinite(pts).all(axis=2)  # (frames, n)
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [float(markers.rate_hz)]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = tuple(markers.labels)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    data = np.ones((4, n, n_frames))
    data[:3] = np.transpose(np.where(missing[..., None], 0.0, pts), (2, 1, 0))
    resid = np.where(missing.T, -1.0, 0.0)[None]
    c3d["data"]["points"] = data
    c3d["data"]["meta_points"] = {"residuals": resid, "camera_masks": np.zeros((7, n, n_frames), bool)}
    with atomic_path(path) as tmp:
        c3d.write(str(tmp))
