"""Warnings of a run, collected where they are found and shown by whoever runs it.

The back-end never prints: a function that can find something worth saying takes a `Warnings` collector
(optional, `None` = nobody is listening) and adds one line to it. The CLI prints each warning as
`handcal: warning: <line>` on stderr and each note as `handcal: note: <line>`; the report lists them; the
wizard shows the same list.

    w = Warnings()
    w.warn("flexion.c3d: index_dip_fe: NaN in 1.0 s (4 % of the trial): TIP2 missing longer than ...",
           topic="angle", fraction=0.04)
    w.note("static.c3d: labels: CAP <- Subject:CAP, ... (prefix dropped)", topic="labels")
    for n in w: print(n.kind, n.message)

Warnings of one cause found in several places (the hand frame lost in three takes, by two methods) are
said once: `warn(detail, cause=...)` keeps the cause apart from where it was found, and `grouped()` (what
`lines()`, the report and the wizard show) joins the places of one cause into one line.
"""
from __future__ import annotations

from dataclasses import dataclass

KINDS = ("warning", "note")


@dataclass(frozen=True)
class Notice:
    """One line: message (plain words, starting with the file, trial or angle it is about); kind 'warning'
    (something in the data that the user should know and may fix) or 'note' (how the input was read);
    topic: a short code ('labels', 'frame', 'angle', 'range', 'speed', 'units', 'size', 'side', 'order',
    'identical', 'glove', 'duration', 'markers_are'); fraction: the share of the trial concerned, if any;
    cause: the reason, in words, shared by the notices that `Warnings.grouped` joins into one (empty: not
    grouped); detail: the message without the cause (where it was found)."""

    message: str
    kind: str = "warning"
    topic: str = ""
    fraction: float | None = None
    cause: str = ""
    detail: str = ""

    def line(self) -> str:
        return f"handcal: {self.kind}: {self.message}"

    def to_dict(self) -> dict:
        return {"kind": self.kind, "topic": self.topic, "message": self.message,
                **({"fraction": float(self.fraction)} if self.fraction is not None else {}),
                **({"cause": self.cause} if self.cause else {})}


class Warnings:
    """An ordered list of Notices without repeats (the same message twice is kept once)."""

    def __init__(self, items=()):
        self._items: list[Notice] = []
        self._seen: set[tuple[str, str]] = set()
        for n in items:
            self.add(n)

    def add(self, notice: Notice) -> None:
        key = (notice.kind, notice.message)
        if key not in self._seen:
            self._seen.add(key)
            self._items.append(notice)

    def warn(self, message: str, topic: str = "", fraction: float | None = None, cause: str = "") -> None:
        """message: what and where; cause (optional): why, shared with other warnings of the same cause.
        The line is "<message>: <cause>"."""
        detail = " ".join(str(message).split())
        cause = " ".join(str(cause).split())
        full = f"{detail}: {cause}" if cause else detail
        self.add(Notice(full, "warning", topic, fraction, cause, detail if cause else ""))

    def note(self, message: str, topic: str = "") -> None:
        self.add(Notice(" ".join(str(message).split()), "note", topic))

    def extend(self, other) -> None:
        for n in other:
            self.add(n)

    def __iter__(self):
        return iter(tuple(self._items))

    @property
    def count(self) -> int:
        return len(self._items)

    @property
    def warnings(self) -> tuple[Notice, ...]:
        return tuple(n for n in self._items if n.kind == "warning")

    @property
    def notes(self) -> tuple[Notice, ...]:
        return tuple(n for n in self._items if n.kind == "note")

    def of_topic(self, topic: str) -> tuple[Notice, ...]:
        return tuple(n for n in self._items if n.topic == topic)

    def grouped(self) -> tuple[Notice, ...]:
        """The notices with those of one cause (same kind, topic and cause) joined into one, at the place of
        the first: "<Cause>, in N places: <detail>; <detail>; ..." (fraction: the largest). A cause found
        once keeps its own line."""
        groups: dict[tuple, list[Notice]] = {}
        for n in self._items:
            groups.setdefault((n.kind, n.topic, n.cause) if n.cause else (id(n),), []).append(n)
        out = []
        for items in groups.values():
            if len(items) == 1:
                out.append(items[0])
                continue
            first = items[0]
            fr = [n.fraction for n in items if n.fraction is not None]
            cause = first.cause[:1].upper() + first.cause[1:]
            msg = f"{cause}, in {len(items)} places: " + "; ".join(n.detail for n in items)
            out.append(Notice(msg, first.kind, first.topic, max(fr) if fr else None, first.cause, msg))
        return tuple(out)

    def lines(self) -> list[str]:
        """`handcal: warning: ...` / `handcal: note: ...`, in the order found, one line per cause (grouped)."""
        return [n.line() for n in self.grouped()]

    def to_list(self) -> list[dict]:
        return [n.to_dict() for n in self._items]


def sink(warnings: "Warnings | None") -> Warnings:
    """The collector to add to: `warnings` itself, or a throw-away one when nobody listens."""
    return warnings if warnings is not None else Warnings()
