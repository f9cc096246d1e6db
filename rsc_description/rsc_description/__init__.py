"""The RSC four-finger gripper: URDF, joint and pad names, curved tactile pad geometry.

ROS-free. The simulator (PyBullet), the grasp model and the contact estimator
(Pinocchio) all load the same URDF through :func:`urdf_path`.
"""

from rsc_description.hand import (
    FINGERS,
    JOINT_NAMES,
    PAD_NAMES,
    PHALANGES,
    HandSpec,
    PadGeometry,
    default_hand,
    urdf_path,
)

__all__ = [
    "FINGERS",
    "JOINT_NAMES",
    "PAD_NAMES",
    "PHALANGES",
    "HandSpec",
    "PadGeometry",
    "default_hand",
    "urdf_path",
]
