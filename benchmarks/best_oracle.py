"""The error budget of `best` (the joint fit over time): how much of its error each thing it cannot know costs.

Diagnostic only: nothing here is used by an estimator. For each subject and level the same session is simulated
(`devices.simulator.session.simulate_session`, as `handcal simulate --nominal --hand-length H --skin LEVEL`) and
read by the method as shipped (`best_angles.session_best_angles`, its defaults), and then again with one thing it
has to estimate or put up with replaced by the simulator's truth, then several together:

    shipped   the method on the session, as `benchmarks/best_angles_levels.py` runs it
    model     the personalised model (joint centres, segment lengths, marker depths, along-offsets, rolls,
              slides, the dorsum frame) personalised on the same subject's *exact* markers (the same takes with
              no tracker noise and no skin drift) instead of on the session's own; the markers' systematic slide
              across the joints (noisy level) is the model's to know, as its per-radian slides: the exact markers
              keep the slide of the markers read (`model_without`). Until 2026-12-25 they had none, and the MCP
              f-e refit read the slide-free model on the slid markers: index MCP -3.9 deg in subject 0:140's
              mcp_fe take (stage "model+coupling, slide-free model"; docs/benchmarks.md, 2026-12-25)
    coupling  the DIP-PIP coupling prior is the simulator's true curve of each finger (free flexion; MCP held in
              pip_dip_fe), SD 1 deg (the method's floor; the simulator's DIP scatters about its curve by at most
              1.5 deg RMS, growing with PIP), for every finger (none kept on the reference's angles)
    model+coupling  both: everything a session could in principle measure, given as truth; the markers as
              recorded. What is left is the bound of this kind of method on these markers
    drift     the session's markers without any skin drift (the subject's and the level's)
    slide     ... without the noisy level's systematic slide across the joints (noisy only; the subject's own
              slide per radian, which the model has, stays)
    noise     ... without tracker noise
    all       model, coupling, and markers without drift, slide and noise: the method's own floor (its
              smoother-free angles, the drift spline's freedom, its priors, the solver, the planar chain)
    all+noise, all+noise+drift   the floor with the noise, then the drift too, back (cumulative: ... + slide is
              model+coupling, + the session's model and coupling is shipped)
Diagnostics (--stages): "true curve" the true curves at the session's fits' SD, "sd 1" the session's curves at SD
1 deg (the coupling's curve apart from its weight); "MCP refitted", "model+coupling, MCP refitted" the MCP f-e
refitted by the joint fit too (`refit=(0, 1, 2)`); "model, no MCP refit", "model+coupling, no MCP refit" the
fingers' MCP f-e not refitted (`refit=(1, 2)`, the per-frame chain's); "model, slide-free model", "model+coupling,
slide-free model" the model personalised on markers without the slide too (the stages before 2026-12-25). "slide" one at a time reads the slide-free markers with the
session's model, which fitted the slide into its per-radian slides: read the cumulative stages for the slide.
The zero (`static_reference`) is always recomputed from the markers read, with the model read. RMS of estimate −
truth (degrees) over every non-static take, per column, per subject, and pooled; what each piece costs is read in
quadrature against `shipped` (sqrt(shipped² − stage²), 0 where the stage reads worse).

    .venv/bin/python benchmarks/best_oracle.py [--subjects 0:140 1:170 2:190 3:210 4:230] [--levels nominal noisy]
                                               [--stages shipped model coupling ...] [--jobs 1]
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from types import SimpleNamespace

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import map_jobs  # noqa: E402
from accuracy_levels import DEFAULT_SUBJECTS, rms  # noqa: E402
from best_angles_levels import _errors, group  # noqa: E402
from handcal.hand_model.digits import FINGERS  # noqa: E402

# stage: (personalised on exact markers, coupling prior, markers without: drift, slide, noise, and
# session_best_angles keywords); exact True: on the markers read without their drift and noise (`model_without`),
# "slide-free": without their slide too; coupling None: the session's, "true": the simulator's curve at SD 1 deg,
# "true curve": the simulator's curve at the session's SD, "sd 1": the session's curve at SD 1 deg
STAGES = {"shipped": (False, None, (), {}),
          "model": (True, None, (), {}),
          "coupling": (False, "true", (), {}),
          "model+coupling": (True, "true", (), {}),
          "drift": (False, None, ("drift",), {}),
          "slide": (False, None, ("slide",), {}),
          "noise": (False, None, ("noise",), {}),
          "all": (True, "true", ("drift", "slide", "noise"), {}),
          # cumulative from the floor up: what the markers cost the method given what a session could measure
          "all+noise": (True, "true", ("drift", "slide"), {}),
          "all+noise+drift": (True, "true", ("slide",), {}),
          # diagnostics of the pieces: the coupling's curve apart from its weight; MCP f-e refitted too
          "true curve": (False, "true curve", (), {}),
          "sd 1": (False, "sd 1", (), {}),
          "model+coupling, MCP refitted": (True, "true", (), {"refit": (0, 1, 2)}),
          "MCP refitted": (False, None, (), {"refit": (0, 1, 2)}),
          "model, no MCP refit": (True, None, (), {"refit": (1, 2)}),
          "model+coupling, no MCP refit": (True, "true", (), {"refit": (1, 2)}),
          "model, slide-free model": ("slide-free", None, (), {}),
          "model+coupling, slide-free model": ("slide-free", "true", (), {})}
DEFAULT_STAGES = ("shipped", "model", "coupling", "model+coupling", "drift", "slide", "noise", "all", "all+noise",
                  "all+noise+drift")
TRUE_COUPLING_SD_DEG = 1.0


def model_without(without=(), exact=True) -> tuple:
    """What the markers a stage's model is personalised on leave out (sorted, `simulate`'s `without`), given the
    markers read leave out `without`: their drift and noise (exact), and the slide only where the markers read have
    none (or exact "slide-free"); () when the model is the session's (exact False). The slide is the model's (its
    per-radian slides take it), the drift and noise not."""
    if not exact:
        return ()
    extra = {"drift", "noise"} | ({"slide"} if exact == "slide-free" else set())
    return tuple(sorted(set(without) | extra))


def simulate(seed: int, hand: float, level: str, folder: Path, without=()) -> Path:
    """The session `handcal simulate --seed S --nominal --hand-length H --skin LEVEL` writes, with the skin
    motion and tracker noise named in `without` ("drift", "slide", "noise") left out; the same movements,
    occlusions and glove (the generators are the same; a noise of 0 still draws)."""
    from handcal.devices.simulator import skin_model
    from handcal.devices.simulator.session import simulate_session
    from handcal.devices.simulator.subject import VirtualSubject

    subject = VirtualSubject(seed, hand, 85.0 * hand / 190.0, nominal=True)
    if "drift" in without:
        subject.drift.amp = subject.drift.amp * 0.0
    shipped = skin_model.SkinMotion

    class Skin(shipped):
        def __init__(self, lv, s):
            super().__init__(lv, s)
            if "noise" in without:
                self.noise_mm = 0.0
            if "slide" in without:
                self.slide_mm = np.zeros_like(self.slide_mm)
            if "drift" in without:
                self.drift = None

    skin_model.SkinMotion = Skin
    try:
        simulate_session(folder, seed=seed, subject=subject, skin=level)
    finally:
        skin_model.SkinMotion = shipped
    return folder


class _TrueCurve:
    """The simulator's coupling curve of one finger (`subject.coupling_dip_deg`), as `DipCoupling` is read:
    DIP rad of PIP rad, and its slope."""

    def __init__(self, c: dict):
        self.c = dict(c)

    def __call__(self, p):
        from handcal.devices.simulator.subject import coupling_dip_deg

        return np.deg2rad(coupling_dip_deg(np.rad2deg(np.asarray(p, float)), self.c))

    def slope(self, p, h: float = 1e-4):
        p = np.asarray(p, float)
        return (self(p + h) - self(p - h)) / (2 * h)


def _couplings(seed: int, hand: float, pers, which: str) -> tuple[dict, dict]:
    """({finger: fit}, {finger: fit of pip_dip_fe}) as `best_angles.coupling_prior` reads them: "true" the
    simulator's curves at SD TRUE_COUPLING_SD_DEG, "true curve" at the session's fit's SD (where it has one, else
    that), "sd 1" the session's curves at SD TRUE_COUPLING_SD_DEG."""
    from handcal.devices.simulator.subject import VirtualSubject

    subject = VirtualSubject(seed, hand, 85.0 * hand / 190.0, nominal=True)

    def sd(fit):
        ok = fit is not None and fit.cv_rms_deg_ is not None and np.isfinite(fit.cv_rms_deg_)
        return float(fit.cv_rms_deg_) if ok and which == "true curve" else TRUE_COUPLING_SD_DEG

    def one(c, fit):
        if which == "sd 1":
            if fit is None or fit.curve_ is None or fit.model_ == "paper":
                return fit
            return SimpleNamespace(curve_=fit.curve_, cv_rms_deg_=TRUE_COUPLING_SD_DEG, model_=fit.model_)
        return SimpleNamespace(curve_=_TrueCurve(c), cv_rms_deg_=sd(fit), model_="true")

    free = {f: one(subject.free_coupling[f], pers.coupling.get(f)) for f in FINGERS}
    held = {f: one(subject.held_coupling[f], pers.coupling_held.get(f) or pers.coupling.get(f)) for f in FINGERS}
    return ({f: v for f, v in free.items() if v is not None}, {f: v for f, v in held.items() if v is not None})


