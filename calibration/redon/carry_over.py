"""Re-donning: a subject's calibration carried to a new donning of the glove from a short glove-only session.

Model (`docs/redon.md`). Taking the glove off and putting it on again moves each sensor's counts by an offset
and a gain (how the fibre sits over the joint) and its bend onset (pre-bend) by a few degrees; the curve's shape
is the subject's and the glove's and is kept. For sensor s with the earlier model f_s (counts -> degrees):

    angle = f_s(R0_s + d_s + b_s (R'_s - R0'_s)) - onset_s

R' the new donning's counts, R0' their median in the new static pose, R0 the counts of the earlier static pose
(`redon_anchors`), b_s = 1/gain_s. Per sensor the three parameters (d, ln b, onset) are a regularised least-
squares fit (Gauss-Newton; priors: what a donning moves, `PRIORS`) to
  - the static pose: the earlier static's marker-measured angles (sd STATIC_SD_DEG),
  - the held poses `fist` and `grasp_cylinder` when both sessions have them: the angles the markers measured in
    the calibration session (sd HELD_SD_DEG: a subject repeats a held pose within a few degrees; plus the pose's
    spread and the earlier calibration's own misfit at the pose, MISFIT_WEIGHT),
  - how far each movement reached (2nd and 98th percentiles of the angle in flexion, abad, thumb circles vs the
    calibration session's, sd REACH_SD_DEG: weak; where the earlier range was >= REACH_MIN_RANGE_DEG).
Cross-talk models read their neighbours through the neighbours' own maps (three passes over the sensors).
Each change's uncertainty is the fit's covariance; the verdict falls when a change lies beyond what re-donning
moves (LIMITS), the anchors disagree with each other, no held pose anchors the gain of a sensor that bends, the
angle at a pose of the takes is not determined to UNCERTAIN_DEG, or a take is missing or too short. `RedonEstimator(free=("offset",))` is the same machinery restricted to the offsets on
a static pose: the re-zero of `handcal stream` and Try it live.
"""
from __future__ import annotations

import copy
import datetime as _dt
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from handcal.core.errors import InputError
from handcal.core.trial_kinds import HELD_KINDS, REDON_MIN_S

STATIC_SD_DEG = 1.0
HELD_SD_DEG = 2.8            # two repetitions of a held pose, each within ~2 deg
REACH_SD_DEG = 6.0
REACH_MIN_RANGE_DEG = 15.0
REACH_SHORT = 0.45           # a movement reaching less than this share of the calibration session's range: redo it
PRIORS = {"offset": 40.0, "gain": 0.10, "onset": 3.0}      # sd of d (counts), ln b, onset (deg)
LIMITS = {"gain": (0.80, 1.25), "onset_deg": 6.0}
ANCHOR_Z = 3.5               # an anchor this many sd off the fitted curve: the anchors disagree
UNCERTAIN_DEG = 6.0          # the re-donned angle's sd at a pose of the takes above this: not determined
PARAMS = ("offset", "gain", "onset")
METHOD = ("offset, gain and bend onset per sensor, the earlier curve shapes kept; anchored on the static pose, "
          "the held poses and the movements' reach (docs/redon.md)")
REZERO_METHOD = "offsets only, on a static pose (re-zero; docs/redon.md)"
HELD_MIDDLE = (0.2, 0.8)
MISFIT_WEIGHT = 1.0          # a held pose's sd grows by this x the earlier calibration's own misfit there
TARGET = "markers"            # a held pose's target: "curve" (what the earlier calibration read there) or "markers"


@dataclass(frozen=True)
class SensorChange:
    """What a re-donning changed on one sensor: offset (counts at the static pose, new minus earlier), gain (new
    counts per earlier count), onset (deg the bend onset moved), each with its sd; the anchors' RMS residual (deg),
    the re-donned angle's sd at the pose it was judged at (deg), a status and why."""
    sensor: str
    offset_counts: float
    offset_sd_counts: float
    gain: float
    gain_sd: float
    onset_deg: float
    onset_sd_deg: float
    anchor_rms_deg: float | None
    angle_sd_deg: float | None
    status: str
    why: str | None

    def to_dict(self) -> dict:
        f = lambda v: None if v is None or not np.isfinite(v) else float(v)      # noqa: E731
        return {"offset_counts": float(self.offset_counts), "offset_sd_counts": float(self.offset_sd_counts),
                "gain": float(self.gain), "gain_sd": float(self.gain_sd), "onset_deg": float(self.onset_deg),
                "onset_sd_deg": float(self.onset_sd_deg), "anchor_rms_deg": f(self.anchor_rms_deg),
                "angle_sd_deg": f(self.angle_sd_deg), "status": self.status, "why": self.why}


