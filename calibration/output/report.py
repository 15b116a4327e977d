"""`report.html`: one self-contained page (inline SVG, no external files) of a processed session."""
from __future__ import annotations

import html

import numpy as np

from handcal.calibration.output.svg_plot import plot_svg
from handcal.core.errors import InputError
from handcal.calibration.checks.validator import validated_against, validated_sentence
from handcal.calibration.checks.verdict import GREEN_RMS_DEG
from handcal.calibration.vocabulary import (ERROR_AXIS, SIGN_CONVENTION, angle_name, angle_short, bias_words,
                                            error_axis, glove_zero_option, glove_zero_words, model_name,
                                            plain_words, sensor_name, sensor_short, sign_convention)

# Stacked (below 1000 px) a sensor's plot takes the card's width, 450-940 px, and its SVG's text (10 and 12
# user units in 390) scaled with it: the titles 22 px at 800 px, above the headings. There its font size falls
# as the plot (the `.plots` container, 100cqw) widens, from 10 at 450 px to 4 at 1000: text 10-13 px, titles
# 12-16 px; three abreast (300-440 px) it keeps its 10.
REPORT_CSS = """
body{font-family:system-ui,sans-serif;margin:24px;color:#222;max-width:1400px}
h1{font-size:22px}h2{font-size:17px;margin-top:28px;border-bottom:1px solid #ccc}
table{border-collapse:collapse;margin:8px 0 16px}td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}
th{background:#f3f3f3}td:first-child,th:first-child{text-align:left}
.grid{display:flex;flex-wrap:wrap;gap:8px}.card{border:1px solid #ddd;padding:6px;border-radius:4px}
.plots{display:grid;grid-template-columns:repeat(3,minmax(0,1fr));gap:8px;container-type:inline-size}
.plots svg{display:block;width:100%;height:auto}
@media (max-width:1000px){.plots{grid-template-columns:minmax(0,1fr)}.plots svg{font-size:min(10px,14.9px - 1.09cqw)}}
.note{color:#555;font-size:13px}.warn{color:#a40}.opt{white-space:nowrap}
table.verdict td:nth-child(-n+3),table.verdict th:nth-child(-n+3),table.verdict th:last-child{text-align:left}
@media (max-width:900px){td,th{padding:2px 4px}table.verdict{font-size:15px}}
.green{background:#dff3df}.left{background:#eee;color:#555}.amber{background:#fdf0d0}.red{background:#f8d7d7}
"""


def _text(v) -> str:
    """Visible text: code names (angles, sensors, takes) in the wizard's plain words, HTML-escaped."""
    return html.escape(plain_words(str(v)))


def _keep(cell: str) -> str:
    """A figure and its SD on one line: "45.7 ± 0.02" wrapped as "45.7 ±" over "0.02" in a narrow column."""
    return cell.replace(" ± ", "\u00a0±\u00a0")


def _table_html(table: dict) -> str:
    from handcal.calibration.vocabulary import movement_name

    cols, rows = list(table["columns"]), [list(r) for r in table["rows"]]
    if "trial" in cols and "kind" in cols:            # the take's plain name says its movement
        k = cols.index("kind")
        cols, rows = cols[:k] + cols[k + 1:], [r[:k] + r[k + 1:] for r in rows]
    kinds = {j for j, c in enumerate(cols) if c in ("kind", "movement")}       # trial kinds: the movement
    takes = {j for j, c in enumerate(cols) if c == "trial"}                    # take names: "mcp_fe_2", "abad"

    def cell(j, v):
        if j in kinds:
            return movement_name(str(v))
        if j in takes and "_" not in str(v):
            return movement_name(str(v))
        return _fmt(v)
    head = "".join(f"<th>{_text('movement' if j in kinds else 'take' if j in takes else c)}</th>"
                   for j, c in enumerate(cols))
    body = "".join("<tr>" + "".join(f"<td>{_keep(_text(cell(j, v)))}</td>" for j, v in enumerate(row)) + "</tr>"
                   for row in rows)
    title = f"<h3>{_text(table.get('title', ''))}</h3>" if table.get("title") else ""
    note = f"<p class='note'>{_text(table['note'])}</p>" if table.get("note") else ""
    return f"{title}<table><tr>{head}</tr>{body}</table>{note}"


