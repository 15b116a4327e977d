"""Regenerate the bundled sample session: `python -m handcal.devices.simulator.make_sample [--out DIR]`.

Writes `assets/sample_session/` (every trial kind, short: duration_scale 0.25, one validation repeat
of flexion and abad) and its ground truth `assets/sample_session.truth/`. Deterministic (seed 0).
"""
from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from handcal.devices.simulator.session import simulate_session, truth_folder

DEFAULT_OUT = Path(__file__).resolve().parents[2] / "assets" / "sample_session"
SAMPLE = {"seed": 0, "occlusion": 0.02, "duration_scale": 0.25, "validation_repeats": 1}


def make_sample(out: Path = DEFAULT_OUT) -> Path:
    out = Path(out)
    for p in (out, truth_folder(out)):
        if p.exists():
            shutil.rmtree(p)
    simulate_session(out, **SAMPLE)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="session folder (default: %(default)s)")
    args = ap.parse_args(argv)
    out = make_sample(args.out)
    size = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
    tsize = sum(f.stat().st_size for f in truth_folder(out).rglob("*") if f.is_file())
    print(f"{out}: {size / 1e6:.2f} MB; truth {truth_folder(out)}: {tsize / 1e6:.2f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
