"""What the glove zero's pin shares with its target's zero error: the pin's error and the target level's error on
the finger MCP f-e and PIP sensors split into their parts, with the simulator's truth (scoring only, never an input).

`glove_zero="weighted"` moves each sensor's curve by w x c, c the curve's reading (at its target's level) at the
glove's counts in the static takes, w = sT^2 / (sT^2 + sP^2) (`fit.pin_weight`); `zero_se_check.py` found the
MCP f-e's best share w* = E[e_T c] / E[c^2] above 1 and the PIP pin carrying an error both static takes share. Here
each session is processed once as `process` does (the target-level curves and the pairs they were fitted on
recorded at `fit.pinned_to_zero`'s first call) and once with every marker angle replaced by the truth (the glove's
own curve, `glove_oracle`'s patch), and per finger sensor (its main angle the MCP f-e or the PIP; DIP has no sensor)
each take's mean reading is split, through the target-level curve g, by re-made counts (the simulator's glove model
and warm-up rebuilt from the truth folder's `geometry.json`, the true angles through it):

- warm: g(counts as fitted, the drift model's referral) - g(the recorded counts with the true warm-up taken to its
  settled level): what the warm-up the drift model did not refer (or referred wrong) moves the reading;
- noise: g(settled recorded counts) - g(noise-free counts with play): the counts' noise and quantisation;
- play: g(noise-free counts with play) - g(noise-free counts without play) (each take starts with the play centred:
  in the still static takes 0);
- curve: g(noise-free counts without play) - truth: the curve's error at the pose's counts, the level from its
  target, split as `imprint` (g - g0 there, g0 the curve fitted on the truth) and `own` (g0 - truth: the glove
  fit's own error there, its shape and the level the play and warm-up leave it);

the sums are the take's reading - truth (the truth at the static takes is the pose's, 0 by the definition of the
angles' zero but for the tremor; printed). On the validation takes (true lag, the counts as recorded, as `apply`
reads them) the same split of the constant error e_T. The reference's own error (reference - truth, the take's
median) per take: the static takes, the fingers' resting takes (thumb, mcp_fe), the extended (abad), the validation
takes' mean (e_R). Printed per column kind and level (`summary`): each part's RMS at the static takes
(the two takes' weighted mean), its unshared part (half their difference), what the two takes' pin errors share, its
RMS at validation and static - validation, and the parts of 1 - w*; then (`candidates`) the constant error a shift
leaves under the stated w and under weights from what the session measures, and (`ceilings`) what any share of the
pin could gain on the glove fingers, the truth's w* included (`docs/benchmarks.md`, "What the glove zero's pin
shares, traced").

    .venv/bin/python benchmarks/zero_pin_trace.py [--subjects 0:140 2:190 4:230] [--levels nominal noisy] [--jobs 2] \\
        [--rows] [--json rows.json]
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import glove_parser, map_levels, print_run_footer, print_run_header  # noqa: E402
from accuracy_levels import simulate  # noqa: E402
from glove_oracle import glove_errors, truth_tables  # noqa: E402
from glove_zero import take_se  # noqa: E402

SUBJECTS = ("0:140", "2:190", "4:230")
KINDS = {"MCP f-e": "_near", "PIP": "_far"}
PARTS = ("warm", "noise", "play", "imprint", "own")
LOW_BAND_DEG = 3.0
FINGER_SENSORS = tuple(f"{f}{k}" for f in ("index", "middle", "ring", "little") for k in KINDS.values())


def _processed(session, truth=None):
    """(ProcessResult, {'cal', 'pairs', 'takes', 'recorded', 'target_se'} at the first `pinned_to_zero` call):
    `process_session` with `glove_zero="weighted"`; truth given, every marker angle table replaced by it."""
    import handcal.calibration.glove.fit as fit
    import handcal.calibration.pipeline as pipeline

    seen: dict = {}
    pin, real = fit.pinned_to_zero, pipeline.compute_angles

    def recording(cal, pairs, takes, keep=fit.ZERO_KEEPS_TARGET, recorded=None, target_se=None):
        if not seen:
            seen.update(cal=cal, pairs=pairs, takes=tuple(takes), recorded=recorded, target_se=target_se or {})
        return pin(cal, pairs, takes, keep=keep, recorded=recorded, target_se=target_se)

    fit.pinned_to_zero = recording       # the pipeline imports it at its call
    if truth is not None:
        pipeline.compute_angles = lambda s, method, *a, trials=None, **k: {
            n: tab for n, tab in truth.items() if trials is None or n in set(trials)}
    try:
        res = pipeline.process_session(session, pipeline.ProcessOptions(glove_zero="weighted"))
    finally:
        fit.pinned_to_zero, pipeline.compute_angles = pin, real
    return res, seen


def _glove_model(geom: dict):
    """The session's simulated glove (`GloveModel` rebuilt from its seeds, checked against geometry.json) and its
    warm-up (d (14,) counts, tau (14,) s) or None."""
    from handcal.devices.simulator.glove_model import GloveModel

    g = geom["glove"]
    model = GloveModel(g["seed"], g["donning_seed"])
    assert np.allclose(model.offset, g["offset_counts"]) and np.allclose(model.prebend, g["prebend_deg"])
    w = geom.get("warmup")
    return model, (None if not w else (np.asarray(w["d_counts"]), np.asarray(w["tau_s"])))


def _true_at(tr, t) -> np.ndarray:
    """(n, len(ANGLE_COLUMNS)) deg: the truth table interpolated at times t (n,) s, in ANGLE_COLUMNS order."""
    from handcal.hand_model.angles import ANGLE_COLUMNS

    return np.column_stack([np.interp(t, tr.time_s, tr.column(c)) if c in tr.columns else np.zeros(t.size)
                            for c in ANGLE_COLUMNS])


def _readings(sc, glove, variants: dict) -> dict:
    """{name: mean reading deg} of the sensor's curve on `glove` with its raw counts replaced by each variant's."""
    from dataclasses import replace

    out = {}
    for k, raw in variants.items():
        a = sc.predict_glove(replace(glove, raw=raw))[0]
        out[k] = float(np.nanmean(a))
    return out


def _split(sc, sc0, glove_fit, glove_rec, q, model, warm, t0_s, truth_mean) -> dict:
    """The parts (`__doc__`) of one take's mean reading - truth for curve sc (sc0: the truth-fitted curve)."""
    t = glove_rec.time_s
    b = model.bend(q)
    ideal = model.counts_of_bend(b)
    played = model.counts_of_bend(model.hysteresis(b)[0])
    settled = glove_rec.raw.astype(float)
    if warm is not None:
        d, tau = warm
        settled = settled - d * (1.0 - np.exp(-(t0_s + t)[:, None] / tau)) + d
        ideal, played = ideal + d, played + d
    r = _readings(sc, glove_fit, {"fit": glove_fit.raw})
    r.update(_readings(sc, glove_rec, {"settled": settled, "played": played, "ideal": ideal}))
    r0 = _readings(sc0, glove_rec, {"ideal": ideal}) if sc0 is not None else {"ideal": float("nan")}
    return dict(total=r["fit"] - truth_mean, warm=r["fit"] - r["settled"], noise=r["settled"] - r["played"],
                play=r["played"] - r["ideal"], imprint=r["ideal"] - r0["ideal"], own=r0["ideal"] - truth_mean,
                reading=r["fit"], truth=truth_mean)


