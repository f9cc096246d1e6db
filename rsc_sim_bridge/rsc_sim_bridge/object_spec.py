"""The grasped object of a scenario (ROS-free, no PyBullet): shape, mass, friction, pose."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class ObjectSpec:
    """Grasped object: a cylinder (``radius``, ``length``) or a box (``size``)."""

    shape: str = "cylinder"
    radius: float = 0.029
    length: float = 0.14
    size: tuple[float, float, float] = (0.05, 0.05, 0.05)
    mass: float = 0.15
    friction: float = 0.8
    position: tuple[float, float, float] = (0.0, 0.0, 0.08)
    #: axis of the cylinder (or box z) in the world frame: "x", "y" or "z"
    axis: str = "y"
    spinning_friction: float = 0.002
    rolling_friction: float = 0.0

    def validate(self) -> None:
        if self.shape not in ("cylinder", "box"):
            raise ValueError(f"object.shape must be 'cylinder' or 'box', got {self.shape!r}")
        if self.axis not in ("x", "y", "z"):
            raise ValueError(f"object.axis must be 'x', 'y' or 'z', got {self.axis!r}")
        for name in ("radius", "length", "mass"):
            if not getattr(self, name) > 0:
                raise ValueError(f"object.{name} must be > 0, got {getattr(self, name)!r}")
        if not (self.friction >= 0):
            raise ValueError(f"object.friction must be >= 0, got {self.friction!r}")
        if len(self.size) != 3 or min(self.size) <= 0:
            raise ValueError(f"object.size must be 3 positive lengths [m], got {self.size!r}")

    def orientation(self) -> tuple[float, float, float, float]:
        """Quaternion (x, y, z, w) turning the shape's local z onto ``axis``."""
        h = float(np.sqrt(0.5))
        return {"z": (0.0, 0.0, 0.0, 1.0), "y": (-h, 0.0, 0.0, h), "x": (0.0, h, 0.0, h)}[self.axis]

    def inertia(self) -> tuple[float, float, float]:
        m = self.mass
        if self.shape == "cylinder":
            ia = 0.5 * m * self.radius**2
            it = m * (3 * self.radius**2 + self.length**2) / 12
            return (it, it, ia)
        sx, sy, sz = self.size
        return (m * (sy**2 + sz**2) / 12, m * (sx**2 + sz**2) / 12, m * (sx**2 + sy**2) / 12)

    @property
    def curvature_radius(self) -> float:
        """[m] radius of curvature the pads meet (inf for a box face)."""
        return self.radius if self.shape == "cylinder" else float("inf")