def _mm(v) -> str:
    """A length typed in mm as it was typed: '190 mm', '85.5 mm' (not '190.00')."""
    return "–" if v is None or not np.isfinite(float(v)) else f"{float(v):g} mm"


def _fmt(v) -> str:
    if isinstance(v, float):
        return "–" if not np.isfinite(v) else f"{v:.2f}"
    return "–" if v is None else str(v)


# a sensor's three plots side by side, each scaled to a third of the page (.plots, its viewBox) where the page is
# wider than 1000 px, one under another below that, each the card's width: never two and one
_CARD_PLOT_W = 390


def _sensor_cards(sensor_plots: dict) -> str:
    """Per sensor (plain names): the fitted curve over its calibration points and the validation reference,
    and the validation error (reference - glove) over time and against raw counts, with the paper's band."""
    cards = []
    band = f"paper's \u00b1{GREEN_RMS_DEG:g}\u00b0"
    for sensor, p in sensor_plots.items():
        angle = p.get("angle", "")
        fit = plot_svg([
            {"x": p.get("calib_raw", []), "y": p.get("calib_angle", []), "kind": "points", "label": "calibration"},
            {"x": p.get("valid_raw", []), "y": p.get("valid_ref", []), "kind": "points", "label": "validation (ref.)",
             "colour": "#333"},
            {"x": p.get("curve_raw", []), "y": p.get("curve_angle", []), "kind": "line", "label": "fitted curve",
             "colour": "#d62728"},
        ], title=f"{sensor_short(sensor)} \u2192 {angle_short(angle)}", xlabel="raw (counts)",
            ylabel=f"{angle_short(angle)} (deg)", width=_CARD_PLOT_W)
        # against the best angles (the verdict's) where the glove was validated against them, the reference beside
        both = "valid_best_error" in p
        over_t = [{"x": p.get("valid_time", []), "y": p.get("valid_error", []), "kind": "line",
                   **({"label": ERROR_AXIS, "colour": "#999"} if both else {})}]
        over_r = [{"x": p.get("valid_raw", []), "y": p.get("valid_error", []), "kind": "points",
                   **({"label": ERROR_AXIS, "colour": "#999"} if both else {})}]
        if both:
            over_t.append({"x": p["valid_time"], "y": p["valid_best_error"], "kind": "line",
                           "label": error_axis("best"), "colour": "#1f77b4"})
            over_r.append({"x": p["valid_raw"], "y": p["valid_best_error"], "kind": "points",
                           "label": error_axis("best"), "colour": "#1f77b4"})
        axis = "validator − glove" if both else ERROR_AXIS
        err_t = plot_svg(over_t, title="validation error over time", xlabel="time (s)", ylabel=f"{axis} (deg)",
                         hlines=(0,), band=GREEN_RMS_DEG, band_label=band, width=_CARD_PLOT_W)
        err_r = plot_svg(over_r, title="validation error against raw", xlabel="raw (counts)", ylabel=f"{axis} (deg)",
                         hlines=(0,), band=GREEN_RMS_DEG, band_label=band, width=_CARD_PLOT_W)
        model = html.escape(model_name(str(p.get("model", ""))))
        cards.append(f"<div class='card'><div class='note'><b>{html.escape(sensor_name(sensor))}</b> \u2192 "
                     f"{html.escape(angle_name(angle))}: fitted with {model}</div>"
                     f"<div class='plots'>{fit}{err_t}{err_r}</div></div>")
    return "".join(cards)


