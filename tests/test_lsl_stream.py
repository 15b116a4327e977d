"""`handcal stream` and its back end: the same numbers as `apply`, published on a real LSL outlet
(kept on 127.0.0.1 by tests/lsl_loopback.cfg) and checked by a real inlet; the wizard's live
calibrated glove and its per-joint difference to mocap angles."""
import contextlib
import os
import signal
import subprocess
import sys
import time
import uuid
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

pylsl = pytest.importorskip("pylsl")

from handcal.calibration.glove.apply import apply_calibration  # noqa: E402
from handcal.calibration.output.calibration_file import load_calibration  # noqa: E402
from handcal.app.cli.main import main  # noqa: E402
from handcal.calibration.live.stream import BackgroundAngleStream, BlockCalibrator, calibration_id  # noqa: E402
from handcal.app.services.try_live_compare import LiveCalibratedGlove  # noqa: E402
from handcal.devices.glove import GloveData  # noqa: E402
from handcal.devices.files.glove_csv import read_glove_csv, write_glove_csv  # noqa: E402
from handcal.devices.live.replay import ReplayGlove  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
HANG = 60.0          # hang guards only: every wait ends as soon as its condition holds


def _name(tag):
    return f"handcal test {tag} {os.getpid()} {uuid.uuid4().hex[:6]}"


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    from handcal.calibration.pipeline import ProcessOptions, process_session, write_outputs

    folder = tmp_path_factory.mktemp("lslcal") / "s"
    assert main(["simulate", str(folder), "--seed", "7", "--duration-scale", "0.3"]) == 0
    # on the paper's target this session's fits use every kind of model (the lookup test below needs each)
    paper = ProcessOptions(calibrate_against={"fingers": "reference", "thumb": "reference"})
    cal_path, _ = write_outputs(process_session(folder, paper), folder.parent / "cal")
    return load_calibration(cal_path), cal_path, folder


@pytest.fixture(scope="module")
def glove_file(calibrated, tmp_path_factory):
    """150 samples of a session's glove file, a few of them outside the calibrated raw range."""
    cal, _, folder = calibrated
    g = read_glove_csv(folder / "flexion_v1.glove.csv")
    raw = g.raw[:150].copy()
    raw[20, 0] = 4095.0
    raw[21, 3] = 0.0
    path = tmp_path_factory.mktemp("lslglove") / "short.glove.csv"
    write_glove_csv(path, GloveData(g.time_s[:150], g.sensors, raw))
    return path


def _inlet(name):
    found = pylsl.resolve_byprop("name", name, 1, HANG)
    assert found, f"hang guard: stream {name!r} not found within {HANG:g} s"
    return pylsl.StreamInlet(found[0], max_buflen=60, recover=False)


def _pull(inlet, n):
    values, stamps = [], []
    end = time.monotonic() + HANG
    while len(stamps) < n:
        assert time.monotonic() < end, f"hang guard: {len(stamps)} of {n} samples within {HANG:g} s"
        v, ts = inlet.pull_chunk(timeout=0.2, max_samples=n - len(stamps))
        values += v
        stamps += ts
    return np.array(values, dtype=float), np.array(stamps)


def test_block_calibrator_is_apply_on_any_split(calibrated, glove_file):
    cal, _, _ = calibrated
    g = read_glove_csv(glove_file)
    table, oor = apply_calibration(cal, g, source="x")
    calib = BlockCalibrator(cal, g.sensors, "x")
    assert calib.columns == table.columns
    rng = np.random.default_rng(1)
    cuts = np.unique(np.concatenate([[0], np.cumsum(rng.integers(1, 8, 60)), [g.n_samples]]))
    cuts = cuts[cuts <= g.n_samples]
    parts = [calib(g.time_s[a:b], g.raw[a:b]) for a, b in zip(cuts[:-1], cuts[1:])]
    t = np.concatenate([p[0] for p in parts])
    v = np.concatenate([p[1] for p in parts])
    o = np.concatenate([p[2] for p in parts])
    assert np.array_equal(t, table.time_s) and np.array_equal(o, oor) and o[20].any() and o[21].any()
    _same_numbers(v, table.values)


