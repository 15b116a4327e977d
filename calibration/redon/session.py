"""A re-donning session end to end (`handcal redon`, the wizard's re-donning dialog): read, carry over, write.

``redon_session(calibration_path, session_folder) -> RedonResult`` (nothing written; InputError for bad input:
another subject, hand or glove, a take missing); ``write_redon(result, out_dir)`` writes calibration.json and
report.html atomically (the calibration validated first: a failure writes nothing).
"""
from __future__ import annotations

import html
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from handcal.core.errors import InputError


@dataclass(frozen=True)
class RedonResult:
    calibration: dict            # the new donning's calibration (validated)
    estimator: object            # the fitted handcal.calibration.redon.carry_over.RedonEstimator
    session_path: Path
    source: Path
    takes: tuple                 # ((name, kind, GloveData), ...) the re-donning takes read
    notes: tuple                 # plain-words notes (the session's `calibration` names another file, ...)


def redon_session(calibration_path, session_folder) -> RedonResult:
    from handcal.calibration.output.calibration_file import load_calibration, validate_calibration
    from handcal.calibration.redon.carry_over import RedonEstimator, check_session, take_durations
    from handcal.devices.files.session_io import load_session, load_trial_glove

    cal = load_calibration(calibration_path)
    session = load_session(session_folder)
    where = str(Path(session_folder) / "session.json")
    check_session(cal, session, where)
    notes = []
    if session.calibration:
        named = Path(session.calibration.replace("\\", "/"))     # written on Windows or not: either separator
        named = named if named.is_absolute() else Path(session_folder) / named
        try:
            same = named.resolve() == Path(calibration_path).resolve()
        except OSError:
            same = False
        if not same:
            notes.append(f"session.json's calibration names {session.calibration}; re-donned from {calibration_path} "
                         "as asked")
    takes = tuple((t.name, t.kind, load_trial_glove(session, t)) for t in session.trials if not t.validation)
    for name, _kind, g in takes:
        if g.n_samples < 2:
            raise InputError(f"{where}: trials {name!r}", f"{g.n_samples} glove sample(s) (expected a take)")
        for sensor in cal["sensors"]:
            if sensor in g.sensors and not np.isfinite(g.column(sensor)).any():
                raise InputError(f"{g.source or name}: {sensor}", "no valid counts in the take (expected the "
                                 "calibrated sensor's readings)")
    short = take_durations(takes)
    est = RedonEstimator().fit(cal, [(k, g) for _, k, g in takes])
    new = est.calibration(cal, source_file=str(calibration_path), session=str(session_folder),
                          trials=[n for n, _, _ in takes], extra_reasons=short)
    # the new donning reads the glove in the order its own glove check found (session.json glove.sensor_map; a
    # live 5DT glove applies it), not necessarily in the earlier calibration's
    if session.glove.sensor_map:
        new["glove"]["sensor_map"] = dict(session.glove.sensor_map)
    else:
        new["glove"].pop("sensor_map", None)
    import json
    new = validate_calibration(json.loads(json.dumps(new, allow_nan=False)), "re-donned calibration")
    return RedonResult(new, est, Path(session_folder), Path(calibration_path), takes, tuple(notes))


def write_redon(result: RedonResult, out_dir) -> tuple[Path, Path]:
    """The re-donned calibration.json and its report.html into out_dir (as `process` writes its own)."""
    from handcal.calibration.pipeline import write_calibration_and_report

    return write_calibration_and_report(out_dir, result.calibration, render_redon_report(result))


def summary_lines(result: RedonResult) -> list[str]:
    """The terminal summary: one line per sensor and the verdict."""
    r = result.calibration["redon"]
    lines = [f"{'sensor':<13} {'offset (counts)':>16} {'gain':>13} {'onset (deg)':>13}  status"]
    for s, c in r["sensors"].items():
        lines.append(f"{s:<13} {c['offset_counts']:+8.0f} ± {c['offset_sd_counts']:<5.0f} "
                     f"{c['gain']:6.3f} ± {c['gain_sd']:.3f} {c['onset_deg']:+6.1f} ± {c['onset_sd_deg']:<4.1f}  "
                     f"{c['status']}" + (f": {c['why']}" if c["why"] else ""))
    lines.append("verdict: " + r["verdict"]["text"])
    return lines


