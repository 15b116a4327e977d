"""handcal.core.reading: the one wording of a failed read and of a bad number, for every reader."""
import numpy as np
import pytest

from handcal.core.errors import InputError
from handcal.core.reading import (decode_text, fast_float_table, float_cells, not_a_number, parse_float, parse_json,
                                  read_bytes, read_text)


def test_read_text_messages(tmp_path):
    with pytest.raises(InputError, match=r"nope.txt: not found$"):
        read_text(tmp_path / "nope.txt")
    with pytest.raises(InputError, match=r"nope.txt: not found \(expected X\)$"):
        read_text(tmp_path / "nope.txt", not_found="not found (expected X)")
    (tmp_path / "latin.txt").write_bytes(b"ab\xe9c")
    with pytest.raises(InputError, match=r"latin.txt: not UTF-8 text \(byte 2\)$"):
        read_text(tmp_path / "latin.txt")
    assert read_text(tmp_path / "latin.txt", fallback_encoding="latin-1") == "ab\xe9c"
    with pytest.raises(InputError, match=r"latin.txt: cannot be read as text \('utf-8' codec"):
        read_text(tmp_path / "latin.txt", unreadable="cannot be read as text ({exc})")
    (tmp_path / "d").mkdir()
    with pytest.raises(InputError, match=r"d: cannot be read \("):
        read_text(tmp_path / "d")
    (tmp_path / "bom.txt").write_bytes(b"\xef\xbb\xbfhi")
    assert read_text(tmp_path / "bom.txt") == "hi"
    assert decode_text(read_bytes(tmp_path / "bom.txt"), "x") == "hi"
    with pytest.raises(InputError, match=r"^x: not UTF-8 text \(byte 0\)$"):
        decode_text(b"\xe9", "x")


def test_json_and_numbers():
    with pytest.raises(InputError, match=r"^f.json: line 1, column 2: invalid JSON \("):
        parse_json("{x", "f.json")
    assert parse_json('{"a": 1}', "f.json") == {"a": 1}
    assert parse_float(" 2.5", "w") == 2.5
    with pytest.raises(InputError, match=r"^f: row 3: 'abc' is not a number$"):
        parse_float("abc", "f: row 3")
    assert str(not_a_number("w", "x" * 40)) == f"w: {'x' * 30!r} is not a number"
    cells = np.array([["1", "nan"], ["2", "q"]])
    with pytest.raises(InputError, match=r"^f: row 2, column 2: 'q' is not a number$"):
        float_cells(cells, "f", lambda r, c: f"f: row {r + 1}, column {c + 1}")
    lines = ["1,2,3", "4,5,6", "7,,9"]
    np.testing.assert_array_equal(fast_float_table(lines, [0, 1], ",", usecols=[0, 2]), [[1, 3], [4, 6]])
    assert fast_float_table(lines, [0, 2], ",") is None
    assert fast_float_table(lines, [0, 1], ",", shape=(2, 2)) is None