def _warnings_html(warnings) -> str:
    """The run's warnings (what the CLI printed as `handcal: warning:` lines) and notes, as lists."""
    if warnings is None:
        return ""
    items = list(warnings.grouped())             # one line per cause
    warn = [n for n in items if n.kind == "warning"]
    notes = [n for n in items if n.kind != "warning"]
    out = [f"<h2>Warnings ({len(warn)})</h2>"]
    if warn:
        out.append("<ul class='warn'>" + "".join(
            f"<li title='{html.escape(n.message, quote=True)}'>{_text(n.message)}</li>" for n in warn) + "</ul>")
    else:
        out.append("<p class='note'>None: every angle rests on markers that determine it, and nothing looked "
                   "implausible.</p>")
    if notes:
        out.append("<p class='note'>How the input was read:</p><ul class='note'>"
                   + "".join(f"<li>{_text(n.message)}</li>" for n in notes) + "</ul>")
    return "".join(out)


def _coupling_cards(result) -> str:
    """Per finger: the session's reference DIP against PIP (the frames the coupling was fitted to), the fitted
    curve, the glove's curve where the calibration's `dip_coupling` is another (refitted on the mean of the
    reference and best angles), and the paper's line (Eq. 5)."""
    from handcal.calibration.personalised.coupling_fit import CouplingFit
    from handcal.hand_model.angles import DIP_COUPLING

    pers = result.personalised                  # PersonalisedModel | None
    fits = pers.coupling if pers is not None else {}
    points = pers.coupling_points if pers is not None else {}
    glove = (result.calibration or {}).get("dip_coupling") or {}
    cards = []
    for f, fit in fits.items():
        x, y, src = points.get(f, (np.zeros(0), np.zeros(0), ""))
        hi = float(np.nanmax(x)) if np.isfinite(x).any() else 100.0
        grid = np.linspace(0.0, max(hi, 10.0), 101)
        series = [{"x": x, "y": y, "kind": "points", "label": f"reference ({src})" if src else "reference"},
                  {"x": grid, "y": fit.predict(grid), "kind": "line", "colour": "#d62728",
                   "label": f"fitted ({fit.model_})"},
                  {"x": grid, "y": DIP_COUPLING[f] * grid, "kind": "line", "colour": "#2ca02c",
                   "label": f"paper c = {DIP_COUPLING[f]:.2f}"}]
        g = CouplingFit.from_dict(glove[f]) if f in glove else None
        if g is not None and g.provenance_ != fit.provenance_:
            series.insert(2, {"x": grid, "y": g.predict(grid), "kind": "line", "colour": "#9467bd",
                              "label": f"the glove's ({g.model_})"})
        plot = plot_svg(series, title=f"{angle_short(f + '_dip_fe')} against {angle_short(f + '_pip_fe')}",
                        xlabel=f"{angle_name(f + '_pip_fe')} (deg)", ylabel=f"{angle_short(f + '_dip_fe')} (deg)")
        note = _text(f"{fit.provenance_}; CV: {fit.cv_method_}" if fit.cv_method_ else fit.provenance_)
        if g is not None and g.provenance_ != fit.provenance_:
            note += _text(f". The glove's: {g.provenance_}")
        cards.append(f"<div class='card'>{plot}<div class='note' style='max-width:420px'>{note}</div></div>")
    return f"<div class='grid'>{''.join(cards)}</div>" if cards else ""


def _both_errors_note(result) -> str:
    """' The error plots: reference − glove (grey) and best − glove (blue, the verdict's).' or ''."""
    if not any("valid_best_error" in p for p in result.sensor_plots.values()):
        return ""
    return html.escape(f" The error plots: {ERROR_AXIS} (grey) and {error_axis('best')} (blue, the verdict's).")


