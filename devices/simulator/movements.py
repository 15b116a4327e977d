"""Joint-angle scripts of every trial kind (`docs/session-files.md`) and the hand's pose in the lab.

`Movement(kind, duration_s, seed, subject)` is a deterministic function of trial time:
`.angles(t)` -> (N, 21) rad in `kinematics.DOF_NAMES` order, `.pose(t)` -> (R (N,3,3), p (N,3)) hand->lab.
Speeds are uneven (random speed profile) with pauses at random postures, so an estimator that
weights frames equally is biased toward where the hand lingered. The whole hand moves in space in
every trial (tens of mm, 10-30 degrees). DIP = the subject's coupling curve of PIP + noise (free flexion in
every kind but `pip_dip_fe`, which has its own: the MCP is held).
"""
from __future__ import annotations

import numpy as np

from handcal.core.options import check_choice
from handcal.devices.simulator.kinematics import N_DOF, THUMB0
from handcal.devices.simulator.rotations import rot_axis, rotvec_to_matrix
from handcal.devices.simulator.signals import SmoothNoise, smoothstep
from handcal.devices.simulator.subject import coupling_dip_deg
from handcal.core.trial_kinds import TRIAL_KINDS
from handcal.hand_model.angles import DIP_COUPLING
from handcal.hand_model.digits import FINGERS

DEFAULT_DURATIONS = {"static": 10.0, "mcp_fe": 20.0, "pip_dip_fe": 20.0, "thumb_mcp_ip_fe": 18.0,
                     "thumb_circumduction": 20.0, "abad": 18.0, "flexion": 20.0}
HELD_DURATIONS = {"fist": 5.0, "grasp_cylinder": 5.0}      # held poses (optional in a calibration session)
VALIDATION_DURATION = 14.0
GRID_HZ = 100.0
CYCLE_S = 4.5
# fingers drift toward the middle finger as they flex (deg of abad at full flexion)
CONVERGE = {"index": -2.0, "middle": 0.0, "ring": 1.5, "little": 3.0}


def _cos_bell(phi, lag=0.0) -> np.ndarray:
    """(1 - cos 2 pi (phi - lag)) / 2, held at 0 before the movement starts."""
    return 0.5 * (1.0 - np.cos(2.0 * np.pi * np.clip(phi - lag, 0.0, None)))


