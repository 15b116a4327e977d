"""The label mapping table: a lab file's (or LSL stream's) marker labels beside handcal's, editable.

    dlg = LabelMapDialog(controller, labels, seen={label: "98 %"}, current=map, where="static.tsv")
    dlg.accepted -> dlg.result_map()   spec label -> file label (+ "dorsum": [labels]), for
                                       controller.devices.set_files_label_map / set_lsl_label_map

One row per label of the file, in its order (a row that renames is tinted): how much of the take it
was seen, the handcal label it is taken as (or "not used", or "dorsum cluster": a marker rigid with the back of the hand that helps carry
the hand frame), and how that was found. "Start from" fills the table with the map in use, the
suggestions (`controller.devices.suggest_labels`: presets, same names, words such as `R_Index_PIP`), a preset,
or no map. Every edit is checked by the back end (`controller.devices.check_label_map_for`): a label chosen
twice, or a map the labels do not fit, is said under the table and the map cannot be used. Under the table:
what the chosen method can compute with the map (`controller.marker_support_for`); a map that allows no
angle at all (no hand frame) cannot be used either.

`open_file_label_map(controller, path, parent)`: the table on a lab file's labels (Devices and Markers
pages); using it makes the map the session's files map and the file the one the markers are checked with.
"""
from __future__ import annotations

from PySide6 import QtGui, QtWidgets

from handcal.app.style import set_state_label, text_label
from handcal.core.errors import InputError
from handcal.hand_model.marker_labels import SPEC_LABELS

NOT_USED = "(not used)"
DORSUM = "dorsum"
DORSUM_TEXT = "dorsum cluster (back of the hand)"
_DIGIT = {"1": "thumb", "2": "index", "3": "middle", "4": "ring", "5": "little"}
_JOINT = {"MCP": "knuckle", "PIP": "middle joint", "DIP": "end joint", "TIP": "nail", "CMC": "base", "IP": "end joint"}
HAND_FRAME = ("CAP", "MCP2", "MCP3", "MCP4", "MCP5")


def marker_words(label: str) -> str:
    """'PIP2' -> 'index middle joint', 'CAP' -> 'back of the hand'."""
    if label == "CAP":
        return "back of the hand"
    joint, digit = label[:-1], label[-1:]
    return f"{_DIGIT.get(digit, '?')} {_JOINT.get(joint, joint)}"


