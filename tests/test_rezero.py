"""Re-zero on a static pose at the operator's request (`handcal.calibration.live.rezero`; `handcal stream`, Try it live):
the re-donning machinery restricted to the offsets. Truth: the simulator's glove with known offsets moved."""
from __future__ import annotations

import numpy as np
import pytest

from handcal.app.cli.main import main

HANG = 30.0


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    """A processed simulated session (subject 6) and a glove-only session of the same glove with every offset
    moved by +90 counts: (calibration, static GloveData of the moved glove, flexion GloveData of it)."""
    from handcal.calibration.output.calibration_file import load_calibration
    from handcal.devices.files.session_io import load_session, load_trial_glove
    from handcal.devices.simulator.glove_model import GloveModel
    from handcal.devices.simulator.session import REDON_PLAN, simulate_session
    from handcal.devices.simulator.subject import VirtualSubject

    root = tmp_path_factory.mktemp("rezero")
    assert main(["simulate", str(root / "d1"), "--seed", "6", "--duration-scale", "0.5", "--drift", "0"]) == 0
    assert main(["process", str(root / "d1"), "-o", str(root / "cal")]) == 0
    g = GloveModel(6, 6)
    g.offset = g.offset + 90.0
    g.donning = 2
    simulate_session(root / "r", seed=6, subject=VirtualSubject(6), glove=g, glove_only=True, plan=REDON_PLAN)
    ses = load_session(root / "r")
    cal = load_calibration(root / "cal" / "calibration.json")
    return cal, load_trial_glove(ses, ses.trial("static")), load_trial_glove(ses, ses.trial("flexion"))


def _static_error(cal, glove, ref):
    from handcal.calibration.glove.apply import apply_calibration
    tab, _ = apply_calibration(cal, glove)
    return max(abs(float(np.nanmedian(tab.column(e["angle"]))) - ref.get(e["angle"], 0.0))
               for e in cal["sensors"].values())


def test_rezero_calibration_restores_the_static_and_refuses_a_moving_hand(setup):
    from handcal.calibration.live.rezero import rezero_calibration

    cal, static, flexion = setup
    ref = cal["redon_anchors"]["poses"]["static"]["angles_deg"]
    assert _static_error(cal, static, ref) > 3.0                      # the moved glove reads off
    out = rezero_calibration(cal, cal, static.time_s, static.raw, static.sensors)
    assert out.calibration is not None and out.text.startswith("re-zeroed")
    assert _static_error(out.calibration, static, ref) < 1.0
    offs = [c["offset_counts"] for c in out.calibration["redon"]["sensors"].values()]
    assert np.median(offs) == pytest.approx(90.0, abs=10.0)
    moving = rezero_calibration(cal, cal, flexion.time_s, flexion.raw, flexion.sensors)
    assert moving.calibration is None and "moved" in moving.text
    # twice: from the calibration as loaded, not accumulated
    again = rezero_calibration(cal, out.calibration, static.time_s, static.raw, static.sensors)
    assert _static_error(again.calibration, static, ref) < 1.0
    assert again.calibration["redon"]["from"]["calibration_id"] == out.calibration["redon"]["from"]["calibration_id"]


def test_live_glove_rezero_on_request(setup):
    """Try it live's glove (`LiveCalibratedGlove.rezero`) and the stream's `AngleStreamer.request_rezero`."""
    from handcal.calibration.live.stream import AngleStreamer
    from handcal.app.services.try_live_compare import LiveCalibratedGlove
    from handcal.devices.live.replay import ReplayGlove

    cal, static, _ = setup
    ref = cal["redon_anchors"]["poses"]["static"]["angles_deg"]
    src = ReplayGlove(static, speed=float("inf"))
    live = LiveCalibratedGlove(cal, src)
    src.start()
    assert src.wait(HANG)
    text = live.rezero()
    assert text.startswith("re-zeroed"), text
    t, deg = live.calibrator(static.time_s, static.raw)[:2]
    j = {c: i for i, c in enumerate(live.columns)}
    assert max(abs(float(np.median(deg[:, j[e["angle"]]])) - ref.get(e["angle"], 0.0))
               for e in cal["sensors"].values()) < 1.0
    # the stream: a request is served at the next block, the outcome said once
    published, said = [], []
    src2 = ReplayGlove(static, speed=float("inf"))
    st = AngleStreamer(cal, src2, lambda t, v: published.append(v))
    st.on_rezero = said.append
    st.attach()
    src2.start()
    assert src2.wait(HANG)
    st.step(1.0)
    before = np.concatenate(published)
    st.request_rezero()
    import time
    st._sink(static.time_s + 100.0, static.raw)       # the glove's next block (the pose still held), as the source
    time.sleep(0.01)
    st.step(1.0)
    assert said and said[0].startswith("re-zeroed"), said
    after = published[-1]
    k = st.columns.index("index_mcp_fe")
    assert abs(np.median(after[:, k]) - ref["index_mcp_fe"]) < 1.0 < abs(np.median(before[:, k]) - ref["index_mcp_fe"])
    st.detach()
