"""`simulate_session`: a complete simulated session folder and its ground truth beside it.

    <folder>/session.json, <trial>.c3d, <trial>.glove.csv       (what a real recording gives)
    <folder>.truth/<trial>.angles.csv, geometry.json            (what only the simulator knows)

The truth is a sibling folder, never inside the session, so nothing that reads a session can see it.
The takes lie on a session clock (`warmup.take_starts`: 15-20 min for the protocol, each take's
`started` written), along which the glove warms (`warmup.WarmupDrift`, drawn per donning).
"""
from __future__ import annotations

import datetime as _dt
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from handcal.core.atomic import atomic_write_text
from handcal.core.errors import InputError
from handcal.devices.glove import GloveData
from handcal.devices.glove_5dt import MODEL_14, SENSORS_5DT14
from handcal.devices.markers import MarkerData
from handcal.devices.simulator import kinematics as kin
from handcal.devices.simulator.glove_model import GloveModel
from handcal.devices.simulator.movements import DEFAULT_DURATIONS, HELD_DURATIONS, VALIDATION_DURATION, Movement
from handcal.devices.simulator.subject import VirtualSubject
from handcal.devices.simulator.warmup import WarmupDrift, take_starts
from handcal.devices.simulator.tracker_model import NOISE_MM, RATE_HZ, frame_times, sample_markers
from handcal.hand_model.angles import ANGLE_COLUMNS
from handcal.hand_model.marker_labels import SPEC_LABELS

TRUTH_FORMAT = "handcal-simulation-truth"
TRUTH_VERSION = 1
TRIAL_GAP_S = 5.0          # the markers' skin-drift clock: takes back to back this far apart (the session clock,
                           # its `started` and the glove's warm-up: `warmup.take_starts`)
DONNED_AT = _dt.datetime(2026, 1, 12, 9, 0, tzinfo=_dt.timezone.utc)   # the simulated glove's donning, lab clock


def truth_folder(folder) -> Path:
    """The ground-truth folder of a simulated session: `<folder>.truth` beside it."""
    p = Path(folder)
    return p.parent / (p.name + ".truth")


def session_plan(duration_scale: float = 1.0, validation_repeats: int = 2, held_poses: bool = False):
    """((name, kind, validation, duration_s), ...): every kind once, then the validation repeats, then (held_poses)
    the two held poses, then the closing static take `static_end` (with the first, it shows whether the
    glove's readings moved)."""
    plan = [(kind, kind, False, d * duration_scale) for kind, d in DEFAULT_DURATIONS.items()]
    for kind in ("flexion", "abad"):
        for r in range(1, int(validation_repeats) + 1):
            plan.append((f"{kind}_v{r}", kind, True, VALIDATION_DURATION * duration_scale))
    if held_poses:
        plan += [(kind, kind, False, d * duration_scale) for kind, d in HELD_DURATIONS.items()]
    plan.append(("static_end", "static", False, DEFAULT_DURATIONS["static"] * duration_scale))
    return tuple(plan)


# a re-donning session (glove only, about a minute), then its validation takes (the simulation's; a real one has none)
REDON_PLAN = (("static", "static", False, 5.0), ("flexion", "flexion", False, 12.0), ("abad", "abad", False, 10.0),
              ("thumb_circumduction", "thumb_circumduction", False, 12.0), ("fist", "fist", False, 4.0),
              ("grasp_cylinder", "grasp_cylinder", False, 4.0))
REDON_VALIDATION = (("flexion_v1", "flexion", True, VALIDATION_DURATION),
                    ("abad_v1", "abad", True, VALIDATION_DURATION))


@dataclass(frozen=True)
class SimulatedTrial:
    """One trial: markers (as recorded), glove (as recorded), true angles (frames, 27) deg, occlusion mask."""
    markers: MarkerData
    glove: GloveData
    true_angles_deg: np.ndarray
    occluded: np.ndarray
    movement: Movement
    label_swaps: tuple = ()        # handcal.devices.simulator.label_swaps.LabelSwap, made in `markers`


@dataclass(frozen=True)
class SimulationResult:
    session_folder: Path
    truth_folder: Path
    trials: tuple


