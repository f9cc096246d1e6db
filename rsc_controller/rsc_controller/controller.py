"""Internal-force controller core (ROS-free): profile, intensity, torque command, watchdog.

tau_cmd = clip(tau_base + alpha * d, tau_min, tau_max), with the torque direction d
(torque per newton of intensity) given by the mode:

- ``internal_force`` (the method): d = J^T f0*, f0* the normalized QP profile in the
  controllable part of N(G); the commanded contact-force increment alpha f0* has
  G alpha f0* = 0.
- ``uniform`` (the parallel-jaw baseline): an equal closing-torque increase on the
  flexion joints of every contacting finger, from j1 up to the most distal contacting
  phalanx (u_j = 1 there, 0 elsewhere). It is scaled so that alpha is in newtons as in
  ``internal_force``: d = u / ||(J^T)^+ u||_2, i.e. alpha is the 2-norm of the
  minimum-norm contact-force increment that the torque increment produces.
- ``off``: tau_cmd = tau_base (clamped).

alpha comes from :class:`~rsc_controller.intensity.IntensityRegulator` and is capped at
the exact torque-margin value :func:`~rsc_controller.intensity.alpha_cap`; the final
clamp is a second line of defence.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from rsc_controller.intensity import IntensityParams, IntensityRegulator, alpha_cap
from rsc_controller.qp import ProfileQP, ProfileResult, QPStatus

MODES: tuple[str, ...] = ("internal_force", "uniform", "off")
_FLEX = re.compile(r"^f(\d+)_j(\d+)$")
_LINK = re.compile(r"^f(\d+)_(proximal|intermediate|distal)(_pad)?$")
_PHALANX = {"proximal": 1, "intermediate": 2, "distal": 3}


@dataclass
class GraspModelView:
    """The parts of a grasp model the controller uses (palm / contact frames, SI).

    Attributes
    ----------
    joint_names : tuple of str, length m
    links : list of str, length n
    G : ndarray, shape (6, 3n)
    J : ndarray, shape (3n, m)          [m/rad]
    V : ndarray, shape (3n, k)          controllable internal-force basis
    tau_min, tau_max : ndarray, shape (m,)   [N m]
    graspable, controllable : bool
    reason : str
    version : int                       contact-set version (QP re-init key)
    """

    joint_names: tuple[str, ...]
    links: list[str]
    G: np.ndarray
    J: np.ndarray
    V: np.ndarray
    tau_min: np.ndarray
    tau_max: np.ndarray
    graspable: bool
    controllable: bool
    reason: str = ""
    version: int = 0

    @property
    def n(self) -> int:
        return len(self.links)

    @property
    def m(self) -> int:
        return len(self.joint_names)

    def validate(self) -> None:
        n, m = self.n, self.m
        if self.J.shape != (3 * n, m):
            raise ValueError(f"grasp model J: expected shape ({3 * n}, {m}), got {self.J.shape}")
        if self.G.shape != (6, 3 * n):
            raise ValueError(f"grasp model G: expected shape (6, {3 * n}), got {self.G.shape}")
        if self.V.ndim != 2 or self.V.shape[0] != 3 * n:
            raise ValueError(f"grasp model V: expected shape ({3 * n}, k), got {self.V.shape}")
        if self.tau_min.shape != (m,) or self.tau_max.shape != (m,):
            raise ValueError(f"grasp model torque limits: expected shape ({m},)")
        if np.any(self.tau_min > self.tau_max):
            raise ValueError("grasp model torque limits: tau_min > tau_max")


@dataclass
class ControlOutput:
    """One control cycle."""

    mode: str
    tau_cmd: np.ndarray  # (m,) [N m], within limits
    delta_tau: np.ndarray  # (m,) [N m] alpha * d (before the final clamp)
    alpha: float  # [N]
    alpha_max: float  # [N]
    f0: np.ndarray  # (3n,) normalized profile (contact frames)
    slip: bool
    qp_status: QPStatus
    qp_solve_time_ms: float
    qp_iterations: int
    watchdog_active: bool
    watchdog_reason: str
    reason: str = ""  # why no reinforcement is possible ("" when it is)
    direction: np.ndarray = field(default_factory=lambda: np.zeros(0))  # d (m,) [N m / N]


def watchdog(now: float, slip_time: float | None, model_time: float | None, timeout: float) -> tuple[bool, str]:
    """Is an input stale at ``now``? Pure function of times [s].

    Parameters
    ----------
    now : float
        [s] current time (node clock).
    slip_time, model_time : float or None
        [s] when the last slip state / grasp model was received (None: never).
    timeout : float
        [s] age beyond which an input is stale.

    Returns
    -------
    (active, reason) ; reason is "" when inactive.
    """
    reasons = []
    if slip_time is None:
        reasons.append("no slip state received")
    elif now - slip_time > timeout:
        reasons.append(f"slip state is {(now - slip_time) * 1e3:.1f} ms old (timeout {timeout * 1e3:.1f} ms)")
    if model_time is None:
        reasons.append("no grasp model received")
    elif now - model_time > timeout:
        reasons.append(f"grasp model is {(now - model_time) * 1e3:.1f} ms old (timeout {timeout * 1e3:.1f} ms)")
    return (bool(reasons), "; ".join(reasons))


def uniform_torque(joint_names: Sequence[str], links: Sequence[str]) -> np.ndarray:
    """Unit closing torque u, shape (m,): 1 on the flexion joints of every contacting finger.

    For finger i, the joints f<i>_j1 .. f<i>_j<p> get 1, p the most distal contacting
    phalanx of that finger (1 proximal, 2 intermediate, 3 distal); joints beyond it
    cannot press on the object.
    """
    reach: dict[int, int] = {}
    for link in links:
        mt = _LINK.match(link)
        if mt is None:
            raise ValueError(f"link {link!r} is not a phalanx link f<i>_<proximal|intermediate|distal>")
        f, p = int(mt.group(1)), _PHALANX[mt.group(2)]
        reach[f] = max(reach.get(f, 0), p)
    u = np.zeros(len(joint_names))
    for j, name in enumerate(joint_names):
        mt = _FLEX.match(name)
        if mt is not None and int(mt.group(2)) <= reach.get(int(mt.group(1)), 0):
            u[j] = 1.0
    return u


def min_norm_forces(J: np.ndarray, delta_tau: np.ndarray) -> np.ndarray:
    """Minimum-norm contact forces df, shape (3n,), with J^T df closest to delta_tau.

    The model-level answer to "which contact-force increment does this torque increment
    produce" (rigid contacts; in hyperstatic grasps the true split also depends on
    compliance).
    """
    return np.linalg.lstsq(J.T, delta_tau, rcond=None)[0]


class InternalForceController:
    """Modes, profile, intensity and the clamped torque command.

    Parameters
    ----------
    mode : str
        One of MODES.
    intensity : IntensityParams, optional
    tau_min, tau_max : array-like, shape (m,)
        [N m] the hand's own torque limits (its description: URDF / parameters). Used
        before any grasp model is known; a model's limits only tighten them.
    qp : ProfileQP, optional
    joint_names : sequence of str, optional
        The hand's joints, in the order of ``tau_min`` / ``tau_max``. With them a model's
        joints are looked up by name (a joint the hand lacks refuses the model); without
        them a model must have the hand's joint count and order.
    """

    def __init__(
        self,
        mode: str,
        tau_min: np.ndarray,
        tau_max: np.ndarray,
        intensity: IntensityParams | None = None,
        qp: ProfileQP | None = None,
        joint_names: Sequence[str] | None = None,
    ) -> None:
        self.set_mode(mode)
        self.default_tau_min = np.asarray(tau_min, dtype=float)
        self.default_tau_max = np.asarray(tau_max, dtype=float)
        if self.default_tau_min.shape != self.default_tau_max.shape or self.default_tau_min.ndim != 1:
            raise ValueError(f"hand torque limits: shapes {self.default_tau_min.shape} / {self.default_tau_max.shape}")
        if np.any(self.default_tau_min > 0.0) or np.any(self.default_tau_max < 0.0):
            raise ValueError("hand torque limits must satisfy tau_min <= 0 <= tau_max")
        self.hand_joints = tuple(joint_names) if joint_names is not None else None
        if self.hand_joints is not None and len(self.hand_joints) != self.default_tau_min.size:
            raise ValueError(f"{len(self.hand_joints)} hand joint names for {self.default_tau_min.size} limits")
        self._hand_index = {n: i for i, n in enumerate(self.hand_joints or ())}
        self.regulator = IntensityRegulator(intensity)
        self.qp = qp or ProfileQP()
        self.model: GraspModelView | None = None
        self.profile: ProfileResult | None = None
        self._uniform: np.ndarray | None = None
        self._uniform_f: np.ndarray | None = None

    def set_mode(self, mode: str) -> None:
        if mode not in MODES:
            raise ValueError(f"mode {mode!r} is not one of {list(MODES)}")
        self.mode = mode

    @property
    def tau_limits(self) -> tuple[np.ndarray, np.ndarray]:
        if self.model is not None:
            return self.model.tau_min, self.model.tau_max
        return self.default_tau_min, self.default_tau_max

    def hand_limits(self, joint_names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """The hand's own limits [N m] for ``joint_names`` (ValueError naming a joint it lacks)."""
        if self.hand_joints is None:
            if len(joint_names) != self.default_tau_min.size:
                raise ValueError(f"grasp model has {len(joint_names)} joints, the hand {self.default_tau_min.size}")
            return self.default_tau_min, self.default_tau_max
        try:
            idx = [self._hand_index[n] for n in joint_names]
        except KeyError as exc:
            raise ValueError(f"grasp model joint {exc.args[0]!r} is not a joint of the hand "
                             f"({len(self.hand_joints)} joints: {', '.join(self.hand_joints)})") from None
        return self.default_tau_min[idx], self.default_tau_max[idx]

    def set_model(self, model: GraspModelView) -> ProfileResult:
        """Take a new grasp model; solve the profile QP (warm-started within a contact set).

        The model's torque limits only tighten the hand's own (``hand_limits``): a model
        that claims wider limits cannot make the controller command beyond the hand's.
        A model without contacts or joints is taken as not controllable.
        """
        model.validate()
        if len(set(model.joint_names)) != model.m:
            raise ValueError("grasp model joint_names has duplicates")
        lo, hi = self.hand_limits(model.joint_names)
        model = replace(model, tau_min=np.maximum(model.tau_min, lo), tau_max=np.minimum(model.tau_max, hi))
        self.model = model
        self._uniform = None
        self._uniform_f = None
        if model.n == 0 or model.m == 0:
            why = "grasp model has no contacts" if model.n == 0 else "grasp model has no joints"
            self.profile = ProfileResult(
                status=QPStatus.DEGENERATE, f0=np.zeros(3 * model.n), f0_raw=np.zeros(3 * model.n),
                lam=np.zeros(0), message=why,
            )
            self.qp.reset()
        elif not model.controllable or model.V.shape[1] == 0:
            why = model.reason or "grasp model is not controllable"
            self.profile = ProfileResult(
                status=QPStatus.DEGENERATE, f0=np.zeros(3 * model.n), f0_raw=np.zeros(3 * model.n),
                lam=np.zeros(0), message=why,
            )
            self.qp.reset()
        else:
            self.profile = self.qp.solve(model.V, model.J, model.tau_min, model.tau_max, key=model.version)
        return self.profile

    def clear_model(self) -> None:
        self.model = None
        self.profile = None
        self._uniform = None
        self._uniform_f = None
        self.qp.reset()

    def uniform_direction(self) -> tuple[np.ndarray, np.ndarray]:
        """(d (m,) [N m / N], normalized min-norm force increment (3n,)) of ``uniform``."""
        model = self.model
        if model is None or model.n == 0:
            m = len(self.default_tau_min)
            return np.zeros(m), np.zeros(0)
        if self._uniform is None:
            u = uniform_torque(model.joint_names, model.links)
            df = min_norm_forces(model.J, u)
            s = float(np.linalg.norm(df))
            if s > 1e-12:
                self._uniform, self._uniform_f = u / s, df / s
            else:
                self._uniform, self._uniform_f = np.zeros(model.m), np.zeros(3 * model.n)
        return self._uniform, self._uniform_f

    def direction(self) -> tuple[np.ndarray, np.ndarray, str]:
        """(torque direction d (m,), force profile (3n,), why d is zero or "")."""
        m = len(self.tau_limits[0])
        model = self.model
        if self.mode == "off":
            f = self.profile.f0 if self.profile is not None else np.zeros(0)
            return np.zeros(m), f, "mode off"
        if model is None:
            return np.zeros(m), np.zeros(0), "no grasp model"
        if self.mode == "uniform":
            if not model.graspable:
                return np.zeros(m), np.zeros(3 * model.n), model.reason or "not graspable"
            d, f = self.uniform_direction()
            return d, f, "" if np.any(d) else "no flexion joint can press on the contacts"
        prof = self.profile
        if prof is None or prof.status != QPStatus.SOLVED:
            why = prof.message if prof is not None else "profile not computed"
            return np.zeros(m), np.zeros(3 * model.n), why
        return model.J.T @ prof.f0, prof.f0, ""

    def step(
        self,
        t: float,
        slip: bool,
        confidence: float,
        slip_duration: float,
        tau_base: np.ndarray,
        stale: bool = False,
        watchdog_reason: str = "",
        advance: bool = True,
    ) -> ControlOutput:
        """One control cycle at time ``t`` [s].

        Parameters
        ----------
        t : float
            [s] cycle time.
        slip, confidence, slip_duration :
            Slip state of the cycle (flag, [0..1], [s]).
        tau_base : array-like, shape (m,)
            [N m] upstream torque, in the model's joint order.
        stale : bool
            Watchdog verdict: no growth; the reinforcement is held for ``stale_hold``,
            then decays (the regulator), along the last model's direction.
        advance : bool
            False re-evaluates the command with the current alpha (a new tau_base
            between slip states) without advancing the regulation.
        """
        lo, hi = self.tau_limits
        tb = np.asarray(tau_base, dtype=float)
        if tb.shape != lo.shape:
            raise ValueError(f"tau_base: expected shape {lo.shape}, got {tb.shape}")
        if not np.isfinite(tb).all():
            raise ValueError("tau_base has non-finite entries")
        d, f0, why = self.direction()
        amax = alpha_cap(tb, d, lo, hi) if np.any(d) else 0.0
        if self.mode == "off":
            self.regulator.reset()
            alpha = 0.0
        elif advance:
            alpha = self.regulator.step(t, slip, confidence, slip_duration, amax, stale=stale)
        else:
            alpha = min(self.regulator.alpha, amax, self.regulator.params.alpha_limit)
        # Stale inputs (a node down): the reinforcement is held, then decays slowly inside
        # the regulator (IntensityParams.stale_hold / stale_decay_rate): releasing it at
        # once would drop an object that was slipping a moment ago.
        applied = alpha
        dtau = applied * d
        tau_cmd = np.clip(tb + dtau, lo, hi)
        prof = self.profile
        return ControlOutput(
            mode=self.mode, tau_cmd=tau_cmd, delta_tau=dtau, alpha=applied,
            alpha_max=amax if math.isfinite(amax) else float("inf"), f0=f0, slip=bool(slip),
            qp_status=prof.status if prof is not None else QPStatus.NOT_RUN,
            qp_solve_time_ms=prof.solve_time_ms if prof is not None else 0.0,
            qp_iterations=prof.iterations if prof is not None else 0,
            watchdog_active=stale, watchdog_reason=watchdog_reason, reason=why, direction=d,
        )
