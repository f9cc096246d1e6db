"""Geometry of the RSC gripper and of its curved hybrid tactile pads.

Frames
------
``palm``: origin at the centre of the palm's top face, z up (the fingers point along +z
when straight), x toward finger 1.

Finger i sits at azimuth ``FINGER_AZIMUTH[i]`` on a circle of radius ``base_radius``.
Its ``f<i>_base`` frame has x pointing at the palm centre and z up; fingers 1 and 3 turn
about that z axis (joint ``f<i>_rot``, the palm rotation). Flexion joints ``f<i>_j1``
(proximal), ``f<i>_j2`` (intermediate), ``f<i>_j3`` (distal) turn about the local +y
axis; a positive angle curls the finger toward the palm centre. Each phalanx link's
frame sits on its joint axis with the phalanx along +z and the pad on its +x face.

Pads
----
Each phalanx carries one hybrid pad (PzE layer + 8 x 8 PzR array) on its inner (+x)
face. The pad surface is a cylinder section of radius ``pad_radius`` whose axis runs
along the phalanx. Pad frame ``<pad>_pad``: origin at the centre of the pad surface,
x along the phalanx toward the tip, z the outward surface normal at the centre (it
points into a grasped object), y = z x x. A point of the pad surface is given by its
surface coordinates (u, s): u [m] along x, s [m] arc length across; with
phi = s / pad_radius, the point is (u, R sin phi, R cos phi - R) and the outward
normal (0, sin phi, cos phi), in the pad frame. Taxel (r, c) has its centre at
u = (r - (rows-1)/2) pitch, s = (c - (cols-1)/2) pitch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rsc_description.paths import shipped_path

FINGERS: tuple[int, ...] = (1, 2, 3, 4)
PHALANGES: tuple[str, ...] = ("proximal", "intermediate", "distal")
ROTATING_FINGERS: tuple[int, ...] = (1, 3)
FINGER_AZIMUTH: dict[int, float] = {1: 0.0, 2: math.pi / 2, 3: math.pi, 4: 3 * math.pi / 2}


def _joint_names() -> tuple[str, ...]:
    names: list[str] = []
    for f in FINGERS:
        if f in ROTATING_FINGERS:
            names.append(f"f{f}_rot")
        names.extend(f"f{f}_j{k}" for k in (1, 2, 3))
    return tuple(names)


#: Actuated joints, in the order of every joint-space vector of the project (m = 14).
JOINT_NAMES: tuple[str, ...] = _joint_names()
#: Pads, one per phalanx, in channel order (12). The pad name is also its link name.
PAD_NAMES: tuple[str, ...] = tuple(f"f{f}_{p}" for f in FINGERS for p in PHALANGES)


@dataclass(frozen=True)
class PadGeometry:
    """Curved 8 x 8 taxel pad (see module docstring for the surface parameterization)."""

    rows: int = 8
    cols: int = 8
    pitch: float = 0.002  # [m] along the surface
    radius: float = 0.012  # [m] curvature radius across the phalanx

    @property
    def half_length(self) -> float:
        return 0.5 * self.rows * self.pitch

    @property
    def half_arc(self) -> float:
        return 0.5 * self.cols * self.pitch

    def taxel_uv(self) -> tuple[np.ndarray, np.ndarray]:
        """Surface coordinates (u, s) [m] of the taxel centres, each shape (rows, cols)."""
        r = (np.arange(self.rows) - (self.rows - 1) / 2) * self.pitch
        c = (np.arange(self.cols) - (self.cols - 1) / 2) * self.pitch
        return np.meshgrid(r, c, indexing="ij")

    def surface_point(self, u: np.ndarray | float, s: np.ndarray | float) -> np.ndarray:
        """Pad-frame point(s) [m] at surface coordinates (u, s); shape (..., 3)."""
        u = np.asarray(u, dtype=float)
        phi = np.asarray(s, dtype=float) / self.radius
        return np.stack(
            np.broadcast_arrays(u, self.radius * np.sin(phi), self.radius * np.cos(phi) - self.radius), axis=-1
        )

    def surface_normal(self, s: np.ndarray | float) -> np.ndarray:
        """Outward unit normal(s) in the pad frame at arc coordinate s; shape (..., 3)."""
        phi = np.asarray(s, dtype=float) / self.radius
        return np.stack(np.broadcast_arrays(np.zeros_like(phi), np.sin(phi), np.cos(phi)), axis=-1)

    def surface_coords(self, p_pad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Inverse of :meth:`surface_point` (projects onto the surface): (u, s) [m]."""
        p = np.asarray(p_pad, dtype=float)
        phi = np.arctan2(p[..., 1], p[..., 2] + self.radius)
        return p[..., 0], phi * self.radius