def test_counts_are_looked_up_as_the_models_compute_them(calibrated, glove_file):
    """The applier's count tables give each model's own number; samples that are not integer counts of
    the A/D (NaN, fractional, beyond 0..4095) are computed; one sample alone = the same sample in a file."""
    from handcal.calibration.glove.apply import CalibrationApplier, dip_coupling
    from handcal.calibration.glove.models import model_from_dict

    cal, _, _ = calibrated
    g = read_glove_csv(glove_file)
    raw = g.raw.copy()
    raw[3, 1] = np.nan
    raw[4, :] = np.nan
    raw[5, 2] = 812.25
    raw[6, 0] = 5000.0
    raw[7, 4] = -2.0
    applier = CalibrationApplier(cal, g.sensors, "x")
    t, deg, out = applier(g.time_s, raw)
    alone = [applier(g.time_s[i:i + 1], raw[i:i + 1]) for i in range(g.n_samples)]
    assert np.array_equal(np.concatenate([a[1] for a in alone]), deg, equal_nan=True)
    assert np.array_equal(np.concatenate([a[2] for a in alone]), out)
    kinds = set()
    for j, s in enumerate(applier.flag_sensors):
        entry = cal["sensors"][s]
        model = model_from_dict({**entry["model"], "raw_range": entry["raw_range"]})
        kinds.add(model.type_name)
        if model.type_name == "crosstalk":
            want, flag = model.predict(raw, sensors=g.sensors, own=s)
        else:
            want, flag = model.predict(raw[:, g.sensors.index(s)])
        assert np.array_equal(deg[:, j], want, equal_nan=True), s
        assert np.array_equal(out[:, j], flag), s
    assert kinds == {"loglinear", "spline", "crosstalk"}          # every kind of table is exercised
    assert np.isnan(deg[4]).all() and np.isfinite(deg[[5, 6, 7]]).all()
    for finger in ("index", "middle", "ring", "little"):
        curve, (lo, hi) = dip_coupling(cal, finger)
        pip = deg[:, applier.columns.index(f"{finger}_pip_fe")]
        want = np.clip(np.rad2deg(curve(np.deg2rad(pip))), lo, hi)
        assert np.array_equal(deg[:, applier.columns.index(f"{finger}_dip_fe")], want, equal_nan=True)


def _same_numbers(a, b):
    """apply's numbers, bit for bit: NaN where apply has NaN, equal elsewhere."""
    assert a.shape == b.shape and np.array_equal(np.isnan(a), np.isnan(b))
    assert np.array_equal(a, b, equal_nan=True), f"max |diff| {np.nanmax(np.abs(a - b)):.3g} deg"


def test_a_glove_that_does_not_match_the_calibration_is_refused(calibrated, capsys, tmp_path):
    cal, cal_path, _ = calibrated
    bad = tmp_path / "five.glove.csv"
    write_glove_csv(bad, GloveData(np.arange(3) / 75.0, ("thumb_near", "index_near"), np.ones((3, 2)) * 1000))
    for args, msg in [([str(tmp_path / "missing.json")], "missing.json"),
                      ([str(cal_path), "--glove", "glove.txt"], "expected simulated, 5dt or a glove CSV file"),
                      ([str(cal_path), "--glove", str(bad)], "missing from the glove file"),
                      ([str(cal_path), "--glove", str(tmp_path / "none.glove.csv")], "none.glove.csv: not found"),
                      ([str(cal_path), "--glove", "simulated", "--name", ""], "--name: '' (expected a non-empty stream name")]:
        assert main(["stream", *args]) == 2
        err = capsys.readouterr().err
        assert msg in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


