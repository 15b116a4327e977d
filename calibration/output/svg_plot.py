"""Tiny dependency-free SVG plots for the self-contained report (lines and points, numpy in)."""
from __future__ import annotations

import html

import numpy as np

_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#8c564b")


def _nice_ticks(lo: float, hi: float, n: int = 5) -> np.ndarray:
    if not np.isfinite(lo) or not np.isfinite(hi) or hi <= lo:
        return np.array([lo]) if np.isfinite(lo) else np.array([0.0])
    raw = (hi - lo) / n
    mag = 10 ** np.floor(np.log10(raw))
    step = min((s * mag for s in (1, 2, 2.5, 5, 10) if s * mag >= raw), default=raw)
    return np.arange(np.ceil(lo / step) * step, hi + 1e-9 * step, step)


def _thin(x: np.ndarray, y: np.ndarray, max_points: int) -> tuple[np.ndarray, np.ndarray]:
    if x.size > max_points:
        idx = np.linspace(0, x.size - 1, max_points).astype(int)
        return x[idx], y[idx]
    return x, y


def _format_pairs(fmt: str, a: np.ndarray, b: np.ndarray, sep: str) -> str:
    """sep.join(fmt % (a_i, b_i)) in one formatting call (the report formats tens of thousands of points)."""
    if a.size == 0:
        return ""
    flat = np.column_stack([a, b]).ravel().tolist()
    return ((fmt + sep) * a.size)[: len(fmt + sep) * a.size - len(sep)] % tuple(flat)


LEGEND_ROW = 13           # px per legend row (the legend sits below the axes, never over the data)


def _legend_rows(labels, width: int, left: int) -> list[list[tuple[int, str]]]:
    """The legend's entries in rows that fit the plot's width: [[(series index, label), ...], ...]."""
    rows, row, used = [], [], 0
    for i, lab in labels:
        w = 14 + 6 * len(lab) + 12                  # swatch, text (about 6 px a character at 10 px), gap
        if row and used + w > width - left:
            rows.append(row)
            row, used = [], 0
        row.append((i, lab))
        used += w
    return rows + ([row] if row else [])


