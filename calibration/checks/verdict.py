"""The review verdict of a processed session: per sensor green / amber / red, why, and what to redo.

    v = review_verdict(result)            # result: handcal.calibration.pipeline.ProcessResult
    v.sensors -> (SensorVerdict, ...)     in the glove's sensor order; v.colour: the worst of them
    v.redo -> RedoProposal | None         the take that feeds the worst sensor (its movement, in words)
    v.tables -> (ReviewTable, ...)        data quality, the paper's Tables 2, 3, 4, titled as in the paper
    v.summary                             one line for the operator: v.headline (the counts) and v.notes

Per sensor (degrees; validation differences are validator - glove over the validation takes, as Table 4; the
validator is the result's `validated_against`: the best angles the session supports by default, whose own
error is a fraction of the reference's (docs/glove-calibration.md, "Validation"), else the reference as the
calibration file carries it):
- green: validation RMS <= GREEN_RMS_DEG (the paper's glove reached +-5 deg, Figs. 7-9) and |mean| <=
  MAX_BIAS_DEG, and no warning below;
- amber: RMS <= AMBER_RMS_DEG, or green figures with a warning: |mean| > MAX_BIAS_DEG (a constant offset),
  the curve used beyond its calibrated raw range (more than EXTRAPOLATED_SHARE of the validation samples
  beyond it by more than EXTRAPOLATED_RANGE of the range's width), a non-monotonic fit (the curve turns back
  by more than HOOK_DEG over the raw range the calibration and the validation used), or no validation take
  (accuracy unknown);
- red: RMS > AMBER_RMS_DEG, the sensor could not be calibrated, or its counts never moved in the calibration takes
  (their 1-99 % span, `plausibility.moved_span`, under `plausibility.STILL_COUNTS`, as the run's "never moved"
  warning: its reading is its curve's constant and its neighbours' terms; a spike does not make it move).
A glove whose readings moved as it warmed (the calibration's `glove_drift`, `handcal.calibration.glove.drift`) adds
its lines to the summary; a sensor that moved more than the calibration can absorb is amber at least.
Why these numbers: see docs/wizard.md, "Review verdict".
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handcal.calibration.checks.plausibility import STILL_COUNTS, moved_span
from handcal.calibration.checks.validator import validated_against
from handcal.calibration.vocabulary import (ANGLE_NAMES, DIGIT_NAMES, angle_name, counts_words, join_names, movement_name,
                                            sensor_name)
from handcal.core.errors import InputError
from handcal.devices.glove_5dt import SENSOR_TARGET
from handcal.hand_model.angles import ANGLE_COLUMNS

GREEN_RMS_DEG = 5.0          # the paper's glove accuracy (+-5 deg)
AMBER_RMS_DEG = 8.0          # about the paper's glove calibrated against IK angles (Table 4: up to 6 +- 5 deg)
MAX_BIAS_DEG = 2.5           # half the paper's band: a constant offset worth a look
EXTRAPOLATED_SHARE = 0.05
EXTRAPOLATED_RANGE = 0.10
HOOK_DEG = 2.0
COLOURS = ("green", "amber", "red")

# the calibration movement that exercises each sensor's angle most (the redo proposal)
_FEEDS = {"mcp_fe": "mcp_fe", "pip_fe": "pip_dip_fe", "abad": "abad"}
_THUMB_FEEDS = {"thumb_cmc_fe": "thumb_circumduction", "thumb_cmc_abad": "thumb_circumduction",
                "thumb_ip_fe": "thumb_mcp_ip_fe", "thumb_mcp_fe": "thumb_mcp_ip_fe"}


def feeding_movement(angle: str) -> str:
    """The trial kind whose movement calibrates this angle's sensor above all (never the static pose)."""
    if angle in _THUMB_FEEDS:
        return _THUMB_FEEDS[angle]
    for tail, kind in _FEEDS.items():
        if angle.endswith(tail):
            return kind
    return "flexion"