def stage_personalised(seed: int, hand: float, session_pers, model_pers, coupling: str | None):
    """(PersonalisedModel, `session_best_angles` keywords) a stage reads the session with: the session's
    personalised model (`session_pers`) with the model, centres and dorsum frame of `model_pers` (the session's
    own, or personalised on the exact markers), no reference zero (recomputed from the markers read); coupling
    None: the session's coupling prior, else `_couplings(..., coupling)` given, not refitted on the method's own
    angles (COUPLING_REFIT off)."""
    p = dataclasses.replace(session_pers, model=model_pers.model, centres=model_pers.centres, frame=model_pers.frame,
                            reference_zero=None, reference_tables={})
    if coupling is None:
        return p, {}
    free, held = _couplings(seed, hand, session_pers, coupling)
    return dataclasses.replace(p, coupling=free, coupling_held=held), {"coupling_refit": False}


def _lengths(pers, seed: int, hand: float) -> dict:
    """{finger: (L1 - true proximal, L2 - true middle) mm} of the personalised chain."""
    from handcal.devices.simulator.subject import VirtualSubject

    subject = VirtualSubject(seed, hand, 85.0 * hand / 190.0, nominal=True)
    out = {}
    for f in FINGERS:
        fit = pers.centres.finger_fits.get(f)
        if fit is not None:
            t = subject.fingers[f]["lengths"]
            out[f] = (float(fit.params_[0] - t[0]), float(fit.params_[1] - t[1]))
    return out


