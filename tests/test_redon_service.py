"""The wizard's re-donning service (`handcal.app.services.redon.RedonRun`, no Qt): glove-only takes recorded from the
live simulated glove put on again, the live angles improving after the static, then the verdict and the export."""
from __future__ import annotations

import json

import numpy as np
import pytest

from handcal.app.cli.main import main


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    root = tmp_path_factory.mktemp("redon_service")
    assert main(["simulate", str(root / "d1"), "--seed", "4", "--held-poses", "--duration-scale", "0.6"]) == 0
    assert main(["process", str(root / "d1"), "-o", str(root / "d1.cal")]) == 0
    return root, root / "d1.cal" / "calibration.json"


def test_redon_run_records_improves_and_exports(calibrated):
    from handcal.app.services.redon import RedonRun
    from handcal.core.errors import InputError
    from handcal.devices.simulator.donning import redon_glove
    from handcal.devices.simulator.live import SimulatedGlove, SimulatedHand
    from handcal.devices.simulator.subject import VirtualSubject

    root, cal_path = calibrated
    hand = SimulatedHand(VirtualSubject(4), seed=4, speed=float("inf"))
    hand.glove = redon_glove(hand.glove, 2, beyond=False)          # the glove put on again
    glove = SimulatedGlove(hand)
    glove.start()
    hand.clock.pause_at(hand.now())
    try:
        run = RedonRun(cal_path, root / "visit2", glove)
        assert [s.kind for s in run.steps] == ["static", "flexion", "abad", "thumb_circumduction", "fist",
                                               "grasp_cylinder"]
        with pytest.raises(InputError, match="record"):
            run.finish()
        seen = {}
        for step in run.steps:
            hand.set_movement(step.kind)
            hand.clock.step(0.6)
            run.start(step.name)
            hand.clock.step(step.seconds)
            run.stop()
            hand.clock.step(0.3)
            run.live.poll()
            seen[step.kind] = run.stage
        assert seen["static"] == "re-zeroed on the static take" and seen["grasp_cylinder"].startswith("re-donned")
        # the live angles in the static pose read near the calibration session's static once re-zeroed
        hand.set_movement("static")
        hand.clock.step(2.0)
        run.live.poll()
        _, deg = run.live.buffer.latest(30)
        k = run.live.columns.index("index_mcp_fe")
        assert abs(np.median(deg[:, k])) < 3.0
        res = run.finish()
        assert res.calibration["redon"]["verdict"]["usable"] in (True, False)
        cal_out, report = run.export()
        data = json.loads(cal_out.read_text())
        assert data["redon"]["held_poses"] == ["fist", "grasp_cylinder"] and report.exists()
        meta = json.loads((root / "visit2" / "session.json").read_text())
        assert meta["calibration"].endswith("calibration.json") and len(meta["trials"]) == 6
        assert all("markers" not in t for t in meta["trials"])
    finally:
        glove.stop()
