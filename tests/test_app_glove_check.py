"""The wizard's glove check on the simulator (stepped clock): it waits for the repetitions it asks for,
shows each sensor's min/max counts, judges "moves" against the sensor's usual span, confirms the sensor
order one movement at a time (a drawn swapped / mirrored / reversed glove is named and corrected, and the
correction reaches the recordings and session.json), and records accepted broken sensors."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pytestqt")
from PySide6 import QtWidgets  # noqa: E402

from handcal.calibration.checks.glove_check import MOVES_SHARE, REPS_RANGE, usual_span  # noqa: E402
from handcal.devices.glove_5dt import SENSORS_5DT14  # noqa: E402
from tests.helpers_sim_clock import WAIT_MS, pass_glove_check, step  # noqa: E402
from tests.helpers_wizard import next_page, open_wizard, run_paused, to_devices  # noqa: E402
from tests.helpers_wizard import save_shot as _save_shot  # noqa: E402


def save_shot(w, name, tmp_path):
    """The page as drawn once the layout settled (pending layout requests processed first)."""
    from PySide6 import QtWidgets as _Qw
    _Qw.QApplication.processEvents()
    return _save_shot(w, name, tmp_path)

def _to_glove_check(w, qtbot):
    to_devices(w, qtbot)
    run_paused(w, qtbot)
    next_page(w, qtbot)
    assert w.currentPage() is w.glove_check_page
    return w.glove_check_page, w.controller


def _run(w, seconds, dt=0.5):
    page, c = w.glove_check_page, w.controller
    t = 0.0
    while t < seconds - 1e-9:
        step(c, dt)
        t += dt
        page.poll()


def test_the_bars_get_their_height_after_any_resize(qtbot, qapp, tmp_path):
    """The window made 1024 x 700 on the Devices page, then the Glove check: the bars were 11 px short (the page's
    scroll bar appeared after its height was worked out at the wider width, the labels then wrapped onto one more
    line and nothing asked again), until the next resize. After each resize the bars get the height they need."""
    from handcal.app.style import FitScrollArea

    w = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"))
    try:
        to_devices(w, qtbot)
        run_paused(w, qtbot)
        w.resize(1024, 700)
        qapp.processEvents()
        next_page(w, qtbot)
        page = w.glove_check_page
        area = page.findChild(FitScrollArea)
        for size in (None, (1400, 900), (1024, 700), (1180, 760), (1024, 700)):
            if size is not None:
                w.resize(*size)
            for _ in range(3):                 # the layout settled (before, the bars stayed short until a resize)
                qapp.processEvents()
            bars = page.bars
            assert bars.height() >= bars.heightForWidth(bars.width()), (size, bars.height())
            assert bars.width() >= area.viewport().width() - 4, size        # the panel's right margin only
            save_shot(w, f"glove_check_bars_after_resize_{size[0] if size else 'entered_1024'}", tmp_path)
    finally:
        w.controller.shutdown()


def _true_counts(hand, glove_src, t_stamp):
    """The simulator's noise-free counts (n, 14) of each real sensor at these glove stamps (ground truth)."""
    from handcal.devices.simulator import kinematics as kin
    g = hand.glove
    q = hand.angles(hand.sim_time(t_stamp) - g.lag_s)
    return g.counts_of_bend(g.bend(kin.spec_angles(q)))


