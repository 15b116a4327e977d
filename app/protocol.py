"""The wizard's recording protocol: the paper's predefined movements (section 2.3 and 3), in order.

Each step is one trial of `docs/session-files.md`. The validation repetitions of `flexion` and `abad`
are kept out of every fit (`validation: true`) and only used to report accuracy (Tables 3-4,
Figs. 7-9). Durations are seconds of subject time; the simulator's speed factor shortens them.
"""
from __future__ import annotations

from dataclasses import dataclass

from handcal.calibration.vocabulary import MOVEMENT_SHORT, TAKE_NAMES, TAKE_SHORT
# the paper's reduced set for inverse kinematics (section 2.4 and 4; docs/markers.md): dorsum, one marker
# above each DIP joint, three on the thumb
from handcal.hand_model.marker_labels import REDUCED_LABELS as IK_MARKERS
from handcal.hand_model.marker_labels import SPEC_LABELS as FULL_MARKERS

MARKER_SETS = {"reference": FULL_MARKERS, "ik": IK_MARKERS}


@dataclass(frozen=True)
class Step:
    """One recording page: trial name/kind, whether it is a validation trial, what to tell the subject."""

    name: str
    kind: str
    title: str
    instructions: str
    duration_s: float
    validation: bool = False
    short: str = ""
    optional: bool = False       # the wizard may go on without a take of it (the held poses)


_TEXT = {
    "static": ("Static pose",
               "Hand flat on the table, palm down. Fingers straight with their sides touching. "
               "Thumb spread fully away from the index finger, in the plane of the palm. "
               "Hold completely still for the whole recording.", 5.0),
    "mcp_fe": ("Knuckle bending (MCP)",
               "Keep the fingers straight at the middle and end joints. Bend all four fingers at the "
               "knuckles, down toward the palm and back up, slowly, several times, pausing now and then.",
               15.0),
    "pip_dip_fe": ("Middle and end finger joints (PIP, DIP)",
                   "Hold the knuckles bent at a fixed angle (about 45 degrees). Curl and uncurl the middle "
                   "and end joints of the fingers, slowly, several times.", 15.0),
    "thumb_mcp_ip_fe": ("Thumb: middle and end joints (MCP, IP)",
                        "Keep the base of the thumb still. Bend and straighten the thumb's middle and "
                        "end joints, slowly, several times.", 15.0),
    "thumb_circumduction": ("Thumb: circles at the base (CMC)",
                            "Keep the thumb straight. Draw wide circles with the whole thumb from its base, "
                            "in both directions, slowly.", 15.0),
    "abad": ("Spread the fingers (ab-ad)",
             "Fingers straight. Spread the fingers and the thumb apart as far as comfortable, then bring "
             "them together again. Repeat slowly, with pauses.", 15.0),
    "flexion": ("Open and close the hand",
                "Make a loose fist with thumb and fingers together, then open the hand fully again. "
                "Repeat slowly, at uneven speeds, with pauses.", 15.0),
    # held poses (optional): anchors of a later re-donning without markers (docs/redon.md)
    "fist": ("Held pose: a tight fist (optional)",
             "Optional; recommended when the subject will wear the glove again later without markers. Make a "
             "tight fist, the thumb across the middle segments of the index and middle fingers, and hold it "
             "completely still for the whole recording.", 5.0),
    "grasp_cylinder": ("Held pose: hold a bottle (optional)",
                       "Optional; recommended with the fist. Hold a 50-mm bottle (or any cylinder of that "
                       "diameter) with the whole hand, thumb around it, and keep completely still.", 5.0),
}


_VALID_SHORT = {"flexion": "open/close", "abad": "spread"}


def make_protocol(validation_repeats: int = 2, duration_scale: float = 1.0,
                  held_poses: bool = False) -> tuple[Step, ...]:
    """static, the five calibration movements, flexion, (held_poses: the optional fist and bottle grasp), then
    `validation_repeats` of flexion and abad, then the closing static take `static_end` (with the first, it
    shows whether the glove's readings moved).

    duration_scale multiplies every suggested duration (tests use < 1 to keep the data small)."""
    steps = []
    kinds = ("static", "mcp_fe", "pip_dip_fe", "thumb_mcp_ip_fe", "thumb_circumduction", "abad", "flexion")
    for kind in kinds + (("fist", "grasp_cylinder") if held_poses else ()):
        title, text, dur = _TEXT[kind]
        steps.append(Step(kind, kind, title, text, dur * duration_scale, short=MOVEMENT_SHORT[kind],
                          optional=kind in ("fist", "grasp_cylinder")))
    for i in range(1, validation_repeats + 1):
        for kind in ("flexion", "abad"):
            title, text, dur = _TEXT[kind]
            steps.append(Step(f"{kind}_v{i}", kind, f"Validation {i}: {title.lower()}",
                              "Validation recording, used only to measure the accuracy of the glove. " + text,
                              dur * duration_scale, validation=True, short=f"Valid. {i}: {_VALID_SHORT[kind]}"))
    title, text, dur = _TEXT["static"]
    steps.append(Step("static_end", "static", TAKE_NAMES["static_end"],
                      "The first pose again (has the glove moved as it warmed?). " + text.replace(
                          " for the whole recording", ""),
                      dur * duration_scale, short=TAKE_SHORT["static_end"]))
    return tuple(steps)


def held_poses_chosen(session) -> bool | None:
    """Whether a session's protocol had the held poses, as the wizard kept it (session.json
    extra.wizard.held_poses), or True when it has a take of one; None when the session does not say."""
    from collections.abc import Mapping
    from handcal.core.trial_kinds import HELD_KINDS
    if any(t.kind in HELD_KINDS for t in session.trials):
        return True
    wizard = session.extra.get("wizard") if isinstance(session.extra, Mapping) else None
    value = wizard.get("held_poses") if isinstance(wizard, Mapping) else None
    return value if isinstance(value, bool) else None
