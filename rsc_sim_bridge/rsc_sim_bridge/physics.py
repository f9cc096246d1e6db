"""PyBullet world of the RSC bench: the gripper (fixed palm), one grasped object, the
traction slide and the fixture that holds the object while the grasp closes.

ROS-free. Every pybullet call passes ``physicsClientId`` (one client per instance), so
several simulations can live in one process. Units: SI (m, kg, s, N, N m, rad).

World frame = palm frame: the palm is fixed at the origin with identity orientation, so
world positions compare directly with palm-frame contact estimates.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from rsc_description.hand import JOINT_NAMES, PAD_NAMES, HandSpec, default_hand, urdf_path


class _Pybullet:
    """pybullet, imported at its first use (the first HandPhysics): the scenario schema
    (ObjectSpec), the bag tools and the graph's configuration load without it, which a
    Python without the simulator extra (requirements-sim.in) needs. The module then takes
    this placeholder's name, so later calls go to pybullet directly."""

    def __getattr__(self, name: str):
        import pybullet

        globals()["pb"] = pybullet
        return getattr(pybullet, name)


pb = _Pybullet()

#: A pad counts as touching when its total normal force exceeds this [N].
CONTACT_FORCE_MIN = 1e-3
#: DESIGN.md slip definition: relative speed at the contact above 1 mm/s.
SLIP_SPEED_THRESHOLD = 1e-3


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices of quaternions (x, y, z, w), shape (..., 4) -> (..., 3, 3)."""
    q = np.asarray(q, dtype=float)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    r = np.empty((*q.shape[:-1], 3, 3))
    r[..., 0, 0] = 1 - 2 * (y * y + z * z)
    r[..., 0, 1] = 2 * (x * y - z * w)
    r[..., 0, 2] = 2 * (x * z + y * w)
    r[..., 1, 0] = 2 * (x * y + z * w)
    r[..., 1, 1] = 1 - 2 * (x * x + z * z)
    r[..., 1, 2] = 2 * (y * z - x * w)
    r[..., 2, 0] = 2 * (x * z - y * w)
    r[..., 2, 1] = 2 * (y * z + x * w)
    r[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return r


@dataclass
class PadContact:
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


@dataclass
class PhysicsState:
    """State after one physics step (world frame)."""

    q: np.ndarray  # (14,) [rad]
    qd: np.ndarray  # (14,) [rad/s]
    object_position: np.ndarray  # (3,) [m] centre of mass
    object_orientation: np.ndarray  # (4,) quaternion x, y, z, w
    object_velocity: np.ndarray  # (3,) [m/s]
    object_angular_velocity: np.ndarray  # (3,) [rad/s]
    contacts: list[PadContact]
    other_contact_force: float  # [N] normal force of object contacts not on a phalanx (palm, bases)


class HandPhysics:
    """The pybullet client with gripper, object, fixture and bench force.

    Parameters
    ----------
    obj : ObjectSpec
        The grasped object.
    q0 : ndarray, shape (14,)
        Initial joint angles [rad], JOINT_NAMES order.
    time_step : float
        Physics step [s].
    gravity : array-like, shape (3,)
        [m/s^2] world gravity.
    gui : bool
        Open the pybullet GUI instead of DIRECT.
    solver_iterations : int
        Constraint solver iterations per step.
    hand : HandSpec, optional
    pad_friction : ndarray, shape (12,), optional
        Friction factor of each pad (PAD_NAMES order, default 1): the Coulomb coefficient
        of a pad-object contact is ``obj.friction * pad_friction[pad]``.
    """

    def __init__(
        self,
        obj: ObjectSpec,
        q0: np.ndarray,
        time_step: float = 1e-3,
        gravity: tuple[float, float, float] = (0.0, 0.0, 0.0),
        gui: bool = False,
        solver_iterations: int = 50,
        hand: HandSpec | None = None,
        pad_friction: np.ndarray | None = None,
    ) -> None:
        obj.validate()
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (len(JOINT_NAMES),):
            raise ValueError(f"q0 must have shape ({len(JOINT_NAMES)},), got {q0.shape}")
        if not (1e-5 <= time_step <= 0.01):
            raise ValueError(f"time_step must be in [1e-5, 0.01] s, got {time_step!r}")
        self.hand = hand or default_hand()
        self.obj = obj
        self.dt = float(time_step)
        self.cid = pb.connect(pb.GUI if gui else pb.DIRECT)
        if self.cid < 0:
            raise RuntimeError("pybullet connection failed")
        c = self.cid
        pb.resetSimulation(physicsClientId=c)
        pb.setPhysicsEngineParameter(
            fixedTimeStep=self.dt,
            numSolverIterations=int(solver_iterations),
            numSubSteps=0,
            deterministicOverlappingPairs=1,
            enableConeFriction=1,
            physicsClientId=c,
        )
        pb.setGravity(*map(float, gravity), physicsClientId=c)
        # Fixed links (pad frames, the bases of fingers 2 and 4) are merged into their
        # parents: half the multibody cost per step. Pad frames are recomputed from the
        # phalanx frames (HandSpec.pad_origin / pad_rotation).
        with _quiet_stdout():
            self.body = pb.loadURDF(
                str(urdf_path()),
                useFixedBase=True,
                flags=pb.URDF_USE_INERTIA_FROM_FILE | pb.URDF_MERGE_FIXED_LINKS,
                physicsClientId=c,
            )
        by_name: dict[str, int] = {}
        link_by_name: dict[str, int] = {}
        for j in range(pb.getNumJoints(self.body, physicsClientId=c)):
            info = pb.getJointInfo(self.body, j, physicsClientId=c)
            by_name[info[1].decode()] = j
            link_by_name[info[12].decode()] = j
        self.joint_index = [by_name[n] for n in JOINT_NAMES]
        self.pad_link = [link_by_name[n] for n in PAD_NAMES]
        self._link_to_pad = {li: k for k, li in enumerate(self.pad_link)}
        # Child link of each actuated joint: its URDF frame is the joint frame.
        self.joint_axis_local = np.array(
            [[0.0, 0.0, 1.0] if n.endswith("_rot") else [0.0, 1.0, 0.0] for n in JOINT_NAMES]
        )
        # PyBullet's explicit joint damping is unstable at 1 kHz on the 20 g distal
        # phalanx (kd dt / I ~ 5); joint friction is modelled instead by the velocity
        # motors (an implicit, force-capped constraint = Coulomb friction).
        for j in range(-1, pb.getNumJoints(self.body, physicsClientId=c)):
            pb.changeDynamics(
                self.body,
                j,
                jointDamping=0.0,
                linearDamping=0.0,
                angularDamping=0.0,
                lateralFriction=1.0,
                spinningFriction=0.0,
                rollingFriction=0.0,
                physicsClientId=c,
            )
        for k, j in enumerate(self.joint_index):
            pb.resetJointState(self.body, j, float(q0[k]), 0.0, physicsClientId=c)
        pb.setJointMotorControlArray(
            self.body,
            self.joint_index,
            pb.VELOCITY_CONTROL,
            targetVelocities=[0.0] * len(JOINT_NAMES),
            forces=[self.hand.joint_friction] * len(JOINT_NAMES),
            physicsClientId=c,
        )
        self.tau_min, self.tau_max = self.hand.torque_limits()
        # Pad frame in its phalanx link frame (fixed): p_link = R_lp p_pad + o_lp.
        self.pad_rot_in_link = self.hand.pad_rotation()
        self.pad_origin_in_link = np.array([self.hand.pad_origin(_phalanx(n)) for n in PAD_NAMES])
        # Object.
        if obj.shape == "cylinder":
            col = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=obj.radius, height=obj.length, physicsClientId=c)
            vis = -1
            if gui:
                vis = pb.createVisualShape(
                    pb.GEOM_CYLINDER,
                    radius=obj.radius,
                    length=obj.length,
                    rgbaColor=[0.3, 0.6, 0.9, 1],
                    physicsClientId=c,
                )
        else:
            half = [0.5 * s for s in obj.size]
            col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=c)
            vis = -1
            if gui:
                vis = pb.createVisualShape(
                    pb.GEOM_BOX, halfExtents=half, rgbaColor=[0.3, 0.6, 0.9, 1], physicsClientId=c
                )
        self.object = pb.createMultiBody(
            baseMass=obj.mass,
            baseCollisionShapeIndex=col,
            baseVisualShapeIndex=vis,
            basePosition=list(obj.position),
            baseOrientation=list(obj.orientation()),
            physicsClientId=c,
        )
        # Pybullet combines friction as the product of both bodies' coefficients; the
        # hand's are 1, so the object's value is the pad-object Coulomb coefficient.
        pb.changeDynamics(
            self.object,
            -1,
            lateralFriction=obj.friction,
            spinningFriction=obj.spinning_friction,
            rollingFriction=obj.rolling_friction,
            linearDamping=0.0,
            angularDamping=0.0,
            localInertiaDiagonal=list(obj.inertia()),
            physicsClientId=c,
        )
        # Per-pad friction factors: the pad-object coefficient is object.friction x factor.
        self.pad_friction = np.ones(len(PAD_NAMES)) if pad_friction is None else np.asarray(pad_friction, dtype=float)
        if self.pad_friction.shape != (len(PAD_NAMES),) or np.any(self.pad_friction < 0):
            raise ValueError(f"pad_friction must be 12 non-negative factors, got {self.pad_friction.tolist()}")
        for k, link in enumerate(self.pad_link):
            if self.pad_friction[k] != 1.0:
                pb.changeDynamics(self.body, link, lateralFriction=float(self.pad_friction[k]), physicsClientId=c)
        self.fixture: int | None = None
        self._tau = np.zeros(len(JOINT_NAMES))

    # ----------------------------------------------------------------- fixture, bench
    def hold_object(self, max_force: float) -> None:
        """Fix the object to the world at its current pose with a force-capped constraint."""
        c = self.cid
        if self.fixture is None:
            pos, orn = pb.getBasePositionAndOrientation(self.object, physicsClientId=c)
            self.fixture = pb.createConstraint(
                self.object,
                -1,
                -1,
                -1,
                pb.JOINT_FIXED,
                [0, 0, 0],
                [0, 0, 0],
                pos,
                childFrameOrientation=orn,
                physicsClientId=c,
            )
        pb.changeConstraint(self.fixture, maxForce=float(max_force), physicsClientId=c)

    def release_object(self) -> None:
        if self.fixture is not None:
            pb.removeConstraint(self.fixture, physicsClientId=self.cid)
            self.fixture = None

    def apply_object_force(self, force: np.ndarray) -> None:
        """External force [N] (world frame) at the object's centre for the next step."""
        pos, _ = pb.getBasePositionAndOrientation(self.object, physicsClientId=self.cid)
        pb.applyExternalForce(self.object, -1, [float(f) for f in force], pos, pb.WORLD_FRAME, physicsClientId=self.cid)

    # ------------------------------------------------------------------ stepping
    def step(self, tau: np.ndarray) -> None:
        """Apply joint torques [N m] (clamped to the URDF limits) and advance one step."""
        tau = np.clip(np.asarray(tau, dtype=float), self.tau_min, self.tau_max)
        self._tau = tau
        pb.setJointMotorControlArray(
            self.body, self.joint_index, pb.TORQUE_CONTROL, forces=tau.tolist(), physicsClientId=self.cid
        )
        pb.stepSimulation(physicsClientId=self.cid)

    @property
    def applied_torque(self) -> np.ndarray:
        return self._tau.copy()

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        js = pb.getJointStates(self.body, self.joint_index, physicsClientId=self.cid)
        return np.array([s[0] for s in js]), np.array([s[1] for s in js])

    def link_frames(self, links: list[int], velocity: bool = False) -> list[tuple]:
        """pybullet link states (URDF frame pose at [4], [5]; COM at [0]; velocities at [6], [7])."""
        return pb.getLinkStates(
            self.body, links, computeLinkVelocity=int(velocity), computeForwardKinematics=1, physicsClientId=self.cid
        )

    def joint_frames(self) -> tuple[np.ndarray, np.ndarray]:
        """World origin (14, 3) [m] and unit axis (14, 3) of every actuated joint."""
        st = self.link_frames(self.joint_index)
        o = np.array([s[4] for s in st])
        r = quat_to_matrix(np.array([s[5] for s in st]))
        return o, np.einsum("nij,nj->ni", r, self.joint_axis_local)

    def pad_frames(self, pads: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """World pose of the given pads' frames: origins (k, 3) [m], rotations (k, 3, 3)."""
        if not pads:
            return np.zeros((0, 3)), np.zeros((0, 3, 3))
        st = self.link_frames([self.pad_link[k] for k in pads])
        o = np.array([s[4] for s in st])
        r = quat_to_matrix(np.array([s[5] for s in st]))
        ro = r @ self.pad_rot_in_link
        oo = o + np.einsum("nij,nj->ni", r, self.pad_origin_in_link[pads])
        return oo, ro

    def read(self) -> PhysicsState:
        c = self.cid
        q, qd = self.joint_state()
        pos, orn = pb.getBasePositionAndOrientation(self.object, physicsClientId=c)
        lin, ang = pb.getBaseVelocity(self.object, physicsClientId=c)
        pos, lin, ang = np.array(pos), np.array(lin), np.array(ang)
        pts = pb.getContactPoints(bodyA=self.body, bodyB=self.object, physicsClientId=c)
        groups: dict[int, list[tuple]] = {}
        other = 0.0
        for cp in pts:
            pad = self._link_to_pad.get(cp[3])
            if pad is None:
                other += cp[9]
                continue
            groups.setdefault(pad, []).append(cp)
        contacts: list[PadContact] = []
        if groups:
            pads = sorted(groups)
            st = self.link_frames([self.pad_link[k] for k in pads], velocity=True)
            # Pure-Python arithmetic on 3-vectors: ~10x cheaper than numpy at this size.
            px, py, pz = pos.tolist()
            lx, ly, lz = lin.tolist()
            wx, wy, wz = ang.tolist()
            for pad, s in zip(pads, st, strict=True):
                cps = groups[pad]
                total = 0.0
                sx = sy = sz = nx = ny = nz = fx = fy = fz = 0.0
                for cp in cps:
                    f = cp[9]
                    a, nb, f1, d1, f2, d2 = cp[5], cp[7], cp[10], cp[11], cp[12], cp[13]
                    total += f
                    sx += f * a[0]
                    sy += f * a[1]
                    sz += f * a[2]
                    # contactNormalOnB points from the object (B) toward the hand (A).
                    nx -= f * nb[0]
                    ny -= f * nb[1]
                    nz -= f * nb[2]
                    # Friction impulses act on A along the lateral directions; the
                    # object receives the opposite.
                    fx -= f1 * d1[0] + f2 * d2[0]
                    fy -= f1 * d1[1] + f2 * d2[1]
                    fz -= f1 * d1[2] + f2 * d2[2]
                if total <= CONTACT_FORCE_MIN:
                    continue
                cx, cy, cz = sx / total, sy / total, sz / total
                nn = math.sqrt(nx * nx + ny * ny + nz * nz)
                nx, ny, nz = nx / nn, ny / nn, nz / nn
                (ox, oy, oz), (vx, vy, vz), (ax, ay, az) = s[0], s[6], s[7]
                rx, ry, rz = cx - ox, cy - oy, cz - oz
                vpx, vpy, vpz = vx + ay * rz - az * ry, vy + az * rx - ax * rz, vz + ax * ry - ay * rx
                rx, ry, rz = cx - px, cy - py, cz - pz
                ux = lx + wy * rz - wz * ry - vpx
                uy = ly + wz * rx - wx * rz - vpy
                uz = lz + wx * ry - wy * rx - vpz
                d = ux * nx + uy * ny + uz * nz
                ux, uy, uz = ux - d * nx, uy - d * ny, uz - d * nz
                d = fx * nx + fy * ny + fz * nz
                fx, fy, fz = fx - d * nx, fy - d * ny, fz - d * nz
                contacts.append(
                    PadContact(
                        pad,
                        np.array((cx, cy, cz)),
                        np.array((nx, ny, nz)),
                        float(total),
                        np.array((fx, fy, fz)),
                        np.array((ux, uy, uz)),
                        np.array([cp[5] for cp in cps]),
                        np.array([cp[9] for cp in cps]),
                        np.array((vpx, vpy, vpz)),
                    )
                )
        return PhysicsState(q, qd, pos, np.array(orn), lin, ang, contacts, float(other))

    def close(self) -> None:
        if self.cid >= 0:
            with contextlib.suppress(pb.error):
                pb.disconnect(physicsClientId=self.cid)
            self.cid = -1

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # interpreter shutdown
            self.close()


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence the C++ printf of pybullet's URDF loader (file descriptor 1)."""
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError):
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (np.cross costs ~20 us per call)."""
    return np.array((a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]))


def _phalanx(pad_name: str) -> int:
    return ("proximal", "intermediate", "distal").index(pad_name.split("_", 1)[1])
