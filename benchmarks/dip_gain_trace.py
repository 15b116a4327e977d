"""Why the reference DIP's changes read less than the truth's on short distal bones: each cause by substitution.

Diagnostic only (the simulator's truth is used here, never by an estimator). For each subject and level it
simulates the static, the `pip_dip_fe` take (what the PIP/DIP fit is fitted on) and the `flexion` take (what
the DIP-PIP coupling is fitted on) as the session does (`simulator.session`: the subject, its drift clock,
the level's slide, drift and noise), in the *true* hand frame about the *true* MCP centre (so the hand frame
and the MCP centre are not in it), with one disturbance at a time left out:

  all        as simulated;
  no noise   the tracker's noise left out;
  no drift   the subject's and the level's slow drift left out;
  no slide   the subject's and the level's slide across the joints left out;
  none       markers exactly where the model puts them (noise, drift and slide all left out).

For each variant the finger's PIP/DIP chain is fitted as `personalise._pip_dip_centres` fits it
(`PlanarJointFit`, anthropometric starting lengths, the static as the straight gauge) and read on the flexion
take; `oracle` reads the same markers through the simulator's own marker model (`reference_floor.oracle_angles`,
true geometry), and `refit` and `true geometry` read the `all` markers through the chain refitted on the flexion
take itself, or through the shipped fit with the DIP and nail markers' true offsets, heights, roll fraction and
slide (the subject's plus the level's per radian) held, or the whole chain's (the phalanx lengths, so the DIP
centre, and the PIP marker's too). Printed per subject, level and finger: the DIP's gain (the slope of its changes over 0.5 s
against the truth's: what the coupling fitted on changes inherits), the PIP's, and the fitted chain's DIP and
nail marker geometry (a2, h2, s2, a3, h3 mm) against the subject's (the roll fraction b2 is fixed at 0.5 by
the fit; the subject's is printed).

    .venv/bin/python benchmarks/dip_gain_trace.py [--subjects 0:140 2:190] [--levels noisy] [--fingers little]
"""
from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from handcal.devices.simulator import kinematics as kin
from handcal.devices.simulator.movements import Movement
from handcal.devices.simulator.session import TRIAL_GAP_S, session_plan
from handcal.devices.simulator.skin_model import SkinMotion
from handcal.devices.simulator.subject import VirtualSubject
from handcal.devices.simulator.tracker_model import frame_times
from handcal.hand_model.digits import FINGERS
from handcal.hand_model.marker_labels import FINGER_LABELS, SPEC_LABELS

VARIANTS = ("all", "no noise", "no drift", "no slide", "none")
STEP_S = 0.5
RATE_HZ = 60.0


def _subject(seed: int, hand: float) -> VirtualSubject:
    return VirtualSubject(seed, hand, 85.0 * hand / 190.0, nominal=True)


def takes(seed: int, hand: float, level: str, variant: str, kinds=("static", "pip_dip_fe", "flexion")) -> dict:
    """{kind: (q (N, 21) rad, markers (N, 21, 3) mm in the true hand frame)} of the session's first take of each
    kind, with `variant`'s disturbances (module doc)."""
    subject = _subject(seed, hand)
    skin = SkinMotion(level, seed)
    if variant in ("no drift", "none"):
        subject.drift.amp = subject.drift.amp * 0.0
        skin.drift = None
    if variant in ("no slide", "none"):
        skin.slide_mm = np.zeros_like(skin.slide_mm)
        for mk in list(subject.markers.values()):
            if mk.kind == "joint":
                subject.markers[mk.label] = dataclasses.replace(mk, slide=0.0)
    noise = 0.0 if variant in ("no noise", "none") else skin.noise_mm
    plan = session_plan()
    clock = np.concatenate([[0.0], np.cumsum([d + TRIAL_GAP_S for *_, d in plan][:-1])])
    out = {}
    for k, (_name, kind, validation, duration) in enumerate(plan):
        if kind not in kinds or kind in out or validation:
            continue
        t = frame_times(duration)
        q = Movement(kind, duration, seed * 1000 + k, subject).angles(t)
        hand_pts = skin.apply(kin.markers_hand(subject, q, clock[k] + t), q, clock[k] + t, subject)
        hand_pts = hand_pts + np.random.default_rng([seed, k, 5]).normal(0.0, noise, hand_pts.shape)
        out[kind] = (q, hand_pts)
    return out, subject, skin


