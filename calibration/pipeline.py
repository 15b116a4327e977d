"""The whole calibration pipeline of one session, headless (the CLI's `process` and the wizard's worker).

process_session(folder) -> ProcessResult: centres of rotation and the personalised model, reference and
IK angles of every trial, the glove-to-tracker lag, per-sensor glove fits against the chosen angles,
validation on the trials marked `validation` (against the reference angles, the calibration file's, and the best
angles, the verdict's: `ProcessOptions.validate_against`), the calibration dict and everything the report plots.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Callable, Mapping

import numpy as np

from handcal.calibration.angles.methods import (BEST, CALIBRATION_TARGETS, GLOVE_COUPLING_SOURCES, GLOVE_ZERO_SOURCES,
                                                GROUPS, REFERENCE, REFERENCE_BEST, STATIC, VALIDATION_METHODS,
                                                WEIGHTED)
from handcal.calibration.checks.validator import validated_line
from handcal.calibration.vocabulary import GLOVE_ZERO_LINE, glove_zero_words
from handcal.core.progress import Steps
from handcal.core.atomic import publish_files
from handcal.core.errors import InputError
from handcal.core.notices import Warnings

if TYPE_CHECKING:
    from handcal.calibration.angles.angle_table import AngleTable
    from handcal.calibration.personalised.personalised_model import PersonalisedModel



@dataclass(frozen=True)
class ProcessOptions:
    """calibrate_against: digit group ('fingers', 'thumb') -> 'reference' | 'ik' | 'best' | 'reference+best' (per
    sample the mean of the reference and the best angles);
    lag: 'auto' or seconds (glove time − lag = tracker time); compare_methods: also report the glove
    calibrated against the other finger angles (the paper's Table 4 compares both; costs one more fit);
    validate_against: the angles the verdict judges the glove by on the validation takes, 'best' (the best
    angles the session supports, `best_angles`, computed on the validation takes; the reference's figures
    beside them) or 'reference' (the paper's reference method only; no best angles computed);
    target_drift: every glove fit models its target's slow drift per take and drops it (`fit_glove(target_drift=)`,
    docs/glove-calibration.md);
    glove_coupling: the angles the glove's DIP-PIP coupling (`dip_coupling`, the glove's DIP from its PIP) is
    fitted on: 'reference+best' (per sample the mean of the reference and the best angles of the coupling's takes,
    `glove_coupling`) or 'reference' (the session's coupling, fitted by `personalise` on the reference angles);
    glove_zero: 'weighted' (each curve moved by a share of the pin's shift, weighed by the uncertainties of the static
    takes' reading and of the reference zero the session measures: `fit.pin_weight`), 'static' (every sensor's curve
    but the finger spread sensors' moved to read 0 at the glove's counts in the static takes, the static pose being
    every angle's zero: `fit.pinned_to_zero`, docs/glove-calibration.md, "The zero") or 'target' (the level the
    target angles give the curve, carrying their zero error)."""

    calibrate_against: Mapping[str, str] = field(
        default_factory=lambda: MappingProxyType({"fingers": BEST, "thumb": REFERENCE}))
    lag: str | float = "auto"
    compare_methods: bool = False       # also calibrate the fingers against the other method (Table 4)
    labels: object = None               # a label map, preset name or MAP.json path in place of session.json's
    windows: Mapping | None = None      # {trial: (start, end) s} in place of session.json's window_s
    model_drift: bool = True            # refer the counts to the settled glove when they drifted (False: only report)
    validate_against: str = BEST        # what the verdict's validation figures are against (VALIDATION_METHODS)
    target_drift: bool = False          # fit each sensor with its target's slow drift per take as a nuisance
    glove_coupling: str = REFERENCE_BEST   # the glove's DIP-PIP coupling fitted on (GLOVE_COUPLING_SOURCES)
    glove_zero: str = GLOVE_ZERO_SOURCES[0]   # where the sensors' curves take their zero from (GLOVE_ZERO_SOURCES)

    def __post_init__(self):
        for g, m in self.calibrate_against.items():
            if g not in GROUPS or m not in CALIBRATION_TARGETS:
                raise InputError("calibrate_against", f"{g}={m!r} (expected fingers/thumb = "
                                 f"{', '.join(CALIBRATION_TARGETS[:-1])} or {CALIBRATION_TARGETS[-1]})")
        if self.glove_coupling not in GLOVE_COUPLING_SOURCES:
            raise InputError("glove_coupling", f"{self.glove_coupling!r} (expected "
                             f"{' or '.join(GLOVE_COUPLING_SOURCES)})")
        if self.glove_zero not in GLOVE_ZERO_SOURCES:
            raise InputError("glove_zero", f"{self.glove_zero!r} (expected {' or '.join(GLOVE_ZERO_SOURCES)})")
        if self.validate_against not in VALIDATION_METHODS:
            raise InputError("validate_against", f"{self.validate_against!r} (expected "
                             f"{' or '.join(VALIDATION_METHODS)})")
        if self.lag != "auto" and not (isinstance(self.lag, (int, float)) and abs(self.lag) < 1.0):
            raise InputError("lag", f"{self.lag!r} (expected 'auto' or seconds below 1)")


SensorPlot = Mapping[str, object]
"""One sensor's review plot data (`_sensor_plots`): 'angle' (its angle name) and arrays 'calib_raw',
'calib_angle', 'curve_raw', 'curve_angle' (counts, degrees), 'valid_time', 'valid_raw', 'valid_ref',
'valid_error' (s, counts, degrees; the error is reference - glove, the sign of the paper's tables and of
`handcal.calibration.vocabulary.SIGN_CONVENTION`); the validation arrays only with validation trials, and
'valid_best_error' (best - glove, degrees, on 'valid_time') when the glove was validated against the best angles."""

Table = Mapping[str, object]
"""A summary table as `handcal.calibration.checks.validation` tables' `to_dict()`: 'columns' and 'rows' (and a title)."""


@dataclass(frozen=True)
class ProcessResult:
    """Everything `process` found; `calibration` is the (schema-valid) calibration-file dict.

    Every field has a default (an empty result reads as "nothing found"), so readers need no getattr."""

    session_path: Path | None = None
    calibration: Mapping[str, object] = field(default_factory=dict)
    summary_text: str = ""
    tables: Mapping[str, Table] = field(default_factory=dict)          # "gaps", "table2", "table3", "table4", ...
    lag_s: float = float("nan")                                        # glove time - lag = tracker time (s)
    skipped: tuple[str, ...] = ()                                      # what the run left out, one line each
    sensor_plots: Mapping[str, SensorPlot] = field(default_factory=dict)   # sensor code -> its plot data
    angles: Mapping[str, Mapping[str, AngleTable]] = field(default_factory=dict)
    # method -> trial -> AngleTable ("ik": only the trials the pipeline uses it for)
    personalised: PersonalisedModel | None = None
    warnings: Warnings = field(default_factory=Warnings)   # what the run found (printed by the CLI, in the report)
    validation: Mapping[str, Mapping[str, object]] = field(default_factory=dict)
    # validator ("reference", "best") -> {sensor or "<finger>_dip_fe": DiffStats} of validator - glove on the
    # validation takes; the calibration file carries the reference's (the contract's)
    validated_against: str = REFERENCE      # the validator the verdict judges by (a key of `validation`)

    @property
    def take_offsets_s(self) -> Mapping[str, float]:
        """{take: glove-to-tracker offset (s)} of imported marker files, {} when one lag holds for all."""
        return dict((self.calibration.get("lag") or {}).get("take_offsets_s") or {})


def _group_of(column: str) -> str:
    return "thumb" if column.startswith("thumb") else "fingers"


def _target_zero_se(pers, calibrate_against) -> dict:
    """{angle column: deg} the standard error of the reference zero (`reference.static_reference`'s '_zero_se')
    of the columns whose digit group is calibrated against the reference ({} without a reference zero: joint
    centres); the glove's zero weighs its target's level by it (`glove.fit.pinned_to_zero`)."""
    se = (pers.reference_zero or {}).get("_zero_se", {})
    return {c: float(np.rad2deg(v)) for c, v in se.items() if calibrate_against.get(_group_of(c), REFERENCE) == REFERENCE}


def _target_table(ref, ik, calibrate_against, left_out=None, best=None):
    """One AngleTable whose columns come from the method chosen for their digit group ('reference+best': the
    mean of the two, NaN where either is), the samples flagged implausible NaN (no fit uses them); left_out
    {column: count} gets how many finite samples of the column's source that were."""
    from handcal.calibration.angles.angle_table import AngleTable
    from handcal.calibration.checks.plausibility import without_flagged

    ref, n_ref = without_flagged(ref)
    ik, n_ik = without_flagged(ik) if ik is not None else (None, None)
    best, n_best = without_flagged(best) if best is not None else (None, None)
    cols = ref.columns
    vals = np.empty_like(ref.values)
    filled = np.empty(len(cols))
    for j, c in enumerate(cols):
        target = calibrate_against.get(_group_of(c), REFERENCE)
        use_ik = target == "ik" and ik is not None and c in ik.columns
        use_best = target in (BEST, REFERENCE_BEST) and best is not None and c in best.columns
        src, n = (ik, n_ik) if use_ik else (best, n_best) if use_best else (ref, n_ref)
        k = src.columns.index(c)
        vals[:, j] = src.values[:, k]
        filled[j] = src.filled_fraction[k]
        lost = int(n[k])
        if use_best and target == REFERENCE_BEST:
            vals[:, j] = 0.5 * (vals[:, j] + ref.values[:, j])
            filled[j] = max(filled[j], ref.filled_fraction[j])
            lost = int(np.sum(ref.flags[:, j] | best.flags[:, k]))     # flagged by either
        if left_out is not None:
            left_out[c] = left_out.get(c, 0) + lost
    return AngleTable(ref.time_s, cols, vals, filled)


def glove_coupling(session, personalised, reference: dict, best: dict, markers=None) -> dict:
    """{finger: CouplingFit} of the glove's DIP from its PIP: the session's coupling refitted
    (`personalise.coupling_on_tables`) on, per sample, the mean of the reference and the best angles of its
    takes (COUPLING_SOURCES; flagged by either: left out), the extended takes' reference angles its anchor.
    reference: {name: AngleTable} of every take (NaN contract applied); best: {name: AngleTable} already
    computed (the rest of the coupling's takes are computed here). Measured against the simulator's truth
    (`docs/benchmarks.md`, "The glove's DIP coupling on the mean of the reference and `best`"): the reference's
    DIP reads its changes short on short distal bones, and `best`'s its own way; their mean is nearer. The
    coupling's takes' `best` is read with the session's coupling prior, not refitted on itself
    (`coupling_refit=False`: refitted, the glove read 1.20 -> 1.21 / 1.71 -> 1.73 deg, its middle DIP noisy
    1.93 -> 2.11, docs/benchmarks.md, "`best`'s coupling prior refitted on `best`")."""
    from handcal.calibration.personalised.personalise import coupling_on_tables
    from handcal.core.trial_kinds import COUPLING_SOURCES

    trials = [(t.name, t.kind) for t in session.trials if not t.validation and t.name in reference]
    src = [n for n, kind in trials if kind in COUPLING_SOURCES]
    todo = [n for n in src if n not in best]
    if todo:
        from handcal.calibration.angles.best_angles import session_best_angles

        best = {**best, **session_best_angles(session, personalised, {n: reference[n] for n in todo},
                                              markers=markers, coupling_refit=False)}
    mean = {"fingers": REFERENCE_BEST, "thumb": REFERENCE}
    tables = {n: _target_table(reference[n], None, mean, best=best[n]) if n in src else reference[n]
              for n, _ in trials}
    return coupling_on_tables(trials, tables, personalised, "the mean of the reference and best angles")


def _left_out_line(left_out: dict, pairs) -> str | None:
    """'glove fit: N samples flagged implausible left out ...' or None when there were none."""
    total = sum(left_out.values())
    if not total:
        return None
    n = sum(int(np.isfinite(t.values).sum()) for _, _, t in pairs) + total
    worst = sorted(((k, c) for c, k in left_out.items() if k), reverse=True)[:4]
    return (f"glove fit: {total} samples flagged implausible left out ({100 * total / max(n, 1):.2f} % of the "
            "calibration angles; " + ", ".join(f"{c} {k}" for k, c in worst) + ")")


def compute_angles(session, method: str, personalised, trials=None, progress=None, cancel=None, warnings=None,
                   markers_are=None, *, markers=None) -> dict:
    """trial name -> AngleTable for one method (see handcal.calibration.angles.session_angles.trial_angles)."""
    from handcal.calibration.angles.session_angles import trial_angles

    return trial_angles(session, method, trials=trials, personalised=personalised, progress=progress, cancel=cancel,
                        warnings=warnings, markers_are=markers_are, markers=markers)


def load_checked_session(session_folder, labels=None, windows=None, warnings=None):
    """(session, markers_are, markers): session.json with the CLI's overrides, every trial's markers read
    once ({trial name: MarkerData}, shared by every later step; labels swapped by the tracker undone,
    `handcal.devices.label_swaps`, each take's findings a warning), after every marker check
    (`handcal.calibration.checks.plausibility.preflight`: InputError where nothing sensible can follow)."""
    from handcal.calibration.checks.plausibility import preflight
    from handcal.devices.files.session_io import load_session, load_trial_markers, override_session

    from handcal.devices.label_swaps import unswap_session

    session = override_session(load_session(session_folder), labels, windows)
    markers = {t.name: load_trial_markers(session, t, warnings) for t in session.trials if t.markers}
    markers = unswap_session(markers, warnings)        # labelling errors undone before anything uses them
    return session, preflight(session, warnings, markers), markers


def write_angle_tables(session_folder, method: str, out_dir, trials=None, progress=None, warnings=None,
                       labels=None, windows=None) -> list[Path]:
    """`handcal angles`: DIR/<trial>.csv for every trial with markers (or the named ones), atomically.
    warnings (handcal.core.notices.Warnings) gets what the run found; labels, windows: the CLI's overrides."""
    from handcal.calibration.personalised.personalise import personalise

    session, kind, markers = load_checked_session(session_folder, labels, windows, warnings)
    names = [t.name for t in session.trials if t.markers]
    if trials:
        for name in trials:
            session.trial(name)  # InputError for an unknown name
        names = [n for n in names if n in set(trials)]
    steps = Steps(progress, None)
    pers = personalise(session, progress=steps.stage(0.5, "centres of rotation"), markers_are=kind, markers=markers)
    tables = compute_angles(session, method, pers, trials=names, progress=steps.stage(0.95, f"{method} angles"),
                            warnings=warnings, markers_are=kind, markers=markers)
    return publish_files(out_dir, {f"{n}.csv": tables[n].to_csv for n in names})


def _gap_table(session, angles_ref, markers=None) -> dict:
    rows = []
    swaps = {n: m.extra.get("label_swaps") for n, m in (markers or {}).items()}
    for t in session.trials:
        tab = angles_ref.get(t.name)
        if tab is None:
            continue
        finite = np.isfinite(tab.values)
        flagged = float(tab.flags.mean()) if tab.flags is not None else 0.0
        rows.append([t.name, t.kind, "yes" if t.validation else "", tab.n_frames,
                     f"{100 * (1 - finite.mean()):.1f}", f"{100 * float(np.mean(tab.filled_fraction)):.1f}",
                     f"{100 * flagged:.2f}", _swaps_cell(swaps.get(t.name))])
    return {"title": "Frames per trial, angles not measurable, resting on gap-filled samples, flagged implausible "
                     "(left out of every fit), labels swapped by the tracker",
            "columns": ["trial", "kind", "validation", "frames", "angles NaN (%)", "gap-filled (%)",
                        "flagged (%)", "swaps"], "rows": rows}


def _swaps_cell(found) -> str:
    """'' for a clean take, else '2 undone' or '2 undone, 1 NaN' (stretches; the warning has the times)."""
    if found is None or not found.runs:
        return ""
    return ", ".join(f"{len(runs)} {what}" for runs, what in ((found.undone, "undone"), (found.missing, "NaN"))
                     if runs)


def _sensor_plots(cal_dict, gcal, pairs, val_pairs, lag_s, best_pairs=()) -> dict:
    from handcal.calibration.glove.apply import glove_angles
    from handcal.calibration.glove.fit import sample_at

    plots = {}
    val_angles = {name: glove_angles(cal_dict, glove, source=name) for name, glove, _ in val_pairs}
    best = {name: table for name, _, table in best_pairs}
    for sensor, sc in gcal.sensors.items():
        angle = sc.angle
        craw, cang = [], []
        for _, glove, table in pairs:
            if angle in table.columns and sensor in glove.sensors:
                a = sample_at(table.time_s, table.column(angle), glove.time_s - lag_s)
                craw.append(glove.column(sensor))
                cang.append(a)
        lo, hi = sc.raw_range
        curve_raw = np.linspace(lo, hi, 200)
        if len(sc.inputs) == 1:
            curve_angle = sc.model.predict(curve_raw)[0]
        else:  # cross-talk: neighbours at their median over the calibration data
            med = [np.nanmedian(np.concatenate([g.column(s) for _, g, _ in pairs if s in g.sensors])) for s in sc.inputs[1:]]
            X = np.column_stack([curve_raw] + [np.full_like(curve_raw, m) for m in med])
            curve_angle = sc.model.predict(X)[0]
        vt, vraw, vref, verr, berr, t0 = [], [], [], [], [], 0.0
        for name, glove, ref in val_pairs:
            if angle not in ref.columns or sensor not in glove.sensors:
                continue
            t, ang, _ = val_angles[name]
            r = sample_at(ref.time_s, ref.column(angle), t)
            # trials one after another on the time axis, 1 s apart, a NaN between them breaks the line
            vt.append(np.append(t + t0, np.nan))
            t0 += float(t[-1]) + 1.0 if t.size else 0.0
            vraw.append(np.append(glove.column(sensor), np.nan))
            vref.append(np.append(r, np.nan))
            verr.append(np.append(r - ang[sensor], np.nan))      # reference - glove, as the tables
            b = best.get(name)
            if b is not None:
                berr.append(np.append(sample_at(b.time_s, b.column(angle), t) - ang[sensor], np.nan))
        cat = lambda xs: np.concatenate(xs) if xs else np.zeros(0)
        plots[sensor] = {"angle": angle, "model": sc.model_type, "calib_raw": cat(craw), "calib_angle": cat(cang),
                         "curve_raw": curve_raw, "curve_angle": curve_angle, "valid_time": cat(vt),
                         "valid_raw": cat(vraw), "valid_ref": cat(vref), "valid_error": cat(verr)}
        if berr and len(berr) == len(verr):
            plots[sensor]["valid_best_error"] = cat(berr)        # best - glove, on the same time axis
    return plots


IMPORTED_METHOD = "per take: marker files imported from the lab's tracker, not synchronised with the glove"


def _align_imported(pairs, val_pairs, imported, lag_s, lag_info, skipped):
    """Each imported take's own offset (the lag estimator on that take alone, `take_alignment`) taken
    out of its glove clock, so the session's lag_s then holds for it too. Takes where nothing moved
    enough get the median offset; takes whose glove and marker file do not agree are left out.
    -> (pairs, val_pairs, lag_info, names left out)."""
    from handcal.calibration.glove.lag import LagEstimate
    from handcal.calibration.glove.take_alignment import shift_glove, take_offsets

    found = take_offsets([p for p in [*pairs, *val_pairs] if p[0] in imported])
    mismatched = {n for n, f in found.items() if f.mismatched}
    for n in sorted(mismatched):
        corr = found[n].peak_correlation
        how = (f"correlation {corr:.2f}" if corr is not None else
               "the angles moved, the glove did not" if found[n].moved else "the glove moved, the angles did not")
        skipped.append(f"take {n}: its glove data do not follow its imported markers ({how}): left out; "
                       "is the marker file this take's?")
    for n in sorted(n for n, f in found.items() if f.doubtful):
        skipped.append(f"take {n}: glove and imported marker file agree less well than usual (correlation "
                       f"{found[n].peak_correlation:.2f}): check that the file is this take's")
    known = [f.offset_s for n, f in found.items() if f.offset_s is not None and n not in mismatched]
    fallback = float(np.median(known)) if known else lag_s
    offsets = {n: (f.offset_s if f.offset_s is not None else fallback) for n, f in found.items()
               if n not in mismatched}
    guessed = sorted(n for n, f in found.items() if f.offset_s is None and n not in mismatched)
    if guessed:
        skipped.append(f"take offset: nothing moved enough in {', '.join(guessed)}; the median offset "
                       f"{1000 * fallback:.0f} ms used")

    def align(group):
        return [(n, shift_glove(g, offsets[n] - lag_s) if n in offsets else g, t) for n, g, t in group
                if n not in mismatched]

    info = dict(lag_info.to_dict() if isinstance(lag_info, LagEstimate) else lag_info)
    info["take_offsets_s"] = {n: float(o) for n, o in offsets.items()}
    if info.get("method") != IMPORTED_METHOD:
        info["note"] = (f"{len(offsets)} takes with imported marker files aligned each by its own offset; "
                        "the lag above is from the synchronised takes")
    return align(pairs), align(val_pairs), info, mismatched


def process_session(session_folder, options: ProcessOptions | None = None,
                    progress: Callable[[float, str], None] | None = None,
                    cancel: Callable[[], bool] | None = None) -> ProcessResult:
    """Run the whole pipeline on a session folder (see module docstring). InputError for bad input."""
    from handcal.calibration.output.calibration_file import build_calibration, validate_calibration
    from handcal.calibration.glove.drift import follow_drift
    from handcal.calibration.glove.fit import fit_glove, pinned_to_zero
    from handcal.calibration.glove.lag import estimate_lag
    from handcal.calibration.personalised.personalise import personalise
    from handcal.calibration.personalised.static_markers import static_markers
    from handcal.calibration.glove.take_alignment import imported_takes
    from handcal.calibration.checks.validation import (compare, coupling_table, glove_dip_validation, glove_validation,
                                        render_text, table2, table3, table4, validators_table)
    from handcal.devices.files.session_io import load_trial_glove

    from handcal.calibration.checks.plausibility import glove_checks
    from handcal.core.notices import Warnings

    options = options or ProcessOptions()
    steps = Steps(progress, cancel)
    warnings = Warnings()
    session, kind, markers = load_checked_session(session_folder, options.labels, options.windows, warnings)
    skipped: list[str] = []

    pers = personalise(session, progress=steps.stage(0.25, "centres of rotation"), cancel=cancel,
                       markers_are=kind, markers=markers)
    skipped += list(pers.notes)
    angles = {}
    angles["reference"] = compute_angles(session, "reference", pers, progress=steps.stage(0.40, "reference angles"),
                                         cancel=cancel, warnings=warnings, markers_are=kind, markers=markers)
    # IK only where it is used: the validation trials (Table 3) and, for a digit group calibrated against
    # IK (or --compare), the calibration trials too (`handcal angles --method ik` gives it for every trial)
    ik_everywhere = options.compare_methods or "ik" in dict(options.calibrate_against).values()
    ik_trials = [t.name for t in session.trials if t.markers and (t.validation or ik_everywhere)]
    angles["ik"] = compute_angles(session, "ik", pers, trials=ik_trials, cancel=cancel, warnings=warnings,
                                  markers_are=kind, markers=markers,
                                  progress=steps.stage(0.50, "inverse kinematics")) if ik_trials else {}

    steps.stage(0.55, "reading glove files")
    gloves = {t.name: load_trial_glove(session, t) for t in session.trials if t.glove}
    broken = dict(session.glove.broken_sensors)      # accepted as broken: nothing fitted, judged or checked
    glove_checks({n: g for n, g in gloves.items() if not session.trial(n).validation}, warnings,
                 skip=tuple(broken))
    # from here on no step sees a broken sensor's counts: the lag, the take offsets, the fits, the validation
    gloves = {n: g.without(broken) for n, g in gloves.items()}
    if not gloves:
        raise InputError(Path(session_folder) / "session.json", "no trial has a glove file: process calibrates a "
                         "glove (handcal angles gives the joint angles of a session without one)")
    calib_trials = [t.name for t in session.trials if t.name in gloves and not t.validation and t.name in angles["reference"]]
    valid_trials = [t.name for t in session.trials if t.name in gloves and t.validation and t.name in angles["reference"]]
    if gloves and not calib_trials:
        raise InputError(Path(session_folder) / "session.json",
                         "no trial with both markers and glove data outside the validation trials (nothing to calibrate)")
    if gloves and not valid_trials:
        skipped.append("validation: no trial is marked validation; the glove's accuracy is not reported")
    against = dict(options.calibrate_against)
    # the reference angles refitted over each take (best_angles), only where used: the calibration takes of a
    # digit group calibrated against them, the validation takes when the glove is validated against them
    best_trials = [n for n in calib_trials if {BEST, REFERENCE_BEST} & set(against.values())] + \
        [n for n in valid_trials if options.validate_against == BEST]
    coupling_best: dict = {}   # best's first pass on the coupling's takes (coupling_refit=False): glove_coupling's
    if best_trials:
        from handcal.calibration.angles.best_angles import session_best_angles

        steps.stage(0.58, "best angles")
        # the calibration takes and the validation takes apart: the session's coupling gains come from the takes
        # of one call, and no validation take may move a calibration target
        angles[BEST] = {}
        for names in ([n for n in best_trials if n in calib_trials], [n for n in best_trials if n in valid_trials]):
            if names:
                angles[BEST].update(session_best_angles(session, pers, {n: angles["reference"][n] for n in names},
                                                        markers=markers, warnings=warnings, first_pass=coupling_best))
    left_out: dict = {}
    pairs = [(n, gloves[n], _target_table(angles["reference"][n], angles["ik"].get(n), against, left_out,
                                          angles.get("best", {}).get(n)))
             for n in calib_trials]
    if _left_out_line(left_out, pairs):
        skipped.append(_left_out_line(left_out, pairs))
    val_pairs = [(n, gloves[n], angles["reference"][n]) for n in valid_trials]

    # the lag and the glove's drift are read on the reference angles when a digit group is calibrated against
    # best (or reference+best): the drift's same-pose moments come from the targets, and a new PIP target would
    # otherwise move every sensor's referred counts (docs/benchmarks.md, "The glove fingers' calibration target")
    geo_against = {g: REFERENCE if m in (BEST, REFERENCE_BEST) else m for g, m in against.items()}
    geo_tables: dict = {}           # {take: its table on geo_against}: built once, read by the lag and the drift

    def geometry(ps):
        """The pairs on the targets the lag and the drift are read from."""
        if geo_against == against:
            return ps
        for n, _, _ in ps:
            if n not in geo_tables:
                geo_tables[n] = _target_table(angles["reference"][n], angles["ik"].get(n), geo_against)
        return [(n, g, geo_tables[n]) for n, g, _ in ps]

    steps.stage(0.62, "glove-to-tracker lag")
    imported = imported_takes(session) & set(gloves) if options.lag == "auto" else set()
    live = [p for p in pairs if p[0] not in imported]
    if options.lag == "auto" and (live or not imported):
        try:
            lag_s, lag_est = estimate_lag(geometry(live))
            lag_info = lag_est
        except ValueError as exc:
            lag_s, lag_info = 0.0, {"method": "none", "note": f"not estimated: {exc}; 0 ms assumed"}
            skipped.append(f"lag: {exc}; 0 ms assumed")
    elif options.lag == "auto":
        lag_s, lag_info = 0.0, {"method": IMPORTED_METHOD}
    else:
        lag_s, lag_info = float(options.lag), {"method": "given"}
    if imported:
        pairs, val_pairs, lag_info, left_out = _align_imported(pairs, val_pairs, imported, lag_s, lag_info, skipped)
        calib_trials = [n for n in calib_trials if n not in left_out]
        valid_trials = [n for n in valid_trials if n not in left_out]
        if not pairs:
            raise InputError(Path(session_folder) / "session.json", "no take's glove data agrees with its "
                             "imported marker file (nothing to calibrate)")

    td = options.target_drift
    gcal = fit_glove(pairs, lag_s, progress=steps.stage(0.80, "fitting glove sensors"), cancel=cancel,
                     broken=broken, target_drift=td)
    geo = geometry(pairs)
    gcal_geo = gcal if geo is pairs else fit_glove(geo, lag_s, cancel=cancel, broken=broken, target_drift=td)
    drift = follow_drift(session, geo, gcal_geo, lag_s, all_takes=valid_trials)
    if not options.model_drift:
        drift = drift.reported_only()
    recorded = None
    if drift.modelled:      # the counts referred to the settled glove (or the session's end), then fitted again
        recorded = pairs
        pairs, val_pairs = drift.refer(pairs), drift.refer(val_pairs)
        gcal = fit_glove(pairs, lag_s, progress=steps.stage(0.88, "fitting glove sensors (drift modelled)"),
                         cancel=cancel, broken=broken, target_drift=td)
    static_takes = [n for n in calib_trials if session.trial(n).kind == "static"]
    # the zero from the glove's static counts, not the target's (`pinned_to_zero`); 'weighted': between the two
    target_se = _target_zero_se(pers, against) if options.glove_zero == WEIGHTED else None
    if options.glove_zero in (STATIC, WEIGHTED):
        gcal = pinned_to_zero(gcal, pairs, static_takes, recorded=recorded, target_se=target_se)
    if drift.lines():
        warnings.warn("glove: " + " ".join(drift.lines()), topic="glove drift")
    skipped += [f"glove {s}: {why}" for s, why in gcal.skipped.items()]
    if not gcal.sensors:
        raise InputError(Path(session_folder) / "session.json", "no glove sensor could be calibrated ("
                         + "; ".join(f"{s}: {why}" for s, why in gcal.skipped.items()) + ")")

    steps.stage(0.95, "validation")
    # share of each calibration target resting on gap-filled marker samples (what the file reports)
    filled = {c: float(np.mean([t.filled_fraction[j] for _, _, t in pairs])) for j, c in
              enumerate(pairs[0][2].columns)} if pairs else {}
    coupling = pers.coupling
    if options.glove_coupling == REFERENCE_BEST and kind != "joint_centres":
        steps.stage(0.96, "the glove's DIP coupling")
        # the coupling's takes as the refit's first pass read them (the session's coupling), also when the fingers'
        # targets are their refitted reading
        coupling = glove_coupling(session, pers, angles["reference"], {**angles.get(BEST, {}), **coupling_best},
                                  markers)
    common = dict(subject=session.subject, glove=session.glove, glove_calibration=gcal,
                  hand_model=pers.model.to_dict(), hand_model_provenance=dict(pers.provenance),
                  calibrated_against=against, calibration_trials=calib_trials, validation_trials=valid_trials,
                  lag=lag_info, gap_filled_fraction=filled, dip_coupling=coupling,
                  static_markers=static_markers(session, pers, markers), glove_drift=drift.to_dict(),
                  glove_zero=options.glove_zero)
    draft = build_calibration(**common)
    gval = glove_validation(draft, val_pairs) if val_pairs else {}
    dval = glove_dip_validation(draft, val_pairs) if val_pairs else {}
    validation = {REFERENCE: {**gval, **dval}}
    # the same glove on the same (aligned, drift-referred) validation takes, against the best angles
    best_pairs = [(n, g, angles[BEST][n]) for n, g, _ in val_pairs if n in angles.get(BEST, {})]
    if options.validate_against == BEST and best_pairs:
        validation[BEST] = {**glove_validation(draft, best_pairs), **glove_dip_validation(draft, best_pairs)}
    validated_against = BEST if BEST in validation else REFERENCE
    full = build_calibration(**common, validation=validation[REFERENCE])     # the file: against the reference
    from handcal.calibration.redon.anchors import redon_anchors     # what a later re-donning needs (`docs/redon.md`)
    anchors = redon_anchors(session, gloves, angles["reference"], {s: c.angle for s, c in gcal.sensors.items()})
    if anchors:
        full["redon_anchors"] = anchors
    cal_dict = validate_calibration(full, "calibration")

    tables = {"gaps": _gap_table(session, angles["reference"], markers)}
    t2 = table2({(d, s): {"cor": v.get("cor"), "markers": v.get("markers"),
                          "anthropometry": v.get("anthropometry", v.get("anthropometric"))}
                 for d, segs in pers.lengths_table.items() for s, v in segs.items()})
    ik_vs_ref = compare([(angles["ik"][n], angles["reference"][n]) for n in valid_trials
                         if n in angles["ik"]]) if valid_trials else {}
    t3 = table3(ik_vs_ref)
    def by_angle(v):
        """{angle column: DiffStats} of a validator's {sensor or inferred DIP column: DiffStats}."""
        return {(gcal.sensors[k].angle if k in gcal.sensors else k): st for k, st in v.items()}

    t4 = table4(by_angle(validation[REFERENCE]), against.get("fingers", "reference"))
    shown = [("table2", t2), ("table3", t3), ("table4", t4), ("coupling", coupling_table(coupling, dval))]
    if validated_against != REFERENCE:
        shown.append(("validators", validators_table({m: by_angle(v) for m, v in validation.items()},
                                                     validated_against)))
    if options.compare_methods and val_pairs:
        # the paper's Table 4 side: the same glove calibrated against the other finger angles
        other = {**against, "fingers": "ik" if against.get("fingers") == "reference" else "reference"}
        alt_pairs = [(n, g, _target_table(angles["reference"][n], angles["ik"].get(n), other)) for n, g, _ in pairs]
        alt = fit_glove(alt_pairs, lag_s, cancel=cancel, broken=broken, target_drift=td)
        alt = pinned_to_zero(alt, alt_pairs, static_takes, recorded=recorded,
                             target_se=_target_zero_se(pers, other) if options.glove_zero == WEIGHTED else None) \
            if options.glove_zero in (STATIC, WEIGHTED) else alt
        alt_draft = build_calibration(**{**common, "glove_calibration": alt, "calibrated_against": other})
        alt_val = glove_validation(alt_draft, val_pairs)
        alt_dip = glove_dip_validation(alt_draft, val_pairs)
        shown.append(("table4_other", table4({**{alt.sensors[s].angle: st for s, st in alt_val.items()}, **alt_dip},
                                             other["fingers"])))
    for key, t in shown:
        tables[key] = t.to_dict()
    lines = [x for _, t in shown for x in (render_text(t), "")] + [
        f"{GLOVE_ZERO_LINE}{glove_zero_words(options.glove_zero, calibrated_against=against)}",
        validated_line(validated_against),
        f"glove-to-tracker lag: {1000 * lag_s:.1f} ms"]
    if imported:
        lines.append("per-take offsets (imported marker files): " + ", ".join(
            f"{n} {1000 * o:.0f} ms" for n, o in cal_dict["lag"]["take_offsets_s"].items()))
    if skipped:
        lines += ["", "skipped:"] + [f"  - {s}" for s in skipped]
    plots = _sensor_plots(cal_dict, gcal, pairs, val_pairs, lag_s, best_pairs if BEST in validation else ())
    steps.stage(1.0, "done")
    steps(1.0, "done")
    return ProcessResult(session_path=Path(session_folder), calibration=cal_dict, summary_text="\n".join(lines),
                         tables=tables, lag_s=lag_s, skipped=tuple(skipped), sensor_plots=plots, angles=angles,
                         personalised=pers, warnings=warnings, validation=validation,
                         validated_against=validated_against)


def write_outputs(result: ProcessResult, out_dir) -> tuple[Path, Path]:
    """calibration.json and report.html into out_dir, each atomically; returns their paths."""
    from handcal.calibration.output.report import render_report

    return write_calibration_and_report(out_dir, result.calibration, render_report(result))


def write_calibration_and_report(out_dir, calibration: dict, report_html: str) -> tuple[Path, Path]:
    """`calibration` as out_dir/calibration.json (validated) and `report_html` as out_dir/report.html, each
    atomically (the report rendered before anything is written); returns their paths."""
    from handcal.calibration.output.calibration_file import save_calibration
    from handcal.core.atomic import atomic_write_text

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cal_path = save_calibration(out_dir / "calibration.json", calibration)
    report_path = out_dir / "report.html"
    atomic_write_text(report_path, report_html)
    return Path(cal_path), report_path
