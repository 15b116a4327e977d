"""What a marker set supports: which angles a method can compute from the labels there are, in plain words.

    marker_support(present, method, dorsum=()) -> MarkerSupport

`present`: the spec labels a file or a stream has (after the label map); `dorsum`: labels of a cluster rigid
with the back of the hand (they help carry the hand frame). Which label each angle needs is
`handcal.calibration.angles.determinacy.coverage` (the methods' requirements, `docs/markers.md`); the hand frame needs three
markers rigid with the dorsum (CAP, MCP2-MCP5 or a cluster). The wizard asks this before the first take
(block, or the operator's consent to a reduced calibration); `handcal labels` prints it.

    s = marker_support({"CAP", "MCP2", ...}, "reference")
    s.level        'full' | 'reduced' | 'none'
    s.headline()   'Reduced calibration (15 of 23 angles): finger spread, knuckle (MCP) flexion and thumb angles
                    only; no DIP markers.'
    s.digit_lines() ['Index: spread, knuckle (MCP) flexion only (no DIP2)', ...]
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

from handcal.calibration.angles.determinacy import coverage
from handcal.core.options import check_choice
from handcal.hand_model.angles import RELATIVE_ABAD, THUMB_COLUMNS, finger_columns
from handcal.hand_model.digits import FINGER_NUMBER, FINGERS
from handcal.hand_model.marker_labels import DORSUM_LABELS, REDUCED_LABELS, SPEC_LABELS

METHOD_LABELS = {"reference": SPEC_LABELS, "ik": REDUCED_LABELS}
METHOD_WORDS = {"reference": "the full marker set (reference method)",
                "ik": "the reduced marker set (inverse kinematics)"}
MIN_FRAME_MARKERS = 3
_FINGER_JOINT_WORDS = ("spread", "knuckle (MCP) flexion", "middle-joint (PIP) flexion",   # finger_columns order
                       "end-joint (DIP) flexion")
_THUMB_JOINT_WORDS = ("base (CMC) flexion", "base (CMC) ab-ad", "middle-joint (MCP) flexion", "end-joint (IP) flexion")
_DIGIT_WORDS = {"thumb": "Thumb", "index": "Index", "middle": "Middle", "ring": "Ring", "little": "Little"}


def _and(words) -> str:
    words = list(words)
    return ", ".join(words[:-1]) + " and " + words[-1] if len(words) > 1 else "".join(words)


def _flat(entries) -> list[str]:
    """Requirement entries ('IP1/TIP1': any one of them) as their labels, in spec order, once each."""
    labs = {lab for e in entries for lab in str(e).split("/")}
    return sorted(labs, key=lambda lab: SPEC_LABELS.index(lab) if lab in SPEC_LABELS else 99)


def _label_groups(labels) -> list[str]:
    """'DIP markers' for a whole row (DIP2-DIP5 or the thumb chain's kind), else the labels themselves."""
    labels = list(labels)
    out = []
    for prefix in ("MCP", "PIP", "DIP", "TIP"):
        row = [f"{prefix}{d}" for d in FINGER_NUMBER.values()]
        if all(lab in labels for lab in row):
            out.append(f"{prefix} markers")
            labels = [lab for lab in labels if lab not in row]
    return out + labels


@dataclass(frozen=True)
class MarkerSupport:
    """method: 'reference' | 'ik'; present: the spec labels there are (spec order); missing: the labels of the
    method's marker set that are not; hand_frame: what carries the hand frame (empty: fewer than three
    dorsum markers); computable: the angle columns the method can compute; lost: {column: the labels it
    lacks} for the others."""
    method: str
    present: tuple
    missing: tuple
    hand_frame: tuple
    computable: tuple
    lost: Mapping[str, tuple] = field(default_factory=dict)

    @property
    def level(self) -> str:
        """'full' (every angle, nothing missing), 'none' (no angle: no hand frame or nothing computable) or
        'reduced'."""
        if not self.hand_frame or not self.computable:
            return "none"
        return "full" if not self.lost else "reduced"

    @property
    def usable_labels(self) -> tuple:
        """The labels of the method's marker set that are there (what each take is expected to have)."""
        return tuple(lab for lab in METHOD_LABELS[self.method] if lab in self.present)

    def _kinds(self) -> list[str]:
        """Joint kinds that can be computed for at least one digit, with the fingers named when not all."""
        ok = set(self.computable)
        out = []
        for j, word in enumerate(_FINGER_JOINT_WORDS):
            fingers = [f for f in FINGERS if finger_columns(f)[j] in ok]
            if j == 0 and any(c in ok for c in RELATIVE_ABAD) and not fingers:
                fingers = ["between fingers"]
            if fingers:
                who = "" if len(fingers) == len(FINGERS) else f" ({_and(fingers)})"
                out.append(("finger " + word if word == "spread" else word) + who)
        thumb = [w for c, w in zip(THUMB_COLUMNS, _THUMB_JOINT_WORDS) if c in ok]
        if len(thumb) == len(THUMB_COLUMNS):
            out.append("thumb angles")
        elif thumb:
            out.append("thumb " + ", ".join(thumb))
        return out

    def headline(self) -> str:
        """One line: what can be computed, and why not the rest."""
        if not self.hand_frame:
            have = [lab for lab in DORSUM_LABELS if lab in self.present]
            return ("No angle can be computed: the hand frame needs three markers on the back of the hand "
                    f"(CAP, MCP2-MCP5 or a dorsum cluster); there {'is' if len(have) == 1 else 'are'} "
                    f"{', '.join(have) if have else 'none'}.")
        if not self.computable:
            return (f"No angle can be computed with {METHOD_WORDS[self.method]}: no "
                    f"{', '.join(_label_groups(self.missing))}.")
        if self.level == "full":
            spare = f" ({', '.join(self.missing)} not there: not needed)" if self.missing else ""
            return f"Every angle can be computed with {METHOD_WORDS[self.method]}{spare}."
        what = _and(self._kinds())
        lacking = _flat(e for labs in self.lost.values() for e in labs)
        n, m = len(self.computable), len(self.computable) + len(self.lost)
        if len(self.lost) <= n // 2:                   # a few angles lost: name them, digit by digit
            digits = "; ".join(line[:1].lower() + line[1:].split(" (no ")[0] for line in self.digit_lines())
            return (f"Reduced calibration ({n} of {m} angles): no {', '.join(_label_groups(lacking))}, so {digits}; "
                    "every other angle can be computed.")
        return (f"Reduced calibration ({len(self.computable)} of {len(self.computable) + len(self.lost)} angles): "
                f"{what} only; no {', '.join(_label_groups(lacking))}.")

    def digit_lines(self) -> list[str]:
        """One line per digit that loses something: 'Index: knuckle flexion, spread only (no DIP2)'."""
        lines = []
        for digit in ("thumb",) + tuple(FINGERS):
            cols = THUMB_COLUMNS if digit == "thumb" else finger_columns(digit)
            words = _THUMB_JOINT_WORDS if digit == "thumb" else _FINGER_JOINT_WORDS
            lost = [c for c in cols if c in self.lost]
            if not lost:
                continue
            ok = [w for c, w in zip(cols, words) if c not in self.lost]
            why = _flat(e for c in lost for e in self.lost[c])
            lines.append(f"{_DIGIT_WORDS[digit]}: " + (f"{', '.join(ok)} only" if ok else "no angle")
                         + f" (no {', '.join(why)})")
        return lines

    def to_dict(self) -> dict:
        """For session.json (`wizard.marker_check`) and `--json` outputs."""
        return {"method": self.method, "level": self.level, "present": list(self.present),
                "missing": list(self.missing), "hand_frame": list(self.hand_frame),
                "computable": list(self.computable), "headline": self.headline()}


def marker_support(present, method: str, dorsum=(), markers_are: str = "skin") -> MarkerSupport:
    """What `method` ('reference' or 'ik') can compute from the spec labels `present` (any case; labels that
    are no spec label are ignored) and a dorsum cluster `dorsum` (its labels)."""
    check_choice(method, METHOD_LABELS, what="method ")
    upper = {str(lab).upper() for lab in present}
    have = tuple(lab for lab in SPEC_LABELS if lab.upper() in upper)
    frame = tuple(lab for lab in DORSUM_LABELS if lab in have) + tuple(dorsum)
    frame = frame if len(frame) >= MIN_FRAME_MARKERS else ()
    cols = coverage(have, markers_are)[method]
    ok = tuple(c for c, miss in cols.items() if not miss) if frame else ()
    lost = {c: tuple(miss) for c, miss in cols.items() if miss}
    missing = tuple(lab for lab in METHOD_LABELS[method] if lab not in have)
    return MarkerSupport(method, have, missing, frame, ok, lost)