def test_the_check_waits_for_three_fists_shows_min_max_and_judges_moves_against_the_usual_span(qtbot, qapp, tmp_path):
    w = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"))
    try:
        page, c = _to_glove_check(w, qtbot)
        hand = c.devices.simulated_hand
        weak = SENSORS_5DT14.index("ring_far")
        hand.glove.gain[weak] *= 0.05                 # a fibre half out of its pocket: a small fraction of its span
        _run(w, 2.75)
        assert c.glove_checks.phase == "bend" and not page.isComplete()      # 2.75 s: not three fists yet
        assert "seen" in page.step_labels["bend"].text() and f"of {REPS_RANGE}" in page.step_labels["bend"].text()
        rows = {r[0]: r for r in page.bars.rows}
        name, lo, hi = rows["Index knuckle sensor"][:3]
        assert np.isfinite(lo) and np.isfinite(hi) and hi > lo             # min / max shown per sensor
        save_shot(w, "glove_check_bend_1280x800", tmp_path)
        t = 2.75
        while c.glove_checks.phase == "bend":
            assert t < 40, "three fists not seen in 40 s"
            _run(w, 0.5)
            t += 0.5
        from handcal.devices.simulator.movements import CYCLE_S
        assert t >= 2 * CYCLE_S            # three slow fists take at least about two cycles of the movement
        _run(w, 140)
        r = c.glove_checks.report
        s = {x.sensor: x for x in r.sensors}
        assert s["ring_far"].state == "stuck", s["ring_far"]
        need = MOVES_SHARE * usual_span("ring_far")
        assert s["ring_far"].range < need and "usually spans about" in s["ring_far"].message
        assert f"{s['ring_far'].minimum:.0f}-{s['ring_far'].maximum:.0f}" in s["ring_far"].message
        assert all(x.state == "ok" and x.range >= MOVES_SHARE * usual_span(x.sensor)
                   for x in r.sensors if x.sensor != "ring_far")
        assert not page.isComplete()
        assert "Ring middle-joint sensor: hardly moved" in page.status.text()
        save_shot(w, "glove_check_stuck_1280x800", tmp_path)
        w.resize(1024, 700)
        qapp.processEvents()
        save_shot(w, "glove_check_stuck_1024x700", tmp_path)
        page.accept_sensor("ring_far")
        qtbot.waitUntil(page.isComplete, timeout=WAIT_MS)
        c.ensure_session_folder()
        c._save_session()
        from handcal.devices.files.session_io import load_session
        broken = load_session(c.sessions.folder).glove.broken_sensors
        assert set(broken) == {"ring_far"}
        assert broken["ring_far"].startswith("hardly moves (") and broken["ring_far"].endswith(
            "accepted at the glove check")
    finally:
        w.controller.shutdown()


def test_a_flat_sensor_accepted_as_broken_is_written_to_glove_broken_sensors(qtbot, qapp, tmp_path):
    w = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"))
    try:
        page, c = _to_glove_check(w, qtbot)
        g = c.devices.simulated_hand.glove
        i = SENSORS_5DT14.index("ring_far")
        g.gain[i], g.offset[i], g.noise_counts[i], g.step[i] = 0.0, 1234.0, 0.0, 1.0   # flat at 1234 counts
        g.warmup.d[i] = 0.0                                                             # a dead sensor does not warm
        _run(w, 20)
        s = {x.sensor: x for x in c.glove_checks.report.sensors}
        assert s["ring_far"].state == "dead"
        page.accept_sensor("ring_far")
        pass_glove_check(w, qtbot)
        assert c.glove_checks.order_result().confirmed               # its movement was not asked for
        assert "ring_far" not in c.glove_checks.order_result().answers
        c.ensure_session_folder()
        c._save_session()
        from handcal.devices.files.session_io import load_session
        session = load_session(c.sessions.folder)
        assert dict(session.glove.broken_sensors) == {"ring_far": "flat at 1234 counts, accepted at the glove check"}
        assert session.extra["wizard"]["glove_check"]["accepted_broken"][0]["sensor"] == "ring_far"
    finally:
        w.controller.shutdown()


