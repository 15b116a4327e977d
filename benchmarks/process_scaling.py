"""Wall time of `handcal process` (start-up included) on a ~3-minute session and on one 10x longer.

    .venv/bin/python benchmarks/process_scaling.py
"""
from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import run  # noqa: E402


def main():
    with tempfile.TemporaryDirectory() as tmp:
        times = {}
        for scale in (1.0, 10.0):
            s = Path(tmp) / f"scale{scale:g}"
            run("simulate", s, "--seed", 3, "--duration-scale", scale)
            best = min(run("process", s, "-o", Path(tmp) / f"out{scale:g}-{i}")[0] for i in range(2))
            times[scale] = best
            print(f"duration x{scale:g}: handcal process {best:.2f} s (best of 2)")
        print(f"machine: {os.cpu_count()} cores; targets: x1 <= 3 s -> {'OK' if times[1.0] <= 3 else 'MISSED'}; "
              f"x10 <= 10 x (x1) -> ratio {times[10.0] / times[1.0]:.1f} {'OK' if times[10.0] <= 10 * times[1.0] else 'MISSED'}")


if __name__ == "__main__":
    main()
