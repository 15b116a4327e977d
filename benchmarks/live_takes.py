"""Live angles take by take, as the wizard's plot showed them, against the simulator's truth.

For N simulated subjects drawn over the range people span (hand length 140-230 mm: a child to a large adult;
palm width 0.42-0.48 of it), every take of the session goes through `handcal.calibration.live.live_angles.live_trial_angles`
(`handcal angles --method live`): the estimator rests on the takes recorded before it, the static take
itself on nothing (no zero yet). Per take and angle: RMS error against the truth (degrees, the frames shown),
the largest step between consecutive frames (degrees; the truth's own largest step beside it: what the hand
moved), and the share of frames not shown (NaN: not seen, or judged untrustworthy). `--compare REV` runs the
same subjects through the code of a git revision (exported to a temporary folder, run in a subprocess) in the
same run, so before and after are measured on the same machine and subjects.

    .venv/bin/python benchmarks/live_takes.py [--subjects 6 | --subjects 0:140 1:170 ...] [--seed 100]
        [--compare 4a2b7a8] [--all] [--marker-set ik] [--skin noisy] [--offline]

--subjects N draws N subjects (`draw_subjects`, the simulator's drawn deviations); SEED:HAND_MM specs simulate
the nominal subject of that hand length (palm 85/190 of it), as `handcal simulate --nominal` and the other
benchmarks do. --marker-set ik reads every session as the reduced set (`live_trial_angles(..., marker_set="ik")`:
the dorsum, one DIP marker per finger, the thumb chain; the other markers are ignored). --skin: the simulator's
skin and tracker level. Every run also prints the pooled RMS per column over the non-static takes (and the share
shown); --offline adds, on the same sessions and takes, the offline one-marker IK (`ik_angles.ik_trial`, the
whole session's personalised model) with finger_method "closed" and "robust", and the live estimator on the
whole session's geometry ("live, all takes"): rigid marker vs skin-aware, per frame vs the whole series,
the takes before vs all.

Targets (issue 21): every take, every angle shown: RMS <= 5 deg, no step above what the hand moved plus a few
degrees (STEP_MARGIN_DEG).
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RMS_TARGET_DEG = 5.0
STEP_MARGIN_DEG = 3.0          # a step may exceed the truth's largest step by this (noise, a marker returning)


def draw_subjects(n: int, seed: int) -> list[tuple[int, float, float]]:
    """[(seed, hand length mm, palm width mm)]: lengths spread evenly over 140-230 mm (shuffled), widths
    0.42-0.48 of the length."""
    rng = np.random.default_rng(seed)
    hl = np.linspace(140.0, 230.0, n) + rng.uniform(-5, 5, n) * (n > 1)
    hl = np.clip(hl, 140.0, 230.0)
    pw = hl * rng.uniform(0.42, 0.48, n)
    return [(seed + i, float(h), float(p)) for i, (h, p) in enumerate(zip(hl, pw))]


def parse_subjects(specs: list[str], seed: int) -> list[tuple[int, float, float, bool]]:
    """[(seed, hand length mm, palm width mm, nominal)] from ["N"] (drawn, `draw_subjects`) or SEED:HAND_MM specs
    (the nominal subject, palm 85/190 of the hand length)."""
    if len(specs) == 1 and ":" not in specs[0]:
        return [(s, h, p, False) for s, h, p in draw_subjects(int(specs[0]), seed)]
    out = []
    for spec in specs:
        sd, hand = spec.split(":")
        out.append((int(sd), float(hand), 85.0 * float(hand) / 190.0, True))
    return out


def _cells(tab, tv) -> dict:
    """{column: [rms, max step, truth max step, share NaN, sum of squared errors, frames shown]}."""
    cols = {}
    for j, c in enumerate(tab.columns):
        v = tab.values[:, j]
        ref = tv.values[:, tv.columns.index(c)]
        d = v - ref
        ok = np.isfinite(d)
        dv = np.abs(np.diff(v))
        cols[c] = [float(np.sqrt(np.mean(d[ok] ** 2))) if ok.any() else None,
                   float(np.nanmax(dv)) if np.isfinite(dv).any() else None,
                   float(np.nanmax(np.abs(np.diff(ref)))), float(1.0 - ok.mean()),
                   float(np.sum(d[ok] ** 2)), int(ok.sum()), int(ok.size)]
    return cols


def measure(work: Path, subjects, marker_set: str | None = None, skin: str = "nominal",
            offline: bool = False) -> dict:
    """{method: {subject key: {take: {column: [rms, max step, truth max step, share NaN, sse, shown, frames]}}}};
    method "live" (`live_trial_angles`), with offline also "live, all takes", "ik closed", "ik robust"."""
    sys.path.insert(0, str(ROOT))
    from handcal.calibration.angles.angle_table import AngleTable
    from handcal.calibration.live.live_angles import live_trial_angles
    from handcal.devices.files.session_io import load_session, load_trial_markers
    from handcal.devices.simulator import VirtualSubject, simulate_session

    out = {}
    for sub in subjects:
        seed, hl, pw, nominal = (tuple(sub) + (False,))[:4]
        folder = work / f"s{seed}_{hl:.0f}{'n' if nominal else ''}_{skin}"
        if not (folder / "session.json").exists():
            simulate_session(folder, seed=seed, skin=skin, subject=VirtualSubject(
                seed, hand_length_mm=hl, palm_width_mm=pw, nominal=nominal))
        s = load_session(folder)
        truth = Path(str(folder) + ".truth")
        key = f"{seed} ({hl:.0f} mm)"
        truths = {tr.name: AngleTable.read_csv(truth / f"{tr.name}.angles.csv") for tr in s.trials}
        res = {}
        for tr in s.trials:
            kw = {"marker_set": marker_set} if marker_set else {}
            res[tr.name] = _cells(live_trial_angles(s, tr, **kw), truths[tr.name])
        out.setdefault("live", {})[key] = res
        if not offline:
            continue
        from handcal.calibration.angles.ik_angles import ik_static, ik_trial
        from handcal.calibration.live.live_angles import LiveGeometry, live_angles_of
        from handcal.calibration.personalised.personalise import personalise

        pers = personalise(s)
        st = ik_static(load_trial_markers(s, s.of_kind("static")[0]), pers)
        geo = LiveGeometry.from_session(s, marker_set or "ik", personalised=pers)
        su = s.subject
        for tr in s.trials:
            m = load_trial_markers(s, tr)
            out.setdefault("live, all takes", {}).setdefault(key, {})[tr.name] = _cells(
                live_angles_of(m, su.hand_length_mm, su.palm_width_mm, su.side, geo), truths[tr.name])
            for fm in ("closed", "robust"):
                out.setdefault(f"ik {fm}", {}).setdefault(key, {})[tr.name] = _cells(
                    ik_trial(m, pers, st, finger_method=fm, kind=tr.kind), truths[tr.name])
    return out


def run_revision(rev: str, work: Path, subjects, **kw) -> dict:
    """measure() on the code of git revision `rev` (exported with git archive), in a subprocess."""
    tree = Path(tempfile.mkdtemp(prefix="live_takes_rev_"))
    arch = subprocess.run(["git", "-C", str(ROOT), "archive", rev], capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(tree)], input=arch, check=True)
    from _common import source_tree

    path, _ = source_tree(tree)
    code = (f"import sys, json; sys.path.insert(0, {path!r}); sys.path.insert(0, {str(ROOT / 'benchmarks')!r});"
            f"import live_takes as lt; lt.ROOT = __import__('pathlib').Path({str(tree)!r});"
            f"print(json.dumps(lt.measure(__import__('pathlib').Path({str(work)!r}), {subjects!r}, **{kw!r})))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tree,
                          env={"PYTHONPATH": path, "PATH": "/usr/bin:/bin", "QT_QPA_PLATFORM": "offscreen"})
    if proc.returncode != 0:
        raise RuntimeError(f"revision {rev}: {proc.stderr.strip()[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def summary(res: dict) -> dict:
    """{take: {column: (worst rms, worst step - truth step, worst NaN share)}} over subjects."""
    out = {}
    for subj in res.values():
        for take, cols in subj.items():
            t = out.setdefault(take, {})
            for c, (rms, step, tstep, nan, *_) in cols.items():
                w = t.setdefault(c, [np.nan, np.nan, 0.0])
                if rms is not None:
                    w[0] = np.nanmax([w[0], rms])
                if step is not None:
                    w[1] = np.nanmax([w[1], step - tstep])
                w[2] = max(w[2], nan)
    return out


def count_misses(res: dict) -> tuple[int, int, int]:
    """(take x angle x subject cells with RMS > target, with a step > truth + margin, cells with a value)."""
    n_rms = n_step = n = 0
    for subj in res.values():
        for cols in subj.values():
            for rms, step, tstep, *_ in cols.values():
                if rms is None:
                    continue
                n += 1
                n_rms += rms > RMS_TARGET_DEG
                n_step += step is not None and step > tstep + STEP_MARGIN_DEG
    return n_rms, n_step, n


def print_tables(runs: dict, show_all: bool) -> None:
    names = list(runs)
    sums = {k: summary(v) for k, v in runs.items()}
    takes = list(next(iter(sums.values())))
    print("\nper take and angle, worst over the subjects: RMS deg / largest step beyond the truth's deg / "
          "most frames not shown")
    head = "  ".join(f"{n:>22}" for n in names)
    for take in takes:
        print(f"\n{take}\n  {'angle':<20} {head}")
        cols = list(sums[names[-1]][take])
        for c in cols:
            cells = []
            bad = False
            for n in names:
                rms, step, nan = sums[n].get(take, {}).get(c, (np.nan, np.nan, 1.0))
                bad |= (rms > RMS_TARGET_DEG) or (step > STEP_MARGIN_DEG)
                cells.append(f"{rms:6.1f} /{step:6.1f} /{100 * nan:4.0f}%")
            if show_all or bad:
                print(f"  {c:<20} " + "  ".join(f"{x:>22}" for x in cells))
    print("\nper take, over every angle and subject: cells off target (RMS > 5 deg | step > truth + "
          f"{STEP_MARGIN_DEG:.0f} deg) / worst RMS / worst step beyond the truth / angle-subject cells not shown")
    print(f"  {'take':<20} " + "  ".join(f"{n:>34}" for n in names))
    for take in takes:
        cells = []
        for n in names:
            nr = ns = hid = 0
            wr = ws = 0.0
            for subj in runs[n].values():
                for rms, step, tstep, *_ in subj.get(take, {}).values():
                    if rms is None:
                        hid += 1
                        continue
                    nr += rms > RMS_TARGET_DEG
                    ns += step is not None and step > tstep + STEP_MARGIN_DEG
                    wr = max(wr, rms)
                    ws = max(ws, (step or 0.0) - tstep)
            cells.append(f"{nr:3d} | {ns:3d} / {wr:5.1f} / {ws:5.1f} / {hid:3d}")
        print(f"  {take:<20} " + "  ".join(f"{x:>34}" for x in cells))
    print("\nsummary: cells (take x angle x subject) off target")
    for n in names:
        r, s, tot = count_misses(runs[n])
        worst_rms = max((v[0] for t in sums[n].values() for v in t.values() if v[0] == v[0]), default=np.nan)
        worst_step = max((v[1] for t in sums[n].values() for v in t.values() if v[1] == v[1]), default=np.nan)
        print(f"  {n:<12} RMS > {RMS_TARGET_DEG:.0f} deg: {r} of {tot};  step > truth + {STEP_MARGIN_DEG:.0f} deg: "
              f"{s} of {tot};  worst RMS {worst_rms:.1f} deg, worst step beyond the truth {worst_step:.1f} deg")


def print_pooled(runs: dict) -> None:
    """Per column, pooled over the subjects and the non-static takes: RMS (deg) of the frames shown / share shown."""
    from handcal.hand_model.angles import ANGLE_COLUMNS
    from handcal.hand_model.digits import FINGERS

    names = list(runs)
    print("\npooled over the subjects and the non-static takes: RMS deg (frames shown) / share of frames shown")
    print(f"  {'angle':<22} " + "  ".join(f"{n[:22]:>22}" for n in names))

    def pool(res, pick):
        sse = n = tot = 0
        for subj in res.values():
            for take, cols in subj.items():
                if take.startswith("static"):
                    continue
                for c, v in cols.items():
                    if pick(c):
                        sse, n, tot = sse + v[4], n + v[5], tot + v[6]
        return (np.sqrt(sse / n) if n else np.nan), (n / tot if tot else np.nan)

    rows = [(c, lambda x, c=c: x == c) for c in ANGLE_COLUMNS]
    rows += [("FINGERS POOLED", lambda x: x.split("_")[0] in FINGERS and not x.endswith("_rel")),
             ("PIP pooled", lambda x: x.endswith("_pip_fe") and x.split("_")[0] in FINGERS),
             ("DIP pooled", lambda x: x.endswith("_dip_fe") and x.split("_")[0] in FINGERS),
             ("MCP f-e pooled", lambda x: x.endswith("_mcp_fe") and x.split("_")[0] in FINGERS)]
    for label, pick in rows:
        cells = []
        for n in names:
            r, sh = pool(runs[n], pick)
            cells.append(f"{r:6.2f} / {100 * sh:5.1f}%")
        print(f"  {label:<22} " + "  ".join(f"{x:>22}" for x in cells))


FLEXION_TAKES = ("flexion", "flexion_v1", "flexion_v2", "pip_dip_fe")
STILL_TAKES = ("abad", "abad_v1", "abad_v2", "static_end", "mcp_fe")      # the fingers straight (or still)


def print_groups(runs: dict) -> None:
    """Fingers pooled (RMS deg over the frames shown, every subject) and the worst cell (take x angle x subject
    RMS) of the flexion takes and of the takes that hold the fingers straight or still."""
    from handcal.hand_model.digits import FINGERS

    print("\nfingers pooled / worst cell RMS deg, by takes")
    for label, group in (("flexion takes", FLEXION_TAKES), ("straight/still takes", STILL_TAKES)):
        cells = []
        for n, res in runs.items():
            sse = cnt = 0
            worst = 0.0
            for subj in res.values():
                for take, cols in subj.items():
                    if take not in group:
                        continue
                    for c, v in cols.items():
                        if c.split("_")[0] in FINGERS and not c.endswith("_rel") and v[5]:
                            sse, cnt, worst = sse + v[4], cnt + v[5], max(worst, v[0])
            cells.append(f"{n[:16]}: {np.sqrt(sse / cnt) if cnt else np.nan:6.2f} / {worst:5.1f}")
        print(f"  {label:<22} " + "   ".join(cells))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", nargs="+", default=["6"], help="N (drawn) or SEED:HAND_MM specs (nominal subject)")
    ap.add_argument("--marker-set", choices=("reference", "ik"), help="read every session as this marker set")
    ap.add_argument("--skin", choices=("nominal", "noisy"), default="nominal")
    ap.add_argument("--offline", action="store_true", help="also the offline IK (closed, robust) and the live "
                    "estimator on the whole session's geometry")
    ap.add_argument("--seed", type=int, default=100)
    ap.add_argument("--compare", help="a git revision to measure beside this tree (e.g. the branch's base)")
    ap.add_argument("--all", action="store_true", help="every angle, not only those off target")
    ap.add_argument("--work", type=Path, help="keep the simulated sessions here (default: a temporary folder)")
    args = ap.parse_args()
    import os
    import time

    subjects = parse_subjects(args.subjects, args.seed)
    t0, load0 = time.perf_counter(), os.getloadavg()[0]
    print("subjects (seed, hand length mm, palm width mm):",
          ", ".join(f"{s} {h:.0f}/{p:.0f}{' nominal' if n else ''}" for s, h, p, n in subjects),
          f"; skin {args.skin}; marker set {args.marker_set or 'as recorded'}")
    kw = {"marker_set": args.marker_set, "skin": args.skin}
    with tempfile.TemporaryDirectory() as tmp:
        work = args.work or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        runs = {}
        if args.compare:
            runs[f"before {args.compare}"] = run_revision(args.compare, work, subjects, **kw)["live"]
        here = measure(work, subjects, offline=args.offline, **kw)
        runs["this tree"] = here.pop("live")
        print_tables(runs, args.all)
        print_pooled({**runs, **here})
        print_groups(runs)
    print(f"\n{time.perf_counter() - t0:.0f} s, load average {load0:.1f} -> {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
