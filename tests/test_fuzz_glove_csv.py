"""Fuzzing the glove CSV reader: 100,000 mutated and random inputs, only GloveData or InputError."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from handcal.core.errors import InputError
from handcal.devices.glove import GloveData
from handcal.devices.files.glove_csv import parse_glove_csv, read_glove_csv

VALID = ("time_s,thumb_near,thumb_far,index_near\n"
         "0.000,1200,1300,900\n0.013,1201,1302,905\n0.027,1210,1299,910\n0.040,1222,1290,918\n").encode()
ALPHABET = np.frombuffer(b"0123456789.,-+eE \n\r\tnaNIf,,,;x\xff\x00", dtype=np.uint8)


def _mutate(rng: np.random.Generator, base: bytes) -> bytes:
    b = bytearray(base)
    for _ in range(int(rng.integers(1, 6))):
        op = rng.integers(0, 5)
        pos = int(rng.integers(0, len(b) + 1))
        if op == 0 and b:                      # flip a byte to another likely character
            b[min(pos, len(b) - 1)] = int(rng.choice(ALPHABET))
        elif op == 1:                          # insert
            b[pos:pos] = bytes(rng.choice(ALPHABET, size=int(rng.integers(1, 4))))
        elif op == 2 and b:                    # delete a run
            del b[pos:pos + int(rng.integers(1, 6))]
        elif op == 3:                          # truncate
            del b[pos:]
        else:                                  # duplicate a line
            lines = bytes(b).split(b"\n")
            i = int(rng.integers(0, len(lines)))
            lines.insert(i, lines[i])
            b = bytearray(b"\n".join(lines))
    return bytes(b)


def _check(path, data: bytes, via_file: bool = False) -> None:
    try:
        if via_file:
            path.write_bytes(data)
            out = read_glove_csv(path)
        else:
            out = parse_glove_csv(data, path)
    except InputError as exc:
        assert "\n" not in str(exc)
        return
    assert isinstance(out, GloveData)
    assert np.isfinite(out.raw).all() and (np.diff(out.time_s) > 0).all()


@pytest.mark.parametrize("n", [5_000, pytest.param(100_000, marks=pytest.mark.long)])
def test_fuzz_mutations(tmp_path, n):
    """n mutated and random inputs (the 100,000 run is a long run: pytest -m long, .ci/run)."""
    rng = np.random.default_rng(20261213)
    path = tmp_path / "fuzz.glove.csv"
    n_ok = 0
    for i in range(n):
        data = _mutate(rng, VALID) if i % 10 else bytes(rng.integers(0, 256, int(rng.integers(0, 80)), dtype=np.uint8))
        _check(path, data)
        n_ok += 1
    assert n_ok == n


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=300))
def test_fuzz_hypothesis_bytes(tmp_path, data):
    _check(tmp_path / "h.glove.csv", data, via_file=True)
