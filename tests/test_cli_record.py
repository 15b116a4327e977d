"""`handcal streams` and `handcal record` (docs/cli.md): the streams a lab's network carries and
whether each can be a tracker; one take recorded headless with the wizard's recorder, from a fake
vendor bridge over real liblsl (127.0.0.1) and from the simulator; bad input exits 2 with one line
and leaves nothing behind."""
import json
import os
import re
import uuid

import numpy as np
import pytest

pylsl = pytest.importorskip("pylsl")

from handcal.app.cli.main import main  # noqa: E402
from handcal.app.cli.streams import STREAM_KEYS  # noqa: E402
from handcal.devices.files.c3d_io import read_c3d  # noqa: E402
from handcal.devices.files.glove_csv import read_glove_csv  # noqa: E402
from handcal.devices.files.session_io import load_session  # noqa: E402
from handcal.hand_model.marker_labels import SPEC_LABELS  # noqa: E402
from tests.helpers_lsl import FakeTracker  # noqa: E402

HANG = 60.0
LIBLSL_LOG = re.compile(r"^\d{4}-\d\d-\d\d \d\d:\d\d:\d\d\.\d+ \(")     # liblsl's own log lines


def _ours(err):
    return [line for line in err.splitlines() if not LIBLSL_LOG.match(line)]
NEW = ["--subject", "S01", "--side", "right", "--hand-length", "190", "--palm-width", "85"]


