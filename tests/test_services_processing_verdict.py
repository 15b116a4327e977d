"""The processing service makes the Review verdict once per result; a verdict that cannot be made is caught
there once (logged, its reason kept), so that every page shows the evidence and the Review page says why."""
from __future__ import annotations

import handcal.calibration.checks.verdict as verdict_module
from handcal.app.services.processing import Processing


def test_a_verdict_that_cannot_be_made_is_caught_once_and_says_why(monkeypatch):
    calls = []

    def broken(result):
        calls.append(result)
        raise ValueError("table4: no rows")

    monkeypatch.setattr(verdict_module, "review_verdict", broken)
    p = Processing(folder=lambda: None)
    assert p.review_verdict() is None and p.verdict_error() is None          # no result yet
    p.state.result = object()
    assert p.review_verdict() is None and p.review_verdict() is None
    assert p.verdict_error() == "table4: no rows" and len(calls) == 1       # made once, not per page
    monkeypatch.setattr(verdict_module, "review_verdict", lambda r: ("verdict of", r))
    p.state.result = second = object()
    assert p.review_verdict() == ("verdict of", second) and p.verdict_error() is None
