"""Which term of the finger IK's model drives its error? Our IK against IKs that know the simulator's truth.

For simulated subjects (seeds) the session is processed as usual (personalised model, the IK's priors), then
the session finger IK (`handcal.calibration.angles.ik_robust.estimate_finger`, the same markers in the same estimated hand
frame) is run again with model terms replaced, one group at a time, by the simulator's true values, mapped
into the estimated hand frame (a rigid transform fitted between the true and the estimated static dorsum):

  coupling    the subject's true DIP(PIP) curve (free flexion; the pip_dip_fe curve in pip_dip_fe trials)
  marker      roll fraction and slide of the DIP marker (the simulator's beta and slide)
  offset      where the DIP marker sits on the middle phalanx at the static pose (without the drift)
  bones       MCP centre, static direction of the proximal phalanx, L1, L2
  all-<term>  every one of them but <term> (what the estimate of <term> alone costs)
  all         every one of them: an IK that knows the true geometry ("oracle"); what is left is the skin
              drift, the tracker noise, the hand frame and the priors/branch choice
  all+branch  the oracle with every frame's branch (twin) chosen by the truth (of the two posterior means,
              the nearer): what is left is the drift and noise, and the prior's pull within a branch

Prints the finger RMS (deg) of every variant over every non-static trial and over the flexion trials (full
fists), and the PIP and DIP error (mean and RMS) binned by the true depth of flexion (MCP, PIP, DIP).

    .venv/bin/python benchmarks/ik_oracle.py [--seeds 3 6] [--coupling wide] [--variants ours coupling ...]
"""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from handcal.calibration.angles.angle_table import AngleTable  # noqa: E402
from handcal.calibration.angles.ik_angles import ik_static, marker_model, model_for_kind  # noqa: E402
from handcal.calibration.angles.reference import hand_points  # noqa: E402
from handcal.devices.simulator.subject import VirtualSubject, coupling_dip_deg  # noqa: E402
from handcal.hand_model.coupling import DipCoupling  # noqa: E402
from handcal.hand_model.digits import FINGERS  # noqa: E402
from handcal.hand_model.geometry import kabsch  # noqa: E402
from handcal.hand_model.marker_labels import DIP_LABELS, DORSUM_LABELS  # noqa: E402

TERMS = ("coupling", "marker", "offset", "bones")
VARIANTS = ("ours",) + TERMS + tuple(f"all-{t}" for t in TERMS) + ("all", "all+branch")


