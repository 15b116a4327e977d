"""Marker label matching: spec labels (`docs/markers.md`), label maps, named presets, suggestions.

A label map goes spec label -> label used in the file (session.json `labels`, `--labels MAP.json`), and
may name a cluster of further markers rigid with the hand dorsum under the key `dorsum` (a list of file
labels: a wrist or dorsum cluster); session.json may also give `labels` as the name of a preset.

    resolve_labels(value, where) -> (map, preset name | None)     a map or a preset name, validated
    match_labels(file_labels, labels_map=None) -> LabelMatch       file/stream labels -> spec labels (plain)
    apply_label_map(markers, labels_map=None) -> MarkerData        renamed and ordered by match_labels
    suggest_label_map(file_labels, given=None) -> LabelSuggestion  what `handcal labels` and the wizard offer
    hand_frame_problem(markers, where) -> LabelsProblem | None     the hand frame's labels are not there

Matching is case-insensitive. Without a map entry, a file label equal to a spec label after dropping a
subject prefix (`Subject:` as Vicon and ART write them) is taken as that label. `apply_label_map` returns
the spec labels found (spec spelling, spec order), then the dorsum cluster renamed `dorsum:<label>`, then
every other label of the file unchanged, in file order: nothing recorded is dropped.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping, Sequence

import numpy as np

from handcal.core.errors import InputError
from handcal.devices.markers import CLUSTER_PREFIX, MarkerData
from handcal.hand_model.marker_labels import DORSUM_LABELS, SPEC_LABELS

_SPEC_BY_UPPER = {lab.upper(): lab for lab in SPEC_LABELS}
CLUSTER_KEY = "dorsum"
MAP_HINT = ('map them with session.json "labels", --labels MAP.json or a preset '
            "(`handcal labels FILE` suggests a map)")

# DFKI's marker glove (a real Qualisys recording, layout in its glove_marker_layout.png).
# hand_top sits on the dorsum over metacarpal III, distal of the capitate: it stands in for CAP
# (the session-format example); the hand frame's marker offsets are measured in the static trial.
# <finger>_middle is over the PIP joint, <finger>_tip on the distal phalanx (nail side),
# thumb_middle over the thumb MCP joint. hand_left, hand_right (proximal dorsum, radial/ulnar, near the
# metacarpal bases: not over the metacarpal heads, so not MCP2/MCP5) move with the dorsum: with hand_top
# they are the three markers of the hand frame. Unmapped (kept as extra labels): the arm, back and pillow
# markers. The glove has nothing for MCP2-MCP5, DIP2-DIP5, CMC1 or IP1.
QUALISYS_DFKI_GLOVE: Mapping = MappingProxyType({
    "CAP": "hand_top",
    "PIP2": "index_middle", "PIP3": "middle_middle", "PIP4": "ring_middle", "PIP5": "little_middle",
    "TIP2": "index_tip", "TIP3": "middle_tip", "TIP4": "ring_tip", "TIP5": "little_tip",
    "MCP1": "thumb_middle", "TIP1": "thumb_tip",
    CLUSTER_KEY: ("hand_left", "hand_right"),
})

PRESETS: Mapping[str, Mapping] = MappingProxyType({"qualisys-dfki-glove": QUALISYS_DFKI_GLOVE})


def spec_label(label: str) -> str | None:
    """The spec spelling of `label` (case-insensitive), or None if it is not a spec label."""
    return _SPEC_BY_UPPER.get(str(label).upper())


def strip_prefix(label: str) -> str:
    """`Subject:CAP` -> `CAP` (the part after the last ':'); other labels unchanged."""
    label = str(label)
    return label.rsplit(":", 1)[1] if ":" in label else label


def is_cluster_label(label: str) -> bool:
    return str(label).lower().startswith(CLUSTER_PREFIX)


def strip_cluster(label: str) -> str:
    """`dorsum:hand_left` -> `hand_left`; other labels unchanged."""
    return str(label)[len(CLUSTER_PREFIX):] if is_cluster_label(label) else str(label)


def check_label_map(labels_map: Mapping | None, where: str) -> dict:
    """Validate a spec-label -> file-label map; return it with keys in spec spelling (and `dorsum` a tuple)."""
    if labels_map is None:
        return {}
    if not isinstance(labels_map, Mapping):
        raise InputError(where, f"{type(labels_map).__name__} (expected an object of spec label -> file label, "
                                f"or a preset name: {', '.join(PRESETS)})")
    out: dict = {}
    seen: dict[str, str] = {}

    def claim(value, key):
        if not isinstance(value, str) or not value.strip():
            raise InputError(f"{where}.{key}", f"{value!r} (expected the marker's label in the files)")
        up = value.strip().upper()
        if up in seen:
            raise InputError(f"{where}.{key}", f"{value!r} is already the file label of {seen[up]}")
        seen[up] = key
        return value.strip()

    for key, value in labels_map.items():
        if str(key).lower() == CLUSTER_KEY:
            if isinstance(value, str) or not isinstance(value, (list, tuple)):
                raise InputError(f"{where}.{key}", f"{value!r} (expected a list of file labels of markers "
                                                   "rigid with the hand dorsum)")
            out[CLUSTER_KEY] = tuple(claim(v, f"{key}[{i}]") for i, v in enumerate(value))
            continue
        spec = spec_label(key)
        if spec is None:
            raise InputError(f"{where}.{key}", f"not a marker label of the spec (expected one of "
                                               f"{', '.join(SPEC_LABELS)}, or 'dorsum')")
        if spec in out:
            raise InputError(f"{where}.{key}", f"{spec} is mapped twice")
        out[spec] = claim(value, spec)
    return out


def resolve_labels(value, where: str) -> tuple[dict, str | None]:
    """session.json `labels` or `--labels`: a map (validated) or a preset name -> (map, preset name or None)."""
    if value is None:
        return {}, None
    if isinstance(value, str):
        name = value.strip()
        for key, preset in PRESETS.items():
            if key.lower() == name.lower():
                return check_label_map(preset, where), key
        raise InputError(where, f"unknown label preset {value!r} (expected a map of spec label -> file label or "
                                f"one of: {', '.join(PRESETS)})")
    return check_label_map(value, where), None


# ----------------------------------------------------------------------------- matching
@dataclass(frozen=True)
class LabelMatch:
    """How file (or stream) labels map onto spec labels.

    mapping: spec label -> file label (spec order); how: spec label -> "map", "same name", "case" or
    "prefix dropped"; dorsum: file labels of the dorsum cluster found; missing: spec labels not found;
    map_absent: map entries (spec label or `dorsum`) whose file label is not in the file; unused: file
    labels neither mapped nor in the cluster (file order)."""

    mapping: Mapping[str, str]
    how: Mapping[str, str]
    dorsum: tuple = ()
    missing: tuple = ()
    map_absent: Mapping[str, str] = field(default_factory=dict)
    unused: tuple = ()
    file_labels: tuple = ()           # the labels as the file has them, in its order

    def renames(self) -> dict:
        """file label -> the label it gets: its spec label, or `dorsum:<label>` for a cluster member."""
        out = {f: s for s, f in self.mapping.items()}
        out.update({f: CLUSTER_PREFIX + f for f in self.dorsum})
        return out

    @property
    def all_as_named(self) -> bool:
        """True if every spec label found was found under exactly its own name."""
        return all(v == "same name" for v in self.how.values()) and not self.dorsum

    def describe(self, limit: int = 8) -> str:
        """One line: the mapping used, e.g. 'CAP <- hand_top, PIP2 <- index_middle, ... (11 labels)'."""
        items = [f"{s} <- {f}" for s, f in self.mapping.items() if f != s]
        items += [f"dorsum <- {f}" for f in self.dorsum]
        shown = ", ".join(items[:limit]) + (f", ... ({len(items)} in all)" if len(items) > limit else "")
        return shown or "every spec label under its own name"


def _lookup(file_labels: Sequence[str]):
    """(exact: UPPER -> index, stripped: UPPER without prefix -> [indices])."""
    exact = {lab.upper(): i for i, lab in enumerate(file_labels)}
    stripped: dict[str, list[int]] = {}
    for i, lab in enumerate(file_labels):
        stripped.setdefault(strip_prefix(lab).upper(), []).append(i)
    return exact, stripped


def match_labels(file_labels: Sequence[str], labels_map: Mapping | None = None,
                 where: str = "markers") -> LabelMatch:
    """Match file or stream labels to spec labels (a plain function: no data, no I/O).

    A spec label is taken from its map entry if the map has one, else from a file label equal to it
    (ignoring case), else from the one file label equal to it after dropping a `Subject:` prefix. A map
    value is found the same way. InputError: a label twice in the file (ignoring case), a mapped spec label
    that also appears under its own name (ambiguous), two prefixed labels that both reduce to one spec
    label."""
    labels = [str(lab) for lab in file_labels]
    lmap = check_label_map(labels_map, "labels")
    upper = [lab.upper() for lab in labels]
    if len(set(upper)) != len(upper):
        dup = next(lab for lab in labels if upper.count(lab.upper()) > 1)
        raise InputError(where, f"label {dup!r} appears more than once (labels are matched ignoring case)")
    exact, stripped = _lookup(labels)

    def find(name: str, what: str):
        i = exact.get(name.upper())
        if i is not None:
            return i, ("same name" if labels[i] == name else "case")
        cands = [k for k in stripped.get(strip_prefix(name).upper(), []) if not is_cluster_label(labels[k])]
        if len(cands) > 1:
            raise InputError(where, f"labels {', '.join(repr(labels[k]) for k in cands)} all match {what} "
                                    "after dropping their prefix (map one of them in labels)")
        return (cands[0], "prefix dropped") if cands else (None, None)

    mapping, how, absent, used = {}, {}, {}, set()
    for spec in SPEC_LABELS:
        if spec in lmap:
            i, _ = find(lmap[spec], spec)
            own = exact.get(spec.upper())
            if own is not None and lmap[spec].upper() != spec.upper():
                raise InputError(where, f"label {labels[own]!r} is in the file, but the label map takes {spec} "
                                        f"from {lmap[spec]!r}")
            if i is None:
                absent[spec] = lmap[spec]
                continue
            kind = "map"
        else:
            i, kind = find(spec, spec)
            if i is None:
                continue
        if i in used:       # a file label already taken by an earlier spec label's map entry
            continue
        mapping[spec], how[spec] = labels[i], kind
        used.add(i)
    dorsum = []
    for name in lmap.get(CLUSTER_KEY, ()):
        i, _ = find(name, f"dorsum marker {name}")
        if i is None:
            i = exact.get((CLUSTER_PREFIX + name).upper())
        if i is None:
            absent.setdefault(CLUSTER_KEY, name)
            continue
        if i not in used:
            dorsum.append(strip_cluster(labels[i]))
            used.add(i)
    for i, lab in enumerate(labels):          # already renamed cluster members (a converted file)
        if i not in used and is_cluster_label(lab):
            dorsum.append(strip_cluster(lab))
            used.add(i)
    missing = tuple(s for s in SPEC_LABELS if s not in mapping)
    unused = tuple(lab for i, lab in enumerate(labels) if i not in used)
    return LabelMatch(MappingProxyType(mapping), MappingProxyType(how), tuple(dorsum), missing,
                      MappingProxyType(absent), unused, tuple(labels))


def apply_label_map(markers: MarkerData, labels_map: Mapping | None = None, where: str | None = None) -> MarkerData:
    """Rename file labels to spec labels and order them: spec labels (spec order), then the dorsum cluster
    (`dorsum:<label>`), then the rest (file order). The LabelMatch used is kept in `extra["labels"]`.
    Errors as `match_labels`."""
    where = where or markers.source or "markers"
    match = match_labels(markers.labels, labels_map, where)
    pos = {lab: i for i, lab in enumerate(markers.labels)}
    order = [pos[f] for f in match.mapping.values()]
    names = list(match.mapping)
    for f in match.dorsum:
        i = pos.get(f, pos.get(CLUSTER_PREFIX + f))
        if i is None:                       # the file spelt the prefix differently
            i = next(k for k, lab in enumerate(markers.labels) if lab.lower() == (CLUSTER_PREFIX + f).lower())
        order.append(i)
        names.append(CLUSTER_PREFIX + f)
    used = set(order)
    for i, lab in enumerate(markers.labels):
        if i not in used:
            order.append(i)
            names.append(lab)
    idx = np.asarray(order, dtype=int)
    extra = {**dict(markers.extra), "labels": match}
    return MarkerData(tuple(names), markers.points[:, idx], markers.rate_hz, markers.filled[:, idx],
                      markers.source, extra)


def check_labels(markers: MarkerData, required, where: str | None = None) -> None:
    """Raise LabelsProblem naming every label of `required` that `markers` lacks (case-insensitive)."""
    missing = [lab for lab in required if not markers.has(lab)]
    if missing:
        raise LabelsProblem(where or markers.source or "markers", missing, markers.labels)


# ----------------------------------------------------------------------------- problems
def _some_labels(labels, limit: int = 10) -> str:
    labels = list(labels)
    if not labels:
        return "no labels"
    shown = ", ".join(labels[:limit])
    return shown + (f", ... ({len(labels)} labels)" if len(labels) > limit else "")


class LabelsProblem(InputError):
    """Spec labels a step needs are not in the file: a labels problem (map them), not a bad recording.

    missing: the spec labels not in the file; file_labels: what the file has; need: what they are for."""

    def __init__(self, where, missing, file_labels, need: str = "", never_seen=()):
        self.missing = tuple(missing)
        self.never_seen = tuple(never_seen)
        self.file_labels = tuple(file_labels)
        self.need = need
        parts = []
        if self.missing:
            parts.append(f"marker label{'s' if len(self.missing) > 1 else ''} {', '.join(self.missing)} "
                         f"not in the file{' (' + need + ')' if need else ''}")
        if self.never_seen:
            parts.append(f"{', '.join(self.never_seen)} in the file but never seen")
        parts.append(f"the file has {_some_labels(self.file_labels)}")
        if self.missing:
            parts.append(MAP_HINT)
        super().__init__(where, "; ".join(parts))


def hand_frame_problem(markers: MarkerData, where: str | None = None) -> "LabelsProblem | None":
    """A LabelsProblem when the file cannot give a hand frame for lack of labels (fewer than three markers
    rigid with the dorsum: CAP, MCP2-MCP5, a `dorsum` cluster, in the file); None otherwise (whether
    they are seen, and not collinear, is the hand frame's to judge)."""
    rigid = [lab for lab in markers.labels if spec_label(lab) in DORSUM_LABELS or is_cluster_label(lab)]
    if len(rigid) >= 3:
        return None
    missing = [lab for lab in DORSUM_LABELS if not markers.has(lab)]
    return LabelsProblem(where or markers.source or "markers", missing, file_labels(markers),
                         "the hand frame needs three markers rigid with the dorsum: CAP, MCP2-MCP5 or a "
                         "dorsum cluster")


def file_labels(markers: MarkerData) -> tuple:
    """The labels as the file wrote them (before mapping), where the match is known."""
    match = markers.extra.get("labels") if isinstance(markers.extra, dict) else None
    if isinstance(match, LabelMatch) and match.file_labels:
        return match.file_labels
    return tuple(markers.labels)


# ----------------------------------------------------------------------------- suggestions
_DIGIT_WORDS = {"thumb": 1, "th": 1, "pollex": 1, "thb": 1, "index": 2, "idx": 2, "ind": 2, "pointer": 2,
                "forefinger": 2, "middle": 3, "mid": 3, "long": 3, "ring": 4, "rng": 4, "little": 5,
                "pinky": 5, "pinkie": 5, "small": 5, "lit": 5, "pink": 5}
_DIGIT_PREFIX = {"d", "f", "digit", "finger", "dig"}
_JOINT_WORDS = {"mcp": "MCP", "knuckle": "MCP", "mcph": "MCP", "pip": "PIP", "dip": "DIP", "tip": "TIP",
                "nail": "TIP", "cmc": "CMC", "ip": "IP", "cap": "CAP", "capitate": "CAP"}


def _tokens(label: str) -> list[str]:
    s = strip_prefix(label)
    s = re.sub(r"([a-z])([A-Z])", r"\1 \2", s)
    s = re.sub(r"([A-Z])([A-Z][a-z])", r"\1 \2", s)
    s = re.sub(r"([A-Za-z])(\d)", r"\1 \2", s)
    s = re.sub(r"(\d)([A-Za-z])", r"\1 \2", s)
    toks = [t for t in re.split(r"[^A-Za-z0-9]+", s.lower()) if t]
    known = set(_DIGIT_WORDS) | set(_JOINT_WORDS)
    # a side letter glued to a word: 'rthumb', 'lmcp'
    return [t[1:] if t not in known and len(t) > 2 and t[0] in "lr" and t[1:] in known else t for t in toks]


def guess_spec_label(label: str) -> str | None:
    """The spec label a file label's words name, e.g. 'R_Index_PIP' -> 'PIP2', 'RThumbIP' -> 'IP1',
    'LMCP5' -> 'MCP5'; None if the words do not name exactly one."""
    toks = _tokens(label)
    digits, joints = set(), set()
    for k, t in enumerate(toks):
        if t in _DIGIT_WORDS:
            digits.add(_DIGIT_WORDS[t])
        elif t in _JOINT_WORDS:
            joints.add(_JOINT_WORDS[t])
            if k + 1 < len(toks) and toks[k + 1] in ("1", "2", "3", "4", "5"):
                digits.add(int(toks[k + 1]))
        elif t in _DIGIT_PREFIX and k + 1 < len(toks) and toks[k + 1] in ("1", "2", "3", "4", "5"):
            digits.add(int(toks[k + 1]))
        elif len(t) >= 4 and t[-1] in "12345" and t[:-1] in _JOINT_WORDS:
            joints.add(_JOINT_WORDS[t[:-1]])
            digits.add(int(t[-1]))
    if joints == {"CAP"} and not digits:
        return "CAP"
    if len(joints) != 1 or len(digits) != 1:
        return None
    j, d = joints.pop(), digits.pop()
    if d == 1:
        j = {"PIP": "MCP", "DIP": "IP"}.get(j, j) if j not in ("CMC", "MCP", "IP", "TIP") else j
        return f"{j}1" if j in ("CMC", "MCP", "IP", "TIP") else None
    return f"{j}{d}" if j in ("MCP", "PIP", "DIP", "TIP") else None


@dataclass(frozen=True)
class LabelSuggestion:
    """A suggested map for a file: mapping spec label -> file label; dorsum: cluster file labels; how: spec
    label -> why ("given", "preset <name>", "same name", "case", "prefix dropped", "words: index PIP");
    preset: the preset the suggestion starts from (or None); missing: spec labels with nothing suggested;
    unused: file labels left unmapped."""

    mapping: Mapping[str, str]
    how: Mapping[str, str]
    dorsum: tuple = ()
    preset: str | None = None
    missing: tuple = ()
    unused: tuple = ()

    def to_map(self) -> dict:
        """The JSON-ready map (session.json `labels`, `--labels MAP.json`): only entries that rename."""
        out = {s: f for s, f in self.mapping.items() if f != s}
        if self.dorsum:
            out[CLUSTER_KEY] = list(self.dorsum)
        return out

    @property
    def hand_frame_labels(self) -> tuple:
        """The markers that would define the hand frame (spec dorsum labels matched, then the cluster)."""
        return tuple(s for s in DORSUM_LABELS if s in self.mapping) + tuple(self.dorsum)


def suggest_label_map(file_labels: Sequence[str], given: Mapping | str | None = None) -> LabelSuggestion:
    """Suggest a map for a file's labels: entries of `given` (a map or preset name) first; else the preset
    most of whose labels the file has (at least 60 %); then spec labels under their own name (case, prefix);
    then file labels whose words name one spec label (`guess_spec_label`), where that is unambiguous."""
    labels = [str(lab) for lab in file_labels]
    lmap, given_preset = resolve_labels(given, "--labels") if given is not None else ({}, None)
    exact, stripped = _lookup(labels)

    def present(name):
        i = exact.get(name.upper())
        if i is None:
            c = stripped.get(strip_prefix(name).upper(), [])
            i = c[0] if len(c) == 1 else None
        return i

    preset = given_preset
    if not lmap:
        best, score = None, 0.0
        for pname, pmap in PRESETS.items():
            vals = [v for k, v in pmap.items() if k != CLUSTER_KEY] + list(pmap.get(CLUSTER_KEY, ()))
            share = sum(present(v) is not None for v in vals) / max(len(vals), 1)
            if share >= 0.6 and share > score:
                best, score = pname, share
        if best is not None:
            lmap, preset = check_label_map(PRESETS[best], "preset"), best
    mapping, how, used = {}, {}, set()
    why_given = f"preset {preset}" if preset else "given"
    for spec in SPEC_LABELS:
        if spec in lmap:
            i = present(lmap[spec])
            if i is not None and i not in used:
                mapping[spec], how[spec] = labels[i], why_given
                used.add(i)
    dorsum = []
    for name in lmap.get(CLUSTER_KEY, ()):
        i = present(name)
        if i is not None and i not in used:
            dorsum.append(labels[i])
            used.add(i)
    for spec in SPEC_LABELS:
        if spec in mapping or spec in lmap:
            continue
        i = exact.get(spec.upper())
        kind = None if i is None else ("same name" if labels[i] == spec else "case")
        if i is None:
            c = [k for k in stripped.get(spec.upper(), []) if k not in used]
            i, kind = (c[0], "prefix dropped") if len(c) == 1 else (None, None)
        if i is not None and i not in used:
            mapping[spec], how[spec] = labels[i], kind
            used.add(i)
    guesses: dict[str, list[int]] = {}
    for i, lab in enumerate(labels):
        if i in used or is_cluster_label(lab):
            continue
        g = guess_spec_label(lab)
        if g is not None and g not in mapping and g not in lmap:
            guesses.setdefault(g, []).append(i)
    for spec in SPEC_LABELS:
        cands = guesses.get(spec, [])
        if len(cands) == 1:
            i = cands[0]
            mapping[spec], how[spec] = labels[i], "words: " + " ".join(_tokens(labels[i]))
            used.add(i)
    for i, lab in enumerate(labels):
        if i not in used and is_cluster_label(lab):
            dorsum.append(strip_cluster(lab))
            used.add(i)
    ordered = {s: mapping[s] for s in SPEC_LABELS if s in mapping}
    return LabelSuggestion(MappingProxyType(ordered), MappingProxyType({s: how[s] for s in ordered}),
                           tuple(dorsum), preset, tuple(s for s in SPEC_LABELS if s not in ordered),
                           tuple(lab for i, lab in enumerate(labels) if i not in used))


def labels_problem(markers: MarkerData, required=(), where: str | None = None) -> "LabelsProblem | None":
    """The labels problem of a take, if any: a hand frame impossible for lack of labels, or spec labels of
    `required` (e.g. what a trial kind needs) not in the file. None if the labels are all there; whether
    the markers were seen is the quality gate's to judge, not this."""
    frame = hand_frame_problem(markers, where)
    if frame is not None:
        return frame
    missing = [lab for lab in dict.fromkeys(required) if not markers.has(lab)]     # each label once
    if missing:
        return LabelsProblem(where or markers.source or "markers", missing, file_labels(markers))
    return None
