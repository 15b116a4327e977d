"""Tables that fit their width (app/fit_table.py): the column widths with known answers, and at 1024 x 700 the
Processing page's and Review page's tables without a sideways scroll and with nothing cut."""
from __future__ import annotations

import pytest

from handcal.app.fit_table import SUMMARY_HINT, column_widths


def test_column_widths_keep_one_line_where_all_fit():
    assert column_widths([50, 40], [60, 30], [30, 30], [20, 10], 200) == [60, 40]


def test_headers_wrap_first_and_share_the_spare_room():
    # one line: 50 + 200 = 250 > 150; wrapped headers need 50 + 80 = 130: the 20 px spare all to column 2's
    assert column_widths([50, 40], [50, 200], [30, 80], [20, 10], 150) == [50, 100]
    # shared in proportion to what each header still lacks (10 and 120 px of 20 spare: 1 and 18)
    assert column_widths([50, 40], [60, 200], [30, 80], [20, 10], 150) == [51, 98]


def test_the_widest_columns_narrow_together_down_to_their_widest_word():
    # needs 30, 300, 200 (530) in 330: the cap falls to 150 for both long texts (30 + 150 + 150)
    assert column_widths([30, 300, 200], [20, 20, 20], [20, 20, 20], [25, 60, 60], 330) == [30, 150, 150]
    # no cap fits: every column at its floor (its widest word), the table then scrolls
    assert column_widths([30, 300, 200], [20, 20, 20], [20, 20, 20], [25, 90, 90], 100) == [25, 90, 90]


pytest.importorskip("pytestqt")

MARGIN_PX = 12        # the least room a fitted table leaves beside its columns
HEADER_LINES = 4      # a header wrapped onto at most this many lines at 1024 x 700 (the coupling's was 7)


@pytest.fixture(scope="module")
def processed(tmp_path_factory):
    from handcal.calibration.pipeline import process_session
    from tests.helpers_wizard import simulator_session
    folder = simulator_session(tmp_path_factory, "fit_table", seed=1, duration_scale=0.3, occlusion=0.02,
                               validation_repeats=1)
    return process_session(folder)


def _check_tables(tabs, qapp, where, size):
    from PySide6 import QtGui, QtWidgets

    seen = 0
    for i in range(tabs.count()):
        tabs.setCurrentIndex(i)
        for _ in range(3):
            qapp.processEvents()
        tw = tabs.widget(i).findChild(QtWidgets.QTableWidget)
        if tw is None:                                # the summary text: the rest, wrapped, never sideways
            text = tabs.widget(i)
            assert tabs.tabText(i) == "Summary" and text.horizontalScrollBar().maximum() == 0, (where, size)
            assert "glove-to-tracker lag" in text.toPlainText() and "-----" not in text.toPlainText()
            continue
        seen += 1
        assert tw.horizontalScrollBar().maximum() == 0, (where, size, tabs.tabText(i))
        # a margin: a font a little wider than this one's still fits (the coupling table had 2 px to spare)
        spare = tw.viewport().width() - sum(tw.columnWidth(j) for j in range(tw.columnCount()))
        assert spare >= MARGIN_PX, (where, size, tabs.tabText(i), spare)
        head = tw.horizontalHeader()
        lines = head.height() / QtGui.QFontMetrics(head.font()).lineSpacing()
        assert lines <= HEADER_LINES + 0.7, (where, size, tabs.tabText(i), lines)       # + the header's padding
        fm = QtGui.QFontMetrics(tw.font())
        for j in range(tw.columnCount()):
            for r in range(tw.rowCount()):
                text = tw.item(r, j).text()
                for word in text.split():                 # a figure may wrap, never be cut
                    assert fm.horizontalAdvance(word) <= tw.columnWidth(j), (where, size, tabs.tabText(i), text)
                rect = tw.visualItemRect(tw.item(r, j))
                need = fm.boundingRect(0, 0, rect.width() - 6, 10000, 0x1000, text).height()    # Qt.TextWordWrap
                assert need <= rect.height(), (where, size, tabs.tabText(i), text, need, rect.height())
    return seen