def joint_centre_points(subject: VirtualSubject, q) -> np.ndarray:
    """(N, 21, 3) hand frame mm, `SPEC_LABELS` order: what a tracker's hand-model export gives, the joint
    centres themselves (MCPk, PIPk, DIPk the joints, TIPk the fingertip, CMC1, MCP1, IP1, TIP1 the thumb's)
    and CAP on the bone below its skin marker: no marker height, roll, slide or skin drift."""
    c = kin.joint_centres(subject, q)
    n = next(iter(c.values())).shape[0]
    out = np.empty((n, len(SPEC_LABELS), 3))
    digit = {"2": "index", "3": "middle", "4": "ring", "5": "little"}
    joint = {"MCP": 0, "PIP": 1, "DIP": 2, "TIP": 3}
    thumb = {"CMC1": 0, "MCP1": 1, "IP1": 2, "TIP1": 3}
    for k, lab in enumerate(SPEC_LABELS):
        if lab == "CAP":
            mk = subject.markers["CAP"]
            out[:, k] = np.asarray(mk.static) - np.array([0.0, 0.0, mk.height])
        elif lab in thumb:
            out[:, k] = c["thumb"][:, thumb[lab]]
        else:
            out[:, k] = c[digit[lab[-1]]][:, joint[lab[:-1]]]
    return out


def simulate_trial(subject: VirtualSubject, glove: GloveModel, kind: str, duration_s: float, seed: int,
                   rng: np.random.Generator, occlusion: float = 0.02, t_session: float = 0.0,
                   name: str = "", *, joint_centres: bool = False, label_swaps: float = 0.0,
                   skin=None, t_glove: float | None = None) -> SimulatedTrial:
    """Markers at 60 Hz (lab, mirrored for a left hand) and glove counts of one trial. joint_centres: the
    points are the exact joint centres (`joint_centre_points`) instead of skin markers. label_swaps: about
    this many labelling errors in the take (`label_swaps.draw_swaps`, from a generator of their own).
    skin: a `skin_model.SkinMotion` (its tracker noise and extra skin motion), None: the nominal level.
    t_session: the trial's start on the skin drift's clock; t_glove: on the glove's warm-up clock, s since
    donning (default t_session)."""
    move = Movement(kind, duration_s, seed, subject)
    t = frame_times(duration_s)
    q = move.angles(t)
    hand = joint_centre_points(subject, q) if joint_centres else kin.markers_hand(subject, q, t_session + t)
    if skin is not None and not joint_centres:
        hand = skin.apply(hand, q, t_session + t, subject)
    R, p = move.pose(t)
    lab = kin.to_lab(hand, R, p)
    if subject.side == "left":
        lab = kin.mirror_lab(lab)
    measured, mask = sample_markers(lab, rng, occlusion, labels=SPEC_LABELS,
                                    noise_mm=skin.noise_mm if skin is not None else NOISE_MM)
    swaps = ()
    if label_swaps > 0:
        from handcal.devices.simulator.label_swaps import apply_swaps, draw_swaps

        swaps = draw_swaps(measured.shape[0], RATE_HZ, np.random.default_rng([int(seed), 4711]), label_swaps)
        measured = apply_swaps(measured, SPEC_LABELS, swaps)
    markers = MarkerData(SPEC_LABELS, measured, RATE_HZ, source=f"{name or kind}.c3d")
    tg = glove.sample_times(duration_s, rng)
    t_warm = t_session if t_glove is None else t_glove
    counts, _ = glove.raw(kin.spec_angles(move.angles(tg - glove.lag_s)), rng, t_session=t_warm + tg)
    gdata = GloveData(tg, SENSORS_5DT14, counts.astype(float), source=f"{name or kind}.glove.csv")
    return SimulatedTrial(markers, gdata, kin.spec_angles(q), mask, move, swaps)


def angles_csv_text(time_s, angles_deg) -> str:
    """`time_s,<ANGLE_COLUMNS>` CSV of true angles (deg)."""
    lines = [",".join(("time_s",) + ANGLE_COLUMNS)]
    body = np.column_stack([time_s, angles_deg])
    fmt = ",".join(["%.4f"] + ["%.3f"] * len(ANGLE_COLUMNS))
    lines.extend(fmt % tuple(row) for row in body)
    return "\n".join(lines) + "\n"


