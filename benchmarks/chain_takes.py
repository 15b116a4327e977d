"""The fingers' PIP/DIP chain personalised on more takes than pip_dip_fe: what the glove and the angles gain (issue 24).

`glove_bound.py` (2026-12-25) showed the glove fingers' noisy figure mostly the fingers' PIP/DIP chain
(`CentreSet.finger_fits`: phalanx lengths, marker depths, slides, the flexion axis) fitted on one take's drifting,
noisy markers: with only that chain personalised on the same takes' exact markers the glove fingers read 1.23°
against 1.58 (the chain then fitted on pip_dip_fe alone). A session has other takes in which the PIP and DIP move
or rest at other drift states; each variant fits the chain on the takes it names joined (`personalise.CHAIN_KINDS`
patched; since 2026-12-25 shipped is pip_dip_fe joined with flexion; "pip_dip_fe alone" the method before), some
with the bundle's frame budget (shipped 150) or static weight (shipped 0.2) changed, and runs `process_session`
as shipped otherwise. Scored against the simulator's truth: the glove on the validation takes (`glove_oracle.glove_errors`),
the reference and `best` finger angles on every non-static take.

    .venv/bin/python benchmarks/chain_takes.py [--subjects 0:140 1:170 2:190 3:210 4:230] [--levels noisy nominal]
                                               [--variants "pip_dip_fe alone" shipped ...] [--jobs 2]
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import (glove_parser, map_levels, pooled_rms, print_glove_table, print_run_footer,  # noqa: E402
                     print_run_header, squared_errors)
from accuracy_levels import DEFAULT_SUBJECTS  # noqa: E402
from best_angles_levels import _errors  # noqa: E402
from best_oracle import simulate  # noqa: E402
from glove_oracle import glove_errors, truth_tables  # noqa: E402
from handcal.hand_model.digits import FINGERS  # noqa: E402

# variant: (the takes the chain is fitted on, joined (`personalise.CHAIN_KINDS` patched), the bundle's max_frames
# (None: as shipped, 150), the bundle's static weight (None: as shipped, 0.2))
VARIANTS = {"pip_dip_fe alone": (("pip_dip_fe",), None, None),          # before 2026-12-25
            "shipped": (None, None, None),                                # CHAIN_KINDS: pip_dip_fe, flexion
            "flexion, 300 frames": (("pip_dip_fe", "flexion"), 300, None),
            "mcp_fe": (("pip_dip_fe", "mcp_fe"), None, None),
            "abad": (("pip_dip_fe", "abad"), None, None),
            "flexion, static 0.05": (("pip_dip_fe", "flexion"), None, 0.05),
            "flexion, static 0.6": (("pip_dip_fe", "flexion"), None, 0.6),
            "flexion, static 2": (("pip_dip_fe", "flexion"), None, 2.0),
            "flexion+mcp_fe": (("pip_dip_fe", "flexion", "mcp_fe"), None, None),
            "flexion+mcp_fe, 300 frames": (("pip_dip_fe", "flexion", "mcp_fe"), 300, None),
            "flexion+mcp_fe+abad": (("pip_dip_fe", "flexion", "mcp_fe", "abad"), None, None),
            "flexion+mcp_fe+abad, 300 frames": (("pip_dip_fe", "flexion", "mcp_fe", "abad"), 300, None),
            "every take": (("pip_dip_fe", "flexion", "mcp_fe", "abad", "thumb_mcp_ip_fe", "thumb_circumduction"),
                           None, None),
            "every take, 300 frames": (("pip_dip_fe", "flexion", "mcp_fe", "abad", "thumb_mcp_ip_fe",
                                        "thumb_circumduction"), 300, None),
            # the hand frame's template (the dorsum markers' shape) from every non-validation take, not the static
            # alone; the static pose still read with it (st_hand); the chain as shipped
            "template every take": (None, None, None, "every"),
            # ... from the takes whose MCP joints rest (the dorsum's MCP markers slide with their MCP joint)
            "template rest takes": (None, None, None, ("static", "thumb_mcp_ip_fe", "thumb_circumduction", "abad"))}


def _process(folder: Path, kinds, max_frames, static_weight, template_takes=None):
    """process_session(folder) with the fingers' PIP/DIP chain fitted on the `kinds` takes joined (None: as shipped),
    the bundle's frame budget and static weight as given (None: as shipped; they reach the thumb's MCP/IP chain too);
    template_takes ("every" or kinds): the DorsumFrame's shape fitted on those non-validation takes' frames joined
    (the static markers, st_hand, still read from the static takes with it; None: the static takes, as shipped)."""
    import handcal.calibration.cor.planar as planar_mod
    import handcal.calibration.personalised.personalise as personalise_mod
    from handcal.calibration.pipeline import process_session

    real_kinds, real_init = personalise_mod.CHAIN_KINDS, planar_mod.PlanarJointFit.__init__
    real_bundle = planar_mod.PlanarJointFit._fit_bundle
    real_fitting = personalise_mod._fitting

    def fitting_more_takes(data, names, hl, pw):
        fitting = real_fitting(data, names, hl, pw)
        takes = list(data) if template_takes == "every" else template_takes
        joined = personalise_mod._concat([data[k] for k in takes if data.get(k) is not None])
        frame = personalise_mod.DorsumFrame.fit(joined, hl, personalise_mod.MCP_MARKER_DEPTH)
        fitting.frame = frame
        fitting.st_hand = dict(zip(personalise_mod._ALL_LABELS,
                                   frame.static_points(data["static"], personalise_mod._ALL_LABELS)))
        return fitting

    def init(self, *a, **kw):
        real_init(self, *a, **kw)
        self.max_frames = max_frames

    def bundle(self, x, w, g0, phi0, xs=None, sw=0.2, max_iter=60):
        return real_bundle(self, x, w, g0, phi0, xs, static_weight, max_iter)

    if kinds is not None:
        personalise_mod.CHAIN_KINDS = tuple(kinds)
    if max_frames is not None:
        planar_mod.PlanarJointFit.__init__ = init
    if static_weight is not None:
        planar_mod.PlanarJointFit._fit_bundle = bundle
    if template_takes is not None:
        personalise_mod._fitting = fitting_more_takes
    try:
        return process_session(folder)
    finally:
        personalise_mod.CHAIN_KINDS = real_kinds
        planar_mod.PlanarJointFit.__init__ = real_init
        planar_mod.PlanarJointFit._fit_bundle = real_bundle
        personalise_mod._fitting = real_fitting


def _template_error(res, seed: int, hand: float) -> float:
    """RMS (mm) of the personalised hand frame's template (CAP, MCP2..MCP5) against the simulator's true static
    dorsum markers, after the rigid fit of one onto the other (the shape's error, not the frame's placement)."""
    import numpy as np

    from handcal.devices.simulator.subject import VirtualSubject
    from handcal.hand_model.geometry import kabsch
    from handcal.hand_model.marker_labels import DORSUM_LABELS

    subject = VirtualSubject(seed, hand, 85.0 * hand / 190.0, nominal=True)     # as best_oracle.simulate draws it
    true = np.array([subject.markers[lab].static for lab in DORSUM_LABELS], float)
    tpl = res.personalised.frame.template_
    r, t = kabsch(true, tpl[None])
    return float(np.sqrt(np.mean(np.sum((tpl @ r[0].T + t[0] - true) ** 2, axis=1))))


def evaluate(job) -> dict:
    seed, hand, level, work, variants = job
    from handcal.calibration.angles.methods import BEST, REFERENCE

    t0 = time.perf_counter()
    folder = simulate(seed, hand, level, Path(work) / f"s{seed}_{int(hand)}_{level}")
    truth = truth_tables(folder)
    sq, ang, tpl = {}, {}, {}
    for v in variants:
        res = _process(folder, *VARIANTS[v])
        tpl[v] = _template_error(res, seed, hand)
        sq[v] = squared_errors(glove_errors(folder, res.calibration, truth))
        for m in (REFERENCE, BEST):
            own = {c: d for c, d in _errors(res.angles[m], folder).items() if c.split("_")[0] in FINGERS}
            ang[f"{v} {m}"] = squared_errors(own)
    return {"label": f"{seed}:{hand:g}", "sq": sq, "ang": ang, "tpl": tpl, "s": time.perf_counter() - t0}


def main():
    ap = glove_parser(__doc__, DEFAULT_SUBJECTS)
    ap.add_argument("--variants", nargs="+", default=["pip_dip_fe alone", "shipped"], choices=list(VARIANTS))
    ap.set_defaults(levels=["noisy"])
    args = ap.parse_args()
    t0 = print_run_header(args.subjects)
    by_level = map_levels(evaluate, args.levels, args.subjects, (tuple(args.variants),), args.jobs, "chaintakes_")
    for level, rows in by_level.items():
        cols = list(rows[0]["sq"][args.variants[0]])
        fingers = [c for c in cols if not c.startswith("thumb")]
        print(f"\n## {level}: glove RMS against the truth (deg), validation takes, pooled over {len(rows)} subjects")
        print_glove_table(cols, list(args.variants), lambda v, cs, rows=rows: pooled_rms(rows, v, cs))
        print("\nper subject, glove fingers: " + "; ".join(
            f"{r['label']} " + ", ".join(f"{v} {pooled_rms([r], v, fingers):.2f}" for v in args.variants)
            for r in rows))
        arows = [{"sq": r["ang"]} for r in rows]
        acols = list(rows[0]["ang"][f"{args.variants[0]} reference"])
        print("\nangles, fingers pooled, non-static takes (reference / best): " + "; ".join(
            f"{v} {pooled_rms(arows, f'{v} reference', acols):.2f} / {pooled_rms(arows, f'{v} best', acols):.2f}"
            for v in args.variants))
        for kind in ("pip_fe", "dip_fe", "mcp_fe"):
            cs = [c for c in acols if c.endswith(kind)]
            print(f"  {kind}: " + "; ".join(
                f"{v} {pooled_rms(arows, f'{v} reference', cs):.2f} / {pooled_rms(arows, f'{v} best', cs):.2f}"
                for v in args.variants))
        print("hand frame template's shape against the truth, RMS mm over subjects: " + "; ".join(
            f"{v} {(sum(r['tpl'][v] ** 2 for r in rows) / len(rows)) ** 0.5:.3f}" for v in args.variants))
        print("s per subject: " + ", ".join(f"{r['label']} {r['s']:.0f}" for r in rows))
    print_run_footer(t0)


if __name__ == "__main__":
    main()
