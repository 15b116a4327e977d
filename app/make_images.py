"""Render the wizard's pictures to PNG files: `python -m handcal.app.make_images [OUT_DIR]` (default assets/images)."""
from __future__ import annotations

import sys
from pathlib import Path

from handcal.app.drawings import (MISSING, NEUTRAL, paint_hand, paint_measure_length, paint_measure_width, paint_movement,
                          render_png)
from handcal.app.protocol import FULL_MARKERS, IK_MARKERS
from handcal.core.trial_kinds import TRIAL_KINDS as KINDS


def make_images(out_dir) -> list[Path]:
    from PySide6 import QtGui
    app = QtGui.QGuiApplication.instance() or QtGui.QGuiApplication(sys.argv[:1])  # noqa: F841
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []

    def save(name, fn, **kw):
        path = out / name
        render_png(path, fn, **kw)
        written.append(path)

    save("measure_hand_length.png", paint_measure_length)
    save("measure_palm_width.png", paint_measure_width)
    save("markers_reference.png", paint_hand, size=(480, 560), marker_colors={m: NEUTRAL for m in FULL_MARKERS})
    save("markers_ik.png", paint_hand, size=(480, 560),
         marker_colors={m: (NEUTRAL if m in IK_MARKERS else MISSING) for m in IK_MARKERS})
    for kind in KINDS:
        save(f"movement_{kind}.png", paint_movement, kind=kind)
    return written


if __name__ == "__main__":
    import os
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
    default = Path(__file__).resolve().parent.parent / "assets" / "images"
    for p in make_images(sys.argv[1] if len(sys.argv) > 1 else default):
        print(p)