class LabelMapDialog(QtWidgets.QDialog):
    """The mapping table (see the module docstring). `required`: the spec labels the marker set needs
    (said when missing); `accept_text`: the button that uses the map."""

    def __init__(self, controller, labels, seen: dict | None = None, current: dict | None = None,
                 where: str = "", required=(), accept_text: str = "Use this map", parent=None):
        super().__init__(parent)
        self.controller = controller
        self.labels = tuple(labels)
        self.seen = dict(seen or {})
        self.current = dict(current) if current else None
        self.required = tuple(required)
        self.setWindowTitle("Marker labels" + (f": {where}" if where else ""))
        self.resize(800, 640)
        intro = text_label(
            "Each label of the lab's markers (left) is taken as one of handcal's marker labels (right). "
            "Suggestions are filled in; change any of them. A marker on the back of the hand that is none "
            "of ours can help carry the hand frame as \u201cdorsum cluster\u201d." + (f"\nFrom: {where}" if where else ""))
        self.start = QtWidgets.QComboBox()
        if self.current:
            self.start.addItem("the map in use", "current")
        self.start.addItem("suggestions from the labels", "suggest")
        for name in controller.devices.label_presets():
            self.start.addItem(f"preset {name}", f"preset:{name}")
        self.start.addItem("no map (the labels as they are)", "none")
        srow = QtWidgets.QHBoxLayout()
        srow.addWidget(QtWidgets.QLabel("Start from:"))
        srow.addWidget(self.start, 1)
        self.table = QtWidgets.QTableWidget(len(self.labels), 4)
        self.table.setHorizontalHeaderLabels(["Label in the lab's data", "Seen", "handcal label", "How found"])
        self.table.verticalHeader().setVisible(False)
        self.table.setSelectionMode(QtWidgets.QAbstractItemView.NoSelection)
        self.table.setEditTriggers(QtWidgets.QAbstractItemView.NoEditTriggers)
        hh = self.table.horizontalHeader()
        hh.setSectionResizeMode(0, QtWidgets.QHeaderView.ResizeToContents)
        hh.setSectionResizeMode(1, QtWidgets.QHeaderView.ResizeToContents)
        hh.setSectionResizeMode(2, QtWidgets.QHeaderView.ResizeToContents)
        hh.setSectionResizeMode(3, QtWidgets.QHeaderView.Stretch)
        self.combos: dict[str, QtWidgets.QComboBox] = {}
        self._how: dict[str, str] = {}
        for row, lab in enumerate(self.labels):
            item = QtWidgets.QTableWidgetItem(lab)
            self.table.setItem(row, 0, item)
            self.table.setItem(row, 1, QtWidgets.QTableWidgetItem(self.seen.get(lab, "")))
            combo = QtWidgets.QComboBox()
            combo.addItem(NOT_USED, None)
            for spec in SPEC_LABELS:
                combo.addItem(f"{spec}  ({marker_words(spec)})", spec)
            combo.addItem(DORSUM_TEXT, DORSUM)
            combo.setMaxVisibleItems(24)
            combo.currentIndexChanged.connect(lambda _i, lab_=lab: self._edited(lab_))
            self.combos[lab] = combo
            self.table.setCellWidget(row, 2, combo)
            self.table.setItem(row, 3, QtWidgets.QTableWidgetItem(""))
        self.summary = text_label("")
        self.problem = text_label("", "fieldError")
        self.buttons = QtWidgets.QDialogButtonBox()
        self.use_btn = self.buttons.addButton(accept_text, QtWidgets.QDialogButtonBox.AcceptRole)
        self.cancel_btn = self.buttons.addButton(QtWidgets.QDialogButtonBox.Cancel)
        self.buttons.accepted.connect(self.accept)
        self.buttons.rejected.connect(self.reject)
        lay = QtWidgets.QVBoxLayout(self)
        lay.addWidget(intro)
        lay.addLayout(srow)
        lay.addWidget(self.table, 1)
        lay.addWidget(self.summary)
        lay.addWidget(self.problem)
        lay.addWidget(self.buttons)
        self.start.currentIndexChanged.connect(self._start_changed)
        self._start_changed()

    # ------------------------------------------------------------------ filling
    def _start_changed(self, _index=None) -> None:
        key = self.start.currentData()
        c = self.controller
        if key == "none":
            match = c.devices.check_label_map_for(self.labels, {})
            rows = {f: s for s, f in match.mapping.items()}
            how = {f: match.how[s] for s, f in match.mapping.items()}
        else:
            given = self.current if key == "current" else key.split(":", 1)[1] if key.startswith("preset:") else None
            sug = c.devices.suggest_labels(self.labels, given)
            rows = {f: s for s, f in sug.mapping.items()}
            rows.update({f: DORSUM for f in sug.dorsum})
            how = {f: sug.how.get(s, "") for s, f in sug.mapping.items()}
            how.update({f: "given" if key != "suggest" else "" for f in sug.dorsum})
        for lab, combo in self.combos.items():
            combo.blockSignals(True)
            i = combo.findData(rows.get(lab))
            combo.setCurrentIndex(max(i, 0))
            combo.blockSignals(False)
        self._how = {lab: how.get(lab, "") if lab in rows else "" for lab in self.labels}
        self._refresh()

    def set_choice(self, label: str, spec: str | None) -> None:
        """Take file label `label` as spec label `spec` ('dorsum' for the cluster, None: not used)."""
        combo = self.combos[label]
        i = combo.findData(spec)
        if i < 0:
            raise KeyError(spec)
        combo.setCurrentIndex(i)

    def choice(self, label: str):
        return self.combos[label].currentData()

    def _edited(self, label: str) -> None:
        self._how[label] = "edited"
        self._refresh()

    # ------------------------------------------------------------------ result
    def result_map(self) -> dict:
        """spec label -> file label for every row taken as a spec label under another name, and `dorsum`:
        the cluster's labels. Rows under their own spec name need no entry."""
        out, dorsum = {}, []
        for lab, combo in self.combos.items():
            spec = combo.currentData()
            if spec == DORSUM:
                dorsum.append(lab)
            elif spec is not None and spec != lab:
                out[spec] = lab
        if dorsum:
            out[DORSUM] = dorsum
        return out

    def _duplicates(self) -> list[str]:
        taken: dict[str, list[str]] = {}
        for lab, combo in self.combos.items():
            spec = combo.currentData()
            if spec not in (None, DORSUM):
                taken.setdefault(spec, []).append(lab)
        return [f"{spec} is chosen for {', '.join(labs)}: take it from one label only"
                for spec, labs in taken.items() if len(labs) > 1]

    def _refresh(self) -> None:
        renamed = QtGui.QColor(255, 244, 204)
        for row, lab in enumerate(self.labels):
            self.table.item(row, 3).setText(self._how.get(lab, ""))
            self.table.item(row, 3).setToolTip(self._how.get(lab, ""))
            spec = self.combos[lab].currentData()
            tint = renamed if spec is not None and spec != lab else QtGui.QColor("white")
            for k in (0, 1, 3):
                self.table.item(row, k).setBackground(tint)
        problems = self._duplicates()
        match = None
        if not problems:
            try:
                match = self.controller.devices.check_label_map_for(self.labels, self.result_map())
            except InputError as exc:           # the map does not fit these labels
                problems.append(str(exc))
        self.problem.setText("\n".join(problems))
        self.problem.setVisible(bool(problems))
        self.use_btn.setEnabled(not problems)
        if match is None:
            self.summary.setText("")
            return
        found = [s for s in SPEC_LABELS if s in match.mapping]
        frame = [s for s in HAND_FRAME if s in match.mapping] + [f"dorsum:{d}" for d in match.dorsum]
        need = [s for s in self.required if s not in match.mapping]
        lines = [f"{len(found)} of handcal's {len(SPEC_LABELS)} labels found."]
        lines.append("Hand frame from: " + (", ".join(frame) if len(frame) >= 3 else
                                            f"{', '.join(frame) or 'nothing'} - it needs three markers on the "
                                            "back of the hand (CAP, MCP2-MCP5 or a dorsum cluster)"))
        if need:
            lines.append(f"The marker set needs {', '.join(need)}: not mapped.")
        own = [f for s, f in match.mapping.items() if self.combos.get(f) is not None
               and self.combos[f].currentData() is None]
        if own:
            lines.append(f"{', '.join(own)}: a label equal to one of handcal's is always taken as it.")
        state = "ok" if len(frame) >= 3 and not need else "warn"
        support = self.controller.marker_support_for(self.labels, self.result_map())
        if support.hand_frame:                          # what the method can compute from this map
            lines.append(support.headline())
        if support.level == "none":
            state = "bad"
            self.use_btn.setEnabled(False)
            self.problem.setText("This map cannot be used: no angle could be computed from these markers. Map "
                                 "the back-of-the-hand markers, or choose a file (stream) that has them.")
            self.problem.setVisible(True)
        set_state_label(self.summary, "\n".join(lines), state)


