"""`FitQuality`: what every centre-of-rotation fit reports (residual, spread, range of motion, frames, ok and
why not), `judge` deciding it, and the fits' shared serialisation helpers (`FORMAT_VERSION`, `as_list`)."""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

FORMAT_VERSION = 1


@dataclass(frozen=True)
class FitQuality:
    """rms_mm: rms residual; spread_mm: rms spread of the centre over bootstrap resamples; rom_deg: range
    of the movement angle seen; n_frames used; ok False with a plain-words reason when poor."""

    rms_mm: float
    spread_mm: float
    rom_deg: float
    n_frames: int
    ok: bool
    reason: str = ""

    def to_dict(self):
        return {k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d):
        return cls(float(d["rms_mm"]), float(d["spread_mm"]), float(d["rom_deg"]), int(d["n_frames"]),
                   bool(d["ok"]), str(d.get("reason", "")))


def judge(rms, spread, rom_deg, n, min_rom_deg, min_frames, max_spread_mm=3.0, max_rms_mm=3.0) -> FitQuality:
    reasons = []
    if n < min_frames:
        reasons.append(f"only {n} usable frames (need {min_frames})")
    if not np.isfinite(rom_deg) or rom_deg < min_rom_deg:
        reasons.append(f"too little motion: {rom_deg:.0f} deg seen (need {min_rom_deg:.0f})")
    if np.isfinite(spread) and spread > max_spread_mm:
        reasons.append(f"unstable centre: it moves {spread:.1f} mm between halves of the data")
    if np.isfinite(rms) and rms > max_rms_mm:
        reasons.append(f"markers do not move as a joint would: residual {rms:.1f} mm")
    if not np.isfinite(rms):
        reasons.append("no fit")
    return FitQuality(float(rms), float(spread), float(rom_deg), int(n), not reasons, "; ".join(reasons))


def as_list(v):
    """An array as a JSON list of floats (None stays None)."""
    return None if v is None else np.asarray(v, float).tolist()
