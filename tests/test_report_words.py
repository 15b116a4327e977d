"""report.html in the wizard's plain words: no code names in what the reader sees, the paper's ±5° band on
every error plot, legends under the axes, one sign convention said and kept, an SD that could not be
computed said as such, warnings of one cause said once."""
from __future__ import annotations

import copy
import html
import re
from dataclasses import replace

import pytest

from handcal.calibration.glove.models import CrossTalk, LogLinear
from handcal.devices.glove_5dt import SENSORS_5DT14
from handcal.core.notices import Warnings
from handcal.hand_model.angles import ANGLE_COLUMNS

CODE_NAMES = set(ANGLE_COLUMNS) | set(SENSORS_5DT14) | {m.type_name for m in (CrossTalk, LogLinear)} \
    | {"mcp_fe", "pip_dip_fe", "thumb_mcp_ip_fe", "thumb_circumduction", "flexion_v1", "abad_v1", "mcp_fe_2", "abad",
       "static_end"}


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    from handcal.calibration.pipeline import process_session
    from handcal.devices.simulator import simulate_session

    folder = tmp_path_factory.mktemp("report_words") / "S"
    simulate_session(folder, seed=5, duration_scale=0.3, occlusion=0.02, validation_repeats=1)
    return process_session(folder)


def visible_text(page: str) -> str:
    """What a browser shows: the page without its style, tags and attributes (SVG text included)."""
    page = re.sub(r"<style>.*?</style>", " ", page, flags=re.S)
    return html.unescape(re.sub(r"<[^>]+>", " ", page))


def test_no_code_name_in_the_visible_text(result):
    from handcal.calibration.output.report import render_report

    page = render_report(result)
    words = set(re.findall(r"[A-Za-z0-9_]+", visible_text(page)))
    assert not words & CODE_NAMES, sorted(words & CODE_NAMES)
    assert "Index knuckle sensor" in page and "Index PIP sensor \u2192 Index PIP" in page   # cards, plot titles
    assert "fitted with the paper's log-linear curve (Eq. 10)" in page or "fitted with a monotone spline" in page
    assert "Index DIP against Index PIP" in page                  # the coupling plots


def test_error_plots_carry_the_band_the_sign_convention_and_legends_below_the_axes(result):
    from handcal.calibration.output.report import render_report
    from handcal.calibration.output.svg_plot import plot_svg
    from handcal.calibration.checks.verdict import GREEN_RMS_DEG
    from handcal.calibration.vocabulary import ERROR_AXIS, SIGN_CONVENTION

    page = render_report(result)
    with_validation = sum(1 for p in result.sensor_plots.values() if len(p.get("valid_error", ())))
    assert with_validation >= 10
    assert page.count('class="band"') == 2 * with_validation           # over time and against raw
    assert page.count(html.escape(f"paper's \u00b1{GREEN_RMS_DEG:g}\u00b0") + "</text>") == 2 * with_validation
    assert page.count(html.escape(SIGN_CONVENTION)) >= 2
    assert "glove \u2212 ref" not in page
    # validated against best: both errors plotted, each named with its sign (validator - glove)
    assert "validator \u2212 glove (deg)" in page and f">{ERROR_AXIS}<" in page and ">best \u2212 glove<" in page
    # a sensor's plotted error is the sign of its table's mean (reference - glove)
    import numpy as np
    for s, p in result.sensor_plots.items():
        e = np.asarray(p.get("valid_error", ()), float)
        if e.size and np.isfinite(e).sum() > 50:
            assert np.isclose(np.nanmean(e), result.calibration["sensors"][s]["validation"]["mean_deg"], atol=0.5)
    # legends sit below the axes: nothing of a legend inside the plotting area
    svg = plot_svg([{"x": [0, 1, 2], "y": [0, 5, 2], "label": "a long label for a line", "kind": "line"},
                    {"x": [0, 1, 2], "y": [1, 2, 3], "label": "points", "kind": "points"}],
                   title="t", xlabel="x", ylabel="y", width=300, height=200, band=5.0, band_label="band")
    top, bottom = 24, 200 - 38
    legend_y = [float(y) for y in re.findall(r'<g class="legend"><rect x="[\d.]+" y="([\d.-]+)"', svg)]
    assert len(legend_y) == 3 and min(legend_y) > bottom + 14            # under the x-axis label
    assert re.search(r'<svg [^>]*height="(\d+)"', svg).group(1) == str(200 + 13 * 2)   # the legend's rows added
    assert float(re.search(r'class="band" x="[\d.]+" y="([\d.]+)"', svg).group(1)) >= top