def seen_text(fraction: float | None, n_gaps: int | None = None, longest_s: float | None = None) -> str:
    """'98 %, 3 gaps (longest 0.4 s)' for the Seen column."""
    if fraction is None:
        return ""
    text = f"{100.0 * fraction:.0f} %"
    if n_gaps:
        text += f", {n_gaps} gap{'s' if n_gaps > 1 else ''}"
        if longest_s:
            text += f" (longest {longest_s:.1f} s)"
    return text



def open_file_label_map(controller, path, parent, on_done=None):
    """Read a lab file's labels and open the mapping table on them. Using the map sets it as the files map
    and notes the file as checked (what the markers allow is judged from it before the first take);
    on_done(error or None) then. Returns (dialog, None), or (None, the one-line reason the file cannot be read)."""
    try:
        survey = controller.devices.survey_marker_file(path)
    except (InputError, OSError) as exc:
        return None, str(exc)
    seen = {s.label: seen_text(s.seen_fraction, s.n_gaps, s.longest_gap_s) for s in survey.labels}
    where = f"{survey.path.name} ({survey.format}, {survey.n_frames} frames at {survey.rate_hz:g} Hz)"
    labels = [s.label for s in survey.labels]
    dlg = LabelMapDialog(controller, labels, seen, controller.devices.files_label_map() or None, where,
                         controller.required_markers(), parent=parent)

    def used():
        error = None
        try:
            controller.devices.set_files_label_map(dlg.result_map())
            controller.marker_check.note_checked_file(labels, survey.path.name)
        except InputError as exc:
            error = str(exc)
        if on_done is not None:
            on_done(error)
    dlg.accepted.connect(used)
    dlg.open()
    return dlg, None
