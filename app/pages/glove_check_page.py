"""Page 3: the glove check before the first take (`handcal.app.services.glove_check` through the controller).

The check itself is drawn by `handcal.app.pages.glove_check_panel.GloveCheckPanel` (also used by the re-donning
dialog): three steps (fists, spreads, one movement at a time for the sensor order), a bar per sensor, the side,
the order found with "Use the order found", the sensors to accept as broken, the raw reports. This page gives it
the controller's decisions that session.json keeps (`apply_glove_order`, `accept_broken_sensor`) and lets Next
go on only once the check passed.
"""
from __future__ import annotations

from PySide6 import QtWidgets

from handcal.app.pages.base import BasePage
from handcal.app.pages.glove_check_panel import GloveCheckPanel
from handcal.app.style import FitScrollArea

# what the page shows and does is the panel's (tests and the wizard read them on the page)
_PANEL = ("phase", "picture", "step_labels", "prompt", "side", "restart_btn", "again_btn", "raw_btn", "raw_label",
          "bars", "status", "order_box", "order_text", "use_order_btn", "redo_combo", "redo_btn", "accept_box",
          "accept_list", "restart", "ask_again", "redo_movement", "use_order", "start_raw_log", "stop_raw_log",
          "accept_sensor")


class GloveCheckPage(BasePage):
    poll_hz = 10.0

    def __init__(self, controller):
        super().__init__(controller, "Glove check",
                         "Before the first recording: does every sensor of the glove respond, does each answer to "
                         "its own joint, and is it the glove for the subject's hand?")
        c = controller
        self.panel = GloveCheckPanel(c.glove_checks, apply_order=c.apply_glove_order,
                                     accept_broken=c.accept_broken_sensor, data_root=lambda: c.sessions.data_root,
                                     changed=self.refresh_complete)
        outer = QtWidgets.QVBoxLayout(self)
        outer.setContentsMargins(0, 0, 0, 0)
        outer.addWidget(FitScrollArea(self.panel))     # a low window scrolls, never squeezes the bars

    def __getattr__(self, name):
        if name in _PANEL and "panel" in self.__dict__:
            return getattr(self.__dict__["panel"], name)
        raise AttributeError(name)

    def on_enter(self):
        self.panel.on_enter()

    def poll(self):
        self.panel.poll()

    def isComplete(self) -> bool:
        return self.controller.glove_checks.passed()
