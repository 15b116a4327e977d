"""Optional 3-D view of the hand model posed by the live angles (pyqtgraph GLViewWidget).

Only where OpenGL works: `gl_available()` is False under QT_QPA_PLATFORM=offscreen/minimal or when
no OpenGL context can be made. pyqtgraph.opengl and OpenGL are imported only when the view is made.
"""
from __future__ import annotations

import logging
import os

import numpy as np
from PySide6 import QtGui, QtWidgets

log = logging.getLogger(__name__)
_AVAILABLE: bool | None = None


def gl_available() -> bool:
    """True if a real display with a working OpenGL context is present (checked once)."""
    global _AVAILABLE
    if _AVAILABLE is not None:
        return _AVAILABLE
    platform = (os.environ.get("QT_QPA_PLATFORM") or "").split(":")[0]
    app = QtGui.QGuiApplication.instance()
    name = app.platformName() if app is not None else platform
    if platform in ("offscreen", "minimal", "vnc") or name in ("offscreen", "minimal", "vnc", ""):
        _AVAILABLE = False
        return False
    try:
        ctx = QtGui.QOpenGLContext()
        surface = QtGui.QOffscreenSurface()
        surface.create()
        _AVAILABLE = bool(ctx.create() and ctx.makeCurrent(surface))
        if _AVAILABLE:
            ctx.doneCurrent()
        import OpenGL.GL  # noqa: F401
    except Exception as exc:
        log.info("no OpenGL: %s", exc)
        _AVAILABLE = False
    return _AVAILABLE


def pose_from_angles(columns, row_deg):
    """Angle columns (angles.md names) and one row in degrees -> (finger_q {finger: (4,) rad}, thumb_q (5,) rad).

    NaN angles are drawn as zero (straight); the thumb's opposition DOF is not measured: zero."""
    from hand_model.angles import FINGERS
    vals = {c: (0.0 if not np.isfinite(v) else float(np.radians(v))) for c, v in zip(columns, np.ravel(row_deg))}
    finger_q = {f: np.array([vals.get(f"{f}_{d}", 0.0) for d in ("mcp_abad", "mcp_fe", "pip_fe", "dip_fe")])
                for f in FINGERS}
    thumb_q = np.array([vals.get("thumb_cmc_fe", 0.0), vals.get("thumb_cmc_abad", 0.0), 0.0,
                        vals.get("thumb_mcp_fe", 0.0), vals.get("thumb_ip_fe", 0.0)])
    return finger_q, thumb_q


class HandView3D(QtWidgets.QWidget):
    """The hand mesh (hand_model.mesh.hand_mesh_arrays) posed by the latest live angles."""

    def __init__(self, controller, parent=None):
        super().__init__(parent)
        import pyqtgraph.opengl as gl
        self.controller = controller
        self.view = gl.GLViewWidget()
        self.view.setBackgroundColor((245, 245, 245))
        self.view.setCameraPosition(pos=QtGui.QVector3D(100, 0, 0), distance=420, elevation=35, azimuth=-120)
        grid = gl.GLGridItem(size=QtGui.QVector3D(400, 400, 1), color=(0, 0, 0, 60))
        grid.setSpacing(20, 20, 20)
        grid.translate(100, 0, -80)                # a table under the palm (hand frame: z dorsal)
        self.view.addItem(grid)
        self.mesh = None
        self._gl = gl
        self._model = None
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.addWidget(self.view)

    def pause(self):
        pass

    def _hand_model(self):
        if self._model is None:
            from hand_model.model import HandModel
            s = self.controller.subject
            self._model = HandModel.anthropometric(s.hand_length_mm, s.palm_width_mm, side=s.side)
        return self._model

    def refresh(self, columns, row_deg) -> None:
        """Re-pose the mesh from one row of live angles (degrees, columns named as in angles.md)."""
        from hand_model.mesh import hand_mesh_arrays
        try:
            finger_q, thumb_q = pose_from_angles(columns, row_deg)
            verts, faces = hand_mesh_arrays(self._hand_model(), finger_q, thumb_q)
        except Exception as exc:
            log.warning("3-D hand not drawn: %s", exc)
            return
        if self.mesh is None:
            self.mesh = self._gl.GLMeshItem(vertexes=verts, faces=faces, smooth=False, shader="shaded",
                                            color=(0.93, 0.78, 0.66, 1.0), glOptions="opaque")
            self.view.addItem(self.mesh)
        else:
            self.mesh.setMeshData(vertexes=verts, faces=faces)
