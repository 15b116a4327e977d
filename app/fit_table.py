"""Tables that fit their width: the accuracy and data-quality tables of the Processing and Review pages.

    tw = FitTable(columns, rows, font)      # a read-only QTableWidget, its columns fitted again on every resize
    fill_table_tabs(tab_widget, page_tables(controller, result), font)   # a tab per table: caption + FitTable
    view = summary_view(); view.setPlainText(summary_notes(result))     # the Summary tab: the rest, wrapped

At 1024 x 700 the tables scrolled sideways (the headers set the widths: "angles NaN (%)", "paper Δ mean ±
SD (°)"). A FitTable sizes each column to its figures; a header wider than its figures wraps at its words onto
more lines; where that is still too wide, the widest columns (the long texts: a take's name, the coupling's
candidates and source) are narrowed together and their cells wrap at their words. Nothing is cut: only when
even that does not fit does the table scroll sideways. A fitted table leaves MARGIN_PX beside its columns.
The Summary tab scrolled sideways too (the command line's text, its coupling table 240 characters wide): it
shows what the summary says besides the tables (`summary_notes`), wrapped at its width.
"""
from __future__ import annotations

from PySide6 import QtCore, QtGui, QtWidgets

from handcal.app.style import text_label

PAD_PX = 9           # a column's room around its text (the cell's margins, 3 px a side, and the grid)
MARGIN_PX = 12       # room left beside the fitted columns: a font a little wider than the one measured still fits


def wrap_words(text: str, width: int, metrics: QtGui.QFontMetrics) -> str:
    """`text` with newlines between its words so that no line is wider than `width` px where a word allows."""
    lines: list[str] = []
    for word in str(text).split():
        if lines and metrics.horizontalAdvance(f"{lines[-1]} {word}") <= width:
            lines[-1] = f"{lines[-1]} {word}"
        else:
            lines.append(word)
    return "\n".join(lines)


def _widest_word(text: str, metrics: QtGui.QFontMetrics) -> int:
    return max((metrics.horizontalAdvance(w) for w in str(text).split()), default=0)


