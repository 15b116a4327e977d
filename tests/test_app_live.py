"""Live-view helpers: rolling arrays, stream plots from ring buffers, 2-D marker projection, 3-D pose."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pytestqt")

from devices.ringbuffer import RingBuffer  # noqa: E402


def test_rolling_keeps_the_newest_samples_in_order():
    from app.live_plot import Rolling
    r = Rolling(10, 2)
    r.append(np.arange(4.0), np.arange(8.0).reshape(4, 2))
    assert r.n == 4 and np.array_equal(r.t[-4:], np.arange(4.0)) and np.isnan(r.t[:6]).all()
    r.append(np.arange(4.0, 13.0), np.zeros((9, 2)))
    assert r.n == 10 and np.array_equal(r.t, np.arange(3.0, 13.0))
    r.append(np.arange(100.0, 125.0), np.ones((25, 2)))     # more than capacity at once
    assert np.array_equal(r.t, np.arange(115.0, 125.0)) and (r.y == 1).all()


def test_stream_plot_reads_the_ring_buffer_and_counts_drops(qtbot):
    import pyqtgraph as pg
    from app.live_plot import StreamPlot
    w = pg.PlotWidget()
    qtbot.addWidget(w)
    buf = RingBuffer(200, 3)
    sp = StreamPlot(w.getPlotItem(), ("index_a", "middle_b", "middle_c"), rate_hz=10.0, window_s=10.0)
    assert list(sp.groups) == ["index", "middle"] and len(sp.curves) == 2      # one item per digit
    t = np.arange(50) / 10.0
    buf.append(t, np.column_stack([t, 2 * t, 3 * t]))
    assert sp.poll(buf) == 50
    x, y = sp.curves[1].getData()
    assert x.size == 100 and x[49] == 0.0 and np.isclose(x[0], -4.9)
    np.testing.assert_allclose(y, np.r_[2 * t, 3 * t])                        # middle_b then middle_c
    assert sp.poll(buf) == 0
    t2 = 5.0 + np.arange(300) / 10.0                            # 300 > capacity: 100 overwritten unread
    data = np.zeros((300, 3))
    data[-5:, 0] = np.nan                                       # missing samples are gaps, not zeros
    buf.append(t2, data)
    sp.poll(buf)
    assert sp.dropped == 100
    x, y = sp.curves[0].getData()
    assert x.min() >= -10.2 and np.isfinite(y).all()            # only the 10-s window, no NaN in the path
    sp.max_points = 20
    xs, ys = sp.window()
    assert xs.size <= 20 and xs[-1] == 0.0                      # subsampled, newest sample kept


def test_project_2d_gives_a_dorsal_view_fingers_up():
    from app.pages.markers_page import project_2d
    from hand_model.marker_labels import SPEC_LABELS
    rng = np.random.default_rng(0)
    pts = {lab: rng.normal(0, 1, 3) for lab in SPEC_LABELS}
    pts.update(CAP=np.array([0.0, 0, 10]), MCP2=np.array([60.0, 25, 10]), MCP3=np.array([62.0, 0, 10]),
               MCP5=np.array([55.0, -35, 10]), TIP3=np.array([160.0, 0, 10]))
    P = np.array([pts[lab] for lab in SPEC_LABELS])
    # any rigid motion of the lab frame gives the same picture
    a = 0.7
    R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]]) @ \
        np.array([[1, 0, 0], [0, np.cos(1.1), -np.sin(1.1)], [0, np.sin(1.1), np.cos(1.1)]])
    xy1 = project_2d(P, SPEC_LABELS)
    xy2 = project_2d(P @ R.T + 300.0, SPEC_LABELS)
    np.testing.assert_allclose(xy1, xy2, atol=1e-9)
    i = SPEC_LABELS.index
    assert xy1[i("TIP3"), 1] > xy1[i("MCP3"), 1] > xy1[i("CAP"), 1]      # fingers up
    assert xy1[i("MCP2"), 0] < xy1[i("MCP5"), 0]                        # thumb side left (right hand)
    L = P.copy()
    L[:, 0] *= -1                                                       # the mirror image: a left hand
    xyl = project_2d(L, SPEC_LABELS, "left")
    assert xyl[i("MCP2"), 0] > xyl[i("MCP5"), 0] and xyl[i("TIP3"), 1] > xyl[i("CAP"), 1]
    P[i("MCP5")] = np.nan
    assert np.isfinite(project_2d(P, SPEC_LABELS)[i("TIP3")]).all()      # PCA fallback


def test_pose_from_angles_maps_columns_to_model_dofs():
    from app.gl_view import pose_from_angles
    cols = ("index_mcp_abad", "index_mcp_fe", "index_pip_fe", "thumb_cmc_fe", "thumb_ip_fe", "little_dip_fe")
    fq, tq = pose_from_angles(cols, [10.0, 45.0, np.nan, 20.0, 30.0, 5.0])
    np.testing.assert_allclose(fq["index"], np.radians([10.0, 45.0, 0.0, 0.0]))
    np.testing.assert_allclose(fq["little"], np.radians([0, 0, 0, 5.0]))
    np.testing.assert_allclose(tq, np.radians([20.0, 0, 0, 0, 30.0]))


def test_live_plots_run_the_angle_estimator_every_second_poll_without_losing_frames(qtbot):
    from app.live_plot import LivePlots
    from tests.test_app_fakes import FakeStream

    class CountingEstimator:
        columns = ("index_mcp_fe", "thumb_ip_fe")

        def __init__(self):
            self.calls, self.frames = 0, 0

        def update(self, pts, labels):
            self.calls += 1
            self.frames += pts.shape[0]
            return np.column_stack([pts[:, 0, 0], pts[:, 1, 0]])

    glove, tracker = FakeStream("glove", rate_hz=75.0), FakeStream("markers", rate_hz=60.0)
    est = CountingEstimator()
    plots = LivePlots(angle_every=2)
    qtbot.addWidget(plots)
    plots.attach(glove, tracker, est)
    for u in range(10):                               # 1/30 s of new samples per poll, like the GUI timer
        t_m = (2 * u + np.arange(2)) / 60.0
        tracker.buffer.append(t_m, np.full((2, len(tracker.names), 3), float(u)))
        glove.buffer.append((2.5 * u + np.arange(2)) / 75.0, np.zeros((2, 14)))
        plots.poll()
    assert est.calls == 5 and est.frames == 20        # half the calls, every frame
    assert plots.angle_stream.rolling.n == 20 and plots.glove_stream.rolling.n == 20
    assert plots.dropped == 0
