"""Atomic file writes: write a temp file in the target's folder, fsync it, os.replace it, fsync the folder.

On any failure the temp file is removed and an existing target stays untouched. A full disk
(OSError ENOSPC) is re-raised as an OSError whose message names the target file.

Windows (the lab PC beside the tracker): a folder cannot be opened there, so its fsync is skipped (NTFS
journals the rename itself); `os.fsync` needs a handle open for writing, so a file is opened read-write
for it; a target another program holds open (or marks read-only) cannot be replaced, so the rename is
tried a few times (virus scanners and indexers hold new files for a moment) and then fails with a
PermissionError naming the target. tests/test_windows_paths.py runs these branches on Linux.
`publish_files` does the same for a set of files in one folder (all of them or none).
Every file the back-end writes goes through this module.
"""
from __future__ import annotations

import contextlib
import errno
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Callable, Mapping

_UMASK = os.umask(0o022)
os.umask(_UMASK)
REPLACE_TRIES = 10          # Windows: attempts of os.replace while another program holds the target
REPLACE_WAIT_S = 0.05       # between them (0.45 s in all)


def _on_windows() -> bool:
    return os.name == "nt"


def fsync_dir(folder: Path) -> None:
    """fsync a folder so a rename inside it survives a crash (no-op where folders cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # e.g. Windows: folders cannot be opened; nothing to do
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _fsync_file(path: Path) -> None:
    # Windows' fsync (_commit) fails with EBADF on a read-only handle
    fd = os.open(path, os.O_RDWR if _on_windows() else os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _reraise(path: Path, exc: OSError):
    if exc.errno == errno.ENOSPC:
        raise OSError(errno.ENOSPC, f"{path}: disk full while writing; the previous file (if any) is unchanged") from exc
    raise exc


def replace(src: Path, dst: Path) -> None:
    """os.replace(src, dst); on Windows a target held open by another program (or read-only) is retried
    REPLACE_TRIES times, then a PermissionError names `dst` (src is left for the caller to remove)."""
    if not _on_windows():
        os.replace(src, dst)
        return
    for attempt in range(REPLACE_TRIES):
        try:
            os.replace(src, dst)
            return
        except PermissionError as exc:
            if attempt == REPLACE_TRIES - 1:
                raise PermissionError(errno.EACCES, f"{dst}: cannot be replaced (open in another program, or "
                                                    "read-only?); the previous file is unchanged") from exc
            time.sleep(REPLACE_WAIT_S)


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temp Path next to `path`; on success it replaces `path` (fsync'd), on failure it is removed.

    The caller writes the complete file to the yielded path (by any means, e.g. a library writer).
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    # the temp name keeps the target's extension: some writers (ezc3d) append theirs otherwise
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{path.suffix}", dir=folder)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the file the usual permissions
        _fsync_file(tmp)
        replace(tmp, path)
        fsync_dir(folder)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        _reraise(path, exc)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def atomic_write_bytes(path, data: bytes) -> None:
    """Write `data` to `path` atomically (all or nothing)."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())


def atomic_write_text(path, text: str, encoding: str = "utf-8") -> None:
    """Write `text` to `path` atomically (UTF-8, newlines as given)."""
    atomic_write_bytes(path, text.encode(encoding))


def publish_files(out_dir, writers: Mapping[str, Callable[[Path], None]]) -> list[Path]:
    """Write several files into `out_dir`, all or none: `writers` {file name: callable(path)} each write
    their complete file into a temp folder beside `out_dir`; only when every one succeeded are the files
    moved into `out_dir` (created if needed; other files in it are left alone). -> the paths written."""
    out_dir = Path(out_dir)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        for name, write in writers.items():
            write(tmp / name)
        out_dir.mkdir(exist_ok=True)
        written = []
        for name in writers:
            replace(tmp / name, out_dir / name)
            written.append(out_dir / name)
        fsync_dir(out_dir)
        return written
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