def _glove_zero_html(source, calibrated_against=None) -> str:
    """The glove zero's words, its command-line option kept on one line: at 800 px "(--glove-zero weighted)"
    wrapped after "(--" (the browser breaks after a hyphen)."""
    option = glove_zero_option(source)
    words = html.escape(glove_zero_words(source, option=False, calibrated_against=calibrated_against))
    return words + (f" <span class='opt'>{html.escape(option)}</span>" if option else "")


def render_report(result) -> str:
    """HTML text of the report for a `handcal.calibration.pipeline.ProcessResult`."""
    cal = result.calibration
    subj = cal.get("subject", {})
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>handcal report {html.escape(str(subj.get('id', '')))}"
             f"</title><style>{REPORT_CSS}</style></head><body>",
             f"<h1>Glove calibration: subject {html.escape(str(subj.get('id', '')))} ({html.escape(str(subj.get('side', '')))} hand, "
             f"hand length {_mm(subj.get('hand_length_mm'))}, palm width {_mm(subj.get('palm_width_mm'))})</h1>",
             f"<p class='note'>Made {html.escape(str(cal.get('created', '')))} by handcal {html.escape(str(cal.get('program', {}).get('version', '')))} "
             f"from {html.escape(str(result.session_path))}. Calibrated against: "
             f"{html.escape(', '.join(f'{k}: {v}' for k, v in cal.get('calibrated_against', {}).items()))}. "
             f"Glove zero: {_glove_zero_html(cal.get('glove_zero'), cal.get('calibrated_against'))}. "
             f"{html.escape(validated_sentence(validated_against(result)))}</p>"]
    parts.append(_devices_html(device_facts(result)))
    parts.append(_verdict_html(result))
    lag = cal.get("lag", {})
    detail = [str(lag.get("method", ""))]
    if lag.get("stderr_s") is not None:
        detail.append(f"± {1000 * float(lag['stderr_s']):.1f} ms standard error")
    if lag.get("peak_correlation") is not None:
        detail.append(f"peak correlation {float(lag['peak_correlation']):.2f}")
    if lag.get("note"):
        detail.append(str(lag["note"]))
    if lag.get("take_offsets_s"):
        detail.append("per-take offsets " + ", ".join(f"{plain_words(k)} {1000 * float(v):.0f} ms"
                                                      for k, v in lag["take_offsets_s"].items()))
    parts.append(f"<h2>Glove-to-tracker lag</h2><p>{_fmt(1000 * float(cal.get('lag_s', float('nan'))))} ms "
                 f"({html.escape('; '.join(d for d in detail if d))}). Calibrated angles are written on the "
                 "tracker's clock: glove time minus this lag.</p>")
    parts.append(_warnings_html(result.warnings))
    parts.append("<h2>Data quality</h2>")
    parts.append(_table_html(result.tables["gaps"]) if "gaps" in result.tables else "")
    if result.skipped:
        parts.append("<p class='warn'>Skipped:</p><ul>" + "".join(f"<li>{_text(s)}</li>" for s in result.skipped)
                     + "</ul>")
    parts.append(f"<h2>Accuracy tables</h2><p class='note sign'>{html.escape(SIGN_CONVENTION)}</p>")
    parts.append(_paper_tables_html(result))
    coupling = _coupling_cards(result)
    if coupling:
        parts.append("<h2>DIP–PIP coupling: reference DIP against PIP, the fitted curve, the glove's and the paper's line</h2>"
                     "<p class='note'>Neither the single DIP marker of the inverse kinematics nor the glove sees "
                     "the DIP joint: both infer it from PIP through a curve, the inverse kinematics through the "
                     "fitted one, the glove through its own (refitted on the mean of the reference and best angles "
                     "of the same takes, unless the session was processed with --glove-coupling reference; the "
                     "coupling table above gives the glove's curve, its cross-validated error and the glove's DIP "
                     "error on the validation trials).</p>")
        parts.append(coupling)
    parts.append("<h2>Sensors: fit and validation error (cf. the paper's Figs. 7–9)</h2>"
                 f"<p class='note sign'>{html.escape(SIGN_CONVENTION)} Shaded: the paper's ±{GREEN_RMS_DEG:g}°."
                 f"{_both_errors_note(result)}</p>")
    parts.append(_sensor_cards(result.sensor_plots))
    parts.append("</body></html>")
    return "\n".join(parts)