def _job(job) -> list:
    seed, hand, level, work = job
    session = simulate(seed, hand, level, 0.0, Path(work))
    truth = truth_tables(session)
    geom = json.loads((Path(str(session) + ".truth") / "geometry.json").read_text())
    model, warm = _glove_model(geom)
    lag = float(geom["glove"]["lag_s"])
    res, seen = _processed(session)
    res0, seen0 = _processed(session, truth)
    meta = json.loads((session / "session.json").read_text())
    valid = [t["name"] for t in meta["trials"] if t.get("validation")]
    eg = {c: float(np.mean(d)) for c, d in glove_errors(session, res.calibration, truth).items() if d.size}
    import handcal.calibration.glove.fit as fit
    from handcal.calibration.glove.fit import pin_se, pin_weight
    from handcal.devices.files.session_io import load_session, load_trial_glove

    s = load_session(session)
    rec = {n: g for n, g, _ in (seen["recorded"] or seen["pairs"])}
    fitted = {n: g for n, g, _ in seen["pairs"]}
    vglove = {t.name: load_trial_glove(s, t) for t in s.trials if t.name in valid and t.glove}
    ref_tabs = res.angles["reference"]
    rows = []
    for sensor in FINGER_SENSORS:
        sc = seen["cal"].sensors.get(sensor)
        if sc is None:
            continue
        sc0 = seen0["cal"].sensors.get(sensor)
        col = sc.angle
        st = seen["target_se"].get(col, float("nan"))
        vals, weights, sds = fit._static_takes(sc, seen["pairs"], set(seen["takes"]), seen["recorded"])
        c = float(np.average(vals, weights=weights))
        w = pin_weight(vals, sds, st)
        row = dict(subject=f"{seed}:{hand:g}", level=level, column=col, sensor=sensor, c=c, w=w, sT=st,
                   sP=pin_se(vals, sds), eT=eg.get(col, float("nan")) + w * c, takes={}, sds=list(map(float, sds)),
                   vals=list(map(float, vals)), se_bm=[take_se(sc, fitted[n])[1] for n in seen["takes"]],
                   low_end=_low_end(sc, seen["pairs"], seen["cal"].lag_s, c))
        for name in seen["takes"]:
            g = rec[name]
            q = _true_at(truth[name], g.time_s - lag)
            tm = float(np.mean(q[:, list(_cols()).index(col)]))
            row["takes"][name] = _split(sc, sc0, fitted[name], g, q, model, warm,
                                        geom["trials"][name]["session_clock_start_s"], tm)
        wts = np.asarray(weights) / np.sum(weights)
        row["static"] = {k: float(sum(wi * row["takes"][n][k] for wi, n in zip(wts, seen["takes"])))
                         for k in ("total", "truth") + PARTS}
        if len(seen["takes"]) == 2:
            a, b = (row["takes"][n] for n in seen["takes"])
            row["unshared"] = {k: 0.5 * (a[k] - b[k]) for k in ("total",) + PARTS}
        # validation: the same split of the constant error (the counts as recorded: `apply` refers nothing)
        vparts = []
        for name, g in vglove.items():
            q = _true_at(truth[name], g.time_s - lag)
            tm = float(np.mean(q[:, list(_cols()).index(col)]))
            vparts.append((g.time_s.size, _split(sc, sc0, g, g, q, model, warm,
                                                 geom["trials"][name]["session_clock_start_s"], tm)))
        n = np.array([k for k, _ in vparts], float)
        row["valid"] = {k: float(np.sum(n * [p[k] for _, p in vparts]) / n.sum()) for k in ("total",) + PARTS}
        # the reference's own error per take (median of reference - truth)
        row["ref"] = {}
        for name, tab in ref_tabs.items():
            if col not in tab.columns or name not in truth:
                continue
            tr = truth[name]
            e = tab.column(col) - np.interp(tab.time_s, tr.time_s, tr.column(col))
            if np.isfinite(e).any():
                row["ref"][name] = float(np.nanmedian(e))
        row["eR"] = float(np.mean([row["ref"][n] for n in valid if n in row["ref"]]))
        rows.append(row)
    return rows


