"""The product packages (sensing, detector, grasp model, controller, messages, common) import
without the simulator: with pybullet and rsc_sim_bridge made unimportable, every module of
theirs imports, and every node of theirs can be built. (A Python without a pybullet wheel,
e.g. Ubuntu 24.04's 3.12, can then run the product; the harness commands that simulate
trials need the simulator.)"""

from __future__ import annotations

import subprocess
import sys
import textwrap

PRODUCT = ["rsc_common", "rsc_msgs", "rsc_description", "rsc_sensing", "rsc_slip_detector", "rsc_grasp_model",
           "rsc_controller", "rsc_bag"]
SCRIPT = textwrap.dedent("""
    import importlib, json, pkgutil, sys

    class Block:
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in ("pybullet", "pybullet_data", "rsc_sim_bridge", "rsc_experiments"):
                raise ImportError(f"{name} is blocked: the product must not need the simulator")

    sys.meta_path.insert(0, Block())
    bad = {}
    for pkg in sys.argv[1].split(","):
        p = importlib.import_module(pkg)
        for m in pkgutil.iter_modules(p.__path__):
            name = f"{pkg}.{m.name}"
            try:
                importlib.import_module(name)
            except ImportError as exc:
                bad[name] = str(exc)
    # The nodes themselves, built (not spun): their construction must not reach the simulator.
    import rclpy
    from rsc_sensing.pze_stream_node import PzeStreamNode
    from rsc_sensing.contact_estimator_node import ContactEstimatorNode
    from rsc_slip_detector.slip_detector_node import SlipDetectorNode
    from rsc_grasp_model.grasp_model_node import GraspModelNode
    from rsc_controller.internal_force_controller_node import InternalForceControllerNode
    rclpy.init()
    for cls in (PzeStreamNode, ContactEstimatorNode, SlipDetectorNode, GraspModelNode, InternalForceControllerNode):
        try:
            cls().destroy_node()
        except ImportError as exc:
            bad[cls.__name__] = str(exc)
    rclpy.shutdown()
    print(json.dumps(bad))
""")


def test_product_packages_need_no_simulator():
    out = subprocess.run([sys.executable, "-c", SCRIPT, ",".join(PRODUCT)], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.strip().splitlines()[-1] == "{}", out.stdout


RECORDER = textwrap.dedent("""
    import sys
    import numpy as np

    class Block:
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in ("pybullet", "pybullet_data"):
                raise ImportError(f"{name} is blocked: writing bags must not need the physics")

    sys.meta_path.insert(0, Block())
    import rsc_bag.recorder_node, rsc_sim_bridge.recording, rsc_sim_bridge.messages
    from rsc_sim_bridge.scenarios import load_scenario
    from rsc_bringup.viz import object_of_scenario
    assert load_scenario("tri_asym_10N", 0).config.object.friction > 0
    assert object_of_scenario("tri_asym_10N") is not None
    try:
        import rsc_sim_bridge.physics
    except ImportError as exc:
        assert "blocked" in str(exc), exc
    else:
        raise AssertionError("the physics imported without pybullet")
    print("ok")
""")


def test_the_bag_recorder_and_the_scenarios_need_no_physics():
    """The recorder (rsc_bag), the simulator's recording, and scenarios (graph
    configuration, markers, metrics) load without pybullet: a graph on a Python without the
    simulator can still record; the physics itself asks for pybullet."""
    out = subprocess.run([sys.executable, "-c", RECORDER], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-3000:]