def geometry_json(subject: VirtualSubject, glove: GloveModel, trials: dict, settings: dict) -> dict:
    centres = subject.static_centres()
    lengths = {f: {"proximal": g["lengths"][0], "middle": g["lengths"][1], "distal": g["lengths"][2]}
               for f, g in subject.fingers.items()}
    tl = subject.thumb["lengths"]
    lengths["thumb"] = {"metacarpal": tl[0], "proximal": tl[1], "distal": tl[2]}
    static = kin.markers_hand(subject, np.zeros((1, kin.N_DOF)))[0]
    return {
        "format": TRUTH_FORMAT, "version": TRUTH_VERSION,
        "hand_frame": "origin W (wrist, bone-centre depth), x distal along metacarpal 3, y radial, "
                      "z dorsal = normal of the static CAP/MCP2/MCP5 marker plane; right hand (left hands "
                      "are simulated as right hands with lab x mirrored); mm",
        "side": subject.side,
        "joint_centres": centres,
        "segment_lengths_mm": {d: {k: float(v) for k, v in s.items()} for d, s in lengths.items()},
        "marker_heights_mm": {lab: subject.markers[lab].height for lab in SPEC_LABELS},
        "static_markers_hand_frame": {lab: static[i].tolist() for i, lab in enumerate(SPEC_LABELS)},
        "lag_s": glove.lag_s,
        "glove_offsets": {s: float(v) for s, v in zip(SENSORS_5DT14, glove.offset)},
        "glove_raw_at_zero": {s: float(v) for s, v in zip(SENSORS_5DT14, glove.raw_at_zero())},
        "dip_pip_coupling": dict(subject.coupling),
        "glove": glove.to_json(),
        "warmup": glove.warmup.to_json() if glove.warmup is not None else None,
        "subject": subject.to_json(),
        "trials": trials,
        "settings": settings,
    }


