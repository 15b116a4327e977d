"""5DT HID: enumeration, report parser (fixtures, byte order, fuzzing), Glove5DT on the fake device."""
import sys
import time
import types

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from handcal.devices.live.fake_hid import FakeGlove, FakeHidModule
from handcal.devices.glove_5dt import SENSORS_5DT14, VENDOR_ID
from handcal.devices.live.hid_5dt import (Glove5DT, HidBackendError, ReportParser, encode_report, enumerate_gloves,
                             import_hidapi)

# ------------------------------------------------------------------ fixtures
# counts 0, 1, 4095, 256, 2048, 15, 16, 100, 1000, 3000, 4000, 7, 512, 1234 ; values 14, 15 = 0
COUNTS = np.array([0, 1, 4095, 256, 2048, 15, 16, 100, 1000, 3000, 4000, 7, 512, 1234])
BIG = bytes.fromhex("0000 0001 0fff 0100 0800 000f 0010 0064 03e8 0bb8 0fa0 0007 0200 04d2 0000 0000"
                    .replace(" ", "")) + bytes(range(32, 64))
LITTLE = bytes.fromhex("0000 0100 ff0f 0001 0008 0f00 1000 6400 e803 b80b a00f 0700 0002 d204 0000 0000"
                       .replace(" ", "")) + bytes(32)


def test_fixture_bytes_match_encoder():
    assert len(BIG) == 64 and len(LITTLE) == 64
    assert encode_report(COUNTS, "big")[:32] == BIG[:32]
    assert encode_report(COUNTS, "little") == LITTLE


@pytest.mark.parametrize("order,report", [("big", BIG), ("little", LITTLE)])
def test_parse_known_counts_fixed_order(order, report):
    p = ReportParser(14, byte_order=order)
    r = p.parse(report)
    assert r is not None and r.byte_order == order and r.report_id is None
    np.testing.assert_array_equal(r.counts, COUNTS)
    assert r.counts.shape == (14,)


@pytest.mark.parametrize("order,report", [("big", BIG), ("little", LITTLE)])
def test_auto_detects_byte_order(order, report):
    p = ReportParser(14)
    assert p.byte_order_ is None and "not decided" in p.describe()
    for _ in range(3):
        r = p.parse(report)
        np.testing.assert_array_equal(r.counts, COUNTS)   # right even before the decision
    assert p.byte_order_ == order
    assert f"{order}-endian" in p.describe() and "detected" in p.describe()


def test_auto_then_locked_rejects_other_order():
    p = ReportParser(14)
    for _ in range(3):
        p.parse(BIG)
    assert p.byte_order_ == "big"
    assert p.parse(LITTLE) is None                        # in range only little-endian: rejected now
    assert p.rejected_["out_of_range"] == 1 and "big-endian" in p.last_reject_reason_


def test_ambiguous_report_does_not_decide():
    vals = np.arange(1, 15) * 0x0101                      # 257, 514, ... the same both ways
    amb = encode_report(vals, "big")
    p = ReportParser(14)
    for _ in range(5):
        r = p.parse(amb)
        np.testing.assert_array_equal(r.counts, vals)
    assert p.byte_order_ is None and p.ambiguous_ == 5


def test_report_id_byte_65():
    p = ReportParser(14, "big")
    r = p.parse(b"\x00" + BIG)
    np.testing.assert_array_equal(r.counts, COUNTS)
    assert r.report_id == 0
    r = p.parse(list(b"\x00" + BIG))                      # hidapi returns a list of ints
    np.testing.assert_array_equal(r.counts, COUNTS)


@pytest.mark.parametrize("report,reason", [
    (BIG[:63], "short"), (b"", "short"), (BIG[:10], "short"), (BIG + b"\x00\x00", "long"),
    ([0, 1, 300] + [0] * 61, "garbage"), ("hello", "garbage"), (None, "garbage"), (3.5, "garbage"),
    (encode_report(np.r_[np.zeros(13), 4096], "big"), "out_of_range"),
    (b"\xff" * 64, "out_of_range"),                         # -1 both ways
    (bytes([0x80, 0x00] * 32), "out_of_range"),              # -32768 big-endian
])
def test_rejects_bad_reports(report, reason):
    p = ReportParser(14, "big")
    assert p.parse(report) is None
    assert p.rejected_[reason] == 1 and p.n_rejected == 1
    assert p.last_reject_reason_.startswith(reason)