@contextlib.contextmanager
def _stream_child(cal_path, glove: str, name: str | None, *more: str):
    """`handcal stream CAL --glove GLOVE --name NAME` in a child process (pipes for stdout and stderr);
    killed on the way out if it is still running."""
    proc = subprocess.Popen([sys.executable, "-m", "handcal.app.cli.main", "stream", str(cal_path), "--glove", glove,
                             *(("--name", name) if name is not None else ()), *more], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_handcal_stream_publishes_what_apply_computes(calibrated, glove_file):
    cal, cal_path, _ = calibrated
    name = _name("replay")
    with _stream_child(cal_path, str(glove_file), name) as proc:
        inlet = _inlet(name)
        info = inlet.info(timeout=HANG)
        values, stamps = _pull(inlet, 150)
        now = pylsl.local_clock()
        inlet.close_stream()
        del inlet
        out, err = proc.communicate(timeout=HANG)
    assert proc.returncode == 0, err
    g = read_glove_csv(glove_file)
    table, oor = apply_calibration(cal, g, source=str(glove_file))
    x = ET.fromstring(info.as_xml())
    chans = x.findall("desc/channels/channel")
    assert info.type() == "JointAngles" and info.channel_count() == len(table.columns)
    assert tuple(c.findtext("label") for c in chans) == table.columns
    assert {c.findtext("unit") for c in chans} == {"degrees"}
    assert info.nominal_srate() == pytest.approx(1.0 / np.median(np.diff(g.time_s)))
    assert x.findtext("desc/subject/id") == cal["subject"]["id"]
    assert x.findtext("desc/calibration/id") == calibration_id(cal)
    assert float(x.findtext("desc/calibration/lag_s")) == cal["lag_s"]
    _same_numbers(values, table.values)                                   # the numbers apply gives
    np.testing.assert_allclose(np.diff(stamps), np.diff(g.time_s), atol=1e-9)   # at the file's own rate
    assert now - HANG < stamps[0] < stamps[-1] <= now                    # on this machine's LSL clock
    assert "150 samples published of 150 received (0 not published)" in out
    flagged = [s for s, f in zip(BlockCalibrator(cal, g.sensors).flag_sensors, oor.any(axis=0)) if f]
    warned = [line for line in err.splitlines() if line.startswith("handcal: warning:")]
    assert flagged and len(warned) == len(flagged) and all(any(s in w for w in warned) for s in flagged)


def test_handcal_stream_simulated_glove_until_ctrl_c(calibrated):
    cal, cal_path, _ = calibrated
    name = _name("sim")
    with _stream_child(cal_path, "simulated", name) as proc:
        inlet = _inlet(name)
        values, stamps = _pull(inlet, 40)
        info = inlet.info(timeout=HANG)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=HANG)
    assert proc.returncode == 0, err
    assert "Traceback" not in err and "(0 not published)" in out and "simulated" in out
    assert (f"handcal: note: every machine on this network can read the stream's name, source id and description, "
            f"which hold the subject's id {cal['subject']['id']!r}") in err           # said where it starts
    assert info.source_id() == f"handcal-{cal['subject']['id']}-{calibration_id(cal)}"
    assert info.channel_count() == values.shape[1] == 18 and info.nominal_srate() > 0
    assert np.all(np.diff(stamps) > 0)
    # the simulated glove is the calibration's own (SIMULATED-7): its angles are angles of a hand
    assert np.isfinite(values).all() and np.all(np.abs(values) < 180.0)


