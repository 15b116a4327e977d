"""The DIP-PIP coupling of one finger: DIP as a monotone function of PIP (radians in, radians out).

One form covers every model handcal fits (`handcal.calibration.personalised.coupling_fit`): the slope dDIP/dPIP is piecewise linear
through knots (t_k, s_k), constant beyond the end knots, and DIP(t_0) = offset:

    DIP(p) = offset + integral from t_0 to p of s(x) dx

- "paper" / "proportional": one knot at 0, slope c, offset 0 (DIP = c PIP, the paper's Eq. 5);
- "affine": one knot at 0, slope b, offset a (DIP = a + b PIP);
- "monotone": K knots, slopes s_k >= 0 (a C1 piecewise-quadratic curve, non-decreasing where all s_k >= 0).
Vectorised over frames; no scipy.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

KINDS = ("paper", "proportional", "affine", "monotone")


def _ro(a) -> np.ndarray:
    arr = np.array(a, dtype=float).reshape(-1)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class DipCoupling:
    """kind (KINDS), knots (K,) rad increasing, slopes (K,) dDIP/dPIP at the knots, offset rad = DIP at knots[0]."""

    kind: str
    knots: np.ndarray
    slopes: np.ndarray
    offset: float = 0.0
    _cum: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"coupling kind: expected one of {', '.join(KINDS)}, got {self.kind!r}")
        t, s = _ro(self.knots), _ro(self.slopes)
        if t.size < 1 or t.shape != s.shape:
            raise ValueError(f"coupling: expected as many knots as slopes (at least one), got {t.size} and {s.size}")
        if not (np.isfinite(t).all() and np.isfinite(s).all() and np.isfinite(self.offset)):
            raise ValueError("coupling: expected finite knots, slopes and offset")
        if np.any(np.diff(t) <= 0):
            raise ValueError("coupling: expected strictly increasing knots")
        if not (np.all(s >= -1e-12) and np.all(s <= 3.0)):
            raise ValueError(f"coupling: expected slopes in [0, 3], got {np.round(s, 4).tolist()}")
        h = np.diff(t)
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (s[:-1] + s[1:]) * h)])
        set_ = object.__setattr__
        set_(self, "knots", t)
        set_(self, "slopes", s)
        set_(self, "offset", float(self.offset))
        set_(self, "_cum", _ro(cum))

    # ---- construction
    @classmethod
    def proportional(cls, c: float, kind: str = "proportional") -> "DipCoupling":
        return cls(kind, [0.0], [float(c)], 0.0)

    @classmethod
    def affine(cls, a_rad: float, b: float) -> "DipCoupling":
        return cls("affine", [0.0], [float(b)], float(a_rad))

    # ---- evaluation
    def __call__(self, p) -> np.ndarray:
        """DIP (rad) at PIP p (rad), any shape."""
        p = np.asarray(p, float)
        t, s, cum = self.knots, self.slopes, self._cum
        if t.size == 1:
            return self.offset + s[0] * (p - t[0])
        j = np.clip(np.searchsorted(t, p, side="right") - 1, 0, t.size - 2)
        u = p - t[j]
        h = t[j + 1] - t[j]
        inside = self.offset + cum[j] + s[j] * u + (s[j + 1] - s[j]) * u * u / (2 * h)
        below = self.offset + s[0] * (p - t[0])
        above = self.offset + cum[-1] + s[-1] * (p - t[-1])
        return np.where(p < t[0], below, np.where(p > t[-1], above, inside))

    def slope(self, p) -> np.ndarray:
        """dDIP/dPIP at PIP p (rad), any shape."""
        p = np.asarray(p, float)
        t, s = self.knots, self.slopes
        if t.size == 1:
            return np.full(p.shape, s[0])
        return np.interp(p, t, s)

    @property
    def ratio(self) -> float:
        """The proportional equivalent c (DIP = c PIP through the origin, least squares over 0...90 deg)."""
        p = np.linspace(0.0, np.pi / 2, 91)[1:]
        return float(np.clip((p @ self(p)) / (p @ p), 0.0, 2.0))

    @property
    def key(self) -> tuple:
        """Hashable identity (for caches)."""
        return (self.kind, self.knots.tobytes(), self.slopes.tobytes(), self.offset)

    # ---- JSON (degrees for the offset and knots: a file edge)
    def to_dict(self) -> dict:
        return {"kind": self.kind, "knots_deg": np.rad2deg(self.knots).tolist(), "slopes": self.slopes.tolist(),
                "offset_deg": float(np.rad2deg(self.offset))}

    @classmethod
    def from_dict(cls, d) -> "DipCoupling":
        try:
            return cls(d["kind"], np.deg2rad(d["knots_deg"]), d["slopes"], float(np.deg2rad(d.get("offset_deg", 0.0))))
        except (KeyError, TypeError) as e:
            raise ValueError(f"coupling_curve: malformed ({e})") from None


__all__ = ["DipCoupling", "KINDS"]