# ------------------------------------------------------------------ devices and the per-sensor verdict
def device_facts(result) -> dict:
    """What the session was recorded with: glove model and serial, tracker and its rate, the software
    version, whether each device was simulated, and who ran it with their notes ({"glove", "glove_serial",
    "tracker", "tracker_rate_hz", "software", "glove_simulated", "tracker_simulated", "operator", "notes"};
    simulated: True / False / None = not known; operator, notes: session.json's, None if not given)."""
    cal = result.calibration
    glove = cal.get("glove", {})
    facts = {"glove": glove.get("model") or "unknown", "glove_serial": glove.get("serial"),
             "tracker": None, "tracker_rate_hz": None,
             "software": f"handcal {cal.get('program', {}).get('version', '?')}",
             "glove_simulated": None, "tracker_simulated": None, "operator": None, "notes": None}
    from handcal.devices.files.session_io import load_session

    try:
        session = load_session(result.session_path) if result.session_path is not None else None
    except InputError:                     # the session folder moved: what the calibration file says
        session = None
    if session is not None:
        facts["tracker"] = session.tracker.model
        facts["tracker_rate_hz"] = session.tracker.rate_hz
        facts["operator"], facts["notes"] = session.operator, session.notes     # session.json, free text
        extra = session.extra if isinstance(session.extra, dict) else dict(session.extra)
        wiz = extra.get("wizard") or {}
        if wiz:
            facts["glove_simulated"] = wiz.get("glove_source") == "simulated"
            facts["tracker_simulated"] = wiz.get("tracker_source") == "simulated"
        elif extra.get("simulated"):
            facts["glove_simulated"] = facts["tracker_simulated"] = True
    model = str(facts["glove"])
    serial = str(facts["glove_serial"] or "")
    if "simulated" in model.lower() or serial.upper().startswith("SIMULATED"):
        facts["glove_simulated"] = True
    if facts["tracker"] and "simulated" in str(facts["tracker"]).lower():
        facts["tracker_simulated"] = True
    return facts


def _yes_no(v) -> str:
    return "not recorded" if v is None else ("SIMULATED" if v else "real device")


def _devices_html(f: dict) -> str:
    rate = f" at {f['tracker_rate_hz']:g} Hz" if f.get("tracker_rate_hz") else ""
    rows = [("Glove", f"{f['glove']}" + (f", serial {f['glove_serial']}" if f.get("glove_serial") else ", no serial")),
            ("Glove source", _yes_no(f["glove_simulated"])),
            ("Tracker", f"{f['tracker'] or 'not recorded'}{rate}"),
            ("Tracker source", _yes_no(f["tracker_simulated"])),
            ("Software", f["software"])]
    if f.get("operator"):
        rows.append(("Operator", f["operator"]))
    sim = f["glove_simulated"] or f["tracker_simulated"]
    banner = ("<p class='warn'><b>SIMULATED DEVICES: this calibration was made on the simulator and does not "
              "describe a real glove.</b></p>" if sim else "")
    body = "".join(f"<tr><td>{html.escape(k)}</td><td style='text-align:left'>{html.escape(str(v))}</td></tr>"
                   for k, v in rows)
    notes = (f"<p><b>Operator's notes:</b> {html.escape(str(f['notes'])).replace(chr(10), '<br>')}</p>"
             if f.get("notes") else "")
    return f"<h2>Devices</h2>{banner}<table>{body}</table>{notes}"


VERDICT_WORD = {"green": "PASS", "amber": "CHECK", "red": "FAIL"}