class Bridge(FakeTracker):
    """A fake vendor bridge (handcal.devices.live.lsl_fake_tracker --bridge) in a child process, logging what it
    meant; ended for certain by `close()` (tests/helpers_lsl.py)."""

    def __init__(self, tmp_path, bridge, *args):
        self.sid = f"handcal-test-{bridge}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        self.name = f"handcal test {bridge} {uuid.uuid4().hex[:6]}"
        self.log = tmp_path / f"{bridge}.bin"
        super().__init__(self.sid, "--bridge", bridge, "--name", self.name, "--log", str(self.log), *args,
                         ready_s=HANG)

    def sent(self):
        rows = np.frombuffer(self.log.read_bytes(), dtype="<f8")
        rows = rows[: rows.size // 64 * 64].reshape(-1, 64)
        return rows[:, 0], rows[:, 1:].reshape(-1, 21, 3)

    def close(self):
        self.stop()


@pytest.fixture
def bridge(tmp_path):
    made = []

    def make(kind, *args):
        made.append(Bridge(tmp_path, kind, *args))
        return made[-1]

    yield make
    for b in made:
        b.close()


def _run(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_streams_json_lists_every_stream_with_whether_it_can_be_a_tracker(bridge, capsys):
    v = bridge("vicon")
    code, out, err = _run(capsys, "streams", "--timeout", "1", "--json")
    assert code == 0
    entries = {e["source_id"]: e for e in json.loads(out)}
    mk, seg = entries[f"vicon_markers_{v.sid}"], entries[f"vicon_segments_{v.sid}"]
    assert tuple(mk) == STREAM_KEYS and tuple(seg) == STREAM_KEYS
    assert mk["usable"] is True and mk["problem"] is None and mk["unit"] == "mm" and len(mk["markers"]) == 21
    assert mk["markers"][0] == "Hand01:CAP" and mk["nominal_rate_hz"] == 60.0 and mk["measured_rate_hz"] == 60.0
    assert mk["type"] == "MoCap" and mk["channel_count"] == 84 and mk["host"]
    assert seg["name"] == "ViconSegments" and seg["usable"] is False and seg["markers"] == []
    assert "no marker positions" in seg["problem"]
    code, out, err = _run(capsys, "streams", "--timeout", "1")
    assert code == 0 and "ViconSegments" in out and "not usable as a marker stream: " in out
    assert "usable: 21 markers in mm: Hand01:CAP" in out


def test_streams_says_what_a_bridge_does(bridge, capsys):
    b = bridge("optitrack", "--rate", "120")
    code, out, err = _run(capsys, "streams", "--timeout", "1")
    assert code == 0 and f"source id {b.sid}" in out
    notes = [line for line in err.splitlines() if line.startswith(f"handcal: note: {b.name}: ")]
    assert any("says 240 Hz but its samples arrive at 120 Hz" in n for n in notes)
    assert any("21 marker names appear more than once" in n for n in notes)


def test_record_a_take_from_a_bridge_into_a_new_session(tmp_path, bridge, capsys):
    # PhaseSpace with its default names, matched through a label map; markers lost as PhaseSpace says
    b = bridge("phasespace", "--default-names", "--occlusion", "0.3")
    lmap = tmp_path / "map.json"
    lmap.write_text(json.dumps({lab: f"Marker{i}" for i, lab in enumerate(SPEC_LABELS)}))
    folder = tmp_path / "new_session"
    code, out, err = _run(capsys, "record", folder, "--trial", "flex1", "--kind", "flexion", "--seconds", "2",
                          "--tracker", f"lsl:{b.name}", "--glove", "simulated", "--labels", lmap, *NEW)
    assert code == 0, err
    session = load_session(folder)
    trial = session.trial("flex1")
    assert (trial.kind, trial.markers, trial.glove, trial.validation) == ("flexion", "flex1.c3d",
                                                                         "flex1.glove.csv", False)
    assert trial.started is not None and "T" in trial.started and trial.started.endswith("+00:00")
    rec = session.extra["recordings"]["flex1"]
    m = read_c3d(folder / "flex1.c3d")
    assert m.labels == SPEC_LABELS and m.rate_hz == 60.0
    assert 100 <= m.n_frames <= 140                      # 2 s at 60 Hz (a few leading frames for the glove)
    # every frame is what the bridge meant: positions in mm, NaN exactly where it sent _Conf -1
    t_sent, truth = b.sent()
    t_sent = t_sent + rec["lsl"]["clock_offset_s"] - rec["lsl_minus_source_s"]
    lead = int(np.argmax(~np.isnan(m.points).all(axis=(1, 2))))
    t_frames = rec["origin_source_clock_s"] + np.arange(m.n_frames)[lead:] / m.rate_hz
    idx = np.clip(np.searchsorted(t_sent, t_frames - 0.25 / 60), 0, len(t_sent) - 1)
    assert np.all(np.abs(t_sent[idx] - t_frames) < 0.25 / 60)
    assert np.isnan(truth[idx]).any()
    assert np.array_equal(np.isnan(m.points[lead:]), np.isnan(truth[idx]))
    np.testing.assert_allclose(m.points[lead:], truth[idx], rtol=0, atol=2e-3)
    g = read_glove_csv(folder / "flex1.glove.csv")
    assert g.n_samples > 100 and session.glove.sensors == g.sensors
    assert "handcal: note: simulated 5DT glove: simulated, not a real device" in err
    assert "9 channels that are not marker positions are set aside" in err
    assert all(line.startswith(("handcal: note: ", "handcal: warning: ")) for line in _ours(err))
    assert "recorded trial 'flex1'" in out and "60 Hz" in out


def test_a_dropped_outlet_is_a_gap_said_in_the_takes_notes(tmp_path, bridge, capsys):
    b = bridge("qualisys", "--drop-at-s", "2.0", "--drop-for-s", "0.6")
    folder = tmp_path / "s"
    code, out, err = _run(capsys, "record", folder, "--trial", "take", "--kind", "static", "--seconds", "4",
                          "--tracker", f"lsl:{b.name}", "--glove", "none", *NEW)
    assert code == 0, err
    session = load_session(folder)
    notes = session.extra["recordings"]["take"]["tracker_notes"]
    gap = [n for n in notes if "was lost and found again" in n]
    assert len(gap) == 1 and "NaN, not interpolated" in gap[0]
    assert f"handcal: note: tracker: {gap[0]}" in err
    assert any("no nominal rate (irregular); its samples arrive at 60 Hz" in n for n in notes)
    m = read_c3d(folder / "take.c3d")
    empty = np.isnan(m.points).all(axis=(1, 2))
    runs = np.diff(np.flatnonzero(np.diff(np.concatenate([[0], empty.astype(int), [0]]))))[::2]
    missing = int(gap[0].split(": ")[1].split()[0])
    assert m.rate_hz == 60.0 and missing >= 36 and runs.max() == missing       # the 0.6 s away, as NaN rows
    assert np.isfinite(m.points[~empty]).all()                                  # nothing bridged or invented


def test_record_from_the_simulator_adds_to_an_existing_session(tmp_path, capsys):
    folder = tmp_path / "sim"
    code, out, err = _run(capsys, "record", folder, "--trial", "static", "--kind", "static", "--seconds", "1",
                          "--tracker", "simulated", "--glove", "simulated", *NEW)
    assert code == 0, err
    code, out, err = _run(capsys, "record", folder, "--trial", "val1", "--kind", "flexion", "--seconds", "1.5",
                          "--validation")
    assert code == 0, err
    session = load_session(folder)
    assert [t.name for t in session.trials] == ["static", "val1"] and session.trial("val1").validation
    assert session.trial("val1").started and session.tracker.rate_hz == 60.0
    m = read_c3d(folder / "val1.c3d")
    assert m.rate_hz == 60.0 and m.labels == SPEC_LABELS
    # markers in mm: the simulated hand's markers span a hand, not a millimetre's thousandth
    span = np.nanmax(m.points, axis=(0, 1)) - np.nanmin(m.points, axis=(0, 1))
    assert 50.0 < span.max() < 400.0
    assert "handcal: note: simulated tracker: simulated, not a real device" in err
    assert not (folder / ".recording").exists() or not any((folder / ".recording").iterdir())


@pytest.mark.parametrize("args, words", [
    (["--trial", "t", "--kind", "static", "--seconds", "1", "--subject", "S01"],
     "no session.json here: a new session needs --subject ID --side right|left --hand-length MM --palm-width MM "
     "(--side, --hand-length, --palm-width not given)"),
    (["--trial", "t", "--kind", "jumping", "--seconds", "1", *NEW], "--kind: 'jumping' (expected one of"),
    (["--trial", "t", "--kind", "static", "--seconds", "0", *NEW], "--seconds: 0 (expected seconds in (0, 3600])"),
    (["--trial", "t", "--kind", "static", "--seconds", "1", "--tracker", "optitrack", *NEW],
     "--tracker: 'optitrack' (expected lsl:NAME, simulated or none)"),
    (["--trial", "t", "--kind", "static", "--seconds", "1", "--tracker", "none", "--glove", "none", *NEW],
     "both are none"),
    (["--trial", "t", "--kind", "static", "--seconds", "1", "--tracker", "lsl:no such tracker", *NEW],
     "--tracker lsl:no such tracker: no LSL stream with name 'no such tracker' found"),
    (["--trial", "t", "--kind", "static", "--seconds", "1", "--labels", "nonsense_preset", *NEW],
     "--labels: unknown label preset 'nonsense_preset'"),
    (["--trial", "t", "--kind", "static", "--seconds", "1", "--side", "up", *NEW[:2]], "invalid choice: 'up'"),
    (["--kind", "static", "--seconds", "1", *NEW], "the following arguments are required: --trial"),
])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, args, words):
    folder = tmp_path / "s"
    code, out, err = _run(capsys, "record", folder, *args)
    lines = _ours(err)
    assert code == 2 and len(lines) == 1 and words in lines[0] and "Traceback" not in err, err
    assert not (folder / "session.json").exists() and out == ""


def test_a_bridge_without_marker_positions_is_exit_2(bridge, tmp_path, capsys):
    b = bridge("vicon")
    code, out, err = _run(capsys, "record", tmp_path / "s", "--trial", "t", "--kind", "static", "--seconds", "1",
                          "--tracker", f"lsl:vicon_segments_{b.sid}", *NEW)
    lines = _ours(err)
    assert code == 2 and len(lines) == 1 and "no marker positions" in lines[0]
    assert not (tmp_path / "s").exists()


def test_an_existing_trial_name_is_refused(tmp_path, capsys):
    folder = tmp_path / "s"
    assert _run(capsys, "record", folder, "--trial", "t", "--kind", "static", "--seconds", "0.5", *NEW)[0] == 0
    before = (folder / "session.json").read_bytes()
    code, out, err = _run(capsys, "record", folder, "--trial", "t", "--kind", "static", "--seconds", "0.5")
    assert code == 2 and "trial 't': already exists" in err and (folder / "session.json").read_bytes() == before
    code, out, err = _run(capsys, "record", folder, "--trial", "u", "--kind", "static", "--seconds", "0.5",
                          "--subject", "S02")
    assert code == 2 and "--subject: 'S02', but" in err


def test_a_bridge_saying_240_hz_while_frames_come_at_120_gives_a_full_120_hz_take(tmp_path, bridge, capsys):
    # OptiTrack's shipped config says 240 Hz; Motive sends 120: the take follows 120, no empty half
    b = bridge("optitrack", "--rate", "120")
    folder = tmp_path / "s"
    code, out, err = _run(capsys, "record", folder, "--trial", "t", "--kind", "static", "--seconds", "2",
                          "--tracker", f"lsl:{b.name}", "--glove", "none", *NEW)
    assert code == 0, err
    m = read_c3d(folder / "t.c3d")
    rec = load_session(folder).extra["recordings"]["t"]
    assert m.rate_hz == 120.0 and 230 <= m.n_frames <= 250
    assert rec["missing_frames"] <= 2                    # (240 Hz would have left every other frame empty)
    assert "handcal: note: tracker: the stream says 240 Hz but its samples arrive at 120 Hz" in err
    assert "handcal: note: tracker: 21 marker names appear more than once" in err
