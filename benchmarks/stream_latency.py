"""`handcal stream` latency and completeness: glove sample in -> calibrated sample out, on real LSL.

1. Real rate (`--minutes`, default 10): a glove CSV of a simulated session, tiled to that length, is
   replayed at 1x (blocks of 1-2 samples every ~10 ms, like the 5DT's one report per read) or the
   simulated glove runs live (`--source simulated`: blocks every 30 ms); the streaming loop of
   `handcal stream` (`handcal.calibration.live.stream.AngleStreamer` + `JointAnglesOutlet`) calibrates and
   publishes each block; a consumer in another process receives everything over LSL (127.0.0.1).
   Latency per sample = publication (push returned) - arrival at handcal (the source's sink ran).
   Target: p99 <= 5 ms; 0 samples dropped (consumer received = glove samples, values = apply's).
2. Ten simulated minutes fast (`--fast-minutes`, default 10, at `--speed` x real time): the same
   check of completeness and values, without a latency figure (blocks are large at high speed).

Run: `python benchmarks/stream_latency.py [--minutes 10] [--fast-minutes 10] [--speed 40]
[--source replay|simulated] [--calibration CAL.json]`. Timing is noisy on a shared machine: the
script reports median, p99 and max; compare runs side by side.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("LSLAPICFG", str(ROOT / "tests" / "lsl_loopback.cfg"))   # stay on 127.0.0.1

import numpy as np  # noqa: E402

CONSUMER = r"""
import json, sys, time
import numpy as np
import pylsl
name, n, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
found = pylsl.resolve_byprop("name", name, 1, 60)
inlet = pylsl.StreamInlet(found[0], max_buflen=3600, recover=False)
inlet.open_stream(60)
print("connected", flush=True)
vals, stamps, recv = [], [], []
idle_end = time.monotonic() + 60
while time.monotonic() < idle_end:       # until n samples came and then 2 s passed with none (a live
    first, t0 = inlet.pull_sample(timeout=0.5)      # source publishes a few past n before it stops)
    if t0 is None:
        continue
    v, ts = inlet.pull_chunk(timeout=0.0, max_samples=4096)
    now = pylsl.local_clock()
    vals += [first] + v; stamps += [t0] + ts; recv += [now] * (1 + len(ts))
    idle_end = time.monotonic() + (2 if len(stamps) >= n else 60)
np.save(out, np.column_stack([np.array(stamps), np.array(recv), np.array(vals).reshape(len(stamps), -1)]))
print(json.dumps({"received": len(stamps)}), flush=True)
"""


def make_calibration(tmp: Path):
    from handcal.app.cli.main import main
    from handcal.calibration.pipeline import process_session, write_outputs

    folder = tmp / "session"
    if main(["simulate", str(folder), "--seed", "7", "--duration-scale", "0.3"]) != 0:
        raise SystemExit("simulate failed")
    cal_path, _ = write_outputs(process_session(folder), tmp / "cal")
    return cal_path, folder


def tiled_glove(folder: Path, minutes: float):
    """A session's flexion glove file repeated back to back for `minutes` (times continue)."""
    from handcal.devices.glove import GloveData
    from handcal.devices.files.glove_csv import read_glove_csv

    g = read_glove_csv(folder / "flexion_v1.glove.csv")
    dt = float(np.median(np.diff(g.time_s)))
    period = g.time_s[-1] - g.time_s[0] + dt
    reps = int(np.ceil(minutes * 60.0 / period))
    t = np.concatenate([g.time_s - g.time_s[0] + i * period for i in range(reps)])
    raw = np.tile(g.raw, (reps, 1))
    keep = t < minutes * 60.0
    return GloveData(t[keep], g.sensors, raw[keep], source="tiled")


