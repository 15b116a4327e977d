"""Replay sources and the stream timing checks."""
import time

import numpy as np

from handcal.devices.glove import GloveData
from handcal.devices.markers import MarkerData
from handcal.devices.live.replay import ReplayClock, ReplayGlove, ReplayMarkers, TimingMonitor, check_stream_timing
from handcal.devices.live.sources import StreamSource


def _markers(n=120, rate=60.0):
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(n, 3, 3)) * 10
    pts[5, 1] = np.nan
    return MarkerData(("CAP", "MCP2", "MCP3"), pts, rate, source="m.c3d")


def _glove(n=100):
    t = np.cumsum(np.full(n, 1 / 75.0)) + 0.003
    raw = (np.arange(n)[:, None] * 3 + np.arange(14)[None]) % 4096
    return GloveData(t, tuple(f"s{i}" for i in range(14)), raw, source="g.csv")


def _collect(src):
    got = []
    src.add_sink(lambda t, d: got.append((t.copy(), d.copy())))
    return got


def test_replay_markers_fast_emits_everything_in_order():
    md = _markers()
    src = ReplayMarkers(md, speed=float("inf"))
    got = _collect(src)
    assert src.kind == "markers" and src.simulated and src.names == md.labels and src.rate_hz == 60.0
    src.start()
    assert src.wait(5)
    assert src.state == "stopped" and "finished" in src.status_text
    t = np.concatenate([g[0] for g in got])
    d = np.concatenate([g[1] for g in got])
    np.testing.assert_allclose(t, md.time_s)
    np.testing.assert_array_equal(d, md.points)          # NaN in the same places
    _, tb, db, dropped = src.buffer.read_since(0)
    assert dropped == 0 and tb.size == md.n_frames


def test_replay_clock_runs_at_its_speed():
    wall = [50.0]
    clock = ReplayClock(speed=4.0, wall=lambda: wall[0])
    assert clock() == 0.0                                  # not started
    clock.start()
    wall[0] += 0.25
    clock.start()                                          # only the first start counts
    assert clock() == 1.0                                  # 0.25 s of wall at 4x
    assert ReplayClock(float("inf"))() == 0.0


def test_replay_at_speed_with_a_shared_clock():
    """Samples and stamps as recorded; how long it takes in real time: benchmarks/live_speed.py."""
    md, gd = _markers(n=60), _glove(n=75)                 # 1 s of data each
    clock = ReplayClock(speed=4.0)
    ms, gs = ReplayMarkers(md, clock=clock), ReplayGlove(gd, clock=clock)
    assert ms.replay_clock is gs.replay_clock is clock and ms.speed == gs.speed == 4.0
    ms.start()
    gs.start()
    assert ms.wait(60) and gs.wait(60)
    _, tg, dg, _ = gs.buffer.read_since(0)
    np.testing.assert_allclose(tg, gd.time_s)
    np.testing.assert_array_equal(dg, gd.raw)
    assert 55 < ms.measured_rate_hz < 65                   # rate of the data's own time stamps


def test_replay_loop_continues_time_and_stop():
    md = _markers(n=30, rate=100.0)
    src = ReplayMarkers(md, speed=20.0, loop=True)
    src.start()
    assert src.wait_samples(75, timeout=60)
    src.stop()
    assert src.state == "stopped"
    _, t, d, _ = src.buffer.read_since(0)
    assert np.all(np.diff(t) > 0)
    np.testing.assert_allclose(np.diff(t), 0.01)
    np.testing.assert_array_equal(d[30:60], md.points)


def test_check_stream_timing_clean_and_faults():
    rate = 100.0
    t = np.arange(50) / rate
    assert check_stream_timing(t, rate) == []
    assert check_stream_timing(np.array([]), rate) == []
    jitter = t + np.random.default_rng(1).uniform(-0.004, 0.004, t.size)
    assert check_stream_timing(jitter, rate) == []          # jitter below a period is fine
    gap = np.delete(t, np.arange(10, 14))                    # 4 frames missing: 5 periods
    w = check_stream_timing(gap, rate, "tracker")
    assert len(w) == 1 and "stall" in w[0] and "4 frames" in w[0] and w[0].startswith("tracker")
    assert check_stream_timing(np.delete(t, [10, 11]), rate) == []   # 3 periods: not longer than 3
    bad = t.copy()
    bad[20] = bad[18]
    bad[30] = np.nan
    w = check_stream_timing(bad, rate)
    assert any("2 samples with non-increasing" in x and "1 not finite" in x for x in w)


def test_timing_monitor_across_blocks():
    mon = TimingMonitor(100.0, "tracker")
    keep, w = mon.check(np.arange(10) / 100.0)
    assert keep.all() and w == []
    keep, w = mon.check(np.array([0.085, 0.10, 0.11, 0.109, 0.20]))  # one old, one backwards, one stall
    np.testing.assert_array_equal(keep, [False, True, True, False, True])
    assert mon.n_dropped == 2 and mon.n_stalls == 1 and len(mon.warnings) == 2
    assert mon.last_t == 0.20


def test_streamsource_subclass_via_read_block_and_errors():
    class Counter(StreamSource):
        def __init__(self):
            super().__init__("glove", ("a", "b"), 200.0, description="counter")
            self.i = 0

        def _read_block(self):
            time.sleep(0.005)
            self.i += 1
            if self.i == 30:
                raise RuntimeError("boom")
            return np.array([self.i * 0.005]), np.array([[self.i, -self.i]])

    src = Counter()
    bad_calls = []

    def bad_sink(t, d):
        bad_calls.append(1)
        raise ValueError("sink bug")

    src.add_sink(bad_sink)
    src.start()
    assert src.wait(3)
    assert src.state == "error" and "boom" in src.status_text
    assert src.buffer.seq == 29 and len(bad_calls) == 29 and src.sink_errors == 29
    src.remove_sink(bad_sink)
    src.stop()
    assert src.state == "error"                              # an error stays visible after stop


def test_streamsource_run_subclass_stop_joins():
    class Ticker(StreamSource):
        def _run(self, stop):
            k = 0
            while not stop.wait(0.002):
                self._emit([k * 0.01], np.zeros((1, 2, 3)))
                k += 1

    src = Ticker("markers", ("A", "B"), 100.0)
    src.start()
    src.start()                                              # second start is a no-op
    assert src.wait_samples(10, 3)
    assert src.state == "running"
    src.stop()
    assert not src.running and src.state == "stopped"
    n = src.buffer.seq
    time.sleep(0.02)
    assert src.buffer.seq == n