def test_mean_error_says_what_it_means_and_an_sd_of_one_sample_is_no_sd(result):
    """An SD of one value is none: the cell says so and why ('no SD (one validation sample)'), not '± 0.0'."""
    from handcal.calibration.output.report import render_report
    from handcal.calibration.vocabulary import NO_SD_ONE

    cal = copy.deepcopy(result.calibration)
    val = cal["sensors"]["index_near"]["validation"]
    val.update(n=1, sd_deg=0.0, mean_deg=-11.74, rms_deg=11.74)
    page = render_report(replace(result, calibration=cal, validated_against="reference"))    # the file's figures
    row = re.search(r"<tr class='\w+'><td>Index knuckle sensor</td>.*?</tr>", page).group(0)
    assert "\u221211.74" in html.unescape(row) or "-11.74" in row
    assert "reads 11.7\u00b0 high" in html.unescape(row)
    assert f"<td>{NO_SD_ONE}</td>" in row and "\u00b1 0.0" not in row
    assert "mean error (\u00b0, reference \u2212 glove)" in html.unescape(page)


def test_warnings_of_one_cause_are_one_line_and_none_is_for_0_percent(result):
    from handcal.calibration.output.report import render_report

    w = Warnings()
    for t in ("static", "mcp_fe", "flexion"):
        for m in ("reference angles", "IK angles"):
            w.warn(f"{t}, {m}: index_mcp_fe, middle_mcp_fe: NaN in 2.0 s (8 % of the trial)", topic="angle",
                   fraction=0.08, cause="the hand frame lost (fewer than three dorsum markers seen)")
    page = render_report(replace(result, warnings=w))
    section = page[page.index("<h2>Warnings"):page.index("<h2>Data quality")]
    assert "<h2>Warnings (1)</h2>" in section and section.count("<li") == 1
    text = visible_text(section)
    assert "in 6 places" in text and "Knuckle bending (MCP), IK angles: Index MCP, Middle MCP" in text
    assert "0 % of the trial" not in visible_text(page)


def test_a_mean_error_that_rounds_to_zero_says_no_direction():
    """A mean error of ±0.03° is not "reads 0.0° high": the words are left out where the rounded bias is 0.0,
    in the report's cells and the wizard's sentence alike (`bias_words`)."""
    from handcal.calibration.output.report import _mean_cell
    from handcal.calibration.vocabulary import bias_words

    assert bias_words(-0.03) == "" and bias_words(0.04) == "" and bias_words(0.0) == ""
    assert bias_words(-0.05) == "reads 0.1\u00b0 high" and bias_words(11.74) == "reads 11.7\u00b0 low"
    assert _mean_cell(-0.03) == "-0.03" and _mean_cell(0.0) == "+0.00"
    assert _mean_cell(-11.74) == "-11.74 (reads 11.7\u00b0 high)"


def test_the_review_sentence_gives_no_sign_to_a_bias_that_rounds_to_zero():
    """The Review page's 'mean error …' reads 0.0°, not -0.0°, where the bias rounds to nothing."""
    from types import SimpleNamespace

    from handcal.app.pages.review_page import _error_words

    assert _error_words(SimpleNamespace(mean_deg=-0.03, sd_deg=0.8, n=50)).startswith("mean error 0.0\u00b0, SD")
    assert _error_words(SimpleNamespace(mean_deg=-0.4, sd_deg=1.3, n=50)).startswith(
        "mean error -0.4\u00b0 (reads 0.4\u00b0 high), SD")


