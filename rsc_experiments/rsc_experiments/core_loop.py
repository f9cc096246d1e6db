"""The oracle closed loop: the method's cores in one process, without ROS.

The simulator core (:class:`rsc_sim_bridge.sim.Simulation`), the grasp-model core
(:class:`rsc_grasp_model.model.GraspModeler`) and the controller core
(:class:`rsc_controller.controller.InternalForceController`) run in lockstep, fed with
what a perfect perception would give them: the simulator's true contacts (position,
normal) and its true slip flag, delayed by ``detection_delay``. Torques are applied one
physics step after the control cycle that computed them, as in the graph.

What this is for:

- the upper bound of the control method, separate from detection and contact
  estimation (if a scenario is not arrested here, the controller or the physics is at
  fault, not the detector);
- a fast, bit-for-bit deterministic regression check of the controller against the
  physics (about one second of wall time per two-second trial instead of ~20 s for the
  graph).

It is not the product's measurement: ``rsc experiment`` runs the graph (every node its
own process, real DDS) for that; ``rsc experiment NAME --loop oracle`` runs this one.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from rsc_controller.controller import GraspModelView, InternalForceController
from rsc_controller.intensity import IntensityParams
from rsc_controller.qp import QPStatus
from rsc_description import JOINT_NAMES, PAD_NAMES
from rsc_experiments.metrics import SCORE_START, TrialTrace, object_motion, reaction_index, trial_metrics, truth_onset
from rsc_grasp_model.model import GraspModeler, GraspModelResult

#: Configurations the oracle loop runs (the paper prototype's chunked delivery is graph-only).
ORACLE_CONFIGS = {"integrated": "internal_force", "uniform": "uniform", "off": "off"}


@dataclass
class OracleConfig:
    """Parameters of the oracle loop (units in brackets).

    Attributes
    ----------
    mode : str
        Controller mode (internal_force, uniform, off).
    detection_delay : float
        [s] the true slip flag reaches the controller this late (the graph's median
        detection delay is ~5 ms).
    period : float
        [s] control period (the graph's lockstep sync period).
    min_normal_force : float
        [N] true contacts below this are not reported (the estimator's PzR threshold).
    contacts : str
        ``truth``: the simulator's contacts every control cycle; ``pzr``: the contact
        estimator core on the synthesized PzR frames (100 Hz), as the graph does.
    command_delay : float
        [s] extra time before a command reaches the hand (transport in the graph).
    command_mode : str
        ``add``: the hand applies its own fresh tau_base + the command's increment (the
        graph's default, sim_bridge ``command_mode``); ``replace``: the command's torque
        as is.
    intensity : IntensityParams
        Alpha regulation (the controller node's defaults).
    """

    mode: str = "internal_force"
    detection_delay: float = 0.006
    period: float = 0.002
    min_normal_force: float = 0.2
    contacts: str = "truth"
    command_delay: float = 0.0
    command_mode: str = "add"
    intensity: IntensityParams = field(default_factory=IntensityParams)

    def validate(self, dt: float) -> None:
        if not (self.detection_delay >= 0.0 and np.isfinite(self.detection_delay)):
            raise ValueError(f"detection_delay must be a finite number >= 0 [s], got {self.detection_delay!r}")
        if not (self.period >= dt and np.isfinite(self.period)):
            raise ValueError(f"period must be at least the physics step ({dt} s), got {self.period!r}")
        if not (self.min_normal_force >= 0.0):
            raise ValueError(f"min_normal_force must be >= 0 [N], got {self.min_normal_force!r}")
        if self.command_mode not in ("add", "replace"):
            raise ValueError(f"command_mode must be 'add' or 'replace', got {self.command_mode!r}")
        if not (self.command_delay >= 0.0 and np.isfinite(self.command_delay)):
            raise ValueError(f"command_delay must be a finite number >= 0 [s], got {self.command_delay!r}")
        if self.contacts not in ("truth", "pzr"):
            raise ValueError(f"contacts must be 'truth' or 'pzr', got {self.contacts!r}")
        self.intensity.validate()


@dataclass
class OracleTrial:
    scenario: str
    seed: int
    mode: str
    metrics: dict[str, Any]
    trace: TrialTrace
    series: dict[str, np.ndarray]
    wall_s: float
    qp_failures: int  # profile solves that did not give a usable direction (contacts present)
    hops_ms: dict[str, list[float]] = field(default_factory=dict)  # no transport in process
    compute_ms: dict[str, list[float]] = field(default_factory=dict)


def model_view(r: GraspModelResult, version: int) -> GraspModelView:
    """The controller's view of a grasp-model result, as the GraspModel message carries it
    (a refused contact set travels without contacts)."""
    if r.positions.shape[0] == 0:
        m = len(r.joint_names)
        return GraspModelView(r.joint_names, [], np.zeros((6, 0)), np.zeros((0, m)), np.zeros((0, 0)), r.tau_min,
                              r.tau_max, False, False, r.reason, version)
    return GraspModelView(r.joint_names, r.links, r.G, r.J, r.V, r.tau_min, r.tau_max, r.graspable, r.controllable,
                          r.reason, version)


def run_oracle_trial(scenario: str, seed: int = 0, config: OracleConfig | None = None,
                     overrides: dict[str, Any] | None = None) -> OracleTrial:
    """One trial of the oracle loop; metrics as :func:`rsc_experiments.metrics.trial_metrics`."""
    from rsc_sim_bridge.sim import Simulation

    cfg = config or OracleConfig()
    t_wall = time.monotonic()
    estimator = None
    if cfg.contacts == "pzr":
        from rsc_sensing.contact_estimation import ContactEstimator

        estimator = ContactEstimator()
    with Simulation(scenario, seed, tactile=estimator is not None, overrides=overrides) as sim:
        cfg.validate(sim.dt)
        every = max(1, round(cfg.period / sim.dt))
        delay_steps = round(cfg.detection_delay / sim.dt)
        modeler = GraspModeler()
        ctrl = InternalForceController(cfg.mode, sim.tau_min, sim.tau_max, cfg.intensity, joint_names=JOINT_NAMES)
        axis = sim.axis
        T = round(sim.duration / sim.dt)
        t = np.zeros(T)
        slipping = np.zeros(T, bool)
        disp = np.zeros(T)
        speed = np.zeros(T)
        pos = np.zeros((T, 3))
        quat = np.zeros((T, 4))
        normals = np.zeros((T, len(PAD_NAMES)))
        traction = np.zeros(T)
        net = np.zeros((T, 3))
        cycle_t: list[float] = []  # control cycles: their time, slip flag, alpha
        slip_flag: list[bool] = []
        alpha: list[float] = []
        command: tuple[np.ndarray, np.ndarray] | None = None  # (tau_cmd, its increment over tau_base)
        active: list[bool] = []
        violation = 0.0
        qp_failures = 0
        key: tuple[str, ...] | None = None
        contact_set: tuple[list, list, list, list] | None = None
        pending: deque = deque()
        cmd_delay_steps = round(cfg.command_delay / sim.dt)
        version = 0
        for k in range(T):
            while pending and pending[0][0] <= k:
                command = pending.popleft()[1]
            if command is None:
                out = sim.step()
            elif cfg.command_mode == "add":
                out = sim.step(delta=command[1])
            else:
                out = sim.step(command[0])
            t[k], slipping[k], disp[k] = out.t, out.slipping, out.displacement
            speed[k] = float(np.dot(out.object_velocity, axis))
            pos[k], quat[k], traction[k] = out.object_position, out.object_orientation, out.traction_force
            for c in out.contacts:
                normals[k, c.pad] += c.normal_force
                net[k] += c.normal_force * c.normal + c.tangential_force
            if estimator is not None and out.pzr is not None:
                est = estimator.update({name: out.pzr[i] for i, name in enumerate(PAD_NAMES)}, out.q, out.t)
                contact_set = ([c.position for c in est], [c.normal for c in est], [c.link or c.pad_name for c in est],
                               [c.pad_name for c in est])
            if (k + 1) % every:
                continue
            if estimator is None:
                cs = [c for c in out.contacts if c.normal_force >= cfg.min_normal_force]
                contact_set = ([c.position for c in cs], [c.normal for c in cs], [PAD_NAMES[c.pad] for c in cs],
                               [PAD_NAMES[c.pad] for c in cs])
            if contact_set is not None:
                pos_c, nrm_c, links, pads = contact_set
                if len(pads) >= 2:
                    if tuple(pads) != key:
                        key, version = tuple(pads), version + 1
                    r = modeler.update(np.array(pos_c), np.array(nrm_c), links, out.q, pads)
                    prof = ctrl.set_model(model_view(r, version))
                    qp_failures += int(r.controllable and prof.status != QPStatus.SOLVED)
                else:
                    ctrl.clear_model()
            j = k - delay_steps
            # Truth counts from the scoring start on (the fingers close on a fixture-held
            # object before; contact making is not a grasp slip), as in the metrics.
            flag = bool(slipping[j]) and t[j] >= SCORE_START if j >= 0 else False
            co = ctrl.step(out.t, flag, 1.0, 0.0, out.tau_base)
            lo, hi = sim.tau_min, sim.tau_max
            violation = max(violation, float(np.max(np.maximum(co.tau_cmd - hi, lo - co.tau_cmd))), 0.0)
            cycle_t.append(out.t)
            slip_flag.append(flag)
            alpha.append(co.alpha)
            active.append(bool(co.alpha > 0.0 and np.any(co.delta_tau != 0.0)))
            pending.append((k + 1 + cmd_delay_steps, (co.tau_cmd, co.tau_cmd - out.tau_base)))
    # The reacting cycle (as the graph's collector picks it); its command acts during the
    # physics step after the cycle (+ command_delay): reaction time = the end of that step.
    ct = np.asarray(cycle_t)
    i = reaction_index(ct, np.asarray(alpha), np.asarray(active, bool), truth_onset(t, slipping))
    react_applied = None if i is None else cycle_t[i] + sim.dt * (1 + cmd_delay_steps)
    off, rot, net_perp = object_motion(pos, quat, net, axis)
    trace = TrialTrace(
        t=t, slipping=slipping, displacement=disp, axial_speed=speed, off_axis=off, rotation_deg=rot,
        normal_forces=normals, traction=traction, slip_t=ct, slip_flag=np.asarray(slip_flag, bool),
        react_t=react_applied, react_applied_t=react_applied, max_torque_violation=violation,
        net_force_perp=net_perp,
    )
    series = {"slip_t": ct, "slip_prob": trace.slip_flag.astype(float), "slip_flag": trace.slip_flag,
              "alpha_t": ct, "alpha": np.asarray(alpha)}
    return OracleTrial(scenario, seed, cfg.mode, trial_metrics(trace), trace, series, time.monotonic() - t_wall,
                       qp_failures)
