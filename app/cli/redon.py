"""`handcal redon CALIBRATION SESSION [-o DIR]`: the re-donning of `handcal.calibration.redon.carry_over`, end to end."""
from __future__ import annotations

import sys
from pathlib import Path

from handcal.calibration.redon.session import redon_session, summary_lines, write_redon
from handcal.core.errors import InputError


def run_redon_command(calibration_path, session_folder, out_dir=None) -> int:
    """The CLI: prints the summary and the verdict, writes the outputs; exit 0 whatever the verdict."""
    res = redon_session(calibration_path, session_folder)
    out = Path(out_dir) if out_dir is not None else Path(session_folder).with_name(Path(session_folder).name + ".redon")
    if out.exists() and not out.is_dir():
        raise InputError(out, "is a file (expected an output folder)")
    for n in res.notes:
        print(f"handcal: note: {n}", file=sys.stderr)
    cal_path, rep = write_redon(res, out)
    print("\n".join(summary_lines(res)))
    print(f"wrote {cal_path} and {rep}")
    return 0
