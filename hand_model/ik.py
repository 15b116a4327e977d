"""Closed-form, vectorised inverse kinematics: fingers from the DIP marker, thumb from MCP1, IP1, TIP1."""
from handcal.hand_model.ik_result import IKResult
from handcal.hand_model.ik_finger import finger_ik, auto_branch, finger_plane
from handcal.hand_model.ik_thumb import thumb_ik, cmc_angles

__all__ = ["IKResult", "finger_ik", "thumb_ik", "auto_branch", "finger_plane", "cmc_angles"]