def _low_end(sc, pairs, lag_s, c, band_deg: float = LOW_BAND_DEG) -> list:
    """[(take, n, mean residual deg)] the target-level curve's residuals (target - reading) on each fitted take's
    samples reading within band_deg of the static reading c: how the takes disagree about the curve's level at
    the still pose's counts (session-measurable; for the candidates' offline check)."""
    from handcal.calibration.glove.fit import paired_samples

    use = [p for p in pairs if p[0] in set(sc.trials)]
    X, y, g, names = paired_samples(use, sc.sensor, sc.angle, lag_s,
                                    sc.inputs)
    pred = sc.model.predict(X if len(sc.inputs) > 1 else X[:, 0])[0]
    near = np.abs(pred - c) < band_deg
    return [(n, int(np.sum(near & (g == i))), float(np.mean((y - pred)[near & (g == i)])))
            for i, n in enumerate(names) if np.sum(near & (g == i)) >= 10]


def _cols():
    from handcal.hand_model.angles import ANGLE_COLUMNS

    return ANGLE_COLUMNS


def summary(rows: list) -> None:
    """Per column kind, each part: its RMS at the static takes (their weighted mean, as the pin reads them), its
    unshared half-difference between the two takes, its RMS on the validation takes, the RMS of static -
    validation (the part's share of the pin's error c - e_T), `shared` the signed root of E[p1 p2], p the part's
    share of one static take's pin error (take - validation): what the two takes have in common, and E[(static -
    validation) x c] / E[c^2]: the parts of 1 - w* (w* = E[e_T c] / E[c^2], the share of the pin the truth calls
    for; a negative part pushes w* past 1). Then `candidates`."""
    print("| kind | n | part | static RMS | unshared RMS | validation RMS | static - validation RMS | shared | "
          "E[(static - validation) c] / E[c^2] |")
    print("|---" * 9 + "|")
    for kind, suffix in KINDS.items():
        rs = [r for r in rows if r["sensor"].endswith(suffix)]
        if not rs:
            continue
        c = np.array([r["c"] for r in rs])
        eT = np.array([r["eT"] for r in rs])
        c2 = float(np.mean(c * c))
        for p in ("total",) + PARTS:
            s = np.array([r["static"][p] for r in rs])
            u = np.array([r.get("unshared", {}).get(p, np.nan) for r in rs])
            v = np.array([r["valid"][p] for r in rs])
            print(f"| {kind} | {len(rs)} | {p} | {_rms(s):.2f} | {_rms(u):.2f} | {_rms(v):.2f} | {_rms(s - v):.2f} | "
                  f"{_shared(rs, p):+.2f} | {np.mean((s - v) * c) / c2:+.2f} |")
        w_star = float(np.mean(eT * c) / c2)
        ref_keys = sorted({k for r in rs for k in r["ref"]})
        refs = ", ".join(f"{k} {_rms([r['ref'].get(k, np.nan) for r in rs]):.2f}" for k in ref_keys)
        sc = np.array([r["static"]["imprint"] + r["static"]["own"] for r in rs])
        vc = np.array([r["valid"]["imprint"] + r["valid"]["own"] for r in rs])
        print(f"\n{kind}: c RMS {_rms(c):.2f}, e_T RMS {_rms(eT):.2f} (from the split "
              f"{_rms([r['valid']['total'] for r in rs]):.2f}), w* {w_star:.2f}, w stated (mean) "
              f"{np.mean([r['w'] for r in rs]):.2f}; the curve's error (imprint + own) at the static pose RMS "
              f"{_rms(sc):.2f}, on validation {_rms(vc):.2f}, their correlation {_corr(sc, vc):+.2f}; the truth at the "
              f"static takes RMS {_rms([r['static'].get('truth', np.nan) for r in rs]):.2f}; the reference's error "
              f"(median, RMS over sensors) per take: {refs}; e_R {_rms([r['eR'] for r in rs]):.2f}\n")
    candidates(rows)


