"""`handcal streams [--timeout S] [--json]` (`docs/cli.md`): the LSL streams on the network that could be a
tracker or a glove, and for each whether handcal can use it as a marker stream, or why not.

Each stream is listened to briefly (`handcal.devices.live.lsl_markers.PROBE_S`) to measure the rate its samples
arrive at and to see its units. Text: one block per stream on stdout, what handcal makes of it as
`handcal: note:` lines on stderr. `--json`: one JSON list on stdout (keys `STREAM_KEYS`).
"""
from __future__ import annotations

import json
import math
import sys

from handcal.core.errors import InputError

STREAM_KEYS = ("name", "type", "source_id", "host", "channel_count", "nominal_rate_hz", "measured_rate_hz",
               "markers", "unit", "usable", "problem")
MAX_TIMEOUT_S = 60.0


def stream_entry(rec) -> dict:
    """An LslStreamRecord -> the JSON object of `handcal streams --json` (keys STREAM_KEYS; no rate: null)."""
    measured = rec.measured_rate_hz
    return {"name": rec.name, "type": rec.type, "source_id": rec.source_id, "host": rec.host,
            "channel_count": rec.channel_count, "nominal_rate_hz": rec.rate_hz,
            "measured_rate_hz": measured if math.isfinite(measured) else None,
            "markers": list(rec.marker_labels), "unit": rec.unit or None, "usable": not rec.problem,
            "problem": rec.problem or None}


def streams_command(timeout: float, as_json: bool) -> int:
    from handcal.devices.live.lsl_clock import LslUnavailable
    from handcal.devices.live.lsl_markers import list_marker_streams

    if not (math.isfinite(timeout) and 0 < timeout <= MAX_TIMEOUT_S):
        raise InputError("--timeout", f"{timeout:g} (expected seconds in (0, {MAX_TIMEOUT_S:g}])")
    try:
        recs = list_marker_streams(timeout=timeout, include_unusable=True)
    except LslUnavailable as exc:
        raise InputError("pylsl", str(exc)) from None
    if as_json:
        print(json.dumps([stream_entry(r) for r in recs], indent=1, allow_nan=False))
        return 0
    if not recs:
        print(f"no LSL streams found within {timeout:g} s (is the tracker's LSL bridge running, on this network?)")
        return 0
    for r in recs:
        measured = f"{r.measured_rate_hz:g} Hz" if math.isfinite(r.measured_rate_hz) else "no samples seen"
        nominal = f"{r.rate_hz:g} Hz" if r.rate_hz > 0 else "0 (irregular)"
        print(f"{r.name}  type {r.type or '-'}, source id {r.source_id or '-'}, on {r.host or '?'}: "
              f"{r.channel_count} {r.channel_format} channels, nominal rate {nominal}, measured {measured}")
        if r.problem:
            print(f"  not usable as a marker stream: {r.problem}")
        else:
            labels = ", ".join(r.marker_labels)
            print(f"  usable: {len(r.marker_labels)} markers in {r.unit or 'mm'}: {labels}")
        for note in r.notes:
            print(f"handcal: note: {r.name}: {note}", file=sys.stderr)
    return 0