def rot_y(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def true_curve(c: dict) -> DipCoupling:
    """The simulator's DIP(PIP) (coupling_dip_deg, without its noise) as a DipCoupling (fine knots)."""
    p = np.linspace(-20.0, 120.0, 141)
    d = coupling_dip_deg(p, c)
    s = np.clip(np.gradient(d, p), 0.0, 3.0)
    curve = DipCoupling("monotone", np.deg2rad(p), s, np.deg2rad(d[0]))
    return curve


def true_terms(subject, pers):
    """{finger: {term: value}} of the truth in the estimated hand frame."""
    tpl = pers.frame.template_
    true_dorsum = np.array([subject.markers[lab].static for lab in DORSUM_LABELS])
    r, t = kabsch(tpl, true_dorsum[None])
    R, T = r[0], t[0]
    out = {}
    centres = subject.static_centres()
    for f in FINGERS:
        g = subject.fingers[f]
        B = R @ rot_z(g["yaw0"]) @ rot_y(g["elev0"])
        mcp = R @ g["mcp"] + T
        pip_c = R @ np.asarray(centres[f]["pip"]) + T
        mk = subject.markers[DIP_LABELS[f]]
        # the true static DIP marker (no drift): over the DIP centre, in the middle phalanx rolled by beta x dip0
        F2 = rot_z(g["yaw0"]) @ rot_y(g["elev0"] + g["pip0"]) @ rot_y(mk.beta * g["dip0"])
        dip_c = np.asarray(centres[f]["dip"])
        m_true = R @ (dip_c + F2 @ np.array([mk.along + mk.slide * g["dip0"], mk.lateral, mk.height])) + T
        out[f] = {"mcp": mcp, "B": B, "L": np.array(g["lengths"]), "pip_centre": pip_c, "marker_static": m_true,
                  "roll": mk.beta, "slide": mk.slide, "free": true_curve(subject.free_coupling[f]),
                  "held": true_curve(subject.held_coupling[f])}
    return out


def variant_model(model, pers, f, terms, variant, kind):
    """(model, roll, slide) of one finger with the variant's true terms put in."""
    tr = terms[f]
    roll, slide = marker_model(pers, f)
    g = model.fingers[f]
    fields = {}
    if variant in ("all", "all+branch"):
        use = TERMS
    elif variant.startswith("all-"):
        use = tuple(t for t in TERMS if t != variant[4:])
    else:
        use = (variant,)
    if "bones" in use:
        fields["mcp"] = tr["mcp"]
        fields["base_rotation"] = tr["B"]
        fields["lengths"] = np.array([tr["L"][0], tr["L"][1], g.lengths[2]])
    if "offset" in use or "bones" in use:
        B = fields.get("base_rotation", g.base_rotation)
        mcp = fields.get("mcp", g.mcp)
        L1 = fields.get("lengths", g.lengths)[0]
        m_static = tr["marker_static"] if "offset" in use else None
        if m_static is None:   # keep our static marker, re-expressed for the true bones
            m_static = g.mcp + g.base_rotation @ (np.array([g.lengths[0], 0, 0]) + g.dip_marker_offset)
        fields["dip_marker_offset"] = B.T @ (m_static - mcp) - np.array([L1, 0.0, 0.0])
    if "coupling" in use:
        c = tr["held"] if kind == "pip_dip_fe" else tr["free"]
        fields["coupling_curve"] = c
        fields["coupling"] = c.ratio
    if "marker" in use:
        roll, slide = tr["roll"], tr["slide"]
    if fields:
        model = model.with_finger(f, provenance="truth", **fields)
    return model, roll, slide


def run_seed(seed, coupling, variants, work):
    from handcal.calibration.angles.ik_robust import estimate_finger
    from handcal.calibration.personalised.personalise import personalise
    from handcal.devices.files.session_io import load_session, load_trial_markers
    from handcal.devices.gapfill import fill_gaps
    from handcal.devices.simulator import simulate_session

    subject = VirtualSubject(seed, nominal=True, coupling=coupling)
    folder = Path(work) / f"s{seed}"
    res = simulate_session(folder, seed=seed, subject=subject)
    session = load_session(folder)
    pers = personalise(session)
    static = fill_gaps(load_trial_markers(session, session.of_kind("static")[0]))
    zero = ik_static(static, pers)
    terms = true_terms(subject, pers)
    out = {v: [] for v in variants}
    for trial in session.trials:
        if trial.kind == "static":
            continue
        m = fill_gaps(load_trial_markers(session, trial))
        truth = AngleTable.read_csv(res.truth_folder / f"{trial.name}.angles.csv")
        pts = hand_points(m, pers.frame, tuple(DIP_LABELS.values()))
        model = model_for_kind(pers, trial.kind)
        for v in variants:
            err = {}
            for f in FINGERS:
                mv, roll, slide = variant_model(model, pers, f, terms, v, trial.kind) if v != "ours" else \
                    (model, *marker_model(pers, f))
                z = zero["finger"][f]
                q, diag = estimate_finger(mv, f, pts[DIP_LABELS[f]], roll, slide, abad0=float(z[0]),
                                          pip0=float(z[2]), noise_mm=float(zero["noise_mm"].get(f, 0.0)))
                tq = np.deg2rad(np.stack([truth.column(f"{f}_{c}") for c in ("mcp_abad", "mcp_fe", "pip_fe", "dip_fe")], 1))
                if v == "all+branch":
                    pb, mb = diag["pip_branches"], diag["mcp_branches"]
                    up = np.abs(pb[:, 1] - z[2] - tq[:, 2]) < np.abs(pb[:, 0] - z[2] - tq[:, 2])
                    q = q.copy()
                    q[:, 2] = np.where(up, pb[:, 1], pb[:, 0])
                    q[:, 1] = np.where(up, mb[:, 1], mb[:, 0])
                    q[:, 3] = mv.fingers[f].dip(q[:, 2])
                err[f] = (np.rad2deg(q - z - tq), np.rad2deg(tq))
            out[v].append((trial.kind, err))
    return out


def summarise(results, variants):
    print(f"\n{'variant':<12} {'fingers RMS':>12} {'full fists':>11} {'PIP':>6} {'DIP':>6} {'MCP':>6} {'abad':>6}"
          f" {'fist PIP':>9} {'fist DIP':>9}")
    for v in variants:
        allc, fist = [], []
        for kind, err in results[v]:
            for _f, (e, _) in err.items():
                allc.append(e)
                if kind == "flexion":
                    fist.append(e)
        A, F = np.concatenate(allc), np.concatenate(fist)
        rms = lambda a: float(np.sqrt(np.nanmean(a ** 2)))
        print(f"{v:<12} {rms(A):12.2f} {rms(F):11.2f} {rms(A[:, 2]):6.2f} {rms(A[:, 3]):6.2f} {rms(A[:, 1]):6.2f}"
              f" {rms(A[:, 0]):6.2f} {rms(F[:, 2]):9.2f} {rms(F[:, 3]):9.2f}")
    kinds = sorted({k for k, _ in results[variants[0]]})
    print("\nPIP / DIP RMS (deg) by trial kind")
    print(f"{'variant':<12}" + "".join(f"{k:>22}" for k in kinds))
    for v in variants:
        cells = []
        for kind in kinds:
            E = np.concatenate([e for k, err in results[v] if k == kind for e, _ in err.values()])
            cells.append(f"{np.sqrt(np.nanmean(E[:, 2] ** 2)):10.2f} {np.sqrt(np.nanmean(E[:, 3] ** 2)):10.2f} ")
        print(f"{v:<12}" + "".join(cells))
    print("\nFlexion trials: error (mean / RMS, deg) by the true depth of flexion")
    bins = (-10, 20, 40, 60, 80, 120)
    for v in variants:
        E, T = [], []
        for kind, err in results[v]:
            if kind != "flexion":
                continue
            for _f, (e, t) in err.items():
                E.append(e)
                T.append(t)
        E, T = np.concatenate(E), np.concatenate(T)
        print(f"  {v}")
        for j, name in ((1, "MCP"), (2, "PIP"), (3, "DIP")):
            k = np.digitize(T[:, j], bins)
            cells = []
            for b in range(1, len(bins)):
                sel = (k == b) & np.isfinite(E[:, 2])
                if sel.sum() < 20:
                    cells.append(f"{'':>21}")
                    continue
                cells.append(f"PIP {np.mean(E[sel, 2]):+5.1f}/{np.sqrt(np.mean(E[sel, 2] ** 2)):4.1f} "
                             f"DIP {np.mean(E[sel, 3]):+5.1f}/{np.sqrt(np.mean(E[sel, 3] ** 2)):4.1f}")
            print(f"    true {name} " + " | ".join(f"{bins[b]:>3}-{bins[b + 1]:<3}: {c}" for b, c in
                                                    zip(range(len(bins) - 1), cells)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[3, 6])
    ap.add_argument("--coupling", default="wide")
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=VARIANTS)
    args = ap.parse_args()
    merged = {v: [] for v in args.variants}
    with tempfile.TemporaryDirectory() as tmp:
        for s in args.seeds:
            r = run_seed(s, args.coupling, args.variants, tmp)
            for v in args.variants:
                merged[v].extend(r[v])
    print(f"Finger IK against the truth, nominal subjects, seeds {args.seeds}, coupling {args.coupling}; "
          "every non-static trial (full fists: the flexion trials)")
    summarise(merged, args.variants)


if __name__ == "__main__":
    main()