@pytest.mark.parametrize("seed", [2, 3, 5])
def test_a_drawn_glove_order_is_named_corrected_and_reaches_the_recordings(qtbot, qapp, tmp_path, seed):
    from handcal.devices.simulator.live import draw_wiring
    wiring = draw_wiring(seed)                               # reversed (2), mirrored (3, 5): drawn, not fixed
    w = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"))
    try:
        page, c = _to_glove_check(w, qtbot)
        c.devices.glove.set_wiring(wiring)
        nxt = w.button(QtWidgets.QWizard.NextButton)
        t = 0.0
        while c.glove_checks.phase != "done":
            assert t < 200, f"check not through in 200 s: step {c.glove_checks.phase}"
            _run(w, 0.5)
            t += 0.5
        res = c.glove_checks.order_result()
        assert res.complete and not res.confirmed
        assert res.sensor_map == wiring                           # the simulator's hardware order, found
        text = page.order_text.text()
        named = [read for read in wiring if f"The sensor read as {read_words(read)} answers to the" in text]
        assert len(named) == min(len(wiring), 4) or (len(wiring) > 4 and len(named) == 3), text
        if len(wiring) > 4:
            assert f"{len(wiring)} of the 14 values answer to another sensor's movement" in text
        assert all(f"The sensor read as {read_words(r)} answers to the {movement_words(wiring[r])}."
                   in res.findings for r in wiring)
        assert "another order" in page.status.text() and "hardly moved" not in page.status.text()
        assert not page.isComplete() and not nxt.isEnabled() and not page.use_order_btn.isHidden()
        save_shot(w, f"glove_check_order_found_{seed}_1280x800", tmp_path)
        w.resize(1024, 700)
        qapp.processEvents()
        save_shot(w, f"glove_check_order_found_{seed}_1024x700", tmp_path)
        w.resize(1280, 800)
        page.use_order()
        assert c.devices.glove.sensor_map == wiring
        assert page.isComplete(), c.glove_checks.report.messages
        assert "corrected order" in page.status.text()
        save_shot(w, f"glove_check_corrected_{seed}_1280x800", tmp_path)
        # every later block holds the corrected columns: each matches its real sensor's ground truth
        src = c.devices.glove
        seq = src.buffer.seq
        c.glove_checks.ask_movement("bend")
        step(c, 6.0)
        _, ts, raw, _ = src.buffer.read_since(seq)
        truth = _true_counts(c.devices.simulated_hand, src, ts)
        for j, s in enumerate(SENSORS_5DT14):
            if np.std(truth[:, j]) > 20:
                assert np.corrcoef(raw[:, j], truth[:, j])[0, 1] > 0.98, s
        c.ensure_session_folder()
        c._save_session()
        from handcal.devices.files.session_io import load_session
        session = load_session(c.sessions.folder)
        assert dict(session.glove.sensor_map) == wiring
        assert session.extra["wizard"]["glove_check"]["order"]["corrected"] == wiring
    finally:
        w.controller.shutdown()


def movement_words(sensor):
    from handcal.calibration.checks.glove_check import ORDER_PROMPTS
    return {p.sensor: p.movement for p in ORDER_PROMPTS}[sensor]


def read_words(sensor):
    from handcal.calibration.vocabulary import sensor_name
    return sensor_name(sensor).removesuffix(" sensor").lower()


def test_a_glove_in_the_sdk_order_is_confirmed_without_a_question(qtbot, qapp, tmp_path):
    w = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"))
    try:
        page, c = _to_glove_check(w, qtbot)
        t = pass_glove_check(w, qtbot)
        res = c.glove_checks.order_result()
        assert res.confirmed and res.sensor_map == {} and all(k == v for k, v in res.answers.items())
        assert t > 60          # three fists, three spreads and 14 single movements twice each were made
        assert page.use_order_btn.isHidden() and "answers to its own" in page.order_text.text()
        assert c.devices.glove.sensor_map == {}
        assert not page.raw_btn.isEnabled()                  # a simulated glove has no raw USB reports
        save_shot(w, "glove_check_passed_1280x800", tmp_path)
        w.resize(1024, 700)
        qapp.processEvents()
        save_shot(w, "glove_check_passed_1024x700", tmp_path)
        w.resize(1180, 760)
        qapp.processEvents()
        save_shot(w, "glove_check_passed_resized", tmp_path)
        bars = page.bars
        assert bars.width() <= bars.parentWidget().width()
    finally:
        w.controller.shutdown()


