"""benchmarks/dip_gain_trace.py: its gain and dilution read known answers, and its true chain reads the truth."""
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from dip_gain_trace import gain, level_reliability, reliability, trace  # noqa: E402


def _flexion(n=1200, rate=60.0):
    t = np.arange(n) / rate
    return np.radians(40.0 + 35.0 * np.sin(2 * np.pi * 0.4 * t) + 10.0 * np.sin(2 * np.pi * 1.1 * t))


def test_gain_reads_a_known_slope_whatever_the_slow_offset():
    truth = _flexion()
    t = np.arange(truth.size) / 60.0
    est = 0.8 * truth + np.radians(3.0) * np.sin(2 * np.pi * 0.02 * t)    # a slow drift: offsets, not gain
    assert abs(gain(est, truth) - 0.8) < 0.01


def test_reliability_reads_a_known_dilution():
    truth = _flexion(20000)
    sd = np.radians(8.0)
    est = truth + np.random.default_rng(1).normal(0.0, sd, truth.size)
    w = 30
    dt = truth[w:] - truth[:-w]
    expected = np.var(dt) / (np.var(dt) + 2 * sd ** 2)
    assert abs(reliability(est, truth) - expected) < 0.01
    assert expected < 0.92                                   # the case dilutes: the test can tell
    assert abs(level_reliability(est, truth) - np.var(truth) / (np.var(truth) + sd ** 2)) < 0.01


def test_the_true_chain_reads_the_truth_when_nothing_disturbs_the_markers():
    rows = trace(0, 140.0, "nominal", ["little"], variants=("none",))
    r = rows[0]
    assert abs(r["true_chain_dip_gain"] - 1.0) < 0.005
    assert abs(r["oracle_dip_gain"] - 1.0) < 0.005
    # the shipped fit holds the markers' along offsets at 0: its DIP centre moves by their difference
    assert abs(r["fit"]["L2"] - r["true"]["L2"] - (r["true"]["a2"] - r["true"]["a1"])) < 0.3
