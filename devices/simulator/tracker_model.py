"""The virtual optical tracker: 60 Hz frames, 0.1 mm noise, occlusion gaps (NaN, never dropped rows)."""
from __future__ import annotations

import numpy as np

from handcal.hand_model.marker_labels import DORSUM_LABELS

RATE_HZ = 60.0
NOISE_MM = 0.1


def frame_times(duration_s: float, rate_hz: float = RATE_HZ) -> np.ndarray:
    """(frames,) k / rate for every frame inside [0, duration_s)."""
    return np.arange(int(np.floor(duration_s * rate_hz))) / rate_hz


def occlusion_mask(n_frames: int, labels, fraction: float, rng: np.random.Generator,
                   mean_gap_s: float = 0.25, rate_hz: float = RATE_HZ) -> np.ndarray:
    """(frames, n_labels) bool, True = occluded: stretches of frames per marker covering about
    `fraction` of all samples (digit markers ~1.2x as often as dorsum markers ~0.5x)."""
    labels = tuple(labels)
    mask = np.zeros((n_frames, len(labels)), dtype=bool)
    if fraction <= 0 or n_frames == 0:
        return mask
    weight = np.array([0.5 if lab in DORSUM_LABELS else 1.2 for lab in labels])
    weight *= len(labels) / weight.sum()
    mean_gap = max(2.0, mean_gap_s * rate_hz)
    for j in range(len(labels)):
        target = min(int(round(fraction * weight[j] * n_frames)), n_frames)
        covered = 0
        for _ in range(10000):
            if covered >= target:
                break
            length = int(min(max(2, rng.geometric(1.0 / mean_gap)), target - covered + 1, n_frames))
            start = int(rng.integers(0, n_frames - length + 1))
            mask[start:start + length, j] = True
            covered = int(mask[:, j].sum())
    return mask


def sample_markers(points_lab, rng: np.random.Generator, occlusion: float = 0.02,
                   noise_mm: float = NOISE_MM, labels=None):
    """True lab positions (frames, n, 3) -> (measured points with NaN where occluded, mask (frames, n))."""
    pts = np.asarray(points_lab, dtype=float)
    labels = tuple(labels) if labels is not None else tuple(str(i) for i in range(pts.shape[1]))
    mask = occlusion_mask(pts.shape[0], labels, occlusion, rng)
    measured = pts + rng.normal(0.0, noise_mm, pts.shape)
    measured[mask] = np.nan
    return measured, mask
