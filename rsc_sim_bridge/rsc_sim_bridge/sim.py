"""The simulator core API: :class:`Simulation` (one physics step at a time) and
:func:`run_trial` (a whole trial as numpy arrays). ROS-free.

World frame = palm frame (the palm is fixed at the origin, identity orientation).
Joint vectors are in JOINT_NAMES order (14), pad arrays in PAD_NAMES order (12).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rsc_description.hand import JOINT_NAMES, PAD_NAMES, default_hand
from rsc_sim_bridge.ground_truth import SLIP_SPEED_THRESHOLD, PhysicsState, TruePadContact
from rsc_sim_bridge.physics import HandPhysics
from rsc_sim_bridge.pze import PzeSynth
from rsc_sim_bridge.pzr import PzrSynth
from rsc_sim_bridge.scenarios import Scenario, load_scenario
from rsc_sim_bridge.upstream import FingerGrasp, GripReflex, ScriptedUpstream

N_JOINTS = len(JOINT_NAMES)
N_PADS = len(PAD_NAMES)


@dataclass
class StepOutput:
    """Everything one physics step produces (world frame, SI units).

    Attributes
    ----------
    t : float
        [s] simulation time of the state (end of the step).
    step : int
        Index of the step (0 for the first).
    q, qd, effort : ndarray, shape (14,)
        [rad], [rad/s], [N m] measured joint torque (motor-current proxy, with noise).
    tau_base, tau_applied : ndarray, shape (14,)
        [N m] upstream base torque and the torque actually applied (clamped, with ripple).
    command_used : bool
        True when ``tau_cmd`` was given (not tau_base).
    pze : ndarray, shape (samples_per_step, 12), float32
        [V] PzE samples of this step; sample s was taken at
        ``pze_first_index / pze_rate + s / pze_rate``.
    pze_first_index : int
    pze_rate : float
        [Hz]
    pzr : ndarray, shape (12, 8, 8), float32, or None
        [kPa] a PzR frame when one was read out at this step (stamp ``t``).
    object_position, object_velocity, object_angular_velocity : ndarray, shape (3,)
    object_orientation : ndarray, shape (4,)
        Quaternion x, y, z, w.
    traction_axis : ndarray, shape (3,)
    traction_command, traction_force : float
        [N] bench profile value and the force applied to the object along the axis.
    displacement : float
        [m] object travel along the traction axis since t = 0.
    contacts : list of TruePadContact
        Ground truth per pad touching the object.
    """

    t: float
    step: int
    q: np.ndarray
    qd: np.ndarray
    effort: np.ndarray
    tau_base: np.ndarray
    tau_applied: np.ndarray
    command_used: bool
    pze: np.ndarray
    pze_first_index: int
    pze_rate: float
    pzr: np.ndarray | None
    object_position: np.ndarray
    object_orientation: np.ndarray
    object_velocity: np.ndarray
    object_angular_velocity: np.ndarray
    traction_axis: np.ndarray
    traction_command: float
    traction_force: float
    displacement: float
    contacts: list[TruePadContact] = field(default_factory=list)

    @property
    def slipping(self) -> bool:
        """Any pad contact slipping (> 1 mm/s, DESIGN.md)."""
        return any(c.slipping for c in self.contacts)

    @property
    def pze_t0(self) -> float:
        """[s] time of PzE sample 0 of this step."""
        return self.pze_first_index / self.pze_rate

    def pad_array(self, what: str) -> np.ndarray:
        """Per-pad ground truth, shape (12,) or (12, 3): 'normal_force', 'slip_speed',
        'slipping', 'in_contact', 'position', 'normal', 'tangential_force', 'slip_velocity'."""
        vec = what in ("position", "normal", "tangential_force", "slip_velocity")
        out = (
            np.zeros((N_PADS, 3))
            if vec
            else np.zeros(N_PADS, dtype=bool if what in ("slipping", "in_contact") else float)
        )
        for c in self.contacts:
            out[c.pad] = True if what == "in_contact" else getattr(c, what)
        return out


def _profile(points: list, what: str) -> tuple[np.ndarray, np.ndarray]:
    if not points:
        return np.array([0.0]), np.array([0.0])
    arr = np.asarray(points, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{what}: expected a list of [t, value] pairs, got {points!r}")
    if np.any(np.diff(arr[:, 0]) < 0):
        raise ValueError(f"{what}: breakpoint times must be non-decreasing, got {arr[:, 0].tolist()}")
    return arr[:, 0], arr[:, 1]


def _interp(t: float, ts: np.ndarray, vs: np.ndarray) -> float:
    return float(np.interp(t, ts, vs))


class Simulation:
    """One bench trial: gripper, object, traction bench, upstream grasp, tactile synthesis.

    Parameters
    ----------
    scenario : str, Path or Scenario
        Shipped scenario name (see :func:`rsc_sim_bridge.scenarios.list_scenarios`), a
        YAML path, or an already loaded :class:`Scenario`.
    seed : int
        Seed of every random draw (trial parameters, noise). Same seed, same trial.
    gui : bool
        PyBullet GUI instead of DIRECT.
    time_step : float, optional
        [s] physics step (default: the scenario's, 1 ms).
    tactile : bool
        Synthesize PzE and PzR (False: ground truth only, faster).
    overrides : dict, optional
        Dotted scenario keys to override (``{"object.friction": 0.3}``).
    """

    def __init__(
        self,
        scenario: str | Path | Scenario,
        seed: int = 0,
        *,
        gui: bool = False,
        time_step: float | None = None,
        tactile: bool = True,
        overrides: dict[str, Any] | None = None,
    ) -> None:
        sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario, seed, overrides)
        cfg = sc.config  # validated and typed (rsc_sim_bridge.scenario_config); defaults applied
        self.scenario = sc
        self.seed = int(sc.seed)
        self.dt = float(time_step if time_step is not None else cfg.time_step)
        self.duration = cfg.duration
        self.hand = default_hand()
        self.tau_min, self.tau_max = self.hand.torque_limits()
        self.object_spec = cfg.object
        q0 = self._joint_vector(cfg.hand.q0, "hand.q0")
        self.physics = HandPhysics(
            self.object_spec,
            q0,
            self.dt,
            cfg.gravity,
            gui,
            cfg.solver_iterations,
            self.hand,
            self._pad_vector(cfg.hand.pad_friction, "hand.pad_friction"),
        )
        # Upstream grasp controller.
        kp = np.array(
            [2.0 if n.endswith(("_rot", "_j1")) else (1.0 if n.endswith("_j2") else 0.4) for n in JOINT_NAMES]
        )
        kd = np.array(
            [0.004 if n.endswith(("_rot", "_j1")) else (0.002 if n.endswith("_j2") else 0.001) for n in JOINT_NAMES]
        )
        kp = self._joint_vector(cfg.hand.kp, "hand.kp", kp)
        kd = self._joint_vector(cfg.hand.kd, "hand.kd", kd)
        g = cfg.grasp
        fingers = [FingerGrasp(f.finger, f.pad, f.target_force, dict(f.approach)) for f in g.fingers]
        posture = None
        if g.posture:
            posture = [(t, self._joint_vector(d, "grasp.posture", q0)) for t, d in g.posture]
            posture.insert(0, (0.0, q0.copy()))
            times = [t for t, _ in posture]
            if any(b < a for a, b in itertools.pairwise(times)):
                raise ValueError(f"grasp.posture: keyframe times must be non-decreasing, got {times}")
        self.upstream = ScriptedUpstream(
            q0,
            fingers,
            kp,
            kd,
            self.tau_min,
            self.tau_max,
            ramp_time=g.ramp_time,
            touch_force=g.touch_force,
            force_schedule=list(g.force_schedule) or None,
            q_targets=posture,
            approach_speed=g.approach_speed,
            open_windows=list(g.open),
        )
        # Emulated reactive grip (detector training data with closed-loop torque changes).
        self.reflex: GripReflex | None = None
        if g.reflex is not None:
            self.reflex = GripReflex(
                g.reflex, self.dt,
                np.random.default_rng(np.random.SeedSequence([self.seed, 0x4EF])),
            )
        # Fixture and bench.
        self.fixture_force = cfg.fixture.hold_force
        self.release_start = cfg.fixture.release_start
        self.release_end = cfg.fixture.release_end
        # Fixture phases (hold from, release start, release end): the first from t = 0,
        # more for a regrasp on the bench (``fixture.rehold``).
        self.fixture_phases = [(0.0, self.release_start, self.release_end), *cfg.fixture.rehold]
        axis = np.asarray(cfg.bench.axis, dtype=float)
        self.axis = axis / np.linalg.norm(axis)
        self._prof_t, self._prof_f = _profile([list(p) for p in cfg.bench.profile], "bench.profile")
        self.bench_damping = cfg.bench.damping
        self.bench_stroke = cfg.bench.stroke
        self.bench_end_stiffness = cfg.bench.end_stiffness
        # Actuation and measurement noise.
        self.rng = np.random.default_rng(np.random.SeedSequence([self.seed, 0xAC7]))
        self.torque_ripple = cfg.hand.torque_ripple  # [N m] rms
        self.effort_noise = cfg.hand.effort_noise  # [N m] rms
        # Tactile synthesis.
        self.tactile = bool(tactile)
        self.pze_params = cfg.pze
        self.pzr_params = cfg.pzr
        self.pze = PzeSynth(self.pze_params, self.dt, self.seed, self.tau_max)
        self.pzr = PzrSynth(self.pzr_params, self.hand.pad, self.object_spec.curvature_radius, self.seed)
        self.pzr_every = max(1, round(1.0 / (self.pzr_params.rate * self.dt)))
        self.k = 0
        self.bench_delay = 0.0  # [s] the bench protocol runs this much behind sim time
        self._state: PhysicsState = self.physics.read()
        self.start_position = self._state.object_position.copy()
        self.physics.hold_object(self.fixture_force)
        self.closed = False

    # ------------------------------------------------------------------ helpers
    @staticmethod
    def _joint_vector(d: dict, what: str, base: np.ndarray | None = None) -> np.ndarray:
        v = np.zeros(N_JOINTS) if base is None else np.array(base, dtype=float)
        for name, val in (d or {}).items():
            if name not in JOINT_NAMES:
                raise ValueError(f"{what}: unknown joint {name!r}; joints are {list(JOINT_NAMES)}")
            v[JOINT_NAMES.index(name)] = float(val)
        return v

    @staticmethod
    def _pad_vector(d: dict, what: str) -> np.ndarray:
        v = np.ones(N_PADS)
        for name, val in (d or {}).items():
            if name not in PAD_NAMES:
                raise ValueError(f"{what}: unknown pad {name!r}; pads are {list(PAD_NAMES)}")
            v[PAD_NAMES.index(name)] = float(val)
        return v

    @property
    def t(self) -> float:
        """[s] simulation time of the current state."""
        return self.k * self.dt

    @property
    def pze_samples_per_step(self) -> int:
        return self.pze.n

    @property
    def mu(self) -> np.ndarray:
        """Coulomb coefficient of each pad-object contact, shape (12,)."""
        return self.object_spec.friction * self.physics.pad_friction

    def bench_would_start(self) -> bool:
        """True if the next step would begin to release the fixture (the bench protocol)."""
        return self.t - self.bench_delay + 1e-12 >= self.release_start

    def hold_bench(self) -> None:
        """Hold the bench protocol one more step: the fixture keeps the object, the traction
        waits (a lab starts the traction motor once the hand is up)."""
        self.bench_delay += self.dt

    def traction_command(self, t: float) -> float:
        return _interp(t, self._prof_t, self._prof_f)

    def check_tau(self, tau_cmd: np.ndarray) -> np.ndarray:
        """Validate a torque command: shape (14,), finite; return it clamped to the limits."""
        tau = np.asarray(tau_cmd, dtype=float)
        if tau.shape != (N_JOINTS,):
            raise ValueError(f"tau_cmd must have shape ({N_JOINTS},) in JOINT_NAMES order, got {tau.shape}")
        if not np.all(np.isfinite(tau)):
            raise ValueError(f"tau_cmd must be finite, got {tau.tolist()}")
        return np.clip(tau, self.tau_min, self.tau_max)

    # ------------------------------------------------------------------ stepping
    def step(self, tau_cmd: np.ndarray | None = None, delta: np.ndarray | None = None) -> StepOutput:
        """Advance one physics step.

        Parameters
        ----------
        tau_cmd : ndarray, shape (14,), optional
            [N m] joint torques (JOINT_NAMES order) applied instead of tau_base.
        delta : ndarray, shape (14,), optional
            [N m] increment added to this step's tau_base (a hand that runs its upstream
            controller itself and adds an external torque). Excludes ``tau_cmd``.

        With neither, the scripted upstream's tau_base is applied. The torque is always
        clamped to the URDF effort limits.
        """
        if tau_cmd is not None and delta is not None:
            raise ValueError("give tau_cmd or delta, not both")
        if self.closed:
            raise RuntimeError("simulation is closed")
        ph, st, t0 = self.physics, self._state, self.t
        contacts = {PAD_NAMES[c.pad]: (c.position, c.normal, c.normal_force) for c in st.contacts}
        if self.reflex is not None:
            self.upstream.reflex_gain = self.reflex.step(t0, any(c.slipping for c in st.contacts))
        tau_base = self.upstream.update(t0, st.q, st.qd, contacts, ph.joint_frames)
        used = tau_cmd is not None or delta is not None
        if tau_cmd is not None:
            tau = self.check_tau(tau_cmd)
        elif delta is not None:
            d = np.asarray(delta, dtype=float)
            if d.shape != (N_JOINTS,):
                raise ValueError(f"delta must have shape ({N_JOINTS},) in JOINT_NAMES order, got {d.shape}")
            tau = self.check_tau(tau_base + d)
        else:
            tau = tau_base
        tau_applied = np.clip(tau + self.torque_ripple * self.rng.standard_normal(N_JOINTS), self.tau_min, self.tau_max)
        # Fixture: holds the object while the grasp closes, then lets go gradually. The
        # bench protocol (fixture and traction) runs on its own timeline, held back by
        # bench_delay while a live graph is awaited (hold_bench).
        tb = t0 - self.bench_delay
        for hold, r0, r1 in self.fixture_phases:
            if hold <= tb < r1:
                frac = 1.0 if tb < r0 else (r1 - tb) / max(r1 - r0, 1e-9)
                ph.hold_object(self.fixture_force * frac)
                break
        else:
            ph.release_object()
        # Traction bench: profile force minus the slide's viscous drag; end stop.
        f_cmd = self.traction_command(tb)
        v_ax = float(np.dot(st.object_velocity, self.axis))
        disp = float(np.dot(st.object_position - self.start_position, self.axis))
        f = f_cmd - self.bench_damping * v_ax
        if disp > self.bench_stroke:
            f = -self.bench_end_stiffness * (disp - self.bench_stroke) - 10 * self.bench_damping * v_ax
        ph.apply_object_force(f * self.axis)
        ph.step(tau_applied)
        new = ph.read()
        self._state = new
        k = self.k
        self.k += 1
        t1 = self.t
        fn = np.zeros(N_PADS)
        ftm = np.zeros(N_PADS)
        vs = np.zeros(N_PADS)
        for c in new.contacts:
            fn[c.pad] = c.normal_force
            ftm[c.pad] = float(np.sqrt(c.tangential_force @ c.tangential_force))
            vs[c.pad] = c.slip_speed
        if self.tactile:
            pze, first = self.pze.step(
                fn, ftm, vs, self.mu, new.qd, tau_applied, f, float(np.dot(new.object_velocity, self.axis))
            )
        else:
            pze, first = np.zeros((self.pze.n, N_PADS), dtype=np.float32), k * self.pze.n
        pzr = None
        if self.tactile and (self.k % self.pzr_every == 0):
            pzr = self._pzr_frame(t1, new)
        effort = tau_applied + self.effort_noise * self.rng.standard_normal(N_JOINTS)
        return StepOutput(
            t=t1,
            step=k,
            q=new.q,
            qd=new.qd,
            effort=effort,
            tau_base=tau_base,
            tau_applied=tau_applied,
            command_used=used,
            pze=pze,
            pze_first_index=first,
            pze_rate=self.pze_params.sample_rate,
            pzr=pzr,
            object_position=new.object_position,
            object_orientation=new.object_orientation,
            object_velocity=new.object_velocity,
            object_angular_velocity=new.object_angular_velocity,
            traction_axis=self.axis.copy(),
            traction_command=f_cmd,
            traction_force=f,
            displacement=float(np.dot(new.object_position - self.start_position, self.axis)),
            contacts=new.contacts,
        )

    def _pzr_frame(self, t: float, st: PhysicsState) -> np.ndarray:
        per_pad: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        pads = [c.pad for c in st.contacts]
        if pads:
            o, r = self.physics.pad_frames(pads)
            for c, oi, ri in zip(st.contacts, o, r, strict=True):
                local = (c.points - oi) @ ri  # world -> pad frame (R^T (p - o))
                u, s = self.hand.pad.surface_coords(local)
                per_pad[c.pad] = (u, s, c.point_forces)
        return self.pzr.frame(t, per_pad)

    def pad_surface_coords(self, pad: int, p_world: np.ndarray) -> tuple[float, float]:
        """Surface coordinates (u, s) [m] on pad ``pad`` of a world point (current pose)."""
        o, r = self.physics.pad_frames([pad])
        u, s = self.hand.pad.surface_coords((np.asarray(p_world) - o[0]) @ r[0])
        return float(u), float(s)

    def close(self) -> None:
        if not self.closed:
            self.physics.close()
            self.closed = True

    def __enter__(self) -> Simulation:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass
class TrialRecord:
    """A whole trial as arrays (N steps, S = N * samples_per_step PzE samples, M PzR frames).

    Attributes
    ----------
    t : (N,) [s]; q, qd, effort, tau_base, tau_applied : (N, 14)
    pze : (S, 12) float32 [V]; pze_t : (S,) [s] sample times
    pzr_t : (M,) [s]; pzr : (M, 12, 8, 8) float32 [kPa]
    object_position : (N, 3); object_orientation : (N, 4); object_velocity,
    object_angular_velocity : (N, 3)
    traction_command, traction_force, displacement : (N,)
    slipping : (N,) bool, any pad slipping
    pad_in_contact, pad_slipping : (N, 12) bool; pad_normal_force, pad_slip_speed : (N, 12)
    pad_position, pad_normal, pad_tangential_force, pad_slip_velocity : (N, 12, 3)
    scenario, seed, variables : the trial's identity and drawn parameters
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    effort: np.ndarray
    tau_base: np.ndarray
    tau_applied: np.ndarray
    pze: np.ndarray
    pze_t: np.ndarray
    pzr_t: np.ndarray
    pzr: np.ndarray
    object_position: np.ndarray
    object_orientation: np.ndarray
    object_velocity: np.ndarray
    object_angular_velocity: np.ndarray
    traction_command: np.ndarray
    traction_force: np.ndarray
    displacement: np.ndarray
    slipping: np.ndarray
    pad_in_contact: np.ndarray
    pad_slipping: np.ndarray
    pad_normal_force: np.ndarray
    pad_slip_speed: np.ndarray
    pad_position: np.ndarray
    pad_normal: np.ndarray
    pad_tangential_force: np.ndarray
    pad_slip_velocity: np.ndarray
    scenario: str
    seed: int
    variables: dict[str, float]

    def slip_onset(self, after: float = 0.0) -> float | None:
        """[s] first time >= ``after`` some pad slips (> 1 mm/s), or None."""
        idx = np.flatnonzero(self.slipping & (self.t >= after))
        return float(self.t[idx[0]]) if idx.size else None


