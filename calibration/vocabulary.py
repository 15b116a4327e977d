"""Plain names for everything the operator reads: angles, glove sensors, movements (one home for all).

Messages, the quality gate, the review verdict, the report and the wizard's pages take their words from
here; the code names (`index_pip_fe`, `thumb_near`, `mcp_fe`) stay in files and code.

    angle_name("index_mcp_fe") -> "Index knuckle (MCP) flexion"      angle_short(...) -> "Index MCP"
    sensor_name("index_near") -> "Index knuckle sensor"               sensor_short(...) -> "Index MCP sensor"
    movement_name("mcp_fe") -> "Knuckle bending (MCP)"
    MOVEMENT_ANGLES[kind]: the angles a movement exercises (what its live plots show, joint by joint)
    ANGLE_SENSOR[column]: the 5DT sensor that measures an angle (None: no sensor, e.g. the DIPs)
"""
from __future__ import annotations

from handcal.devices.glove_5dt import SENSOR_TARGET, SENSORS_5DT14
from handcal.hand_model.angles import ANGLE_COLUMNS, RELATIVE_ABAD
from handcal.hand_model.digits import FINGERS

DIGIT_NAMES = {"thumb": "Thumb", "index": "Index", "middle": "Middle", "ring": "Ring", "little": "Little"}
_JOINT_DIGIT = {**DIGIT_NAMES, "middle": "Middle finger"}     # "Middle finger middle joint", not "Middle middle"
# finger joints: (plain joint, clinical abbreviation)
_FINGER_JOINTS = {"mcp": ("knuckle", "MCP"), "pip": ("middle joint", "PIP"), "dip": ("end joint", "DIP")}
_THUMB_JOINTS = {"cmc": ("base", "CMC"), "mcp": ("middle joint", "MCP"), "ip": ("end joint", "IP")}
_MOTION = {"fe": "flexion", "abad": "ab-/adduction"}


def _angle_names() -> tuple[dict, dict]:
    full, short = {}, {}
    for f in FINGERS:
        d, dj = DIGIT_NAMES[f], _JOINT_DIGIT[f]
        for j, (plain, abbr) in _FINGER_JOINTS.items():
            full[f"{f}_{j}_fe"] = f"{dj} {plain} ({abbr}) flexion"
            short[f"{f}_{j}_fe"] = f"{d} {abbr}"
        full[f"{f}_mcp_abad"] = f"{dj} knuckle (MCP) ab-/adduction"
        short[f"{f}_mcp_abad"] = f"{d} MCP ab-ad"
    for j, (plain, abbr) in _THUMB_JOINTS.items():
        for m in ("fe", "abad") if j == "cmc" else ("fe",):
            full[f"thumb_{j}_{m}"] = f"Thumb {plain} ({abbr}) {_MOTION[m]}"
            short[f"thumb_{j}_{m}"] = f"Thumb {abbr}" + (" ab-ad" if m == "abad" else "")
    for col in RELATIVE_ABAD:
        a, b = col.split("_")[:2]
        full[col] = f"{DIGIT_NAMES[a]}–{b} spread"
        short[col] = f"{DIGIT_NAMES[a]}–{b} spread"
    return full, short


ANGLE_NAMES, ANGLE_SHORT = _angle_names()

_SENSOR_WHAT = {"near": ("knuckle", "MCP"), "far": ("middle-joint", "PIP")}
_THUMB_SENSORS = {"thumb_near": ("Thumb base sensor", "Thumb CMC sensor"),
                  "thumb_far": ("Thumb end-joint sensor", "Thumb IP sensor"),
                  "thumb_index": ("Thumb–index spread sensor", "Thumb–index spread sensor")}


def _sensor_names() -> tuple[dict, dict]:
    full, short = {}, {}
    for s in SENSORS_5DT14:
        if s in _THUMB_SENSORS:
            full[s], short[s] = _THUMB_SENSORS[s]
            continue
        a, b = s.split("_")
        if b in _SENSOR_WHAT:
            plain, abbr = _SENSOR_WHAT[b]
            full[s] = f"{_JOINT_DIGIT[a]} {plain} sensor"
            short[s] = f"{DIGIT_NAMES[a]} {abbr} sensor"
        else:
            full[s] = short[s] = f"{DIGIT_NAMES[a]}–{b} spread sensor"
    return full, short


