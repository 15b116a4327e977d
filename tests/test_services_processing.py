"""Processing on its own (no Qt, no controller): a small simulated session through the pipeline, cancel,
export, the verdict and the typed ProcessResult."""
import dataclasses
import pytest

from handcal.app.services.processing import Processing
from handcal.calibration.personalised.personalised_model import PersonalisedModel
from handcal.calibration.pipeline import ProcessResult
from handcal.core.progress import Cancelled
from handcal.core.notices import Warnings
from handcal.devices.simulator.session import simulate_session


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    folder = tmp_path_factory.mktemp("proc") / "session"
    simulate_session(folder, duration_scale=0.4, validation_repeats=1)
    return folder


def test_cancel_leaves_the_earlier_state(session):
    p = Processing(lambda: session)
    seen = []

    def cancel():
        return len(seen) > 0                     # cancelled at the first check after some progress

    with pytest.raises(Cancelled):
        p.run(progress=lambda f, m: seen.append(f), cancel=cancel)
    assert seen and max(seen) < 1.0
    assert p.state.result is None and p.state.stale
    assert p.review_verdict() is None and p.run_warnings() == [] and p.fitted_coupling() == {}
    with pytest.raises(RuntimeError, match="nothing processed"):
        p.export()


def test_run_export_verdict(session):
    p = Processing(lambda: session, marker_set=lambda: "ik")
    assert dict(p.options().calibrate_against) == {"fingers": "ik", "thumb": "ik"}
    p = Processing(lambda: session)
    progress = []
    r = p.run(progress=lambda f, m: progress.append(f))
    assert isinstance(r, ProcessResult) and p.state.result is r and not p.state.stale
    assert progress[-1] == 1.0 and progress == sorted(progress)
    assert isinstance(r.personalised, PersonalisedModel) and isinstance(r.warnings, Warnings)
    assert isinstance(r.skipped, tuple) and r.take_offsets_s == {}
    assert r.sensor_plots and all("angle" in d for d in r.sensor_plots.values())
    assert {"gaps", "table2", "table3", "table4"} <= set(r.tables)
    assert set(p.fitted_coupling()) == {"index", "middle", "ring", "little"}
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.lag_s = 0.0                            # a frozen record
    v = p.review_verdict()
    assert v is not None and p.review_verdict() is v          # once per result
    assert p.report_path is None and p.calibration_path is None
    cal, report = p.export()
    assert cal == session / "calibration.json" and cal.is_file() and report.is_file()
    assert p.report_path == report and p.calibration_path == cal
    p.mark_stale()
    assert p.state.stale
    p.reset()
    assert p.state.result is None and p.state.exported == ()


def test_an_empty_result_reads_without_getattr():
    r = ProcessResult()
    assert (r.summary_text, r.tables, r.skipped, r.sensor_plots, r.personalised) == ("", {}, (), {}, None)
    assert list(r.warnings) == [] and r.take_offsets_s == {}
    r = ProcessResult(calibration={"lag": {"take_offsets_s": {"flexion": 0.02}}})
    assert r.take_offsets_s == {"flexion": 0.02}