def gain(est, truth, rate_hz: float = RATE_HZ) -> float:
    """Slope of est's changes over STEP_S against the truth's (both (N,) rad; the truth exact, so OLS on it)."""
    w = max(1, int(round(STEP_S * rate_hz)))
    de, dt = est[w:] - est[:-w], truth[w:] - truth[:-w]
    ok = np.isfinite(de) & np.isfinite(dt)
    return float((de[ok] @ dt[ok]) / (dt[ok] @ dt[ok]))


def reliability(est, truth, rate_hz: float = RATE_HZ) -> float:
    """How much an OLS slope on est's changes over STEP_S is attenuated by est's errors: var(g dtruth) / var(dest),
    g the gain (`gain`); 1 = no errors-in-variables dilution."""
    w = max(1, int(round(STEP_S * rate_hz)))
    de, dt = est[w:] - est[:-w], truth[w:] - truth[:-w]
    return level_reliability(de, dt)


def level_reliability(est, truth) -> float:
    """The same for the readings themselves (levels, about their means): what a fit of counts on the reference
    angle (the angle the regressor) would lose, where the shipped glove fit (angle on counts) loses nothing."""
    ok = np.isfinite(est) & np.isfinite(truth)
    e, t = est[ok] - est[ok].mean(), truth[ok] - truth[ok].mean()
    g = (e @ t) / (t @ t)
    return float(np.var(g * t) / np.var(e))


def fit_chain(subject, f: str, static_m, fit_m, hand: float, fixed=None):
    """The finger's PlanarJointFit as `personalise._pip_dip_centres` makes it, about the true MCP centre;
    fixed {parameter index: value}: those held (the diagnostic's true geometry)."""
    from handcal.calibration.cor.planar import PlanarJointFit
    from handcal.calibration.personalised.joint_centres import finger_axis, lateral_offsets
    from handcal.calibration.personalised.personalised_model import FINGER_DEPTHS
    from handcal.hand_model import HandModel

    idx = [SPEC_LABELS.index(lab) for lab in FINGER_LABELS[f][1:]]
    base = np.asarray(subject.fingers[f]["mcp"], float)
    st3 = np.median(static_m[:, idx], axis=0)
    lat = lateral_offsets(base, st3)
    m1, m2, m3 = (fit_m[:, i] for i in idx)
    model = HandModel.anthropometric(hand, 85.0 * hand / 190.0, "right")
    fit = PlanarJointFit(l_init=model.fingers[f].lengths, d_init=FINGER_DEPTHS)
    if fixed:
        lo, hi = fit._bounds()
        for i, v in fixed.items():
            lo[i], hi[i] = v - 1e-4, v + 1e-4
        fit._bounds = lambda: (lo, hi)
    fit.fit(base, m1, m2, m3, axis=finger_axis(base, m1, m2, m3, lat), ref=np.array([1.0, 0.0, 0.0]), static=st3)
    return fit, base, lat, idx


def read_chain(fit, base, lat, idx, m):
    from handcal.calibration.cor.planar import PlanarJointFit, solve_angles
    from handcal.calibration.personalised.joint_centres import finger_azimuth

    psi = finger_azimuth(base, m[:, idx[0]], m[:, idx[1]], m[:, idx[2]], lat)
    axis = np.stack([-np.sin(psi), np.cos(psi), np.zeros_like(psi)], axis=1)
    x = PlanarJointFit.to_plane(base, m[:, idx], axis, np.array([1.0, 0.0, 0.0]))
    return solve_angles(fit.params_, x)