SENSOR_NAMES, SENSOR_SHORT = _sensor_names()
ANGLE_SENSOR = {c: next((s for s, a in SENSOR_TARGET.items() if a == c), None) for c in ANGLE_COLUMNS}

MOVEMENT_NAMES = {
    "static": "Static pose",
    "mcp_fe": "Knuckle bending (MCP)",
    "pip_dip_fe": "Middle and end finger joints (PIP, DIP)",
    "thumb_mcp_ip_fe": "Thumb: middle and end joints (MCP, IP)",
    "thumb_circumduction": "Thumb: circles at the base (CMC)",
    "abad": "Spread the fingers (ab-ad)",
    "flexion": "Open and close the hand",
    "fist": "Hold a tight fist",
    "grasp_cylinder": "Hold a cylinder (a bottle)",
}
# the wizard's step list: each movement's short name
MOVEMENT_SHORT = {"static": "Static pose", "mcp_fe": "Knuckles (MCP)", "pip_dip_fe": "PIP and DIP",
                  "thumb_mcp_ip_fe": "Thumb MCP and IP", "thumb_circumduction": "Thumb circles",
                  "abad": "Spread fingers", "flexion": "Open/close hand", "fist": "Fist (optional)",
                  "grasp_cylinder": "Bottle (optional)"}
# takes named otherwise than by their kind (the protocol's closing static take, `docs/drift.md`)
TAKE_NAMES = {"static_end": "Static pose again (end of the session)"}
TAKE_SHORT = {"static_end": "Static (end)"}
MOVEMENT_ANGLES = {
    "static": (),
    "mcp_fe": tuple(f"{f}_mcp_fe" for f in FINGERS),
    "pip_dip_fe": tuple(f"{f}_{j}_fe" for f in FINGERS for j in ("pip", "dip")),
    "thumb_mcp_ip_fe": ("thumb_mcp_fe", "thumb_ip_fe"),
    "thumb_circumduction": ("thumb_cmc_fe", "thumb_cmc_abad"),
    "abad": tuple(f"{f}_mcp_abad" for f in FINGERS) + RELATIVE_ABAD + ("thumb_cmc_abad",),
    "flexion": tuple(f"{f}_{j}_fe" for f in FINGERS for j in ("mcp", "pip")) + (
        "thumb_cmc_fe", "thumb_mcp_fe", "thumb_ip_fe"),
    "fist": (),
    "grasp_cylinder": (),
}


METHOD_NAMES = {"reference": "reference angles", "ik": "IK angles", "live": "live angles", "best": "best angles"}
# what the glove was validated against, in the words the report, the CLI and Review use
VALIDATOR_WORDS = {"reference": "the reference angles (the paper's method, three markers per joint)",
                   "best": "the best angles the session supports (the fingers' MCP, PIP and DIP flexion and the "
                           "thumb's IP refitted over each take with the markers' skin drift, the fingers' with the "
                           "subject's DIP-PIP coupling; every other angle the reference method's)"}
# where the glove sensors' curves took their zero from (`ProcessOptions.glove_zero`, the calibration file's
# `glove_zero`; `glove.fit.pinned_to_zero`), in the words the report and the CLI's summary use
WEIGHTED_MEAN_WORDS = ("a weighted mean of the glove's own counts in the static takes and the target angles' zero, "
                       "each weighted by how well the session measures it")
GLOVE_ZERO_WORDS = {"weighted": f"{WEIGHTED_MEAN_WORDS}; the finger spread sensors keep the target's",
                    "static": "the glove's own counts in the static takes; the finger spread sensors keep the "
                              "target's",
                    "target": "the target angles' zero, as the curves were fitted to them"}
