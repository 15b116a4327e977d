"""The virtual subject, glove and tracker: the embedded default device and the ground truth of every
accuracy figure. Independent of hand_model's FK/IK (the estimators under test).

Exports (imported lazily): VirtualSubject, simulate_session, SimulatedTracker, SimulatedGlove.
"""
from importlib import import_module

_EXPORTS = {
    "VirtualSubject": "handcal.devices.simulator.subject",
    "simulate_session": "handcal.devices.simulator.session",
    "truth_folder": "handcal.devices.simulator.session",
    "SimulatedTracker": "handcal.devices.simulator.live",
    "SimulatedGlove": "handcal.devices.simulator.live",
    "SimulatedHand": "handcal.devices.simulator.live",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'handcal.devices.simulator' has no attribute {name!r}")
