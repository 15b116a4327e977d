"""Progress and cancellation of the long back-end computations (the CLI's runs, the wizard's worker).

A long step takes two plain callables, never a Qt object: `progress(fraction: float, message: str)`
(fraction 0..1 of that step) and `cancel() -> bool`. When `cancel()` returns True at one of its checks,
the step raises `Cancelled`; the wizard's worker (`app/worker.py`) catches exactly this class.
This module imports nothing of ours, so every module may use it without an import cycle.
"""
from __future__ import annotations

from typing import Callable

Progress = Callable[[float, str], None]
Cancel = Callable[[], bool]


class Cancelled(Exception):
    """Raised by a long step when its `cancel()` callable returns True."""

    def __init__(self, message: str = "cancelled by the operator"):
        super().__init__(message)


def check_cancel(cancel: Cancel | None, message: str | None = None) -> None:
    """Raise `Cancelled` (with `message`, else the default one) if `cancel` is given and returns True."""
    if cancel is not None and cancel():
        raise Cancelled() if message is None else Cancelled(message)


class Steps:
    """One run made of stages: maps each stage's own 0..1 progress onto its slice of the whole
    (`stage(hi, message)` starts the slice from the previous stage's end to `hi`) and checks `cancel`
    at every stage's start (`check()`)."""

    def __init__(self, progress: Progress | None, cancel: Cancel | None):
        self.progress, self.cancel = progress, cancel
        self.lo, self.hi = 0.0, 0.0

    def stage(self, hi: float, message: str) -> "Steps":
        self.check()
        self.lo, self.hi = self.hi, hi
        self(0.0, message)
        return self

    def __call__(self, fraction: float, message: str = "") -> None:
        if self.progress is not None:
            self.progress(self.lo + (self.hi - self.lo) * min(max(fraction, 0.0), 1.0), message)

    def check(self) -> None:
        check_cancel(self.cancel)
