"""`MarkerCheck`: before the first take, what the tracker's markers allow for the chosen method (no Qt).

The labels come from the live tracker (simulator, replay, LSL: its marker names after the map) or, with
marker files from the lab's tracker, from a lab file the operator checked (`note_checked_file`: its labels,
read with the files label map in use). `handcal.calibration.checks.marker_support` says what the method can compute from
them. The first take waits until that is known and is either the whole calibration, or a reduced one the
operator agreed to (`accept_reduced`); a set that allows no angle blocks. Once agreed, the takes are expected
to hold only the labels there were (`expected_labels`: the quality gate and the import ask for those).
"""
from __future__ import annotations

from typing import Callable

from handcal.devices.labels import is_cluster_label


class MarkerCheck:
    """devices: DeviceManager (the tracker, files mode and its label map); marker_set() -> 'reference' | 'ik'."""

    def __init__(self, devices, marker_set: Callable[[], str]):
        self._devices = devices
        self._marker_set = marker_set
        self.checked_file: str | None = None          # files mode: the lab file checked (its name)
        self._checked_labels: tuple = ()              # ... and its labels as in the file
        self._agreed = None                           # (method, present labels) the operator agreed to

    def note_checked_file(self, labels, where: str) -> None:
        """Files mode: a lab file's labels (as written in it) were checked; what they allow is judged with the
        files label map in use whenever it is asked."""
        self._checked_labels = tuple(labels)
        self.checked_file = str(where)

    def _present(self):
        """(spec labels, dorsum cluster labels) the markers have, or None when not known yet."""
        dev = self._devices
        if dev.files_mode:
            if not self._checked_labels:
                return None
            try:
                match = dev.check_label_map_for(self._checked_labels, dev.files_label_map())
            except Exception:                        # InputError: the map does not fit this file
                return (), ()
            return tuple(match.mapping), tuple(match.dorsum)
        src = dev.tracker
        if src is None:
            return None
        names = tuple(src.names)
        return names, tuple(n for n in names if is_cluster_label(n))

    def support(self):
        """handcal.calibration.checks.marker_support.MarkerSupport of the current markers and method, or None (files mode
        before a lab file was checked, or no tracker)."""
        from handcal.calibration.checks.marker_support import marker_support
        present = self._present()
        if present is None:
            return None
        return marker_support(present[0], self._marker_set(), present[1])

    def accept_reduced(self, yes: bool = True) -> None:
        """The operator agrees (or no longer) to the reduced calibration the current markers allow."""
        s = self.support()
        self._agreed = (s.method, s.present) if yes and s is not None and s.level == "reduced" else None

    @property
    def reduced_accepted(self) -> bool:
        s = self.support()
        return s is not None and s.level == "reduced" and self._agreed == (s.method, s.present)

    def ready(self) -> bool:
        """The first take may be recorded: the whole calibration is possible, or the reduced one is agreed."""
        s = self.support()
        return s is not None and (s.level == "full" or (s.level == "reduced" and self.reduced_accepted))

    def expected_labels(self, method_labels) -> tuple:
        """The labels each take should hold: the method's set, or, a reduced calibration agreed, those of it
        there are."""
        if self.reduced_accepted:
            present = set(self.support().present)
            return tuple(lab for lab in method_labels if lab in present)
        return tuple(method_labels)

    def record(self) -> dict | None:
        """session.json `wizard.marker_check`: what the markers allowed and whether a reduced calibration was
        agreed (None before anything was checked)."""
        s = self.support()
        if s is None:
            return None
        out = {**s.to_dict(), "reduced_accepted": self.reduced_accepted}
        if self._devices.files_mode and self.checked_file:
            out["checked_file"] = self.checked_file
        return out