def _shared(rs, part) -> float:
    """Signed root of E[p1 p2] over the sensors with two static takes, p_k = the part at take k - at validation."""
    two = [r for r in rs if len(r["takes"]) == 2]
    if not two:
        return float("nan")
    p = np.array([[t[part] - r["valid"][part] for t in r["takes"].values()] for r in two])
    x = float(np.mean(p[:, 0] * p[:, 1]))
    return float(np.sign(x) * np.sqrt(abs(x)))


def _candidate_w(r, kind: str) -> float:
    """A candidate pin weight from what the session measures (`candidates`)."""
    v, sd, bm = (np.asarray(r[k], float) for k in ("vals", "sds", "se_bm"))
    n = v.size
    dis = float(np.var(v, ddof=1) / n) if n > 1 else 0.0
    lows = np.array([m for _, _, m in r["low_end"]])
    curve = float(np.var(lows, ddof=1) / lows.size) if lows.size > 1 else 0.0
    sp2 = {"stated": r["sP"] ** 2, "batch": dis + float(np.mean(bm ** 2)) / n,
           "batch+curve": dis + float(np.mean(bm ** 2)) / n + curve}[kind]
    st2 = r["sT"] ** 2
    return st2 / (st2 + sp2) if np.isfinite(st2) and st2 + sp2 > 0 else 1.0


CANDIDATES = ("stated", "batch", "batch+curve")