def _level_slide(skin, label: str) -> float:
    """The level's slide of the marker `label` across its joint, mm per rad (drawn per 90 deg)."""
    return float(skin.slide_mm[[SPEC_LABELS[k] for k, _, _ in skin.joints].index(label)]) / (np.pi / 2)


def trace(seed: int, hand: float, level: str, fingers, variants=VARIANTS) -> list[dict]:
    """[{seed, hand, level, variant, finger, dip_gain, ...}] one row per variant and finger (module doc); the
    estimator variants (refit, true geometry, true chain) on the `all` variant only."""
    from reference_floor import oracle_angles

    rows = []
    for variant in variants:
        tk, subject, skin = takes(seed, hand, level, variant)
        qf, mf = tk["flexion"]
        q_or = oracle_angles(subject, qf, mf)
        for f in fingers:
            fi = FINGERS.index(f)
            fit, base, lat, idx = fit_chain(subject, f, tk["static"][1], tk["pip_dip_fe"][1], hand)
            phi = read_chain(fit, base, lat, idx, mf)
            g = fit.params_
            lab_d, lab_t = FINGER_LABELS[f][2], FINGER_LABELS[f][3]
            mk_d, mk_t = subject.markers[lab_d], subject.markers[lab_t]
            mk_p = subject.markers[FINGER_LABELS[f][1]]
            level_slide = _level_slide(skin, lab_d)
            row = {"seed": seed, "hand": hand, "level": level, "variant": variant, "finger": f,
                   "dip_gain": gain(phi[:, 2], qf[:, 4 * fi + 3]), "pip_gain": gain(phi[:, 1], qf[:, 4 * fi + 2]),
                   "pip_reliability": reliability(phi[:, 1], qf[:, 4 * fi + 2]),
                   "pip_level_reliability": level_reliability(phi[:, 1], qf[:, 4 * fi + 2]),
                   "dip_level_reliability": level_reliability(phi[:, 2], qf[:, 4 * fi + 3]),
                   # the coupling fitted on changes (`coupling_fit`), its slope against the truth's: dDIP on dPIP
                   "coupling_ratio": gain(phi[:, 2], phi[:, 1]) / gain(qf[:, 4 * fi + 3], qf[:, 4 * fi + 2]),
                   "fit": dict(a2=g[5], h2=g[6], s2=g[11], a3=g[8], h3=g[9], L2=g[1]),
                   "true": dict(a2=mk_d.along, h2=mk_d.height, s2=mk_d.slide + level_slide, a3=mk_t.along,
                                h3=mk_t.height, L2=subject.fingers[f]["lengths"][1], b2=mk_d.beta,
                                L3=subject.fingers[f]["lengths"][2], L1=subject.fingers[f]["lengths"][0],
                                a1=mk_p.along, h1=mk_p.height, b1=mk_p.beta, s1=mk_p.slide + _level_slide(skin, mk_p.label))}
            row["oracle_dip_gain"] = gain(q_or[:, 4 * fi + 3], qf[:, 4 * fi + 3])
            if variant in ("all", "none"):
                # the chain refitted on the flexion take itself (its own drift absorbed as marker offsets), and
                # the shipped fit with the DIP and nail markers' true geometry and slide held
                own, *_ = fit_chain(subject, f, tk["static"][1], mf, hand)
                row["refit_dip_gain"] = gain(read_chain(own, base, lat, idx, mf)[:, 2], qf[:, 4 * fi + 3])
                tr = row["true"]
                held, *_ = fit_chain(subject, f, tk["static"][1], tk["pip_dip_fe"][1], hand,
                                     {5: tr["a2"], 6: tr["h2"], 7: tr["b2"], 8: tr["a3"], 9: tr["h3"], 11: tr["s2"]})
                row["true_geometry_dip_gain"] = gain(read_chain(held, base, lat, idx, mf)[:, 2], qf[:, 4 * fi + 3])
                chain = dict(zip(range(12), (tr["L1"], tr["L2"], tr["a1"], tr["h1"], tr["b1"], tr["a2"], tr["h2"],
                                             tr["b2"], tr["a3"], tr["h3"], tr["s1"], tr["s2"])))
                whole, *_ = fit_chain(subject, f, tk["static"][1], tk["pip_dip_fe"][1], hand, chain)
                row["true_chain_dip_gain"] = gain(read_chain(whole, base, lat, idx, mf)[:, 2], qf[:, 4 * fi + 3])
            rows.append(row)
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", nargs="+", default=["0:140", "2:190"], metavar="SEED:HAND_MM")
    ap.add_argument("--levels", nargs="+", default=["noisy"], choices=("nominal", "noisy"))
    ap.add_argument("--fingers", nargs="+", default=list(FINGERS), choices=FINGERS)
    args = ap.parse_args()
    t0 = time.time()
    summary = {}
    print("| subject | level | finger | " + " | ".join(f"DIP gain {v}" for v in VARIANTS)
          + " | DIP gain oracle (all / no drift / no slide) | DIP gain, chain refitted on the take | DIP gain, true DIP "
          "and nail geometry held | DIP gain, the whole chain true (DIP centre too) | PIP gain all | dPIP reliability "
          "(all) | coupling slope / truth's (all) | L2 fit - true, mm | nail to DIP centre, mm | fit a2 h2 s2 a3 h3 (all) | true a2 h2 s2 a3 h3, b2, L3 |")
    print("|" + "---|" * (3 + len(VARIANTS) + 11))
    for s in args.subjects:
        seed, hand = int(s.split(":")[0]), float(s.split(":")[1])
        for level in args.levels:
            rows = trace(seed, hand, level, args.fingers)
            for f in args.fingers:
                by = {r["variant"]: r for r in rows if r["finger"] == f}
                a, tr = by["all"], by["all"]["true"]
                fit = " ".join(f"{a['fit'][k]:.1f}" for k in ("a2", "h2", "s2", "a3", "h3"))
                tru = " ".join(f"{tr[k]:.1f}" for k in ("a2", "h2", "s2", "a3", "h3")) + f", {tr['b2']:.2f}, {tr['L3']:.1f}"
                print(f"| {s} | {level} | {f} | " + " | ".join(f"{by[v]['dip_gain']:.3f}" for v in VARIANTS)
                      + f" | {a['oracle_dip_gain']:.3f} / {by['no drift']['oracle_dip_gain']:.3f} / "
                      f"{by['no slide']['oracle_dip_gain']:.3f} | {a['refit_dip_gain']:.3f} | "
                      f"{a['true_geometry_dip_gain']:.3f} | {a['true_chain_dip_gain']:.3f} | {a['pip_gain']:.3f} | "
                      f"{a['pip_reliability']:.4f} | {a['coupling_ratio']:.3f} | {a['fit']['L2'] - tr['L2']:+.1f} | "
                      f"{np.hypot(tr['a3'], tr['h3']):.1f} | {fit} | {tru} |", flush=True)
            summary.setdefault(level, []).extend(rows)
    for level, rows in summary.items():
        print(f"\n{level}: mean DIP gain over subjects and fingers (RMS of 1 - gain)")
        keys = [(v, "dip_gain") for v in VARIANTS] + [("all", "oracle_dip_gain"), ("all", "refit_dip_gain"),
                                                        ("all", "true_geometry_dip_gain"), ("all", "true_chain_dip_gain")]
        keys += [("all", "pip_reliability"), ("all", "pip_level_reliability"), ("all", "dip_level_reliability"),
                 ("all", "coupling_ratio")]
        for v, k in keys:
            g = np.array([r[k] for r in rows if r["variant"] == v])
            print(f"  {v:9s} {k:23s} {g.mean():.3f} ({np.sqrt(np.mean((1 - g) ** 2)):.3f}; min {g.min():.3f})")
    print(f"({time.time() - t0:.0f} s)")


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    main()
