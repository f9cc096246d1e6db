"""Contact-centric grasp model (ROS-free): the modeler that turns a contact set and the
joint positions into G, J and the controllable internal-force basis V, with a verdict.

- Grasp matrix G (6 x 3n) and contact frames: :mod:`rsc_grasp_model.contacts`.
- Hand Jacobian J (3n x m): block i = R_i^T J_point,i(q), tau = J^T f_c
  (:class:`rsc_description.kinematics.HandKinematics`).
- V: orthonormal basis of the controllable part of N(G): the directions of N(G) that
  lie in N(J^T) (cannot be produced by joint torques) removed
  (:mod:`rsc_grasp_model.subspaces`, both routes).
"""
from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from rsc_common.config import setting, validate
from rsc_description.kinematics import HandKinematics
from rsc_grasp_model.contacts import contact_frames, grasp_matrix, validate_contacts
from rsc_grasp_model.subspaces import centroid_row_space, controllable_basis, null_space_basis


# ---------------------------------------------------------------------- result
@dataclass
class GraspModelResult:
    """Everything one update produces (palm frame, SI units).

    Attributes
    ----------
    positions : ndarray, shape (n, 3)   [m]
    frames : ndarray, shape (n, 3, 3)   contact frames, columns n, t1, t2
    G : ndarray, shape (6, 3n)          reference = mean contact position
    J : ndarray, shape (3n, m)          [m/rad], tau = J^T f_c (zeros when no joints)
    null_dim : int                      k = dim N(G) = 3n - rank G
    V : ndarray, shape (3n, kc)         basis of the controllable part of N(G)
    V_full : ndarray, shape (3n, k)     basis of N(G) (computed on first access)
    uncontrollable_dim : int            k - kc
    graspable, controllable : bool
    reason : str                        why not graspable / controllable, "" otherwise
    compute_time_ms : float             [ms] wall time of the update
    """

    pads: list[str]
    links: list[str]
    joint_names: tuple[str, ...]
    positions: np.ndarray
    frames: np.ndarray
    G: np.ndarray
    J: np.ndarray
    null_dim: int
    V: np.ndarray
    tau_min: np.ndarray
    tau_max: np.ndarray
    graspable: bool
    controllable: bool
    reason: str
    compute_time_ms: float = 0.0
    jacobian_singular_values: np.ndarray = field(default_factory=lambda: np.zeros(0))
    rank_tolerance: float = 1e-9
    _v_full: np.ndarray | None = field(default=None, repr=False)

    @property
    def V_full(self) -> np.ndarray:
        """Orthonormal basis of N(G), shape (3n, null_dim) (diagnostics; not used by the update)."""
        if self._v_full is None:
            self._v_full = null_space_basis(self.G, self.rank_tolerance)[0] if self.G.shape[1] else np.zeros((0, 0))
        return self._v_full

    @property
    def n(self) -> int:
        return len(self.pads)

    @property
    def k(self) -> int:
        return int(self.V.shape[1])

    @property
    def uncontrollable_dim(self) -> int:
        return int(self.null_dim - self.V.shape[1])


def degenerate_result(
    reason: str,
    joint_names: Sequence[str],
    tau_min: np.ndarray,
    tau_max: np.ndarray,
    pads: Sequence[str] = (),
    links: Sequence[str] = (),
) -> GraspModelResult:
    """A model that cannot be used (graspable = controllable = False) with its reason."""
    m = len(joint_names)
    return GraspModelResult(
        pads=list(pads), links=list(links), joint_names=tuple(joint_names),
        positions=np.zeros((0, 3)), frames=np.zeros((0, 3, 3)), G=np.zeros((6, 0)), J=np.zeros((0, m)),
        null_dim=0, V=np.zeros((0, 0)), tau_min=np.asarray(tau_min, float), tau_max=np.asarray(tau_max, float),
        graspable=False, controllable=False, reason=reason,
    )


