"""OpenSim's IK on `handcal export --opensim` of simulated sessions, against the truth and handcal's own angles.

    .venv/bin/python benchmarks/opensim_ik.py [--seeds 1 2 3] [--nominal] [--window 0 4]   (needs `opensim`)

For each seed: simulate a session, `handcal process`, `handcal angles --method ik|reference` of the validation
flexion `flexion_v1`, `handcal export --opensim --session`, then opensim.InverseKinematicsTool on
`flexion_v1.trc` (every marker weight 1, the --window in s; default the whole trial). Prints RMS (deg) over
the finger columns (MCP ab-ad, MCP f-e, PIP, DIP of the four fingers) and the thumb's four columns of
OpenSim's angles minus the truth, minus handcal's IK and minus handcal's reference angles; and, for
comparison, the same IK on a model built from the simulator's true bones, marker roll and DIP coupling
(`geometry.json`), which shows what the markers themselves allow.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _common import ROOT, run  # noqa: E402,F401
from helpers_opensim import angle_rms, opensim_ik  # noqa: E402

from handcal.calibration.angles.angle_table import AngleTable  # noqa: E402
from handcal.hand_model.angles import ANGLE_COLUMNS, RELATIVE_ABAD  # noqa: E402

FINGERS = [c for c in ANGLE_COLUMNS if not c.startswith("thumb") and c not in RELATIVE_ABAD]
THUMB = [c for c in ANGLE_COLUMNS if c.startswith("thumb")]


def truth_model(truth: Path, out: Path) -> Path:
    """An .osim of the simulator's true geometry (centres, axes, marker roll and slide, DIP = c PIP)."""
    from dataclasses import replace

    from handcal.calibration.output.opensim_model import osim_spec, osim_xml
    from handcal.hand_model import HandModel
    from handcal.hand_model.digits import FINGERS as DIGITS

    g = json.loads((truth / "geometry.json").read_text())
    s = g["subject"]

    def rz(a):
        c, n = np.cos(a), np.sin(a)
        return np.array([[c, -n, 0], [n, c, 0], [0, 0, 1]])

    def ry(a):
        c, n = np.cos(a), np.sin(a)
        return np.array([[c, 0, n], [0, 1, 0], [-n, 0, c]])

    hm = HandModel.anthropometric(s["hand_length_mm"], s["palm_width_mm"])
    for f in DIGITS:
        F = s["fingers"][f]
        hm = hm.with_finger(f, mcp=F["mcp_centre"], lengths=F["lengths_mm"],
                            base_rotation=rz(np.deg2rad(F["static_azimuth_deg"])) @ ry(np.deg2rad(F["static_elevation_deg"])))
    T = s["thumb"]
    hm = hm.with_thumb(cmc=T["cmc_centre"], u0=T["u0"], w0=T["w0"], lengths=T["lengths_mm"])
    jc = g["joint_centres"]
    centres = {f: [jc[f][k] for k in ("mcp", "pip", "dip", "tip")] for f in DIGITS}
    centres["thumb"] = [jc["thumb"][k] for k in ("cmc", "mcp", "ip", "tip")]
    skin = {k: (v["roll_fraction"], v["slide_mm_per_rad"]) for k, v in s["markers"].items() if v["kind"] == "joint"}
    spec = osim_spec(hm, g["static_markers_hand_frame"], "truth", static_centres=centres, skin=skin, dip_coupled=False)
    pip = np.deg2rad(np.arange(-30.0, 131.0))
    spec = replace(spec, couplers=spec.couplers + tuple(
        (f"{f}_dip_fe", f"{f}_pip_fe", (pip, s["fingers"][f]["dip_pip_coupling"] * pip)) for f in DIGITS))
    path = out / "truth.osim"
    path.write_text(osim_xml(spec))
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--nominal", action="store_true", help="the benchmarks' nominal subjects")
    ap.add_argument("--window", type=float, nargs=2, default=(0.0, 1e9), metavar=("START", "END"))
    a = ap.parse_args(argv)
    print("seed  fingers-truth  thumb-truth  fingers-handcal IK  fingers-handcal ref  | true bones: fingers  thumb")
    rows = []
    with tempfile.TemporaryDirectory(prefix="handcal-osim-bench-") as tmp:
        tmp = Path(tmp)
        for seed in a.seeds:
            d = tmp / f"s{seed}"
            run("simulate", d, "--seed", seed, *(["--nominal"] if a.nominal else []))
            run("process", d, "-o", tmp / f"cal{seed}")
            for method in ("ik", "reference"):
                run("angles", d, "--method", method, "-o", tmp / f"{method}{seed}", "--trial", "flexion_v1")
            out = tmp / f"osim{seed}"
            run("export", tmp / f"cal{seed}" / "calibration.json", "--opensim", out, "--session", d)
            model = next(out.glob("*.osim"))
            t, ang = opensim_ik(model, out / "flexion_v1.trc", tmp / f"ik{seed}", *a.window)
            truth = AngleTable.read_csv(Path(f"{d}.truth") / "flexion_v1.angles.csv")
            hik = AngleTable.read_csv(tmp / f"ik{seed}" / "flexion_v1.csv")
            href = AngleTable.read_csv(tmp / f"reference{seed}" / "flexion_v1.csv")
            t2, ang2 = opensim_ik(truth_model(Path(f"{d}.truth"), out), out / "flexion_v1.trc", tmp / f"tk{seed}",
                                  *a.window)
            row = (angle_rms(ang, t, truth, FINGERS), angle_rms(ang, t, truth, THUMB), angle_rms(ang, t, hik, FINGERS),
                   angle_rms(ang, t, href, FINGERS), angle_rms(ang2, t2, truth, FINGERS), angle_rms(ang2, t2, truth, THUMB))
            rows.append(row)
            print(f"{seed:4d}  " + "  ".join(f"{v:13.2f}" for v in row[:4]) + "  | " + "  ".join(f"{v:6.2f}" for v in row[4:]),
                  flush=True)
    print("mean  " + "  ".join(f"{v:13.2f}" for v in np.mean(rows, axis=0)[:4]) + "  | "
          + "  ".join(f"{v:6.2f}" for v in np.mean(rows, axis=0)[4:]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
