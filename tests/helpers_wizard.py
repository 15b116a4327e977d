"""Opening the wizard in a test and walking its first pages (no tests here).

    w = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"), duration_scale=0.6)
    walk_to_trials(w, qtbot)            # Subject S01 -> Devices -> Glove check -> Markers -> static page

A test that checks something on the way uses the pieces instead: `to_devices` (`enter_subject`, then
`next_page`), `run_paused` (the simulated clock paused, then stepped: tests/helpers_sim_clock.py).
`simulator_session` records a whole simulated session folder (for replay, import and review tests).
`review_wizard` and `open_review` show a ProcessResult on the Review page; `use_lsl_stream` opens an LSL tracker
on the Devices page; `save_shot` and `shots_at_sizes` grab the window.
The waits are hang guards (WAIT_MS), not speed requirements. `qtbot` is anything with pytest-qt's
`waitUntil(condition, timeout=ms)` (the wizard crash test's child process brings its own).
"""
from __future__ import annotations

import os
from pathlib import Path

from tests.helpers_sim_clock import WAIT_MS, pass_glove_check, pause, step

SUBJECT = ("S01", "190", "85")       # id, hand length (mm), palm width (mm): a valid adult right hand


def simulator_session(tmp_path_factory, name: str, **kw) -> Path:
    """A session the simulator recorded (handcal.devices.simulator.session.simulate_session(folder, **kw)) in a
    new temporary folder: <tmp>/<name>N/<name>. For module-scoped fixtures (it takes seconds)."""
    from handcal.devices.simulator.session import simulate_session
    folder = tmp_path_factory.mktemp(name) / name
    simulate_session(folder, **kw)
    return folder


def open_wizard(qtbot, qapp, tmp_path, **kw):
    """build_wizard, styled and shown at 1280 x 800, data in tmp_path/data. Defaults: simulated devices,
    no glove on USB (unless a fake `hid_module` is given), one validation repeat; kw go to build_wizard.
    Closed at the test's end after `controller.shutdown()`."""
    from handcal.app.main import build_wizard
    from handcal.app.style import apply_style
    apply_style(qapp)
    kw.setdefault("simulate", True)
    kw.setdefault("glove_enumerator", None if "hid_module" in kw else (lambda: []))
    kw.setdefault("validation_repeats", 1)
    kw.setdefault("data_root", tmp_path / "data")
    w = build_wizard(**kw)
    # at the test's end: closing asks nothing, and the devices' and the live geometry's threads are joined
    # before the window goes (tests/conftest.py then destroys what is left on this thread)
    qtbot.addWidget(w, before_close_func=lambda w: w.controller.shutdown())
    w.resize(1280, 800)
    w.show()
    return w


def next_page(w, qtbot, timeout=WAIT_MS):
    """Press Next as soon as it is enabled; the wizard must then show another page."""
    from PySide6 import QtWidgets
    page = w.currentPage()
    qtbot.waitUntil(lambda: w.button(QtWidgets.QWizard.NextButton).isEnabled(), timeout=timeout)
    w.next()
    assert w.currentPage() is not page


def enter_subject(w, sid: str = SUBJECT[0], side: str | None = None) -> None:
    """Type the subject id; hand length and palm width (SUBJECT) only where the page has not filled them
    in from a known subject. side: "left" / "right" ticked, or the page's choice left as it is."""
    p = w.subject_page
    p.id_edit.setEditText(sid)
    if not p.length_edit.text():
        p.length_edit.setText(SUBJECT[1])
        p.width_edit.setText(SUBJECT[2])
    if side is not None:
        (p.left if side == "left" else p.right).setChecked(True)


def to_devices(w, qtbot, tracker: str | None = None, side: str | None = None):
    """Subject S01, Next: returns the Devices page, with `tracker` ("files", "lsl", "simulated") ticked if given."""
    enter_subject(w, side=side)
    next_page(w, qtbot)
    dp = w.devices_page
    assert w.currentPage() is dp
    if tracker is not None:
        dp.tracker_box.buttons[tracker].setChecked(True)
    return dp


