"""The controller process stops without printing anything of its own teardown."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

SCRIPT = '''
import os, signal, sys
from rclpy.time import Time
from rsc_common.node_runtime import run_node
from rsc_controller.controller import GraspModelView
from rsc_controller.internal_force_controller_node import InternalForceControllerNode
from rsc_description.kinematics import HandKinematics
from rsc_grasp_model import fixtures as fx
from rsc_grasp_model.model import GraspModeler


def factory():
    node = InternalForceControllerNode()
    kin = HandKinematics()
    g = fx.asymmetric_three_finger_grasp(kin)
    r = GraspModeler(kin).update(g.positions, g.normals, g.pads, g.q)
    node._apply_model(GraspModelView(
        joint_names=r.joint_names, links=r.links, G=r.G, J=r.J, V=r.V, tau_min=r.tau_min, tau_max=r.tau_max,
        graspable=r.graspable, controllable=r.controllable, reason=r.reason, version=1), Time().to_msg())
    node.create_timer(0.2, lambda: os.kill(os.getpid(), signal.SIGINT))  # stopped while spinning
    return node


sys.exit(run_node(factory, args=[sys.argv[0]]))
'''


def test_a_controller_holding_its_qp_stops_without_leak_reports_or_rcl_errors(tmp_path: Path) -> None:
    """Every controller log ended with ~30 lines of ``nanobind: leaked 1 instances! ...
    proxqp.dense.QP ... leaked 293 functions!``: the destroyed node sat in reference
    cycles that the frozen collector (``gc.freeze()`` after start-up) never freed, so its
    QP was alive when the interpreter exited. A controller with a grasp model (its QP
    built) stopped by SIGINT while spinning exits 0 and prints nothing of the kind."""
    script = tmp_path / "controller_stop.py"
    script.write_text(SCRIPT)
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "spin: " in proc.stderr, proc.stderr[-3000:]  # it did spin, and said so when it stopped
    for bad in ("nanobind", "leaked", "Failed to publish log message", "Traceback"):
        assert bad not in proc.stderr, proc.stderr[-3000:]