# ---------------------------------------------------------------------- modeler
@dataclass(frozen=True)
class GraspModelConfig:
    """Tolerances of the grasp model (also the grasp_model node's parameters).

    ``collinear_tolerance``: three or more contacts whose RMS distance to their best-fit
    line is below it are collinear (refused: the moment about that line cannot be
    produced, no stable grasp). Two contacts are always on a line: the bidigital grasp of
    the paper, accepted (rank G = 5, the rotation about the contact line is left to
    torsional friction, which the hard-finger model ignores).
    """

    rank_tolerance: float = setting(1e-9, "Singular values of G below tol * max are treated as zero", unit="1",
                                    low=1e-15, high=1e-2)
    actuation_tolerance: float = setting(
        1e-6, "Internal directions with a singular value of J^T V below tol * ||J||_F are uncontrollable", unit="1",
        low=1e-12, high=1e-1)
    min_separation: float = setting(1e-3, "Contacts closer than this are the same point (refused)", unit="m",
                                    low=0.0, high=0.1)
    collinear_tolerance: float = setting(1e-4, "3+ contacts within this of one line are collinear (refused)", unit="m",
                                         low=0.0, high=0.1)

    def __post_init__(self) -> None:
        validate(self)


class GraspModeler:
    """Stateful grasp-model update: keeps each pad's last tangent so frames stay continuous.

    Parameters
    ----------
    kinematics : HandKinematics, optional
        Default: the gripper URDF of ``rsc_description``.
    config : GraspModelConfig, optional
        Tolerances (rank of G, controllable part, coincident and collinear contacts).
    """

    def __init__(self, kinematics: HandKinematics | None = None, config: GraspModelConfig | None = None) -> None:
        self.kin = kinematics if kinematics is not None else HandKinematics()
        self.config = config if config is not None else GraspModelConfig()
        self._last_t1: dict[str, np.ndarray] = {}
        self._last_key: tuple[str, ...] | None = None
        self._last_refs = np.zeros((0, 3))
        self._checked_links: tuple[str, ...] | None = None

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.kin.joint_names

    def reset(self) -> None:
        """Forget the tangents of previous updates."""
        self._last_t1.clear()
        self._last_key = None

    def refuse(self, reason: str, pads: Sequence[str] = (), links: Sequence[str] = ()) -> GraspModelResult:
        return degenerate_result(reason, self.kin.joint_names, self.kin.tau_min, self.kin.tau_max, pads, links)

    def geometry_problem(self, positions: np.ndarray) -> str:
        """Why these contact positions cannot be a grasp, or "" (positions validated)."""
        n = positions.shape[0]
        if n < 2:
            return f"{n} contact(s): a grasp needs at least 2 contacts"
        diff = positions[:, None, :] - positions[None, :, :]
        d2 = np.einsum("ijk,ijk->ij", diff, diff)
        np.fill_diagonal(d2, np.inf)
        flat = int(np.argmin(d2))
        if d2.flat[flat] < self.config.min_separation**2:
            a, b = divmod(flat, n)
            return (
                f"contacts {a} and {b} coincide ({np.sqrt(d2[a, b]) * 1e3:.3g} mm apart "
                f"< {self.config.min_separation * 1e3:.3g} mm)"
            )
        return ""

    def update(
        self,
        positions: np.ndarray,
        normals: np.ndarray,
        links: Sequence[str],
        q: np.ndarray | None,
        pads: Sequence[str] | None = None,
    ) -> GraspModelResult:
        """Grasp model of one contact set.

        Parameters
        ----------
        positions : array-like, shape (n, 3)
            [m] contact points, palm frame.
        normals : array-like, shape (n, 3)
            Unit normals into the object, palm frame.
        links : sequence of str, length n
            URDF link carrying each contact (e.g. ``"f1_distal"``).
        q : array-like, shape (m,), or None
            [rad] joint positions in ``joint_names`` order; None when unknown (then J is
            zero and the model is not controllable).
        pads : sequence of str, optional
            Pad names (keys of the tangent memory); default ``links``.

        Returns
        -------
        GraspModelResult
            A degenerate geometry (fewer than 2 contacts, coincident or collinear
            contacts, trivial N(G)) gives graspable = False and the reason.

        Raises
        ------
        ValueError
            Bad shapes, non-finite values, unit errors, unknown links.
        """
        t0 = time.perf_counter()
        p, nr = validate_contacts(positions, normals)
        n = p.shape[0]
        links = list(links)
        pads = list(pads) if pads is not None else links
        if len(links) != n or len(pads) != n:
            raise ValueError(f"{n} contacts but {len(links)} links and {len(pads)} pad names")
        if q is not None:
            q = np.asarray(q, dtype=float)
            if q.shape != (self.kin.m,):
                raise ValueError(f"joint positions: expected shape ({self.kin.m},), got {q.shape}")
            if not math.isfinite(q.sum()):
                raise ValueError(f"joint positions are not finite: {q.tolist()}")
        links_key = tuple(links)
        if links_key != self._checked_links:
            for link in links:
                self.kin.link_joint(link)  # ValueError for an unknown link
            self._checked_links = links_key
        problem = self.geometry_problem(p)
        if problem:
            out = self.refuse(problem, pads, links)
            out.compute_time_ms = (time.perf_counter() - t0) * 1e3
            return out

        key = tuple(pads)
        if key == self._last_key:
            refs = self._last_refs
        else:
            # The contact set changed: file the tangents of the previous one by pad, then
            # gather this set's references (NaN for pads never seen).
            if self._last_key is not None:
                self._last_t1.update(zip(self._last_key, self._last_refs, strict=True))
            nan3 = np.full(3, np.nan)
            refs = np.array([self._last_t1.get(pad, nan3) for pad in pads]).reshape(n, 3)
        R = contact_frames(nr, refs)
        self._last_key, self._last_refs = key, R[:, :, 1].copy()
        G = grasp_matrix(p, R)
        Q, rank, rms_line = centroid_row_space(G, self.config.rank_tolerance)
        if n >= 3 and rms_line < self.config.collinear_tolerance:
            out = self.refuse(
                f"the {n} contacts are collinear (RMS distance to one line {rms_line * 1e3:.3g} mm < "
                f"{self.config.collinear_tolerance * 1e3:.3g} mm): the moment about that line cannot be produced",
                pads, links,
            )
            out.compute_time_ms = (time.perf_counter() - t0) * 1e3
            return out
        null_dim = 3 * n - rank
        m = self.kin.m
        if q is not None:
            Jp = self.kin.point_jacobians(q, links, p, checked=True)  # (n, 3, m), palm axes
            J = np.matmul(R.transpose(0, 2, 1), Jp).reshape(3 * n, m)
        else:
            J = np.zeros((3 * n, m))
        reason = ""
        sigma = np.zeros(0)
        if null_dim == 0:
            graspable = False
            reason = "N(G) is trivial: no internal force exists for these contacts"
            V = np.zeros((3 * n, 0))
        else:
            graspable = True
            if q is None:
                V = np.zeros((3 * n, 0))
                reason = "no joint positions yet: J unknown, no internal force is controllable"
            else:
                V, sigma = controllable_basis(Q, J, self.config.actuation_tolerance)
                if V.shape[1] == 0:
                    reason = (
                        f"all {null_dim} internal-force directions lie in N(J^T): "
                        "none can be produced by the joints (regrasp)"
                    )
        controllable = graspable and V.shape[1] > 0
        return GraspModelResult(
            pads=pads, links=links, joint_names=self.kin.joint_names, positions=p, frames=R, G=G, J=J,
            null_dim=null_dim, V=V, tau_min=self.kin.tau_min, tau_max=self.kin.tau_max,
            graspable=graspable, controllable=controllable, reason=reason,
            compute_time_ms=(time.perf_counter() - t0) * 1e3, jacobian_singular_values=sigma,
            rank_tolerance=self.config.rank_tolerance,
        )
