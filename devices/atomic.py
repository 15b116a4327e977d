"""Atomic file writes: write a temp file in the target's folder, fsync it, os.replace it, fsync the folder.

On any failure the temp file is removed and an existing target stays untouched. A full disk
(OSError ENOSPC) is re-raised as an OSError whose message names the target file.
"""
from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from pathlib import Path

_UMASK = os.umask(0o022)
os.umask(_UMASK)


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
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _reraise(path: Path, exc: OSError):
    if exc.errno == errno.ENOSPC:
        raise OSError(errno.ENOSPC, f"{path}: disk full while writing; the previous file (if any) is unchanged") from exc
    raise exc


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
        os.replace(tmp, path)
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
