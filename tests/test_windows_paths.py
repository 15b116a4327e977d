"""The pieces that touch the OS have no POSIX-only path: the lab PC beside a Vicon or Qualisys system runs Windows.

Run on Linux: Windows is played by fakes (a folder that cannot be opened, an fsync that needs a handle open
for writing, a target another program holds open, `winsound`, no SIGUSR1) and by PureWindowsPath names.
"""
from __future__ import annotations

import errno
import io
import json
import os
import shutil
import signal
import sys
import types
from pathlib import Path, PureWindowsPath

import numpy as np
import pytest

from handcal.core import atomic
from handcal.core.errors import InputError
from handcal.core.records import WINDOWS_RESERVED, check_safe_name, check_subject_id, windows_name_problem

ROOT = Path(__file__).resolve().parent.parent


# ------------------------------------------------------------------ atomic writes
@pytest.fixture
def windows_os(monkeypatch):
    """core.atomic as on Windows: folders cannot be opened (PermissionError), os.fsync needs a handle open for
    writing (EBADF otherwise, as _commit gives), os.O_DIRECTORY does not exist. -> {"fsyncs", "dir_opens"}."""
    seen = {"fsyncs": 0, "dir_opens": 0, "read_only_fsyncs": 0}
    modes = {}
    real_open, real_fsync, real_close = os.open, os.fsync, os.close

    def open_(path, flags, *args, **kw):
        # only core.atomic's calls play Windows (shutil.rmtree opens folders on Linux, never on Windows)
        if os.path.isdir(path) and sys._getframe(1).f_globals.get("__name__") == atomic.__name__:
            seen["dir_opens"] += 1
            raise PermissionError(errno.EACCES, "Access is denied", str(path))
        fd = real_open(path, flags, *args, **kw)
        modes[fd] = flags & (os.O_RDONLY | os.O_WRONLY | os.O_RDWR)
        return fd

    def fsync(fd):
        if modes.get(fd, os.O_RDWR) == os.O_RDONLY:       # files opened by open(..., "wb") are not in `modes`
            seen["read_only_fsyncs"] += 1
            raise OSError(errno.EBADF, "Bad file descriptor")
        seen["fsyncs"] += 1
        real_fsync(fd)

    def close(fd):
        modes.pop(fd, None)
        real_close(fd)

    monkeypatch.setattr(atomic, "_on_windows", lambda: True)
    monkeypatch.setattr(os, "open", open_)
    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "close", close)
    monkeypatch.delattr(os, "O_DIRECTORY", raising=False)
    monkeypatch.setattr(atomic, "REPLACE_WAIT_S", 0.0)
    return seen


def test_on_windows_follows_os_name(monkeypatch):
    on_windows = atomic._on_windows
    for name, expected in (("nt", True), ("posix", False)):
        with monkeypatch.context() as m:          # os.name back before anything else runs (pathlib reads it)
            m.setattr(os, "name", name)
            got = on_windows()
        assert got is expected, name


def test_atomic_writes_on_windows_skip_the_folder_fsync_and_fsync_a_writable_handle(tmp_path, windows_os):
    target = tmp_path / "calibration.json"
    atomic.atomic_write_text(target, "one\n")
    atomic.atomic_write_text(target, "two\n")                     # over an existing file
    with atomic.atomic_path(tmp_path / "take.c3d") as tmp:         # a library writer writes the temp path
        tmp.write_bytes(b"c3d")
    written = atomic.publish_files(tmp_path / "out", {"a.csv": lambda p: p.write_text("a"),
                                                      "b.csv": lambda p: p.write_text("b")})
    assert target.read_text() == "two\n" and (tmp_path / "take.c3d").read_bytes() == b"c3d"
    assert [p.name for p in written] == ["a.csv", "b.csv"]
    assert windows_os["dir_opens"] >= 4 and windows_os["read_only_fsyncs"] == 0 and windows_os["fsyncs"] >= 3
    assert sorted(p.name for p in tmp_path.iterdir()) == ["calibration.json", "out", "take.c3d"]   # no temp left


