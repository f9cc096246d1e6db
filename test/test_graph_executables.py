"""Every node executable starts as `ros2 run` would start it, is seen by another process,
reports its parameters, refuses malformed ones with a reason, and stops cleanly on SIGINT."""

from __future__ import annotations

import re
import time

import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters

from rsc_common.processes import executable_path, list_executables, start_node, stop_process, wait_for
from rsc_common.testing import call_service, probe_node

# (package, executable, a parameter to override, its value on the command line, the value
# the node must then report)
NODES = [
    ("rsc_sim_bridge", "sim_bridge", "seed", "17", 17),
    ("rsc_sensing", "pze_stream", "hop_samples", "40", 40),
    ("rsc_sensing", "contact_estimator", "on_threshold_kpa", "7.5", 7.5),
    ("rsc_slip_detector", "slip_detector", "on_threshold", "0.7", 0.7),
    ("rsc_grasp_model", "grasp_model", "publish_rate", "20.0", 20.0),
    ("rsc_controller", "internal_force_controller", "mode", "uniform", "uniform"),
    ("rsc_bringup", "grasp_viz", "friction", "0.6", 0.6),
]


@pytest.fixture
def probe():
    with probe_node("rsc_test_probe") as pair:
        yield pair


def _param_value(v: ParameterValue):
    return {
        ParameterType.PARAMETER_INTEGER: v.integer_value,
        ParameterType.PARAMETER_DOUBLE: v.double_value,
        ParameterType.PARAMETER_STRING: v.string_value,
        ParameterType.PARAMETER_BOOL: v.bool_value,
    }.get(v.type)


def test_every_declared_node_is_installed():
    """The graph of DESIGN.md: each node has an executable at lib/<pkg>/<exe>."""
    for pkg, exe, *_ in NODES:
        assert executable_path(pkg, exe).is_file()
        assert exe in list_executables(pkg)


@pytest.mark.parametrize(("pkg", "exe", "param", "arg", "expected"), NODES, ids=[n[1] for n in NODES])
def test_node_starts_reports_parameter_and_stops(probe, pkg, exe, param, arg, expected, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray

    node, ex = probe
    name = f"probe_{exe}"
    log = tmp_path / f"{exe}.log"
    diags: list = []
    node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    proc = start_node(pkg, exe, ["-r", f"__node:={name}", "-p", f"{param}:={arg}"], log_path=log)
    try:
        seen = wait_for(
            lambda: name in [n for n, _ in node.get_node_names_and_namespaces()],
            timeout=20.0,
            spin=lambda: ex.spin_once(timeout_sec=0.05),
        )
        assert seen, f"{exe} never appeared in the node list; log:\n{log.read_text()}"
        client = node.create_client(GetParameters, f"/{name}/get_parameters")
        res = call_service(ex, client, GetParameters.Request(names=[param]))
        assert len(res.values) == 1
        got = _param_value(res.values[0])
        assert got == pytest.approx(expected) if isinstance(expected, float) else got == expected
        # Its health on /diagnostics (1 Hz): nothing comes in here, and it says so.
        def mine():
            return [st for d in diags for st in d.status if st.name == f"/{name}"]

        assert wait_for(lambda: bool(mine()), timeout=20.0, spin=lambda: ex.spin_once(timeout_sec=0.05)), \
            f"{exe} published no /diagnostics"
        st = mine()[-1]
        assert st.level == b"\x01" and " yet" in st.message and st.hardware_id == "rsc", (st.level, st.message)
        assert any(kv.key.endswith("rate [Hz]") for kv in st.values)
    finally:
        code = stop_process(proc, timeout=10.0)
    assert code == 0, f"{exe} exited with {code}; log:\n{log.read_text()}"


@pytest.mark.parametrize(
    ("arg", "fragment"),
    [("-5", r"below its minimum|out of range"), ("'many'", r"type"), ("5000000", r"above its maximum|out of range")],
    ids=["out_of_range_low", "wrong_type", "out_of_range_high"],
)
def test_malformed_startup_parameter_is_refused_with_reason(arg, fragment, tmp_path):
    log = tmp_path / "pze_stream.log"
    proc = start_node("rsc_sensing", "pze_stream", ["-p", f"hop_samples:={arg}"], log_path=log)
    try:
        code = proc.wait(timeout=20.0)
    finally:
        stop_process(proc)
    text = log.read_text()
    assert code == 2, f"expected refusal (exit 2), got {code}:\n{text}"
    assert "hop_samples" in text and re.search(fragment, text), text


def test_malformed_runtime_parameter_is_refused_with_reason(probe, tmp_path):
    node, ex = probe
    log = tmp_path / "ctrl.log"
    proc = start_node("rsc_controller", "internal_force_controller", ["-r", "__node:=ctrl_under_test"], log_path=log)
    try:
        client = node.create_client(SetParameters, "/ctrl_under_test/set_parameters")
        bad = [  # with what the reason names: the parameter, or (a wrong type, rclpy's check) the types
            (ParameterMsg(name="mode", value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value="squeeze")),
             "mode"),
            (ParameterMsg(name="watchdog_timeout", value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value="fast")),
             "expected 'Type.DOUBLE' got 'Type.STRING'"),
            (ParameterMsg(name="watchdog_timeout", value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=-1.0)),
             "watchdog_timeout"),
        ]
        for p, named in bad:
            res = call_service(ex, client, SetParameters.Request(parameters=[p]), timeout=20.0)
            assert not res.results[0].successful, f"{p.name} accepted a bad value"
            assert named in res.results[0].reason, res.results[0].reason
        good = ParameterMsg(name="watchdog_timeout", value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.1))
        res = call_service(ex, client, SetParameters.Request(parameters=[good]))
        assert res.results[0].successful, res.results[0].reason
        time.sleep(0.0)
    finally:
        code = stop_process(proc)
    assert code == 0, log.read_text()


#: Stop signals as supervisors send them: (signal, delay after the previous one [s]).
STOPS = {
    "sigint_twice": (("INT", 0.0), ("INT", 0.02)),  # the terminal's SIGINT, then ros2 launch's
    "sigterm": (("TERM", 0.0),),
    "sigint_during_destroy": (("INT", 0.0), ("INT", 0.1), ("TERM", 0.1)),  # escalation while it cleans up
}


@pytest.mark.parametrize("stop", list(STOPS))
@pytest.mark.parametrize(("pkg", "exe"), [n[:2] for n in NODES], ids=[n[1] for n in NODES])
def test_node_stops_cleanly_under_every_supervisor(probe, pkg, exe, stop, tmp_path):
    """SIGINT twice, SIGTERM, signals landing while the node is being destroyed: exit code
    0 and no traceback, for every node."""
    import signal

    node, ex = probe
    name = f"stop_{exe}"
    log = tmp_path / f"{exe}.log"
    proc = start_node(pkg, exe, ["-r", f"__node:={name}"], log_path=log)
    try:
        seen = wait_for(lambda: name in [n for n, _ in node.get_node_names_and_namespaces()], timeout=30.0,
                        spin=lambda: ex.spin_once(timeout_sec=0.05))
        assert seen, f"{exe} never appeared in the node list; log:\n{log.read_text()}"
        for sig, delay in STOPS[stop]:
            time.sleep(delay)  # the supervisor's own timing (what is under test), not a wait for a condition
            if proc.poll() is None:
                proc.send_signal(getattr(signal, f"SIG{sig}"))
        code = proc.wait(timeout=20.0)
    finally:
        stop_process(proc)
    text = log.read_text()
    assert code == 0, f"{exe} exited with {code} after {stop}; log:\n{text}"
    assert "Traceback" not in text, text
