"""Reading a user's file: the one place that turns a failed read or a bad number into the one-line InputError.

    read_text(path, not_found="not found", fallback_encoding=None, unreadable=None) -> str   UTF-8 (a BOM
                        skipped); FileNotFoundError -> `not_found`, other OSError -> "cannot be read
                        (<reason>)", undecodable -> "not UTF-8 text (byte N)" (or read in fallback_encoding)
    read_bytes(path, not_found="not found") -> bytes   the same, for a file decoded later (decode_text)
    decode_text(data, path) -> str                    UTF-8 bytes -> text, "not UTF-8 text (byte N)"
    parse_json(text, path)                            "line L, column C: invalid JSON (<reason>)"
    parse_float(text, where) -> float                 "'<text>' is not a number" (the first 30 characters)
    not_a_number(where, text) -> InputError           that message, for a loop that parses on its own
    float_cells(cells, path, where_of) -> (R, C) float   a table of number strings; the first bad cell named
    fast_float_table(lines, rows, delimiter, usecols=None, shape=None) -> (R, C) float | None
                        numpy's C parser over lines[rows]; None when a cell is empty or not a number (then
                        the reader's cell-by-cell parse names it)

`where` is what the message starts with: the file, and row and column when known ("<file>: row 4,
column 'CAP-Y'").
"""
from __future__ import annotations

import io
import json
import warnings
from pathlib import Path
from typing import Callable

import numpy as np

from handcal.core.errors import InputError


def read_text(path, not_found: str = "not found", fallback_encoding: str | None = None,
              unreadable: str | None = None) -> str:
    """The text of `path` (UTF-8, a byte order mark skipped). not_found: the message when there is no such
    file; fallback_encoding: read the file in this encoding when it is not UTF-8 (QTM exports in a
    Windows code page) instead of refusing it; unreadable: a message format with {exc} for any other
    failure, undecodable text included (the wording some readers have always used), in place of
    "cannot be read (<reason>)" / "not UTF-8 text (byte N)"."""
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError(path, not_found) from None
    except UnicodeDecodeError as exc:
        if unreadable is not None:
            raise InputError(path, unreadable.format(exc=exc)) from None
        if fallback_encoding is None:
            raise InputError(path, f"not UTF-8 text (byte {exc.start})") from None
    except OSError as exc:
        if unreadable is not None:
            raise InputError(path, unreadable.format(exc=exc)) from None
        raise InputError(path, f"cannot be read ({exc.strerror or exc})") from None
    try:
        return path.read_text(encoding=fallback_encoding)
    except OSError as exc:  # pragma: no cover - it was read a moment ago
        raise InputError(path, f"cannot be read ({exc})") from None


def read_bytes(path, not_found: str = "not found") -> bytes:
    """The bytes of `path`; InputError `not_found`, or "cannot be read (<reason>)"."""
    path = Path(path)
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise InputError(path, not_found) from None
    except OSError as exc:
        raise InputError(path, f"cannot be read ({exc.strerror or exc})") from None


def decode_text(data: bytes, path) -> str:
    """UTF-8 bytes (a byte order mark skipped) -> text; InputError naming `path` and the first bad byte."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(path, f"not UTF-8 text (byte {exc.start})") from None


def parse_json(text: str, path):
    """The JSON value of `text`; InputError naming `path`, the line and the column of the first error."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(path, f"line {exc.lineno}, column {exc.colno}: invalid JSON ({exc.msg})") from None


def not_a_number(where, text: str) -> InputError:
    """The error for a cell `text` at `where` that should hold a number."""
    return InputError(where, f"{text[:30]!r} is not a number")


def parse_float(text: str, where) -> float:
    """float(text), or InputError `not_a_number(where, text)`."""
    try:
        return float(text)
    except ValueError:
        raise not_a_number(where, text) from None


def float_cells(cells: np.ndarray, path, where_of: Callable[[int, int], str]) -> np.ndarray:
    """A (R, C) array of number strings ('nan' for a missing one) -> float; where_of(r, c) names the first
    cell that is not a number (rows first) in the InputError."""
    try:
        return cells.astype(float)
    except ValueError:
        pass
    for r in range(cells.shape[0]):
        for c in range(cells.shape[1]):
            if _not_float(cells[r, c]):
                raise not_a_number(where_of(r, c), cells[r, c])
    raise InputError(path, "cannot be parsed as numbers")  # pragma: no cover


def _not_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return True
    return False


def fast_float_table(lines, rows, delimiter: str, usecols=None, shape=None) -> np.ndarray | None:
    """numpy's C parser over the lines `rows` of `lines` (only `usecols`): a (len(rows), C) float array, or
    None when it cannot parse them (an empty or non-numeric cell, a short row: numpy then warns or raises)
    or the result is not `shape`."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            values = np.loadtxt(io.StringIO("\n".join(lines[k] for k in rows)), delimiter=delimiter,
                                usecols=usecols, dtype=float, comments=None, ndmin=2)
    except (ValueError, UserWarning, IndexError):
        return None
    if shape is not None and values.shape != tuple(shape):
        return None
    return values
