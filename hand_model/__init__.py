"""The scaled kinematic hand model: anthropometry, forward and inverse kinematics. Pure numpy/scipy.

Light on import: the mesh (trimesh) lives in `hand_model.mesh` and is not imported here.
"""
from .coupling import DipCoupling
from .model import FingerGeometry, HandModel, JointLimits, ThumbGeometry
from .fk import finger_fk, finger_marker, finger_point, thumb_fk, thumb_markers, to_spec_columns
from .ik import IKResult, finger_ik, thumb_ik

__all__ = ["DipCoupling", "HandModel", "FingerGeometry", "ThumbGeometry", "JointLimits", "IKResult",
           "finger_fk", "finger_point", "finger_marker", "finger_ik",
           "thumb_fk", "thumb_markers", "thumb_ik", "to_spec_columns"]