def plot_svg(series, title: str = "", xlabel: str = "", ylabel: str = "", width: int = 420, height: int = 260,
             hlines=(), max_points: int = 1500, band: float | None = None, band_label: str = "") -> str:
    """series: iterable of dicts {x, y, label, kind: 'line'|'points', colour?}. Returns an <svg> string.
    height is the axes' block; a legend (the series with a label) adds its rows below the x-axis label.
    hlines: dashed horizontal lines; band: a shaded ±band around 0 with dashed edges (the y range always
    shows it), band_label its legend text."""
    left, right, top, bottom = 52, 10, 24, 38
    pw, ph = width - left - right, height - top - bottom
    if band is not None:
        hlines = tuple(hlines) + (-band, band)
    prepared = []
    for i, s in enumerate(series):
        x = np.asarray(s["x"], float).ravel()
        y = np.asarray(s["y"], float).ravel()
        ok = np.isfinite(x) & np.isfinite(y)
        # a line breaks where a sample is missing: keep one NaN per gap as a break marker
        brk = ~ok & np.concatenate([[False], ok[:-1]]) if s.get("kind", "line") == "line" and not s.get("sort") \
            else np.zeros_like(ok)
        keep = ok | brk
        prepared.append((x[keep], y[keep], s, s.get("colour", _COLOURS[i % len(_COLOURS)])))
    xs = np.concatenate([p[0] for p in prepared] or [np.zeros(0)])
    ys = np.concatenate([p[1] for p in prepared] + [np.asarray(list(hlines), float)] or [np.zeros(0)])
    xs, ys = xs[np.isfinite(xs)], ys[np.isfinite(ys)]
    if xs.size == 0 or ys.size == 0:
        return (f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
                f'viewBox="0 0 {width} {height}">'
                f'<text x="10" y="20" font-size="12">{html.escape(title)}: no data</text></svg>')
    x0, x1 = float(xs.min()), float(xs.max())
    y0, y1 = float(ys.min()), float(ys.max())
    if x1 <= x0:
        x0, x1 = x0 - 1, x1 + 1
    if y1 <= y0:
        y0, y1 = y0 - 1, y1 + 1
    pad = 0.05 * (y1 - y0)
    y0, y1 = y0 - pad, y1 + pad

    def sx(v):
        return left + (v - x0) / (x1 - x0) * pw

    def sy(v):
        return top + ph - (v - y0) / (y1 - y0) * ph

    labels = [(i, s["label"]) for i, (x, y, s, _) in enumerate(prepared) if s.get("label") and np.isfinite(y).any()]
    if band is not None and band_label:
        labels.append((-1, band_label))
    legend = _legend_rows(labels, width, left)
    total = height + LEGEND_ROW * len(legend)
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{total}" viewBox="0 0 {width} {total}" '
           'font-family="sans-serif" font-size="10">',
           f'<rect x="{left}" y="{top}" width="{pw}" height="{ph}" fill="#fff" stroke="#999"/>',
           f'<text x="{left}" y="15" font-size="1.2em" font-weight="bold">{html.escape(title)}</text>']
    for t in _nice_ticks(x0, x1):
        out.append(f'<line x1="{sx(t):.1f}" y1="{top + ph}" x2="{sx(t):.1f}" y2="{top + ph + 4}" stroke="#666"/>'
                   f'<text x="{sx(t):.1f}" y="{top + ph + 14}" text-anchor="middle">{t + 0.0:g}</text>')
    for t in _nice_ticks(y0, y1):
        out.append(f'<line x1="{left}" y1="{sy(t):.1f}" x2="{left + pw}" y2="{sy(t):.1f}" stroke="#eee"/>'
                   f'<text x="{left - 4}" y="{sy(t) + 3:.1f}" text-anchor="end">{t + 0.0:g}</text>')
    if band is not None:
        yb0, yb1 = sy(min(band, y1)), sy(max(-band, y0))
        out.append(f'<rect class="band" x="{left}" y="{yb0:.1f}" width="{pw}" height="{max(yb1 - yb0, 0):.1f}" '
                   f'fill="#2ca02c" fill-opacity="0.10"/>')
    for h in hlines:
        out.append(f'<line x1="{left}" y1="{sy(h):.1f}" x2="{left + pw}" y2="{sy(h):.1f}" stroke="#888" stroke-dasharray="4 3"/>')
    for x, y, s, colour in prepared:
        if not np.isfinite(y).any():
            continue
        if s.get("kind", "line") == "points":
            x, y = _thin(x, y, max_points)
            dots = _format_pairs('<circle cx="%.1f" cy="%.1f" r="1.3"/>', sx(x), sy(y), "")
            out.append(f'<g fill="{colour}" fill-opacity="0.45">{dots}</g>')
        else:
            order = np.argsort(x, kind="stable") if s.get("sort") else slice(None)
            x, y = _thin(x[order], y[order], max_points)
            for seg in np.split(np.arange(x.size), np.flatnonzero(~np.isfinite(y))):
                seg = seg[np.isfinite(y[seg]) & np.isfinite(x[seg])]
                if seg.size < 2:
                    continue
                pts = _format_pairs("%.1f,%.1f", sx(x[seg]), sy(y[seg]), " ")
                out.append(f'<polyline fill="none" stroke="{colour}" stroke-width="1.4" points="{pts}"/>')
    out.append(f'<text x="{left + pw / 2}" y="{height - 6}" text-anchor="middle">{html.escape(xlabel)}</text>')
    for r, row in enumerate(legend):
        ly, lx = height + LEGEND_ROW * r + 6, left
        for i, lab in row:
            colour = prepared[i][3] if i >= 0 else "#2ca02c"
            opacity = ' fill-opacity="0.3"' if i < 0 else ""
            out.append(f'<g class="legend"><rect x="{lx}" y="{ly - 7}" width="8" height="8" fill="{colour}"{opacity}/>'
                       f'<text x="{lx + 12}" y="{ly}">{html.escape(lab)}</text></g>')
            lx += 14 + 6 * len(lab) + 12
    out.append(f'<text x="12" y="{top + ph / 2}" text-anchor="middle" transform="rotate(-90 12 {top + ph / 2})">'
               f'{html.escape(ylabel)}</text></svg>')
    return "".join(out)
