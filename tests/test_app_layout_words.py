"""Layout and words at 1024 x 700 and 1280 x 800: marker labels that do not overlap, live plots without empty
panels or unitless axes, the plot grid that follows a resize, Review's reasons readable in full."""
from __future__ import annotations

import pytest

pytest.importorskip("pytestqt")

from PySide6 import QtCore  # noqa: E402

from tests.helpers_sim_clock import WAIT_MS  # noqa: E402
from handcal.core.notices import Warnings  # noqa: E402
from tests.helpers_wizard import open_wizard, save_shot  # noqa: E402

SIZES = ((1280, 800), (1024, 700))


def _settle(qapp, n=4):
    for _ in range(n):
        qapp.processEvents()


def _resize(w, qtbot, qapp, size):
    w.resize(*size)
    qtbot.waitUntil(lambda: w.size() == QtCore.QSize(*size), timeout=WAIT_MS)
    _settle(qapp)


def _on_page(w, qtbot, qapp, key):
    w.setStartId(w.page_ids[key])
    w.restart()
    _settle(qapp)
    return w.currentPage()


@pytest.fixture
def wizard(qtbot, qapp, tmp_path):
    w = open_wizard(qtbot, qapp, tmp_path)
    c = w.controller
    c.set_subject("S01", "right", 190, 85)
    c.devices.set_glove("simulated")
    c.devices.set_tracker("simulated")
    yield w
    c.shutdown()


def _overlaps(rects: dict) -> list:
    names = list(rects)
    return [(a, b) for i, a in enumerate(names) for b in names[i + 1:] if rects[a].intersects(rects[b])]


def test_marker_labels_do_not_overlap_in_the_picture_or_the_tracker_view(wizard, qtbot, qapp, tmp_path):
    page = _on_page(wizard, qtbot, qapp, "markers")
    assert page is wizard.markers_page
    qtbot.waitUntil(lambda: len([t for t in page.texts.values() if t.isVisible()]) >= 21, timeout=WAIT_MS)
    for size in SIZES + ((1100, 760), (1024, 700)):
        _resize(wizard, qtbot, qapp, size)
        page.poll()
        _settle(qapp)
        pic = page.picture_label_rects()
        assert len(pic) == 21
        spaced = {k: r.adjusted(-1.5, 0, 1.5, 0) for k, r in pic.items()}    # apart, not merely touching
        assert not _overlaps(spaced), (size, _overlaps(spaced))
        dots = page.picture_marker_rects()
        hit = [(lab, m) for lab, r in pic.items() for m, d in dots.items() if r.intersects(d)]
        assert not hit, (size, hit)                      # no label over a marker
        view = page.view_label_rects()
        assert len(view) >= 21
        assert not _overlaps(view), (size, _overlaps(view))
        save_shot(wizard, f"markers_{size[0]}x{size[1]}", tmp_path)



def _drawn_tick_labels(axis) -> list:
    """The tick labels an axis draws (pyqtgraph leaves out a label that would leave the axis' rectangle)."""
    from PySide6 import QtGui
    img = QtGui.QImage(8, 8, QtGui.QImage.Format.Format_ARGB32)
    painter = QtGui.QPainter(img)
    try:
        if axis.style["tickFont"]:
            painter.setFont(axis.style["tickFont"])
        specs = axis.generateDrawSpecs(painter)
    finally:
        painter.end()
    return [] if specs is None else [text for _, _, text in specs[2]]


def _grid_problems(plots) -> list:
    """The plot grids of a JointPlots: wider or taller than their views, or a plot outside its view."""
    out = []
    for name, view in (("joints", plots.joints_view), ("scatter", plots.scatter_view)):
        if not view.isVisible():
            continue
        g, vp = view.ci.geometry(), view.viewport().rect()
        if g.width() > vp.width() + 1 or g.height() > vp.height() + 1:
            out.append(f"{name}: grid {g.width():.0f}x{g.height():.0f} in a {vp.width()}x{vp.height()} view")
        for item in view.ci.items:
            r = item.mapRectToScene(item.boundingRect())
            if r.right() > vp.width() + 1 or r.bottom() > vp.height() + 1:
                out.append(f"{name}: {item.titleLabel.text!r} reaches {r.right():.0f},{r.bottom():.0f} "
                           f"in {vp.width()}x{vp.height()}")
    return out