# where a standard deviation could not be computed: NO_SD in a table's cell (its n, or the table, says why),
# NO_SD_ONE where the reason is not beside it (the report's verdict, Review's detail): n = 1, one value
NO_SD = "no SD"
NO_SD_ONE = "no SD (one validation sample)"
GLOVE_ZERO_LINE = "glove zero: "     # how the summary's line on the glove's zero begins (`handcal process`, the wizard)
MODEL_NAMES = {"loglinear": "the paper's log-linear curve (Eq. 10)", "spline": "a monotone spline",
               "crosstalk": "the paper's curve with a correction from the neighbouring sensors"}
# The sign of every validation error the operator reads (report, Review, the paper's Tables 3 and 4): one
# convention, the paper's Delta = reference - estimate.
ERROR_AXIS = "reference \u2212 glove"
SIGN_CONVENTION = ("Error = reference \u2212 glove, as the paper's \u0394 in Tables 3 and 4: negative where "
                   "the glove reads high, positive where it reads low.")


def bias_words(mean_error_deg: float) -> str:
    """'reads 11.7° high' for a mean error (reference - glove) of -11.7°; '' when not finite or when it
    rounds to 0.0° (no "reads 0.0° high")."""
    import math
    if mean_error_deg is None or not math.isfinite(mean_error_deg) or f"{abs(mean_error_deg):.1f}" == "0.0":
        return ""
    return f"reads {abs(mean_error_deg):.1f}\u00b0 {'low' if mean_error_deg > 0 else 'high'}"


def validator_words(method: str) -> str:
    """What validation figures are against, in words ("best" -> "the best angles the session supports (...)")."""
    return VALIDATOR_WORDS.get(method, METHOD_NAMES.get(method, method))


def error_axis(method: str) -> str:
    """The error's sign in words for a validator: ERROR_AXIS for the reference, "best − glove" for best."""
    return ERROR_AXIS if method == "reference" else f"{method} − glove"


def sign_convention(method: str) -> str:
    """SIGN_CONVENTION for the reference; for another validator the same sign with its name."""
    if method == "reference":
        return SIGN_CONVENTION
    return (f"Error = {method} \u2212 glove (the sign of the paper's \u0394 = reference \u2212 glove in Tables 3 "
            "and 4): negative where the glove reads high, positive where it reads low.")


def counts_words(n: float) -> str:
    """"1 count", "4 counts": a number of glove counts, rounded to a whole count, in words."""
    whole = f"{n:.0f}"
    return f"{whole} count" + ("" if whole in ("1", "-1") else "s")


def model_name(kind: str) -> str:
    """Plain name of a glove model type ("loglinear" -> "the paper's log-linear curve (Eq. 10)")."""
    return MODEL_NAMES.get(kind, kind)


def glove_zero_option(source: str | None) -> str:
    """The command line's option that chose a zero source, as the words give it: "(--glove-zero static)"; ''
    for None (not recorded)."""
    return "" if source is None else f"(--glove-zero {source})"


def glove_zero_words(source: str | None, option: bool = True, calibrated_against: dict | None = None) -> str:
    """Where the glove's zero came from, with the command line's option that chose it: "the glove's own counts
    in the static takes; ... (--glove-zero static)"; `option=False` (the wizard: it has no such choice; the report,
    which sets the option apart so it does not wrap) the words alone; None (a calibration file made before it was
    recorded): "not recorded". calibrated_against ({digit group: angle method}, the calibration's): under
    "weighted" a group calibrated against other angles than the reference has no measured zero error to weigh, so
    its sensors take the glove's own counts whole (`pipeline._target_zero_se`); the words say so per group."""
    if source is None:
        return "not recorded (a calibration file made before handcal recorded it)"
    words = GLOVE_ZERO_WORDS.get(source, source)
    other = {g: m for g, m in (calibrated_against or {}).items() if m != "reference"}
    if source == "weighted" and other:
        parts = [f"the {'finger' if g == 'fingers' else g} sensors (calibrated against the {method_name(m)}, whose "
                 "zero's error the session does not measure): the glove's own counts in the static takes"
                 if m != "reference" else
                 f"the {'finger' if g == 'fingers' else g} sensors: {WEIGHTED_MEAN_WORDS}"
                 for g, m in calibrated_against.items()]
        words = "; ".join(parts) + "; the finger spread sensors keep the target's"
    return f"{words} {glove_zero_option(source)}" if option else words


