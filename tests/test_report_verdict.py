"""report.html names the devices (simulated or real), the software version, and passes or fails each sensor."""
import json
import re
from dataclasses import replace

import pytest


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    from handcal.calibration.pipeline import process_session
    from handcal.devices.simulator import simulate_session

    folder = tmp_path_factory.mktemp("report") / "S"
    simulate_session(folder, seed=3, duration_scale=0.4, occlusion=0.0, validation_repeats=1)
    return process_session(folder)


def test_report_names_devices_software_and_a_verdict_per_sensor(result):
    from handcal.calibration.output.calibration_file import program_version
    from handcal.calibration.output.report import render_report
    from handcal.calibration.checks.verdict import review_verdict

    text = render_report(result)
    assert "SIMULATED DEVICES" in text and "serial SIMULATED-3" in text
    assert "5DT Data Glove 14 Ultra" in text and "simulated optical tracker at 60 Hz" in text
    assert f"handcal {program_version()}" in text and f"by handcal {program_version()} from" in text
    v = review_verdict(result)
    for s in v.sensors:
        lo, hi = s.calibrated_range
        row = re.search(rf"<tr class='(\w+)'><td>{re.escape(s.name)}</td>.*?</tr>", text)
        assert row and row.group(1) == s.colour
        assert {"green": "PASS", "amber": "CHECK", "red": "FAIL"}[s.colour] in row.group(0)
        assert f"{lo:.0f}–{hi:.0f}" in row.group(0)
    assert "Table 4. Accuracy of the instrumented glove" in text and "Index knuckle (MCP) flexion" in text
    assert "(right hand, hand length 190 mm, palm width 85 mm)</h1>" in text       # as typed, not 190.00


def test_the_verdict_tables_words_read_left_aligned_and_it_narrows_on_a_small_screen(result):
    """Sensor, angle, verdict and notes are text (left-aligned; only the figures right-aligned), and below 900 px
    the cells' padding shrinks and the table's text a size: at 800 px wide the notes column was cut off (seen in
    Chromium)."""
    from handcal.calibration.output.report import REPORT_CSS, render_report

    text = render_report(result)
    table = re.search(r"<table class='verdict'><tr>(.*?)</tr>", text)
    assert table and re.findall(r"<th>([^<(]+)", table.group(1))[:3] == ["sensor", "angle", "verdict"]
    assert table.group(1).endswith("<th>notes</th>")
    css = REPORT_CSS.replace("\n", "")
    assert "table.verdict td:nth-child(-n+3),table.verdict th:nth-child(-n+3),table.verdict th:last-child" \
           "{text-align:left}" in css
    # and the verdict table's text a size smaller: with the padding alone the table still ran 17 px past the page's
    # width at 800 px, 34 px (its notes cut at the window's edge) with a 'never moved' sensor's longer reason
    # (Chromium, measured: the table's right 778 / 795 px, the page's 761; 761 for both at 15 px)
    assert re.search(r"@media \(max-width:900px\)\{td,th\{padding:2px 4px\}table\.verdict\{font-size:15px\}\}", css)


def test_real_devices_are_said_to_be_real(result, tmp_path):
    import shutil

    from handcal.calibration.output.report import device_facts
    from handcal.devices.files.session_io import load_session, save_session

    folder = tmp_path / "real"
    shutil.copytree(result.session_path, folder)
    s = load_session(folder)
    extra = dict(s.extra)
    extra.pop("simulated", None)
    extra["wizard"] = {"marker_set": "reference", "glove_source": "5dt", "tracker_source": "files",
                       "simulated": False}
    save_session(folder, replace(s, extra=extra, path=folder,
                                 glove=replace(s.glove, serial="5DT-00417"),
                                 tracker=replace(s.tracker, model="Qualisys Oqus (marker files imported)")))
    cal = json.loads(json.dumps(result.calibration))
    cal["glove"]["serial"] = "5DT-00417"
    f = device_facts(replace(result, session_path=folder, calibration=cal))
    assert f["glove_simulated"] is False and f["tracker_simulated"] is False
    assert f["glove_serial"] == "5DT-00417" and f["tracker"].startswith("Qualisys")