@pytest.mark.parametrize("key", ["flexion", "pip_dip_fe", "thumb_mcp_ip_fe", "abad"])
def test_live_plots_fit_after_resizes_have_units_and_show_no_empty_plot(wizard, qtbot, qapp, tmp_path, key):
    page = _on_page(wizard, qtbot, qapp, key)
    plots = page.plots
    qtbot.waitUntil(lambda: plots.glove is not None and plots.glove.n > 30, timeout=WAIT_MS)
    qtbot.wait(600)
    for size in ((1280, 800), (1024, 700), (1400, 900), (1024, 700), (1100, 700), (1280, 800)):
        _resize(wizard, qtbot, qapp, size)
        qtbot.wait(250)
        _settle(qapp)
        assert not _grid_problems(plots), (size, _grid_problems(plots))
        words = page.quality.mapToGlobal(QtCore.QPoint(0, 0)).x() - \
            page.instructions.mapToGlobal(QtCore.QPoint(page.instructions.width(), 0)).x()
        assert words >= 12, (size, "what to do runs into the take's result", words)     # read as one sentence
        if plots.legend.isVisible() and plots.scatter_legend.isVisible():     # side by side: a gap between
            gap = plots.scatter_legend.mapTo(plots, QtCore.QPoint(0, 0)).x() - \
                plots.legend.mapTo(plots, QtCore.QPoint(plots.legend.width(), 0)).x()
            assert gap >= 6, (size, gap)
        for view, items in ((plots.joints_view, plots.joint_plots), (plots.scatter_view, plots.scatters)):
            if not view.isVisible():
                continue
            shown = [p for p in items if p.plot in view.ci.items]
            for p in shown:                               # a plot in the grid has something to show
                assert p.has_data(), (size, p.titles)
            texts = {}                                    # titles and axis labels: none over another
            for p in shown:
                texts[(p.title, "title")] = p.plot.titleLabel.sceneBoundingRect()
                for side in ("left", "right", "bottom"):
                    ax = p.plot.getAxis(side)
                    if ax.isVisible() and ax.label.isVisible() and ax.labelText:
                        texts[(p.title, side)] = ax.label.sceneBoundingRect()
            assert not _overlaps(texts), (size, _overlaps(texts))
            if view is plots.joints_view:                 # time values come with their unit, drawn
                bottoms = [p for p in shown if p.plot.getAxis("bottom").style["showValues"]]
                assert bottoms, size
                for p in bottoms:
                    drawn = _drawn_tick_labels(p.plot.getAxis("bottom"))
                    assert "0 s" in drawn and sum(x.endswith(" s") for x in drawn) == 1, (size, p.titles, drawn)
                for p in shown:                           # why an angle is not drawn: said inside its plot
                    if p.note_text:
                        inside = p.plot.vb.sceneBoundingRect().adjusted(-1, -1, 1, 1)
                        assert inside.contains(p.note.sceneBoundingRect()), (size, p.titles, p.note_text)
                        # drawn over the lines, on a ground of its own (it was written over the sensor's line)
                        assert p.note.parentItem() is p.top_view() and p.note.fill.color().alpha() > 0, p.titles
                hidden = [p.column for p in items if p.note_text and p not in shown]
                assert not hidden, (size, "not shown, and not said why:", hidden)
            else:                                         # the counts' unit under the grid's last row
                labels = {p.plot.getAxis("bottom").labelText for p in shown}
                assert labels <= {"raw (counts)", ""} and "raw (counts)" in labels, (size, labels)
        save_shot(wizard, f"live_{key}_{size[0]}x{size[1]}", tmp_path)


