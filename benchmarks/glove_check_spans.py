"""How far each 5DT sensor moves over the glove check's movements, on simulated subjects and gloves drawn
over the realistic range (`handcal.devices.simulator`): the basis of `handcal.calibration.checks.glove_check.USUAL_SPAN_COUNTS`
and of the share of it a sensor must move to count as moving.

    python benchmarks/glove_check_spans.py [n_subjects]

Per sensor: the span (max - min counts, noise-free) during a fist-and-open ("flexion") or spread
("abad") movement of the protocol, and during its own single movement of the glove check; percentiles
over the subjects; then, over the single movements, the response of the answering sensor against the
strongest other sensor (each divided by its own fist/spread span), the margin the order check needs.
"""
from __future__ import annotations

import sys

import numpy as np

from handcal.devices.glove_5dt import SENSORS_5DT14
from handcal.devices.simulator import kinematics as kin
from handcal.devices.simulator.glove_model import GloveModel
from handcal.devices.simulator.movements import DEFAULT_DURATIONS, CheckMovement, Movement
from handcal.devices.simulator.subject import VirtualSubject

SPREAD = ("thumb_index", "index_middle", "middle_ring", "ring_little")


def spans(glove, q):
    c = glove.counts_of_bend(glove.bend(kin.spec_angles(q)))
    return c.max(0) - c.min(0)


def main(n: int = 60) -> None:
    t = np.arange(0.0, 20.0, 1 / 75.0)
    tc = np.arange(0.0, 5.0, 1 / 75.0)                   # two repetitions of a single movement
    full, single = [], []
    for seed in range(n):
        subject = VirtualSubject(seed)
        glove = GloveModel(seed, seed + 1000)
        fl = spans(glove, Movement("flexion", DEFAULT_DURATIONS["flexion"], seed, subject).angles(t))
        ab = spans(glove, Movement("abad", DEFAULT_DURATIONS["abad"], seed, subject).angles(t))
        full.append(np.maximum(fl, ab))
        single.append([spans(glove, CheckMovement(f"check:{s}", 12.0, seed).angles(tc)) for s in SENSORS_5DT14])
    full, single = np.array(full), np.array(single)          # (n, 14), (n, prompt, sensor)
    own = np.array([np.diag(m) for m in single])
    usual = np.maximum(full, own)
    print(f"{n} simulated subjects and gloves (seeds 0-{n - 1}); spans in counts, noise-free")
    print(f"{'sensor':14s} {'fist/spread p5':>14s} {'p50':>6s} {'own movement p5':>16s} {'p50':>6s} "
          f"{'largest p5':>10s} {'p50':>6s}")
    for i, s in enumerate(SENSORS_5DT14):
        a, b, c = (np.percentile(x[:, i], [5, 50]) for x in (full, own, usual))
        print(f"{s:14s} {a[0]:14.0f} {a[1]:6.0f} {b[0]:16.0f} {b[1]:6.0f} {c[0]:10.0f} {c[1]:6.0f}")
    U = np.median(usual, axis=0)
    print("usual span (p50 of the largest):", {s: int(round(u, -1)) for s, u in zip(SENSORS_5DT14, U)})
    low = usual / U
    print(f"largest span / usual span: p1 {np.percentile(low, 1):.2f}, p5 {np.percentile(low, 5):.2f}, "
          f"min {low.min():.2f}")
    from handcal.calibration.checks.glove_check import OrderCheck
    from handcal.devices.simulator.live import draw_wiring
    ok, ok_wired, margins = 0, 0, []
    for seed, m in enumerate(single):                     # m: (movement, real sensor) spans
        R = m / m.max(axis=0)                             # as OrderCheck: each value by its largest span
        margins.append(np.min([R[i, i] - np.delete(R[i], i).max() for i in range(len(SENSORS_5DT14))]))
        for wiring in ({}, draw_wiring(seed)):
            hw = [SENSORS_5DT14.index(wiring.get(n, n)) for n in SENSORS_5DT14]
            oc = OrderCheck(SENSORS_5DT14)
            rows = [SENSORS_5DT14.index(p.sensor) for p in oc.prompts]       # the movements in the check's order
            oc.spans = m[rows][:, hw]                     # what the values read under each name showed
            oc.index = len(oc.prompts)
            found = oc.result().sensor_map
            if wiring:
                ok_wired += found == wiring
            else:
                ok += found == {}
    print(f"order check (handcal.calibration.checks.glove_check.OrderCheck on the noise-free spans of the single movements): "
          f"SDK order confirmed for {ok} of {n}; a drawn swapped / mirrored / reversed order found exactly for "
          f"{ok_wired} of {n}; smallest margin own - strongest other value (scaled): p5 {np.percentile(margins, 5):.2f}, "
          f"min {np.min(margins):.2f}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 60)
