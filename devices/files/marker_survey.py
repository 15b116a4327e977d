"""What a marker file holds, before it is used: `handcal labels FILE` and the wizard's files-mode table.

    survey_marker_file(path, labels=None, unit_scale=1.0, rate_hz=None, window_s=None) -> MarkerSurvey

The file's own labels (as written), its rate, frames and gaps per label, and the suggested map onto the
spec labels (`handcal.devices.labels.suggest_label_map`: what matched and how, what is missing, which markers would
carry the hand frame). Nothing is renamed here: applying a map is `read_markers(path, map)`, keeping it is
`Session.labels` (session.json).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from handcal.core.units import UNIT_TO_MM
from handcal.devices.files.marker_files import MARKER_FORMATS, read_marker_file
from handcal.devices.gapfill import true_runs
from handcal.devices.labels import LabelSuggestion, suggest_label_map

FORMATS = {ext: fmt.name for ext, fmt in MARKER_FORMATS.items()}


@dataclass(frozen=True)
class LabelStats:
    """One file label: seen_fraction of the frames, n_gaps runs of missing frames, longest_gap_s."""
    label: str
    seen_fraction: float
    n_gaps: int
    longest_gap_s: float


@dataclass(frozen=True)
class MarkerSurvey:
    """path, format, rate_hz, n_frames, duration_s, units ('mm', or what was assumed) and whether the file
    states them, labels (LabelStats, file order, names as in the file), suggestion (LabelSuggestion), and
    hand_frame: the markers that would carry the hand frame (empty if fewer than three)."""
    path: Path
    format: str
    rate_hz: float
    n_frames: int
    duration_s: float
    units: str
    units_stated: bool
    labels: tuple
    suggestion: LabelSuggestion
    hand_frame: tuple

    def spec_of(self, label: str) -> str | None:
        """The spec label (or 'dorsum') the suggestion gives a file label, or None."""
        for spec, f in self.suggestion.mapping.items():
            if f == label:
                return spec
        return "dorsum" if label in self.suggestion.dorsum else None

    def to_dict(self) -> dict:
        return {"path": str(self.path), "format": self.format, "rate_hz": self.rate_hz, "n_frames": self.n_frames,
                "duration_s": self.duration_s, "units": self.units, "units_stated": self.units_stated,
                "labels": [{"label": s.label, "spec": self.spec_of(s.label), "seen_fraction": s.seen_fraction,
                            "n_gaps": s.n_gaps, "longest_gap_s": s.longest_gap_s} for s in self.labels],
                "suggested_map": self.suggestion.to_map(), "how": dict(self.suggestion.how),
                "preset": self.suggestion.preset, "missing": list(self.suggestion.missing),
                "hand_frame": list(self.hand_frame)}


def survey_marker_file(path, labels=None, unit_scale: float = 1.0, rate_hz: float | None = None,
                       window_s=None) -> MarkerSurvey:
    """Read `path` as it is (no map), measure it and suggest a map (`labels`: a map or preset to start
    from). unit_scale, rate_hz: as `read_markers`; window_s (start, end): only that part."""
    path = Path(path)
    m = read_marker_file(path, unit_scale=unit_scale, rate_hz=rate_hz)
    if window_s is not None:
        m = m.window(*window_s)
    seen = np.isfinite(m.points).all(axis=2)
    stats = []
    n = max(m.n_frames, 1)
    for i, lab in enumerate(m.labels):
        starts, ends = true_runs(~seen[:, i])
        longest = int((ends - starts).max()) if starts.size else 0
        stats.append(LabelStats(lab, float(seen[:, i].sum() / n), int(starts.size), longest / m.rate_hz))
    sug = suggest_label_map(m.labels, labels)
    frame = sug.hand_frame_labels
    stated = bool(m.extra.get("units_stated"))
    named = {scale: u for u, scale in UNIT_TO_MM.items()}
    unit = "mm" if stated or unit_scale == 1.0 else named.get(float(unit_scale), f"x{unit_scale:g}")
    return MarkerSurvey(path, FORMATS.get(path.suffix.lower(), path.suffix), float(m.rate_hz), m.n_frames,
                        m.n_frames / m.rate_hz, unit, stated, tuple(stats), sug, frame if len(frame) >= 3 else ())