def _verdict_html(result) -> str:
    from handcal.calibration.checks.verdict import review_verdict

    try:
        v = review_verdict(result)
    except (KeyError, ValueError) as exc:  # a calibration the verdict cannot read: the report must still be written
        return f"<h2>Verdict per sensor</h2><p class='warn'>Verdict not available: {html.escape(str(exc))}</p>"
    by = v.validated_against
    head = (f"<tr><th>sensor</th><th>angle</th><th>verdict</th><th>validation RMS (°, against {by})</th>"
            f"<th>mean error (°, {error_axis(by)})</th><th>SD (°)</th>"
            "<th>calibrated range (counts)</th><th>validation range (counts)</th><th>notes</th></tr>")
    rows = []
    for s in v.sensors:
        lo, hi = s.calibrated_range
        crange = "–" if not np.isfinite(lo) else f"{lo:.0f}–{hi:.0f}"
        vrange = "–" if s.validation_range is None else f"{s.validation_range[0]:.0f}–{s.validation_range[1]:.0f}"
        rows.append(f"<tr class='{s.colour}'><td>{html.escape(s.name)}</td><td>{html.escape(s.angle_name)}</td>"
                    f"<td>{VERDICT_WORD[s.colour]}</td><td>{_fmt(s.rms_deg)}</td>"
                    f"<td>{_mean_cell(s.mean_deg)}</td><td>{_sd_cell(s.sd_deg, s.n)}</td>"
                    f"<td>{crange}</td><td>{vrange}</td><td style='text-align:left'>"
                    f"{_text('; '.join(s.reasons))}</td></tr>")
    for s in v.left_out:          # broken sensors accepted at the glove check: listed, not judged
        why = s.text + "; its angle is NaN wherever this calibration is applied"
        rows.append(f"<tr class='left'><td>{html.escape(s.name)}</td><td>{html.escape(s.angle_name)}</td>"
                    f"<td>LEFT OUT</td><td>–</td><td>–</td><td>–</td><td>–</td><td>–</td><td style='text-align:left'>"
                    f"{_text(why)}</td></tr>")
    redo = ""
    if v.redo:
        take = plain_words(v.redo.trial)
        take = "" if take in (v.redo.movement, v.redo.kind) else f" (take {html.escape(take)})"
        redo = (f"<p>Suggested redo: <b>{_text(v.redo.movement)}</b>{take}: "
                f"{_text(v.redo.reason)}.</p>")
    return (f"<h2>Verdict per sensor</h2><p class='{v.colour}'>{_text(v.summary)}</p>{redo}"
            f"<p class='note validated'>{html.escape(v.validated_words)}</p>"
            f"<p class='note sign'>{html.escape(sign_convention(v.validated_against))}</p>"
            f"<table class='verdict'>{head}{''.join(rows)}</table><p class='note'>PASS: validation RMS within the paper's "
            f"±{GREEN_RMS_DEG:g}° and no warning; CHECK: usable, look at the note; FAIL: redo. The calibrated "
            "range is the span of raw counts the curve was fitted on; beyond it the curve is extrapolated.</p>")


def _mean_cell(mean) -> str:
    """'−11.74 (reads 11.7° high)': the mean error with what it means, in the one sign convention."""
    if mean is None or not np.isfinite(mean):
        return "–"
    words = bias_words(mean)
    return html.escape(f"{mean:+.2f} ({words})" if words else f"{mean:+.2f}")


def _sd_cell(sd, n) -> str:
    from handcal.calibration.checks.validation import sd_text

    return sd_text(sd, n)


def _paper_tables_html(result) -> str:
    """The accuracy tables with the paper's captions and plain row labels (handcal.calibration.checks.verdict.review_tables)."""
    from handcal.calibration.checks.verdict import review_tables

    out = []
    for t in review_tables(result):
        if t.key != "gaps":
            out.append(_table_html({"title": t.title, "columns": t.columns, "rows": t.rows}))
    return "".join(out)