def test_a_sensor_s_three_plots_share_a_row_or_stack_never_two_and_one(result):
    """At 1200 px the three plots of a sensor wrapped two and one (three 390-px SVGs in 1138 px): they sit in a
    three-column grid (.plots) and scale to it (every SVG has its viewBox); below 1000 px they stack, each the
    card's whole width (at 800 px they stopped at 480 px, the card's right third empty)."""
    from handcal.calibration.output.report import REPORT_CSS, render_report

    page = render_report(result)
    svgs = re.findall(r"<svg [^>]*>", page)
    assert svgs and all(re.search(r'width="(\d+)" height="(\d+)" viewBox="0 0 \1 \2"', s) for s in svgs), svgs[:2]
    cards = re.findall(r"<div class='plots'>(.*?)</div></div>", page, re.S)
    assert len(cards) == len(result.sensor_plots) and all(c.count("<svg ") == 3 for c in cards)
    assert ".plots{display:grid;grid-template-columns:repeat(3,minmax(0,1fr))" in REPORT_CSS
    stacked = re.search(r"@media \(max-width:1000px\)\{(\.plots\{[^}]*\})(\.plots svg\{[^}]*\})?\}", REPORT_CSS)
    assert stacked and "grid-template-columns:minmax(0,1fr)" in stacked.group(1), stacked
    cap = lambda rule: re.search(r"max-width:([^;}]+)", rule or "")
    own = cap(stacked.group(2)) or cap(re.search(r"\.plots svg\{[^}]*\}", REPORT_CSS).group(0))   # stacked, or every width's
    assert own is None or own.group(1) == "none", own.group(0)           # no cap narrower than the card


def _plot_title_px(page: str, css: str, viewport_px: int) -> float:
    """The rendered size (px) of a sensor plot's title at a window `viewport_px` wide, as a browser computes it:
    the SVG's font size (its `.plots svg` rule for that width: a length, or `min(Apx, Bpx - Ccqw)` of the plot's
    own width, the `.plots` container's in the stacked layout; else the SVG's attribute), the title's
    (in em of it, or its own), scaled by the plot's width over its viewBox's. The layout: 24-px body margins,
    the body at most 1400 px, a card's 6-px padding and 1-px border, three columns 8 px apart above 1000 px."""
    inner = min(viewport_px - 48, 1400) - 14
    stacked = viewport_px <= 1000
    plot_px = inner if stacked else (inner - 16) / 3
    svg = re.search(r'<div class=\'plots\'><svg [^>]*viewBox="0 0 (\d+) \d+"[^>]*font-size="([\d.]+)"[^>]*>\s*<rect [^>]*/>\s*'
                    r'<text [^>]*font-size="([\d.]+)(em)?"', page)
    view_w, base, title, em = float(svg.group(1)), float(svg.group(2)), float(svg.group(3)), svg.group(4)
    rules = [m.group(1) for m in re.finditer(r"\.plots svg\{([^}]*)\}", css.split("@media (max-width:1000px)")[0])]
    if stacked:
        rules += re.findall(r"@media \(max-width:1000px\)\{[^@]*?\.plots svg\{([^}]*)\}", css)
    for rule in rules:
        size = re.search(r"font-size:([^;}]+)", rule)
        if size is None:
            continue
        v = size.group(1).strip()
        fixed = re.fullmatch(r"([\d.]+)px", v)
        cq = re.fullmatch(r"min\(([\d.]+)px, *([\d.]+)px *- *([\d.]+)cqw\)", v)
        assert fixed or cq, f"a font-size this test cannot evaluate: {v}"
        container_px = inner              # `.plots`: the card's inner width
        base = float(fixed.group(1)) if fixed else min(float(cq.group(1)),
                                                         float(cq.group(2)) - float(cq.group(3)) * container_px / 100)
    return (title * base if em else title) * plot_px / view_w


