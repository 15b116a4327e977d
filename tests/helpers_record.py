"""Child process of the crash test: record a trial until killed.

    python tests/helpers_record.py <session_folder> [replay|sim] [flush_interval_s]

Sources: "replay" = a deterministic 100 Hz tracker and 75 Hz glove replayed in real time from
`script_markers()` / `script_glove()`; "sim" = handcal.devices.simulator.live SimulatedTracker/SimulatedGlove.
They record into a TrialRecorder named "crash" (its journal: <folder>/.recording/crash). Every block
a source emits is, before the recorder's sink gets it, appended unbuffered to
<folder>.emitted.<kind>.bin (float64 rows [t, values...], the journal's layout), which survives
SIGKILL: whatever the journal holds, the dump holds too.
"""
import sys
import threading
import time
from pathlib import Path

import numpy as np

from handcal.devices.glove import GloveData
from handcal.devices.markers import MarkerData
from handcal.devices.live.recorder import TrialRecorder
from handcal.devices.live.replay import ReplayClock, ReplayGlove, ReplayMarkers

LABELS = ("CAP", "MCP2", "MCP3", "MCP5", "TIP2")
SENSORS = tuple(f"s{i}" for i in range(14))
MARKER_RATE = 100.0
GLOVE_RATE = 75.0
SECONDS = 60.0


def script_markers() -> MarkerData:
    """Frame k: marker j at (k, j, k / 2) mm; marker 3 missing every 17th frame."""
    n = int(SECONDS * MARKER_RATE)
    k = np.arange(n, dtype=float)[:, None]
    j = np.arange(len(LABELS), dtype=float)[None, :]
    pts = np.stack(np.broadcast_arrays(k, j, k / 2), axis=-1).copy()
    pts[::17, 3] = np.nan
    return MarkerData(LABELS, pts, MARKER_RATE, source="script")


def script_glove() -> GloveData:
    n = int(SECONDS * GLOVE_RATE)
    i = np.arange(n)
    t = 0.004 + i / GLOVE_RATE
    raw = (i[:, None] * 7 + np.arange(14)[None, :] * 100) % 4096
    return GloveData(t, SENSORS, raw, source="script")


def make_sources(mode: str):
    if mode == "sim":
        from handcal.devices.simulator.live import simulated_devices
        ms, gs = simulated_devices(seed=3, occlusion=0.05)
        ms.set_movement("flexion")
        return ms, gs
    clock = ReplayClock(1.0)
    return (ReplayMarkers(script_markers(), clock=clock, description="script tracker"),
            ReplayGlove(script_glove(), clock=clock, description="script glove"))


def emission_dump(prefix: str):
    """kind ("markers" / "glove") -> a sink that appends every block, unbuffered (it survives SIGKILL), to
    <prefix>.emitted.<kind>.bin as float64 rows [t, values...]. Add it before the recorder's sink."""
    dumps = {k: open(f"{prefix}.emitted.{k}.bin", "wb", buffering=0) for k in ("markers", "glove")}
    lock = threading.Lock()

    def dump(kind):
        def sink(t, data):
            rows = np.column_stack([t, np.asarray(data).reshape(len(t), -1)]).astype("<f8")
            with lock:
                dumps[kind].write(rows.tobytes())
        return sink

    return dump


def main(folder: str, mode: str = "replay", flush_interval_s: float = 0.25) -> None:
    ms, gs = make_sources(mode)
    dump = emission_dump(str(Path(folder)))
    ms.add_sink(dump("markers"))             # before the recorder's sink: what it journals is dumped first
    gs.add_sink(dump("glove"))
    rec = TrialRecorder(folder, "crash", "flexion", marker_source=ms, glove_source=gs,
                        flush_interval_s=flush_interval_s)
    rec.start()
    ms.start()
    gs.start()
    time.sleep(SECONDS)


if __name__ == "__main__":
    main(sys.argv[1], *sys.argv[2:3], *(float(a) for a in sys.argv[3:4]))
