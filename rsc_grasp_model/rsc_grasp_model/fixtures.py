"""Reference grasps for tests and benchmarks (ROS-free).

Two kinds:

- *Hand grasps*: joint angles of the RSC gripper chosen analytically, contacts at the
  centre of the touching pads (position and inward normal from Pinocchio forward
  kinematics), so G, J and the torque limits are those of the real URDF.
- *Analytic grasps*: contact geometry only (e.g. the paper's asymmetric planar
  three-finger grasp of a cylinder), with a synthetic, fully actuated hand Jacobian
  when a QP needs one.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from rsc_description import JOINT_NAMES, PAD_NAMES
from rsc_description.kinematics import HandKinematics


@dataclass
class HandGrasp:
    """Contacts of the gripper at a joint configuration (palm frame, SI)."""

    q: np.ndarray  # (m,) [rad]
    pads: list[str]
    positions: np.ndarray  # (n, 3) [m]
    normals: np.ndarray  # (n, 3)


def joint_vector(values: Mapping[str, float], default: float = 0.0) -> np.ndarray:
    """Joint positions [rad] in JOINT_NAMES order from a name -> angle mapping."""
    unknown = set(values) - set(JOINT_NAMES)
    if unknown:
        raise ValueError(f"unknown joints {sorted(unknown)}")
    return np.array([float(values.get(name, default)) for name in JOINT_NAMES])


def straight_tips(rot1: float = 0.0, rot3: float = 0.0) -> np.ndarray:
    """Fingers bent so that every distal phalanx is vertical (pad normals horizontal).

    j1 = -0.2, j2 = j3 = 0.1 rad on every finger; ``rot1``/``rot3`` [rad] turn fingers 1
    and 3 about their base axis.
    """
    vals: dict[str, float] = {}
    for f in (1, 2, 3, 4):
        vals[f"f{f}_j1"] = -0.2
        vals[f"f{f}_j2"] = 0.1
        vals[f"f{f}_j3"] = 0.1
    vals["f1_rot"] = rot1
    vals["f3_rot"] = rot3
    return joint_vector(vals)


def curled(j1: float = 0.3, j2: float = 0.3, j3: float = 0.3) -> np.ndarray:
    """Every finger curled by the same angles [rad] toward the palm centre."""
    vals: dict[str, float] = {}
    for f in (1, 2, 3, 4):
        vals.update({f"f{f}_j1": j1, f"f{f}_j2": j2, f"f{f}_j3": j3})
    return joint_vector(vals)


def hand_grasp(kin: HandKinematics, q: np.ndarray, pads: Sequence[str]) -> HandGrasp:
    pos, nrm, _ = kin.pad_contacts(q, pads)
    return HandGrasp(q=np.asarray(q, dtype=float), pads=list(pads), positions=pos, normals=nrm)


def antipodal_grasp(kin: HandKinematics) -> HandGrasp:
    """Fingers 1 and 3 face each other along x, distal pads (the bidigital grasp)."""
    return hand_grasp(kin, straight_tips(), ["f1_distal", "f3_distal"])


def asymmetric_three_finger_grasp(kin: HandKinematics) -> HandGrasp:
    """Fingers 1, 2, 3 in one horizontal plane, unevenly spaced: the paper's asymmetric case.

    Fingers 1 and 3 are turned by different angles (-0.9 and +0.2 rad) so that their
    normals lean toward finger 2, which has to balance both.
    """
    return hand_grasp(kin, straight_tips(-0.9, 0.2), ["f1_distal", "f2_distal", "f3_distal"])


def four_finger_grasp(kin: HandKinematics) -> HandGrasp:
    """All four fingers, intermediate pads of 1 and 3, distal pads of 2 and 4 (spatial)."""
    q = joint_vector({
        "f1_rot": 0.15, "f1_j1": 0.25, "f1_j2": 0.35, "f1_j3": 0.2,
        "f2_j1": 0.1, "f2_j2": 0.3, "f2_j3": 0.45,
        "f3_rot": -0.2, "f3_j1": 0.3, "f3_j2": 0.3, "f3_j3": 0.2,
        "f4_j1": 0.15, "f4_j2": 0.25, "f4_j3": 0.5,
    })
    return hand_grasp(kin, q, ["f1_intermediate", "f2_distal", "f3_intermediate", "f4_distal"])


def all_pads_grasp(kin: HandKinematics, n: int) -> HandGrasp:
    """``n`` contacts (2..12) on a curled hand, spread over the fingers (benchmarks)."""
    if not 2 <= n <= len(PAD_NAMES):
        raise ValueError(f"n must be in [2, {len(PAD_NAMES)}], got {n}")
    order = [f"f{f}_{p}" for p in ("distal", "intermediate", "proximal") for f in (1, 3, 2, 4)]
    return hand_grasp(kin, curled(0.25, 0.3, 0.3), order[:n])


# ---------------------------------------------------------------------- analytic
def cylinder_grasp(angles_deg: Sequence[float], radius: float = 0.03, height: float = 0.08) -> tuple[np.ndarray, np.ndarray]:
    """Contacts on a vertical cylinder (axis = palm z through the origin), one plane.

    Returns positions [m] shape (n, 3) and inward normals shape (n, 3) (toward the axis).
    """
    a = np.deg2rad(np.asarray(angles_deg, dtype=float))
    pos = np.stack([radius * np.cos(a), radius * np.sin(a), np.full_like(a, height)], axis=1)
    nrm = np.stack([-np.cos(a), -np.sin(a), np.zeros_like(a)], axis=1)
    return pos, nrm


#: The paper's asymmetric planar three-finger grasp: finger 2 alone on one side,
#: fingers 1 and 3 unevenly placed on the other.
PAPER_THREE_FINGER_ANGLES = (130.0, 0.0, 235.0)


def synthetic_jacobian(n: int, seed: int = 0, lever: float = 0.05) -> np.ndarray:
    """Block-diagonal, fully actuated hand Jacobian, shape (3n, 3n) [m/rad].

    Each contact is driven by its own 3-DoF finger with a well-conditioned random
    3 x 3 block (singular values within [0.5, 1.5] x ``lever``).
    """
    rng = np.random.default_rng(seed)
    J = np.zeros((3 * n, 3 * n))
    for i in range(n):
        u, _, vt = np.linalg.svd(rng.normal(size=(3, 3)))
        s = lever * rng.uniform(0.5, 1.5, size=3)
        J[3 * i:3 * i + 3, 3 * i:3 * i + 3] = (u * s) @ vt
    return J