def candidates(rows: list) -> None:
    """The constant error RMS on the validation takes (deg) per column kind: at the target's level, the pin whole,
    the pin weighted as stated (`fit.pin_weight`) and by two candidates from what the session measures: `batch`
    (sP from the takes' disagreement and each take mean's batch-means SE, `glove_zero.py`'s `weighted_se`),
    `batch+curve` (plus the curve's level at the still pose's counts as its fitted takes disagree about it: the
    spread of each take's mean residual, target - reading, on its samples reading within LOW_BAND_DEG of the pin,
    over sqrt(their number)); and with the truth, a bound: the pin with its `noise` part removed (what reading the
    static takes free of the counts' noise and quantisation could reach at best), whole and weighted as stated."""
    print("| kind | target | pin | " + " | ".join(f"{k} (w)" for k in CANDIDATES) +
          " | bound: pin without noise, whole / stated w |")
    print("|---" * (len(CANDIDATES) + 4) + "|")
    for kind, suffix in KINDS.items():
        rs = [r for r in rows if r["sensor"].endswith(suffix)]
        if not rs:
            continue
        c, eT = np.array([r["c"] for r in rs]), np.array([r["eT"] for r in rs])
        nz, ws = np.array([r["static"]["noise"] for r in rs]), np.array([r["w"] for r in rs])
        cells = []
        for k in CANDIDATES:
            w = np.array([_candidate_w(r, k) for r in rs])
            cells.append(f"{_rms(eT - w * c):.2f} ({np.mean(w):.2f})")
        print(f"| {kind} | {_rms(eT):.2f} | {_rms(eT - c):.2f} | " + " | ".join(cells) +
              f" | {_rms(eT - (c - nz)):.2f} / {_rms(eT - ws * (c - nz)):.2f} |")
    ceilings(rows)


FINGER_COLUMNS = 15     # the glove fingers pooled: 4 MCP f-e, 4 PIP, 4 DIP, 3 spreads


def ceilings(rows: list) -> None:
    """What any share of the pin could gain: the change of the glove fingers' mean squared error (deg^2; the
    FINGER_COLUMNS columns of equal weight per subject, the shift's change of each MCP f-e and PIP column's
    constant error alone, the DIP's following of its PIP not counted) against the stated w, for the MCP f-e pinned
    whole (the PIP as stated), and with the truth: the truth's w* per kind, and each sensor shifted by its own
    constant error (e_T: no constant error left)."""
    n_subjects = len({r["subject"] for r in rows})
    kinds = {k: [r for r in rows if r["sensor"].endswith(s)] for k, s in KINDS.items()}
    w_star = {k: float(np.mean([r["eT"] * r["c"] for r in rs]) / np.mean([r["c"] ** 2 for r in rs]))
              for k, rs in kinds.items() if rs}

    def change(share) -> float:
        tot = sum((r["eT"] - share(k, r) * r["c"]) ** 2 - (r["eT"] - r["w"] * r["c"]) ** 2
                  for k, rs in kinds.items() for r in rs)
        return tot / (FINGER_COLUMNS * n_subjects)

    print("\nthe fingers' mean squared error's change against the stated w (deg^2): MCP f-e pinned whole "
          f"{change(lambda k, r: 1.0 if k == 'MCP f-e' else r['w']):+.3f}; the truth's w* per kind "
          f"{change(lambda k, r: w_star[k]):+.3f}; each sensor's own constant error removed "
          f"{change(lambda k, r: r['eT'] / r['c'] if r['c'] else 0.0):+.3f}")


def _rms(x) -> float:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x ** 2))) if x.size else float("nan")


def _corr(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.mean(a * b) / np.sqrt(np.mean(a * a) * np.mean(b * b)))


def main(argv=None) -> int:
    ap = glove_parser(__doc__, SUBJECTS)
    ap.add_argument("--rows", action="store_true", help="print every sensor's parts too")
    ap.add_argument("--json", type=Path, help="write the rows here")
    args = ap.parse_args(argv)
    t0 = print_run_header(args.subjects)
    res = map_levels(_job, args.levels, args.subjects, (), args.jobs, "zero_pin_")
    allrows = []
    for level, per in res.items():
        rows = [r for rs in per for r in rs]
        allrows += rows
        print(f"\n## {level}: the pin's and the target level's constant errors split (deg), {len(per)} subjects\n")
        summary(rows)
        if args.rows:
            print("\n| subject | column | take | total | warm | noise | play | imprint | own | reading | truth |")
            print("|---" * 11 + "|")
            for r in rows:
                for name, p in list(r["takes"].items()) + [("validation", r["valid"])]:
                    print(f"| {r['subject']} | {r['column']} | {name} | " + " | ".join(
                        f"{p[k]:+.2f}" for k in ("total",) + PARTS) + f" | {p.get('reading', np.nan):+.2f} | "
                        f"{p.get('truth', np.nan):+.2f} |")
                print(f"| {r['subject']} | {r['column']} | e_T {r['eT']:+.2f}, c {r['c']:+.2f}, w {r['w']:.2f}, "
                      f"ref: " + ", ".join(f"{k} {v:+.2f}" for k, v in r["ref"].items()) + " | | | | | | | | |")
    if args.json:
        args.json.write_text(json.dumps(allrows, indent=1))
    print_run_footer(t0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
