"""Wizard tests that drive the simulated subject's clock by hand (no tests here).

The wizard runs its simulator unpaced (`speed=inf`) and paused: simulated time moves only when a test
steps it (`SimClock.step`), so every take holds exactly the subject time the test gave it, however
fast or busy the machine is, and nothing streams while the test waits for the GUI.
"""
from __future__ import annotations

import handcal.app.pages.trial_page as trial_page

WAIT_MS = 120_000          # a guard against a hang, not a speed requirement


def pause(c):
    """Stop the controller's simulated hand where it is; returns its clock."""
    hand = c.devices.simulated_hand
    hand.clock.pause_at(hand.now())
    return hand.clock


def step(c, seconds: float) -> None:
    """Let the simulated sources emit `seconds` more subject time, then pause again."""
    c.devices.simulated_hand.clock.step(seconds)


def record_take(page, c, qtbot, during=None):
    """Press Record (or Redo) on a trial page and run the clock through the countdown and the step's
    duration; returns once the take is saved and checked. during(): called half-way (a screenshot)."""
    name, duration = page.step.name, page.step.duration_s
    before = c.takes.trials[name].trial
    (page.record_btn if not page.record_btn.isHidden() else page.redo_btn).click()
    step(c, trial_page.COUNTDOWN_S + 0.05)
    qtbot.waitUntil(lambda: c.takes.recording, timeout=WAIT_MS)
    done = 0.0
    if during is not None:
        done = 0.5 * duration
        step(c, done)
        qtbot.waitUntil(lambda: page.countdown.text().startswith("REC") and c.takes.recording_elapsed_s() >= done - 0.1,
                        timeout=WAIT_MS)
        during()
    step(c, duration - done + 0.05)
    qtbot.waitUntil(lambda: c.takes.trials[name].trial is not before and not c.takes.recording, timeout=WAIT_MS)
    return c.takes.trials[name]


def take_window(c, name):
    """The take's recording window (session.json) as simulated times (start, stop)."""
    from handcal.devices.files.session_io import load_session
    take = c.takes.trials[name].trial.name
    window = load_session(c.sessions.folder).extra["recordings"][take]["window"]
    hand = c.devices.simulated_hand
    return float(hand.sim_time(window["start_s"])), float(hand.sim_time(window["stop_s"]))


class hurried:
    """`with hurried(c):` the simulated subject runs `speed` x faster (a running, unstepped clock), e.g.
    through the glove check's ~90 s of movements; its speed is restored after."""

    def __init__(self, c, speed: float = 12.0):
        live = [s for s in (c.devices.glove, c.devices.tracker) if s is not None]
        every = all(s.simulated for s in live)           # a real source's clock cannot be hurried along
        self.clock = c.devices.simulated_hand.clock if c.devices.simulated_hand is not None and every else None
        self.speed = speed

    def __enter__(self):
        if self.clock is not None:
            self.old = self.clock.speed
            self.clock.set_speed(max(self.speed, self.old))
        return self

    def __exit__(self, *exc):
        if self.clock is not None:
            self.clock.set_speed(self.old)


def pass_glove_check(w, qtbot, stepped: bool = True, max_s: float = 200.0):
    """On the Glove check page: let the subject make fists, spread the fingers, then each single movement
    (the page sets the simulated movement) until the check passes (about 90 s of subject time). stepped:
    the clock is driven by hand (else it runs)."""
    page, c = w.glove_check_page, w.controller
    assert w.currentPage() is page
    if not stepped:
        with hurried(c):
            qtbot.waitUntil(page.isComplete, timeout=2 * WAIT_MS)
        return
    t = 0.0
    while not page.isComplete():
        assert t < max_s, f"glove check not passed after {t:g} s: {c.glove_checks.report.messages}"
        step(c, 0.5)
        t += 0.5
        page.poll()
    return t
