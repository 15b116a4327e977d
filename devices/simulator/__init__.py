"""The virtual subject, glove and tracker: the embedded default device and the ground truth of every
accuracy figure. Independent of hand_model's FK/IK (the estimators under test).

Exports (imported lazily): VirtualSubject, simulate_session, SimulatedTracker, SimulatedGlove.
"""
from importlib import import_module

_EXPORTS = {
    "VirtualSubject": "devices.simulator.subject",
    "simulate_session": "devices.simulator.session",
    "truth_folder": "devices.simulator.session",
    "SimulatedTracker": "devices.simulator.live",
    "SimulatedGlove": "devices.simulator.live",
    "SimulatedHand": "devices.simulator.live",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'devices.simulator' has no attribute {name!r}")