@dataclass(frozen=True)
class PhalanxSpec:
    length: float  # [m] joint axis to next joint axis
    mass: float  # [kg]
    effort: float  # [N m] joint torque limit
    lower: float  # [rad]
    upper: float  # [rad]


@dataclass(frozen=True)
class HandSpec:
    """Dimensions, masses and limits of the gripper (SI units)."""

    palm_size: tuple[float, float, float] = (0.12, 0.12, 0.02)
    palm_mass: float = 0.45
    base_radius: float = 0.04
    knuckle_height: float = 0.012  # [m] palm top to the proximal flexion axis
    width: float = 0.018  # [m] phalanx width (y)
    depth: float = 0.016  # [m] phalanx depth (x), pad on the +x face
    pad_raise: float = 0.002  # [m] pad surface centre above the +x face
    pad: PadGeometry = field(default_factory=PadGeometry)
    phalanges: tuple[PhalanxSpec, ...] = (
        PhalanxSpec(0.050, 0.040, 2.0, -0.35, 1.60),
        PhalanxSpec(0.035, 0.028, 1.2, 0.0, 1.60),
        PhalanxSpec(0.030, 0.020, 0.6, 0.0, 1.40),
    )
    rot_effort: float = 1.0
    rot_limits: tuple[float, float] = (-1.65, 1.65)
    joint_damping: float = 0.02  # [N m s/rad]
    joint_friction: float = 0.005  # [N m]

    def pad_origin(self, phalanx: int) -> np.ndarray:
        """Pad-frame origin in its phalanx link frame [m]."""
        return np.array([0.5 * self.depth + self.pad_raise, 0.0, 0.5 * self.phalanges[phalanx].length])

    @staticmethod
    def pad_rotation() -> np.ndarray:
        """Rotation link <- pad (columns: pad x, y, z axes in the link frame)."""
        return np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])

    def joint_limits(self) -> dict[str, tuple[float, float, float]]:
        """(lower [rad], upper [rad], effort [N m]) of every actuated joint."""
        out: dict[str, tuple[float, float, float]] = {}
        for name in JOINT_NAMES:
            if name.endswith("_rot"):
                out[name] = (*self.rot_limits, self.rot_effort)
            else:
                ph = self.phalanges[int(name[-1]) - 1]
                out[name] = (ph.lower, ph.upper, ph.effort)
        return out

    def torque_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(tau_min, tau_max) [N m] in JOINT_NAMES order."""
        eff = np.array([self.joint_limits()[n][2] for n in JOINT_NAMES])
        return -eff, eff


def default_hand() -> HandSpec:
    return HandSpec()


def pad_phalanx_index(pad_name: str) -> int:
    """0, 1, 2 for proximal, intermediate, distal; ValueError for an unknown pad."""
    if pad_name not in PAD_NAMES:
        raise ValueError(f"unknown pad {pad_name!r}; pads are {list(PAD_NAMES)}")
    return PHALANGES.index(pad_name.split("_", 1)[1])


def urdf_path() -> Path:
    """Path of the gripper URDF: the installed share folder, else the source tree."""
    p = shipped_path("rsc_description", "urdf/rsc_hand.urdf", Path(__file__).resolve().parent.parent)
    if not p.is_file():
        raise FileNotFoundError(f"gripper URDF not found (looked in the ament index and at {p})")
    return p


