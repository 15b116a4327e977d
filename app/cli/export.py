"""`handcal export CALIBRATION --opensim DIR [--session SESSION] [--angles ANGLES.csv …]` (`docs/study.md`).

Writes, all or nothing (`handcal.core.atomic.publish_files`):
- `DIR/<subject>.osim`: the personalised hand model (`handcal.calibration.output.opensim_model`); with --session, the hand
  joint's default pose is where the hand was in the session's static trial, so the model opens on its markers;
- `DIR/<trial>.trc`: each trial of SESSION with markers, the spec's labels only (`docs/markers.md`), mm, lab
  axes as recorded, only its window;
- `DIR/<name>.mot`: each angle CSV (`handcal angles`, `handcal apply`): the columns that are model
  coordinates, in degrees (`inDegrees=yes`), on the CSV's own times.
Bad input (a calibration without `static_markers`, a session of another subject, a CSV that is no angle
table): one line, exit 2, nothing written.
"""
from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np

from handcal.core.errors import InputError
from handcal.hand_model.marker_labels import DORSUM_LABELS, SPEC_LABELS


def _file_name(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", str(text)).strip("._") or "subject"


def model_inputs(calibration) -> tuple[object, dict]:
    """(HandModel, static marker positions {label: (3,) mm | None}) of a loaded calibration; InputError for a
    file made before the calibration kept where the markers sat."""
    from handcal.hand_model import HandModel

    where = getattr(calibration, "source", "calibration")
    sm = calibration.get("static_markers")
    if not sm:
        raise InputError(where, "$.static_markers: missing (expected where this subject's markers sat in the "
                                "static trial; the file was made by an older handcal): run handcal process on "
                                "the session again to export its model")
    try:
        model = HandModel.from_dict(calibration["hand_model"])
    except ValueError as exc:
        raise InputError(where, f"$.hand_model: {exc}") from None
    positions = {lab: (None if p is None else np.asarray(p, float)) for lab, p in sm["positions"].items()}
    if sum(positions.get(lab) is not None for lab in DORSUM_LABELS) < 3:
        raise InputError(where, "$.static_markers.positions: fewer than three of CAP, MCP2-MCP5 (expected the "
                                "markers that carry the hand)")
    return model, positions


def static_hand_pose(session, model, positions, markers) -> tuple[np.ndarray, np.ndarray] | None:
    """(R (3,3), t (3,) mm): the hand frame of the (mirrored, for a left hand) model in the lab during the
    session's first static trial, from its dorsum markers; None without one."""
    from handcal.hand_model.geometry import kabsch

    static = [t for t in session.of_kind("static", validation=False) if t.name in markers]
    if not static:
        return None
    m = markers[static[0].name]
    labs = [lab for lab in DORSUM_LABELS if positions.get(lab) is not None and lab in m.labels]
    if len(labs) < 3:
        return None
    lab_pts = np.nanmedian(np.stack([m.get(lab) for lab in labs], axis=1), axis=0)
    ok = np.isfinite(lab_pts).all(axis=1)
    if ok.sum() < 3:
        return None
    mirror = np.array([1.0, model.mirror, 1.0])
    hand_pts = np.stack([positions[lab] * mirror for lab in labs])
    R, t = kabsch(lab_pts[ok], hand_pts[ok][None])      # lab = R hand + t
    return R[0], t[0]


def export_command(calibration_path, out_dir, session_path=None, angle_csvs=()) -> int:
    from handcal.calibration.angles.angle_table import AngleTable
    from handcal.calibration.output.calibration_file import load_calibration
    from handcal.calibration.output.opensim_model import osim_spec, osim_xml
    from handcal.core.atomic import publish_files
    from handcal.devices.files.mot import mot_text
    from handcal.devices.files.trc import write_trc

    cal = load_calibration(calibration_path)
    model, positions = model_inputs(cal)
    subject = cal["subject"]["id"]
    writers, notes, pose = {}, [], None
    if session_path is not None:
        from handcal.devices.files.session_io import load_session, load_trial_markers

        session = load_session(session_path)
        if session.subject.id != subject:
            raise InputError(Path(session_path) / "session.json", f"subject.id {session.subject.id!r} (expected "
                             f"{subject!r}, the subject of {calibration_path})")
        markers = {t.name: load_trial_markers(session, t) for t in session.trials if t.markers}
        pose = static_hand_pose(session, model, positions, markers)
        for name, m in markers.items():
            keep = [lab for lab in SPEC_LABELS if lab in m.labels]
            if not keep:
                raise InputError(f"{session_path}: trial {name!r}", "none of the spec's marker labels "
                                 "(docs/markers.md; map the file's labels in session.json's labels)")
            writers[f"{_file_name(name)}.trc"] = lambda p, m=m.subset(keep): write_trc(p, m)
    sm = cal["static_markers"]
    skin = {lab: (v["roll"], v["slide_mm_per_rad"]) for lab, v in (sm.get("skin") or {}).items()}
    spec = osim_spec(model, positions, _file_name(subject), pose, static_centres=sm.get("joint_centres"), skin=skin)
    coords = set(spec.coordinate_names)
    for csv in angle_csvs:
        table = AngleTable.read_csv(csv)
        cols = [c for c in table.columns if c in coords]
        if not cols:
            raise InputError(csv, "no column is a joint angle of the model (expected an angle CSV of "
                                  "handcal angles or handcal apply: time_s,<angle>,...)")
        left = [c for c in table.columns if c not in coords]
        if left:
            notes.append(f"{Path(csv).name}: {', '.join(left)} left out of the .mot (not model coordinates)")
        stem = Path(csv).name[:-4] if Path(csv).name.lower().endswith(".csv") else Path(csv).name
        text = mot_text(table.time_s, cols, table.values[:, [table.columns.index(c) for c in cols]], True, stem)
        writers[f"{_file_name(stem)}.mot"] = lambda p, text=text: p.write_text(text, encoding="utf-8")
    model_file = f"{_file_name(subject)}.osim"
    xml = osim_xml(spec, f"handcal personalised hand model of subject {subject} ({cal['subject']['side']} hand), "
                         f"from {Path(calibration_path).name} made {cal.get('created', '')}")
    writers[model_file] = lambda p: p.write_text(xml, encoding="utf-8")
    written = publish_files(out_dir, writers)
    for line in list(spec.notes) + notes:
        print(f"handcal: note: {line}", file=sys.stderr)
    n_trc = sum(p.suffix == ".trc" for p in written)
    n_mot = sum(p.suffix == ".mot" for p in written)
    print(f"wrote {Path(out_dir) / model_file} ({len(spec.bodies)} bodies, {len(spec.coordinate_names)} "
          f"coordinates, {len(spec.markers)} markers), {n_trc} .trc and {n_mot} .mot file(s) in {out_dir}")
    return 0
