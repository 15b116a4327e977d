"""The best angles the session supports: the reference method's chains, with each marker's slow skin drift
estimated over the take (issue 24, point 2).

    session_best_angles(session, personalised, reference {trial: AngleTable}, markers=None, ...) -> {trial: AngleTable}
    best_trial(markers, personalised, static, modes=None, digits=DIGITS, fit=None, refit=(0, 1, 2), kind=None,
               use_coupling=False) -> AngleTable (degrees)
    best_tracks(markers, personalised, digits=DIGITS, fit=None, ...) -> ({digit: DigitTrack}, {digit: DriftChainFit}, pts)
    unrefitted(personalised, zero, kinds, digits=DEFAULT_DIGITS) -> {finger: why} the fingers without a prior

Every frame is read as `handcal.calibration.angles.reference` reads it (markers in the hand frame, each digit's
flexion plane from its markers, the personalised planar chain of `handcal.calibration.personalised.joint_centres`:
centres, segment lengths, each marker's depth, along-offset, roll and slide), and then each digit's chain is
refitted over the whole take by `handcal.calibration.angles.drift_fit.DriftChainFit`: the angles of every
frame free, each of the PIP, DIP and nail markers (thumb: MCP1, IP1, TIP1) allowed a slow in-plane drift
over its segment (a cubic B-spline, a knot every 4 s, prior 0.5 mm), the take's chain constants refitted, and
for the fingers the subject's DIP-PIP coupling as a prior weighted by its cross-validated RMS
(`coupling_prior`), its curve's gain refitted from the markers once for the session (`session_gains`: a first
pass, then every take again with it); a finger without a measured coupling is not refitted (`unrefitted`: it keeps the
reference method's PIP and DIP, with a warning). The ab-ad (the flexion plane's azimuth), the static zero and
the thumb's CMC angles follow as in the reference method, from the refitted chain. The method `best` (`session_best_angles`)
refits the fingers' PIP and DIP only (`DEFAULT_DIGITS`, `DEFAULT_REFIT`: docs/benchmarks.md).
The NaN contract is the reference method's (`handcal.calibration.angles.determinacy`, applied by the caller):
the refit never gives an angle to a frame the reference method had none for.
"""
from __future__ import annotations

import numpy as np

from handcal.calibration.angles.angle_table import AngleTable
from handcal.calibration.angles.drift_fit import DriftChainFit
from handcal.calibration.angles.reference import (angles_of_tracks, hand_points, max_gap_frames_of)
from handcal.hand_model.digits import FINGERS
from handcal.hand_model.marker_labels import DIGIT_LABELS, FINGER_LABELS, THUMB_LABELS

DIGITS = tuple(FINGERS) + ("thumb",)
# what the method refits by default (docs/benchmarks.md, "The joint fit over time"): the fingers' PIP and DIP;
# their MCP f-e and the thumb keep the per-frame reading (refitted, the noisy level's MCP f-e read 0.2-0.4 deg
# worse and the thumb chain far worse)
DEFAULT_DIGITS = tuple(FINGERS)
DEFAULT_REFIT = (1, 2)


COUPLING_SD_FLOOR_DEG = 1.0     # the coupling prior's SD is the coupling's cross-validated RMS, at least this
# the coupling curve's gain, refitted per take (prior SD): the curve is fitted to the reference DIP, whose changes
# read 0.76-1.05 of the true DIP's (docs/error-budget.md), and the markers see the DIP's fast changes, which
# the slow drift cannot take (docs/benchmarks.md, "best's error budget")
COUPLING_GAIN_SD = 0.2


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


def unrefitted(personalised, zero, kinds, digits=DEFAULT_DIGITS) -> dict:
    """{finger: why} of the fingers `best` keeps the reference method's angles for, in trials of these kinds:
    those without a measured DIP-PIP coupling prior (`coupling_prior` None: no fit, the paper's c as a fallback,
    or the paper's c chosen because the cross-validation could not tell the subject's curve from it). Refitted
    without the prior, the distal joint's gauge is free and the drift takes the DIP (docs/benchmarks.md: the
    joint fit alone reads DIP 2-3x the reference's error; the child's index, 12.6 against 8.7 deg)."""
    out = {}
    for d in digits:
        if d == "thumb":
            continue
        for k in kinds:
            if coupling_prior(personalised, d, zero, k) is not None:
                continue
            held = personalised.coupling_held.get(d) if k == "pip_dip_fe" else None
            fit = held or personalised.coupling.get(d)
            what = ("not fitted" if fit is None or fit.cv_rms_deg_ is None
                    else f"not told from the paper's c by its cross-validation ({fit.cv_rms_deg_:.1f} deg)"
                    if fit.model_ == "paper" else "without a cross-validated RMS")
            src = "pip_dip_fe" if held is not None else "flexion"
            out.setdefault(d, f"{d} DIP-PIP coupling ({src}) {what}")
    return out


def gain_key(personalised, finger: str, kind: str | None) -> tuple:
    """(finger, which curve) of the coupling `coupling_prior` gives a take of this kind: "held" (pip_dip_fe,
    MCP held, where the finger has such a fit) or "free"."""
    held = kind == "pip_dip_fe" and personalised.coupling_held.get(finger) is not None
    return (finger, "held" if held else "free")


