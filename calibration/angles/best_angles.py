"""The best angles the session supports: the reference method's chains, with each marker's slow skin drift
estimated over the take (issue 24, point 2).

    session_best_angles(session, personalised, reference {trial: AngleTable}, markers=None, ...) -> {trial: AngleTable}
    best_trial(markers, personalised, static, modes=None, digits=DIGITS, fit=None, refit=(0, 1, 2), kind=None,
               use_coupling=False) -> AngleTable (degrees)
    best_tracks(markers, personalised, digits=DIGITS, fit=None, ...) -> ({digit: DigitTrack}, {digit: DriftChainFit}, pts)
    unrefitted(personalised, zero, kinds, digits=DEFAULT_DIGITS) -> {finger: why} the fingers without a prior
    thumb_level(phi_fit, phi_frame, used, refit) -> (N,3) the thumb's refitted angles at the per-frame level

Every frame is read as `handcal.calibration.angles.reference` reads it (markers in the hand frame, each digit's
flexion plane from its markers, the personalised planar chain of `handcal.calibration.personalised.joint_centres`:
centres, segment lengths, each marker's depth, along-offset, roll and slide), and then each digit's chain is
refitted over the whole take by `handcal.calibration.angles.drift_fit.DriftChainFit`: the angles of every
frame free, each of the PIP, DIP and nail markers (thumb: MCP1, IP1, TIP1) allowed a slow in-plane drift
over its segment (a cubic B-spline, a knot every 4 s, prior 0.5 mm), the take's chain constants refitted, and
for the fingers the subject's DIP-PIP coupling as a prior weighted by its cross-validated RMS
(`coupling_prior`), its curve's gain refitted from the markers once for the session (`session_gains`: a first
pass, then every take again with it; then the prior refitted once on the coupling's takes' `best` angles and every
take read again, `refitted_coupling`); a finger without a measured coupling is not refitted (`unrefitted`: it keeps the
reference method's MCP f-e, PIP and DIP, with a warning). The ab-ad (the flexion plane's azimuth), the static zero and
the thumb's CMC angles follow as in the reference method, from the refitted chain. The method `best` (`session_best_angles`)
refits the fingers' MCP f-e, PIP and DIP (`DEFAULT_REFIT`) and the thumb's IP (`THUMB_REFIT`: a tighter drift
prior, and each take's level of the IP the per-frame reading's, `thumb_level`; docs/benchmarks.md).
The NaN contract is the reference method's (`handcal.calibration.angles.determinacy`, applied by the caller):
the refit never gives an angle to a frame the reference method had none for.
"""
from __future__ import annotations

import numpy as np

from handcal.calibration.angles.angle_table import AngleTable
from handcal.calibration.angles.drift_fit import DriftChainFit
from handcal.calibration.angles.reference import (angles_of_tracks, hand_points, max_gap_frames_of)
from handcal.hand_model.digits import FINGERS
from handcal.hand_model.marker_labels import (DIGIT_LABELS, FINGER_CHAIN, FINGER_LABELS, THUMB_CHAIN,
                                             THUMB_LABELS)

DIGITS = tuple(FINGERS) + ("thumb",)
# what the method refits of the fingers by default: their MCP f-e, PIP and DIP (docs/benchmarks.md, "best with the
# fingers' MCP f-e refitted", 2026-12-24: MCP f-e 0.94-1.09 -> 0.91-1.04 deg nominal, 1.47-1.86 -> 1.35-1.56
# noisy, PIP and DIP the same; before the coupling gain, the damped solver and the MCP zero, refitting it read
# 0.2-0.4 deg worse at the noisy level)
DEFAULT_DIGITS = DIGITS
DEFAULT_REFIT = (0, 1, 2)
# the thumb (docs/benchmarks.md, "The thumb in best"): its IP alone, the drift's prior THUMB_DRIFT_SD_MM, and each
# take's level of the IP the per-frame reading's (`thumb_level`); its CMC and MCP stay the reference method's.
# Refitted freely the take's level trades with the drift spline and the take's constants (no coupling fixes the
# thumb's gauge): the IP read 4.4 -> 22.5 deg
THUMB_REFIT = (2,)
THUMB_DRIFT_SD_MM = 0.1


