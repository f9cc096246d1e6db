"""sim_bridge in-process: generated torque commands (every field across its range: stamps
negative, zero, far future; names unknown, duplicated, missing; efforts NaN, inf, 1e300;
sizes wrong) never crash it, never reach the simulation unchecked, and never make the hand
apply a torque beyond its URDF limits; the lockstep gate ignores what cannot answer the
current window. Explicit cases: a command stamped 2^31-1 s cannot open the gate."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rsc_common.fuzz import InProcess, messages, mutations
from rsc_description import JOINT_NAMES, default_hand
from rsc_msgs.msg import TorqueCommand
from rsc_sim_bridge.sim_bridge_node import SimBridgeNode

TAU_MIN, TAU_MAX = default_hand().torque_limits()
PARAMS = {"scenario": "tri_asym_10N", "tactile": False, "sync_period": 0.002, "sync_timeout": 30.0,
          "start_timeout": 0.05}


def command(t: float, effort=None, delta=None) -> TorqueCommand:
    m = TorqueCommand(joint_names=list(JOINT_NAMES), source="test",
                      stamp_source=TorqueCommand.STAMP_SLIP_STATE)
    m.effort = list(np.zeros(14) if effort is None else effort)
    m.delta_effort = list(np.zeros(14) if delta is None else delta)
    ns = round(t * 1e9)
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    return m


@pytest.fixture
def bridge():
    with InProcess(SimBridgeNode, PARAMS) as h:
        node: SimBridgeNode = h.node
        applied: list[np.ndarray] = []
        inner = node.sim.step

        def step(tau_cmd=None, delta=None):
            out = inner(tau_cmd, delta)
            applied.append(np.asarray(out.tau_applied))
            return out

        node.sim.step = step
        yield node, applied


def steps(node: SimBridgeNode, n: int) -> None:
    for _ in range(n):
        node.tick()


def test_a_far_future_or_negative_stamp_cannot_open_the_gate(bridge):
    node, _ = bridge
    from rsc_common.processes import wait_for

    # Started (nobody listens: it starts after start_timeout) and parked at a boundary.
    assert wait_for(lambda: node._started and node.sim.k >= node.gate.start_step, 10.0, spin=node.tick)
    k0 = node.sim.k
    far = command(0.0)
    far.header.stamp.sec = 2**31 - 1  # beyond any sensor time: refused as a stamp
    node.on_command(far)
    neg = command(0.0)
    neg.header.stamp.sec = -100
    node.on_command(neg)
    assert node.rejected == 2
    node.on_command(command(node.sim.t + 100.0))  # a valid stamp, 100 s ahead: cannot answer this window
    assert node.gate.ignored_future == 1
    steps(node, 3)  # none of them opened the gate: it still waits at its boundary
    assert node.sim.k == k0
    node.on_command(command(node.sim.t))  # the answer to this period
    steps(node, 3)
    assert node.sim.k > k0


def _commands() -> st.SearchStrategy:
    return st.one_of(
        messages(TorqueCommand, names=list(JOINT_NAMES), max_size=16),
        mutations(lambda: command(0.01), ["header.stamp.sec", "header.stamp.nanosec", "joint_names", "effort",
                                          "delta_effort", "stamp_source"], max_fields=3, names=list(JOINT_NAMES),
                  max_size=16),
    )


def test_sim_bridge_survives_generated_commands_within_the_hands_limits(bridge):
    node, applied = bridge
    from rsc_common.processes import wait_for

    assert wait_for(lambda: node._started, 10.0, spin=node.tick)

    @settings(max_examples=150, deadline=None, derandomize=True,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(msgs=st.lists(_commands(), min_size=1, max_size=3), huge=st.sampled_from([1e300, 50.0, -50.0, 0.3]))
    def run(msgs, huge):
        for m in msgs:
            node.on_command(m)
        # A well-formed command with efforts far beyond the limits: clamped by the hand.
        node.on_command(command(node.sim.t, effort=np.full(14, huge), delta=np.full(14, huge)))
        steps(node, 2)

    run()
    assert applied, "nothing was stepped"
    a = np.asarray(applied)
    assert np.isfinite(a).all()
    assert np.all(a <= TAU_MAX + 1e-9) and np.all(a >= TAU_MIN - 1e-9)
    assert node.rejected > 0