@pytest.mark.parametrize("key", ["pip_dip_fe", "flexion", "mcp_fe"])
def test_files_mode_shows_every_sensor_plot_after_resizes(wizard, qtbot, qapp, tmp_path, key):
    """Marker files from the lab's tracker: no live angles, each joint's sensor line; a joint without a
    sensor (DIP) has nothing to show and is left out, no sensor's plot is lost, at any window size."""
    from handcal.calibration.vocabulary import ANGLE_SENSOR, MOVEMENT_ANGLES
    c = wizard.controller
    c.devices.set_tracker("files")
    assert c.devices.files_mode
    page = _on_page(wizard, qtbot, qapp, key)
    plots = page.plots
    qtbot.waitUntil(lambda: plots.glove is not None and plots.glove.n > 30, timeout=WAIT_MS)
    qtbot.wait(400)
    want = [a for a in MOVEMENT_ANGLES[key] if ANGLE_SENSOR.get(a)]
    for size in ((1280, 800), (1024, 700), (1400, 900), (1024, 700), (1280, 800)):
        _resize(wizard, qtbot, qapp, size)
        qtbot.wait(250)
        _settle(qapp)
        assert not _grid_problems(plots), (size, _grid_problems(plots))
        shown = [p.column for p in plots.joint_plots if p.plot in plots.joints_view.ci.items]
        assert shown == want, (size, shown)
        for p in plots.joint_plots:
            if p.plot in plots.joints_view.ci.items:
                r = p.plot.mapRectToScene(p.plot.boundingRect())
                assert r.width() > 100 and r.height() > 40, (size, p.column, r)
        save_shot(wizard, f"files_{key}_{size[0]}x{size[1]}", tmp_path)


# ----------------------------------------------------------------- Review: reasons in full, a scale, one sign
@pytest.fixture(scope="module")
def processed(tmp_path_factory):
    from handcal.calibration.pipeline import process_session
    from tests.helpers_wizard import simulator_session
    folder = simulator_session(tmp_path_factory, "review_words", seed=1, duration_scale=0.3, occlusion=0.02,
                               validation_repeats=1)
    return process_session(folder)


def _review(w, result):
    c = w.controller
    c.processing.state.result, c.processing.state.stale = result, False
    w.setStartId(w.page_ids["review"])
    w.restart()
    assert w.currentPage() is w.review_page
    return w.review_page


