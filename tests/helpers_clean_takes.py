"""Noise- and drift-free simulated takes for the zero-pose tests (no tests here).

`clean_takes(durations, shift_label, shift_of)`: the simulator's subject 3 (190 x 85 mm, nominal) performing
each take of `durations` {name: s} (a name `static_end` is a second static take), its markers without noise or
skin drift, except that in the static take `shift_label` is moved by `shift_of(subject)` (3,) mm, what a
millimetre of slow drift does to one take. -> (data {name: MarkerData}, truth {name: (frames, 27) deg},
the PersonalisedModel of every take but `static_end`)."""
from __future__ import annotations

SUBJECT = (3, 190.0, 85.0)


def clean_takes(durations, shift_label, shift_of):
    from handcal.calibration.personalised.personalise import personalise
    from handcal.devices.markers import MarkerData
    from handcal.devices.simulator import kinematics as kin
    from handcal.devices.simulator.movements import Movement
    from handcal.devices.simulator.subject import VirtualSubject
    from handcal.devices.simulator.tracker_model import frame_times
    from handcal.hand_model.marker_labels import SPEC_LABELS

    seed, length, width = SUBJECT
    sub = VirtualSubject(seed, length, width, nominal=True)
    data, truth = {}, {}
    for i, (name, dur) in enumerate(durations.items()):
        kind = "static" if name == "static_end" else name
        q = Movement(kind, dur, 100 + i, sub).angles(frame_times(dur))
        m = kin.markers_hand(sub, q, None)                  # no drift, no noise
        if name == "static":
            m[:, SPEC_LABELS.index(shift_label)] += shift_of(sub)
        data[name] = MarkerData(SPEC_LABELS, m, 60.0)
        truth[name] = kin.spec_angles(q)
    fit = {k: v for k, v in data.items() if k != "static_end"}
    return data, truth, personalise(fit, hand_length_mm=length, palm_width_mm=width)