class Movement:
    """One trial's movement: `kind` (a TRIAL_KINDS name), `duration_s`, `seed`, the subject's habits."""

    def __init__(self, kind: str, duration_s: float, seed: int = 0, subject=None, *, lab_seed: int | None = None):
        check_choice(kind, TRIAL_KINDS, what="unknown trial kind ")
        self.kind = kind
        self.subject = subject
        self.duration_s = float(max(duration_s, 2.0))
        self.seed = int(seed)
        rng = np.random.default_rng([self.seed, TRIAL_KINDS.index(kind), 77])
        self._rng = rng
        paper = {f: {"ratio": c, "shape": 0.0, "curvature": 0.0} for f, c in DIP_COUPLING.items()}
        held = kind == "pip_dip_fe"
        if subject is not None:                 # VirtualSubject | None (None: the paper's coupling)
            coupling = (subject.held_coupling if held else subject.free_coupling) or paper
            opposition = subject.opposition or {"per_abad": 0.3, "per_fe": 0.2}
        else:
            coupling, opposition = paper, {"per_abad": 0.3, "per_fe": 0.2}
        self.coupling, self.opposition = coupling, opposition
        n = int(np.ceil(self.duration_s * GRID_HZ)) + 1
        self.grid = np.linspace(0.0, self.duration_s, n)
        deg = np.zeros((n, N_DOF))
        getattr(self, f"_script_{kind}")(deg, rng)
        self._grid_rad = np.radians(deg)
        self.tremor = (SmoothNoise(rng, N_DOF, np.radians(0.12), 1.0, 4.0),
                       SmoothNoise(rng, N_DOF, np.radians(0.04), 8.0, 11.0))
        # ---- the hand in the lab: a seeded base placement plus smooth wandering
        lab_rng = np.random.default_rng([self.seed if lab_seed is None else lab_seed, TRIAL_KINDS.index(kind), 78])
        yaw, tilt = np.radians(lab_rng.uniform(-20, 20)), np.radians(lab_rng.uniform(-10, 10))
        # hand x -> lab y, hand z (dorsal) -> lab z (up), then a random yaw and tilt
        base = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
        self._R0 = rot_axis(np.array([0.0, 0.0, 1.0]), yaw) @ rot_axis(np.array([1.0, 0.0, 0.0]), tilt) @ base
        self._p0 = np.array([250.0, 350.0, 950.0]) + lab_rng.normal(0.0, 30.0, 3)
        scale = 0.6 if kind == "static" else 1.0
        self._rot = SmoothNoise(lab_rng, 3, np.radians(8.0) * scale, 0.04, 0.25, n_terms=4)
        self._trans = SmoothNoise(lab_rng, 3, 14.0 * scale, 0.04, 0.3, n_terms=4)

    # ----------------------------------------------------------------- public
    def angles(self, t) -> np.ndarray:
        """t (N,) s from the trial start (clamped to the script) -> q (N, 21) rad."""
        t = np.asarray(t, dtype=float).reshape(-1)
        q = np.empty((t.size, N_DOF))
        for j in range(N_DOF):
            q[:, j] = np.interp(t, self.grid, self._grid_rad[:, j])
        q += self.tremor[0](t) + self.tremor[1](t)
        return q

    def pose(self, t):
        """t (N,) -> R (N, 3, 3), p (N, 3): lab = R @ hand + p."""
        t = np.asarray(t, dtype=float).reshape(-1)
        R = self._R0 @ rotvec_to_matrix(self._rot(t))
        return R, self._p0 + self._trans(t)

    # ---------------------------------------------------------------- helpers
    def _phase(self, rng, cycles: int | None = None, lead_in: float = 0.6, lead_out: float = 0.6) -> np.ndarray:
        """Monotone movement phase on the grid, 0 -> `cycles`, uneven speed with pauses."""
        t = self.grid
        active = max(self.duration_s - lead_in - lead_out, 1.0)
        if cycles is None:
            cycles = max(1, int(round(active / CYCLE_S)))
        speed = 1.0 + SmoothNoise(rng, 1, 0.45, 0.05, 0.35)(t)[:, 0]
        speed = np.clip(speed, 0.25, None)
        go = smoothstep((t - lead_in) / 0.3) * smoothstep((self.duration_s - lead_out - t) / 0.3)
        for _ in range(max(1, int(round(active / 6.0)))):
            start, length = rng.uniform(lead_in, lead_in + active - 0.5), rng.uniform(0.6, 2.0)
            go = go * (1.0 - smoothstep((t - start) / 0.1) * smoothstep((start + length - t) / 0.1))
        rate = speed * go
        phi = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))])
        return phi * (cycles / phi[-1]) if phi[-1] > 0 else phi

    def _envelope(self, ramp_s: float = 0.8, start: float = 0.1) -> np.ndarray:
        t = self.grid
        return smoothstep((t - start) / ramp_s) * smoothstep((self.duration_s - start - t) / ramp_s)

    def _dip(self, deg, rng) -> None:
        """DIP from PIP: the subject's coupling curve (free flexion, or MCP held in pip_dip_fe;
        `subject.coupling_dip_deg`) + smooth noise growing with PIP."""
        noise = SmoothNoise(rng, len(FINGERS), 1.5, 0.2, 1.0)(self.grid)
        for i, f in enumerate(FINGERS):
            pip = deg[:, 4 * i + 2]
            rel = np.clip(pip / 100.0, 0.0, 1.0)
            deg[:, 4 * i + 3] = coupling_dip_deg(pip, self.coupling[f]) + noise[:, i] * rel

    def _opposition(self, deg) -> None:
        a, b = deg[:, THUMB0], deg[:, THUMB0 + 1]
        deg[:, THUMB0 + 2] = self.opposition["per_abad"] * b + self.opposition["per_fe"] * a

    # ---------------------------------------------------------------- scripts (degrees)
    def _script_static(self, deg, rng) -> None:
        pass

    def _held(self, deg, rng) -> None:
        """A held pose (`held_poses`): the subject's own, repeated with a few degrees' scatter, still throughout."""
        from handcal.devices.simulator.held_poses import held_pose_deg

        deg[:] = held_pose_deg(self.subject, self.kind, rng)[None, :]
        self._dip(deg, rng)
        self._opposition(deg)

    def _script_fist(self, deg, rng) -> None:
        self._held(deg, rng)

    def _script_grasp_cylinder(self, deg, rng) -> None:
        self._held(deg, rng)

    def _script_mcp_fe(self, deg, rng) -> None:
        phi = self._phase(rng)
        env = self._envelope()
        for i, f in enumerate(FINGERS):
            s = _cos_bell(phi, rng.uniform(0.0, 0.03))
            deg[:, 4 * i + 1] = rng.uniform(72.0, 85.0) * s
            deg[:, 4 * i + 0] = CONVERGE[f] * s
            deg[:, 4 * i + 2] = rng.uniform(0.0, 3.0) * env
        self._dip(deg, rng)

    def _script_pip_dip_fe(self, deg, rng) -> None:
        phi = self._phase(rng, lead_in=1.3, lead_out=1.3)
        env = self._envelope(1.0)
        wobble = SmoothNoise(rng, len(FINGERS), 1.5, 0.1, 0.5)(self.grid)
        for i, f in enumerate(FINGERS):
            s = _cos_bell(phi, rng.uniform(0.0, 0.03))
            deg[:, 4 * i + 1] = (rng.uniform(25.0, 35.0) + wobble[:, i]) * env
            deg[:, 4 * i + 2] = rng.uniform(90.0, 105.0) * s
            deg[:, 4 * i + 0] = 0.5 * CONVERGE[f] * s
        self._dip(deg, rng)

    def _script_thumb_mcp_ip_fe(self, deg, rng) -> None:
        phi1 = self._phase(rng)
        phi2 = self._phase(rng, cycles=max(2, int(round(phi1[-1] * 1.5))))
        deg[:, THUMB0 + 3] = rng.uniform(45.0, 55.0) * _cos_bell(phi1)
        deg[:, THUMB0 + 4] = rng.uniform(60.0, 75.0) * _cos_bell(phi2)

    def _script_thumb_circumduction(self, deg, rng) -> None:
        phi = self._phase(rng, lead_in=1.2, lead_out=1.2)
        env = self._envelope(1.0)
        ang = 2.0 * np.pi * phi
        deg[:, THUMB0] = env * (rng.uniform(10.0, 14.0) + rng.uniform(20.0, 24.0) * np.sin(ang))
        deg[:, THUMB0 + 1] = env * rng.uniform(18.0, 22.0) * (1.0 - np.cos(ang))
        deg[:, THUMB0 + 3] = env * rng.uniform(0.0, 5.0)
        deg[:, THUMB0 + 4] = env * rng.uniform(0.0, 5.0)
        self._opposition(deg)

    def _script_abad(self, deg, rng) -> None:
        phi = self._phase(rng)
        phi_t = self._phase(rng)
        s = _cos_bell(phi)
        env = self._envelope()
        amp = {"index": rng.uniform(13.0, 17.0), "ring": -rng.uniform(8.0, 12.0), "little": -rng.uniform(13.0, 17.0)}
        for i, f in enumerate(FINGERS):
            if f == "middle":
                deg[:, 4 * i] = rng.uniform(2.0, 4.0) * np.sin(2.0 * np.pi * phi)
            else:
                deg[:, 4 * i] = amp[f] * s
            deg[:, 4 * i + 1] = rng.uniform(0.0, 5.0) * env
            deg[:, 4 * i + 2] = rng.uniform(0.0, 2.0) * env
        st = _cos_bell(phi_t)
        deg[:, THUMB0 + 1] = rng.uniform(40.0, 48.0) * st
        deg[:, THUMB0] = rng.uniform(2.0, 6.0) * st
        self._dip(deg, rng)
        self._opposition(deg)

    def _script_flexion(self, deg, rng) -> None:
        phi = self._phase(rng)
        for i, f in enumerate(FINGERS):
            lag = 0.01 * i + rng.uniform(0.0, 0.01)
            s = _cos_bell(phi, lag)
            deg[:, 4 * i + 1] = rng.uniform(65.0, 85.0) * s
            deg[:, 4 * i + 2] = rng.uniform(85.0, 100.0) * _cos_bell(phi, lag + 0.02)
            deg[:, 4 * i + 0] = CONVERGE[f] * s
        st = _cos_bell(phi, rng.uniform(0.0, 0.03))
        deg[:, THUMB0] = rng.uniform(25.0, 40.0) * st
        deg[:, THUMB0 + 1] = rng.uniform(20.0, 35.0) * st
        deg[:, THUMB0 + 3] = rng.uniform(30.0, 45.0) * _cos_bell(phi, 0.02)
        deg[:, THUMB0 + 4] = rng.uniform(40.0, 60.0) * _cos_bell(phi, 0.03)
        self._dip(deg, rng)
        self._opposition(deg)


