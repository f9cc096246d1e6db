"""Ground truth the simulator's physics reports (ROS-free, no PyBullet): per pad touching
the object, and the whole state after one physics step. World frame = palm frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rsc_description.hand import PAD_NAMES

#: DESIGN.md slip definition: relative speed at the contact above 1 mm/s.
SLIP_SPEED_THRESHOLD = 1e-3


@dataclass
class TruePadContact:
    """Ground truth of one pad touching the object (all vectors in the world frame).

    Attributes
    ----------
    pad : int
        Index in PAD_NAMES.
    position : ndarray, shape (3,)
        [m] normal-force-weighted mean of the contact points, on the pad surface.
    normal : ndarray, shape (3,)
        Unit normal pointing into the object.
    normal_force : float
        [N] total normal force.
    tangential_force : ndarray, shape (3,)
        [N] friction force exerted by the pad on the object.
    slip_velocity : ndarray, shape (3,)
        [m/s] velocity of the object's material point relative to the pad's material point
        at ``position``, tangential part.
    points, point_forces : ndarray, shapes (k, 3) and (k,)
        Individual contact points [m] and their normal forces [N] (for the PzR footprint).
    """

    pad: int
    position: np.ndarray
    normal: np.ndarray
    normal_force: float
    tangential_force: np.ndarray
    slip_velocity: np.ndarray
    points: np.ndarray
    point_forces: np.ndarray
    pad_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def pad_name(self) -> str:
        return PAD_NAMES[self.pad]

    @property
    def slip_speed(self) -> float:
        v = self.slip_velocity
        return float(np.sqrt(v @ v))

    @property
    def slipping(self) -> bool:
        return self.slip_speed > SLIP_SPEED_THRESHOLD


@dataclass
class PhysicsState:
    """State after one physics step (world frame)."""

    q: np.ndarray  # (14,) [rad]
    qd: np.ndarray  # (14,) [rad/s]
    object_position: np.ndarray  # (3,) [m] centre of mass
    object_orientation: np.ndarray  # (4,) quaternion x, y, z, w
    object_velocity: np.ndarray  # (3,) [m/s]
    object_angular_velocity: np.ndarray  # (3,) [rad/s]
    contacts: list[TruePadContact]
    other_contact_force: float  # [N] normal force of object contacts not on a phalanx (palm, bases)