def test_the_processing_and_review_tables_fit_at_1024_by_700(processed, qtbot, qapp, tmp_path):
    from tests.helpers_wizard import open_review, review_wizard, save_shot

    w = review_wizard(qtbot, qapp, tmp_path)
    review = open_review(w, processed)
    review.main_tabs.setCurrentIndex(2)
    for size in ((1024, 700), (1400, 900), (1024, 700)):          # and back: after a resize
        w.resize(*size)
        for _ in range(5):
            qapp.processEvents()
        assert _check_tables(review.tables, qapp, "review", size) >= 5
        save_shot(w, f"review_tables_{size[0]}", tmp_path)
    w.setStartId(w.page_ids["processing"])
    w.restart()
    page = w.currentPage()
    page._show_result(processed)
    for size in ((1024, 700), (1400, 900), (1024, 700)):          # and back: after a resize
        w.resize(*size)
        for _ in range(5):
            qapp.processEvents()
        assert _check_tables(page.tables, qapp, "processing", size) >= 5
        assert page.tables.tabText(page.tables.count() - 1) == "Summary"
        page.tables.setCurrentIndex(0)
        save_shot(w, f"processing_tables_{size[0]}", tmp_path)
    assert page.summary.toPlainText().endswith(SUMMARY_HINT)


def test_the_summary_tab_keeps_what_the_tables_do_not_say(processed):
    """summary_notes: the summary text less every table the tabs show; the lines besides them kept as printed."""
    from handcal.app.fit_table import summary_notes

    notes = summary_notes(processed)
    rest = processed.summary_text.splitlines()[-3:]          # the glove's zero, the validator's line, the lag
    assert rest[0].startswith("glove zero: ") and "the validation table above" in rest[1]
    # the command line's option is not the wizard's: it has no glove-zero choice (it uses the default)
    assert rest[0].endswith(" (--glove-zero weighted)") and "--glove-zero" not in notes
    assert notes.splitlines()[:3] == [rest[0].removesuffix(" (--glove-zero weighted)"),
                                      rest[1].replace("the validation table above", "the Validation tab"), rest[2]]
    assert "Table 2" not in notes and "DIP-PIP coupling" not in notes and notes.endswith(SUMMARY_HINT)


@pytest.mark.parametrize("source", ["weighted", "static", "target", None])
@pytest.mark.parametrize("printed", [True, False])
def test_the_summary_tab_says_where_the_glove_s_zero_came_from_without_the_cli_s_option(processed, source, printed):
    """The Summary tab's glove zero line: where the zero came from, read from the calibration's `glove_zero`, in
    the vocabulary's words, and never the command line's option (the wizard has none); a calibration without
    `glove_zero` (a file made before it was recorded) says it is not recorded, whether or not the summary printed
    a glove zero line."""
    from dataclasses import replace

    from handcal.app.fit_table import summary_notes
    from handcal.calibration.vocabulary import glove_zero_words

    cli_line = next(x for x in processed.summary_text.splitlines() if x.startswith("glove zero: "))
    assert "(--glove-zero weighted)" in cli_line                 # the CLI's summary keeps its option
    cal = {k: v for k, v in processed.calibration.items() if k != "glove_zero"}
    if source is not None:
        cal["glove_zero"] = source
    against = cal["calibrated_against"]
    own = f"glove zero: {glove_zero_words(source, calibrated_against=against)}" if printed else None  # `process`'s
    text = "\n".join(x for x in (own if x == cli_line else x for x in processed.summary_text.splitlines()) if x)
    notes = summary_notes(replace(processed, calibration=cal, summary_text=text))
    said = [x for x in notes.splitlines() if x.startswith("glove zero: ")]
    assert said == [f"glove zero: {glove_zero_words(source, option=False, calibrated_against=against)}" if source else
                    "glove zero: not recorded (a calibration file made before handcal recorded it)"], said
    assert "--glove-zero" not in notes and "(--" not in notes, notes