def _one(job):
    seed, hand, level, work, stages = job
    from handcal.calibration.angles.best_angles import session_best_angles
    from handcal.calibration.angles.session_angles import trial_angles
    from handcal.calibration.personalised.personalise import personalise
    from handcal.devices.files.session_io import load_session

    work = Path(work)
    sessions, pers, refs = {}, {}, {}

    def data(without):
        key = tuple(sorted(without))
        if key not in sessions:
            folder = simulate(seed, hand, level, work / f"s{seed}_{int(hand)}_{level}_{'_'.join(key) or 'as'}",
                              key)
            sessions[key] = (folder, load_session(folder))
        return sessions[key]

    def personalised(without):
        key = tuple(sorted(without))
        if key not in pers:
            pers[key] = personalise(data(key)[1])
        return pers[key]

    res, secs = {}, {}
    for st in stages:
        model_exact, coupling, without, kw = STAGES[st]
        if level == "nominal" and (st in ("slide", "all+noise+drift") or model_exact == "slide-free"):
            continue                                        # the nominal level has no systematic slide
        folder, s = data(without)
        mw = model_without(without, model_exact)
        if level == "nominal" and mw:
            mw = tuple(sorted(set(mw) | {"slide"}))         # the same markers: one personalisation
        p, given = stage_personalised(seed, hand, personalised(()), personalised(mw), coupling)
        kw = {**kw, **given}
        key = tuple(sorted(without))
        if key not in refs:
            refs[key] = trial_angles(s, "reference", personalised=personalised(key))
        t0 = time.perf_counter()
        best = session_best_angles(s, p, refs[key], **kw)
        secs[st] = time.perf_counter() - t0
        res[st] = _errors(best, folder)
    exact = model_without() if level == "noisy" else ("drift", "noise", "slide")
    lengths = {"session": _lengths(personalised(()), seed, hand),
               "exact (slide kept)": _lengths(personalised(exact), seed, hand)}
    return (seed, hand, level), res, secs, lengths


