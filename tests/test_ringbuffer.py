"""RingBuffer: wrap-around, dropped counts, latest(), threaded writer/reader without loss."""
import threading
import time

import numpy as np
import pytest

from handcal.devices.live.ringbuffer import RingBuffer


def _block(start, k, width=(2, 3)):
    t = np.arange(start, start + k, dtype=float)
    data = np.broadcast_to(t.reshape(-1, *([1] * len(width))), (k, *width)).copy()
    return t, data


def test_append_and_read_since_in_order():
    rb = RingBuffer(10, (2, 3))
    seq, t, d, dropped = rb.read_since(0)
    assert (seq, t.shape, d.shape, dropped) == (0, (0,), (0, 2, 3), 0)
    rb.append(*_block(0, 4))
    seq, t, d, dropped = rb.read_since(0)
    assert seq == 4 and dropped == 0
    np.testing.assert_array_equal(t, [0, 1, 2, 3])
    np.testing.assert_array_equal(d[:, 1, 2], [0, 1, 2, 3])
    rb.append(*_block(4, 3))
    seq2, t, d, dropped = rb.read_since(seq)
    assert seq2 == 7 and dropped == 0
    np.testing.assert_array_equal(t, [4, 5, 6])


def test_wraparound_and_dropped_count():
    rb = RingBuffer(5, 1)
    rb.append(*_block(0, 3, (1,)))
    rb.append(*_block(3, 4, (1,)))          # wraps: holds 2..6
    assert len(rb) == 5 and rb.seq == 7
    seq, t, d, dropped = rb.read_since(0)
    assert dropped == 2 and seq == 7
    np.testing.assert_array_equal(t, [2, 3, 4, 5, 6])
    np.testing.assert_array_equal(d[:, 0], t)
    seq, t, _, dropped = rb.read_since(5)
    assert dropped == 0
    np.testing.assert_array_equal(t, [5, 6])


def test_block_larger_than_capacity_keeps_newest():
    rb = RingBuffer(4, 1)
    rb.append(*_block(0, 1, (1,)))
    rb.append(*_block(1, 10, (1,)))
    seq, t, _, dropped = rb.read_since(1)
    assert seq == 11 and dropped == 6
    np.testing.assert_array_equal(t, [7, 8, 9, 10])


def test_latest_and_future_cursor():
    rb = RingBuffer(6, 2)
    t, d = rb.latest(3)
    assert t.shape == (0,) and d.shape == (0, 2)
    rb.append(*_block(0, 8, (2,)))
    t, d = rb.latest(3)
    np.testing.assert_array_equal(t, [5, 6, 7])
    t, _ = rb.latest(100)
    np.testing.assert_array_equal(t, [2, 3, 4, 5, 6, 7])
    seq, t, _, dropped = rb.read_since(1000)
    assert seq == 8 and t.size == 0 and dropped == 0


def test_shape_mismatch_raises():
    rb = RingBuffer(4, (2, 3))
    with pytest.raises(ValueError):
        rb.append(np.zeros(2), np.zeros((2, 5)))
    with pytest.raises(ValueError):
        RingBuffer(0, 3)


def test_returned_arrays_are_copies():
    rb = RingBuffer(4, 1)
    rb.append(*_block(0, 2, (1,)))
    _, t, d, _ = rb.read_since(0)
    t[:] = -1
    d[:] = -1
    _, t2, d2, _ = rb.read_since(0)
    np.testing.assert_array_equal(t2, [0, 1])


def test_threaded_writer_two_readers_no_loss_no_duplicates():
    """One writer in uneven blocks, two readers polling: each sees every sample exactly once."""
    rb = RingBuffer(16384, (3,))                     # wraps ~4 times
    total = 60_000
    rng = np.random.default_rng(1)
    sizes = rng.integers(1, 40, size=total)          # more than enough block sizes
    done = threading.Event()

    def writer():
        i = 0
        j = 0
        while i < total:
            k = int(min(sizes[j], total - i))
            j += 1
            rb.append(*_block(i, k, (3,)))
            i += k
            if j % 5 == 0:
                time.sleep(0.001)                  # a device delivers in bursts; readers keep up
        done.set()

    results = {}

    def reader(name):
        seq, got, drops, torn = 0, [], 0, 0
        while True:
            finished = done.is_set()
            seq, t, d, dropped = rb.read_since(seq)
            drops += dropped
            got.append(t)
            torn += int(np.sum((d[:, 0] != t) | (d[:, 2] != t)))   # rows must belong to their stamps
            if finished and t.size == 0:
                break
            time.sleep(0.0002)
        results[name] = (np.concatenate(got), drops, torn)

    threads = [threading.Thread(target=writer)] + [threading.Thread(target=reader, args=(n,)) for n in "ab"]
    for th in threads:
        th.start()
    for th in threads:
        th.join(30)
    for name in "ab":
        t, drops, torn = results[name]
        assert torn == 0
        assert drops == 0, f"reader {name} fell behind ({drops} dropped): test not meaningful"
        np.testing.assert_array_equal(t, np.arange(total, dtype=float))


def test_threaded_slow_reader_counts_drops_exactly():
    """A reader that falls behind: received + dropped == written, and what it got is in order."""
    rb = RingBuffer(64, 1)
    total = 20_000

    def writer():
        for i in range(0, total, 10):
            rb.append(*_block(i, 10, (1,)))

    th = threading.Thread(target=writer)
    th.start()
    seq, got, drops = 0, [], 0
    while th.is_alive() or seq < rb.seq:
        seq, t, _, dropped = rb.read_since(seq)
        got.append(t)
        drops += dropped
        time.sleep(0.001)
    th.join()
    t = np.concatenate(got)
    assert t.size + drops == total
    assert np.all(np.diff(t) > 0)
    assert t[-1] == total - 1