def test_fsync_dir_never_fails_a_write(tmp_path, monkeypatch):
    def no_fsync(fd):
        raise OSError(errno.EINVAL, "Invalid argument")
    monkeypatch.setattr(os, "fsync", no_fsync)
    atomic.fsync_dir(tmp_path)                                     # opened, fsync refused: nothing raised
    atomic.fsync_dir(tmp_path / "missing")                         # cannot be opened: nothing raised


def test_a_target_held_open_on_windows_is_retried_then_named(tmp_path, windows_os, monkeypatch):
    target = tmp_path / "report.html"
    target.write_text("old")
    real_replace = os.replace
    calls = []

    def busy(n):
        def replace(src, dst):
            calls.append(dst)
            if len(calls) <= n:
                raise PermissionError(errno.EACCES, "Access is denied", str(src), None, str(dst))
            real_replace(src, dst)
        return replace

    monkeypatch.setattr(os, "replace", busy(3))                   # a virus scanner holds it for a moment
    atomic.atomic_write_text(target, "new")
    assert target.read_text() == "new" and len(calls) == 4

    calls.clear()
    monkeypatch.setattr(os, "replace", busy(10 ** 6))             # open in another program (or read-only)
    with pytest.raises(PermissionError) as info:
        atomic.atomic_write_text(target, "newer")
    assert str(target) in str(info.value) and "previous file is unchanged" in str(info.value)
    assert len(calls) == atomic.REPLACE_TRIES
    assert target.read_text() == "new" and [p.name for p in tmp_path.iterdir()] == ["report.html"]


def test_on_posix_a_refused_replace_is_not_retried(tmp_path, monkeypatch):
    calls = []

    def refuse(src, dst):
        calls.append(dst)
        raise PermissionError(errno.EACCES, "Permission denied")
    monkeypatch.setattr(atomic, "_on_windows", lambda: False)
    monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises(PermissionError, match="Permission denied"):
        atomic.atomic_write_text(tmp_path / "x.json", "{}")
    assert len(calls) == 1 and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", ["calibration.json", "static.c3d", "static.glove.csv", "S01"])
def test_temp_names_are_valid_windows_names(tmp_path, name):
    with atomic.atomic_path(tmp_path / name) as tmp:
        tmp.write_bytes(b"x")
        seen = tmp.name
    assert windows_name_problem(seen) is None
    win = PureWindowsPath("C:/Users/lab/AppData/Roaming/handcal/S01", seen)
    assert win.name == seen and seen.endswith(".tmp" + Path(name).suffix) and not win.is_reserved()
    # '.' name '.' 8 random '.tmp' suffix: the temp's path is 14 + len(suffix) longer than the target's (MAX_PATH)
    assert len(seen) == len(name) + 14 + len(Path(name).suffix)


# ------------------------------------------------------------------ names from user input
_RESERVED = ["CON", "con", "Prn", "aux", "NUL", "nul.txt", "COM1", "com9", "LPT1", "lpt9.tar.gz", "Com3.c3d",
             "aux.glove.csv", "COM0", "LPT0"]
_FINE = ["S01", "console", "COM10", "lpt", "con_1", "nul-2", "a.b.c", "Auxiliary", "P-007"]


@pytest.mark.parametrize("name", _RESERVED)
def test_reserved_windows_names_are_refused(name):
    assert "device name on Windows" in windows_name_problem(name)
    with pytest.raises(InputError) as info:
        check_subject_id(name)
    assert str(info.value).startswith(f"subject.id: {name!r} is a device name on Windows (")
    assert "expected another name" in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("name", _FINE)
def test_ordinary_names_stay_accepted(name):
    assert windows_name_problem(name) is None and check_subject_id(name) == name
    assert not PureWindowsPath(name).is_reserved()


def test_the_reserved_list_covers_what_pathlib_knows():
    candidates = {f"{stem}{ext}" for stem in WINDOWS_RESERVED | {"console", "com", "lpt10", "S01"}
                  for stem in (stem, stem.lower()) for ext in ("", ".txt", ".c3d")}
    for name in candidates:
        if PureWindowsPath(name).is_reserved():
            assert windows_name_problem(name) is not None, name


