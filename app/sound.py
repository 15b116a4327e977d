"""Short sounds at the start and the stop of a take, so the operator need not watch the screen.

PySide6-Essentials has no QtMultimedia, so the tones are generated here (stdlib `wave`, numpy) and played
by what the platform has: `winsound` on Windows, `afplay` on macOS, `paplay` / `pw-play` / `aplay` on
Linux (started detached: the GUI never waits for them); without any of these, `QApplication.beep()`.

    play("start")      # one high tone: the take is recording
    play("stop")       # two lower tones: the take has ended

Silent when HANDCAL_SOUND=0, and on the offscreen / minimal Qt platforms (nobody hears those windows:
the tests). `played` keeps what would have been played (for tests); `set_player(fn)` replaces the
output (fn(name, wav_path)).
"""
from __future__ import annotations

import io
import logging
import os
import shutil
import sys
import tempfile
import wave
from pathlib import Path

import numpy as np

from handcal.core.options import check_choice

log = logging.getLogger(__name__)

RATE_HZ = 22050
# name: ((frequency Hz, seconds), ...) with a short gap between tones
TONES = {"start": ((880.0, 0.15),), "stop": ((660.0, 0.12), (440.0, 0.18))}
GAP_S = 0.06
_LINUX_PLAYERS = ("paplay", "pw-play", "aplay")

played: list[str] = []
_player = None
_files: dict[str, Path] = {}


def tone_wav(name: str) -> bytes:
    """The WAV bytes (16-bit mono) of a named sound: sine tones with 10-ms fades (no clicks)."""
    parts = []
    for i, (f, d) in enumerate(TONES[name]):
        t = np.arange(int(d * RATE_HZ)) / RATE_HZ
        env = np.minimum(1.0, np.minimum(t, d - t) / 0.01)
        parts.append(0.4 * np.sin(2 * np.pi * f * t) * env)
        if i < len(TONES[name]) - 1:
            parts.append(np.zeros(int(GAP_S * RATE_HZ)))
    pcm = (np.concatenate(parts) * 32767).astype("<i2").tobytes()
    buf = io.BytesIO()
    with wave.open(buf, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(RATE_HZ)
        w.writeframes(pcm)
    return buf.getvalue()


def enabled() -> bool:
    if os.environ.get("HANDCAL_SOUND", "").strip() == "0":
        return False
    return os.environ.get("QT_QPA_PLATFORM", "").split(":")[0] not in ("offscreen", "minimal")


def set_player(fn) -> None:
    """Use fn(name, wav_path) to play (None: the platform's player)."""
    global _player
    _player = fn


def _wav_file(name: str) -> Path:
    path = _files.get(name)
    if path is None or not path.is_file():
        fd, tmp = tempfile.mkstemp(prefix=f"handcal-{name}-", suffix=".wav")
        with os.fdopen(fd, "wb") as f:
            f.write(tone_wav(name))
        path = _files[name] = Path(tmp)
    return path


def _platform_play(name: str, path: Path) -> None:
    if sys.platform.startswith("win"):
        import winsound
        winsound.PlaySound(str(path), winsound.SND_FILENAME | winsound.SND_ASYNC)
        return
    players = ("afplay",) if sys.platform == "darwin" else _LINUX_PLAYERS
    exe = next((shutil.which(p) for p in players if shutil.which(p)), None)
    if exe is not None:
        from PySide6 import QtCore
        args = ["-q", str(path)] if Path(exe).stem == "aplay" else [str(path)]   # not paplay: it has no -q
        if QtCore.QProcess.startDetached(exe, args)[0]:
            return
    from PySide6 import QtWidgets
    QtWidgets.QApplication.beep()


def play(name: str) -> None:
    """Play a named sound (see TONES) without waiting; never raises."""
    check_choice(name, TONES, what="sound ")
    played.append(name)
    del played[:-100]
    if _player is None and not enabled():
        return
    try:
        path = _wav_file(name)
        (_player or _platform_play)(name, path)
    except Exception as exc:                 # a sound is a courtesy: never stop a recording for it
        log.info("sound %s not played: %s", name, exc)
