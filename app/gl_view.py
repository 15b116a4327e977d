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
    from handcal.hand_model.digits import FINGERS
    vals = {c: (0.0 if not np.isfinite(v) else float(np.radians(v))) for c, v in zip(columns, np.ravel(row_deg))}
    finger_q = {f: np.array([vals.get(f"{f}_{d}", 0.0) for d in ("mcp_abad", "mcp_fe", "pip_fe", "dip_fe")])
                for f in FINGERS}
    thumb_q = np.array([vals.get("thumb_cmc_fe", 0.0), vals.get("thumb_cmc_abad", 0.0), 0.0,
                        vals.get("thumb_mcp_fe", 0.0), vals.get("thumb_ip_fe", 0.0)])
    return finger_q, thumb_q


# Two-light Lambert shading in eye space (pyqtgraph's "shaded" lights faces turned away from the
# camera, so an outward-wound mesh looked dark): key light from the upper left behind the viewer,
# a weak fill from the lower right, ambient.
_SKIN_SHADER_SRC = (
    """
    uniform mat4 u_mvp;
    uniform mat3 u_normal;
    attribute vec4 a_position;
    attribute vec3 a_normal;
    attribute vec4 a_color;
    varying vec4 v_color;
    varying vec3 v_normal;
    void main() {
        v_normal = normalize(u_normal * a_normal);
        v_color = a_color;
        gl_Position = u_mvp * a_position;
    }
    """,
    """
    #ifdef GL_ES
    precision mediump float;
    #endif
    varying vec4 v_color;
    varying vec3 v_normal;
    void main() {
        vec3 n = normalize(v_normal);
        float key = max(dot(n, normalize(vec3(-0.35, 0.55, 0.75))), 0.0);
        float fill = max(dot(n, normalize(vec3(0.6, -0.3, 0.5))), 0.0);
        vec3 h = normalize(normalize(vec3(-0.35, 0.55, 0.75)) + vec3(0.0, 0.0, 1.0));
        float spec = pow(max(dot(n, h), 0.0), 24.0) * 0.12;
        vec3 rgb = v_color.rgb * (0.32 + 0.62 * key + 0.18 * fill) + vec3(spec);
        gl_FragColor = vec4(min(rgb, vec3(1.0)), v_color.a);
    }
    """)
SKIN_RGBA = (0.91, 0.74, 0.62, 1.0)


_SHADER = None


def _skin_shader():
    """The skin ShaderProgram; compiled once per OpenGL share group (pyqtgraph caches one program id,
    which is invalid in a context that does not share with the first one)."""
    global _SHADER
    if _SHADER is None:
        from pyqtgraph.opengl import shaders

        class _PerShareGroup(shaders.ShaderProgram):
            def program(self, *, es2_compat=False):
                ctx = QtGui.QOpenGLContext.currentContext()
                key = id(ctx.shareGroup()) if ctx is not None else None
                cache = self.__dict__.setdefault("_progs", {})
                if key not in cache:
                    self.prog = None
                    cache[key] = super().program(es2_compat=es2_compat)
                self.prog = cache[key]
                return self.prog

        _SHADER = _PerShareGroup("handcal_skin", [shaders.VertexShader(_SKIN_SHADER_SRC[0]),
                                                  shaders.FragmentShader(_SKIN_SHADER_SRC[1])])
    return _SHADER


def _mesh_data(verts, faces, normals):
    """pyqtgraph MeshData carrying our exact vertex normals (pyqtgraph's own is a per-vertex loop)."""
    from pyqtgraph.opengl import MeshData

    class _MeshWithNormals(MeshData):
        def vertexNormals(self, indexed=None):
            return normals if indexed is None else normals[self.faces()]

    return _MeshWithNormals(vertexes=verts, faces=faces)


def camera_for(model) -> dict:
    """setCameraPosition keywords for a dorsal-oblique view of the whole hand (from proximal, above,
    from the radial (thumb) side so thumb and curled fingers show; mirrored for a left hand)."""
    hl = model.hand_length_mm
    centre = QtGui.QVector3D(0.42 * hl, 0.10 * model.palm_width_mm * model.mirror, -0.08 * hl)
    azimuth = 150.0 if model.mirror == 1.0 else 210.0
    return dict(pos=centre, distance=1.5 * hl, elevation=32.0, azimuth=azimuth)


class HandView3D(QtWidgets.QWidget):
    """The hand mesh (handcal.hand_model.mesh.hand_mesh_normals) posed by the latest live angles."""

    def __init__(self, controller, parent=None):
        super().__init__(parent)
        import pyqtgraph.opengl as gl
        self.controller = controller
        self.view = gl.GLViewWidget()
        self.view.setBackgroundColor((238, 240, 243))
        self.mesh = None
        self.grid = None
        self._gl = gl
        self._model = None
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.addWidget(self.view)

    def pause(self):
        pass

    def _hand_model(self):
        if self._model is None:
            from handcal.hand_model.model import HandModel
            s = self.controller.sessions.subject
            self._model = HandModel.anthropometric(s.hand_length_mm, s.palm_width_mm, side=s.side)
            self._place_camera_and_table(self._model)
        return self._model

    def _place_camera_and_table(self, model):
        hl = model.hand_length_mm
        self.view.setCameraPosition(**camera_for(model))
        if self.grid is None:
            self.grid = self._gl.GLGridItem(color=(0, 0, 0, 40))
            self.view.addItem(self.grid)
        self.grid.resetTransform()
        self.grid.setSize(2.2 * hl, 1.8 * hl, 1)
        self.grid.setSpacing(20, 20, 20)
        self.grid.translate(0.45 * hl, 0.0, -0.65 * hl)  # a table under the hand (z dorsal), below any in-limit pose

    def refresh(self, columns, row_deg) -> None:
        """Re-pose the mesh from one row of live angles (degrees, columns named as in angles.md)."""
        from handcal.hand_model.mesh import hand_mesh_normals
        try:
            finger_q, thumb_q = pose_from_angles(columns, row_deg)
            verts, faces, normals = hand_mesh_normals(self._hand_model(), finger_q, thumb_q)
        except Exception as exc:
            log.warning("3-D hand not drawn: %s", exc)
            return
        md = _mesh_data(verts.astype(np.float32), faces, normals.astype(np.float32))
        if self.mesh is None:
            self.mesh = self._gl.GLMeshItem(meshdata=md, smooth=True, shader=_skin_shader(),
                                            color=SKIN_RGBA, glOptions="opaque")
            self.view.addItem(self.mesh)
        else:
            self.mesh.setMeshData(meshdata=md)