def run_paused(w, qtbot, seconds: float = 1.0):
    """Once the simulated sources exist: pause their clock and let `seconds` of subject time stream
    (unpaced wizards, speed=inf); returns the clock."""
    c = w.controller
    qtbot.waitUntil(lambda: c.devices.simulated_hand is not None, timeout=WAIT_MS)
    clock = pause(c)
    step(c, seconds)
    return clock


def walk_to_trials(w, qtbot, side: str | None = None) -> None:
    """Subject S01 -> Devices (simulated, clock paused) -> Glove check (passed on the stepped clock)
    -> Markers (1 s more of markers) -> the static pose page."""
    to_devices(w, qtbot, side=side)
    run_paused(w, qtbot)
    next_page(w, qtbot)
    pass_glove_check(w, qtbot)
    next_page(w, qtbot)
    step(w.controller, 1.0)
    next_page(w, qtbot)
    assert w.currentPage() is w.trial_pages["static"]


def save_shot(widget, name: str, tmp_path: Path) -> Path:
    """widget.grab() -> PNG in tmp_path/screenshots and in $HANDCAL_SCREENSHOTS if set."""
    img = widget.grab()
    out = tmp_path / "screenshots"
    out.mkdir(exist_ok=True)
    path = out / f"{name}.png"
    assert img.save(str(path))
    extra = os.environ.get("HANDCAL_SCREENSHOTS")
    if extra:
        Path(extra).mkdir(parents=True, exist_ok=True)
        img.save(str(Path(extra) / f"{name}.png"))
    return path


def shots_at_sizes(w, name: str, tmp_path: Path) -> None:
    """The window at 1280 x 800, 1024 x 700 and back (after a resize): <name>_1280, _1024, _resized."""
    from PySide6 import QtWidgets
    for size, tag in (((1280, 800), "1280"), ((1024, 700), "1024"), ((1280, 800), "resized")):
        w.resize(*size)
        QtWidgets.QApplication.processEvents()
        save_shot(w, f"{name}_{tag}", tmp_path)


def review_wizard(qtbot, qapp, tmp_path):
    """build_wizard on simulated devices streaming synthetic samples (tests/test_app_fakes.FakeStream: no
    simulated subject), styled and shown at its own size, data in tmp_path/data; for showing a ProcessResult
    (`open_review`). Closed at the test's end after `controller.shutdown()`."""
    from handcal.app.main import build_wizard
    from handcal.app.style import apply_style
    from tests.test_app_fakes import FakeStream
    apply_style(qapp)
    w = build_wizard(simulate=True, data_root=tmp_path / "data", glove_enumerator=lambda: [])
    w.controller.devices._simulation = (FakeStream("markers", speed=1.0), FakeStream("glove", rate_hz=75.0))
    qtbot.addWidget(w, before_close_func=lambda w: w.controller.shutdown())
    w.show()
    return w


def open_review(w, result):
    """Subject S01 (right, 190 x 85 mm), `result` as the current processing, the wizard restarted on the Review
    page (its on_enter fills it); returns the page."""
    c = w.controller
    c.set_subject("S01", "right", 190, 85)
    c.processing.state.result, c.processing.state.stale = result, False
    w.setStartId(w.page_ids["review"])
    w.restart()
    assert w.currentPage() is w.review_page
    return w.review_page


def use_lsl_stream(w, qtbot, sid: str):
    """Subject S01 -> Devices (its simulated sources running), then Tracker: Lab Streaming Layer, the stream of
    source id `sid` selected and opened; returns the Devices page once that tracker runs."""
    dp = to_devices(w, qtbot)
    qtbot.waitUntil(dp.isComplete, timeout=WAIT_MS)
    dp.tracker_box.buttons["lsl"].setChecked(True)
    qtbot.waitUntil(lambda: not dp.lsl_busy, timeout=WAIT_MS)
    assert dp.select_stream(sid), [s.source_id for s in dp.streams]
    dp.use_selected_stream()
    devices = w.controller.devices
    qtbot.waitUntil(lambda: devices.tracker is not None and devices.tracker.state == "running", timeout=WAIT_MS)
    return dp
