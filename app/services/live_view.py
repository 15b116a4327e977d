"""`LiveView`: the live angle estimator the recording pages plot, and the worker refreshing it (no Qt).

One `handcal.calibration.live.live_angles.LiveAngleEstimator` per subject, marker set, session and processing result,
made with the default geometry and at once refreshed from the session's takes so far in a worker
thread (`LiveGeometry.from_session`, 0.15-2 s); the new geometry is swapped in as one attribute, so the
plots go on meanwhile. A newer refresh wins over an older one still running.
"""
from __future__ import annotations

import logging
import threading
from typing import Callable

log = logging.getLogger(__name__)


class LiveView:
    """subject(), marker_set(), folder() (the session folder or None), files_mode() (markers come as files:
    nothing to refresh from), result() (the last ProcessResult or None: its DIP-PIP coupling)."""

    def __init__(self, subject: Callable, marker_set: Callable[[], str], folder: Callable,
                 files_mode: Callable[[], bool] = lambda: False, result: Callable = lambda: None):
        self._subject = subject
        self._marker_set = marker_set
        self._folder = folder
        self._files_mode = files_mode
        self._result = result
        self._live = None                    # the LiveAngleEstimator the recording pages plot
        self._live_key = None
        self._live_gen = 0
        self._live_lock = threading.Lock()
        self._live_threads: list[threading.Thread] = []
        self.error: str | None = None        # why the last geometry update failed (the plot goes on)
        self._take = None                    # the take in progress (begin_take)
        self._seen = None                    # the geometry `text` last described, and when its zero changed
        self._zero_changed: str | None = None

    def estimator(self):
        """The live angle estimator the recording pages plot (handcal.calibration.live.live_angles.LiveAngleEstimator),
        one per subject, marker set, session and processing result; None without a subject. Made with the
        default geometry and at once refreshed from the session's takes (`refresh_live_geometry`)."""
        subject, marker_set = self._subject(), self._marker_set()
        if subject is None:
            return None
        result = self._result()
        key = (subject, marker_set, self._folder(), id(result) if result is not None else None)
        if self._live is None or key != self._live_key:
            from handcal.calibration.live.live_angles import LiveAngleEstimator, fitted_coupling
            s = subject
            coupling = fitted_coupling(result.personalised) if result is not None else {}
            self._live = LiveAngleEstimator(s.hand_length_mm, s.palm_width_mm, s.side, marker_set=marker_set,
                                            coupling=coupling)
            self._seen, self._zero_changed = None, None
            self._live_key = key
            self.refresh()
        return self._live

    # ------------------------------------------------------------ the take in progress
    def begin_take(self, kind: str, rate_hz: float) -> None:
        """A take of `kind` starts: the estimator keeps its frames and angles; `tick` refits the take's own
        centres from them as it goes (`handcal.calibration.live.live_angles.REFIT_KINDS`)."""
        est = self._live
        self._take = None
        if est is None:
            return
        from handcal.calibration.live.live_angles import REFIT_EVERY_S
        est.begin_take()
        self._take = {"kind": kind, "rate": float(rate_hz) or 60.0, "due": REFIT_EVERY_S, "est": est}

    def tick(self) -> bool:
        """During a take (the page's timer): every REFIT_EVERY_S of its frames, refit the take's own centres
        in a worker thread from the frames so far and swap the geometry in if the fits pass their check
        (the plots draw their window again on it). True if a refit was started."""
        take, folder = self._take, self._folder()
        if take is None or folder is None or self._files_mode() or take["est"] is not self._live:
            return False
        from handcal.calibration.live.live_angles import REFIT_EVERY_S, REFIT_KINDS
        est = take["est"]
        if take["kind"] not in REFIT_KINDS or any(t.is_alive() for t in self._live_threads):
            return False
        so_far = est.take_markers(take["rate"])
        if so_far is None or so_far.n_frames / take["rate"] < take["due"]:
            return False
        take["due"] = so_far.n_frames / take["rate"] + REFIT_EVERY_S
        marker_set, kind = self._marker_set(), take["kind"]
        with self._live_lock:
            self._live_gen += 1
            gen = self._live_gen

        def work():                          # worker thread: plain Python, no Qt
            from handcal.calibration.live.live_angles import LiveGeometry
            try:
                geometry = LiveGeometry.from_session(folder, marker_set, partial=(kind, so_far))
            except Exception as exc:         # the live view must never stop the wizard
                log.warning("live angles: refit during the take failed: %s", exc)
                return
            with self._live_lock:
                if geometry is not None and gen == self._live_gen and est is self._live and self._take is take:
                    est.set_geometry(geometry)

        th = threading.Thread(target=work, name="live-refit", daemon=True)
        self._live_threads = [t for t in self._live_threads if t.is_alive()] + [th]
        th.start()
        return True

    def end_take(self):
        """The take ends: (values (n, C) degrees as the plot showed them, columns, {column: why not shown}),
        or None without a live estimator; a refit still running is not swapped in any more."""
        take, self._take = self._take, None
        if take is None:
            return None
        est = take["est"]
        with self._live_lock:
            self._live_gen += 1                # a refit still running does not land after the take
        values = est.take_angles()
        est.end_take()
        return None if values is None else (values, tuple(est.columns), dict(est.untrusted), take["rate"])

    def geometry(self):
        """The geometry the live plots rest on now (handcal.calibration.live.live_angles.LiveGeometry), None without one."""
        return self._live.geometry if self._live is not None else None

    def refresh(self) -> bool:
        """Recompute the live estimator's geometry from the session's takes so far in a worker thread
        (`LiveGeometry.from_session`, 0.15-2 s) and swap it in (`set_geometry`: one attribute, the plots go on
        meanwhile). A newer request wins over an older one still running. False if there is nothing to
        build from (no estimator or session yet, or marker files from the lab's tracker)."""
        est, folder = self._live, self._folder()
        if est is None or folder is None or self._files_mode() or not (folder / "session.json").is_file():
            return False
        marker_set = self._marker_set()
        with self._live_lock:
            self._live_gen += 1
            gen = self._live_gen

        def work():                          # worker thread: plain Python, no Qt
            from handcal.calibration.live.live_angles import LiveGeometry
            try:
                geometry = LiveGeometry.from_session(folder, marker_set)
            except Exception as exc:         # the live view must never stop the wizard
                log.warning("live angles: geometry of %s not updated: %s", folder, exc)
                self.error = str(exc)
                return
            with self._live_lock:
                if gen == self._live_gen and est is self._live:
                    est.set_geometry(geometry)
                    self.error = None

        th = threading.Thread(target=work, name="live-geometry", daemon=True)
        self._live_threads = [t for t in self._live_threads if t.is_alive()] + [th]
        th.start()
        return True

    @property
    def pending(self) -> bool:
        """A geometry update is still being computed."""
        return any(t.is_alive() for t in self._live_threads)

    def wait(self, timeout_s: float = 60.0) -> bool:
        """Wait for the geometry updates under way (tests, shutdown); True if none is left running."""
        for t in list(self._live_threads):
            t.join(timeout_s)
        return not self.pending

    def text(self) -> str:
        """Plain words under the live plots: what the angles rest on, and whether an update is coming."""
        est = self._live
        if est is None:
            return ""
        geo = est.geometry
        if geo is not self._seen:
            if self._seen is not None and geo.zero_text != self._seen.zero_text:
                import time
                self._zero_changed = time.strftime("%H:%M:%S")
            self._seen = geo
        text = geo.zero_text
        if self._zero_changed:
            text = text[:-1] + f"; changed at {self._zero_changed} (lines redrawn on it)."
        text += " " + est.description
        if self.pending:
            text += " Updating from the latest take..."
        elif self.error:
            text += " (The latest take could not be used for the live angles.)"
        return text