def test_out_of_range_in_both_orders_when_auto():
    p = ReportParser(14)
    bad = encode_report(np.r_[np.zeros(13), 4096], "big")    # 0x1000 big; little 0x0010 = 16 -> valid little!
    r = p.parse(bad)
    assert r is not None and r.byte_order == "little"
    both = bytes([0x7F, 0x7F] * 32)                          # 32639 both ways
    assert p.parse(both) is None and p.rejected_["out_of_range"] == 1


def test_five_sensor_layout():
    counts5 = np.array([10, 20, 30, 40, 4095])
    rep = encode_report(counts5, "big")
    vals = np.frombuffer(rep[:32], ">i2")
    np.testing.assert_array_equal(vals[[0, 3, 6, 9, 12]], counts5)
    p = ReportParser(5)
    r = p.parse(rep)
    np.testing.assert_array_equal(r.counts, counts5)
    junk_elsewhere = bytearray(rep)
    junk_elsewhere[2:4] = b"\xff\xff"                        # value 1 unused by the 5-sensor glove
    assert ReportParser(5, "big").parse(bytes(junk_elsewhere)) is not None
    assert ReportParser(14, "big").parse(bytes(junk_elsewhere)) is None


def _check_result(p, r):
    if r is not None:
        assert r.counts.shape == (p.n_sensors,)
        assert r.counts.min() >= 0 and r.counts.max() <= 4095
        assert r.byte_order in ("big", "little")


_REPORTS = (st.one_of(st.binary(min_size=0, max_size=80), st.binary(min_size=64, max_size=65)),
            st.sampled_from(["auto", "big", "little"]), st.sampled_from([14, 5]))


def _parse_twice(data, order, n):
    p = ReportParser(n, order)
    _check_result(p, p.parse(data))
    _check_result(p, p.parse(list(data)))
    assert p.accepted_ + p.n_rejected == 2