@pytest.mark.parametrize("viewport_px", [500, 800, 1000, 1400])
def test_the_plots_titles_are_no_larger_than_the_headings_and_readable(result, viewport_px):
    """At 800 px the stacked plots' titles rendered 22 px, larger than the section headings (17 px): the plots'
    SVG (390 user units wide) took the card's 738 px and its text scaled with it. Between 500 and 1400 px the
    titles stay between 11 px and the headings' size."""
    from handcal.calibration.output.report import REPORT_CSS, render_report

    h2 = float(re.search(r"h2\{font-size:(\d+)px", REPORT_CSS).group(1))
    title = _plot_title_px(render_report(result), REPORT_CSS, viewport_px)
    assert 11 <= title <= h2, (viewport_px, round(title, 1), h2)


@pytest.mark.parametrize("source,words", [
    ("weighted", ("a weighted mean of", "the glove's own counts in the static takes", "the target angles' zero")),
    ("static", ("the glove's own counts in the static takes",)),
    ("target", ("the target angles' zero",))])
def test_the_report_says_where_the_glove_s_zero_came_from(result, source, words):
    """The header says the zero source the calibration file records (`glove_zero`), in words and as the option;
    the CLI's summary (and so the Summary tab) the same; a file without it says it is not recorded."""
    from handcal.calibration.output.report import render_report

    assert result.calibration["glove_zero"] == "weighted"                 # the default, recorded
    cal = {**result.calibration, "glove_zero": source}
    text = " ".join(visible_text(render_report(replace(result, calibration=cal))).split())
    line = re.search(r"Glove zero: [^.]*\.", text)
    assert line and all(w in line.group(0) for w in words) and f"(--glove-zero {source})" in line.group(0), \
        line and line.group(0)
    if source != "weighted":
        assert "weighed" not in line.group(0)
    if source == "target":
        assert "static takes" not in line.group(0)
    old = {k: v for k, v in result.calibration.items() if k != "glove_zero"}
    assert "Glove zero: not recorded" in visible_text(render_report(replace(result, calibration=old)))
    from handcal.calibration.vocabulary import glove_zero_words

    said = glove_zero_words("weighted", calibrated_against=result.calibration["calibrated_against"])
    assert said.startswith("the finger sensors (calibrated against the best angles")     # the fingers' default
    assert f"glove zero: {said}" in result.summary_text.splitlines()


def test_the_glove_zero_s_option_does_not_break_inside(result):
    """At 820 px the header's "(--glove-zero weighted)" wrapped as "(--glove-" over "zero weighted)" (the
    browser breaks after a hyphen): the option, its parentheses with it, sits in an element that does not wrap."""
    from handcal.calibration.output.report import render_report

    page = render_report(result)
    kept = re.search(r"<span class='opt'>([^<]*)</span>", page)
    assert kept and kept.group(1) == "(--glove-zero weighted)", kept
    assert re.search(r"\.opt\{white-space:nowrap\}", page)
    assert page.count("--glove-zero") == 1                                  # nowhere else, free to break


def test_a_figure_and_its_sd_stay_on_one_line_in_the_tables(result):
    """At 800 px Table 2's "45.7 ± 0.02" wrapped as "45.7 ±" over "0.02": the spaces around ± do not break."""
    from handcal.calibration.output.report import render_report

    page = render_report(result)
    cells = re.findall(r"<td>([^<]*±[^<]*)</td>", page)
    assert cells, "no table cell with an SD"
    assert not [c for c in cells if re.search(r"\s±|±\s", html.unescape(c).replace("\u00a0", ""))], cells[:3]