def _pooled(results, level, stage):
    cols = defaultdict(list)
    for (_s, _h, lv), res, _, _ in results:
        if lv == level and stage in res:
            for k, d in res[stage].items():
                cols[k].append(d)
    return {k: np.concatenate(v) for k, v in cols.items()}


def _quad(a, b):
    return float(np.sqrt(max(a * a - b * b, 0.0)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", nargs="+", default=list(DEFAULT_SUBJECTS), metavar="SEED:HAND_MM")
    ap.add_argument("--levels", nargs="+", default=["nominal", "noisy"], choices=("nominal", "noisy"))
    ap.add_argument("--stages", nargs="+", default=list(DEFAULT_STAGES), choices=tuple(STAGES))
    ap.add_argument("--jobs", type=int, default=1)
    args = ap.parse_args()
    stages = ["shipped"] + [s for s in args.stages if s != "shipped"]
    subjects = [(int(s.split(":")[0]), float(s.split(":")[1])) for s in args.subjects]
    t0, load0 = time.time(), os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        jobs = [(s, h, lv, tmp, stages) for lv in args.levels for s, h in subjects]
        results = map_jobs(_one, jobs, args.jobs)
    print(f"subjects (seed:hand mm) {' '.join(args.subjects)}; {len(jobs)} subject-levels in {time.time() - t0:.0f} s, "
          f"load average {load0:.1f} -> {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    fingers_cols = lambda p: [k for k in p if k.split("_")[0] in FINGERS]
    for lv in args.levels:
        pools = {st: _pooled(results, lv, st) for st in stages}
        pools = {st: p for st, p in pools.items() if p}
        sts = list(pools)
        print(f"\n### {lv}: RMS (deg) of `best` per stage, pooled over the subjects\n")
        print("| column | " + " | ".join(sts) + " |")
        print("|" + "---|" * (1 + len(sts)))
        ref = pools["shipped"]
        for k in sorted(fingers_cols(ref)):
            if k.endswith("abad"):
                continue
            print(f"| {k} | " + " | ".join(f"{rms(pools[st][k]):.2f}" for st in sts) + " |")
        for name, suffix in (("PIP", "_pip_fe"), ("DIP", "_dip_fe")):
            print(f"| {name} pooled | " + " | ".join(
                f"{rms(np.concatenate([d for k, d in pools[st].items() if k.endswith(suffix) and k.split('_')[0] in FINGERS])):.2f}"
                for st in sts) + " |")
        fp = {st: group(pools[st], FINGERS) for st in sts}
        print("| **fingers pooled** | " + " | ".join(f"**{fp[st]:.2f}**" for st in sts) + " |")
        print("| cost in quadrature (fingers) | " + " | ".join(
            "-" if st == "shipped" else f"{_quad(fp['shipped'], fp[st]):.2f}" for st in sts) + " |")
        print(f"\nPer subject, fingers (RMS deg): {', '.join(sts)}; s per stage (the joint fit alone)\n")
        for (seed, hand, l2), res, secs, lengths in results:
            if l2 != lv:
                continue
            print(f"- seed {seed}, {hand:.0f} mm: " + ", ".join(f"{group(res[st], FINGERS):.2f}" for st in sts if st in res)
                  + f"; {np.mean(list(secs.values())):.1f} s")
            for which, ls in lengths.items():
                print(f"  - L1, L2 personalised on the {which} markers minus the true proximal, middle phalanx (mm): "
                      + ", ".join(f"{f} {a:+.1f} {b:+.1f}" for f, (a, b) in ls.items()))


if __name__ == "__main__":
    main()
