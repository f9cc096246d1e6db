"""Hand kinematics from the gripper URDF with Pinocchio (ROS-free): the one wrapper the
grasp model (contact-point Jacobians) and the contact estimator (pad placements) share.

One const model, one preallocated data. The URDF root link is the palm, so Pinocchio's
world frame *is* the palm frame: every position, normal and Jacobian below is in the
palm frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from rsc_description.hand import JOINT_NAMES, urdf_path

#: Levi-Civita symbol: skew(v)[i] = [v_i]x = -(LEVI_CIVITA @ v_i).
LEVI_CIVITA = np.zeros((3, 3, 3))
LEVI_CIVITA[0, 1, 2] = LEVI_CIVITA[1, 2, 0] = LEVI_CIVITA[2, 0, 1] = 1.0
LEVI_CIVITA[0, 2, 1] = LEVI_CIVITA[2, 1, 0] = LEVI_CIVITA[1, 0, 2] = -1.0


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrices [v_i]x of the rows of ``v`` (shape (n, 3)), shape (n, 3, 3)."""
    return -(LEVI_CIVITA @ v.T).transpose(2, 0, 1)


class HandKinematics:
    """Contact-point Jacobians and pad frames of the gripper.

    A pad ``<pad>`` is the link of that name; its surface frame is ``<pad>_pad`` (z axis
    into a grasped object).

    Parameters
    ----------
    urdf : str or Path, optional
        URDF file; default the gripper URDF of ``rsc_description`` (the one the
        simulator loads).
    joint_names : sequence of str, optional
        Order of every joint-space vector (q, tau, columns of J); default
        ``rsc_description.JOINT_NAMES`` (14 joints).

    Attributes
    ----------
    joint_names : tuple of str, length m
    tau_min, tau_max : ndarray, shape (m,)
        [N m] actuator limits from the URDF effort limits.
    q_min, q_max : ndarray, shape (m,)
        [rad] joint position limits.
    """

    def __init__(self, urdf: str | Path | None = None, joint_names: Sequence[str] | None = None) -> None:
        path = Path(urdf) if urdf is not None else urdf_path()
        self.model = pin.buildModelFromUrdf(str(path))
        self.data = self.model.createData()
        self.joint_names = tuple(joint_names) if joint_names is not None else JOINT_NAMES
        m = len(self.joint_names)
        self.m = m
        idx_q = np.empty(m, dtype=int)
        idx_v = np.empty(m, dtype=int)
        for i, name in enumerate(self.joint_names):
            if not self.model.existJointName(name):
                raise ValueError(f"joint {name!r} is not in the URDF {path}")
            jid = self.model.getJointId(name)
            joint = self.model.joints[jid]
            if joint.nq != 1 or joint.nv != 1:
                raise ValueError(f"joint {name!r} is not a 1-DoF joint (nq={joint.nq}, nv={joint.nv})")
            idx_q[i] = joint.idx_q
            idx_v[i] = joint.idx_v
        if m != self.model.nv:
            raise ValueError(f"joint_names has {m} joints, the URDF has {self.model.nv} degrees of freedom")
        self._idx_q = idx_q
        self._idx_v = idx_v
        self.tau_max = np.asarray(self.model.effortLimit, dtype=float)[idx_v].copy()
        self.tau_min = -self.tau_max
        self.q_min = np.asarray(self.model.lowerPositionLimit, dtype=float)[idx_q].copy()
        self.q_max = np.asarray(self.model.upperPositionLimit, dtype=float)[idx_q].copy()
        self._q = pin.neutral(self.model)
        self._link_joint: dict[str, int] = {}
        self._support: dict[str, np.ndarray] = {}
        self._masks: dict[tuple[str, ...], np.ndarray] = {}
        #: pad -> (frame id of ``<pad>_pad``, link <- pad placement, homogeneous (4, 4))
        self._pads: dict[str, tuple[int, np.ndarray]] = {}

    # ------------------------------------------------------------------ helpers
    def link_joint(self, link: str) -> int:
        """Pinocchio id of the joint that moves ``link`` (ValueError if unknown)."""
        jid = self._link_joint.get(link)
        if jid is None:
            if not self.model.existFrame(link):
                raise ValueError(f"link {link!r} is not in the gripper URDF")
            jid = int(self.model.frames[self.model.getFrameId(link)].parentJoint)
            self._link_joint[link] = jid
        return jid

    def _load(self, q: np.ndarray, checked: bool = False) -> None:
        self._q[self._idx_q] = q if checked else self.check_q(q)
        # Forward kinematics + all joint Jacobians in one pass (world = palm frame).
        pin.computeJointJacobians(self.model, self.data, self._q)

    # ------------------------------------------------------------------ API
    def support_mask(self, link: str) -> np.ndarray:
        """Boolean mask, shape (m,), of the joints that move ``link`` (cached)."""
        mask = self._support.get(link)
        if mask is None:
            jid = self.link_joint(link)
            idx = [self.model.joints[j].idx_v for j in self.model.supports[jid] if j > 0]
            mask_v = np.zeros(self.model.nv, dtype=bool)
            mask_v[idx] = True
            mask = mask_v[self._idx_v]
            self._support[link] = mask
        return mask

    def point_jacobians(
        self, q: np.ndarray, links: Sequence[str], points: np.ndarray, checked: bool = False
    ) -> np.ndarray:
        """Linear Jacobians of points attached to links, palm axes.

        Parameters
        ----------
        q : array-like, shape (m,)
            [rad] joint positions, ``joint_names`` order.
        links : sequence of str, length n
            Link carrying each point.
        points : array-like, shape (n, 3)
            [m] points in the palm frame.
        checked : bool
            The caller already validated ``q`` (finite, shape (m,)) and ``points``.

        Returns
        -------
        ndarray, shape (n, 3, m)
            ``v_point = J_point @ qdot`` [m/s per rad/s], columns in ``joint_names`` order.
        """
        pts = np.asarray(points, dtype=float)
        n = len(links)
        if not checked and pts.shape != (n, 3):
            raise ValueError(f"points: expected shape ({n}, 3), got {pts.shape}")
        self._load(q, checked)
        # data.J: every joint's motion axis as a spatial velocity at the palm origin
        # (WORLD convention). The Jacobian of a point p of a link is, over the joints
        # that support the link, v_p = v_O + w x p = v_O - [p]x w.
        Jw = np.asarray(self.data.J)[:, self._idx_v]
        key = tuple(links)
        mask = self._masks.get(key)
        if mask is None:
            mask = np.array([self.support_mask(link) for link in links]).reshape(n, self.m)  # (n, m)
            self._masks[key] = mask
        lin, ang = Jw[:3], Jw[3:]
        out = lin - skew(pts) @ ang  # (n, 3, m)
        out *= mask[:, None, :]
        return out

    def frame_placement(self, q: np.ndarray, frame: str) -> tuple[np.ndarray, np.ndarray]:
        """(R palm<-frame shape (3, 3), origin [m] shape (3,)) of a URDF frame at ``q``."""
        if not self.model.existFrame(frame):
            raise ValueError(f"frame {frame!r} is not in the gripper URDF")
        self._q[self._idx_q] = self.check_q(q)
        pin.forwardKinematics(self.model, self.data, self._q)
        fid = self.model.getFrameId(frame)
        oMf = pin.updateFramePlacement(self.model, self.data, fid)
        return np.array(oMf.rotation), np.array(oMf.translation)

    def pad_contacts(self, q: np.ndarray, pads: Sequence[str]) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """Contacts at the centre of the given pads (test fixtures, benchmarks).

        Returns positions [m] shape (n, 3), inward unit normals shape (n, 3) (the pad
        frame z axis, which points into a grasped object) and the carrying links.
        """
        pos = np.empty((len(pads), 3))
        nrm = np.empty((len(pads), 3))
        for i, pad in enumerate(pads):
            R, p = self.frame_placement(q, f"{pad}_pad")
            pos[i] = p
            nrm[i] = R[:, 2]
        return pos, nrm, list(pads)

    def pad_frame(self, pad: str) -> tuple[int, np.ndarray]:
        """(frame id of ``<pad>_pad``, link <- pad placement (4, 4)); ValueError if unknown (cached)."""
        got = self._pads.get(pad)
        if got is None:
            fid = self.model.getFrameId(f"{pad}_pad")
            lid = self.model.getFrameId(pad)
            if fid >= self.model.nframes or lid >= self.model.nframes:
                raise ValueError(f"URDF has no frame {pad}_pad or link {pad}")
            lMp = (self.model.frames[lid].placement.inverse() * self.model.frames[fid].placement).homogeneous
            got = self._pads[pad] = (int(fid), np.array(lMp))
        return got

    def pad_placements(self, q: np.ndarray, pads: Sequence[str]) -> np.ndarray:
        """palm <- pad placements of ``pads`` at joint positions q [rad].

        Returns
        -------
        ndarray, shape (len(pads), 4, 4)
            Homogeneous transforms (rotation, translation [m]); a pad may repeat.
        """
        model, data = self.model, self.data
        self._q[self._idx_q] = self.check_q(q)
        pin.forwardKinematics(model, data, self._q)
        done: dict[str, np.ndarray] = {}
        for pad in pads:
            if pad not in done:
                done[pad] = pin.updateFramePlacement(model, data, self.pad_frame(pad)[0]).homogeneous
        return np.array([done[p] for p in pads]).reshape(len(pads), 4, 4)

    def pad_points_to_palm(
        self, q: np.ndarray, pads: Sequence[str], points: np.ndarray, normals: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Map pad-frame points and normals to the palm frame, and points to the link frame.

        Parameters
        ----------
        q : ndarray, shape (m,)
            [rad] Joint positions, ``joint_names`` order.
        pads : sequence of str, length k
            Pad of each point.
        points, normals : ndarray, shape (k, 3)
            [m] Points and unit normals in their pad frames ``<pad>_pad``.

        Returns
        -------
        palm_points, palm_normals, link_points : ndarray, shape (k, 3)
        """
        H = self.pad_placements(q, pads)
        L = np.array([self.pad_frame(p)[1] for p in pads]).reshape(len(pads), 4, 4)
        pp = np.einsum("kij,kj->ki", H[:, :3, :3], points) + H[:, :3, 3]
        nn = np.einsum("kij,kj->ki", H[:, :3, :3], normals)
        lp = np.einsum("kij,kj->ki", L[:, :3, :3], points) + L[:, :3, 3]
        return pp, nn, lp

    def check_q(self, q: np.ndarray) -> np.ndarray:
        """q as a float array of shape (m,); ValueError naming the bad shape or value."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.m,):
            raise ValueError(f"joint positions: expected shape ({self.m},), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ValueError(f"joint positions have non-finite values: {q.tolist()}")
        return q
