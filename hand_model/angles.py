"""Angle column names of `docs/angles.md` and the DIP coupling of the paper (Eq. 5)."""
from handcal.hand_model.digits import FINGERS

FINGER_DOFS = ("mcp_abad", "mcp_fe", "pip_fe", "dip_fe")
THUMB_COLUMNS = ("thumb_cmc_fe", "thumb_cmc_abad", "thumb_mcp_fe", "thumb_ip_fe")
RELATIVE_ABAD = ("index_middle_abad", "middle_ring_abad", "ring_little_abad")
DIP_COUPLING = {"index": 0.32, "middle": 0.36, "ring": 0.16, "little": 0.25}


def finger_columns(finger: str) -> tuple[str, ...]:
    return tuple(f"{finger}_{dof}" for dof in FINGER_DOFS)


ANGLE_COLUMNS = tuple(c for f in FINGERS for c in finger_columns(f)) + THUMB_COLUMNS + RELATIVE_ABAD