# ------------------------------------------------------------------ the glove check's single movements
# One movement at a time (`handcal.calibration.checks.glove_check.ORDER_PROMPTS`): kind "check:<sensor>" bends (or
# spreads) the joint that sensor measures, at about one repetition per CHECK_CYCLE_S, and drags its
# neighbours along by a drawn share, as real fingers do (enslaving: the ring and little fingers the most).
CHECK_PREFIX = "check:"
CHECK_CYCLE_S = 2.2
ENSLAVED = {"index": {"middle": (0.05, 0.25)}, "middle": {"index": (0.1, 0.3), "ring": (0.15, 0.4)},
            "ring": {"middle": (0.15, 0.4), "little": (0.25, 0.55)}, "little": {"ring": (0.25, 0.55)}}


def is_check_kind(kind: str) -> bool:
    return isinstance(kind, str) and kind.startswith(CHECK_PREFIX)


class CheckMovement:
    """`CheckMovement("check:index_near", duration_s, seed)`: `.angles(t)` (N, 21) rad like `Movement`."""

    def __init__(self, kind: str, duration_s: float = 12.0, seed: int = 0):
        from handcal.devices.glove_5dt import SENSORS_5DT14
        sensor = kind[len(CHECK_PREFIX):]
        if not is_check_kind(kind) or sensor not in SENSORS_5DT14:
            raise ValueError(f"unknown glove-check movement {kind!r} (expected 'check:<sensor>')")
        self.kind, self.sensor = kind, sensor
        self.duration_s = float(max(duration_s, 4.0))
        rng = np.random.default_rng([int(seed), SENSORS_5DT14.index(sensor), 79])
        n = int(np.ceil(self.duration_s * GRID_HZ)) + 1
        self.grid = np.linspace(0.0, self.duration_s, n)
        t = self.grid
        speed = np.clip(1.0 + SmoothNoise(rng, 1, 0.3, 0.05, 0.3)(t)[:, 0], 0.4, None)
        phi = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))]) / CHECK_CYCLE_S
        s = _cos_bell(np.clip(phi - 0.15, 0.0, None))            # a moment at rest, then bend and straighten
        deg = np.zeros((n, N_DOF))
        part, finger = sensor.split("_")[1], sensor.split("_")[0]
        if finger in FINGERS and part in ("near", "far"):
            i = FINGERS.index(finger)
            if part == "near":
                deg[:, 4 * i + 1] = rng.uniform(60.0, 85.0) * s
            else:
                deg[:, 4 * i + 2] = rng.uniform(75.0, 100.0) * s
                deg[:, 4 * i + 1] = rng.uniform(0.0, 12.0) * s         # the knuckle hardly held still
                deg[:, 4 * i + 3] = 0.6 * deg[:, 4 * i + 2]            # the DIP comes along
            for nb, (lo, hi) in ENSLAVED[finger].items():
                j = FINGERS.index(nb)
                col = 4 * j + (1 if part == "near" else 2)
                deg[:, col] = rng.uniform(lo, hi) * deg[:, 4 * i + (1 if part == "near" else 2)]
        elif sensor == "index_middle":
            deg[:, 0] = rng.uniform(12.0, 18.0) * s                  # index away from middle (radial)
            deg[:, 4] = rng.uniform(0.0, 3.0) * s
        elif sensor == "middle_ring":
            deg[:, 4] = rng.uniform(2.0, 5.0) * s
            deg[:, 8] = -rng.uniform(8.0, 13.0) * s
            deg[:, 12] = -rng.uniform(2.0, 6.0) * s
        elif sensor == "ring_little":
            deg[:, 12] = -rng.uniform(13.0, 18.0) * s
            deg[:, 8] = -rng.uniform(0.0, 3.0) * s
        elif sensor == "thumb_near":
            deg[:, THUMB0] = rng.uniform(25.0, 40.0) * s
            deg[:, THUMB0 + 3] = rng.uniform(0.0, 10.0) * s
        elif sensor == "thumb_far":
            deg[:, THUMB0 + 4] = rng.uniform(50.0, 70.0) * s
            deg[:, THUMB0 + 3] = rng.uniform(5.0, 20.0) * s
        elif sensor == "thumb_index":
            deg[:, THUMB0 + 1] = rng.uniform(30.0, 45.0) * s          # the thumb towards the index and back
        self._grid_rad = np.radians(deg)
        self.tremor = (SmoothNoise(rng, N_DOF, np.radians(0.12), 1.0, 4.0),)

    def angles(self, t) -> np.ndarray:
        t = np.asarray(t, dtype=float).reshape(-1)
        q = np.empty((t.size, N_DOF))
        for j in range(N_DOF):
            q[:, j] = np.interp(t, self.grid, self._grid_rad[:, j])
        return q + self.tremor[0](t)