Controller = Callable[[StepOutput], "np.ndarray | None"]


#: TrialRecord fields recorded per step, each from the StepOutput attribute of that name.
_STEP_COLUMNS = (
    "t", "q", "qd", "effort", "tau_base", "tau_applied", "object_position", "object_orientation",
    "object_velocity", "object_angular_velocity", "traction_command", "traction_force", "displacement", "slipping",
)


def run_trial(
    scenario: str | Path | Scenario,
    seed: int = 0,
    duration: float | None = None,
    controller: Controller | None = None,
    *,
    tactile: bool = True,
    overrides: dict[str, Any] | None = None,
    time_step: float | None = None,
) -> TrialRecord:
    """Run a whole trial and return its arrays.

    Parameters
    ----------
    scenario, seed, overrides, time_step, tactile
        As for :class:`Simulation`.
    duration : float, optional
        [s] simulated time (default: the scenario's duration).
    controller : callable, optional
        ``controller(out: StepOutput) -> tau_cmd (14,) or None``, called after each step;
        its answer is applied at the next step (one-step latency, as a real loop).
        None: tau_base throughout.
    """
    with Simulation(scenario, seed, tactile=tactile, overrides=overrides, time_step=time_step) as sim:
        n = round((duration if duration is not None else sim.duration) / sim.dt)
        if n <= 0:
            raise ValueError(f"duration must be > 0, got {duration!r}")
        # One list per TrialRecord field, filled from the StepOutput attribute of the same name.
        cols: dict[str, list] = {k: [] for k in _STEP_COLUMNS}
        pze: list[np.ndarray] = []
        pad: dict[str, list] = {
            k: []
            for k in (
                "in_contact",
                "slipping",
                "normal_force",
                "slip_speed",
                "position",
                "normal",
                "tangential_force",
                "slip_velocity",
            )
        }
        pzr_t: list[float] = []
        pzr: list[np.ndarray] = []
        tau_cmd = None
        for _ in range(n):
            out = sim.step(tau_cmd)
            for k, column in cols.items():
                column.append(getattr(out, k))
            pze.append(out.pze)
            for k in pad:
                pad[k].append(out.pad_array(k))
            if out.pzr is not None:
                pzr_t.append(out.t)
                pzr.append(out.pzr)
            tau_cmd = controller(out) if controller is not None else None
        spp = sim.pze.n
        fs = sim.pze_params.sample_rate
        slipping = cols.pop("slipping")
        return TrialRecord(
            **{k: np.array(v) for k, v in cols.items()},
            slipping=np.array(slipping, dtype=bool),
            pze=np.concatenate(pze, axis=0),
            pze_t=np.arange(n * spp) / fs,
            pzr_t=np.array(pzr_t),
            pzr=np.array(pzr, dtype=np.float32).reshape(-1, N_PADS, sim.hand.pad.rows, sim.hand.pad.cols),
            **{f"pad_{k}": np.array(v) for k, v in pad.items()},
            scenario=sim.scenario.name,
            seed=sim.seed,
            variables=dict(sim.scenario.variables),
        )


__all__ = ["SLIP_SPEED_THRESHOLD", "Simulation", "StepOutput", "TrialRecord", "run_trial"]
