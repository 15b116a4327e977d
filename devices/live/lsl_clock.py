"""Lab Streaming Layer plumbing shared by the LSL modules: the lazy pylsl import and the clock map.

Every live source stamps its samples on one clock, `time.monotonic()` (`handcal.devices.live.sources`). LSL
stamps on `pylsl.local_clock()` (liblsl's `std::chrono::steady_clock`). On Linux both read
CLOCK_MONOTONIC, so they are the same clock; elsewhere (Windows before Python 3.13, where
`time.monotonic` is GetTickCount64) they differ by a constant. `LslClockMap.measure()` finds out:
it brackets `local_clock()` between two `time.monotonic()` readings; if every reading falls inside
its bracket the clocks are one and the offset is exactly 0, otherwise it is the median of the
bracket midpoints (good to the bracket width, a few microseconds).

    t_lsl = t_source + map.lsl_minus_source_s
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from handcal.core.errors import InputError

PYLSL_MIN = "1.16"


class LslUnavailable(RuntimeError):
    """pylsl (or the liblsl it ships) cannot be loaded; the message says what to install."""


def import_pylsl():
    """The `pylsl` module, imported lazily (it loads liblsl); LslUnavailable saying what to do if not."""
    try:
        import pylsl  # noqa: PLC0415 (lazy: loads a native library, not on the wizard's start-up path)
    except ImportError as exc:
        raise LslUnavailable(f"cannot import pylsl ({exc}); install it: pip install 'pylsl>={PYLSL_MIN}'") from exc
    except (OSError, RuntimeError) as exc:      # pylsl raises RuntimeError when liblsl is missing
        raise LslUnavailable(f"pylsl cannot load liblsl ({exc}); the pylsl wheel ships it for Linux x86-64, "
                             "Windows and macOS; elsewhere install liblsl and set PYLSL_LIB") from exc
    return pylsl


def lsl_errors(pylsl) -> tuple[type, type]:
    """pylsl's (TimeoutError, LostError) classes, wherever this pylsl version defines them."""
    import importlib

    for name in ("pylsl", "pylsl.util", "pylsl.pylsl"):
        try:
            mod = pylsl if name == "pylsl" else importlib.import_module(name)
        except ImportError:
            continue
        timeout, lost = getattr(mod, "TimeoutError", None), getattr(mod, "LostError", None)
        if isinstance(timeout, type) and isinstance(lost, type) and timeout is not TimeoutError:
            return timeout, lost
    raise LslUnavailable(f"pylsl {getattr(pylsl, '__version__', '?')} has no TimeoutError / LostError classes")


@dataclass(frozen=True)
class LslClockMap:
    """How the LSL clock relates to the sources' clock: t_lsl = t_source + lsl_minus_source_s.

    same_clock: every bracketed reading agreed (the offset is then exactly 0);
    uncertainty_s: half the narrowest bracket (how well the offset is known).
    """

    lsl_minus_source_s: float
    same_clock: bool
    uncertainty_s: float

    @classmethod
    def measure(cls, n: int = 25, source_clock=time.monotonic, lsl_clock=None) -> "LslClockMap":
        if lsl_clock is None:
            lsl_clock = import_pylsl().local_clock
        lo = np.empty(n)
        mid = np.empty(n)
        hi = np.empty(n)
        for i in range(n):
            a = source_clock()
            m = lsl_clock()
            b = source_clock()
            lo[i], mid[i], hi[i] = a, m, b
        inside = bool(np.all((mid >= lo) & (mid <= hi)))
        width = hi - lo
        if inside:
            return cls(0.0, True, float(width.min() / 2))
        return cls(float(np.median(mid - (lo + hi) / 2)), False, float(width.min() / 2))

    def to_lsl(self, t):
        """Source-clock seconds -> LSL seconds (same shape)."""
        return np.asarray(t, dtype=float) + self.lsl_minus_source_s

    def from_lsl(self, t):
        """LSL seconds -> source-clock seconds (same shape)."""
        return np.asarray(t, dtype=float) - self.lsl_minus_source_s


_MAP: LslClockMap | None = None


def clock_map() -> LslClockMap:
    """The process's LslClockMap (measured once)."""
    global _MAP
    if _MAP is None:
        _MAP = LslClockMap.measure()
    return _MAP


def check_stream_name(name: str, where: str = "--name") -> str:
    """An LSL stream name: non-empty printable text without control characters."""
    if not isinstance(name, str) or not name.strip() or any(ord(c) < 32 for c in name):
        raise InputError(where, f"{name!r} (expected a non-empty stream name without control characters)")
    return name.strip()
