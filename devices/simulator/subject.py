"""`VirtualSubject`: the TRUE hand of the simulation (bones, joint centres, marker attachment).

Everything is in the hand frame of `docs/design.md` (mm, rad): origin W at the wrist, x distal along
metacarpal 3, y radial, z dorsal = the palm normal n of `docs/angles.md` (the normal of the plane through
the static CAP, MCP2 and MCP5 markers, by construction). A left-hand subject is built as a right hand;
its lab coordinates are mirrored (lab x -> -x) when the trials are written.

The true hand deliberately differs from the anthropometric (Buchholz) model the estimators start
from: segment lengths by N(0, 3 mm) (thumb: biased shorter, up to 8 mm, as the paper's Table 2),
joint centres by a few mm, converging finger directions, a palmar thumb CMC, marker heights
+/- 2 mm from the design defaults, markers over joints that roll with about half the joint angle.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handcal.devices.simulator.rotations import rot_axis, rot_y, rot_z, unit
from handcal.devices.simulator.signals import SmoothNoise
from handcal.hand_model.angles import DIP_COUPLING
from handcal.hand_model.digits import FINGERS, FINGER_NUMBER
from handcal.hand_model.marker_labels import DORSUM_LABELS, SPEC_LABELS

# Buchholz et al. 1992 (docs/references.md): fractions of hand length / breadth
BUCHHOLZ_LENGTHS = {"thumb": (0.251, 0.196, 0.158), "index": (0.245, 0.143, 0.097),
                    "middle": (0.266, 0.170, 0.108), "ring": (0.244, 0.165, 0.107),
                    "little": (0.204, 0.117, 0.093)}
BUCHHOLZ_CENTRES = {"thumb": (0.073, 0.196), "index": (0.447, 0.251), "middle": (0.446, 0.0),
                    "ring": (0.409, -0.206), "little": (0.368, -0.402)}
# design.md default marker heights above the bone centre line (mm)
DEFAULT_HEIGHTS = {"CAP": 12.0, "MCP": 11.0, "PIP": 9.0, "DIP": 7.0, "TIP": 6.0,
                   "CMC1": 12.0, "MCP1": 10.0, "IP1": 8.0, "TIP1": 7.0}


def default_height(label: str) -> float:
    if label in DEFAULT_HEIGHTS:
        return DEFAULT_HEIGHTS[label]
    return DEFAULT_HEIGHTS[label.rstrip("12345")]


@dataclass(frozen=True)
class MarkerAttachment:
    """How one skin marker sits on the hand.

    kind: "dorsum" (fixed in the hand frame, `static` position), "joint" (over a joint: origin at the
    joint centre, frame of the proximal segment rolled by `beta` x the joint angle, offset
    (along + slide * angle, lateral, height)), "nail" (fixed to the distal segment at
    (along, lateral, height)). `segment` names the digit and joint, e.g. ("index", "pip").
    """
    label: str
    kind: str
    digit: str
    joint: str
    along: float
    lateral: float
    height: float
    beta: float = 0.0
    slide: float = 0.0
    static: tuple | None = None


COUPLING_RATIO_RANGE = (0.3, 1.0)   # subjects' mean free-flexion DIP/PIP ratio (0.3: the paper's; 2/3 the common rule)
DIP_SOFT_MAX_DEG = 80.0              # DIP saturates smoothly above this (at most + 15 deg more)


def coupling_dip_deg(pip_deg, c: dict) -> np.ndarray:
    """True DIP (deg) from PIP (deg) for one finger's coupling c = {ratio, shape, curvature}.

    u = PIP / 100 deg. shape 0: DIP = ratio PIP + curvature PIP clip(u, 0, 1) (the former form); shape s > 0
    (DIP lags, then catches up): 100 ratio u^g; s < 0 (DIP leads, then slows): 100 ratio (1 - (1 - u)^g),
    g = 1 + 0.6 |s|, continued linearly outside [0, 1]. Above DIP_SOFT_MAX_DEG it saturates (tanh, +15 deg)."""
    pip = np.asarray(pip_deg, float)
    r, sh, k = float(c["ratio"]), float(c.get("shape", 0.0)), float(c.get("curvature", 0.0))
    u = pip / 100.0
    if sh == 0.0:
        d = r * pip + k * pip * np.clip(u, 0.0, 1.0)
    else:
        g = 1.0 + 0.6 * abs(sh)
        uc = np.clip(u, 0.0, 1.0)
        if sh > 0:
            d = 100.0 * r * (uc ** g + g * np.maximum(u - 1.0, 0.0))
        else:
            d = 100.0 * r * (1.0 - (1.0 - uc) ** g + g * np.minimum(u, 0.0))
    top = DIP_SOFT_MAX_DEG
    return np.where(d > top, top + 15.0 * np.tanh((d - top) / 15.0), d)


def draw_coupling(seed: int, coupling, paper_ratio: dict, paper_curvature: dict):
    """({finger: free-flexion coupling}, {finger: pip_dip_fe coupling}) of one subject (see coupling_dip_deg).

    "wide"/None: a subject mean ratio U(0.3, 1.0), each finger x U(0.85, 1.15) (at most 1.0); half the subjects
    non-linear (shape U(-1, 1)); with the MCP held (pip_dip_fe) the ratio is x U(0.6, 1.4) of the free one
    (0.2-1.0) and linear. "paper": the paper's ratios x U(0.85, 1.15), curvature +/-0.05, the same in both
    (the former simulator). A number or four numbers: those free ratios, linear; pip_dip_fe drawn as for "wide"."""
    rng = np.random.default_rng([int(seed), 1903])
    mean = rng.uniform(*COUPLING_RATIO_RANGE)
    spread = rng.uniform(0.85, 1.15, len(FINGERS))
    shaped = rng.uniform() < 0.5
    shapes = rng.uniform(-1.0, 1.0, len(FINGERS))
    held = rng.uniform(0.6, 1.4, len(FINGERS))
    if isinstance(coupling, str) and coupling == "paper":
        free = {f: {"ratio": paper_ratio[f], "shape": 0.0, "curvature": paper_curvature[f]} for f in FINGERS}
        return free, {f: dict(c) for f, c in free.items()}
    if coupling is None or (isinstance(coupling, str) and coupling == "wide"):
        free = {f: {"ratio": float(min(mean * spread[i], 1.0)), "shape": float(shapes[i]) if shaped else 0.0,
                    "curvature": 0.0} for i, f in enumerate(FINGERS)}
    else:
        vals = np.atleast_1d(np.asarray(coupling, float))
        if vals.shape not in ((1,), (len(FINGERS),)) or not (np.isfinite(vals).all() and (vals > 0).all()
                                                             and (vals <= 1.5).all()):
            raise ValueError(f"coupling {coupling!r} (expected 'wide', 'paper', a ratio in (0, 1.5] or four)")
        vals = np.broadcast_to(vals, (len(FINGERS),))
        free = {f: {"ratio": float(vals[i]), "shape": 0.0, "curvature": 0.0} for i, f in enumerate(FINGERS)}
    hold = {f: {"ratio": float(np.clip(free[f]["ratio"] * held[i], 0.2, 1.0)), "shape": 0.0, "curvature": 0.0}
            for i, f in enumerate(FINGERS)}
    return free, hold


class VirtualSubject:
    """The true hand: `VirtualSubject(seed, hand_length_mm=190, palm_width_mm=85, side="right")`.

    nominal=True: the same kind of deviations from the anthropometric model, about half as large
    (seed-defined, moderate), for the benchmarks. coupling: the DIP-PIP coupling (`draw_coupling`): None or
    "wide" (drawn over the range people span), "paper" (within +/-15 % of the paper's, as before), a number
    (every finger's free-flexion ratio) or four numbers index...little.
    Attributes (hand frame, mm / rad): `fingers[name]` dicts with mcp (3,), yaw0, elev0, lengths (3,),
    pip0, dip0; `thumb` dict with cmc, u0, w0, M0 (3x3 static metacarpal frame), lengths, mcp0, ip0,
    P, e_fe, e_ab; `markers[label]` MarkerAttachment; `coupling[name]` the free-flexion DIP/PIP ratio;
    `free_coupling[name]`, `held_coupling[name]` the DIP(PIP) curves of free flexion and of `pip_dip_fe`
    (MCP held): dicts of `coupling_dip_deg`.
    """

    def __init__(self, seed: int = 0, hand_length_mm: float = 190.0, palm_width_mm: float = 85.0,
                 side: str = "right", nominal: bool = False, *, coupling=None):
        if side not in ("right", "left"):
            raise ValueError(f"side {side!r} (expected 'right' or 'left')")
        self.seed = int(seed)
        self.hand_length_mm = float(hand_length_mm)
        self.palm_width_mm = float(palm_width_mm)
        self.side = side
        self.nominal = bool(nominal)
        rng = np.random.default_rng([self.seed, 1901, int(self.nominal)])
        k = 0.5 if self.nominal else 1.0
        HL, HB = self.hand_length_mm, self.palm_width_mm

        def dev(sd, lim, size=None):
            return np.clip(rng.normal(0.0, sd * k, size), -lim * k, lim * k)

        # ---- anthropometric model (what an uninformed estimator would assume)
        self.buchholz = {
            "lengths": {d: [f * HL for f in fr] for d, fr in BUCHHOLZ_LENGTHS.items()},
            "centres": {d: [ax * HL, rr * HB, 0.0] for d, (ax, rr) in BUCHHOLZ_CENTRES.items()},
        }
        # ---- proto frame: MCP centres and dorsum markers; then re-based so that n = z exactly
        mcp = {f: np.array(self.buchholz["centres"][f]) + np.array([dev(2.0, 5.0), dev(2.0, 5.0), dev(1.2, 3.0)])
               for f in FINGERS}
        heights = {lab: float(default_height(lab) + dev(1.0, 2.0)) for lab in SPEC_LABELS}
        cap = np.array([0.14 * HL + dev(2.0, 5.0), dev(2.0, 5.0), heights["CAP"]])
        dorsum = {"CAP": cap}
        for f in FINGERS:
            lab = "MCP" + FINGER_NUMBER[f]
            dorsum[lab] = mcp[f] + np.array([dev(1.5, 3.0), dev(1.5, 3.0), heights[lab]])
        n = unit(np.cross(dorsum["MCP2"] - dorsum["CAP"], dorsum["MCP5"] - dorsum["CAP"]))
        if n[2] < 0:
            n = -n
        x = unit(mcp["middle"] - np.dot(mcp["middle"], n) * n)
        B = np.stack([x, np.cross(n, x), n])           # rows: new axes in proto coordinates
        mcp = {f: B @ p for f, p in mcp.items()}
        dorsum = {lab: B @ p for lab, p in dorsum.items()}
        self.proto_rotation = B

        # ---- fingers (defined directly in the final hand frame)
        converge = {"index": -3.0, "middle": 0.0, "ring": 3.0, "little": 6.0}
        self.fingers = {}
        for f in FINGERS:
            base = np.array(self.buchholz["lengths"][f])
            lengths = base + dev(3.0, 7.0, 3)
            self.fingers[f] = {
                "mcp": mcp[f], "lengths": lengths,
                "yaw0": np.radians(converge[f] + dev(1.5, 3.0)),
                "elev0": np.radians(dev(1.5, 3.0)),
                "pip0": np.radians(rng.uniform(0.0, 4.0) * k),
                "dip0": np.radians(rng.uniform(0.0, 3.0) * k),
            }
        # ---- thumb: palmar CMC, lengths biased shorter (the paper's Table 2)
        cmc = np.array(self.buchholz["centres"]["thumb"]) + np.array([dev(3.0, 6.0), dev(3.0, 6.0), -8.0 * k + dev(2.0, 4.0)])
        t_len = np.array(self.buchholz["lengths"]["thumb"]) + np.clip(-3.0 * k + dev(3.0, 8.0, 3), -8.0 * k, 3.0 * k)
        az, el = np.radians(45.0 + dev(4.0, 8.0)), np.radians(-3.0 + dev(2.0, 4.0))
        u0 = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        w0 = unit(np.cross(np.array([0.0, 0.0, 1.0]), u0))
        w0 = rot_axis(u0, np.radians(-15.0 + dev(5.0, 8.0))) @ w0     # thumb flexion plane pronated
        M0 = np.stack([u0, w0, np.cross(u0, w0)], axis=1)
        P = mcp["ring"] - 20.0 * np.array([0.0, 0.0, 1.0])
        e_fe = unit(cmc - P)
        e_ab = unit(np.cross(e_fe, u0))
        self.thumb = {"cmc": cmc, "u0": u0, "w0": w0, "M0": M0, "lengths": t_len,
                      "mcp0": np.radians(rng.uniform(3.0, 8.0)), "ip0": np.radians(rng.uniform(2.0, 6.0)),
                      "P": P, "e_fe": e_fe, "e_ab": e_ab}
        # ---- movement habits of this subject
        # (the paper-like draws come first and always, so every other draw of a seed is the same whatever the
        # coupling: a paper-like subject of a seed is exactly the subject that seed gave before)
        paper_c = {f: float(DIP_COUPLING[f] * rng.uniform(0.85, 1.15)) for f in FINGERS}
        paper_k = {f: float(rng.uniform(-0.05, 0.05)) for f in FINGERS}
        self.free_coupling, self.held_coupling = draw_coupling(self.seed, coupling, paper_c, paper_k)
        self.coupling = {f: c["ratio"] for f, c in self.free_coupling.items()}
        self.opposition = {"per_abad": float(rng.uniform(0.2, 0.4)), "per_fe": float(rng.uniform(0.1, 0.3))}
        # ---- markers
        self.markers = {}
        for lab in DORSUM_LABELS:
            self.markers[lab] = MarkerAttachment(lab, "dorsum", "hand", "dorsum", 0.0, 0.0, heights[lab],
                                                 slide=float(rng.uniform(0.2, 0.4)), static=tuple(dorsum[lab]))
        for f in FINGERS:
            d = FINGER_NUMBER[f]
            for j in ("pip", "dip"):
                lab = j.upper() + d
                self.markers[lab] = MarkerAttachment(
                    lab, "joint", f, j, float(dev(1.0, 2.0)), float(dev(0.8, 2.0)), heights[lab],
                    beta=float(rng.uniform(0.4, 0.6)), slide=float(rng.uniform(0.5, 2.0)))
            L3 = self.fingers[f]["lengths"][2]
            self.markers["TIP" + d] = MarkerAttachment("TIP" + d, "nail", f, "tip", float(L3 - 6.0 + dev(1.0, 2.0)),
                                                       float(dev(0.8, 2.0)), heights["TIP" + d])
        for lab, j, beta in (("CMC1", "cmc", (0.6, 0.8)), ("MCP1", "mcp", (0.4, 0.6)), ("IP1", "ip", (0.4, 0.6))):
            along = 6.0 + dev(1.5, 3.0) if j == "cmc" else dev(1.0, 2.0)
            self.markers[lab] = MarkerAttachment(lab, "joint", "thumb", j, float(along), float(dev(0.8, 2.0)),
                                                 heights[lab], beta=float(rng.uniform(*beta)),
                                                 slide=float(rng.uniform(0.5, 2.0)))
        self.markers["TIP1"] = MarkerAttachment("TIP1", "nail", "thumb", "tip",
                                                float(t_len[2] - 7.0 + dev(1.0, 2.0)), float(dev(0.8, 2.0)),
                                                heights["TIP1"])
        # ---- slow soft-tissue drift (mm, in each marker's local frame): ~1 mm, dorsum < 0.5 mm
        rms = np.array([[0.12] * 3 if lab in DORSUM_LABELS else [0.5] * 3 for lab in SPEC_LABELS])
        self.drift = SmoothNoise(np.random.default_rng([self.seed, 1902]), (len(SPEC_LABELS), 3), rms, 0.01, 0.12)

    # ------------------------------------------------------------------ facts
    @property
    def labels(self) -> tuple[str, ...]:
        return SPEC_LABELS

    def static_centres(self) -> dict:
        """True joint centres in the zero pose, hand frame (mm): {digit: {joint: [x, y, z]}}."""
        out = {}
        for f, g in self.fingers.items():
            az = rot_z(g["yaw0"])
            d1 = az @ rot_y(g["elev0"]) @ np.array([1.0, 0.0, 0.0])
            d2 = az @ rot_y(g["elev0"] + g["pip0"]) @ np.array([1.0, 0.0, 0.0])
            d3 = az @ rot_y(g["elev0"] + g["pip0"] + g["dip0"]) @ np.array([1.0, 0.0, 0.0])
            L = g["lengths"]
            pip = g["mcp"] + L[0] * d1
            dip = pip + L[1] * d2
            out[f] = {"mcp": g["mcp"].tolist(), "pip": pip.tolist(), "dip": dip.tolist(),
                      "tip": (dip + L[2] * d3).tolist()}
        t = self.thumb
        M0, L = t["M0"], t["lengths"]
        mcp1 = t["cmc"] + L[0] * t["u0"]
        v0 = M0 @ rot_y(t["mcp0"]) @ np.array([1.0, 0.0, 0.0])
        d0 = M0 @ rot_y(t["mcp0"] + t["ip0"]) @ np.array([1.0, 0.0, 0.0])
        ip = mcp1 + L[1] * v0
        out["thumb"] = {"cmc": t["cmc"].tolist(), "mcp": mcp1.tolist(), "ip": ip.tolist(),
                        "tip": (ip + L[2] * d0).tolist()}
        return out

    def to_json(self) -> dict:
        """The subject's true parameters as plain JSON-able values (mm, degrees for angles)."""
        fingers = {f: {"mcp_centre": g["mcp"].tolist(), "lengths_mm": g["lengths"].tolist(),
                       "static_azimuth_deg": float(np.degrees(g["yaw0"])),
                       "static_elevation_deg": float(np.degrees(g["elev0"])),
                       "static_pip_flexion_deg": float(np.degrees(g["pip0"])),
                       "static_dip_flexion_deg": float(np.degrees(g["dip0"])),
                       "dip_pip_coupling": self.coupling[f],
                       "dip_pip_coupling_free": dict(self.free_coupling[f]),
                       "dip_pip_coupling_pip_dip_fe": dict(self.held_coupling[f])}
                   for f, g in self.fingers.items()}
        t = self.thumb
        thumb = {"cmc_centre": t["cmc"].tolist(), "lengths_mm": t["lengths"].tolist(),
                 "u0": t["u0"].tolist(), "w0": t["w0"].tolist(), "P": t["P"].tolist(),
                 "e_fe": t["e_fe"].tolist(), "e_ab": t["e_ab"].tolist(),
                 "static_mcp_flexion_deg": float(np.degrees(t["mcp0"])),
                 "static_ip_flexion_deg": float(np.degrees(t["ip0"])),
                 "opposition_coupling": dict(self.opposition)}
        markers = {lab: {"kind": m.kind, "digit": m.digit, "joint": m.joint, "along_mm": m.along,
                         "lateral_mm": m.lateral, "height_mm": m.height, "roll_fraction": m.beta,
                         "slide_mm_per_rad": m.slide,
                         **({"static_hand_frame": list(m.static)} if m.static is not None else {})}
                   for lab, m in self.markers.items()}
        return {"seed": self.seed, "nominal": self.nominal, "side": self.side,
                "hand_length_mm": self.hand_length_mm, "palm_width_mm": self.palm_width_mm,
                "fingers": fingers, "thumb": thumb, "markers": markers,
                "buchholz": self.buchholz}
