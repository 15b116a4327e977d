"""The trial pages' live plots during the first takes, against the simulated subject's own angles (issue 21):
what the operator watches in the knuckle and finger-joint takes, recorded before their centres are known;
screenshots at 1280 x 800 and 1024 x 700 mid-take."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pytestqt")

from tests.helpers_sim_clock import record_take  # noqa: E402
from tests.helpers_wizard import next_page, open_wizard, save_shot, walk_to_trials  # noqa: E402


def _shown_vs_truth(page, c):
    """{column: (RMS deg vs the simulated hand, largest step deg, the truth's largest step, share shown)} of the
    angles in the page's plot window (every frame the plot read)."""
    from handcal.devices.simulator.kinematics import spec_angles

    plots, hand = page.plots, c.devices.simulated_hand
    A = plots.angles
    t = A.t[A.capacity - A.n:]
    y = A.y[A.capacity - A.n:]
    truth = spec_angles(hand.angles(hand.sim_time(t)))
    out = {}
    for jp in plots.joint_plots:
        j = plots._angle_idx[jp.column]
        d = y[:, j] - truth[:, j]
        ok = np.isfinite(d)
        step = np.abs(np.diff(y[:, j]))
        out[jp.column] = (float(np.sqrt(np.mean(d[ok] ** 2))) if ok.any() else np.nan,
                          float(np.nanmax(step)) if np.isfinite(step).any() else np.nan,
                          float(np.max(np.abs(np.diff(truth[:, j])))), float(ok.mean()))
    return out


def test_first_takes_live_plots_follow_the_hand(qtbot, qapp, tmp_path):
    w = open_wizard(qtbot, qapp, tmp_path, speed=float("inf"), duration_scale=0.6)
    c = w.controller
    seen = {}
    try:
        walk_to_trials(w, qtbot, side="right")
        record_take(w.trial_pages["static"], c, qtbot)
        assert c.live.wait(60)
        for name in ("mcp_fe", "pip_dip_fe"):
            next_page(w, qtbot)
            page = w.trial_pages[name]
            assert w.currentPage() is page

            def during(page=page, name=name):
                for _ in range(4):
                    page.poll()
                seen[name] = _shown_vs_truth(page, c)
                note = page.angles_note.text()
                assert "Zero: the static pose" in note and "take static" not in note, note
                for size in ((1280, 800), (1024, 700)):
                    w.resize(*size)
                    qapp.processEvents()
                    page.poll()
                    save_shot(w, f"live_{name}_{size[0]}x{size[1]}", tmp_path)
                w.resize(1280, 800)

            record_take(page, c, qtbot, during=during)
            assert c.live.wait(60)
            for _ in range(2 * page.plots.angle_every):        # the angles read, then drawn
                page.poll()
            save_shot(w, f"live_{name}_after_1280x800", tmp_path)
            A = page.plots.angles
            for jp in page.plots.joint_plots:                  # a joint not shown any more: gone from the window
                if jp.column in c.live.estimator().untrusted:
                    assert np.isnan(A.y[A.capacity - A.n:, page.plots._angle_idx[jp.column]]).all()
                    assert np.isnan(jp.angle_curve.getData()[1]).all()
            rep = c.takes.trials[name].report
            assert not [m for m in rep.live if "jumped" in m or "beyond" in m], rep.live
    finally:
        c.shutdown()
    print(seen)
    assert set(seen) == {"mcp_fe", "pip_dip_fe"}
    for name, cols in seen.items():
        assert sum(v[3] > 0.8 for v in cols.values()) >= 4      # most lines drawn
        for col, (rms, step, tstep, shown) in cols.items():
            if shown == 0.0:                     # not drawn: said on the plot instead
                continue
            assert shown > 0.8, (name, col, shown)
            assert rms < 5.0, (name, col, rms)
            assert step < tstep + 10.0, (name, col, step, tstep)