COUPLING_SD_FLOOR_DEG = 1.0     # the coupling prior's SD is the coupling's cross-validated RMS, at least this
# the coupling curve's gain, refitted per take (prior SD): the curve is fitted to the reference DIP, whose changes
# read 0.76-1.05 of the true DIP's (docs/error-budget.md), and the markers see the DIP's fast changes, which
# the slow drift cannot take (docs/benchmarks.md, "best's error budget")
COUPLING_GAIN_SD = 0.2
# the coupling prior refitted once on `best`'s own PIP and DIP of the coupling's takes, then every take read again
# (docs/benchmarks.md, "`best`'s coupling prior refitted on `best`", 2026-12-24: held-out subjects fingers 1.08 ->
# 1.05 deg nominal, 1.85 -> 1.74 noisy; the gain is the refit's tighter SD, its curve alone brings nothing)
COUPLING_REFIT = True


def coupling_prior(personalised, finger: str, zero: dict | None, kind: str | None = None):
    """(curve, pip zero, dip zero, sd rad) of the finger's fitted DIP-PIP coupling (with the MCP held in
    `pip_dip_fe` takes), weighted by how well it fitted (its cross-validated RMS); None without a fit or zero."""
    from handcal.hand_model.angles import finger_columns

    held = personalised.coupling_held if kind == "pip_dip_fe" else {}
    fit = held.get(finger) or personalised.coupling.get(finger)
    if fit is None or fit.curve_ is None or zero is None or fit.model_ == "paper":
        return None
    cols = finger_columns(finger)
    z1, z2 = zero.get(cols[2], np.nan), zero.get(cols[3], np.nan)
    cv = fit.cv_rms_deg_
    if not (np.isfinite(z1) and np.isfinite(z2) and cv is not None and np.isfinite(cv)):
        return None
    return fit.curve_, float(z1), float(z2), float(np.deg2rad(max(cv, COUPLING_SD_FLOOR_DEG)))


class _ScaledCurve:
    """A coupling curve times a gain k: DIP = k curve(PIP) (radians), its slope k curve.slope."""

    def __init__(self, curve, k: float):
        self.curve, self.k = curve, float(k)

    def __call__(self, p):
        return self.k * self.curve(p)

    def slope(self, p):
        return self.k * self.curve.slope(p)


def session_gains(takes, prior_sd: float = COUPLING_GAIN_SD) -> dict:
    """{key: k} the session's gain of each coupling curve from the takes' refitted gains [(key, k_i, posterior
    SD_i)], each take's Gaussian posterior about its prior N(1, prior_sd) combined: the product of the takes'
    data terms and one prior (precision P_i = 1/SD_i^2, p0 = 1/prior_sd^2: k = (p0 + sum(P_i k_i - p0)) /
    (p0 + sum(P_i - p0))). A take that moves the finger little adds nearly nothing."""
    p0 = 1.0 / prior_sd ** 2
    num, den = {}, {}
    for key, k, sd in takes:
        if not (np.isfinite(k) and np.isfinite(sd) and sd > 0):
            continue
        P = max(1.0 / sd ** 2, p0)
        num[key] = num.get(key, p0) + P * k - p0
        den[key] = den.get(key, p0) + P - p0
    return {key: num[key] / den[key] for key in num}