def _middle(x):
    n = x.shape[0]
    a = int(n * HELD_MIDDLE[0])
    return x[a:max(int(n * HELD_MIDDLE[1]), a + 1)]


class _SensorCurve:
    """The earlier calibration's model of one sensor, evaluated on earlier-donning counts: own (k,) and the
    neighbours' (k, n_nb) counts -> deg (k,)."""

    def __init__(self, entry: dict):
        from handcal.calibration.glove.models import model_from_dict

        self.model = model_from_dict({**entry["model"], "raw_range": entry["raw_range"]})
        self.angle = entry["angle"]
        self.neighbours = tuple(self.model.neighbours) if self.model.type_name == "crosstalk" else ()

    def __call__(self, own, nbs) -> np.ndarray:
        m = self.model
        if m.type_name != "crosstalk":
            return m.predict(own)[0]
        out = m.base_.predict(own)[0]
        for j in range(len(self.neighbours)):
            out = out + m.neighbour_term(j, nbs[:, j])[0]
        return out


class RedonEstimator:
    """fit(calibration, takes) with takes = [(kind, GloveData)] of the new donning (no validation takes).

    free: the parameters fitted (PARAMS; ("offset",) = the re-zero). Learned: `maps_` {sensor: (a, b, c)} (the
    new counts read as a + b R' of the earlier donning, the angle shifted by c: `redon_remap`), `changes_`
    {sensor: SensorChange}, `reasons_` (why not usable, plain words), `usable_`, `held_poses_` (used),
    `new_poses_` {kind: {sensor: median counts}} and `new_reach_` {kind: {sensor: [p2, p98]}} of the new donning.
    """

    def __init__(self, free=PARAMS):
        bad = [p for p in free if p not in PARAMS]
        if bad or not free:
            raise ValueError(f"free {free!r} (expected some of {', '.join(PARAMS)})")
        self.free = tuple(p for p in PARAMS if p in free)
        self.maps_ = self.changes_ = self.reasons_ = self.usable_ = None
        self.held_poses_ = self.new_poses_ = self.new_reach_ = None

    # ------------------------------------------------------------------ fit
    def fit(self, calibration: Mapping, takes) -> "RedonEstimator":
        sensors = [s for s in calibration["glove"]["sensors"] if s in calibration["sensors"]]
        curves = {s: _SensorCurve(calibration["sensors"][s]) for s in sensors}
        anchors = calibration.get("redon_anchors") or {}
        poses, reach = anchors.get("poses") or {}, anchors.get("reach") or {}
        by_kind: dict = {}
        for kind, g in takes:
            by_kind.setdefault(kind, []).append(g)
        if "static" not in by_kind:
            raise ValueError("no static take")
        # the new donning's poses (median counts over the middle of each held take) and reach
        new_pose = {}
        for kind in ("static",) + HELD_KINDS:
            if kind in by_kind:
                new_pose[kind] = {s: float(np.nanmedian(np.concatenate([_middle(g.column(s)) for g in by_kind[kind]])))
                                  for s in sensors}
        new_reach = {}
        for kind in reach:
            if kind in by_kind:
                new_reach[kind] = {s: [float(v) for v in np.nanpercentile(
                    np.concatenate([g.column(s) for g in by_kind[kind]]), (2.0, 98.0))] for s in sensors}
        self.new_poses_, self.new_reach_ = new_pose, new_reach
        use_held = tuple(k for k in HELD_KINDS if k in new_pose and k in poses) if "gain" in self.free else ()
        self.held_poses_ = use_held
        static_old = poses.get("static", {})
        r0_old = {s: float(static_old.get("raw", {}).get(s, np.nan)) for s in sensors}
        r0_new = new_pose["static"]
        # the earlier static's counts: from the anchors, else where the earlier curve reads the static angle 0
        for s in sensors:
            if not np.isfinite(r0_old[s]):
                r0_old[s] = r0_new[s]
        x = {s: np.zeros(3) for s in sensors}           # d, ln b, onset
        cov = {s: np.zeros((3, 3)) for s in sensors}
        info = {}
        for _ in range(3 if any(c.neighbours for c in curves.values()) else 1):
            maps = {s: self._map(x[s], r0_old[s], r0_new[s]) for s in sensors}
            for s in sensors:
                obs = self._observations(s, curves[s], static_old, poses, reach, new_pose, new_reach, use_held)
                x[s], cov[s], info[s] = self._solve(curves[s], obs, maps, s, r0_old[s], r0_new[s])
                if info[s]["short"]:         # a movement not made fully: its reach is not evidence; said, left out
                    short = {k for k, _, _ in info[s]["short"]}
                    kept = [o for o in obs if not (o[0].endswith("reach") and o[0][:-len(" reach")] in short)]
                    x[s], cov[s], again = self._solve(curves[s], kept, maps, s, r0_old[s], r0_new[s])
                    info[s] = {**again, "short": info[s]["short"]}
                maps[s] = self._map(x[s], r0_old[s], r0_new[s])
        self.maps_ = {s: self._map(x[s], r0_old[s], r0_new[s]) for s in sensors}
        self.changes_ = {s: self._judge(s, x[s], cov[s], info[s], r0_old[s], r0_new[s]) for s in sensors}
        self.reasons_ = [f"{s}: {c.why}" for s, c in self.changes_.items() if c.status != "ok"]
        self.usable_ = not self.reasons_
        return self

    @staticmethod
    def _map(x, r0_old, r0_new):
        d, lnb, onset = x
        b = float(np.exp(lnb))
        return (float(r0_old + d - b * r0_new), b, float(-onset))

    def _observations(self, s, curve, static_old, poses, reach, new_pose, new_reach, use_held):
        """[(what, new counts row {sensor: counts}, target deg, sd deg)] of sensor s."""
        a = curve.angle

        def read(pose):
            """What the earlier calibration read at this pose (its curve at the pose's earlier counts), or None."""
            raw = pose.get("raw", {})
            if s in raw and all(n in raw for n in curve.neighbours):
                nbs = np.array([[raw[n] for n in curve.neighbours]]) if curve.neighbours else None
                return float(curve(np.array([raw[s]]), nbs)[0])
            return None

        def target(pose):
            """The markers' angle at the pose (0 for a static pose without it: the zero pose), or with TARGET
            "curve" what the earlier calibration read there."""
            curve_reads = read(pose)
            if TARGET == "curve" and curve_reads is not None:
                return curve_reads
            return float(pose.get("angles_deg", {}).get(a, 0.0))

        def misfit(pose):
            """How far the earlier calibration itself read from the markers at this pose (deg; 0 unknown): a pose
            where the curve did not agree with the markers anchors it less (MISFIT_WEIGHT)."""
            r = read(pose)
            return 0.0 if r is None or a not in pose.get("angles_deg", {}) else abs(r - pose["angles_deg"][a])

        obs = [("static", new_pose["static"], target(static_old), STATIC_SD_DEG)]
        for kind in use_held:
            if a in poses[kind].get("angles_deg", {}):
                spread = float(poses[kind].get("spread_deg", {}).get(a, 0.0))
                sd = float(np.sqrt(HELD_SD_DEG ** 2 + spread ** 2 + (MISFIT_WEIGHT * misfit(poses[kind])) ** 2))
                obs.append((kind, new_pose[kind], target(poses[kind]), sd))
        if "gain" in self.free:
            for kind, r in reach.items():
                lohi = r.get("angles_deg", {}).get(a)
                if kind not in new_reach or lohi is None or lohi[1] - lohi[0] < REACH_MIN_RANGE_DEG:
                    continue
                lo_row = {t: v[0] for t, v in new_reach[kind].items()}
                hi_row = {t: v[1] for t, v in new_reach[kind].items()}
                obs.append((f"{kind} reach", (lo_row, hi_row), (float(lohi[0]), float(lohi[1])), REACH_SD_DEG))
        return obs

    def _angles(self, curve, obs, maps, s, xs, r0_old, r0_new):
        """Predicted deg (n_res,) and targets, sds of every observation at parameters xs of sensor s."""
        m = dict(maps)
        m[s] = self._map(xs, r0_old, r0_new)

        def at(row):
            own = np.array([m[s][0] + m[s][1] * row[s]])
            nbs = np.array([[m[n][0] + m[n][1] * row[n] for n in curve.neighbours]]) if curve.neighbours else None
            return float(curve(own, nbs)[0]) + m[s][2]

        pred, target, sd = [], [], []
        for what, row, tgt, sdev in obs:
            if what.endswith("reach"):
                lo, hi = sorted((at(row[0]), at(row[1])))
                pred += [lo, hi]
                target += [tgt[0], tgt[1]]
                sd += [sdev, sdev]
            else:
                pred.append(at(row))
                target.append(tgt)
                sd.append(sdev)
        return np.array(pred), np.array(target), np.array(sd)

    def _solve(self, curve, obs, maps, s, r0_old, r0_new):
        free = [PARAMS.index(p) for p in self.free]
        prior_sd = np.array([PRIORS[p] for p in PARAMS])
        x = np.zeros(3)

        def residuals(xs):
            p, t, sd = self._angles(curve, obs, maps, s, xs, r0_old, r0_new)
            return np.concatenate([(p - t) / sd, xs[free] / prior_sd[free]])

        steps = np.array([0.5, 1e-3, 0.05])
        lam = 1e-3
        r = residuals(x)
        cost = float(r @ r)
        J = None
        for _ in range(40):
            J = np.empty((r.size, len(free)))
            for k, i in enumerate(free):
                dx = np.zeros(3)
                dx[i] = steps[i]
                J[:, k] = (residuals(x + dx) - r) / steps[i]
            H, g = J.T @ J, J.T @ r
            improved = False
            for _ in range(8):
                step = np.linalg.solve(H + lam * np.diag(np.diag(H) + 1e-12), -g)
                xn = x.copy()
                xn[free] += step
                xn[1] = float(np.clip(xn[1], -1.5, 1.5))
                rn = residuals(xn)
                cn = float(rn @ rn)
                if np.isfinite(cn) and cn < cost:
                    x, r, lam, improved = xn, rn, max(lam / 3.0, 1e-7), True
                    break
                lam *= 4.0
            if not improved or abs(cost - cn) < 1e-9 * max(cost, 1.0):
                cost = min(cost, cn) if improved else cost
                break
            cost = cn
        H = J.T @ J if J is not None else np.eye(len(free))
        C = np.zeros((3, 3))
        try:
            C[np.ix_(free, free)] = np.linalg.inv(H)
        except np.linalg.LinAlgError:
            C[np.ix_(free, free)] = np.inf
        p, t, sd = self._angles(curve, obs, maps, s, x, r0_old, r0_new)
        z = (p - t) / sd
        # the re-donned angle's sd over the poses this donning's takes went through (the static, the held poses, the
        # 2nd and 98th percentiles of each movement's counts): J C J^T at those counts, the largest
        n_anchor = p.size
        Cf = C[np.ix_(free, free)]
        probes = []
        for what, row, _, _ in obs:
            for r in (row if what.endswith("reach") else (row,)):
                probes.append(("probe", r, 0.0, 1.0))
        base_p = self._angles(curve, probes, maps, s, x, r0_old, r0_new)[0]
        jp = np.empty((len(probes), len(free)))
        for k, i in enumerate(free):
            dx = np.zeros(3)
            dx[i] = steps[i]
            jp[:, k] = (self._angles(curve, probes, maps, s, x + dx, r0_old, r0_new)[0] - base_p) / steps[i]
        var = np.einsum("ij,jk,ik->i", jp, Cf, jp) if np.isfinite(Cf).all() else np.full(len(probes), np.inf)
        # each movement's reach now against the calibration session's (a subject who did not open and close fully)
        short, k = [], 0
        for what, _, tgt, _ in obs:
            if what.endswith("reach"):
                new_range, old_range = p[k + 1] - p[k], tgt[1] - tgt[0]
                if new_range < REACH_SHORT * old_range:
                    short.append((what[:-len(" reach")], float(new_range), float(old_range)))
                k += 2
            else:
                k += 1
        info = {"short": short}
        labels = [x for o in obs for x in ((f"{o[0]} 2nd percentile", f"{o[0]} 98th percentile")
                                            if o[0].endswith("reach") else (o[0],))]
        info |= {"z": z, "res": p - t, "what": labels, "angle_sd": float(np.sqrt(np.max(var))),
                "n_obs": n_anchor, "held": any(o[0] in HELD_KINDS for o in obs),
                "reach": any(o[0].endswith("reach") for o in obs),
                "moves": float(np.max(np.abs(base_p - base_p[0]))) >= REACH_MIN_RANGE_DEG}
        return x, C, info

    def _judge(self, s, x, C, info, r0_old, r0_new) -> SensorChange:
        d, lnb, onset = x
        b = float(np.exp(lnb))
        gain = 1.0 / b
        gain_sd = gain * float(np.sqrt(max(C[1, 1], 0.0)))
        offset = r0_new - d / b - r0_old
        offset_sd = float(np.sqrt(max(C[0, 0], 0.0))) / b
        onset_sd = float(np.sqrt(max(C[2, 2], 0.0)))
        res = info["res"]
        rms = float(np.sqrt(np.mean(res ** 2))) if res.size else None
        status, why = "ok", None
        lo, hi = LIMITS["gain"]
        dof = info["n_obs"] - len(self.free)
        worst = int(np.argmax(np.abs(info["z"]))) if info["z"].size else 0
        if info["short"]:
            kind, got, had = info["short"][0]
            status, why = "range not reached", (f"the {kind} take reached {got:.0f} deg of the {had:.0f} deg it "
                                                "reached in the calibration session (record it again, the movement "
                                                "made fully)")
        elif not (lo <= gain <= hi):
            status, why = "moved too far", (f"gain x{gain:.2f} (re-donning moves it within x{lo:.2f}-x{hi:.2f}: the "
                                            "glove sits differently over the joint)")
        elif abs(onset) > LIMITS["onset_deg"]:
            status, why = "moved too far", (f"bend onset moved {onset:+.1f} deg (re-donning moves it within "
                                            f"+/-{LIMITS['onset_deg']:.0f} deg)")
        elif dof > 0 and abs(info["z"][worst]) > ANCHOR_Z:
            what = info["what"][worst]
            status, why = "anchors disagree", (f"the {what} reads {res[worst]:+.1f} deg off the re-donned curve "
                                               "(the curve's shape changed, or the pose was not the same)")
        elif "gain" in self.free and not info["held"] and (info["moves"] or not info["reach"]):
            status, why = "uncertain", (f"no held pose anchors its gain (the re-donned angle is known to "
                                        f"+/-{info['angle_sd']:.1f} deg over the takes): record the held poses in "
                                        "the calibration session and here")
        elif "gain" in self.free and not (np.isfinite(info["angle_sd"]) and info["angle_sd"] <= UNCERTAIN_DEG):
            status, why = "uncertain", (f"the re-donned angle is known to +/-{info['angle_sd']:.1f} deg only over "
                                        f"the takes (more than {UNCERTAIN_DEG:g} deg)")
        return SensorChange(s, float(offset), offset_sd, gain, gain_sd, float(onset), onset_sd, rms,
                            info["angle_sd"], status, why)

    # ------------------------------------------------------------------ outputs
    def verdict(self, extra_reasons=()) -> dict:
        """{"usable", "text", "reasons"}: usable when every sensor's change is within what re-donning moves, the
        anchors agree and nothing else (extra_reasons: a take too short, ...) stands against it."""
        reasons = list(extra_reasons) + list(self.reasons_)
        ch = self.changes_.values()
        if reasons:
            text = ("recalibrate with markers: " + "; ".join(reasons[:3])
                    + (f"; and {len(reasons) - 3} more" if len(reasons) > 3 else ""))
        else:
            off = [c.offset_counts for c in ch]
            gains = [c.gain for c in ch]
            what = (f"offsets {min(off):+.0f} to {max(off):+.0f} counts, gains x{min(gains):.2f}-x{max(gains):.2f}"
                    if "gain" in self.free else f"offsets {min(off):+.0f} to {max(off):+.0f} counts")
            held = (" and the held poses (" + ", ".join(self.held_poses_) + ")") if self.held_poses_ else ""
            text = (f"usable: every sensor moved within what re-donning moves ({what}); anchored on the static "
                    f"pose{held}")
        return {"usable": not reasons, "text": text, "reasons": reasons}

    def calibration(self, earlier: Mapping, *, source_file: str, session: str, trials, extra_reasons=(),
                    created: str | None = None) -> dict:
        """The calibration of the new donning: the earlier one with every sensor model carried over
        (`redon_remap`), its `redon` block, and `redon_anchors` with this donning's counts."""
        from handcal.calibration.output.calibration_file import calibration_id, program_version
        from handcal.calibration.redon.remap import new_counts, remap_entry

        out = copy.deepcopy(dict(earlier))
        out["created"] = created or _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        out["program"] = {"name": "handcal", "version": program_version()}
        out["sensors"] = {s: remap_entry(e, self.maps_, s) if s in self.maps_ else copy.deepcopy(e)
                          for s, e in earlier["sensors"].items()}
        anchors = out.get("redon_anchors")
        if anchors:
            for kind, p in anchors.get("poses", {}).items():
                p["raw"] = {s: (self.new_poses_[kind][s] if kind in self.new_poses_ else
                                float(new_counts(self.maps_, s, v))) for s, v in p.get("raw", {}).items()
                            if s in self.maps_}
            for kind, r in anchors.get("reach", {}).items():
                r["raw"] = {s: (self.new_reach_[kind][s] if kind in self.new_reach_ else
                                sorted(float(new_counts(self.maps_, s, v)) for v in lohi))
                            for s, lohi in r.get("raw", {}).items() if s in self.maps_}
        out["redon"] = {
            "from": {"calibration_id": calibration_id(dict(earlier)), "file": str(source_file),
                     "created": str(earlier.get("created", ""))},
            "session": str(session), "trials": list(trials),
            "method": METHOD if "gain" in self.free else REZERO_METHOD,
            "sensors": {s: c.to_dict() for s, c in self.changes_.items()},
            "verdict": self.verdict(extra_reasons),
            "held_poses": list(self.held_poses_ or ()),
        }
        out["notes"] = list(earlier.get("notes", [])) + [
            f"re-donned ({out['redon']['method'].split(' (')[0]}) from {source_file}: {out['redon']['verdict']['text']}"]
        return out