def test_handcal_stream_anonymous_leaves_the_subject_off_the_network(calibrated, glove_file):
    cal, cal_path, _ = calibrated
    subject = cal["subject"]["id"]
    with _stream_child(cal_path, str(glove_file), None, "--anonymous") as proc:
        found = []
        end = time.monotonic() + HANG
        while not found:                     # the default name is plain `handcal` (no subject id)
            assert time.monotonic() < end, "hang guard: anonymous stream not found"
            found = [i for i in pylsl.resolve_byprop("type", "JointAngles", 1, 1.0)
                     if i.source_id() == f"handcal-{calibration_id(cal)}"]
        inlet = pylsl.StreamInlet(found[0], max_buflen=60, recover=False)
        xml = inlet.info(timeout=HANG).as_xml()
        _pull(inlet, 150)
        inlet.close_stream()
        del inlet
        out, err = proc.communicate(timeout=HANG)
    assert proc.returncode == 0, err
    x = ET.fromstring(xml)
    assert x.findtext("name") == "handcal" and subject not in xml and str(cal_path.parent) not in xml
    assert x.find("desc/subject/id") is None and x.findtext("desc/subject/side") == cal["subject"]["side"]
    assert x.findtext("desc/calibration/id") == calibration_id(cal) and x.find("desc/calibration/file") is None
    assert "the subject's id and the calibration file's path are left out" in err and subject not in out


def test_live_calibrated_glove_and_its_difference_to_mocap(calibrated, glove_file):
    cal, _, _ = calibrated
    g = read_glove_csv(glove_file)
    table, _ = apply_calibration(cal, g)
    src = ReplayGlove(g, speed=float("inf"))
    live = LiveCalibratedGlove(cal, src)
    src.start()
    assert src.wait(HANG)
    t, deg = live.poll()
    assert np.array_equal(t, table.time_s)
    _same_numbers(deg, table.values)
    assert live.poll()[0].size == 0 and live.dropped == 0
    # mocap angles: the glove's own (at times between its samples) + 2 deg, for a few of its columns
    cols = ("index_mcp_fe", "thumb_cmc_fe", "wrist_fe")
    t_m = np.linspace(table.time_s[5], table.time_s[-5], 40)
    mocap = np.column_stack([np.interp(t_m, table.time_s, table.values[:, table.columns.index(c)]) + 2.0
                             for c in cols[:2]] + [np.zeros(40)])
    d = live.difference(np.concatenate([[table.time_s[0] - 1.0], t_m]), np.vstack([np.zeros(3), mocap]), cols)
    assert d.columns == ("thumb_cmc_fe", "index_mcp_fe")          # glove order; only angles both give
    assert np.isnan(d.values[0]).all()                              # before the glove's first sample
    np.testing.assert_allclose(d.values[1:], -2.0, atol=1e-9)
    assert d.rms() == pytest.approx({"thumb_cmc_fe": 2.0, "index_mcp_fe": 2.0})


def test_background_stream_for_the_wizard(calibrated, glove_file):
    cal, _, _ = calibrated
    g = read_glove_csv(glove_file)
    table, _ = apply_calibration(cal, g)
    src = ReplayGlove(g, speed=4.0)
    name = _name("bg")
    bg = BackgroundAngleStream(cal, src, name)
    try:
        inlet = _inlet(name)
        inlet.open_stream(timeout=HANG)
        end = time.monotonic() + HANG
        while not bg.outlet.have_consumers():
            assert time.monotonic() < end, "hang guard: consumer not seen"
            time.sleep(0.01)
        src.start()
        values, _ = _pull(inlet, g.n_samples)
    finally:
        bg.stop()
        src.stop()
    assert bg.error is None and bg.stats.published == g.n_samples and bg.stats.dropped == 0
    _same_numbers(values, table.values)


def test_no_5dt_glove_is_a_one_line_error(calibrated, capsys):
    from handcal.devices.live.hid_5dt import enumerate_gloves

    if enumerate_gloves():
        pytest.skip("a 5DT glove is plugged in")
    assert main(["stream", str(calibrated[1])]) == 2                 # --glove 5dt is the default
    err = capsys.readouterr().err
    assert err.startswith("handcal: --glove 5dt: no 5DT glove found") and len(err.strip().splitlines()) == 1