def test_review_reasons_readable_in_full_with_a_scale_and_one_sign(processed, wizard, qtbot, qapp, tmp_path):
    import copy
    import re
    from dataclasses import replace

    from handcal.calibration.checks.verdict import review_verdict
    from handcal.calibration.vocabulary import ERROR_AXIS, NO_SD_ONE, sign_convention
    cal = copy.deepcopy(processed.calibration)
    lo, hi = cal["sensors"]["index_near"]["raw_range"]
    cal["sensors"]["index_near"]["raw_range"] = [lo, lo + 0.4 * (hi - lo)]        # a long reason
    cal["sensors"]["thumb_far"]["validation"].update(n=1, sd_deg=0.0)              # no SD to give
    by = {k: {**v, "thumb_far": replace(v["thumb_far"], n=1, sd_deg=0.0)} for k, v in processed.validation.items()}
    w_ = Warnings()
    for t in ("static", "mcp_fe", "flexion_v1"):
        w_.warn(f"{t}, reference angles: index_mcp_fe: NaN in 2.0 s (8 % of the trial)", topic="angle",
                fraction=0.08, cause="the hand frame lost (fewer than three dorsum markers seen)")
    result = replace(processed, calibration=cal, warnings=w_, validation=by)
    page = _review(wizard, result)
    v = review_verdict(result)
    # what the glove was validated against, said on the page (the verdict's validator: best by default)
    assert v.validated_against == "best"
    assert "(validated against the best angles)" in page.verdict.text()
    assert page.overview.horizontalHeaderItem(2).text().endswith("vs best")
    assert "against the best angles the session supports" in page.overview_hint.text()
    for size in SIZES + ((1100, 760), (1024, 700)):
        _resize(wizard, qtbot, qapp, size)
        page.main_tabs.setCurrentIndex(0)
        _settle(qapp)
        for text, cell, need in page.overview_why():            # wrapped in its cell, nothing cut
            assert need.height() <= cell.height() + 1 and need.width() <= cell.width(), (size, text, cell, need)
        save_shot(wizard, f"review_{size[0]}x{size[1]}", tmp_path)
    long = next(s for s in v.sensors if s.sensor == "index_near")
    assert len("; ".join(long.reasons)) > 60
    row = [s.sensor for s in v.sensors].index("index_near")
    page.overview.setCurrentCell(row, 0)
    assert "; ".join(long.reasons)[1:] in page.details.text()              # and in full below the table
    header = page.overview.horizontalHeaderItem(3)
    assert "\u221210\u00b0" in header.text() and "+10\u00b0" in header.text()   # the glyph's scale
    assert sign_convention("best") in header.toolTip() and "best \u2212 glove" in header.toolTip()
    mean, sd, _ = page.overview.item(row, 3).data(QtCore.Qt.UserRole)
    assert mean == long.mean_deg                                          # drawn in the convention it is said in
    thumb = [s.sensor for s in v.sensors].index("thumb_far")
    assert page.overview.item(thumb, 3).data(QtCore.Qt.UserRole)[1] is None   # no bar for an SD not computed
    page.overview.setCurrentCell(thumb, 0)
    assert re.search(r"mean error [^,]*, " + re.escape(NO_SD_ONE), page.details.text())   # why, said once
    assert "SD: no SD" not in page.details.text() and "SD 0.0" not in page.details.text()
    save_shot(wizard, "review_no_sd_1024x700", tmp_path)
    page.open_sensor_row(row)
    assert "mean error" in page.sensor_verdict.text() and "reads" in page.sensor_verdict.text()
    assert ERROR_AXIS in page.err_time.titleLabel.text and ERROR_AXIS in page.err_raw.titleLabel.text
    assert "\u00b0 vs best, mean error" in page.sensor_verdict.text()
    assert "best \u2212 glove blue" in page.err_time.titleLabel.text and len(page.err_time.listDataItems()) == 2
    for plot in (page.err_time, page.err_raw):      # reference − glove drawn over best − glove, thinner: both seen
        best, ref = plot.listDataItems()
        assert ref.zValue() > best.zValue(), plot
    best, ref = page.err_time.listDataItems()
    assert ref.opts["pen"].widthF() < best.opts["pen"].widthF() and ref.opts["pen"].style() == QtCore.Qt.DashLine
    save_shot(wizard, "review_sensor_1024x700", tmp_path)
    items = [page.warnings.item(i).text() for i in range(page.warnings.count())]
    assert len(items) == 1 and "in 3 places" in items[0] and "index_mcp_fe" not in items[0]
    page.main_tabs.setCurrentIndex(3)
    save_shot(wizard, "review_warnings_1024x700", tmp_path)


def test_every_page_fits_after_resizes(processed, wizard, qtbot, qapp, tmp_path):
    """Each page through a round of window sizes (larger, 1024 x 700, larger again, back): nothing clipped
    at 1280 x 800 nor at 1024 x 700, whichever size the page was laid out at before."""
    from tests.test_app_ui import clipped
    c = wizard.controller
    c.processing.state.result, c.processing.state.stale = processed, False
    problems = {}
    keys = ["subject", "devices", "glove_check", "markers"] + list(c.takes.trials) + ["processing", "review", "export"]
    for key in keys:
        page = _on_page(wizard, qtbot, qapp, key)
        for size in ((1400, 900), (1024, 700), (1280, 800), (1100, 760), (1024, 700)):
            _resize(wizard, qtbot, qapp, size)
            page.poll()
            _settle(qapp)
            if size in SIZES:
                found = clipped(wizard)
                if found:
                    problems[f"{key} {size}"] = found
        save_shot(wizard, f"resized_{key}_1024x700", tmp_path)
    assert not problems, "\n".join(f"{k}: {v}" for k, v in problems.items())