# ---------------------------------------------------------------------- the session
def check_session(calibration: Mapping, session, where: str) -> list[str]:
    """InputError unless `session` is a re-donning of `calibration`'s subject, hand and glove with the takes the
    method needs; -> the takes that are too short (plain words, reasons against the verdict)."""
    sub, gl = calibration["subject"], calibration["glove"]
    if session.subject.id != sub["id"]:
        raise InputError(f"{where}: subject.id", f"{session.subject.id!r} is not the calibration's subject "
                                                 f"{sub['id']!r} (a calibration belongs to one subject)")
    if session.subject.side != sub["side"]:
        raise InputError(f"{where}: subject.side", f"{session.subject.side!r} (the calibration is of the "
                                                   f"{sub['side']} hand)")
    if (gl.get("serial") or None) != (session.glove.serial or None):
        raise InputError(f"{where}: glove.serial", f"{session.glove.serial!r} is not the calibrated glove's "
                                                   f"{gl.get('serial')!r}")
    if session.glove.model and gl.get("model") and session.glove.model != gl["model"]:
        raise InputError(f"{where}: glove.model", f"{session.glove.model!r} (the calibration is of a {gl['model']})")
    if session.glove.sensors and set(session.glove.sensors) != set(gl["sensors"]):
        missing = sorted(set(gl["sensors"]) - set(session.glove.sensors))
        more = sorted(set(session.glove.sensors) - set(gl["sensors"]))
        raise InputError(f"{where}: glove.sensors", "not the calibrated glove's sensors ("
                         + "; ".join(x for x in (missing and "missing " + ", ".join(missing),
                                                 more and "not calibrated " + ", ".join(more)) if x) + ")")
    broken = sorted(set(session.glove.broken_sensors) & set(calibration["sensors"]))
    if broken:
        raise InputError(f"{where}: glove.broken_sensors", f"{', '.join(broken)} calibrated but broken now "
                                                           "(a re-donning cannot replace a sensor: recalibrate)")
    fit = [t for t in session.trials if not t.validation]
    for t in fit:
        if not t.glove:
            raise InputError(f"{where}: trials {t.name!r}", "has no glove file (a re-donning take is a glove take)")
    need = ["static", "flexion", "abad", "thumb_circumduction"]
    poses = (calibration.get("redon_anchors") or {}).get("poses") or {}
    need += [k for k in HELD_KINDS if k in poses]
    kinds = {t.kind for t in fit}
    missing = [k for k in need if k not in kinds]
    if missing:
        held = [k for k in missing if k in HELD_KINDS]
        raise InputError(f"{where}: trials", "no take of kind " + ", ".join(missing) + " (a re-donning needs "
                         + ", ".join(need) + ("; the calibration session recorded the held poses, so they are "
                                              "expected here too" if held else "") + ")")
    return []


def take_durations(takes) -> list[str]:
    """Reasons against the verdict for takes shorter than REDON_MIN_S: [(plain words)]."""
    out = []
    for name, kind, g in takes:
        dur = float(g.time_s[-1] - g.time_s[0]) if g.n_samples > 1 else 0.0
        need = REDON_MIN_S.get(kind)
        if need is not None and dur < need:
            out.append(f"take {name} ({kind}) is {dur:.1f} s, too short (at least {need:g} s)")
    return out
