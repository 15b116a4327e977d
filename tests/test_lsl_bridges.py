"""Each vendor's LSL bridge as its public source builds its outlet (handcal.devices.live.lsl_fake_bridges, in a child
process, real liblsl on 127.0.0.1): what handcal reads from it is the positions the bridge meant, NaN
wherever the bridge said a marker was lost (NaN, 0/0/0, _Conf -1 with the last position repeated,
Valid 0); non-position channels and repeated names set aside and said; the rate the samples arrive at;
a dropped and re-made outlet found again with the gap said."""
import os
import time
import uuid

import numpy as np
import pytest

pylsl = pytest.importorskip("pylsl")

from handcal.devices.live.lsl_markers import DEFAULT_NAMES_NOTE, LslMarkerSource, list_marker_streams  # noqa: E402
from handcal.hand_model.marker_labels import SPEC_LABELS  # noqa: E402
from tests.helpers_lsl import FakeTracker  # noqa: E402

HANG = 60.0


def _wait(cond, what, timeout=HANG):
    end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > end:
            raise AssertionError(f"hang guard: {what} did not happen within {timeout:g} s")
        time.sleep(0.01)


class Bridge(FakeTracker):
    """A fake vendor bridge in a child process, logging what it meant; ended for certain by `close()`."""

    def __init__(self, tmp_path, bridge, *args):
        self.sid = f"handcal-test-{bridge}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        self.log = tmp_path / f"{bridge}.bin"
        super().__init__(self.sid, "--bridge", bridge, "--log", str(self.log), *args, ready_s=HANG)

    def sent(self, n_markers=21):
        rows = np.frombuffer(self.log.read_bytes(), dtype="<f8")
        w = 1 + 3 * n_markers
        rows = rows[: rows.size // w * w].reshape(-1, w)
        return rows[:, 0], rows[:, 1:].reshape(-1, n_markers, 3)

    def close(self):
        self.stop()


@pytest.fixture
def bridges(tmp_path):
    made = []

    def make(bridge, *args):
        made.append(Bridge(tmp_path, bridge, *args))
        return made[-1]

    yield make
    for b in made:
        b.close()


def _read(src, n=120):
    src.start()
    try:
        assert src.wait_connected(HANG) and src.wait_samples(n, HANG)
        t, pts = src.buffer.latest(src.buffer.seq)
    finally:
        src.stop()
    return t, pts


def _compare_with_sent(bridge, src, t, pts, losses=True):
    t_sent, truth = bridge.sent()
    t_sent = t_sent + src.clock_offset_s
    idx = np.clip(np.searchsorted(t_sent, t - 0.25 / src.rate_hz), 0, len(t_sent) - 1)
    assert np.all(np.abs(t_sent[idx] - t) < 0.25 / src.rate_hz)        # every sample is one the bridge sent
    expect = truth[idx][:, [SPEC_LABELS.index(n) for n in src.names]]
    assert np.isnan(expect).any(axis=2).any() or not losses            # the fake did lose markers
    assert np.array_equal(np.isnan(pts), np.isnan(expect))             # lost exactly where the bridge said so
    np.testing.assert_allclose(pts, expect, rtol=0, atol=2e-3)         # metres with 6 digits / float32


@pytest.mark.parametrize("bridge", ["qualisys", "optitrack", "phasespace", "vicon"])
def test_every_bridge_gives_the_positions_it_meant_and_nan_where_it_said_lost(bridges, bridge):
    b = bridges(bridge, "--occlusion", "0.3")
    src = LslMarkerSource(source_id=b.sid if bridge != "vicon" else f"vicon_markers_{b.sid}", timeout=HANG)
    assert set(src.names) == set(SPEC_LABELS)           # Vicon's `Hand01:CAP`: the subject prefix dropped
    if bridge == "vicon":
        assert src.stream_labels[0].startswith("Hand01:") and src.stream.channel_format == "double64"
    assert src.rate_hz == 60.0
    t, pts = _read(src)
    _compare_with_sent(b, src, t, pts)
    notes = " | ".join(src.notes)
    if bridge == "qualisys":
        assert "no nominal rate (irregular); its samples arrive at 60 Hz" in notes
        assert "6 channels that are not marker positions are set aside (Hand_X" in notes
    if bridge == "optitrack":                  # the shipped config says 240 Hz; frames come at 60
        assert "says 240 Hz but its samples arrive at 60 Hz: the take follows 60 Hz" in notes
        assert "21 marker names appear more than once" in notes
        assert "8 channels that are not marker positions" in notes
    if bridge == "phasespace":                 # 8 rigid-body channels + TriggerTTL; _Conf used, not set aside
        assert "9 channels that are not marker positions" in notes


def test_optitrack_marker_set_prefixes_are_one_marker_per_name(bridges):
    # names as <set>_<marker> (hand_CAP, all_CAP, ...): the sets the description lists are prefixes
    b = bridges("optitrack", "--set-prefix", "--occlusion", "0.3")
    src = LslMarkerSource(source_id=b.sid, timeout=HANG)
    assert set(src.names) == set(SPEC_LABELS) and src.stream_labels[0] in SPEC_LABELS
    notes = " | ".join(src.notes)
    assert "without their marker set's prefix (all, hand)" in notes and "21 marker names appear more than once" in notes
    t, pts = _read(src)
    _compare_with_sent(b, src, t, pts)


def test_a_stream_whose_nominal_rate_is_wrong_is_read_at_the_rate_it_arrives(bridges):
    b = bridges("optitrack", "--rate", "120", "--nominal-rate", "240")
    src = LslMarkerSource(source_id=b.sid, timeout=HANG)
    assert src.rate_hz == 120.0 and src.stream.rate_hz == 240.0 and src.stream.measured_rate_hz == 120.0


def test_listing_says_which_streams_are_usable_and_why_not(bridges):
    v = bridges("vicon")
    p = bridges("phasespace", "--default-names")
    wanted = {f"vicon_segments_{v.sid}", f"vicon_markers_{v.sid}", p.sid}
    recs = {}

    def all_listed():                    # a busy machine may answer a search late: searched again
        recs.update({r.source_id: r for r in list_marker_streams(timeout=1.0, include_unusable=True)})
        return wanted <= set(recs)
    _wait(all_listed, "the bridges' streams listed")
    seg = recs[f"vicon_segments_{v.sid}"]
    assert seg.name == "ViconSegments" and seg.problem and not seg.marker_labels
    assert "no marker positions" in seg.problem and "rigid bodies or segments" in seg.problem
    mk = recs[f"vicon_markers_{v.sid}"]
    assert mk.problem == "" and mk.unit == "mm" and mk.channel_format == "double64" and len(mk.marker_labels) == 21
    ps = recs[p.sid]
    assert ps.default_names and ps.marker_labels[:2] == ("Marker0", "Marker1") and DEFAULT_NAMES_NOTE in ps.notes
    usable = set()

    def phasespace_listed():
        usable.update(r.source_id for r in list_marker_streams(timeout=1.0))
        return p.sid in usable
    _wait(phasespace_listed, "the PhaseSpace stream listed as usable")
    assert f"vicon_segments_{v.sid}" not in usable


def test_a_dropped_outlet_is_found_again_and_the_gap_is_said(bridges):
    b = bridges("qualisys", "--drop-at-s", "2.0", "--drop-for-s", "0.5")
    src = LslMarkerSource(source_id=b.sid, timeout=HANG)
    src.start()
    try:
        assert src.wait_connected(HANG)
        assert b.readline(HANG).strip() == "dropped"
        recreated = float(b.readline(HANG).split()[1])
        _wait(lambda: src.newest_time is not None and src.newest_time > recreated + 0.5, "samples from the new outlet")
        t, pts = src.buffer.latest(src.buffer.seq)
    finally:
        src.stop()
    gaps = [n for n in src.notes_between(None, None) if "was lost and found again" in n]
    assert len(gaps) == 1 and "are missing (NaN, not interpolated)" in gaps[0]
    missing = int(gaps[0].split(": ")[1].split()[0])
    dt = np.diff(t)
    assert missing >= 30 and int(round(dt.max() * 60)) - 1 == missing     # at least the 0.5 s it was away
    t_sent, _ = b.sent()
    after = t_sent[t_sent > recreated]
    got_after = t[t > recreated]
    lost_after = int(np.sum(after < got_after[0] - 1e-6))
    print(f"frames of the new outlet sent before handcal connected: {lost_after} ({lost_after / 60:.3f} s)")
    _compare_with_sent(b, src, t, pts, losses=False)                   # and what came is what was sent