def column_widths(figures: list, headers: list, header_words: list, cell_words: list, available: int) -> list:
    """Each column's width (px) within `available`: its widest cell, widened to its header's one line where
    all fit; else each header wraps at its words (never narrower than its widest word), the spare room shared
    out among the headers still wrapped; if that is still too wide, the widest columns are narrowed together
    (their cells wrap at their words), none below its widest word: only then does the sum exceed `available`.
    figures, headers, header_words, cell_words: per column, the widest cell on one line, the header on one
    line, the header's widest word, the cells' widest word (px, padding included)."""
    full = [max(f, h) for f, h in zip(figures, headers)]
    if sum(full) <= available:
        return full
    need = [max(f, w) for f, w in zip(figures, header_words)]
    spare = available - sum(need)
    if spare >= 0:
        want = [a - b for a, b in zip(full, need)]
        total = sum(want)
        return [n + (spare * w) // max(total, 1) for n, w in zip(need, want)]
    floor = [min(n, max(c, w)) for n, c, w in zip(need, cell_words, header_words)]
    capped = lambda cap: [max(lo, min(n, cap)) for lo, n in zip(floor, need)]
    lo, hi = 0, max(need)          # the widest cap whose columns fit: the widest narrowed first
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if sum(capped(mid)) <= available:
            lo = mid
        else:
            hi = mid - 1
    return capped(lo)


class FitTable(QtWidgets.QTableWidget):
    """A read-only table of `rows` under `columns` (figures as text; a float to 2 decimals) whose columns are
    fitted to its width on every resize (`column_widths`)."""

    def __init__(self, columns, rows, font: QtGui.QFont | None = None, parent=None):
        super().__init__(len(rows), len(columns), parent)
        if font is not None:
            self.setFont(font)
            self.horizontalHeader().setFont(font)
        self._headers = [str(c) for c in columns]
        self.setHorizontalHeaderLabels(self._headers)
        for i, row in enumerate(rows):
            for j, v in enumerate(row):
                text = f"{v:.2f}" if isinstance(v, float) else ("" if v is None else str(v))
                self.setItem(i, j, QtWidgets.QTableWidgetItem(text))
        self.verticalHeader().setVisible(False)
        self.verticalHeader().setDefaultSectionSize(21)
        self.setEditTriggers(QtWidgets.QAbstractItemView.NoEditTriggers)
        self.setWordWrap(True)
        self.setTextElideMode(QtCore.Qt.ElideNone)
        head = self.horizontalHeader()
        head.setSectionResizeMode(QtWidgets.QHeaderView.Interactive)
        head.setDefaultAlignment(QtCore.Qt.AlignCenter)
        head.setMinimumSectionSize(10)
        self._fitting = False
        self.fit_columns()

    def fit_columns(self) -> None:
        """Columns fitted to the viewport's width, the headers wrapped to their columns, the rows' heights to
        their (wrapped) text."""
        if self._fitting or self.columnCount() == 0:
            return
        self._fitting = True
        try:
            fm, hfm = self.fontMetrics(), QtGui.QFontMetrics(self.horizontalHeader().font())
            n = self.columnCount()
            figures = []
            for j in range(n):
                cells = [self.item(i, j).text() for i in range(self.rowCount()) if self.item(i, j) is not None]
                figures.append(max((fm.horizontalAdvance(t) for t in cells), default=0) + PAD_PX)
            headers = [hfm.horizontalAdvance(h) + PAD_PX for h in self._headers]
            words = [_widest_word(h, hfm) + PAD_PX for h in self._headers]
            cell_words = [max((_widest_word(self.item(i, j).text(), fm) for i in range(self.rowCount())
                               if self.item(i, j) is not None), default=0) + PAD_PX for j in range(n)]
            # room for a vertical scroll bar kept (the wrapped rows may need one once fitted), and a margin
            available = (self.width() - 2 * self.frameWidth() - self.verticalScrollBar().sizeHint().width() - 2
                         - MARGIN_PX)
            widths = column_widths(figures, headers, words, cell_words, available)
            for j, (w, h) in enumerate(zip(widths, self._headers)):
                self.setColumnWidth(j, w)
                item = self.horizontalHeaderItem(j)
                if item is not None:
                    item.setText(wrap_words(h, w - PAD_PX, hfm))
                    item.setToolTip(h)
            self.resizeRowsToContents()
        finally:
            self._fitting = False

    def resizeEvent(self, event):
        super().resizeEvent(event)
        self.fit_columns()


def fill_table_tabs(tabs: QtWidgets.QTabWidget, tables, font: QtGui.QFont | None = None) -> list:
    """A tab per table (handcal.calibration.checks.verdict.ReviewTable: the paper's caption above a FitTable),
    titled `t.tab`, its tooltip the caption. Returns [(full title, short title)] for the tab bar's fitting."""
    titles = []
    for t in tables:
        columns, rows = t.columns, t.rows
        w = QtWidgets.QWidget()
        lay = QtWidgets.QVBoxLayout(w)
        lay.setContentsMargins(2, 2, 2, 2)
        lay.addWidget(text_label(t.title, "hint"))
        lay.addWidget(FitTable(columns, rows, font), 1)
        tabs.addTab(w, t.tab)
        tabs.setTabToolTip(tabs.count() - 1, t.title)
        titles.append((t.tab, t.tab.split(":")[0]))
    return titles


def page_tables(controller, result, verdict) -> list:
    """The tables the Processing and Review pages show of `result`: the verdict's (`ReviewTable`: the paper's
    captions, plain row labels; the result's own where `verdict` is None or has none), the data-quality table's
    takes named by their wizard step (`plain_takes`)."""
    from handcal.calibration.checks.verdict import ReviewTable

    tables = list(verdict.tables) if verdict is not None else []
    if not tables:                  # no verdict: the result's own tables, as they are
        tables = [ReviewTable(k, k, t.get("title", k), tuple(t.get("columns", [])),
                              tuple(tuple(row) for row in t.get("rows", [])))
                  for k, t in result.tables.items()]
    out = []
    for t in tables:
        if t.key == "gaps" and t.columns and t.columns[0] == "trial":
            columns, rows = plain_takes(controller, t.columns, t.rows)
            t = ReviewTable(t.key, t.tab, t.title, columns, rows)
        out.append(t)
    return out


def plain_takes(controller, columns, rows) -> tuple:
    """(columns, rows) of the data-quality table with each take named by its wizard step ("Validation 1: open
    and close the hand", "... (take 2)") in place of its file name; the movement column is then redundant."""
    c = controller
    by_take = {st.trial.name: st.step for st in c.takes.trials.values() if st.trial is not None}
    drop = 1 if len(columns) > 1 and columns[1] == "movement" else 0

    def title(name):
        step = by_take.get(name) or (c.takes.trials[name].step if name in c.takes.trials else None)
        if step is None:
            base, _, n = name.rpartition("_")
            step = c.takes.trials[base].step if n.isdigit() and base in c.takes.trials else None
            return f"{step.title} (take {n})" if step is not None else name
        n = name[len(step.name) + 1:] if name != step.name else ""
        return step.title + (f" (take {n})" if n.isdigit() else "")
    columns = ("recording",) + tuple(columns[1 + drop:])
    rows = tuple((title(str(r[0])),) + tuple(r[1 + drop:]) for r in rows)
    return columns, rows


def fit_tab_titles(tabs: QtWidgets.QTabWidget, titles: list) -> None:
    """The tabs titled in full ("Table 4: glove accuracy"), shortened ("Table 4") when the tab bar would not
    fit the tab widget's own width (the caption above each table and the tab's tooltip keep the full title).
    titles: [(full, short)] per tab."""
    if len(titles) != tabs.count():
        return
    for i, (full, _) in enumerate(titles):
        tabs.setTabText(i, full)
    if tabs.tabBar().sizeHint().width() > tabs.width() - 4:
        for i, (_, short) in enumerate(titles):
            tabs.setTabText(i, short)


SUMMARY_HINT = "The tables are in the tabs before this one."
PRINTED_PLACE = "the validation table above"        # `validator.validated_line`'s words, printed under the table


def summary_notes(result) -> str:
    """The result's summary text (what `handcal process` prints) less the tables the tabs show, each as
    `render_text` printed it: what the verdict judges against, the lag, the takes' offsets, what was skipped;
    then SUMMARY_HINT; where the printed text points at the validation table "above", it names its tab; the
    glove zero's line says where the calibration's zero came from (`glove_zero_words`) without the command
    line's option ("(--glove-zero weighted)": no choice in the wizard), a calibration without it "not recorded".
    A table not found in the text (an older result's) leaves the text as it is."""
    from handcal.calibration.checks.validation import Table, render_text
    from handcal.calibration.checks.verdict import TABS
    from handcal.calibration.vocabulary import GLOVE_ZERO_LINE, glove_zero_words

    text = result.summary_text
    for t in result.tables.values():
        block = render_text(Table(t.get("title", ""), tuple(t.get("columns", ())),
                                  tuple(tuple(str(c) for c in r) for r in t.get("rows", ()))))
        text = text.replace(block + "\n", "", 1)
    rest = "\n".join(line.rstrip() for line in text.strip().splitlines())
    rest = rest.replace(PRINTED_PLACE, f"the {TABS['validators'].split(':')[0]} tab")   # here a tab before this one
    if rest:        # the printed glove zero line (with the command line's option) left out, the wizard's first
        cal = result.calibration
        zero = f"{GLOVE_ZERO_LINE}" + glove_zero_words(cal.get("glove_zero"), option=False,
                                                       calibrated_against=cal.get("calibrated_against"))
        rest = "\n".join([zero, *(x for x in rest.splitlines() if not x.startswith(GLOVE_ZERO_LINE))])
    return f"{rest}\n\n{SUMMARY_HINT}" if rest else SUMMARY_HINT


def summary_view() -> QtWidgets.QPlainTextEdit:
    """The Summary tab's read-only text, wrapped at its width: it never scrolls sideways."""
    view = QtWidgets.QPlainTextEdit()
    view.setReadOnly(True)
    view.setLineWrapMode(QtWidgets.QPlainTextEdit.WidgetWidth)
    view.setHorizontalScrollBarPolicy(QtCore.Qt.ScrollBarAlwaysOff)
    return view