@pytest.mark.parametrize("name, words", [("abc.", "ends with a dot or a space"), ("abc ", "ends with a dot"),
                                         ("a:b", "':'"), ('a"b', "'\"'"), ("a<b>", "'<' '>'"),
                                         ("a|b?*", "'*' '?' '|'"), ("a\\b", "'\\\\'"), ("a/b", "'/'"),
                                         ("a\tb", "'\\t'")])
def test_windows_forbidden_characters_and_trailing_dots(name, words):
    assert words in windows_name_problem(name)


def test_a_trailing_dot_is_refused_with_one_clear_line():
    with pytest.raises(InputError, match=r"^--trial: 'static\.' ends with a dot or a space, which Windows drops"):
        check_safe_name("static.", "--trial", "file name")
    with pytest.raises(InputError, match="is not a safe folder name"):      # unchanged for what was refused
        check_subject_id("../evil")


@pytest.mark.parametrize("name", ["CON", "lpt1.x", "static."])
def test_session_trial_names_windows_refuses_are_input_errors(tmp_path, name):
    from handcal.devices.files.session_io import load_session
    folder = tmp_path / "s"
    shutil.copytree(ROOT / "assets" / "sample_session", folder)
    doc = json.loads((folder / "session.json").read_text())
    doc["trials"][0]["name"] = name
    (folder / "session.json").write_text(json.dumps(doc))
    with pytest.raises(InputError) as info:
        load_session(folder)
    assert "trials[0].name" in str(info.value) and f"{name!r}" in str(info.value)


def test_a_recording_named_like_a_device_is_refused(tmp_path):
    from handcal.devices.files.storage import DataFolder
    with pytest.raises(InputError, match="device name on Windows"):
        DataFolder(tmp_path).subject_dir("NUL")


def test_trial_files_named_with_either_separator(tmp_path):
    from handcal.devices.files.session_io import load_session, load_trial_glove, load_trial_markers
    folder = tmp_path / "s"
    shutil.copytree(ROOT / "assets" / "sample_session", folder)
    (folder / "takes").mkdir()
    doc = json.loads((folder / "session.json").read_text())
    t0 = doc["trials"][0]
    for key, sep in (("markers", "\\"), ("glove", "/")):        # as a Windows and a POSIX editor write them
        shutil.move(folder / t0[key], folder / "takes" / t0[key])
        t0[key] = f"takes{sep}{t0[key]}"
    (folder / "session.json").write_text(json.dumps(doc))
    session = load_session(folder)
    assert load_trial_markers(session, t0["name"]).n_frames > 0
    assert load_trial_glove(session, t0["name"]).n_samples > 0


def test_the_redon_session_refers_to_its_calibration_with_forward_slashes():
    text = (ROOT / "app" / "services" / "redon.py").read_text(encoding="utf-8")
    assert '(Path("..") / rel).as_posix()' in text and 'str(Path("..") / rel)' not in text


# ------------------------------------------------------------------ the data folder
def test_default_root_on_windows_is_appdata(monkeypatch, tmp_path):
    from handcal.devices.files.storage import default_root
    home = tmp_path / "home"
    got = default_root("win32", {"APPDATA": r"C:\Users\lab\AppData\Roaming", "XDG_DATA_HOME": "/x"}, home)
    assert PureWindowsPath(str(got)) == PureWindowsPath(r"C:\Users\lab\AppData\Roaming\handcal")
    for env in ({}, {"APPDATA": ""}):
        assert default_root("win32", env, home) == home / "AppData" / "Roaming" / "handcal"
    monkeypatch.setattr(sys, "platform", "win32")                 # the default arguments read the platform
    monkeypatch.setattr(os, "environ", {"APPDATA": str(tmp_path / "roaming")})
    assert default_root(home=home) == tmp_path / "roaming" / "handcal"
    monkeypatch.setattr(sys, "platform", "darwin")
    assert default_root(home=home) == home / "Library" / "Application Support" / "handcal"
    monkeypatch.setattr(sys, "platform", "linux")
    assert default_root(home=home) == home / ".local" / "share" / "handcal"