@settings(max_examples=400, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(*_REPORTS)
def test_fuzz_parser_never_raises(data, order, n):
    _parse_twice(data, order, n)


@pytest.mark.long
@settings(max_examples=3000, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(*_REPORTS)
def test_fuzz_parser_never_raises_long(data, order, n):
    """The 3000-example run (pytest -m long, .ci/run)."""
    _parse_twice(data, order, n)


@pytest.mark.parametrize("n", [10_000, pytest.param(100_000, marks=pytest.mark.long)])
def test_fuzz_parser_random_bytes(n):
    """n random reads (mostly 64/65 bytes, some other lengths), some near-valid: never raises
    (the 100,000 run is a long run: pytest -m long, .ci/run)."""
    rng = np.random.default_rng(5)
    parsers = [ReportParser(14), ReportParser(5), ReportParser(14, "big"), ReportParser(14, "little")]
    lengths = rng.choice([0, 1, 31, 32, 63, 64, 65, 66, 128], size=n, p=[.02, .02, .02, .02, .04, .5, .3, .04, .04])
    blob = rng.integers(0, 256, size=(n, 128), dtype=np.uint8)
    blob[::3, 0:32:2] &= 0x0F            # every third read: big-endian-valid high bytes (near-valid)
    for i in range(n):
        p = parsers[i % 4]
        _check_result(p, p.parse(blob[i, :lengths[i]].tobytes()))
    assert sum(p.accepted_ + p.n_rejected for p in parsers) == n
    assert sum(p.accepted_ for p in parsers) > 0


# ---------------------------------------------------------------- enumeration
def test_enumerate_decodes_product_id_bits():
    gloves = [FakeGlove(np.zeros((1, 14)), product_id=pid, path=f"p{pid}".encode(), serial=f"S{pid}")
              for pid in (0x00, 0x01, 0x10, 0x11, 0x02, 0x07)]
    other = {"path": b"mouse", "vendor_id": 0x046D, "product_id": 0xC077, "serial_number": "",
             "product_string": "Mouse"}
    found = enumerate_gloves(FakeHidModule(gloves, [other]))
    assert [g.path for g in found] == [b"p0", b"p1", b"p16", b"p17", b"p2", b"p7"]
    by = {g.product_id: g for g in found}
    assert (by[0].hand, by[0].sensors, by[0].wireless, by[0].port) == ("right", 14, False, 1)
    assert (by[1].hand, by[1].sensors) == ("left", 14)
    assert (by[0x10].hand, by[0x10].sensors) == ("right", 5)
    assert (by[0x11].hand, by[0x11].sensors) == ("left", 5)
    assert (by[2].wireless, by[2].port) == (True, 1)
    assert (by[7].hand, by[7].wireless, by[7].port) == ("left", True, 2)
    assert by[1].serial == "S1" and all(g.vendor_id == VENDOR_ID for g in found)
    assert "left" in by[1].label


def test_import_hidapi_detects_wrong_package(monkeypatch):
    real = import_hidapi()                                # the venv has hidapi
    assert hasattr(real, "device")
    monkeypatch.setitem(sys.modules, "hid", types.SimpleNamespace(Device=object, enumerate=lambda *a: []))
    with pytest.raises(HidBackendError, match="pip install hidapi"):
        import_hidapi()
    monkeypatch.setitem(sys.modules, "hid", None)         # import fails
    with pytest.raises(HidBackendError, match="hidapi"):
        import_hidapi()


def test_enumerate_real_hidapi_does_not_crash():
    assert isinstance(enumerate_gloves(), list)          # no glove on the CI machine: empty list


# ------------------------------------------------------------ Glove5DT on fake
def _script(n):
    i = np.arange(n)
    return (i[:, None] * 7 + np.arange(14)[None, :] * 100) % 4096


def _received(src):
    _, t, d, dropped = src.buffer.read_since(0)
    assert dropped == 0
    return t, d


def _until(cond, timeout_s: float = 60.0) -> bool:
    """Poll cond until it holds (the timeout guards against a hang; it is no speed requirement)."""
    end = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() > end:
            return False
        time.sleep(0.01)
    return True


def test_glove5dt_streams_from_fake_device():
    script = _script(200)
    glove = FakeGlove(script, rate_hz=1000.0, byte_order="little", report_id=True,
                      inject={50: b"\x01\x02", 51: b"\xff" * 64})
    src = Glove5DT(hid_module=FakeHidModule([glove]))
    assert src.kind == "glove" and src.names == SENSORS_5DT14 and not src.simulated
    src.start()
    assert src.wait_samples(198, timeout=60)
    time.sleep(0.05)
    src.stop()
    assert src.state == "stopped"
    t, d = _received(src)
    expect = np.delete(script, [50, 51], axis=0)
    np.testing.assert_array_equal(d, expect)
    assert np.all(np.diff(t) >= 0)
    assert src.parser.byte_order_ == "little"
    assert src.parser.rejected_["short"] == 1 and src.parser.rejected_["out_of_range"] == 1
    assert src.serial == "FAKE0001" and src.descriptor.hand == "right"
    assert np.isfinite(src.measured_rate_hz) and src.measured_rate_hz > 0    # from the read times: any pace


def test_glove5dt_unplug_then_reconnect():
    script = _script(100_000)
    glove = FakeGlove(script, rate_hz=500.0)
    src = Glove5DT(hid_module=FakeHidModule([glove]))
    src.start()
    assert src.wait_samples(50, timeout=60)
    glove.unplug()
    assert _until(lambda: src.state == "disconnected")
    assert "disconnected" in src.status_text and "kept" in src.status_text
    n_before = src.buffer.seq
    t_before, d_before = _received(src)
    assert n_before >= 50
    np.testing.assert_array_equal(d_before, script[:n_before])   # samples so far kept
    src.reconnect()                                              # device still gone
    assert _until(lambda: "no 14-sensor 5DT glove found" in src.status_text)
    assert src.state == "disconnected"
    glove.replug()
    src.reconnect()
    assert src.wait_samples(n_before + 50, timeout=60)
    assert src.state == "running"
    src.stop()
    t, d = _received(src)
    np.testing.assert_array_equal(d, script[:len(d)])            # resumed where the script paused
    assert np.all(np.diff(t) >= 0)


def test_glove5dt_auto_reconnect():
    glove = FakeGlove(_script(100_000), rate_hz=500.0)
    src = Glove5DT(hid_module=FakeHidModule([glove]), auto_reconnect=True)
    src.reconnect_interval_s = 0.05
    src.start()
    assert src.wait_samples(20, timeout=60)
    glove.unplug()
    assert _until(lambda: src.state == "disconnected")
    n = src.buffer.seq
    glove.replug()
    assert src.wait_samples(n + 20, timeout=60)
    assert src.state == "running"
    src.stop()
    assert src.state == "stopped" and not src.running


def test_glove5dt_missing_hidapi_is_error_state(monkeypatch):
    monkeypatch.setitem(sys.modules, "hid", types.SimpleNamespace(Device=object, enumerate=lambda *a: []))
    src = Glove5DT()
    src.start()
    src.wait(2)
    assert src.state == "error" and "hidapi" in src.status_text


# ------------------------------------------------------------------ never data: info packets, blank blocks
INFO = bytes([0x80, 0x01]) + bytes([0x00, 0x02] * 15) + bytes(32)   # mask 0x80 first; in range little-endian


def test_an_info_packet_is_never_data_while_the_order_is_undecided():
    p = ReportParser(14, "auto")
    assert p.parse(INFO) is None and p.rejected_["info"] == 1 and p.votes_ == {"big": 0, "little": 0}
    big = ReportParser(14, "big")
    assert big.parse(INFO) is None and big.rejected_["out_of_range"] == 1     # a negative count big-endian
    little = ReportParser(14, "little")        # there byte 0 is a count's low byte: 0x80 is an ordinary value
    assert little.parse(encode_report(np.arange(128, 142), "little")) is not None


def test_a_blank_block_is_never_data():
    p = ReportParser(14, "big")
    for report in (bytes(64), encode_report(np.full(14, 777), "big")):
        assert p.parse(report) is None
    assert p.rejected_["flat"] == 2 and p.accepted_ == 0
    assert "every value reads 777" in p.last_reject_reason_


def test_glove5dt_sets_aside_info_packets_and_writes_its_raw_reports(tmp_path):
    """An info packet (mask 0x80) and a blank block among the fake glove's reports: never in the buffer,
    all in the raw-report file with the verdict, under a versioned header."""
    from handcal.devices.live.hid_5dt import RAW_LOG_FORMAT, RAW_LOG_VERSION, read_raw_log
    script = _script(300)
    glove = FakeGlove(script, rate_hz=1000.0, inject={0: INFO, 60: INFO, 61: bytes(64)})
    src = Glove5DT(hid_module=FakeHidModule([glove]))
    path = tmp_path / "raw" / "reports.txt"
    src.start()
    try:
        assert src.wait_samples(2, timeout=60)
        assert src.start_raw_log(path) == path and src.raw_log_path == path
        assert src.wait_samples(297, timeout=60)
        time.sleep(0.05)
        n = src.stop_raw_log()
    finally:
        src.stop()
    t, d = _received(src)
    np.testing.assert_array_equal(d, np.delete(script, [0, 60, 61], axis=0))
    assert src.parser.rejected_["info"] == 1 and src.parser.rejected_["flat"] == 1   # 0: before the order was set
    assert src.parser.rejected_["out_of_range"] == 1                                 # 60: big-endian, negative
    lines = path.read_text().splitlines()
    assert lines[0] == f"# {RAW_LOG_FORMAT} {RAW_LOG_VERSION}" and lines[2] == "t_s\tn_bytes\thex\tverdict"
    head, rows = read_raw_log(path)
    assert head["version"] == RAW_LOG_VERSION and head["descriptor"]["product_id"] == "0x0000"
    assert head["sensor_names"] == list(SENSORS_5DT14) and n == len(rows) > 200
    verdicts = {bytes(r[1]): r[2] for r in rows}
    assert verdicts[INFO].startswith("out_of_range") and verdicts[bytes(64)].startswith("flat")
    data = [r for r in rows if r[2] == "data"]
    assert all(len(r[1]) == 64 for r in rows) and np.all(np.diff([r[0] for r in rows]) >= 0)
    first = ReportParser(14, "big").parse(data[0][1]).counts          # the file's bytes decode to the data
    k = int(np.flatnonzero(np.all(d == first, axis=1))[0])
    for j, r in enumerate(data[:50]):
        np.testing.assert_array_equal(ReportParser(14, "big").parse(r[1]).counts, d[k + j])


def test_glove5dt_applies_the_sensor_map_to_every_sample():
    script = _script(100)
    smap = {"index_far": "middle_far", "middle_far": "index_far"}
    src = Glove5DT(hid_module=FakeHidModule([FakeGlove(script, rate_hz=1000.0)]), sensor_map=smap)
    src.start()
    try:
        assert src.wait_samples(100, timeout=60)
    finally:
        src.stop()
    _, d = _received(src)
    i, m = SENSORS_5DT14.index("index_far"), SENSORS_5DT14.index("middle_far")
    np.testing.assert_array_equal(d[:, i], script[:, m])      # the value read as index_far is the middle's
    np.testing.assert_array_equal(d[:, m], script[:, i])
    np.testing.assert_array_equal(np.delete(d, [i, m], 1), np.delete(script, [i, m], 1))
