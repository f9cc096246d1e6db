"""Scripted upstream grasp controller: the hand's own grasp routine that RSC sits on.

It closes the chosen fingers until their designated pad touches the object, squeezes to
a target normal force with the statically consistent torque tau = J_c^T n F (hard-finger
contact, the pad pushing along the contact normal), then holds that torque. Joints that
do not carry the grasp are held at their posture by a PD law. The result is
``tau_base`` (published on ``hand/torque_base``). A normal-force schedule (the paper's
controlled trials) rescales the held torque over time.

ROS-free; all vectors in JOINT_NAMES order, torques [N m], forces [N].
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from rsc_description.hand import JOINT_NAMES, PAD_NAMES

_J = {n: i for i, n in enumerate(JOINT_NAMES)}


def finger_joints(finger: int) -> list[int]:
    """Indices (JOINT_NAMES order) of finger ``finger``'s joints, proximal first (rot first)."""
    return [i for i, n in enumerate(JOINT_NAMES) if n.startswith(f"f{finger}_")]


def chain_joints(pad: str) -> list[int]:
    """Joints whose motion moves pad ``pad`` (the rot joint and flexions up to its phalanx)."""
    finger = int(pad[1])
    k = ("proximal", "intermediate", "distal").index(pad.split("_", 1)[1]) + 1
    return [i for i in finger_joints(finger) if JOINT_NAMES[i].endswith("_rot") or int(JOINT_NAMES[i][-1]) <= k]


@dataclass
class FingerGrasp:
    """One grasping finger: its pad, force target and approach torques."""

    finger: int
    pad: str
    target_force: float  # [N]
    approach: dict[str, float]  # joint name -> closing torque [N m] before contact
    phase: str = "approach"
    force: float = 0.0  # [N] commanded normal force
    unit_tau: np.ndarray = field(default_factory=lambda: np.zeros(len(JOINT_NAMES)))
    held: np.ndarray | None = None
    t_touch: float = -1.0


class ScriptedUpstream:
    """The upstream grasp controller.

    Parameters
    ----------
    q_hold : ndarray, shape (14,)
        [rad] posture held by the PD law on joints that do not carry a grasp force.
    fingers : list of FingerGrasp
    kp, kd : ndarray, shape (14,)
        PD gains [N m/rad], [N m s/rad].
    ramp_time : float
        [s] squeeze duration from touch to the target force.
    touch_force : float
        [N] normal force that ends the approach.
    force_schedule : list of (t [s], scale [1]), optional
        Piecewise-linear multiplier of every held grasp torque (1 = the target force).
    q_targets : list of (t [s], q (14,)), optional
        Posture keyframes of the PD-held joints (linear in between).
    approach_speed : float
        [rad/s] closing speed of the approach joints (velocity-limited, so contacts
        make gently: the pad hits at a few mm/s).
    approach_gain : float
        [N m s/rad] velocity gain of the approach (torque capped by the finger's
        approach torques).
    open_windows : list of (t_open, t_close), optional
        [s] intervals during which the grasping fingers let go (PD back to their
        posture); after each the approach starts again (regrasp).
    tau_min, tau_max : ndarray, shape (14,)
        [N m] limits; tau_base is clamped to them.
    """

    def __init__(
        self,
        q_hold: np.ndarray,
        fingers: list[FingerGrasp],
        kp: np.ndarray,
        kd: np.ndarray,
        tau_min: np.ndarray,
        tau_max: np.ndarray,
        ramp_time: float = 0.15,
        touch_force: float = 0.05,
        force_schedule: list[tuple[float, float]] | None = None,
        q_targets: list[tuple[float, np.ndarray]] | None = None,
        approach_speed: float = 0.15,
        approach_gain: float = 0.2,
        open_windows: list[tuple[float, float]] | None = None,
    ) -> None:
        self.q_hold = np.asarray(q_hold, dtype=float).copy()
        self.fingers = fingers
        self.kp, self.kd = np.asarray(kp, float), np.asarray(kd, float)
        self.tau_min, self.tau_max = np.asarray(tau_min, float), np.asarray(tau_max, float)
        self.ramp_time = float(ramp_time)
        self.touch_force = float(touch_force)
        sched = force_schedule or [(0.0, 1.0)]
        self._st = np.array([s[0] for s in sched], dtype=float)
        self._sv = np.array([s[1] for s in sched], dtype=float)
        # Optional posture trajectory of the PD-held joints (manipulation scenario).
        self._qt = q_targets
        if q_targets:
            self._qt_t = np.array([a for a, _ in q_targets], dtype=float)
            self._qt_q = np.array([b for _, b in q_targets], dtype=float)
        self.approach_speed = float(approach_speed)
        self.approach_gain = float(approach_gain)
        self.open_windows = [(float(a), float(b)) for a, b in (open_windows or [])]
        self.reflex_gain = 1.0  # multiplier of the held grasp torques set by a GripReflex
        self._chain: list[list[int]] = []
        self._rot: list[list[int]] = []
        for fg in fingers:
            if fg.pad not in PAD_NAMES:
                raise ValueError(f"unknown grasp pad {fg.pad!r}")
            chain = chain_joints(fg.pad)
            self._chain.append(chain)
            self._rot.append([j for j in chain if JOINT_NAMES[j].endswith("_rot")])

    def scale(self, t: float) -> float:
        return float(np.interp(t, self._st, self._sv))

    def posture(self, t: float) -> np.ndarray:
        if not self._qt:
            return self.q_hold
        ts = self._qt_t
        i = int(np.searchsorted(ts, t, side="right"))
        if i <= 0:
            return self._qt_q[0]
        if i >= len(ts):
            return self._qt_q[-1]
        w = (t - ts[i - 1]) / max(ts[i] - ts[i - 1], 1e-12)
        return self._qt_q[i - 1] + w * (self._qt_q[i] - self._qt_q[i - 1])

    @property
    def all_holding(self) -> bool:
        return all(f.phase == "hold" for f in self.fingers)

    def update(
        self,
        t: float,
        q: np.ndarray,
        qd: np.ndarray,
        contacts: dict[str, tuple[np.ndarray, np.ndarray, float]],
        joint_frames,
    ) -> np.ndarray:
        """tau_base [N m] for time ``t``.

        Parameters
        ----------
        contacts : dict pad name -> (position (3,), inward normal (3,), normal force [N])
        joint_frames : callable returning (origins (14, 3), axes (14, 3)); called only
            while a finger squeezes.
        """
        qref = self.posture(t)
        tau = self.kp * (qref - q) - self.kd * qd
        frames = None
        opening = any(a <= t < b for a, b in self.open_windows)
        for fg, chain, rot in zip(self.fingers, self._chain, self._rot, strict=True):
            c = contacts.get(fg.pad)
            if opening:
                fg.phase = "open"
                continue
            if fg.phase == "open":
                fg.phase = "approach"
            if fg.phase == "approach":
                if c is not None and c[2] >= self.touch_force:
                    fg.phase, fg.t_touch, fg.force = "squeeze", t, float(c[2])
                else:
                    for name, v in fg.approach.items():
                        j = _J[name]
                        tau[j] = np.clip(self.approach_gain * (self.approach_speed - qd[j]), -abs(v), abs(v))
                    continue
            if fg.phase == "squeeze":
                if c is not None:
                    if frames is None:
                        frames = joint_frames()
                    o, a = frames
                    p, n, _ = c
                    u = np.zeros(len(JOINT_NAMES))
                    u[chain] = np.einsum(
                        "ij,ij->i", np.cross(a[chain], p - o[chain]), np.broadcast_to(n, (len(chain), 3))
                    )
                    fg.unit_tau = u
                frac = min(1.0, (t - fg.t_touch) / self.ramp_time) if self.ramp_time > 0 else 1.0
                fg.force = self.touch_force + frac * (fg.target_force - self.touch_force)
                if frac >= 1.0:
                    fg.phase = "hold"
                    fg.held = fg.unit_tau * fg.target_force
            mask = np.zeros(len(JOINT_NAMES), dtype=bool)
            mask[chain] = fg.unit_tau[chain] != 0
            # The rot joint is position-held (its static torque is only what friction needs).
            mask[rot] = False
            if fg.phase == "hold":
                grasp = fg.held * (self.scale(t) * self.reflex_gain)
            else:
                grasp = fg.unit_tau * fg.force
            tau[mask] = grasp[mask]
        return np.clip(tau, self.tau_min, self.tau_max)