def unrefitted(personalised, zero, kinds, digits=DEFAULT_DIGITS, absent=None) -> dict:
    """{finger: why} of the fingers `best` keeps the reference method's angles for, in trials of these kinds:
    those without a measured DIP-PIP coupling prior (`coupling_prior` None: no fit, the paper's c as a fallback,
    or the paper's c chosen because the cross-validation could not tell the subject's curve from it). Refitted
    without the prior, the distal joint's gauge is free and the drift takes the DIP (docs/benchmarks.md: the
    joint fit alone reads DIP 2-3x the reference's error; the child's index, 12.6 against 8.7 deg).
    absent: optional {finger: marker labels its chain needs that no marker file holds}; an unfitted coupling
    of such a finger is said by those labels ("DIP2 is not in the marker file")."""
    absent = absent or {}
    out = {}
    for d in digits:
        if d == "thumb":
            continue
        for k in kinds:
            if coupling_prior(personalised, d, zero, k) is not None:
                continue
            held = personalised.coupling_held.get(d) if k == "pip_dip_fe" else None
            fit = held or personalised.coupling.get(d)
            unfit = fit is None or fit.cv_rms_deg_ is None
            if unfit and absent.get(d):
                labs = absent[d]
                out.setdefault(d, f"{d} DIP-PIP coupling not fitted: {_and(labs)} "
                                  f"{'is' if len(labs) == 1 else 'are'} not in the marker file")
                continue
            what = ("not fitted" if unfit
                    else f"not told from the paper's c by its cross-validation ({fit.cv_rms_deg_:.1f} deg)"
                    if fit.model_ == "paper" else "without a cross-validated RMS")
            src = "pip_dip_fe" if held is not None else "flexion"
            out.setdefault(d, f"{d} DIP-PIP coupling ({src}) {what}")
    return out


def _and(words) -> str:
    """'A', 'A and B', 'A, B and C'."""
    words = list(words)
    return words[0] if len(words) == 1 else f"{', '.join(words[:-1])} and {words[-1]}"


def absent_labels(files, labels) -> tuple:
    """The `labels` no MarkerData of `files` holds (not in any marker file; seen or not)."""
    return tuple(lab for lab in labels if not any(m.has(lab) for m in files))


def gain_key(personalised, finger: str, kind: str | None) -> tuple:
    """(finger, which curve) of the coupling `coupling_prior` gives a take of this kind: "held" (pip_dip_fe,
    MCP held, where the finger has such a fit) or "free"."""
    held = kind == "pip_dip_fe" and personalised.coupling_held.get(finger) is not None
    return (finger, "held" if held else "free")


def thumb_level(phi_fit: np.ndarray, phi_frame: np.ndarray, used: np.ndarray, refit) -> np.ndarray:
    """(N,3) rad the refitted thumb chain's angles with each refitted angle moved, over the take, by its mean
    difference to the per-frame reading's (over the `used` frames): the take's level the per-frame reading's,
    the changes within the take the joint fit's. Nothing in a thumb take fixes the level of the drift against
    the angle's (the fingers' coupling does it for them)."""
    out = phi_fit.copy()
    if used.any():
        for j in refit:
            out[:, j] -= np.mean(phi_fit[used, j] - phi_frame[used, j])
    return out


def best_tracks(markers, personalised, digits=DIGITS, fit=None, refit=(0, 1, 2), zero=None, kind=None,
                use_coupling: bool = False, gains: dict | None = None, thumb_refit=None, thumb_fit=None):
    """({digit: DigitTrack}, {digit: fitted DriftChainFit}, points) of one trial (right-hand MarkerData).
    fit: a DriftChainFit to copy the settings of (default DriftChainFit(coupling_gain_sd=COUPLING_GAIN_SD));
    refit: which of the chain's angles (0 proximal segment, 1 joint 1, 2 joint 2) the joint fit gives, the
    others the per-frame fit's; use_coupling: the fingers' DIP-PIP coupling as a prior (`coupling_prior`;
    needs `zero`, and the trial's kind); gains: {gain_key: k} the coupling curves' gains, fixed (not refitted
    in the take: `session_gains`). thumb_refit, thumb_fit: the thumb's own (None: `refit`, `fit`, as the
    fingers'); with thumb_refit given the thumb's refitted angles keep the per-frame reading's level over the
    take (`thumb_level`)."""
    from handcal.calibration.cor.planar import PlanarJointFit
    from handcal.calibration.personalised.joint_centres import digit_inputs, digit_track, digit_tracks

    c = personalised.centres
    gap = max_gap_frames_of(markers)
    pts = hand_points(markers, personalised.frame, DIGIT_LABELS)
    tracks = digit_tracks(c, pts, markers.n_frames, gap, markers.rate_hz)
    inputs = digit_inputs(c, pts, markers.n_frames, gap, markers.rate_hz)
    proto = fit or DriftChainFit(coupling_gain_sd=COUPLING_GAIN_SD)
    fits = {}
    for d in digits:
        if d not in inputs:
            continue
        base, m, axis, ref, pfit = inputs[d]
        x = PlanarJointFit.to_plane(base, m, axis, ref)
        tr = tracks[d]
        cp = coupling_prior(personalised, d, zero, kind) if use_coupling and d != "thumb" else None
        if use_coupling and d != "thumb" and cp is None:
            continue                    # no measured coupling: the per-frame chain's angles (`unrefitted`)
        own = d == "thumb" and thumb_refit is not None
        settings = (thumb_fit or proto).settings() if d == "thumb" else proto.settings()
        if cp is not None and gains is not None and gain_key(personalised, d, kind) in gains:
            cp = (_ScaledCurve(cp[0], gains[gain_key(personalised, d, kind)]),) + cp[1:]
            settings["coupling_gain_sd"] = None
        f = DriftChainFit(**settings).fit(pfit.params_, x, markers.time_s, tr.phi, coupling=cp)
        fits[d] = f
        labs = FINGER_LABELS[d][1:] if d != "thumb" else THUMB_LABELS[1:]
        est = tr.estimated if tr.estimated is not None else np.zeros(markers.n_frames, bool)
        phi = tr.phi.copy()
        which = list(thumb_refit if own else refit)
        fitted = thumb_level(f.phi_, tr.phi, f.frames_, which) if own else f.phi_
        phi[:, which] = fitted[:, which]
        tracks[d] = digit_track(base, pfit.params_, phi, axis, ref, labs, est)
    return tracks, fits, pts


