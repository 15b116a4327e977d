"""Live-view helpers: rolling arrays, joint-by-joint plots from ring buffers, 2-D marker projection, 3-D pose."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pytestqt")

from handcal.devices.live.ringbuffer import RingBuffer  # noqa: E402


def test_rolling_keeps_the_newest_samples_in_order():
    from handcal.app.live_plots.rolling import Rolling
    r = Rolling(10, 2)
    r.append(np.arange(4.0), np.arange(8.0).reshape(4, 2))
    assert r.n == 4 and np.array_equal(r.t[-4:], np.arange(4.0)) and np.isnan(r.t[:6]).all()
    r.append(np.arange(4.0, 13.0), np.zeros((9, 2)))
    assert r.n == 10 and np.array_equal(r.t, np.arange(3.0, 13.0))
    r.append(np.arange(100.0, 125.0), np.ones((25, 2)))     # more than capacity at once
    assert np.array_equal(r.t, np.arange(115.0, 125.0)) and (r.y == 1).all()


def test_joint_plots_read_the_ring_buffers_joint_by_joint_and_count_drops(qtbot):
    from handcal.app.live_plots.page import JointPlots
    from tests.test_app_fakes import FakeEstimator, FakeStream

    class Est(FakeEstimator):                       # angle columns as the live estimator gives them
        columns = ("index_mcp_fe", "middle_mcp_fe", "ring_mcp_fe", "little_mcp_fe")

        def update(self, pts, labels, times_s=None):
            return np.column_stack([pts[:, 0, 0], pts[:, 0, 0] * 2, pts[:, 0, 0] * 3, np.full(len(pts), np.nan)])

    glove, tracker = FakeStream("glove", rate_hz=10.0), FakeStream("markers", rate_hz=10.0)
    glove.buffer = RingBuffer(200, 14)
    plots = JointPlots(("index_mcp_fe", "middle_mcp_fe", "ring_mcp_fe", "little_mcp_fe"), angle_every=1,
                       scatter_every=1)
    qtbot.addWidget(plots)
    plots.resize(900, 500)
    plots.show()
    plots.attach(glove, tracker, Est())
    t = np.arange(50) / 10.0
    glove.buffer.append(t, np.tile(t[:, None] * 100, (1, 14)))
    tracker.buffer.append(t, np.repeat(t[:, None, None], len(tracker.names), 1).repeat(3, 2))
    assert plots.poll() == 100
    jp = plots.joint_plots[1]
    assert jp.sensor == "middle_near" and jp.vb2 is not None       # the sensor on its own axis
    x, y = jp.angle_curve.getData()
    assert np.isclose(x[-1], 0.0) and np.isclose(x[0], -4.9) and np.allclose(y, 2 * t)
    xs, ys = jp.sensor_curve.getData()
    np.testing.assert_allclose(ys, 100 * t)
    assert np.isnan(plots.joint_plots[3].angle_curve.getData()[1]).all()   # no angle: a gap, not zeros
    # the scatter pairs each angle frame with the glove's counts interpolated at its time
    raw, ang = plots.scatter_points("middle_near")
    np.testing.assert_allclose(raw, 100 * t[:raw.size], atol=1e-9)
    np.testing.assert_allclose(ang, 2 * t[:raw.size])
    assert raw.size == 50 and plots.scatters[1].range_text() == "0\u2013490 counts\n0\u201310\u00b0"   # range covered
    assert "0\u2013490 counts" in plots.scatters[1].text.textItem.toPlainText()
    plots.clear_scatter()                          # a new take: only the frames from now on
    assert plots.scatter_points("middle_near")[0].size == 0
    t2 = 5.0 + np.arange(300) / 10.0               # 300 > capacity: 100 overwritten unread
    glove.buffer.append(t2, np.zeros((300, 14)))
    plots.poll()
    assert plots.dropped == 100
    x, _ = plots.joint_plots[0].sensor_curve.getData()
    assert x.min() >= -10.0 and x.size <= plots.max_points        # only the window, subsampled


def test_joint_plots_read_the_estimator_s_interface_as_its_fields(qtbot):
    """The plot reads LiveAngleEstimator's interface (columns, geometry, untrusted, update, redraw) by its
    fields: a stand-in without `untrusted` or `geometry` is an AttributeError at once, not a plot that silently
    says nothing is hidden; the tests' stand-in has only names a real estimator has, which sets `untrusted` and
    `geometry` from construction."""
    from handcal.app.live_plots.page import JointPlots
    from handcal.calibration.live.live_angles import LiveAngleEstimator
    from tests.test_app_fakes import FakeEstimator, FakeStream

    real = LiveAngleEstimator(190.0, 85.0, "right")
    assert real.untrusted == {} and real.geometry is not None
    own = {n for n in vars(FakeEstimator) if not n.startswith("_")} | set(vars(FakeEstimator()))
    assert own == {"columns", "geometry", "untrusted", "update", "redraw"} and all(hasattr(real, n) for n in own)

    class Est(FakeEstimator):
        columns = ("index_mcp_fe", "middle_mcp_fe")

        def update(self, pts, labels, times_s=None):
            return pts[:, 0, :2]

    def plots_of(est):
        tracker = FakeStream("markers", rate_hz=10.0)
        plots = JointPlots(Est.columns, angle_every=1)
        qtbot.addWidget(plots)
        plots.attach(None, tracker, est)
        t = np.arange(10) / 10.0
        tracker.buffer.append(t, np.repeat(t[:, None, None], len(tracker.names), 1).repeat(3, 2))
        return plots

    est = Est()
    est.untrusted = {"middle_mcp_fe": "Middle finger knuckle flexion: not shown, its markers are too close ..."}
    plots = plots_of(est)
    plots.poll()
    assert [jp.note_text for jp in plots.joint_plots] == ["", "not shown: markers too close to read it"]
    no_trust = Est()
    del no_trust.untrusted
    plots = plots_of(no_trust)
    with pytest.raises(AttributeError, match="untrusted"):
        plots.poll()

    class NoGeometry:                                   # the rest of the interface, no geometry
        columns, untrusted, update, redraw = Est.columns, {}, Est.update, Est.redraw

    with pytest.raises(AttributeError, match="geometry"):
        plots_of(NoGeometry())


def test_joint_plots_run_the_estimator_every_second_poll_and_keep_every_scatter_point(qtbot):
    from handcal.app.live_plots.page import SCATTER_POINTS, JointPlots
    from tests.test_app_fakes import FakeEstimator, FakeStream

    class CountingEstimator(FakeEstimator):
        columns = ("index_mcp_fe", "thumb_ip_fe")

        def __init__(self):
            super().__init__()
            self.calls, self.frames = 0, 0

        def update(self, pts, labels, times_s=None):
            self.calls += 1
            self.frames += pts.shape[0]
            return np.column_stack([pts[:, 0, 0], pts[:, 1, 0]])

    glove, tracker = FakeStream("glove", rate_hz=75.0), FakeStream("markers", rate_hz=60.0)
    est = CountingEstimator()
    plots = JointPlots(("index_mcp_fe", "thumb_ip_fe"), angle_every=2)
    qtbot.addWidget(plots)
    plots.attach(glove, tracker, est)
    for u in range(10):                               # 1/30 s of new samples per poll, like the GUI timer
        t_m = (2 * u + np.arange(2)) / 60.0
        tracker.buffer.append(t_m, np.full((2, len(tracker.names), 3), float(u)))
        glove.buffer.append((2.5 * u + np.arange(3)) / 75.0, np.zeros((3, 14)))
        plots.poll()
    assert est.calls == 5 and est.frames == 20        # half the calls, every frame
    assert plots.angles.n == 20 and plots.glove.n == 30 and plots.dropped == 0
    # a long take: the scatter keeps at most SCATTER_POINTS, thinned evenly, never beyond the glove's newest
    plots.clear_scatter()                             # Record: the scatter starts afresh (the pairs above go)
    assert plots.scatter_points("index_near")[0].size == 0
    n = 3 * SCATTER_POINTS
    t = 1.0 + np.arange(n) / 60.0
    glove.buffer.append(t, np.tile(t[:, None], (1, 14)))
    tracker.buffer.append(t, np.repeat(t[:, None, None], len(tracker.names), 1).repeat(3, 2))
    for _ in range(2):
        plots.poll()
    raw, ang = plots.scatter_points("index_near")
    assert SCATTER_POINTS // 2 <= raw.size <= SCATTER_POINTS
    np.testing.assert_allclose(raw, ang, atol=1e-9)    # same time on both: the pairing is exact
    assert np.all(np.diff(raw) > 0)


def test_wide_line_is_hairline_copies_one_pixel_apart_and_nan_breaks_it(qtbot):
    from handcal.app.live_plots.items import PathCurve
    import pyqtgraph as pg
    c = PathCurve(pg.mkPen("r", width=2))
    assert c.pen().width() == 0 and len(c.passes) == 3              # a hairline, drawn three times
    x = np.arange(6.0)
    y = np.array([0.0, 1, 2, np.nan, 4, 5])
    c.set_data(x, y, pixel=(0.1, -0.2))
    path = c.path()
    pts = np.array([[path.elementAt(i).x, path.elementAt(i).y] for i in range(path.elementCount())])
    starts = [i for i in range(path.elementCount()) if path.elementAt(i).isMoveTo()]
    assert len(starts) == 2                                        # the NaN splits it in two runs
    first = pts[:starts[1]]
    np.testing.assert_allclose(first[:3], [[0, 0], [1, 1], [2, 2]])                  # the data
    np.testing.assert_allclose(first[3:6], [[2.1, 2], [1.1, 1], [0.1, 0]])           # back, 1 px right
    np.testing.assert_allclose(first[6:], [[0, -0.2], [1, 0.8], [2, 1.8]])           # again, 1 px down
    x_, y_ = c.getData()
    assert x_ is x and y_ is y                                      # the data as given (tests, pages)
    thin = PathCurve(pg.mkPen("k", width=1))
    thin.set_data(x[:3], y[:3])
    assert thin.path().elementCount() == 3 and len(thin.passes) == 1


def test_scatter_dots_land_where_the_axes_say_and_the_hidden_tab_waits(qtbot):
    from handcal.app.live_plots.page import JointPlots
    from tests.test_app_fakes import FakeEstimator, FakeStream

    class Est(FakeEstimator):
        columns = ("index_mcp_fe",)

        def update(self, pts, labels, times_s=None):
            return pts[:, 0, :1]

    glove, tracker = FakeStream("glove", rate_hz=10.0), FakeStream("markers", rate_hz=10.0)
    plots = JointPlots(("index_mcp_fe",), angle_every=1, scatter_every=1)
    qtbot.addWidget(plots)
    plots.resize(1000, 500)
    plots.show()
    plots.attach(glove, tracker, Est())
    t = np.arange(40) / 10.0
    glove.buffer.append(t, np.tile(1000 + 200 * t[:, None], (1, 14)))
    tracker.buffer.append(t, np.repeat((10 * t)[:, None, None], len(tracker.names), 1).repeat(3, 2))
    plots.poll()
    sc = plots.scatters[0]
    raw, ang = sc.getData()
    assert raw.size >= 30
    vb = sc.plot.vb
    (x0, x1), (y0, y1) = vb.viewRange()
    w, h = int(vb.width()), int(vb.height())
    img = sc.dots.img
    assert img.shape == (h, w)
    lit = img == sc.argb
    for r, a in zip(raw[::7], ang[::7]):                  # each point is a dot at its place in the view
        px, py = int((r - x0) * w / (x1 - x0)), int((y1 - a) * h / (y1 - y0))
        assert lit[py, px]
    assert lit.sum() <= 9 * raw.size and not lit[:, :2].any() and not lit[:2].any()   # 3x3 dots, none at the edge
    n_lit = lit.sum()
    plots.resize(700, 500)                                # compact: one part at a time
    qtbot.waitUntil(lambda: not plots.switch.isHidden(), timeout=5000)
    plots.switch.setCurrentIndex(0)
    assert plots._right.isHidden()
    t2 = 4.0 + np.arange(20) / 10.0
    glove.buffer.append(t2, np.tile(1000 + 200 * t2[:, None], (1, 14)))
    tracker.buffer.append(t2, np.repeat((10 * t2)[:, None, None], len(tracker.names), 1).repeat(3, 2))
    plots.poll()
    assert plots._sc_dirty and sc.getData()[0].size == raw.size    # collected, not drawn behind the tab
    plots.switch.setCurrentIndex(1)                       # shown: drawn at once, with the new points
    assert not plots._sc_dirty and sc.getData()[0].size > raw.size
    assert (sc.dots.img == sc.argb).any() and sc.range_text().startswith("1000\u2013")
    assert n_lit > 0


def test_joint_plots_lay_out_by_digit_and_shorten_titles_to_fit(qtbot):
    from handcal.app.live_plots.page import JointPlots
    from handcal.calibration.vocabulary import MOVEMENT_ANGLES, angle_name, angle_short
    plots = JointPlots(MOVEMENT_ANGLES["pip_dip_fe"])
    qtbot.addWidget(plots)
    plots.resize(1100, 600)
    plots.show()
    qtbot.waitUntil(lambda: plots.joints_view.width() > 500, timeout=5000)
    cells = plots._ncols["joints"]
    assert cells[:2] == [(0, 0, 1), (0, 1, 1)] and cells[2:4] == [(1, 0, 1), (1, 1, 1)]   # a row per finger: PIP | DIP
    assert [p.title for p in plots.joint_plots] == [angle_name(c) for c in MOVEMENT_ANGLES["pip_dip_fe"]]  # plain
    dip = plots.joint_plots[1]
    assert dip.sensor is None and dip.plot.getAxis("right").labelText == "no sensor"
    assert plots.switch.isHidden()
    plots.resize(700, 500)                             # narrow: one part at a time, short names
    qtbot.waitUntil(lambda: not plots.switch.isHidden(), timeout=5000)
    assert plots._right.isHidden()
    plots.switch.setCurrentIndex(1)
    assert plots._left.isHidden() and not plots._right.isHidden()
    plots.switch.setCurrentIndex(0)
    plots.resize(450, 500)                             # too narrow for any plain name: the short ones
    qtbot.waitUntil(lambda: plots.joints_view.width() < 470, timeout=5000)
    assert [p.title for p in plots.joint_plots] == [angle_short(c) for c in MOVEMENT_ANGLES["pip_dip_fe"]]
    # open and close: a row per digit, the thumb's three as wide as a finger's two
    wide = JointPlots(MOVEMENT_ANGLES["flexion"])
    qtbot.addWidget(wide)
    wide.resize(1100, 600)
    wide.show()
    qtbot.waitUntil(lambda: wide.joints_view.width() > 500, timeout=5000)
    assert wide._ncols["joints"][:2] == [(0, 0, 3), (0, 3, 3)] and wide._ncols["joints"][-3:] == [(4, 0, 2), (4, 2, 2), (4, 4, 2)]
    titles = {p.column: p.title for p in wide.joint_plots}     # one style per row: plain where the row fits
    assert titles["index_mcp_fe"] == angle_name("index_mcp_fe") and titles["thumb_cmc_fe"] == angle_short("thumb_cmc_fe")


def test_project_2d_gives_a_dorsal_view_fingers_up():
    from handcal.app.pages.markers_page import project_2d
    from handcal.hand_model.marker_labels import SPEC_LABELS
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
    from handcal.app.gl_view import pose_from_angles
    cols = ("index_mcp_abad", "index_mcp_fe", "index_pip_fe", "thumb_cmc_fe", "thumb_ip_fe", "little_dip_fe")
    fq, tq = pose_from_angles(cols, [10.0, 45.0, np.nan, 20.0, 30.0, 5.0])
    np.testing.assert_allclose(fq["index"], np.radians([10.0, 45.0, 0.0, 0.0]))
    np.testing.assert_allclose(fq["little"], np.radians([0, 0, 0, 5.0]))
    np.testing.assert_allclose(tq, np.radians([20.0, 0, 0, 0, 30.0]))


def test_small_plot_axis_labels_do_not_crowd(qapp):
    """A 40-px joint plot over 0-90 deg gets round ticks at least 14 px apart (pyqtgraph's own choice put
    five labels there), and still two or more of them; a tall one gets finer ticks."""
    from handcal.app.live_plots.small_plot import UncrowdedAxis

    axis = UncrowdedAxis("left")
    for lo, hi, size in [(-5.0, 90.0, 40.0), (-12.0, 105.0, 35.0), (400.0, 2300.0, 40.0), (0.0, 1.0, 30.0),
                         (-5.0, 90.0, 200.0)]:
        (step, offset), = axis.tickSpacing(lo, hi, size)
        ticks = np.arange(np.ceil(lo / step), np.floor(hi / step) + 1) * step
        assert step * size / (hi - lo) >= UncrowdedAxis.LABEL_PX and ticks.size >= 2, (lo, hi, size, step)
        assert step / 10 ** np.floor(np.log10(step)) in (1.0, 2.0, 5.0) and offset == 0.0
    assert axis.tickSpacing(-5.0, 90.0, 200.0)[0][0] < axis.tickSpacing(-5.0, 90.0, 40.0)[0][0]
    assert axis.tickSpacing(3.0, 3.0, 40.0) == []