def test_a_time_axis_serves_only_the_plots_above_it_of_its_own_width(qtbot):
    """Rows of different spans (the abad page: MCP ab-ad | spread, then the little finger's one plot across)
    each get their own time values where the row below does not share their width."""
    from handcal.app.live_plots.page import JointPlots
    from handcal.calibration.vocabulary import MOVEMENT_ANGLES
    plots = JointPlots(MOVEMENT_ANGLES["abad"])
    qtbot.addWidget(plots)
    plots.resize(1000, 600)
    plots.show()
    qtbot.waitUntil(lambda: plots.joints_view.width() > 500, timeout=5000)
    cells = dict(zip((p.column for p in plots.joint_plots), plots._ncols["joints"]))
    for p in plots.joint_plots:
        r, c, span = cells[p.column]
        below = (r + 1, c, span) in cells.values()
        assert p.plot.getAxis("bottom").style["showValues"] == (not below), (p.column, cells)
    assert cells["ring_mcp_abad"][2] != cells["little_mcp_abad"][2]
    assert plots.joint_plots[[p.column for p in plots.joint_plots].index("ring_mcp_abad")].plot.getAxis(
        "bottom").style["showValues"]


def test_the_subject_pages_two_measuring_pictures_are_equally_high(wizard, qtbot, qapp, tmp_path):
    """At 1400 x 900 the hand length's caption took two lines, the palm width's one: the two hands stood at
    different heights. In one row, each caption under its picture, they line up at any size."""
    page = _on_page(wizard, qtbot, qapp, "subject")
    assert page is wizard.subject_page
    for size in ((1400, 900), (1024, 700), (1600, 1000), (1280, 800)):
        _resize(wizard, qtbot, qapp, size)
        a, b = page.pictures
        ga, gb = a.geometry(), b.geometry()
        assert (ga.top(), ga.height()) == (gb.top(), gb.height()) and ga.height() >= 150, (size, ga, gb)
        save_shot(wizard, f"subject_{size[0]}x{size[1]}", tmp_path)


@pytest.mark.parametrize("key", ["flexion", "static"])
def test_reduced_set_live_words_under_the_plots_read_in_full(wizard, qtbot, qapp, tmp_path, key):
    """The reduced marker set's words under the live plots are longer (TWIN_ZONE_WORDS): at 1024 x 700 and
    1400 x 900, during a take on the simulator, they wrap, every line shown, and the plots above keep their room."""
    wizard.controller.marker_set = "ik"
    page = _on_page(wizard, qtbot, qapp, key)
    plots, note = page.plots, page.angles_note
    qtbot.waitUntil(lambda: plots.glove is not None and plots.glove.n > 30, timeout=WAIT_MS)
    qtbot.waitUntil(lambda: "Reduced marker set" in note.text(), timeout=WAIT_MS)
    page.record()                                 # during a live take: the countdown, then the take
    qtbot.waitUntil(lambda: wizard.controller.takes.recording, timeout=WAIT_MS)
    qtbot.wait(500)
    # what the subject does now: the static pose is held still (it said "moves" there too)
    assert page.quality.text() == {"static": "Recording: the subject holds still now.",
                                   "flexion": "Recording: the subject moves now."}[key]
    for size in ((1400, 900), (1024, 700), (1400, 900), (1024, 700)):
        _resize(wizard, qtbot, qapp, size)
        qtbot.wait(250)
        _settle(qapp)
        assert note.wordWrap()
        assert note.heightForWidth(note.width()) <= note.height(), (size, note.width(), note.height())
        assert note.visibleRegion().boundingRect().height() >= note.height() - 1, size   # not cut by the tab
        assert plots.height() >= 250, (size, plots.height())
        assert not _grid_problems(plots), (size, _grid_problems(plots))
        save_shot(wizard, f"live_reduced_{key}_{size[0]}x{size[1]}", tmp_path)
    if wizard.controller.takes.recording:         # the static take (5 s) may be over already
        page.stop()