def best_trial(markers, personalised, static: dict, modes=None, digits=DIGITS, fit=None,
               refit=(0, 1, 2), kind=None, use_coupling: bool = False, gains: dict | None = None,
               thumb_refit=None, thumb_fit=None) -> AngleTable:
    """AngleTable of one trial (right-hand MarkerData), relative to `static`
    (`handcal.calibration.angles.reference.static_reference`); gains, thumb_refit, thumb_fit: as `best_tracks`."""
    return _best_trial(markers, personalised, static, modes, digits, fit, refit, kind, use_coupling, gains,
                       thumb_refit, thumb_fit)[0]


def _best_trial(markers, personalised, static, modes, digits, fit, refit, kind, use_coupling, gains,
                thumb_refit, thumb_fit):
    """(AngleTable, {digit: DriftChainFit}) of `best_trial`."""
    tracks, fits, pts = best_tracks(markers, personalised, digits, fit, refit, static, kind, use_coupling, gains,
                                    thumb_refit, thumb_fit)
    return angles_of_tracks(tracks, pts, markers, personalised, static, modes), fits


def thumb_fit_of(proto: DriftChainFit) -> DriftChainFit:
    """The thumb's DriftChainFit: `proto`'s settings with the drift's prior THUMB_DRIFT_SD_MM and no coupling gain."""
    return DriftChainFit(**{**proto.settings(), "drift_sd_mm": THUMB_DRIFT_SD_MM, "coupling_gain_sd": None})


MIN_THUMB_FRAMES = 10       # DriftChainFit refits nothing with fewer complete frames


def refitted_coupling(session, personalised, tables: dict):
    """`personalised` (a copy) with its DIP-PIP coupling and held coupling (`coupling_held`) refitted
    (`personalise.coupling_on_tables`) on `tables` {name: AngleTable}: the coupling's takes' angles to fit
    (`best`'s), the extended takes' the anchor; the held coupling on the pip_dip_fe takes alone, as
    `personalise.session_coupling` fits it. A finger whose refit falls back to the paper's keeps its fit. The
    model's own curves (`personalised.model`: the IK's and the live angles' DIP) are left the reference fit's
    (refitted so, the IK gained on some subject sets and lost on others: docs/benchmarks.md, 2026-12-25)."""
    import dataclasses

    from handcal.calibration.personalised.coupling_fit import fitted_on
    from handcal.calibration.personalised.personalise import coupling_on_tables
    from handcal.core.trial_kinds import EXTENDED_KINDS

    words = "the best angles"
    trials = [(t.name, t.kind) for t in session.trials if not t.validation and t.name in tables]
    free = coupling_on_tables(trials, tables, personalised, words)
    free = {f: c if c.provenance_ != "paper" else personalised.coupling[f] for f, c in free.items()}
    held = dict(personalised.coupling_held)
    if held:
        on = coupling_on_tables([(n, k) for n, k in trials if k in ("pip_dip_fe", *EXTENDED_KINDS)], tables,
                                personalised, words)
        held.update({f: on[f] for f in held if fitted_on(on[f].provenance_) == "pip_dip_fe"})
    return dataclasses.replace(personalised, coupling=free, coupling_held=held)