_CSS = ("body{font-family:sans-serif;max-width:1100px;margin:1em auto;color:#222}table{border-collapse:collapse}"
        "td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}th{background:#eee}td.l{text-align:left}"
        ".ok{color:#1a7f37}.bad{color:#b42318;font-weight:bold}.note{color:#555}.cards{display:flex;flex-wrap:wrap;gap:8px}")


def render_redon_report(result: RedonResult) -> str:
    """report.html of a re-donning: the verdict, the change of every sensor with its uncertainty, the angles of the
    re-donning takes through the new calibration."""
    from handcal.calibration.glove.apply import apply_calibration
    from handcal.calibration.output.svg_plot import plot_svg
    from handcal.calibration.vocabulary import MOVEMENT_ANGLES, angle_name, movement_name, sensor_name

    cal = result.calibration
    r = cal["redon"]
    subj = cal["subject"]
    esc = lambda v: html.escape(str(v))        # noqa: E731
    v = r["verdict"]
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>handcal re-donning {esc(subj['id'])}</title>"
             f"<style>{_CSS}</style></head><body>",
             f"<h1>Re-donning: subject {esc(subj['id'])} ({esc(subj['side'])} hand), glove {esc(cal['glove'].get('serial'))}</h1>",
             f"<p class='note'>Made {esc(cal['created'])} from the calibration {esc(r['from']['file'])} "
             f"({esc(r['from']['calibration_id'])}, made {esc(r['from'].get('created', ''))}) and the glove-only session "
             f"{esc(r['session'])} (takes: {esc(', '.join(r['trials']))}). Method: {esc(r['method'])}.</p>",
             f"<h2>Verdict</h2><p class='{'ok' if v['usable'] else 'bad'}'>{esc(v['text'])}</p>"]
    if v["reasons"]:
        parts.append("<ul>" + "".join(f"<li>{esc(x)}</li>" for x in v["reasons"]) + "</ul>")
    for n in result.notes:
        parts.append(f"<p class='note'>{esc(n)}</p>")
    held = r.get("held_poses") or []
    parts.append("<p class='note'>" + ("Held poses used as anchors: " + esc(", ".join(movement_name(k) for k in held))
                                       if held else "No held poses: the gains rest on the movements' reach and the "
                                       "prior of what a donning moves (docs/redon.md)") + ".</p>")
    parts.append("<h2>What changed, per sensor</h2><table><tr><th>sensor</th><th>angle</th><th>offset (counts)</th>"
                 "<th>gain (new/earlier)</th><th>bend onset (deg)</th><th>anchors' RMS (deg)</th>"
                 "<th>angle ± (deg), largest over the takes</th><th>status</th></tr>")
    for s, c in r["sensors"].items():
        cls = "ok" if c["status"] == "ok" else "bad"
        f = lambda x, d=1: "–" if x is None else f"{x:.{d}f}"      # noqa: E731
        parts.append(f"<tr><td class='l'>{esc(sensor_name(s))}</td><td class='l'>{esc(angle_name(cal['sensors'][s]['angle']))}</td>"
                     f"<td>{c['offset_counts']:+.0f} ± {c['offset_sd_counts']:.0f}</td><td>{c['gain']:.3f} ± {c['gain_sd']:.3f}</td>"
                     f"<td>{c['onset_deg']:+.1f} ± {c['onset_sd_deg']:.1f}</td><td>{f(c['anchor_rms_deg'])}</td>"
                     f"<td>{f(c['angle_sd_deg'])}</td><td class='l {cls}'>{esc(c['status'])}"
                     f"{(': ' + esc(c['why'])) if c['why'] else ''}</td></tr>")
    parts.append("</table>")
    parts.append("<h2>The re-donning takes through the new calibration</h2><div class='cards'>")
    for name, kind, g in result.takes:
        tab, _ = apply_calibration(cal, g, source=name)
        # the angles the movement moves (a held or static pose: the bend angles), so the legend stays readable
        wanted = MOVEMENT_ANGLES.get(kind) or tuple(c for c in tab.columns if c.endswith(("mcp_fe", "pip_fe", "ip_fe"))
                                                   and not c.endswith("dip_fe"))
        series = [{"x": tab.time_s, "y": tab.column(c), "label": angle_name(c), "kind": "line"}
                  for c in tab.columns if c in wanted and np.isfinite(tab.column(c)).any()]
        parts.append(plot_svg(series, title=f"{name} ({movement_name(kind)})", xlabel="s", ylabel="deg",
                              width=520, height=280))
    parts.append("</div></body></html>")
    return "\n".join(parts)
