"""The crash tests' parent side (no tests here): SIGKILL a recording child once its recorder's journal
has been flushed, and say which rows were on disk just before the kill.

Nothing here waits for a time or allows a time: the child is killed once its journal on disk (what
the recorder's flusher has handed to the kernel, which SIGKILL cannot take back) spans `span_s` of
the sources' own clock and has grown `growths` times while the child recorded -- so the flusher ran
by itself, again and again, not only at stop() (a growth is counted only if it is smaller than half
the journal's 1 MiB buffer: never a full buffer written out) -- and while the recorder holds samples it has not flushed yet (the child's own dump of what its
sources emitted, tests/helpers_record.py, made before the recorder gets a block, is ahead of the
journal). Every row on disk then must come back from recovery, on any machine; the dump bounds what
recovery may return. HANG_S is a guard against a hang, not a speed requirement.
"""
from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import numpy as np

from handcal.devices.live.recorder import HEADER_FILE, JOURNAL_BUFFER, ROW_DTYPE

HANG_S = 120.0
ROW_BYTES = np.dtype(ROW_DTYPE).itemsize          # per column


def rows_on_disk(path: Path, n_columns: int) -> tuple[int, float, float]:
    """(complete rows, first time stamp, last time stamp) of a file of float64 rows [t, ...], as the kernel
    has it now (NaN stamps while it has no row)."""
    row = ROW_BYTES * n_columns
    n = path.stat().st_size // row if path.exists() else 0
    if not n:
        return 0, np.nan, np.nan
    with open(path, "rb") as f:
        t0 = float(np.frombuffer(f.read(8), ROW_DTYPE)[0])
        f.seek((n - 1) * row)
        t1 = float(np.frombuffer(f.read(8), ROW_DTYPE)[0])
    return n, t0, t1


def journal_on_disk(journal: Path | None) -> dict:
    """{kind: (n_columns, (complete rows, first stamp, last stamp))} of a recording journal folder, as the
    kernel has it now; {} before its header exists."""
    if journal is None or not (journal / HEADER_FILE).exists():
        return {}
    header = json.loads((journal / HEADER_FILE).read_text())        # written atomically, before any row
    return {kind: (h["n_columns"], rows_on_disk(journal / h["file"], h["n_columns"]))
            for kind, h in ((k, header.get(k)) for k in ("markers", "glove")) if h is not None}


def kill_once_flushed(child, journal_of, dump_of, span_s: float = 2.0, growths: int = 3, died=lambda: "") -> dict:
    """Poll the child's journal (journal_of(): its folder, or None until it exists) until every stream on
    disk spans `span_s` s of source time and has grown `growths` times by a flush, and the child has dumped
    (dump_of(kind): the file) samples newer than the journal's newest on disk, i.e. the recorder holds
    samples it has not flushed yet; then SIGKILL the child. Returns {kind: (rows on
    disk, last time stamp on disk)} as seen just before the kill (the kill may find more). died(): the
    child's last words if it dies first."""
    sizes: dict[str, list[int]] = {}       # rows on disk, each time it grew
    flushed: dict[str, int] = {}           # growths smaller than half the journal's buffer: flushes, not a full buffer
    disk: dict = {}
    deadline = time.monotonic() + HANG_S
    try:
        while True:
            disk = journal_on_disk(journal_of())
            for kind, (n_columns, (n, _, _)) in disk.items():
                seen = sizes.setdefault(kind, [0])
                if n > seen[-1]:
                    flushed[kind] = flushed.get(kind, 0) + ((n - seen[-1]) * ROW_BYTES * n_columns < JOURNAL_BUFFER // 2)
                    seen.append(n)
            if disk and all(n and t1 - t0 >= span_s and flushed.get(kind, 0) >= growths
                            and rows_on_disk(dump_of(kind), n_columns)[2] > t1
                            for kind, (n_columns, (n, t0, t1)) in disk.items()):
                break
            if child.poll() is not None:
                raise AssertionError(f"the child died: {died()}")
            if time.monotonic() > deadline:
                raise AssertionError(f"the child's journal was not flushed in {HANG_S:g} s: {disk}, rows on disk "
                                     f"{sizes}, flushes seen {flushed}")
            time.sleep(0.02)
        child.send_signal(signal.SIGKILL)
        child.wait(10)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == -signal.SIGKILL
    return {kind: (n, t1) for kind, (_, (n, _, t1)) in disk.items()}
