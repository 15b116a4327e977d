"""Are the glove zero weight's two uncertainties honest? The stated sT and sP of `fit.pin_weight` against the errors
they stand for, on simulated sessions (the truth from the simulator's geometry, used here only to score).

`glove_zero="weighted"` moves each sensor's curve by w x c, c the shift that pins it to read 0 at the glove's own
counts in the static takes, w = sT^2 / (sT^2 + sP^2): sT the reference zero's standard error as the session states
it (`reference.static_reference`'s '_zero_se', the sd of its epochs' medians over sqrt(n)), sP the pin's (the static
takes' disagreement and within-take sd, `fit.pin_weight`). Each session is processed once (`glove_zero="weighted"`,
its first `pinned_to_zero` call recorded: every sensor's static readings, sT, sP, w, c) and, per pinned sensor:

- e_T, the target level's actual error: the constant (mean) error against the truth, on the validation takes, of
  the curve at its target's level (the weighted curve's mean error + w c);
- e_P, the whole pin's actual error: the same for the curve pinned whole (the weighted curve's - (1 - w) c);
- e_R, the reference angle's own constant error on the validation takes (reference - truth, mean): the zero's
  error as the reference carries it, without the glove;

printed per column group (MCP f-e, PIP, thumb MCP/IP, thumb CMC) and level: the RMS of the stated sT and of the
actual e_T, the z RMS (actual / stated; 1 if honest), the same for sP and e_P, the z of the shift itself
(c / sqrt(sT^2 + sP^2), which needs no truth), the epochs each sT had, and the share w* the actual errors call for
against the stated w's mean (`summary`). e_T and e_P share the glove's own constant error on the validation takes
(its curve's shape and hysteresis at the takes' angles, its drift there), which neither sigma describes.

    .venv/bin/python benchmarks/zero_se_check.py [--subjects 5:150 6:200 7:170 8:220] [--levels nominal noisy] [--jobs 2] \\
        [--variant weighted weighted_se] [--rows]
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import errors, glove_parser, map_levels, print_run_footer, print_run_header  # noqa: E402
from accuracy_levels import simulate  # noqa: E402
from glove_oracle import glove_errors, truth_tables  # noqa: E402
from glove_zero import take_se  # noqa: E402

HELD_OUT = ("5:150", "6:200", "7:170", "8:220")
GROUPS = {"MCP f-e": lambda c: c.endswith("_mcp_fe") and not c.startswith("thumb"),
          "PIP": lambda c: c.endswith("_pip_fe"),
          "thumb MCP/IP": lambda c: c in ("thumb_mcp_fe", "thumb_ip_fe"),
          "thumb CMC": lambda c: c.startswith("thumb_cmc")}


def _job(job) -> list:
    seed, hand, level, work, variant = job
    import handcal.calibration.glove.fit as fit
    from handcal.calibration.pipeline import ProcessOptions, process_session

    session = simulate(seed, hand, level, 0.0, Path(work))
    truth = truth_tables(session)
    seen: dict = {}
    pin = fit.pinned_to_zero

    def recording(cal, pairs, takes, keep=fit.ZERO_KEEPS_TARGET, recorded=None, target_se=None):
        if not seen:        # the first call is the calibration's (a second one is `compare_methods`' other side)
            for s, sc in cal.sensors.items():
                if s in keep:
                    continue
                vals, weights, sds = fit._static_takes(sc, pairs, set(takes), recorded)
                if not vals.size:
                    continue
                st = (target_se or {}).get(sc.angle, float("nan"))
                seen[sc.angle] = dict(sensor=s, sT=st, sP=fit.pin_se(vals, sds), w=fit.pin_weight(vals, sds, st),
                                      c=float(np.average(vals, weights=weights)), takes=int(vals.size))
        return pin(cal, pairs, takes, keep=keep, recorded=recorded, target_se=target_se)

    reading = fit._take_reading
    fit.pinned_to_zero = recording
    if variant == "weighted_se":
        fit._take_reading = take_se
    try:
        res = process_session(session, ProcessOptions(glove_zero="weighted"))
    finally:
        fit.pinned_to_zero, fit._take_reading = pin, reading
    eg = {c: float(np.mean(d)) for c, d in glove_errors(session, res.calibration, truth).items() if d.size}
    meta = json.loads((session / "session.json").read_text())
    er: dict = {}
    for t in meta["trials"]:
        if not t.get("validation") or t["name"] not in res.angles.get("reference", {}):
            continue
        tab, tr = res.angles["reference"][t["name"]], truth[t["name"]]
        est = {c: tab.values[:, j] for j, c in enumerate(tab.columns)}
        for c, d in errors(tab.time_s, est, tr.time_s, {c: tr.column(c) for c in tr.columns}).items():
            er.setdefault(c, []).append(d)
    zero = res.personalised.reference_zero or {}
    epochs = zero.get("_zero_epochs", {})
    rows = []
    for col, r in seen.items():
        if col not in eg:
            continue
        ew = eg[col]
        rows.append(dict(r, subject=f"{seed}:{hand:g}", column=col, n_epochs=len(epochs.get(col, ())),
                         eT=ew + r["w"] * r["c"], eP=ew - (1 - r["w"]) * r["c"], eW=ew,
                         eR=float(np.mean(np.concatenate(er[col]))) if col in er else float("nan")))
    return rows


def _rms(x) -> float:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x ** 2))) if x.size else float("nan")


def _signed_root(x: float) -> float:
    return float(np.sign(x) * np.sqrt(abs(x)))


def summary(rows: list) -> None:
    """Per column group: the stated sigmas against the actual errors (`__doc__`). e_T = s + a and e_P = s + b share
    s, so their RMS overstate what the weight can act on; c = a - b does not hold s, and w* = E[e_T c] / E[c^2] is
    the share that minimises the group's mean squared constant error, E[e_T c] and -E[e_P c] the parts of a and b
    the shift sees (var a - cov(a, b), var b - cov(a, b); printed as signed roots: 'sT eff', 'sP eff')."""
    print("| group | n | epochs (min-max, median) | sT stated | e_T actual | z_T | e_R actual | z_R | sT eff | "
          "sP stated | e_P actual | z_P | sP eff | c | z_c | w stated (mean) | w* | const. error: w stated / w* / pin |")
    print("|---" * 18 + "|")
    for g, f in GROUPS.items():
        rs = [r for r in rows if f(r["column"]) and np.isfinite(r["sT"])]
        if not rs:
            continue
        a = {k: np.array([r[k] for r in rs], float) for k in ("sT", "sP", "eT", "eP", "eR", "c", "w", "n_epochs")}
        eT, c = a["eT"], a["c"]
        w_star = float(np.mean(eT * c) / np.mean(c * c))
        print(f"| {g} | {len(rs)} | {a['n_epochs'].min():.0f}-{a['n_epochs'].max():.0f}, "
              f"{np.median(a['n_epochs']):.0f} | {_rms(a['sT']):.2f} | {_rms(eT):.2f} | "
              f"{_rms(eT / a['sT']):.1f} | {_rms(a['eR']):.2f} | {_rms(a['eR'] / a['sT']):.1f} | "
              f"{_signed_root(np.mean(eT * c)):.2f} | {_rms(a['sP']):.2f} | {_rms(a['eP']):.2f} | "
              f"{_rms(a['eP'] / a['sP']):.1f} | {_signed_root(-np.mean(a['eP'] * c)):.2f} | {_rms(c):.2f} | "
              f"{_rms(c / np.hypot(a['sT'], a['sP'])):.1f} | {np.mean(a['w']):.2f} | {w_star:.2f} | "
              f"{_rms(eT - a['w'] * c):.2f} / {_rms(eT - w_star * c):.2f} / {_rms(eT - c):.2f} |")


def main(argv=None) -> int:
    ap = glove_parser(__doc__, HELD_OUT)
    ap.add_argument("--rows", action="store_true", help="print every sensor's row too")
    ap.add_argument("--variant", default="weighted", choices=["weighted", "weighted_se"],
                    help="weighted_se: each static take's mean's SE by batch means in sP (glove_zero.py's)")
    args = ap.parse_args(argv)
    t0 = print_run_header(args.subjects)
    res = map_levels(_job, args.levels, args.subjects, (args.variant,), args.jobs, "zero_se_")
    for level, per in res.items():
        rows = [r for rs in per for r in rs]
        print(f"\n## {level}: stated against actual (deg), {len(per)} subjects\n")
        summary(rows)
        if args.rows:
            print("\n| subject | column | epochs | takes | sT | e_T | e_R | sP | e_P | c | w |")
            print("|---" * 11 + "|")
            for r in rows:
                print(f"| {r['subject']} | {r['column']} | {r['n_epochs']} | {r['takes']} | {r['sT']:.2f} | "
                      f"{r['eT']:+.2f} | {r['eR']:+.2f} | {r['sP']:.2f} | {r['eP']:+.2f} | {r['c']:+.2f} | "
                      f"{r['w']:.2f} |")
    print_run_footer(t0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