@dataclass(frozen=True)
class SensorVerdict:
    """One sensor: plain names, colour and reasons (plain words), validation figures (deg; NaN when there is
    no validation), the fitted model, the calibrated raw range and the validation's (counts), how much of
    the validation lay beyond the calibrated range (share of samples, counts), the fit's largest turn-back
    within its range (deg) and the movement (trial kind) to redo for it."""

    sensor: str
    name: str
    angle: str
    angle_name: str
    colour: str
    reasons: tuple
    rms_deg: float
    mean_deg: float
    sd_deg: float
    n: int
    model: str
    calibrated_range: tuple
    validation_range: tuple | None
    extrapolated_share: float
    extrapolated_by_counts: float
    hook_deg: float
    feeds_from: str
    validated_against: str = "reference"      # what rms/mean/sd are against (`validated_against`)

    @property
    def extrapolated(self) -> bool:
        width = max(self.calibrated_range[1] - self.calibrated_range[0], 1.0)
        return self.extrapolated_share > EXTRAPOLATED_SHARE and self.extrapolated_by_counts > EXTRAPOLATED_RANGE * width

    @property
    def monotonic(self) -> bool:
        return not (self.hook_deg > HOOK_DEG)

    @property
    def passed(self) -> bool:
        return self.colour == "green"


@dataclass(frozen=True)
class RedoProposal:
    """Redo this take (its step in the wizard: `kind`) for this sensor, and why (plain words)."""

    trial: str
    kind: str
    movement: str
    sensor: str
    reason: str


@dataclass(frozen=True)
class ReviewTable:
    """A table for the review page and the report: key (gaps, table2, table3, table4, table4_other), the tab's
    short title, the paper's caption, column headers and rows of cells (strings), plain row labels."""

    key: str
    tab: str
    title: str
    columns: tuple
    rows: tuple


@dataclass(frozen=True)
class LeftOutSensor:
    """A sensor the session lists as broken (`broken_sensors` of the calibration): not judged, no redo; `words`
    is what Review and the report say ("left out: broken (accepted at the glove check)"), `reason` the
    session's own text."""

    sensor: str
    name: str
    angle: str
    angle_name: str
    reason: str
    words: str

    @property
    def text(self) -> str:
        """The words and the session's reason: 'left out: broken (accepted at the glove check): flat at 1234 counts'."""
        from handcal.calibration.glove.fit import broken_reason

        return "left out: " + broken_reason(self.reason)


@dataclass(frozen=True)
class ReviewVerdict:
    """sensors: the judged sensors (SensorVerdict); left_out: the broken ones (LeftOutSensor), outside the
    colour, the counts and the redo."""
    sensors: tuple
    colour: str
    redo: RedoProposal | None
    tables: tuple
    summary: str
    skipped: tuple = ()
    left_out: tuple = ()
    validated_against: str = "reference"      # the validator of every sensor's figures (`validated_against`)
    headline: str = ""                        # the summary's first sentence: the counts
    notes: tuple = ()                         # the summary's other sentences: the drift's lines, the left out

    @property
    def validated_words(self) -> str:
        """'Validated against the best angles the session supports (...).': what the figures are against."""
        from handcal.calibration.checks.validator import validated_words

        return validated_words(self.validated_against)

    def sensor(self, name: str) -> SensorVerdict:
        for s in self.sensors:
            if s.sensor == name:
                return s
        raise KeyError(name)

    def counts(self) -> dict:
        return {c: sum(1 for s in self.sensors if s.colour == c) for c in COLOURS}


# ------------------------------------------------------------------------------------------ curve figures
def hook_deg(curve_angle) -> float:
    """The largest turn-back of a fitted curve (deg) sampled along its raw range: how far it runs against its
    overall direction after any point (0 for a monotone curve)."""
    a = np.asarray(curve_angle, float)
    a = a[np.isfinite(a)]
    if a.size < 3:
        return 0.0
    if a[-1] < a[0]:
        a = -a
    return float(np.max(np.maximum.accumulate(a) - a))