# ------------------------------------------------------------------ the HID device path
WIN_HID_PATH = b"\\\\?\\hid#vid_5d70&pid_0000#7&2f1a3b4c&0&0000#{4d1e55b2-f16f-11cf-88cb-001111000030}"


@pytest.mark.parametrize("path", [WIN_HID_PATH, WIN_HID_PATH.decode()])
def test_a_windows_hid_path_is_passed_through_untouched(path):
    from handcal.devices.live.fake_hid import FakeGlove, FakeHidModule
    from handcal.devices.live.hid_5dt import Glove5DT, enumerate_gloves
    script = (np.arange(60)[:, None] * 7 + np.arange(14)[None, :] * 100) % 4096
    hid = FakeHidModule([FakeGlove(script, rate_hz=1000.0, path=path)])
    (found,) = enumerate_gloves(hid)
    assert found.path == path and type(found.path) is type(path)
    src = Glove5DT(hid_module=hid)
    src.start()
    try:
        assert src.wait_samples(50, timeout=60)
    finally:
        src.stop()
    assert src.descriptor.path == path
    _, _, counts, _ = src.buffer.read_since(0)
    np.testing.assert_array_equal(counts[:50], script[:50])


def test_a_windows_hid_path_that_cannot_be_opened_is_named_as_given():
    from handcal.devices.live.hid_5dt import DeviceDisconnected, Glove5DT

    class Refuses:
        def open_path(self, path):
            raise OSError("open failed")

    src = Glove5DT(WIN_HID_PATH, hid_factory=Refuses)
    with pytest.raises(DeviceDisconnected) as info:
        src._open()
    assert repr(WIN_HID_PATH) in str(info.value)


# ------------------------------------------------------------------ sound
@pytest.fixture
def sound(monkeypatch):
    from handcal.app import sound as mod
    return mod


def test_sound_on_windows_plays_with_winsound(sound, monkeypatch, tmp_path):
    calls = []
    fake = types.SimpleNamespace(SND_FILENAME=0x20000, SND_ASYNC=0x1,
                                 PlaySound=lambda what, flags: calls.append((what, flags)))
    monkeypatch.setitem(sys.modules, "winsound", fake)
    monkeypatch.setattr(sys, "platform", "win32")
    monkeypatch.setattr(shutil, "which", lambda name: pytest.fail("no player is looked for on Windows"))
    wav = tmp_path / "handcal-start.wav"
    sound._platform_play("start", wav)
    assert calls == [(str(wav), 0x20001)]


@pytest.mark.parametrize("platform, found, args", [("darwin", {"afplay": "/usr/bin/afplay"}, "{wav}"),
                                                   ("linux", {"aplay": "/usr/bin/aplay"}, "-q {wav}"),
                                                   ("linux", {"paplay": "/usr/bin/paplay"}, "{wav}")])
def test_sound_on_macos_and_linux_starts_a_player(sound, monkeypatch, tmp_path, platform, found, args):
    from PySide6 import QtCore
    started = []
    monkeypatch.setattr(sys, "platform", platform)
    monkeypatch.setattr(shutil, "which", lambda name: found.get(name))
    monkeypatch.setattr(QtCore.QProcess, "startDetached",
                        staticmethod(lambda exe, a: started.append((exe, list(a))) or (True, 1)))
    wav = tmp_path / "t.wav"
    sound._platform_play("stop", wav)
    (exe,) = found.values()
    assert started == [(exe, args.format(wav=wav).split())]


def test_sound_wav_file_has_a_windows_safe_name(sound, monkeypatch):
    monkeypatch.setattr(sound, "_files", {})
    path = sound._wav_file("start")
    try:
        assert path.is_file() and windows_name_problem(path.name) is None and path.suffix == ".wav"
    finally:
        path.unlink()