def session_best_angles(session, personalised, reference: dict, markers: dict | None = None,
                        digits=DEFAULT_DIGITS, fit=None, refit=DEFAULT_REFIT, warnings=None,
                        use_coupling: bool = True, session_gain: bool = True, thumb_refit=THUMB_REFIT,
                        thumb_fit=None, coupling_refit: bool = COUPLING_REFIT, first_pass: dict | None = None) -> dict:
    """{trial name: AngleTable} by the joint fit for the trials of `reference` ({name: AngleTable} as
    `handcal.calibration.angles.session_angles.trial_angles(session, "reference", ...)` gives them, NaN contract
    applied). Each column is NaN exactly where the reference table's is (the same markers determine it) and
    keeps its filled mask; its samples are flagged again (`plausibility.flag_angles`, lines in `warnings`
    named "best"); on joint centres (no skin) the reference tables are returned as they are.
    markers: optional {trial name: MarkerData} already read (right or left hand, as the files hold them).
    session_gain: the coupling curves' gains are the session's (`session_gains` of a first pass over the
    trials, each refitting its own), each trial then fitted with them fixed; False: each trial's own.
    thumb_refit: the thumb's refitted chain angles (THUMB_REFIT, its IP; None: `refit`, and the thumb's level
    refitted too), thumb_fit: its DriftChainFit (default `thumb_fit_of(fit)`); a take whose thumb has fewer than
    MIN_THUMB_FRAMES complete frames keeps the reference method's thumb, with a warning line.
    coupling_refit: the coupling prior refitted once on the method's own angles (`refitted_coupling`: the
    coupling's takes read with the session's coupling, their session gains their own, its fits refitted on their
    PIP and DIP, then the trials read with it); False: the session's coupling as `personalise` fitted it.
    first_pass: a dict filled, when the coupling prior is refitted, with the first pass's {name: AngleTable} of
    the coupling's takes (read with the session's coupling, `coupling_refit=False`; `pipeline.glove_coupling`
    reads them rather than computing them again); left empty otherwise. Already holding every coupling take (an
    earlier call's on the same session and personalised model), it is read rather than computed again."""
    if coupling_refit and use_coupling and personalised.provenance.get("markers_are") != "joint_centres":
        from handcal.core.trial_kinds import COUPLING_SOURCES, EXTENDED_KINDS
        from handcal.devices.files.session_io import load_trial_markers

        have = {**personalised.reference_tables, **reference}   # the coupling fit's reference tables
        takes = lambda kinds: [t for t in session.trials if t.markers and not t.validation and t.kind in kinds
                               and t.name in have]
        own, anchors = takes(COUPLING_SOURCES), takes(EXTENDED_KINDS)
        if own:
            kw = dict(digits=digits, fit=fit, refit=refit, use_coupling=True, session_gain=session_gain,
                      thumb_refit=thumb_refit, thumb_fit=thumb_fit, coupling_refit=False)
            given = markers or {}      # every file read once, its warnings said once
            markers = {t.name: given[t.name] if t.name in given else load_trial_markers(session, t, warnings)
                       for t in session.trials if t.markers and (t.name in reference or t in own
                                                                 or t.kind == "static")}
            if first_pass and all(t.name in first_pass for t in own):
                first = first_pass        # an earlier call's on the same session, personalised model and takes
            else:
                first = session_best_angles(session, personalised, {t.name: have[t.name] for t in own},
                                            markers, **kw)    # its warnings are the second pass's: not said twice
            tables = {**{t.name: have[t.name] for t in anchors}, **{t.name: first[t.name] for t in own}}
            if first_pass is not None:
                first_pass.update({t.name: first[t.name] for t in own})
            pers = refitted_coupling(session, personalised, tables)
            return session_best_angles(session, pers, reference, markers, warnings=warnings, **kw)
    import dataclasses

    from handcal.calibration.angles.determinacy import digit_modes
    from handcal.calibration.checks.plausibility import flag_angles
    from handcal.calibration.angles.reference import static_reference
    from handcal.core.notices import sink
    from handcal.core.trial_kinds import EXTENDED_KINDS, FINGER_REST_KINDS
    from handcal.devices.files.session_io import load_trial_markers

    if personalised.provenance.get("markers_are") == "joint_centres":
        return dict(reference)
    side = session.subject.side
    read: dict = {}

    def load(t):
        if t.name not in read:
            read[t.name] = (markers[t.name] if markers is not None and t.name in markers
                            else load_trial_markers(session, t, warnings))
        return read[t.name]
    right = lambda m: m.mirrored() if side == "left" else m
    first = [t for t in session.of_kind("static") if t.markers][0]
    static = right(load(first))
    modes = digit_modes(static, "skin")
    zero = personalised.reference_zero
    if zero is None:
        ext = [right(load(t)) for t in session.trials if t.markers and t.kind in EXTENDED_KINDS and not t.validation]
        rest = [right(load(t)) for t in session.trials
                if t.markers and t.kind in FINGER_REST_KINDS and not t.validation and t.name != first.name]
        zero = static_reference(static, personalised, ext, modes, rest)
    kinds = sorted({session.trial(n).kind for n in reference})
    files = [static] + [right(load(session.trial(n))) for n in reference]
    absent = {f: absent_labels(files, FINGER_CHAIN[f]) for f in digits if f != "thumb"}
    why = unrefitted(personalised, zero, kinds, digits, absent) if use_coupling else {}
    for w in why.values():
        sink(warnings).warn(f"best: {w}; its knuckle (MCP), middle-joint (PIP) and end-joint (DIP) flexion are "
                            "the reference method's")
    gains = None
    proto = fit or DriftChainFit(coupling_gain_sd=COUPLING_GAIN_SD)
    if use_coupling and session_gain and proto.coupling_gain_sd is not None:
        takes = []
        fingers = tuple(d for d in digits if d != "thumb")
        for name in reference:
            tr = session.trial(name)
            _, fits, _ = best_tracks(right(load(tr)), personalised, fingers, proto, refit, zero, tr.kind, True)
            takes += [(gain_key(personalised, d, tr.kind), f.coupling_gain_, f.coupling_gain_post_sd_)
                      for d, f in fits.items() if d != "thumb"]
        gains = session_gains(takes, proto.coupling_gain_sd)
    tfit = thumb_fit or (thumb_fit_of(proto) if thumb_refit is not None else None)
    out, thin, missing = {}, [], {}
    for name, ref in reference.items():
        tr = session.trial(name)
        m = right(load(tr))
        table, fits = _best_trial(m, personalised, zero, modes, digits, proto, refit, tr.kind,
                                  use_coupling, gains, thumb_refit, tfit)
        if "thumb" in digits and ("thumb" not in fits or fits["thumb"].frames_.sum() < MIN_THUMB_FRAMES):
            labs = absent_labels([m], THUMB_CHAIN)
            if labs:
                missing.setdefault(labs, []).append(name)
            else:
                thin.append(name)
        values = np.where(np.isfinite(ref.values), table.values, np.nan)
        out[name] = flag_angles(dataclasses.replace(ref, values=values, flags=None), name, warnings, "best")
    for labs, names in missing.items():
        sink(warnings).warn(f"best: the thumb is not refitted in {', '.join(names)}: {_and(labs)} "
                            f"{'is' if len(labs) == 1 else 'are'} not in the marker file; its angles there are "
                            "the reference method's")
    if thin:
        sink(warnings).warn(f"best: the thumb is not refitted in {', '.join(thin)} (fewer than {MIN_THUMB_FRAMES} "
                            "frames with MCP1, IP1 and TIP1 all seen): its angles there are the reference method's")
    return out