def extrapolation(valid_raw, raw_range) -> tuple[float, float, tuple | None]:
    """(share of validation samples outside raw_range, largest distance beyond it in counts, (min, max) of
    the validation's raw values or None)."""
    v = np.asarray(valid_raw, float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return 0.0, 0.0, None
    lo, hi = raw_range
    beyond = np.maximum(lo - v, 0.0) + np.maximum(v - hi, 0.0)
    return float((beyond > 0).mean()), float(beyond.max()), (float(v.min()), float(v.max()))


def _own_curve(entry, raw_range, n: int = 400):
    """The fitted angle (deg) along the sensor's own counts over raw_range (the range the calibration and the
    validation used), or None if the model cannot be rebuilt. A cross-talk model's neighbours add a linear
    term that does not change the curve's shape: its own-sensor part (Eq. 10) is evaluated."""
    from handcal.calibration.glove.models import CrossTalk, model_from_dict

    try:
        model = model_from_dict({**entry["model"], "raw_range": entry["raw_range"]})
        raw = np.linspace(raw_range[0], raw_range[1], n)
        return (model.base_ if isinstance(model, CrossTalk) else model).predict(raw)[0]
    except (KeyError, ValueError):          # model_from_dict: an unknown or bad model: the report's curve instead
        return None


def _moved_counts(plot, raw_range) -> float:
    """counts: how far the sensor's counts moved in the calibration takes, the width of `moved_span` of its
    plot's calibration points; the width of its fitted raw range (min-max) for a result without them."""
    lo, hi = moved_span(plot.get("calib_raw", ()))
    return hi - lo if np.isfinite(hi - lo) else raw_range[1] - raw_range[0]


def _judge(rms, mean, n, share, by, width, hook, validated, moved):
    """(colour, reasons); width: the calibrated raw range's (counts), moved: `_moved_counts`."""
    reasons = []
    colour = "green"
    bump = lambda c: max(colour, c, key=COLOURS.index)
    if moved < STILL_COUNTS:
        # its reading is its curve's constant and its neighbours' terms: a fit's figures cannot make it good
        colour = "red"
        reasons.append(f"its counts never moved in the calibration takes (a span of {counts_words(moved)}): it "
                       "measures nothing; "
                       "check it, or accept it as broken at the glove check")
    if not validated:
        colour = bump("amber")
        reasons.append("no validation take: its accuracy is not known")
    elif rms > AMBER_RMS_DEG:
        colour = "red"
        reasons.append(f"validation error {rms:.1f}° RMS, beyond {AMBER_RMS_DEG:g}°")
    elif rms > GREEN_RMS_DEG:
        colour = bump("amber")
        reasons.append(f"validation error {rms:.1f}° RMS, beyond the paper's ±{GREEN_RMS_DEG:g}°")
    if validated and abs(mean) > MAX_BIAS_DEG:
        colour = bump("amber")
        reasons.append(f"reads {abs(mean):.1f}° {'low' if mean > 0 else 'high'} on average")
    if share > EXTRAPOLATED_SHARE and by > EXTRAPOLATED_RANGE * width:
        colour = bump("amber")
        reasons.append(f"used beyond its calibrated range: {100 * share:.0f}% of the validation readings, up "
                       f"to {counts_words(by)} past it; bend that joint further in its calibration movement")
    elif by > 0:
        reasons.append(f"validation went {counts_words(by)} past the calibrated range ({100 * share:.0f}% of "
                       "its readings): within tolerance")
    if hook > HOOK_DEG:
        colour = bump("amber")
        reasons.append(f"the fitted curve turns back by {hook:.1f}° within the range used (not monotonic)")
    return colour, tuple(reasons)


LEFT_OUT_WORDS = "left out: broken (accepted at the glove check)"


def left_out_sensors(cal) -> tuple:
    """LeftOutSensor of every sensor the calibration lists in `broken_sensors`, in the glove's order."""
    broken = cal.get("broken_sensors") or {}
    order = [s for s in cal.get("glove", {}).get("sensors", ()) if s in broken] + \
        [s for s in broken if s not in cal.get("glove", {}).get("sensors", ())]
    out = []
    for s in order:
        angle = broken[s].get("angle") or SENSOR_TARGET.get(s, "")
        out.append(LeftOutSensor(s, sensor_name(s), angle, angle_name(angle) if angle else "",
                                 str(broken[s].get("reason") or ""), LEFT_OUT_WORDS))
    return tuple(out)


def _sensor_verdicts(result) -> list:
    cal = result.calibration
    plots = result.sensor_plots or {}
    out = []
    broken = cal.get("broken_sensors") or {}
    for s in cal.get("glove", {}).get("sensors", list(cal["sensors"])):
        if s in broken:
            continue                                  # left out (`left_out_sensors`), not judged
        entry = cal["sensors"].get(s)
        if entry is None:
            why = cal.get("skipped_sensors", {}).get(s, "not calibrated")
            angle = SENSOR_TARGET.get(s, "")
            out.append(SensorVerdict(s, sensor_name(s), angle, angle_name(angle) if angle else "", "red",
                                     (f"not calibrated: {why}",), np.nan, np.nan, np.nan, 0, "", (np.nan, np.nan),
                                     None, 0.0, 0.0, 0.0, feeding_movement(angle)))
            continue
        angle = entry["angle"]
        val = _validation_of(result, s, entry)
        rms, mean = float(val.get("rms_deg", np.nan)), float(val.get("mean_deg", np.nan))
        sd, n = float(val.get("sd_deg", np.nan)), int(val.get("n", 0))
        lo, hi = (float(x) for x in entry["raw_range"])
        p = plots.get(s, {})
        share, by, vrange = extrapolation(p.get("valid_raw", ()), (lo, hi))
        used = (lo, hi) if vrange is None else (min(lo, vrange[0]), max(hi, vrange[1]))
        curve = _own_curve(entry, used)
        hook = hook_deg(p.get("curve_angle", ()) if curve is None else curve)
        colour, reasons = _judge(rms, mean, n, share, by, hi - lo, hook, bool(val) and np.isfinite(rms),
                                 _moved_counts(p, (lo, hi)))
        moved = _unabsorbed_drift(cal, s)
        if moved:
            colour, reasons = max(colour, "amber", key=COLOURS.index), reasons + (moved,)
        out.append(SensorVerdict(s, sensor_name(s), angle, angle_name(angle), colour, reasons, rms, mean, sd, n,
                                 entry["model"]["type"], (lo, hi), vrange, share, by, hook,
                                 feeding_movement(angle), validated_against(result)))
    return out


def _validation_of(result, sensor, entry) -> dict:
    """{mean_deg, sd_deg, rms_deg, n} of the sensor against the verdict's validator ({} when not validated)."""
    by = validated_against(result)
    if by == "reference":
        return entry.get("validation") or {}
    st = result.validation[by].get(sensor)
    return {} if st is None else st.to_dict()


def drift_lines(cal) -> tuple:
    """What the calibration's `glove_drift` says (nothing for a glove that did not move)."""
    return tuple((cal.get("glove_drift") or {}).get("lines") or ())


def _unabsorbed_drift(cal, sensor) -> str:
    """The reason of a sensor whose drift the calibration cannot absorb, or ''."""
    gd = cal.get("glove_drift") or {}
    d = (gd.get("sensors") or {}).get(sensor) or {}
    if d.get("absorbed", True):
        return ""
    wait = gd.get("settle_minutes") or 1
    return (f"its reading moved {abs(d.get('moved_counts') or 0):.0f} counts as the glove warmed, more than the "
            f"calibration can absorb: let the glove warm on the hand for {wait} more minutes, then calibrate again")


def _score(v: SensorVerdict) -> tuple:
    rms = v.rms_deg if np.isfinite(v.rms_deg) else 0.0
    return COLOURS.index(v.colour), rms, v.extrapolated_by_counts


def _redo(verdicts, result) -> RedoProposal | None:
    bad = [v for v in verdicts if v.colour != "green"]
    if not bad:
        return None
    worst = max(bad, key=_score)
    kind = worst.feeds_from
    trial = _take_of(result, kind) or kind
    reason = f"{worst.name} ({worst.angle_name or 'not calibrated'}): {worst.reasons[0] if worst.reasons else ''}"
    return RedoProposal(trial, kind, movement_name(kind), worst.sensor, reason)


def _take_of(result, kind) -> str | None:
    """The current take of a calibration movement in the processed session (its trial name)."""
    from handcal.devices.files.session_io import load_session

    if result.session_path is None:
        return None
    try:
        session = load_session(result.session_path)
    except InputError:                       # the folder moved: the wizard's step name is the kind
        return None
    takes = [t.name for t in session.of_kind(kind, validation=False)]
    return takes[-1] if takes else None


# ------------------------------------------------------------------------------------------- the tables
PAPER_TITLES = {
    "table2": "Table 2. Lengths of finger segments, estimated from the CoR of joints (I), from position of "
              "surface markers (II), and from statistical anthropometry (III)",
    "table3": "Table 3. Mean and standard deviation of the difference between the reference angles and angles "
              "estimated through inverse kinematics",
    "table4": "Table 4. Accuracy of the instrumented glove: mean and standard deviation of the difference "
              "between the reference angles and the angles measured with the glove calibrated with the {method} "
              "method",
}
TABS = {"gaps": "Data quality", "table2": "Table 2: segment lengths", "table3": "Table 3: IK vs reference",
        "table4": "Table 4: glove accuracy", "table4_other": "Table 4: glove (other method)",
        "coupling": "DIP\u2013PIP coupling", "validators": "Validation: best and reference"}
_METHOD_WORDS = {"reference": "reference", "ik": "inverse-kinematics"}
# column headers said plainly where the CLI's are long (validation.coupling_table's: "CV RMS of each candidate
# (°; of DIP's changes where fitted on them)"): the header a clinician reads, the same figures below it
PLAIN_COLUMNS = {"coupling": {"DIP at PIP 45/90° (°)": "DIP at PIP 45° / 90° (°)",
                              "± (jackknife, °)": "uncertainty (°)",
                              "CV RMS of DIP (°)": "DIP error on held-out data (°)",
                              "CV RMS of each candidate (°; of DIP's changes where fitted on them)":
                                  "each model's held-out error (°)",
                              "glove DIP RMS (°)": "glove's DIP error (°)",
                              "source": "fitted on"}}
_SEGMENTS = {"proximal": "proximal phalanx", "middle": "middle phalanx", "distal": "distal phalanx",
             "metacarpal": "metacarpal"}


def _plain_row_label(key: str, label: str) -> str:
    if key == "table2":
        digit, _, seg = label.partition(" ")
        return f"{DIGIT_NAMES.get(digit, digit)} {_SEGMENTS.get(seg, seg)}"
    if key.startswith(("table3", "table4")) or key == "validators":
        from handcal.calibration.checks.validation import angle_label

        back = {angle_label(c): c for c in ANGLE_COLUMNS}
        return ANGLE_NAMES.get(back.get(label, ""), label)
    return label


def review_tables(result) -> tuple:
    """The session's tables with the paper's captions and plain row labels (see ReviewTable)."""
    out = []
    for key, t in result.tables.items():
        if key.startswith("table4"):
            method = "ik" if "(calibrated against ik)" in t.get("title", "") else "reference"
            title = PAPER_TITLES["table4"].format(method=_METHOD_WORDS[method])
        else:
            title = PAPER_TITLES.get(key, t.get("title", key))
        rows = tuple((_plain_row_label(key, str(r[0])),) + tuple(str(c) for c in r[1:]) for r in t["rows"])
        plain = PLAIN_COLUMNS.get(key, {})
        columns = tuple("movement" if key == "gaps" and c == "kind" else plain.get(c, c) for c in t["columns"])
        if key == "coupling" and columns and columns[-1] == "fitted on" and len({r[-1] for r in rows}) == 1:
            title = f"{title}; fitted on {rows[0][-1]}"         # the same for every finger: said once
            columns, rows = columns[:-1], tuple(r[:-1] for r in rows)
        if key == "gaps":
            from handcal.calibration.vocabulary import movement_name as mv

            rows = tuple((r[0], mv(r[1])) + r[2:] for r in rows)
        out.append(ReviewTable(key, TABS.get(key, key), title, columns, rows))
    return tuple(out)


def review_verdict(result) -> ReviewVerdict:
    """The verdict of a handcal.calibration.pipeline.ProcessResult (see the module doc)."""
    verdicts = _sensor_verdicts(result)
    colour = max((v.colour for v in verdicts), key=COLOURS.index, default="red")
    redo = _redo(verdicts, result)
    counts = {c: sum(1 for v in verdicts if v.colour == c) for c in COLOURS}
    left_out = left_out_sensors(result.calibration)
    if colour == "green":
        summary = f"All {len(verdicts)} sensors within the paper's ±{GREEN_RMS_DEG:g}°: the calibration can be used."
    else:
        summary = (f"{counts['green']} of {len(verdicts)} sensors good, {counts['amber']} to look at, "
                   f"{counts['red']} failed.")
    notes = drift_lines(result.calibration)
    if left_out:
        one = len(left_out) == 1
        notes += (f"{join_names(x.name for x in left_out)} {LEFT_OUT_WORDS}; "
                  f"{'its angle is' if one else 'their angles are'} not measured (NaN).",)
    return ReviewVerdict(tuple(verdicts), colour, redo, review_tables(result), " ".join((summary,) + notes),
                         tuple(result.skipped), left_out, validated_against(result), summary, notes)
