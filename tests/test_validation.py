"""Validation statistics and the paper-style tables."""
import numpy as np
import pytest

from handcal.calibration.checks.validation import (PAPER_TABLE3, PAPER_TABLE4, compare, diff_stats, render_text, table2,
                                    table3, table4)
from test_glove_synthetic import make_table


def test_diff_stats():
    s = diff_stats(np.array([1.0, 3.0, np.nan, 2.0]))
    assert (s.mean_deg, s.n) == (2.0, 3)
    assert s.sd_deg == pytest.approx(1.0) and s.rms_deg == pytest.approx(np.sqrt(14 / 3))
    assert diff_stats(np.array([np.nan])) is None


def test_compare_is_reference_minus_estimate_and_interpolates_time():
    t = np.arange(100) / 60.0
    ref = make_table(t, ("index_mcp_fe", "index_pip_fe"), np.column_stack([t * 60, np.full(100, 5.0)]))
    te = t[:-1] + 0.5 / 60                                  # estimate on another clock
    est = make_table(te, ("index_mcp_fe", "thumb_ip_fe"), np.column_stack([te * 60 - 2.0, te]))
    out = compare([(est, ref), (est, ref)])
    assert set(out) == {"index_mcp_fe"}
    assert out["index_mcp_fe"].mean_deg == pytest.approx(2.0)
    assert out["index_mcp_fe"].sd_deg == pytest.approx(0.0, abs=1e-9)
    assert out["index_mcp_fe"].n == 2 * 99


def test_tables_put_the_paper_beside_ours():
    stats = {"index_mcp_fe": diff_stats(np.array([-1.0, -2.0, -1.5])),
             "ring_pip_fe": diff_stats(np.array([0.5, 0.7]))}
    t4 = table4(stats, "reference")
    labels = [r[0] for r in t4.rows]
    assert "index MCP f-e" in labels and "ring PIP f-e" in labels and "index-middle ab-ad" in labels
    row = t4.rows[labels.index("index MCP f-e")]
    assert row[1] == "-1.5 ± 0.5" and row[-1] == "-1.5 ± 1.5"          # ours, then the paper's
    assert t4.values[labels.index("index MCP f-e")][-1] == PAPER_TABLE4["reference"]["index_mcp_fe"]
    text = render_text(t4)
    lines = text.splitlines()
    assert lines[0].startswith("Table 4") and len({len(l) for l in lines[1:2]}) == 1
    assert "+0.8 ± 3.0" in text                                        # the paper's thumb CMC f-e
    t3 = table3({}, columns=list(PAPER_TABLE3))
    assert len(t3.rows) == len(PAPER_TABLE3) and "-17.5 ± 1.3" in t3.render()
    t2 = table2({("index", "proximal"): {"cor": (46.0, 0.8), "markers": None, "anthropometry": 45.1}})
    assert t2.rows[0][:4] == ("index proximal", "46.0 ± 0.8", "", "45.1")
    assert t2.rows[0][4] == "47.4 ± 0.7"
    assert t2.to_dict()["columns"][0] == "segment"


def test_an_sd_as_shown_says_why_there_is_none():
    """sd_text: one decimal, two below 0.05, '<0.01' below that; none from one value (n 1) or NaN: 'no SD',
    and where the count is given the reason with it (the report's SD column, Review's detail)."""
    from handcal.calibration.checks.validation import sd_text
    from handcal.calibration.vocabulary import NO_SD, NO_SD_ONE

    assert [sd_text(x) for x in (1.26, 0.02, 0.001)] == ["1.3", "0.02", "<0.01"]
    assert sd_text(None) == sd_text(np.nan) == NO_SD == "no SD"
    assert sd_text(0.0, n=1) == NO_SD_ONE == "no SD (one validation sample)"    # a computed 0.0 of one value
    assert sd_text(1.26, n=2) == "1.3" and sd_text(np.nan, n=5) == NO_SD