def method_name(method: str) -> str:
    """Plain name of an angle method ("ik" -> "IK angles")."""
    return METHOD_NAMES.get(method, method)


def angle_name(column: str) -> str:
    """Plain name of an angle column of docs/angles.md (the column itself if unknown)."""
    return ANGLE_NAMES.get(column, column)


def angle_short(column: str) -> str:
    return ANGLE_SHORT.get(column, column)


def sensor_name(sensor: str) -> str:
    """Plain name of a 5DT sensor (the code name itself if unknown)."""
    return SENSOR_NAMES.get(sensor, sensor)


def sensor_short(sensor: str) -> str:
    return SENSOR_SHORT.get(sensor, sensor)


def movement_name(kind: str) -> str:
    """Plain name of a trial kind (the movement the subject makes)."""
    return MOVEMENT_NAMES.get(kind, kind)


def take_name(name: str, short: bool = False) -> str:
    """A take's plain name: its movement's ('abad' -> 'Spread the fingers (ab-ad)'; short: the step list's,
    'Spread fingers'), a redo with its number ('mcp_fe_2' -> 'Knuckle bending (MCP), take 2'), any other as
    `plain_words` says it."""
    import re

    names = {**MOVEMENT_SHORT, **TAKE_SHORT} if short else {**MOVEMENT_NAMES, **TAKE_NAMES}
    redo = re.fullmatch(r"([a-z_]+?)_(\d+)", name)
    if name in names:
        return names[name]
    if redo and redo.group(1) in names:
        return f"{names[redo.group(1)]}, take {redo.group(2)}"
    return plain_words(name)


def join_names(names) -> str:
    """'a', 'a and b', 'a, b and c'."""
    names = list(names)
    if len(names) <= 1:
        return "".join(names)
    return ", ".join(names[:-1]) + " and " + names[-1]


def plain_words(text: str) -> str:
    """A message with the code names in it replaced by plain ones, for the operator's eyes: angle columns by
    their short names ("index_dip_fe" -> "Index DIP"), sensors by theirs ("thumb_near" -> "Thumb CMC
    sensor"), movement kinds and take names by the movement ("flexion_v1" -> "Open and close the hand
    (validation 1)", "mcp_fe_2" -> "Knuckle bending (MCP), take 2"; a one-word take, "static", where a message
    or a grouped message's item starts). File names ("flexion.glove.csv") and
    words that are no code name are left as they are."""
    import re

    def repl(m):
        word, before, after = m.group(0), text[max(m.start() - 1, 0):m.start()], text[m.end():m.end() + 2]
        if before in ("/", "\\", ".") or (after[:1] == "." and after[1:2].isalnum()):
            return word                                # part of a file name or a path
        if word in ANGLE_SHORT:
            return ANGLE_SHORT[word]
        if word in SENSOR_SHORT:
            return SENSOR_SHORT[word]
        names = {**MOVEMENT_NAMES, **TAKE_NAMES}
        if word in names and "_" in word:
            return names[word]
        take = re.fullmatch(r"([a-z_]+?)_(v?)(\d+)", word)
        if take and take.group(1) in names:
            what = "validation" if take.group(2) else "take"
            sep = " (" if take.group(2) else ", "
            return f"{names[take.group(1)]}{sep}{what} {take.group(3)}{')' if take.group(2) else ''}"
        return word
    text = re.sub(r"\b[a-z][a-z0-9]*(?:_[a-z0-9]+)+\b", repl, text)
    # a one-word take name where a message (or a grouped one's item) starts: "static, reference angles: ..."
    bare = "|".join(k for k in MOVEMENT_NAMES if "_" not in k)
    return re.sub(rf"(^|; )({bare})(?=[,:] )", lambda m: m.group(1) + MOVEMENT_NAMES[m.group(2)], text)
