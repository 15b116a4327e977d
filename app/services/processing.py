"""`Processing`: the calibration pipeline on the session, and what comes of it (no Qt).

`run` calls `handcal.calibration.pipeline.process_session` on the session folder (from a worker thread, with
`progress(fraction, message)` and `cancel() -> bool`; the simulated subject waits meanwhile), keeps the
result (`ProcessState`) and whether a take changed since (`stale`); `export` writes calibration.json and
report.html into the session folder. Also: the review verdict (once per result), the run's warnings,
the exported files' paths, the processed DIP-PIP coupling the live angles follow.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable

if TYPE_CHECKING:
    from handcal.calibration.pipeline import ProcessResult


@dataclass
class ProcessState:
    result: ProcessResult | None = None
    stale: bool = True                    # a trial changed since the last run
    exported: tuple = field(default_factory=tuple)   # (calibration_path, report_path)


log = logging.getLogger(__name__)


class Processing:
    """folder() -> the session folder; marker_set() -> 'reference' | 'ik' (the angles the glove is calibrated
    against); simulated_hand() -> the simulated sources' hand (held still while processing) or None."""

    def __init__(self, folder: Callable, marker_set: Callable[[], str] = lambda: "reference",
                 simulated_hand: Callable = lambda: None):
        self._folder = folder
        self._marker_set = marker_set
        self._simulated_hand = simulated_hand
        self.state = ProcessState()
        self._verdict = (None, None, None)   # (ProcessResult, its ReviewVerdict or None, why there is none)

    def reset(self) -> None:
        """Forget the result (a new or resumed session)."""
        self.state = ProcessState()

    def mark_stale(self) -> None:
        self.state.stale = True

    def options(self):
        from handcal.calibration.pipeline import ProcessOptions
        if self._marker_set() == "reference":
            return ProcessOptions()             # `handcal process`'s defaults: the fingers on best, the thumb on the reference
        return ProcessOptions(calibrate_against={"fingers": "ik", "thumb": "ik"})

    def run(self, progress=None, cancel=None) -> ProcessResult:
        """The pipeline on the session folder (call from a worker thread). Stores and returns the result;
        `handcal.core.progress.Cancelled` when cancel() said so (the earlier result stays)."""
        from contextlib import nullcontext

        from handcal.calibration.pipeline import process_session
        hand = self._simulated_hand()
        # the simulated subject waits meanwhile (its clock stands still), not competing for the CPU
        with hand.hold() if hand is not None else nullcontext():
            result = process_session(self._folder(), self.options(), progress=progress, cancel=cancel)
        self.state.result, self.state.stale, self.state.exported = result, False, ()
        return result

    def export(self) -> tuple[Path, Path]:
        """calibration.json + report.html into the session folder (write_outputs, atomic)."""
        from handcal.calibration.pipeline import write_outputs
        if self.state.result is None:
            raise RuntimeError("nothing processed yet")
        paths = tuple(Path(p) for p in write_outputs(self.state.result, self._folder()))
        self.state.exported = paths
        return paths

    def review_verdict(self):
        """handcal.calibration.checks.verdict.review_verdict of the last processing result (once per result), or
        None: no result, or its verdict could not be made (`verdict_error` says why; logged once)."""
        r = self.state.result
        if r is None:
            return None
        if self._verdict[0] is not r:
            from handcal.calibration.checks.verdict import review_verdict
            try:
                self._verdict = (r, review_verdict(r), None)
            except Exception as exc:        # the pages' boundary: the evidence still shows, they say why
                log.exception("review verdict")
                self._verdict = (r, None, str(exc))
        return self._verdict[1]

    def verdict_error(self) -> str | None:
        """Why the last result has no verdict (the exception's text), else None."""
        self.review_verdict()
        return self._verdict[2] if self._verdict[0] is self.state.result else None

    def run_warnings(self) -> list:
        """What the last processing run found (handcal.core.notices.Notice: warnings, then notes), those of one
        cause joined into one (`Warnings.grouped`)."""
        r = self.state.result
        if r is None:
            return []
        grouped = r.warnings.grouped()
        return [n for n in grouped if n.kind == "warning"] + [n for n in grouped if n.kind != "warning"]

    def fitted_coupling(self) -> dict:
        """The processed session's DIP-PIP coupling per finger (the live DIP follows it), else {} (the paper's)."""
        from handcal.calibration.live.live_angles import fitted_coupling
        r = self.state.result
        return fitted_coupling(r.personalised) if r is not None else {}

    @property
    def report_path(self) -> Path | None:
        """report.html of the last export, or None."""
        paths = self.state.exported
        return Path(paths[1]) if len(paths) > 1 else None

    @property
    def calibration_path(self) -> Path | None:
        """The calibration.json this session exported (None before Export)."""
        paths = self.state.exported
        return Path(paths[0]) if paths else None