def run_phase(calibration, source, n_expected: int, label: str, glove=None):
    from handcal.calibration.glove.apply import apply_calibration
    from handcal.calibration.live.stream import AngleStreamer, run_stream, stream_meta
    from handcal.devices.live.lsl_outlets import JointAnglesOutlet

    name = f"handcal bench {label} {os.getpid()}"
    streamer = AngleStreamer(calibration, source, None)
    outlet = JointAnglesOutlet(name, streamer.columns, source.rate_hz, f"bench-{label}-{os.getpid()}",
                               stream_meta(calibration, source.description))
    streamer.publish = outlet.push
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "received.npy"
        consumer = subprocess.Popen([sys.executable, "-c", CONSUMER, name, str(n_expected), str(out)],
                                    stdout=subprocess.PIPE, text=True, env=dict(os.environ))
        assert consumer.stdout.readline().strip() == "connected"
        stop = threading.Event()
        if n_expected and glove is None:        # a live source: stop after n_expected samples
            def watch():
                while streamer.stats.published < n_expected and not stop.is_set():
                    time.sleep(0.05)
                stop.set()
            threading.Thread(target=watch, daemon=True).start()
        t0 = time.monotonic()
        why = run_stream(streamer, stop, outlet=outlet, wait_for_consumer=False, linger_s=30.0)
        wall = time.monotonic() - t0
        received = json.loads(consumer.stdout.readline())["received"]
        consumer.wait(120)
        data = np.load(out)
    st = streamer.stats
    stamps, recv, values = data[:, 0], data[:, 1], data[:, 2:]
    lag = float(calibration["lag_s"])
    res = {"phase": label, "why": why, "wall_s": round(wall, 1), "glove_samples": st.received,
           "published": st.published, "received_by_consumer": received,
           "stamps_increasing": bool(np.all(np.diff(stamps) > 0))}
    if glove is not None:
        table, _ = apply_calibration(calibration, glove)
        same_nan = np.array_equal(np.isnan(values), np.isnan(table.values[:values.shape[0]]))
        res["values_as_apply_max_abs_deg"] = float(np.nanmax(np.abs(values - table.values[:values.shape[0]]))) \
            if same_nan and values.shape[0] else None
    lat = st.latencies_s * 1e3
    res["latency_ms"] = {"median": round(float(np.median(lat)), 3), "p99": round(float(np.percentile(lat, 99)), 3),
                         "max": round(float(lat.max()), 3), "n": int(lat.size)}
    cpu = st.block_cpu_s * 1e3                  # what the latency would be with a core to ourselves
    res["cpu_per_block_ms"] = {"median": round(float(np.median(cpu)), 3), "p99": round(float(np.percentile(cpu, 99)), 3),
                               "blocks": int(cpu.size)}
    res["load_average_after"] = [round(x, 2) for x in os.getloadavg()]
    e2e = (recv - (stamps + lag)) * 1e3       # consumer receipt - the sample's glove time on the LSL clock
    res["consumer_receipt_minus_glove_time_ms"] = {"median": round(float(np.median(e2e)), 3),
                                                    "p99": round(float(np.percentile(e2e, 99)), 3)}
    return res


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--minutes", type=float, default=10.0, help="real-rate phase length (0 skips it)")
    p.add_argument("--fast-minutes", type=float, default=10.0, help="simulated minutes of the fast phase (0 skips)")
    p.add_argument("--speed", type=float, default=40.0)
    p.add_argument("--source", choices=("replay", "simulated"), default="replay")
    p.add_argument("--calibration", type=Path, default=None)
    args = p.parse_args()

    from handcal.calibration.output.calibration_file import load_calibration
    from handcal.devices.live.replay import ReplayGlove

    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores (latency depends on it)")
    with tempfile.TemporaryDirectory() as tmp:
        cal_path, folder = make_calibration(Path(tmp))
        if args.calibration:
            cal_path = args.calibration
        calibration = load_calibration(cal_path)
        results = []
        if args.minutes > 0:
            if args.source == "replay":
                glove = tiled_glove(folder, args.minutes)
                results.append(run_phase(calibration, ReplayGlove(glove, speed=1.0), glove.n_samples,
                                         "real-rate replay", glove))
            else:
                from handcal.app.cli.stream import open_glove
                src, _ = open_glove("simulated", calibration)
                n = int(args.minutes * 60 * src.rate_hz)
                results.append(run_phase(calibration, src, n, "real-rate simulated glove"))
        if args.fast_minutes > 0:
            glove = tiled_glove(folder, args.fast_minutes)
            results.append(run_phase(calibration, ReplayGlove(glove, speed=args.speed), glove.n_samples,
                                     f"fast replay {args.speed:g}x", glove))
    for r in results:
        print(json.dumps(r))
        lat = r["latency_ms"]
        ok_drop = r["received_by_consumer"] == r["glove_samples"] == r["published"]
        line = (f"{r['phase']}: {r['glove_samples']} glove samples, {r['published']} published, "
                f"{r['received_by_consumer']} received by the consumer ({'none' if ok_drop else 'SOME'} lost)")
        if r["phase"].startswith("real-rate"):
            cpu = r["cpu_per_block_ms"]
            line += (f"; latency median {lat['median']:.2f} ms, p99 {lat['p99']:.2f} ms (target <= 5), "
                     f"max {lat['max']:.2f} ms; CPU per block median {cpu['median']:.2f} ms, p99 {cpu['p99']:.2f} ms; "
                     f"load average {r['load_average_after'][0]:.2f} on {os.cpu_count()} cores")
        if r.get("values_as_apply_max_abs_deg") is not None:
            line += f"; values vs apply: max |diff| {r['values_as_apply_max_abs_deg']:.1e} deg"
        print(line)


if __name__ == "__main__":
    main()
