"""The scaled kinematic hand model: anthropometry, forward and inverse kinematics. Pure numpy/scipy.

Light on import: the mesh (trimesh) lives in `handcal.hand_model.mesh` and is not imported here.
"""
from handcal.hand_model.coupling import DipCoupling
from handcal.hand_model.model import FingerGeometry, HandModel, JointLimits, ThumbGeometry
from handcal.hand_model.fk import finger_fk, finger_marker, finger_point, thumb_fk, thumb_markers, to_spec_columns
from handcal.hand_model.ik import IKResult, finger_ik, thumb_ik

__all__ = ["DipCoupling", "HandModel", "FingerGeometry", "ThumbGeometry", "JointLimits", "IKResult",
           "finger_fk", "finger_point", "finger_marker", "finger_ik",
           "thumb_fk", "thumb_markers", "thumb_ik", "to_spec_columns"]
