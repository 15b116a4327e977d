"""The structure of the reference method's finger angle errors (issue 24; first the MCP f-e, then any column): per finger and session, how much is a
constant offset over the session, a gain (slope of estimate against truth - 1), per-take offsets, and what is
left within the takes. RMS in degrees over every non-static take's frames (each part's RMS over the same frames;
the four are orthogonal by construction: offset, then gain, then take means of what is left, then the rest).

    .venv/bin/python benchmarks/mcp_fe_structure.py [--subjects 0:140 2:190] [--levels nominal noisy]
                                                    [--columns mcp_fe pip_fe dip_fe] [--diag]
                                                    [--no-slide {level,all}]

--diag adds the diagnostic (the simulator's truth substituted, never in the shipped estimator): the same
decomposition with the MCP centres the simulator's instead of the mcp_fe fit, and the fitted centres' error.
--no-slide (a diagnostic too): the same sessions simulated with the markers' systematic slide across their
joints switched off, everything else drawn alike (the same seeds: noise, drift, movements): 'level' the noisy
level's extra slide (`skin_model.LEVELS`), 'all' that and the subject's own (`MarkerAttachment.slide`).
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import read_angle_csv, run  # noqa: E402
from handcal.hand_model.digits import FINGERS  # noqa: E402


def decompose(errs, truth) -> dict:
    """errs, truth: [per-take (N,) deg] of one column -> {part: RMS deg} over all their frames."""
    e = np.concatenate(errs)
    t = np.concatenate(truth)
    n = e.size
    off = e.mean()
    tc = t - t.mean()
    g = float((tc @ (e - off)) / (tc @ tc)) if (tc @ tc) > 0 else 0.0
    gain_part = g * tc
    r = e - off - gain_part
    take = np.concatenate([np.full(x.size, 0.0) for x in errs])
    i = 0
    for x in errs:
        take[i:i + x.size] = r[i:i + x.size].mean()
        i += x.size
    rest = r - take
    q = lambda v: float(np.sqrt(np.mean(v ** 2))) if n else float("nan")
    return {"total": q(e), "offset": abs(float(off)), "gain": q(gain_part), "take": q(take), "within": q(rest),
            "slope": g, "at_rest": float(off - g * t.mean())}


def session_errors(session: Path, columns, subst: str | None = None) -> dict:
    """{column: ([per-take errors], [per-take truth])} of the reference angles of one simulated session."""
    from handcal.calibration.angles.session_angles import trial_angles
    from handcal.devices.files.session_io import load_session

    s = load_session(session)
    truth_dir = Path(str(session) + ".truth")
    tabs = trial_angles(s, "reference")
    out = {c: ([], []) for c in columns}
    for tr in s.trials:
        if tr.kind == "static" or tr.name not in tabs:
            continue
        for c, (err, ref) in _against_truth(tabs[tr.name], truth_dir, tr.name, columns).items():
            out[c][0].append(err)
            out[c][1].append(ref)
    return out


def _against_truth(tab, truth_dir, name, columns) -> dict:
    """{column: (estimate - truth (n,), truth (n,))} deg over one take's frames where both are finite."""
    tt, truth = read_angle_csv(truth_dir / f"{name}.angles.csv")
    out = {}
    for c in columns:
        est = tab.values[:, tab.columns.index(c)]
        ref = np.interp(tab.time_s, tt, truth[c], left=np.nan, right=np.nan)
        ok = np.isfinite(est) & np.isfinite(ref)
        out[c] = (est[ok] - ref[ok], ref[ok])
    return out