@dataclass
class ReflexParams:
    """An emulated reactive grip (scenario key ``grasp.reflex``), for detector training.

    It reproduces the torque signature of a closed loop on top of the scripted grasp:
    ``delay`` after the true slip flag rises, the held grasp torques grow by ``rate``
    (multiplier per second) while it stays up, up to ``1 + limit``; after it falls they
    are held ``hold`` and then decay at ``decay``. Spontaneous triggers (a detector's
    false alarms) arrive at ``false_rate`` per second and last ``false_duration``.
    """

    delay: float = 0.008  # [s]
    rate: float = 10.0  # [1/s]
    limit: float = 2.0  # [1]
    hold: float = 0.2  # [s]
    decay: float = 2.0  # [1/s]
    false_rate: float = 0.0  # [1/s]
    false_duration: tuple[float, float] = (0.005, 0.04)  # [s] uniform range

    @classmethod
    def from_dict(cls, d: dict) -> ReflexParams:
        known = {f for f in cls.__dataclass_fields__}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"grasp.reflex: unknown keys {unknown}; known: {sorted(known)}")
        p = cls(**{k: tuple(float(x) for x in v) if k == "false_duration" else float(v) for k, v in d.items()})
        for name in ("delay", "rate", "limit", "hold", "decay", "false_rate"):
            v = getattr(p, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"grasp.reflex.{name} must be a finite number >= 0, got {v!r}")
        lo, hi = p.false_duration
        if not (0 <= lo <= hi):
            raise ValueError(f"grasp.reflex.false_duration must be [low, high] with 0 <= low <= high, got {p.false_duration}")
        return p


class GripReflex:
    """State of a :class:`ReflexParams` reflex; :meth:`step` once per physics step."""

    def __init__(self, params: ReflexParams, dt: float, rng: np.random.Generator) -> None:
        self.p = params
        self.dt = float(dt)
        self.rng = rng
        self.level = 0.0
        # The true slip flags of the last delay + 1 steps: [0] is the one seen now.
        n = round(params.delay / dt) + 1
        self._history: deque[bool] = deque([False] * n, maxlen=n)
        self._false_until = -1.0
        self._last_on = -np.inf

    def step(self, t: float, slipping: bool) -> float:
        """Advance to ``t`` [s] given the true slip flag of this step; return the gain (>= 1)."""
        p = self.p
        self._history.append(bool(slipping))
        seen = self._history[0]
        if p.false_rate > 0 and t >= self._false_until and self.rng.random() < p.false_rate * self.dt:
            self._false_until = t + float(self.rng.uniform(*p.false_duration))
        on = seen or t < self._false_until
        if on:
            self.level = min(self.level + p.rate * self.dt, p.limit)
            self._last_on = t
        elif t - self._last_on > p.hold:
            self.level = max(self.level - p.decay * self.dt, 0.0)
        return 1.0 + self.level
