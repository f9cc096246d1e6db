"""PyBullet world of the RSC bench: the gripper (fixed palm), one grasped object, the
traction slide and the fixture that holds the object while the grasp closes.

ROS-free. Each instance talks to its own physics server through one
``pybullet_utils.bullet_client.BulletClient`` (which passes ``physicsClientId`` to every
call), so several simulations can live in one process. Units: SI (m, kg, s, N, N m, rad).

World frame = palm frame: the palm is fixed at the origin with identity orientation, so
world positions compare directly with palm-frame contact estimates.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
from collections.abc import Iterator

import numpy as np
import pybullet as pb
from pybullet_utils.bullet_client import BulletClient
from scipy.spatial.transform import Rotation

from rsc_description.hand import JOINT_NAMES, PAD_NAMES, HandSpec, default_hand, urdf_path
from rsc_sim_bridge.ground_truth import PhysicsState, TruePadContact
from rsc_sim_bridge.object_spec import ObjectSpec

#: A pad counts as touching when its total normal force exceeds this [N].
CONTACT_FORCE_MIN = 1e-3

# Fields of pybullet's result tuples (pybullet quickstart guide), by name.
#: getContactPoints: one contact point.
CP_LINK_A, CP_POSITION_ON_A, CP_NORMAL_ON_B, CP_NORMAL_FORCE = 3, 5, 7, 9
CP_FRICTION_1, CP_FRICTION_DIR_1, CP_FRICTION_2, CP_FRICTION_DIR_2 = 10, 11, 12, 13
#: getLinkState(s): centre of mass position, URDF link frame pose, world velocities.
LS_COM_POSITION, LS_FRAME_POSITION, LS_FRAME_ORIENTATION, LS_LINEAR_VELOCITY, LS_ANGULAR_VELOCITY = 0, 4, 5, 6, 7
#: getJointState(s): position, velocity.
JS_POSITION, JS_VELOCITY = 0, 1
#: getJointInfo: joint name, child link name (bytes).
JI_JOINT_NAME, JI_LINK_NAME = 1, 12


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices of quaternions (x, y, z, w), shape (..., 4) -> (..., 3, 3) (scipy's Rotation)."""
    q = np.asarray(q, dtype=float)
    return Rotation.from_quat(q.reshape(-1, 4)).as_matrix().reshape(*q.shape[:-1], 3, 3)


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
        self.p: BulletClient | None = BulletClient(connection_mode=pb.GUI if gui else pb.DIRECT)
        if self.p._client < 0:
            raise RuntimeError("pybullet connection failed")
        self.p.resetSimulation()
        self.p.setPhysicsEngineParameter(
            fixedTimeStep=self.dt,
            numSolverIterations=int(solver_iterations),
            numSubSteps=0,
            deterministicOverlappingPairs=1,
            enableConeFriction=1,
        )
        self.p.setGravity(*map(float, gravity))
        # Fixed links (pad frames, the bases of fingers 2 and 4) are merged into their
        # parents: half the multibody cost per step. Pad frames are recomputed from the
        # phalanx frames (HandSpec.pad_origin / pad_rotation).
        with _quiet_stdout():
            self.body = self.p.loadURDF(
                str(urdf_path()),
                useFixedBase=True,
                flags=pb.URDF_USE_INERTIA_FROM_FILE | pb.URDF_MERGE_FIXED_LINKS,
            )
        by_name: dict[str, int] = {}
        link_by_name: dict[str, int] = {}
        for j in range(self.p.getNumJoints(self.body)):
            info = self.p.getJointInfo(self.body, j)
            by_name[info[JI_JOINT_NAME].decode()] = j
            link_by_name[info[JI_LINK_NAME].decode()] = j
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
        for j in range(-1, self.p.getNumJoints(self.body)):
            self.p.changeDynamics(
                self.body,
                j,
                jointDamping=0.0,
                linearDamping=0.0,
                angularDamping=0.0,
                lateralFriction=1.0,
                spinningFriction=0.0,
                rollingFriction=0.0,
            )
        for k, j in enumerate(self.joint_index):
            self.p.resetJointState(self.body, j, float(q0[k]), 0.0)
        self.p.setJointMotorControlArray(
            self.body,
            self.joint_index,
            pb.VELOCITY_CONTROL,
            targetVelocities=[0.0] * len(JOINT_NAMES),
            forces=[self.hand.joint_friction] * len(JOINT_NAMES),
        )
        self.tau_min, self.tau_max = self.hand.torque_limits()
        # Pad frame in its phalanx link frame (fixed): p_link = R_lp p_pad + o_lp.
        self.pad_rot_in_link = self.hand.pad_rotation()
        self.pad_origin_in_link = np.array([self.hand.pad_origin(_phalanx(n)) for n in PAD_NAMES])
        # Object.
        if obj.shape == "cylinder":
            col = self.p.createCollisionShape(pb.GEOM_CYLINDER, radius=obj.radius, height=obj.length)
            vis = -1
            if gui:
                vis = self.p.createVisualShape(
                    pb.GEOM_CYLINDER,
                    radius=obj.radius,
                    length=obj.length,
                    rgbaColor=[0.3, 0.6, 0.9, 1],
                )
        else:
            half = [0.5 * s for s in obj.size]
            col = self.p.createCollisionShape(pb.GEOM_BOX, halfExtents=half)
            vis = -1
            if gui:
                vis = self.p.createVisualShape(
                    pb.GEOM_BOX, halfExtents=half, rgbaColor=[0.3, 0.6, 0.9, 1])
        self.object = self.p.createMultiBody(
            baseMass=obj.mass,
            baseCollisionShapeIndex=col,
            baseVisualShapeIndex=vis,
            basePosition=list(obj.position),
            baseOrientation=list(obj.orientation()),
        )
        # Pybullet combines friction as the product of both bodies' coefficients; the
        # hand's are 1, so the object's value is the pad-object Coulomb coefficient.
        self.p.changeDynamics(
            self.object,
            -1,
            lateralFriction=obj.friction,
            spinningFriction=obj.spinning_friction,
            rollingFriction=obj.rolling_friction,
            linearDamping=0.0,
            angularDamping=0.0,
            localInertiaDiagonal=list(obj.inertia()),
        )
        # Per-pad friction factors: the pad-object coefficient is object.friction x factor.
        self.pad_friction = np.ones(len(PAD_NAMES)) if pad_friction is None else np.asarray(pad_friction, dtype=float)
        if self.pad_friction.shape != (len(PAD_NAMES),) or np.any(self.pad_friction < 0):
            raise ValueError(f"pad_friction must be 12 non-negative factors, got {self.pad_friction.tolist()}")
        for k, link in enumerate(self.pad_link):
            if self.pad_friction[k] != 1.0:
                self.p.changeDynamics(self.body, link, lateralFriction=float(self.pad_friction[k]))
        self.fixture: int | None = None
        self._tau = np.zeros(len(JOINT_NAMES))

    # ----------------------------------------------------------------- fixture, bench
    def hold_object(self, max_force: float) -> None:
        """Fix the object to the world at its current pose with a force-capped constraint."""
        if self.fixture is None:
            pos, orn = self.p.getBasePositionAndOrientation(self.object)
            self.fixture = self.p.createConstraint(
                self.object,
                -1,
                -1,
                -1,
                pb.JOINT_FIXED,
                [0, 0, 0],
                [0, 0, 0],
                pos,
                childFrameOrientation=orn,
            )
        self.p.changeConstraint(self.fixture, maxForce=float(max_force))

    def release_object(self) -> None:
        if self.fixture is not None:
            self.p.removeConstraint(self.fixture)
            self.fixture = None

    def apply_object_force(self, force: np.ndarray) -> None:
        """External force [N] (world frame) at the object's centre for the next step."""
        pos, _ = self.p.getBasePositionAndOrientation(self.object)
        self.p.applyExternalForce(self.object, -1, [float(f) for f in force], pos, pb.WORLD_FRAME)

    # ------------------------------------------------------------------ stepping
    def step(self, tau: np.ndarray) -> None:
        """Apply joint torques [N m] (clamped to the URDF limits) and advance one step."""
        tau = np.clip(np.asarray(tau, dtype=float), self.tau_min, self.tau_max)
        self._tau = tau
        self.p.setJointMotorControlArray(
            self.body, self.joint_index, pb.TORQUE_CONTROL, forces=tau.tolist())
        self.p.stepSimulation()

    @property
    def applied_torque(self) -> np.ndarray:
        return self._tau.copy()

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        js = self.p.getJointStates(self.body, self.joint_index)
        return np.array([s[JS_POSITION] for s in js]), np.array([s[JS_VELOCITY] for s in js])

    def link_frames(self, links: list[int], velocity: bool = False) -> list[tuple]:
        """pybullet link states (fields ``LS_*``: URDF frame pose, COM position, velocities)."""
        return self.p.getLinkStates(
            self.body, links, computeLinkVelocity=int(velocity), computeForwardKinematics=1)

    def joint_frames(self) -> tuple[np.ndarray, np.ndarray]:
        """World origin (14, 3) [m] and unit axis (14, 3) of every actuated joint."""
        st = self.link_frames(self.joint_index)
        o = np.array([s[LS_FRAME_POSITION] for s in st])
        r = quat_to_matrix(np.array([s[LS_FRAME_ORIENTATION] for s in st]))
        return o, np.einsum("nij,nj->ni", r, self.joint_axis_local)

    def pad_frames(self, pads: list[int]) -> tuple[np.ndarray, np.ndarray]:
        """World pose of the given pads' frames: origins (k, 3) [m], rotations (k, 3, 3)."""
        if not pads:
            return np.zeros((0, 3)), np.zeros((0, 3, 3))
        st = self.link_frames([self.pad_link[k] for k in pads])
        o = np.array([s[LS_FRAME_POSITION] for s in st])
        r = quat_to_matrix(np.array([s[LS_FRAME_ORIENTATION] for s in st]))
        ro = r @ self.pad_rot_in_link
        oo = o + np.einsum("nij,nj->ni", r, self.pad_origin_in_link[pads])
        return oo, ro

    def read(self) -> PhysicsState:
        q, qd = self.joint_state()
        pos, orn = self.p.getBasePositionAndOrientation(self.object)
        lin, ang = self.p.getBaseVelocity(self.object)
        pos, lin, ang = np.array(pos), np.array(lin), np.array(ang)
        pts = self.p.getContactPoints(bodyA=self.body, bodyB=self.object)
        groups: dict[int, list[tuple]] = {}
        other = 0.0
        for cp in pts:
            pad = self._link_to_pad.get(cp[CP_LINK_A])
            if pad is None:
                other += cp[CP_NORMAL_FORCE]
                continue
            groups.setdefault(pad, []).append(cp)
        contacts: list[TruePadContact] = []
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
                    f = cp[CP_NORMAL_FORCE]
                    a, nb = cp[CP_POSITION_ON_A], cp[CP_NORMAL_ON_B]
                    f1, d1, f2, d2 = cp[CP_FRICTION_1], cp[CP_FRICTION_DIR_1], cp[CP_FRICTION_2], cp[CP_FRICTION_DIR_2]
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
                (ox, oy, oz), (vx, vy, vz), (ax, ay, az) = s[LS_COM_POSITION], s[LS_LINEAR_VELOCITY], s[LS_ANGULAR_VELOCITY]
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
                    TruePadContact(
                        pad,
                        np.array((cx, cy, cz)),
                        np.array((nx, ny, nz)),
                        float(total),
                        np.array((fx, fy, fz)),
                        np.array((ux, uy, uz)),
                        np.array([cp[CP_POSITION_ON_A] for cp in cps]),
                        np.array([cp[CP_NORMAL_FORCE] for cp in cps]),
                        np.array((vpx, vpy, vpz)),
                    )
                )
        return PhysicsState(q, qd, pos, np.array(orn), lin, ang, contacts, float(other))

    def close(self) -> None:
        if self.p is not None:
            with contextlib.suppress(pb.error):
                self.p.disconnect()
            self.p = None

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