def session_dir(work: Path, seed: int, hand: float, level: str, no_slide: str | None) -> Path:
    return work / f"s{seed}_{int(hand)}_{level}{'_noslide_' + no_slide if no_slide else ''}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", nargs="+", default=["0:140", "1:170", "2:190", "3:210", "4:230"])
    ap.add_argument("--levels", nargs="+", default=["nominal", "noisy"], choices=("nominal", "noisy"))
    ap.add_argument("--columns", "--suffix", nargs="+", default=["mcp_fe"], help="columns <finger>_<suffix>")
    ap.add_argument("--no-slide", choices=("level", "all"), default=None,
                    help="simulate with the markers' slide switched off (a diagnostic)")
    ap.add_argument("--keep", default=None, help="keep the simulated sessions in this folder")
    ap.add_argument("--diag", action="store_true", help="also with the true MCP centres (a diagnostic)")
    args = ap.parse_args()
    cols = [f"{f}_{c}" for c in args.columns for f in FINGERS]
    t0, load0 = time.time(), os.getloadavg()[0]
    tmp = tempfile.TemporaryDirectory()
    work = Path(args.keep or tmp.name)
    work.mkdir(parents=True, exist_ok=True)
    pooled = {lv: {p: [] for p in ("total", "offset", "gain", "take", "within")} for lv in args.levels}
    print("| level | subject | column | total | session offset | gain (slope-1) | per-take offsets | within takes "
          "| error at rest (e = a + g truth: a) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for lv in args.levels:
        for sub in args.subjects:
            seed, hand = int(sub.split(":")[0]), float(sub.split(":")[1])
            session = session_dir(work, seed, hand, lv, args.no_slide)
            if not (session / "session.json").exists():
                if args.no_slide:
                    simulate_without_slide(session, seed, hand, lv, args.no_slide)
                else:
                    run("simulate", session, "--seed", seed, "--nominal", "--hand-length", hand, "--skin", lv,
                        "--label-swaps", 0)
            per = session_errors(session, cols)
            for c in cols:
                d = decompose(*per[c])
                for p in pooled[lv]:
                    pooled[lv][p].append(d[p])
                print(f"| {lv} | {sub} | {c} | {d['total']:.2f} | {d['offset']:.2f} | {d['gain']:.2f} "
                      f"({d['slope']:+.3f}) | {d['take']:.2f} | {d['within']:.2f} | {d['at_rest']:+.2f} |", flush=True)
    print("\nRMS over subjects and fingers of each part (deg):")
    for lv, parts in pooled.items():
        print(f"- {lv}: " + ", ".join(f"{p} {np.sqrt(np.mean(np.square(v))):.2f}" for p, v in parts.items()))
    if args.diag:
        print("\nDiagnostic, reference_trial directly (no NaN contract): as shipped / with the true MCP centres; "
              "fitted MCP centre error (true - fitted, mm, RMS over fingers and subjects, x y z):")
        for lv in args.levels:
            got = {v: {p: [] for p in ("total", "offset", "gain", "take", "within")} for v in (False, True)}
            cerr = []
            for sub in args.subjects:
                seed, hand = int(sub.split(":")[0]), float(sub.split(":")[1])
                for v in (False, True):
                    res, fitted = diag_session(session_dir(work, seed, hand, lv, args.no_slide), cols, v)
                    if not v:
                        cerr += list(fitted.values())
                    for c in cols:
                        d = decompose(res[c][0], res[c][1])
                        for p in got[v]:
                            got[v][p].append(d[p])
            cells = [", ".join(f"{p} {np.sqrt(np.mean(np.square(got[v][p]))):.2f}" for p in got[v]) for v in (False, True)]
            print(f"- {lv}: shipped: {cells[0]}; true MCP centres: {cells[1]}; centre error "
                  + " ".join(f"{x:.2f}" for x in np.sqrt(np.mean(np.square(cerr), axis=0))) + " mm")
    print(f"\n{time.time() - t0:.0f} s, load average {load0:.1f} -> {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")



# ----------------------------------------------------------------------------- diagnostics (truth substituted)
def simulate_without_slide(session: Path, seed: int, hand: float, level: str, which: str) -> None:
    """`handcal simulate --nominal --seed --hand-length --skin level` in-process with the markers' systematic
    slide across their joints zero: the level's extra slide ('level'), and the subject's own too ('all'). The
    random draws are the same (a slide range (0, 0) still draws), so the rest of the session is alike."""
    import dataclasses

    from handcal.devices.simulator import skin_model
    from handcal.devices.simulator.session import simulate_session
    from handcal.devices.simulator.subject import VirtualSubject

    subject = VirtualSubject(seed, hand, 85.0 * hand / 190.0, side="right", nominal=True)
    if which == "all":
        subject.markers = {k: dataclasses.replace(m, slide=0.0) for k, m in subject.markers.items()}
    saved = skin_model.LEVELS[level]
    skin_model.LEVELS[level] = dataclasses.replace(saved, slide_mm=(0.0, 0.0))
    try:
        simulate_session(session, seed=seed, subject=subject, skin=level)
    finally:
        skin_model.LEVELS[level] = saved


def _true_to_est(frame, geometry) -> tuple:
    """(R, t) taking the simulator's true hand frame onto the estimator's (Kabsch of the static dorsum markers)."""
    from handcal.hand_model.geometry import kabsch
    from handcal.hand_model.marker_labels import DORSUM_LABELS

    true = np.array([geometry["static_markers_hand_frame"][lab] for lab in DORSUM_LABELS])
    r, t = kabsch(frame.template_, true[None])
    return r[0], t[0]


def diag_session(session: Path, cols, true_centre: bool = False) -> tuple:
    """({column: ([errors], [truth], [take names])}, {finger: true - fitted MCP centre (3,) mm}) of the reference
    angles of one session, computed as the shipped estimator does; true_centre: with the MCP centres the
    simulator's (`_true_to_est`) put in place of the mcp_fe fit before the rest of the personalisation (a
    diagnostic: the shipped estimator never sees the truth)."""
    import json

    from handcal.calibration.angles.determinacy import digit_modes
    from handcal.calibration.angles.reference import reference_trial, static_reference
    from handcal.calibration.personalised import personalise as per
    from handcal.core.trial_kinds import EXTENDED_KINDS, FINGER_REST_KINDS
    from handcal.devices.files.session_io import load_session, load_trial_markers

    s = load_session(session)
    truth_dir = Path(str(session) + ".truth")
    geo = json.loads((truth_dir / "geometry.json").read_text())
    fitted = {}
    shipped = per._mcp_centres

    def mcp_centres(fitting, data):
        shipped(fitting, data)
        r, t = _true_to_est(fitting.frame, geo)
        for f in FINGERS:
            true = r @ np.asarray(geo["joint_centres"][f]["mcp"]) + t
            fitted[f] = true - fitting.centres.mcp[f]
            if true_centre:
                fitting.centres.mcp[f] = true
    per._mcp_centres = mcp_centres
    try:
        pers = per.personalise(s)
    finally:
        per._mcp_centres = shipped
    right = (lambda m: m.mirrored()) if s.subject.side == "left" else (lambda m: m)
    mk = {t.name: right(load_trial_markers(s, t)) for t in s.trials if t.markers}
    first = [t for t in s.of_kind("static") if t.markers][0].name
    modes = digit_modes(mk[first], "skin")
    ext = [mk[t.name] for t in s.trials if t.markers and t.kind in EXTENDED_KINDS and not t.validation]
    rest = [mk[t.name] for t in s.trials if t.markers and t.kind in FINGER_REST_KINDS and not t.validation
            and t.name != first]
    zero = static_reference(mk[first], pers, ext, modes, rest)
    res = {c: ([], [], []) for c in cols}
    for tr in s.trials:
        if tr.name not in mk or tr.kind == "static" and tr.name == first:
            continue
        tab = reference_trial(mk[tr.name], pers, zero, modes)
        for c, (err, ref) in _against_truth(tab, truth_dir, tr.name, cols).items():
            res[c][0].append(err)
            res[c][1].append(ref)
            res[c][2].append(tr.name)
    return res, fitted


if __name__ == "__main__":
    main()
