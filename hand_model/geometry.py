"""Row-wise vector helpers and rigid fits: the one home of the small geometry every package uses.

Shapes are time-first: vectors (N, 3), one row a frame; a fixed vector (3,) where said. Millimetres for
positions; the helpers themselves are unit-free.

    dot, cross, apply, unit   (N,3) row-wise, written out by components (fast for small fixed sizes)
    normalise                 any (..., 3), NaN-safe (a zero or NaN vector gives NaN, no warning)
    kabsch                    per-frame rigid fit of a template to points with NaN = not seen
    kabsch_weighted           per-frame weighted rigid fit (weights 0 = not used)
"""
from __future__ import annotations

import numpy as np

# Small fixed-size products are written out by components: BLAS (matmul) on (N,3) x (3,3) is slow
# and thread-hungry on a busy 2-core machine.

def dot(a, b) -> np.ndarray:
    """(N,) row-wise dot product of (N,3) arrays (either may be a fixed (3,))."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.ndim == 1:
        a, b = b, a
    if b.ndim == 1:
        return a[:, 0] * b[0] + a[:, 1] * b[1] + a[:, 2] * b[2]
    return a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1] + a[:, 2] * b[:, 2]


def apply(M, v) -> np.ndarray:
    """(N,3) rows M @ v_i for a fixed (3,3) M and v (N,3) (= v @ M.T)."""
    M = np.asarray(M, float)
    out = np.empty(np.shape(v))
    v0, v1, v2 = v[:, 0], v[:, 1], v[:, 2]
    for r in range(3):
        out[:, r] = M[r, 0] * v0 + M[r, 1] * v1 + M[r, 2] * v2
    return out


def cross(a, b) -> np.ndarray:
    """(N,3) row-wise cross product (either may be a fixed (3,))."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    n = a.shape[0] if a.ndim == 2 else b.shape[0]
    out = np.empty((n, 3))
    a0, a1, a2 = (a[..., 0], a[..., 1], a[..., 2])
    b0, b1, b2 = (b[..., 0], b[..., 1], b[..., 2])
    out[:, 0] = a1 * b2 - a2 * b1
    out[:, 1] = a2 * b0 - a0 * b2
    out[:, 2] = a0 * b1 - a1 * b0
    return out


def unit(v) -> np.ndarray:
    """(N,3) rows scaled to unit length."""
    return v / np.sqrt(dot(v, v))[:, None]


def normalise(v) -> np.ndarray:
    """v (..., 3) scaled to unit length along the last axis; NaN (no warning) where its length is 0 or NaN."""
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / n


def kabsch(template: np.ndarray, points: np.ndarray, min_points: int = 3):
    """Rigid fit per frame: R (N,3,3), t (N,3) with points_hand ~ R @ points + t.

    template (n,3) in the target frame, points (N,n,3) in the source frame, NaN = missing. Frames with fewer
    than `min_points` visible points give NaN. Vectorised (stacked SVD).
    """
    pts = np.asarray(points, float)
    n_frames = pts.shape[0]
    vis = np.isfinite(pts).all(axis=2) & np.isfinite(template).all(axis=1)[None, :]
    w = vis.astype(float)
    cnt = w.sum(axis=1)
    ok = cnt >= min_points
    p = np.where(vis[..., None], pts, 0.0)
    q = np.where(vis[..., None], np.nan_to_num(template)[None], 0.0)
    safe = np.maximum(cnt, 1.0)[:, None]
    pc = p.sum(axis=1) / safe
    qc = q.sum(axis=1) / safe
    pd = (p - pc[:, None]) * w[..., None]
    qd = (q - qc[:, None]) * w[..., None]
    h = np.einsum("nki,nkj->nij", pd, qd)          # source x target
    u, _, vt = np.linalg.svd(h)
    det = np.linalg.det(np.einsum("nij,njk->nik", vt.transpose(0, 2, 1), u.transpose(0, 2, 1)))
    d = np.ones((n_frames, 3))
    d[:, 2] = np.sign(det)
    d[d == 0] = 1.0
    r = np.einsum("nji,nj,nkj->nik", vt, d, u)      # V diag(d) U^T
    t = qc - np.einsum("nij,nj->ni", r, pc)
    r[~ok] = np.nan
    t[~ok] = np.nan
    return r, t


def kabsch_weighted(ref: np.ndarray, target: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted rigid fits, one per frame: R (F,3,3), t (F,3) minimising sum_i w_i |R ref_i + t - target_i|^2.

    ref (g,3) or (F,g,3); target (F,g,3) (NaN allowed where the weight is 0); weights (F,g) >= 0.
    """
    w = np.asarray(weights, float)
    tgt = np.where(w[..., None] > 0, target, 0.0)
    ref = np.broadcast_to(ref, tgt.shape)
    sw = w.sum(axis=1, keepdims=True)
    sw = np.where(sw > 0, sw, 1.0)
    ca = np.einsum("fi,fij->fj", w, ref) / sw
    cb = np.einsum("fi,fij->fj", w, tgt) / sw
    h = np.einsum("fi,fij,fik->fjk", w, ref - ca[:, None], tgt - cb[:, None])
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.matmul(vt.transpose(0, 2, 1), u.transpose(0, 2, 1))))
    d = np.where(d == 0, 1.0, d)
    dm = np.zeros_like(h)
    dm[:, 0, 0] = dm[:, 1, 1] = 1.0
    dm[:, 2, 2] = d
    r = vt.transpose(0, 2, 1) @ dm @ u.transpose(0, 2, 1)
    t = cb - np.einsum("fjk,fk->fj", r, ca)
    return r, t