def best_tracks(markers, personalised, digits=DIGITS, fit=None, refit=(0, 1, 2), zero=None, kind=None,
                use_coupling: bool = False, gains: dict | None = None):
    """({digit: DigitTrack}, {digit: fitted DriftChainFit}, points) of one trial (right-hand MarkerData).
    fit: a DriftChainFit to copy the settings of (default DriftChainFit(coupling_gain_sd=COUPLING_GAIN_SD));
    refit: which of the chain's angles (0 proximal segment, 1 joint 1, 2 joint 2) the joint fit gives, the
    others the per-frame fit's; use_coupling: the fingers' DIP-PIP coupling as a prior (`coupling_prior`;
    needs `zero`, and the trial's kind); gains: {gain_key: k} the coupling curves' gains, fixed (not refitted
    in the take: `session_gains`)."""
    from handcal.calibration.cor.planar import PlanarJointFit
    from handcal.calibration.personalised.joint_centres import digit_inputs, digit_track, digit_tracks

    c = personalised.centres
    gap = max_gap_frames_of(markers)
    pts = hand_points(markers, personalised.frame, DIGIT_LABELS)
    tracks = digit_tracks(c, pts, markers.n_frames, gap)
    inputs = digit_inputs(c, pts, markers.n_frames, gap)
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
        settings = proto.settings()
        if cp is not None and gains is not None and gain_key(personalised, d, kind) in gains:
            cp = (_ScaledCurve(cp[0], gains[gain_key(personalised, d, kind)]),) + cp[1:]
            settings["coupling_gain_sd"] = None
        f = DriftChainFit(**settings).fit(pfit.params_, x, markers.time_s, tr.phi, coupling=cp)
        fits[d] = f
        labs = FINGER_LABELS[d][1:] if d != "thumb" else THUMB_LABELS[1:]
        est = tr.estimated if tr.estimated is not None else np.zeros(markers.n_frames, bool)
        phi = tr.phi.copy()
        phi[:, list(refit)] = f.phi_[:, list(refit)]
        tracks[d] = digit_track(base, pfit.params_, phi, axis, ref, labs, est)
    return tracks, fits, pts


def best_trial(markers, personalised, static: dict, modes=None, digits=DIGITS, fit=None,
               refit=(0, 1, 2), kind=None, use_coupling: bool = False, gains: dict | None = None) -> AngleTable:
    """AngleTable of one trial (right-hand MarkerData), relative to `static`
    (`handcal.calibration.angles.reference.static_reference`); gains: as `best_tracks`."""
    tracks, _, pts = best_tracks(markers, personalised, digits, fit, refit, static, kind, use_coupling, gains)
    return angles_of_tracks(tracks, pts, markers, personalised, static, modes)


def session_best_angles(session, personalised, reference: dict, markers: dict | None = None,
                        digits=DEFAULT_DIGITS, fit=None, refit=DEFAULT_REFIT, warnings=None,
                        use_coupling: bool = True, session_gain: bool = True) -> dict:
    """{trial name: AngleTable} by the joint fit for the trials of `reference` ({name: AngleTable} as
    `handcal.calibration.angles.session_angles.trial_angles(session, "reference", ...)` gives them, NaN contract
    applied). Each column is NaN exactly where the reference table's is (the same markers determine it) and
    keeps its filled mask; its samples are flagged again (`plausibility.flag_angles`, lines in `warnings`
    named "best"); on joint centres (no skin) the reference tables are returned as they are.
    markers: optional {trial name: MarkerData} already read (right or left hand, as the files hold them).
    session_gain: the coupling curves' gains are the session's (`session_gains` of a first pass over the
    trials, each refitting its own), each trial then fitted with them fixed; False: each trial's own."""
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
    load = lambda t: (markers[t.name] if markers is not None and t.name in markers
                      else load_trial_markers(session, t, warnings))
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
    why = unrefitted(personalised, zero, kinds, digits) if use_coupling else {}
    for w in why.values():
        sink(warnings).warn(f"best: {w}: its PIP and DIP are the reference method's")
    gains = None
    proto = fit or DriftChainFit(coupling_gain_sd=COUPLING_GAIN_SD)
    if use_coupling and session_gain and proto.coupling_gain_sd is not None:
        takes = []
        for name in reference:
            tr = session.trial(name)
            _, fits, _ = best_tracks(right(load(tr)), personalised, digits, proto, refit, zero, tr.kind, True)
            takes += [(gain_key(personalised, d, tr.kind), f.coupling_gain_, f.coupling_gain_post_sd_)
                      for d, f in fits.items() if d != "thumb"]
        gains = session_gains(takes, proto.coupling_gain_sd)
    out = {}
    for name, ref in reference.items():
        tr = session.trial(name)
        table = best_trial(right(load(tr)), personalised, zero, modes, digits, proto, refit, tr.kind, use_coupling,
                           gains)
        values = np.where(np.isfinite(ref.values), table.values, np.nan)
        out[name] = flag_angles(dataclasses.replace(ref, values=values, flags=None), name, warnings, "best")
    return out