def test_ask_again_forgets_a_movement_and_asks_it_anew(qtbot, qapp, tmp_path):
    w = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"))
    try:
        page, c = _to_glove_check(w, qtbot)
        while c.glove_checks.phase != "order":
            _run(w, 0.5)
        _run(w, 1.0)
        first = c.glove_checks.order_progress().prompt.sensor
        assert not page.again_btn.isHidden() and "Movement 1 of 14" in page.prompt.text()
        save_shot(w, "glove_check_single_movement_1280x800", tmp_path)
        w.resize(1024, 700)
        while c.glove_checks.order_progress().reps < 1:
            _run(w, 0.5)
        assert "Answering most: Index knuckle sensor" in page.prompt.text(), page.prompt.text()
        save_shot(w, "glove_check_single_movement_answering_1024x700", tmp_path)
        while c.glove_checks.order_progress().prompt.sensor == first:
            _run(w, 0.5)
        page.redo_movement(first)
        assert c.glove_checks.order_progress().prompt.sensor == first and c.glove_checks.order_progress().reps == 0
        assert c.devices.simulated_hand.movement_kind == f"check:{first}"
    finally:
        w.controller.shutdown()


def test_a_5dt_glove_writes_its_raw_reports_from_the_glove_check(qtbot, qapp, tmp_path, monkeypatch):
    from handcal.devices.live.fake_hid import FakeHidModule
    from handcal.devices.live.hid_5dt import RAW_LOG_VERSION, read_raw_log
    from tests.helpers_fake_glove import WornFakeGlove, fast_glove_clock, worn_on
    fast_glove_clock(monkeypatch, 4.0)
    box = {}
    fake = WornFakeGlove(lambda: worn_on(box["c"])() if "c" in box else "static", rate_hz=300.0)
    w = open_wizard(qtbot, qapp, tmp_path, simulate=None, hid_module=FakeHidModule([fake]))
    c = box["c"] = w.controller
    try:
        dp = to_devices(w, qtbot, tracker="simulated", side="right")
        qtbot.waitUntil(dp.isComplete, timeout=WAIT_MS)
        next_page(w, qtbot)
        page = w.glove_check_page
        qtbot.waitUntil(lambda: c.glove_checks.report is not None and c.glove_checks.report.n_samples > 30,
                        timeout=WAIT_MS)
        page.poll()
        assert page.raw_btn.isEnabled() and c.glove_checks.can_write_raw
        path = tmp_path / "lab" / "our_glove.txt"
        page.start_raw_log(path)
        assert "Stop writing" in page.raw_btn.text() and str(path) in page.raw_label.text()
        save_shot(w, "glove_check_raw_reports_1280x800", tmp_path)
        n0 = c.devices.glove.reports_read
        qtbot.waitUntil(lambda: c.devices.glove.reports_read > n0 + 100, timeout=WAIT_MS)
        n = page.stop_raw_log()
        assert f"{n} raw reports written." == page.raw_label.text() and n > 100
        head, rows = read_raw_log(path)
        assert head["version"] == RAW_LOG_VERSION and head["descriptor"]["hand"] == "right"
        assert len(rows) == n and all(len(r[1]) == 64 and r[2] == "data" for r in rows)
        qtbot.waitUntil(page.isComplete, timeout=WAIT_MS)            # the worn fake glove answers every movement
    finally:
        c.shutdown()


def test_a_replay_skips_the_order_step(tmp_path):
    """A replayed session's files were recorded in an order already settled: fists and spreads only."""
    import time
    from handcal.app.controller import WizardController
    from handcal.devices.simulator.session import simulate_session
    folder = tmp_path / "rec"
    simulate_session(folder, seed=2, duration_scale=0.5, validation_repeats=1, occlusion=0.0)
    c = WizardController(data_root=tmp_path / "data", simulate=True, speed=6.0, glove_enumerator=lambda: [])
    try:
        c.set_subject("S01", "right", 190, 85)
        c.devices.set_glove("replay", folder)
        end = time.monotonic() + 120
        while not c.glove_checks.passed():
            assert time.monotonic() < end, (c.glove_checks.phase, c.glove_checks.report.messages)
            c.glove_checks.poll()
            time.sleep(0.05)
        assert c.glove_checks.phase == "done" and c.glove_checks.order_result() is None
        assert c.devices.glove.sensor_map == {}
        assert c.devices.source_message is None                 # no single movement asked of the replay
    finally:
        c.shutdown()
