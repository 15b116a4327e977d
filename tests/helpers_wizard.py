"""Opening the wizard in a test and walking its first pages (no tests here).

    w = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"), duration_scale=0.6)
    walk_to_trials(w, qtbot)            # Subject S01 -> Devices -> Glove check -> Markers -> static page

A test that checks something on the way uses the pieces instead: `to_devices` (`enter_subject`, then
`next_page`), `run_paused` (the simulated clock paused, then stepped: tests/helpers_sim_clock.py).
`simulator_session` records a whole simulated session folder (for replay, import and review tests).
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
