"""`report.html`: one self-contained page (inline SVG, no external files) of a processed session."""
from __future__ import annotations

import html

import numpy as np

from calibration.svg_plot import plot_svg

_CSS = """
body{font-family:system-ui,sans-serif;margin:24px;color:#222;max-width:1400px}
h1{font-size:22px}h2{font-size:17px;margin-top:28px;border-bottom:1px solid #ccc}
table{border-collapse:collapse;margin:8px 0 16px}td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}
th{background:#f3f3f3}td:first-child,th:first-child{text-align:left}
.grid{display:flex;flex-wrap:wrap;gap:8px}.card{border:1px solid #ddd;padding:6px;border-radius:4px}
.note{color:#555;font-size:13px}.warn{color:#a40}
"""


def _table_html(table: dict) -> str:
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in table["columns"])
    body = "".join("<tr>" + "".join(f"<td>{html.escape(_fmt(v))}</td>" for v in row) + "</tr>"
                   for row in table["rows"])
    title = f"<h3>{html.escape(table.get('title', ''))}</h3>" if table.get("title") else ""
    note = f"<p class='note'>{html.escape(table['note'])}</p>" if table.get("note") else ""
    return f"{title}<table><tr>{head}</tr>{body}</table>{note}"


def _fmt(v) -> str:
    if isinstance(v, float):
        return "–" if not np.isfinite(v) else f"{v:.2f}"
    return "–" if v is None else str(v)


def _sensor_cards(sensor_plots: dict) -> str:
    cards = []
    for sensor, p in sensor_plots.items():
        angle = p.get("angle", "")
        fit = plot_svg([
            {"x": p.get("calib_raw", []), "y": p.get("calib_angle", []), "kind": "points", "label": "calibration"},
            {"x": p.get("valid_raw", []), "y": p.get("valid_ref", []), "kind": "points", "label": "validation (ref.)",
             "colour": "#333"},
            {"x": p.get("curve_raw", []), "y": p.get("curve_angle", []), "kind": "line", "label": "fitted curve",
             "colour": "#d62728"},
        ], title=f"{sensor} → {angle}", xlabel="raw counts", ylabel="angle (deg)")
        err_t = plot_svg([{"x": p.get("valid_time", []), "y": p.get("valid_error", []), "kind": "line"}],
                         title="validation error over time", xlabel="time (s)", ylabel="glove − ref. (deg)", hlines=(0,))
        err_r = plot_svg([{"x": p.get("valid_raw", []), "y": p.get("valid_error", []), "kind": "points"}],
                         title="validation error vs raw", xlabel="raw counts", ylabel="glove − ref. (deg)", hlines=(0,))
        model = html.escape(str(p.get("model", "")))
        cards.append(f"<div class='card'><div class='note'>{html.escape(sensor)}: model {model}</div>"
                     f"<div class='grid'>{fit}{err_t}{err_r}</div></div>")
    return "".join(cards)


def _coupling_cards(result) -> str:
    """Per finger: the session's reference DIP against PIP (the frames the coupling was fitted to), the fitted
    curve and the paper's line (Eq. 5)."""
    from hand_model.angles import DIP_COUPLING

    pers = getattr(result, "personalised", None)
    fits = getattr(pers, "coupling", None) or {}
    points = getattr(pers, "coupling_points", None) or {}
    cards = []
    for f, fit in fits.items():
        x, y, src = points.get(f, (np.zeros(0), np.zeros(0), ""))
        hi = float(np.nanmax(x)) if np.isfinite(x).any() else 100.0
        grid = np.linspace(0.0, max(hi, 10.0), 101)
        series = [{"x": x, "y": y, "kind": "points", "label": f"reference ({src})" if src else "reference"},
                  {"x": grid, "y": fit.predict(grid), "kind": "line", "colour": "#d62728",
                   "label": f"fitted: {fit.model_}"},
                  {"x": grid, "y": DIP_COUPLING[f] * grid, "kind": "line", "colour": "#2ca02c",
                   "label": f"paper c = {DIP_COUPLING[f]:.2f}"}]
        plot = plot_svg(series, title=f"{f}: DIP against PIP", xlabel="PIP f-e (deg)", ylabel="DIP f-e (deg)")
        note = html.escape(f"{fit.provenance_}; CV: {fit.cv_method_}" if fit.cv_method_ else fit.provenance_)
        cards.append(f"<div class='card'>{plot}<div class='note'>{note}</div></div>")
    return f"<div class='grid'>{''.join(cards)}</div>" if cards else ""


def render_report(result) -> str:
    """HTML text of the report for a `calibration.pipeline.ProcessResult`."""
    cal = result.calibration
    subj = cal.get("subject", {})
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>handcal report {html.escape(str(subj.get('id', '')))}"
             f"</title><style>{_CSS}</style></head><body>",
             f"<h1>Glove calibration: subject {html.escape(str(subj.get('id', '')))} ({html.escape(str(subj.get('side', '')))} hand, "
             f"{_fmt(subj.get('hand_length_mm'))} × {_fmt(subj.get('palm_width_mm'))} mm)</h1>",
             f"<p class='note'>Made {html.escape(str(cal.get('created', '')))} by handcal {html.escape(str(cal.get('program_version', '')))} "
             f"from {html.escape(str(result.session_path))}. Calibrated against: "
             f"{html.escape(', '.join(f'{k}: {v}' for k, v in cal.get('calibrated_against', {}).items()))}.</p>"]
    lag = cal.get("lag", {})
    detail = [str(lag.get("method", ""))]
    if lag.get("stderr_s") is not None:
        detail.append(f"± {1000 * float(lag['stderr_s']):.1f} ms standard error")
    if lag.get("peak_correlation") is not None:
        detail.append(f"peak correlation {float(lag['peak_correlation']):.2f}")
    if lag.get("note"):
        detail.append(str(lag["note"]))
    if lag.get("take_offsets_s"):
        detail.append("per-take offsets " + ", ".join(f"{k} {1000 * float(v):.0f} ms"
                                                      for k, v in lag["take_offsets_s"].items()))
    parts.append(f"<h2>Glove-to-tracker lag</h2><p>{_fmt(1000 * float(cal.get('lag_s', float('nan'))))} ms "
                 f"({html.escape('; '.join(d for d in detail if d))}). Calibrated angles are written on the "
                 "tracker's clock: glove time minus this lag.</p>")
    parts.append("<h2>Data quality</h2>")
    parts.append(_table_html(result.tables["gaps"]) if "gaps" in result.tables else "")
    if result.skipped:
        parts.append("<p class='warn'>Skipped:</p><ul>" + "".join(f"<li>{html.escape(s)}</li>" for s in result.skipped) + "</ul>")
    parts.append("<h2>Accuracy tables</h2>")
    for name, table in result.tables.items():
        if name != "gaps":
            parts.append(_table_html(table))
    coupling = _coupling_cards(result)
    if coupling:
        parts.append("<h2>DIP–PIP coupling: reference DIP against PIP, the fitted curve and the paper's line</h2>"
                     "<p class='note'>Neither the single DIP marker of the inverse kinematics nor the glove sees "
                     "the DIP joint: both infer it from PIP through this curve (the coupling table above gives "
                     "its cross-validated error and the glove's DIP error on the validation trials).</p>")
        parts.append(coupling)
    parts.append("<h2>Sensors: fit and validation error (cf. the paper's Figs. 7–9)</h2>")
    parts.append(_sensor_cards(result.sensor_plots))
    parts.append("</body></html>")
    return "\n".join(parts)