def simulate_session(folder, seed: int = 0, subject: VirtualSubject | None = None, occlusion: float = 0.02,
                     duration_scale: float = 1.0, validation_repeats: int = 2, donning_seed: int | None = None,
                     *, overwrite: bool = False, joint_centres: bool = False, plan=None, coupling=None,
                     label_swaps: float = 0.0, skin: str = "nominal", drift: float | None = None,
                     drift_tau_s: float | None = None, glove: GloveModel | None = None, glove_only: bool = False,
                     held_poses: bool = False, calibration: str | None = None) -> SimulationResult:
    """Write a complete simulated session into `folder` and its truth into `<folder>.truth`.

    Every trial kind once (the static first), plus `validation_repeats` repetitions of `flexion` and
    `abad` marked validation. duration_scale 1.0 gives about 3 minutes of recording.
    Refuses a folder that already holds a session.json unless overwrite=True. joint_centres: the marker
    files hold the exact joint centres (a tracker's hand-model export; session.json says
    `tracker.markers_are: joint_centres`).
    plan: ((name, kind, validation, duration_s), ...) recorded instead of ``session_plan(duration_scale,
    validation_repeats)`` (names unique, the static first; duration_scale still multiplies its durations).
    coupling: the subject's DIP-PIP coupling when no `subject` is given (VirtualSubject's `coupling`;
    default: drawn over the wide range).
    label_swaps: about this many labelling errors per take (neighbouring finger markers trading labels,
    `label_swaps.py`); the truth lists them per trial.
    skin: 'nominal' or 'noisy' (`skin_model.py`: tracker noise 0.1-0.3 mm, markers sliding across their
    joints and drifting 0.5-1.5 mm); the truth records what was drawn.
    drift: the glove's warm-up drift, largest sensor's move in counts (0: none; None: drawn over the range
    gloves span, `warmup.WarmupDrift`); drift_tau_s: its settling time constant (None: drawn, 2-10 min).
    glove: the GloveModel worn (default: GloveModel(seed, donning_seed), the first donning; `donning.redon_glove`
    gives a later one). glove_only: no marker files (a re-donning session); the truth is still written.
    held_poses: the default plan has `fist` and `grasp_cylinder` (50 mm) before `static_end`. calibration: session.json's
    `calibration` (the earlier calibration a re-donning session re-dons).
    """
    from handcal.devices.simulator.skin_model import SkinMotion

    from handcal.devices.files.c3d_io import write_c3d
    from handcal.devices.files.glove_csv import write_glove_csv
    from handcal.core.records import GloveInfo, Session, Subject, TrackerInfo, Trial
    from handcal.devices.files.session_io import save_session

    folder = Path(folder)
    truth = truth_folder(folder)
    if (folder / "session.json").exists() and not overwrite:
        raise InputError(f"{folder}", "already holds a session (session.json); choose a new folder")
    if not (0.0 <= occlusion < 0.5):
        raise InputError("occlusion", f"{occlusion!r} (expected a fraction 0 - 0.5)")
    if not (duration_scale > 0):
        raise InputError("duration_scale", f"{duration_scale!r} (expected a positive number)")
    if subject is not None and coupling is not None:
        raise ValueError("simulate_session: give the coupling to the VirtualSubject, not beside it")
    subject = subject if subject is not None else VirtualSubject(seed, coupling=coupling)
    skin_motion = SkinMotion(skin, seed)
    if glove is None:
        don = seed if donning_seed is None else donning_seed
        glove = GloveModel(seed, don, warmup=WarmupDrift(seed, don, drift, drift_tau_s))
    folder.mkdir(parents=True, exist_ok=True)
    truth.mkdir(parents=True, exist_ok=True)
    trials, truth_trials = [], {}
    if plan is None:
        plan = session_plan(duration_scale, validation_repeats, held_poses)
    else:
        plan = tuple((str(n), str(k), bool(v), float(d) * duration_scale) for n, k, v, d in plan)
        if len({n for n, *_ in plan}) != len(plan):
            raise InputError("plan", "trial names repeat (expected each name once)")
    starts = take_starts([d for *_, d in plan], seed)
    # the markers' skin drift (a stationary process) keeps its former clock, the takes back to back
    # TRIAL_GAP_S apart, so the marker side of a simulated session is as it was before the session clock
    skin_clock = np.concatenate([[0.0], np.cumsum([d + TRIAL_GAP_S for *_, d in plan][:-1])])
    for k, (name, kind, validation, duration) in enumerate(plan):
        t_session = float(starts[k])
        donning = int(glove.donning)       # a later donning (`donning.redon_glove`): other takes
        rng = np.random.default_rng([int(seed), k, 3301] + ([donning] if donning > 1 else []))
        move_seed = int(seed) * 1000 + k + (100 * donning if donning > 1 else 0)
        tr = simulate_trial(subject, glove, kind, duration, move_seed, rng, occlusion, float(skin_clock[k]), name,
                            joint_centres=joint_centres, label_swaps=label_swaps, skin=skin_motion,
                            t_glove=t_session)
        if not glove_only:
            write_c3d(folder / f"{name}.c3d", tr.markers)
        write_glove_csv(folder / f"{name}.glove.csv", tr.glove)
        atomic_write_text(truth / f"{name}.angles.csv", angles_csv_text(tr.markers.time_s, tr.true_angles_deg))
        started = (DONNED_AT + _dt.timedelta(seconds=round(t_session, 3))).isoformat(timespec="milliseconds")
        trials.append(Trial(name, kind, None if glove_only else f"{name}.c3d", f"{name}.glove.csv", validation,
                            started=started, object_mm=50.0 if kind == "grasp_cylinder" else None))
        truth_trials[name] = {"kind": kind, "validation": validation, "duration_s": duration,
                              "movement_seed": move_seed, "session_clock_start_s": t_session,
                              "frames": tr.markers.n_frames, "glove_samples": tr.glove.n_samples,
                              "occluded_fraction": float(tr.occluded.mean()),
                              "label_swaps": [sw.to_json(RATE_HZ) for sw in tr.label_swaps]}
    session = Session(
        subject=Subject(id=f"SIM{int(seed):03d}" if seed >= 0 else "SIM", side=subject.side,
                        hand_length_mm=subject.hand_length_mm, palm_width_mm=subject.palm_width_mm),
        glove=GloveInfo(model=MODEL_14, serial=f"SIMULATED-{int(seed)}", sensors=SENSORS_5DT14),
        tracker=TrackerInfo(model="simulated optical tracker", rate_hz=RATE_HZ,
                            markers_are="joint_centres" if joint_centres else None),
        trials=tuple(trials),
        extra={"simulated": {"simulator": "devices.simulator", "truth": truth.name}},
        calibration=calibration,
    )
    settings = {"seed": int(seed), "donning_seed": glove.donning_seed, "occlusion": occlusion,
                "duration_scale": duration_scale, "validation_repeats": int(validation_repeats),
                "markers_are": "joint_centres" if joint_centres else "skin", "label_swaps": float(label_swaps),
                "skin": skin_motion.to_json(), "glove_only": bool(glove_only)}
    if glove.changes:
        settings["donning_changes"] = glove.changes
    atomic_write_text(truth / "geometry.json",
                       json.dumps(geometry_json(subject, glove, truth_trials, settings), indent=1))
    save_session(folder, session)
    return SimulationResult(folder, truth, tuple(trials))
