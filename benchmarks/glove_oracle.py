"""What the glove alone costs: the glove calibrated against the *true* angles (an oracle), per column.

For simulated subjects the session is processed as usual except that every angle table the pipeline would
compute from the markers is replaced by the simulator's truth (`handcal.calibration.pipeline.compute_angles`
patched), so the glove's fits and lag see perfect angles, and the DIP coupling is refitted on them (`truth_coupling`). The calibrated glove is then applied
to the validation takes and compared with the truth. What is left is the glove's own error (its sensors'
noise, non-linearity, cross-talk, drift, the lag, and the DIP the coupling infers): the floor of any glove
calibrated on this session, however good its marker angles. `accuracy_levels.py` gives the real glove.

    .venv/bin/python benchmarks/glove_oracle.py [--subjects 0:140 2:190 4:230]
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import errors, read_angle_csv, run  # noqa: E402
from handcal.hand_model.digits import FINGERS  # noqa: E402


def truth_tables(session: Path) -> dict:
    from handcal.calibration.angles.angle_table import AngleTable

    out = {}
    meta = json.loads((session / "session.json").read_text())
    for t in meta["trials"]:
        tt, truth = read_angle_csv(Path(str(session) + ".truth") / f"{t['name']}.angles.csv")
        cols = tuple(truth)
        out[t["name"]] = AngleTable(tt, cols, np.column_stack([truth[c] for c in cols]))
    return out


def truth_coupling(session: Path, truth: dict, personalised) -> dict:
    """{finger: CouplingFit} refitted on the PIP and DIP of `truth` ({trial name: AngleTable}: the true angles,
    or any tables standing for them) as `personalise.session_coupling` fits it on its reference angles
    (`personalise.coupling_on_tables`: the non-validation takes of COUPLING_SOURCES, their flagged samples left
    out, fitted on the changes at the takes' frame rate, the extended takes as its anchor); a finger whose session
    coupling is the paper's (nothing measured) is left as it is. Until 2026-12-24 (`glove_inherit.py`) it read
    only the takes of `personalised.coupling`, kept the flagged samples and fitted the levels (no rate): on the
    reference angles themselves it then gave another DIP than the session's (ring 3.13 against 3.06°, little 1.21
    against 2.27°, seed 0, 140 mm, nominal)."""
    from handcal.calibration.personalised.personalise import coupling_on_tables

    meta = json.loads((Path(session) / "session.json").read_text())
    trials = [(t["name"], t["kind"]) for t in meta["trials"] if not t.get("validation") and t["name"] in truth]
    return coupling_on_tables(trials, truth, personalised)


def oracle_glove(session: Path, out_dir: Path) -> dict:
    """{column: errors (N,) deg} of the glove calibrated on the true angles, on the validation takes. The DIP
    coupling is refitted on the true angles too (`truth_coupling`): `personalise` fits it on its own reference
    angles, which the patched `compute_angles` does not reach (until 2026-12-24 the oracle's DIP went through
    that coupling)."""
    truth = truth_tables(session)
    return glove_calibrated_on(session, truth, truth)


def glove_calibrated_on(session: Path, tables: dict, truth: dict, options=None, best: dict | None = None,
                        refit_coupling: bool = True, coupling_on: dict | None = None) -> dict:
    """{column: errors (N,) deg against `truth`} on the validation takes of the glove calibrated with every angle
    table the pipeline computes from the markers replaced by `tables` ({trial name: AngleTable}; patched
    `compute_angles`), the best angles by `best` when given (patched `session_best_angles`), `options` the
    ProcessOptions (default ProcessOptions()); the DIP coupling refitted on `coupling_on` (default `tables`;
    `truth_coupling`) unless refit_coupling is False (then the session's, fitted by `personalise` on its own
    reference angles)."""
    import handcal.calibration.angles.best_angles as best_angles
    import handcal.calibration.pipeline as pipeline

    real, real_best = pipeline.compute_angles, best_angles.session_best_angles
    pipeline.compute_angles = lambda s, method, *a, trials=None, **k: {
        n: tab for n, tab in tables.items() if trials is None or n in set(trials)}
    if best is not None:
        best_angles.session_best_angles = lambda s, p, reference, *a, **k: {n: best[n] for n in reference}
    try:
        res = pipeline.process_session(session, options)
    finally:
        pipeline.compute_angles, best_angles.session_best_angles = real, real_best
    cal = json.loads(json.dumps(res.calibration))
    if refit_coupling:
        for f, fit in truth_coupling(session, tables if coupling_on is None else coupling_on,
                                     res.personalised).items():
            cal["dip_coupling"][f] = fit.to_dict()
    return glove_errors(session, cal, truth)


def glove_errors(session: Path, calibration: dict, truth: dict) -> dict:
    """{column: errors (N,) deg} of `calibration` applied to the validation takes' glove files (as `handcal
    apply` does), against `truth` ({trial name: AngleTable})."""
    from handcal.calibration.glove.apply import apply_calibration
    from handcal.devices.files.session_io import load_session, load_trial_glove

    s = load_session(session)
    out = defaultdict(list)
    for t in s.trials:
        if not t.validation or not t.glove:
            continue
        tab, _ = apply_calibration(calibration, load_trial_glove(s, t))
        est = {c: tab.values[:, j] for j, c in enumerate(tab.columns)}
        for k, d in errors(tab.time_s, est, truth[t.name].time_s,
                           {c: truth[t.name].column(c) for c in truth[t.name].columns}).items():
            out[k].append(d)
    return {k: np.concatenate(v) for k, v in out.items()}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", nargs="+", default=["0:140", "2:190", "4:230"], metavar="SEED:HAND_MM")
    args = ap.parse_args()
    pooled = defaultdict(list)
    with tempfile.TemporaryDirectory() as tmp:
        for spec in args.subjects:
            seed, hand = int(spec.split(":")[0]), float(spec.split(":")[1])
            session = Path(tmp) / f"s{seed}_{int(hand)}"
            run("simulate", session, "--seed", seed, "--nominal", "--hand-length", hand)
            for k, d in oracle_glove(session, Path(tmp)).items():
                pooled[k].append(d)
    E = {k: np.concatenate(v) for k, v in pooled.items()}
    rms = lambda d: float(np.sqrt(np.mean(d ** 2)))
    print(f"Glove calibrated on the true angles (oracle), subjects {args.subjects}; RMS vs truth (deg), "
          "validation takes")
    print("| column | oracle glove RMS | mean |")
    print("|---|---|---|")
    for k in sorted(E):
        print(f"| {k} | {rms(E[k]):.2f} | {np.mean(E[k]):+.2f} |")
    fing = np.concatenate([d for k, d in E.items() if k.split("_")[0] in FINGERS])
    th = np.concatenate([d for k, d in E.items() if k.startswith("thumb")])
    print(f"| fingers pooled | {rms(fing):.2f} | |")
    print(f"| thumb pooled | {rms(th):.2f} | |")


if __name__ == "__main__":
    main()