# ------------------------------------------------------------------ handcal stream's re-zero trigger
class _Streamer:
    on_rezero = None
    rezeros = 0

    def request_rezero(self):
        self.rezeros += 1


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_without_sigusr1_the_rezero_is_enter_only_and_says_so(monkeypatch, capsys):
    from handcal.app.cli import stream
    monkeypatch.delattr(signal, "SIGUSR1", raising=False)          # Windows
    monkeypatch.setattr(sys, "stdin", _Tty("\n"))
    restore = stream._rezero_triggers(_Streamer())
    restore()
    out = capsys.readouterr().out
    assert out == "re-zero on the static pose: press Enter while the subject holds it still\n"

    monkeypatch.setattr(sys, "stdin", io.StringIO(""))             # run from a script: no terminal either
    stream._rezero_triggers(_Streamer())()
    assert "not available" in capsys.readouterr().out


@pytest.mark.skipif(not hasattr(signal, "SIGUSR1"), reason="this platform has no SIGUSR1")
def test_with_sigusr1_both_triggers_are_offered(monkeypatch, capsys):
    from handcal.app.cli import stream
    monkeypatch.setattr(sys, "stdin", _Tty(""))
    before = signal.getsignal(signal.SIGUSR1)
    s = _Streamer()
    restore = stream._rezero_triggers(s)
    signal.raise_signal(signal.SIGUSR1)
    restore()
    assert signal.getsignal(signal.SIGUSR1) == before and s.rezeros >= 1
    assert f"press Enter or kill -USR1 {os.getpid()} while" in capsys.readouterr().out


# ------------------------------------------------------------------ handcal batch --jobs without fork
@pytest.mark.slow
def test_batch_jobs_run_with_spawned_workers_as_on_windows(tmp_path, monkeypatch):
    """Windows starts pool workers by spawning (no fork): what a worker gets must pickle and re-import."""
    import functools
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    from handcal.app.cli.main import main
    from handcal.calibration import batch
    study = tmp_path / "study"
    for rel, seed in (("S01/visit1", 21), ("S02/visit1", 22)):
        assert main(["simulate", str(study / rel), "--seed", str(seed), "--duration-scale", "0.25"]) == 0
    monkeypatch.setattr(batch, "ProcessPoolExecutor",
                        functools.partial(ProcessPoolExecutor, mp_context=multiprocessing.get_context("spawn")))
    rows = batch.run_batch(study, tmp_path / "out", jobs=2)
    assert [r.session for r in rows] == ["S01/visit1", "S02/visit1"]
    assert all(r.status == "ok" for r in rows), [r.status for r in rows]
    assert (tmp_path / "out" / "S02" / "visit1" / "calibration.json").is_file()


# ----------------------------------------------------------------- a journal's recording process, on Windows
class _FakeKernel32:
    """The kernel32 calls `_pid_alive_windows` makes; `exit_codes`: pid -> exit code (259: still running)."""

    def __init__(self, exit_codes):
        self.exit_codes, self.closed = exit_codes, []

    def OpenProcess(self, access, inherit, pid):
        self.last_error = 0 if pid in self.exit_codes else (5 if pid == 1 else 87)   # 1: another user's process
        return 1000 + pid if pid in self.exit_codes else 0

    def GetLastError(self):
        return self.last_error

    def GetExitCodeProcess(self, handle, ref):
        ref._obj.value = self.exit_codes[handle - 1000]
        return 1

    def CloseHandle(self, handle):
        self.closed.append(handle)


def test_a_running_process_keeps_its_journal_on_windows(monkeypatch):
    from handcal.devices.live import recorder

    k = _FakeKernel32({4242: 259, 4343: 0})
    assert recorder._pid_alive_windows(4242, kernel32=k) is True          # still active
    assert recorder._pid_alive_windows(4343, kernel32=k) is False         # exited
    assert recorder._pid_alive_windows(4444, kernel32=k) is False         # no such process
    assert recorder._pid_alive_windows(1, kernel32=k) is True             # runs, but not ours to open
    assert k.closed == [5242, 5343]
    calls = []
    monkeypatch.setattr(recorder.os, "name", "nt")
    monkeypatch.setattr(recorder, "_pid_alive_windows", lambda pid: calls.append(pid) or True)
    monkeypatch.setattr(recorder.os, "kill", lambda *a: pytest.fail("os.kill ends a process on Windows"))
    assert recorder._pid_alive(4242) is True and calls == [4242]
