"""Warnings in plain words, said once per cause, and nothing said for a share of a trial that rounds to 0 %."""
from handcal.calibration.angles.determinacy import FRAME, Cause, report
from handcal.core.notices import Warnings

COLS = ("index_mcp_abad", "index_mcp_fe", "middle_mcp_fe")


def _frame_lost(frames, n=3000, rate=100.0):
    return Cause(COLS, (FRAME,), "frame", frames, n, rate)


def test_a_hand_frame_lost_for_a_few_frames_is_not_reported_as_0_percent():
    for method in ("reference", "ik"):
        w = Warnings()
        report({"static": [_frame_lost(1)], "mcp_fe": [_frame_lost(2)], "flexion_v1": [_frame_lost(3)]}, w, method)
        assert not any("0 % of the trial" in n.message or "0.0 s" in n.message for n in w), w.lines()
        assert w.count == 0, w.lines()                   # 0.01-0.03 s: below what is worth saying


def test_a_short_loss_goes_into_the_summary_with_its_seconds_and_a_long_one_is_said_with_its_share():
    w = Warnings()
    report({"static": [_frame_lost(30)], "mcp_fe": [_frame_lost(600)]}, w, "reference")
    lines = [n.message for n in w.grouped()]
    assert len(lines) == 2, lines
    long = next(m for m in lines if "20 % of the trial" in m)
    assert "mcp_fe, reference angles" in long and "the hand frame lost" in long
    short = next(m for m in lines if "short NaN stretches" in m)
    assert short.startswith("reference angles: the hand frame lost (0.3 s): short NaN stretches") and "0 %" not in short


def test_the_short_stretches_line_names_the_longest_markers_and_the_angles_with_no_solution():
    """The summary of short stretches says what each is in words: markers missing (the three longest, then
    how many more and their longest), angles the markers seen could not give (named, with their seconds; not
    "(no solution)"), the hand frame lost."""
    gaps = [Cause(("index_dip_fe",), (lab,), "gaps", fr, 3000, 100.0)
            for lab, fr in (("TIP2", 40), ("DIP2", 30), ("TIP3", 20), ("PIP4", 12), ("TIP5", 11))]
    nosol = Cause(("thumb_ip_fe",), ("MCP1", "IP1", "TIP1"), "method", 22, 3000, 100.0)
    w = Warnings()
    report({"flexion": gaps + [nosol, _frame_lost(10)], "abad": [Cause(("thumb_ip_fe",), ("IP1",), "method", 15,
                                                                        3000, 100.0)]}, w, "reference")
    (line,) = [n.message for n in w.grouped()]
    assert line == ("reference angles: markers missing longer than the 0.2 s fill limit (TIP2 0.4 s, DIP2 0.3 s, "
                    "TIP3 0.2 s and 2 other markers, each 0.1 s or less), angles the markers seen could not give "
                    "(Thumb IP 0.4 s), the hand frame lost (0.1 s): short NaN stretches (each under 5 % of its "
                    "trial; seconds summed over the trials)"), line
    assert "no solution" not in line


def test_the_same_cause_in_several_takes_and_methods_is_one_grouped_line():
    w = Warnings()
    for method in ("reference", "ik"):
        report({t: [_frame_lost(600)] for t in ("static", "mcp_fe", "flexion_v1")}, w, method)
    assert len(w.warnings) == 6                          # found six times ...
    grouped = w.grouped()
    assert len(grouped) == 1                             # ... said once
    msg = grouped[0].message
    assert msg.startswith("The hand frame lost (fewer than three dorsum markers seen), in 6 places: ")
    for where in ("static, reference angles", "mcp_fe, IK angles", "flexion_v1, reference angles"):
        assert where in msg
    assert msg.count("hand frame lost") == 1
    assert w.lines() == [f"handcal: warning: {msg}"]     # the CLI prints the grouped line


def test_different_causes_stay_apart_and_a_single_one_keeps_its_own_words():
    w = Warnings()
    w.warn("static: index_pip_fe: NaN in 2.0 s", topic="angle", cause="PIP2 missing longer than 0.2 s")
    w.warn("mcp_fe: index_pip_fe: NaN in 3.0 s", topic="angle", cause="PIP2 missing longer than 0.2 s")
    w.warn("flexion: ring_pip_fe: NaN in 3.0 s", topic="angle", cause="PIP4 missing longer than 0.2 s")
    w.warn("no cause given: kept as it is", topic="range")
    w.warn("no cause given: kept as it is", topic="range")   # a repeat: kept once
    msgs = [n.message for n in w.grouped()]
    assert msgs == ["PIP2 missing longer than 0.2 s, in 2 places: static: index_pip_fe: NaN in 2.0 s; "
                    "mcp_fe: index_pip_fe: NaN in 3.0 s",
                    "flexion: ring_pip_fe: NaN in 3.0 s: PIP4 missing longer than 0.2 s",
                    "no cause given: kept as it is"]
