"""Node parameters: strict types, declared static (describe_parameters reports the type
and dynamic_typing False; an integer for a double is stored as a double, in-process and
through a real node's set_parameters service; another type is refused with a reason),
unknown overrides refused with the likely intended name, and every start-up refusal of a
node executable is exit code 2 with one line on stderr."""

from __future__ import annotations

import os
import re
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest
import rclpy
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter

from rsc_common.errors import ConfigError
from rsc_common.params import ParameterRefused, ParamSpec, declare_parameters, refuse_unknown_overrides
from rsc_common.processes import executable_path, start_node, stop_process, wait_for
from rsc_common.testing import call_service, probe_node

SPECS = (
    ParamSpec("rate", 200.0, "A rate [N/s].", low=0.0, high=1000.0),
    ParamSpec("count", 3, "A count [1].", low=1, high=10),
    ParamSpec("edges", [30.0, 300.0], "Band edges [Hz]."),
    ParamSpec("mode", "a", "A mode.", choices=("a", "b")),
    ParamSpec("names", [], "Some names.", list_type=str),
)


def _wrong_type(expected: Parameter.Type, got: Parameter.Type) -> str:
    """rclpy 7.1's reason for a value of another type than a static parameter's."""
    return f"Wrong parameter type, expected '{expected}' got '{got}'"


class _Node(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("params_under_test", **kwargs)
        self.params = declare_parameters(self, SPECS)


@pytest.fixture
def make_node() -> Iterator:
    """``make_node(*ros_args, overrides=[...])``: a node in a private context."""
    made: list[tuple[Context, Node | None]] = []

    def make(*ros_args: str, overrides: list[Parameter] | None = None) -> _Node:
        ctx = Context()
        rclpy.init(context=ctx, args=["test", "--ros-args", *ros_args] if ros_args else None)
        made.append((ctx, None))
        node = _Node(context=ctx, parameter_overrides=overrides)
        made[-1] = (ctx, node)
        return node

    yield make
    for ctx, node in made:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_an_integer_for_a_double_is_stored_as_a_double(make_node):
    node = make_node("-p", "rate:=150", "-p", "edges:=[10, 20]")
    assert node.params["rate"] == 150.0 and type(node.params["rate"]) is float
    assert node.get_parameter("rate").type_ == Parameter.Type.DOUBLE
    assert node.get_parameter("edges").type_ == Parameter.Type.DOUBLE_ARRAY
    assert list(node.get_parameter("edges").value) == [10.0, 20.0]
    # At run time too (what `ros2 param set /node rate 120` sends).
    [res] = node.set_parameters([Parameter("rate", Parameter.Type.INTEGER, 120)])
    assert res.successful, res.reason
    p = node.get_parameter("rate")
    assert p.type_ == Parameter.Type.DOUBLE and p.value == 120.0
    # Other types are refused by rclpy's static type check, with the types named; the
    # value and its type are kept.
    for bad, expected in ((Parameter("rate", Parameter.Type.STRING, "fast"), Parameter.Type.DOUBLE),
                          (Parameter("count", Parameter.Type.DOUBLE, 2.5), Parameter.Type.INTEGER),
                          (Parameter("rate", Parameter.Type.BOOL, True), Parameter.Type.DOUBLE),
                          (Parameter("edges", Parameter.Type.STRING_ARRAY, ["a"]), Parameter.Type.DOUBLE_ARRAY)):
        [res] = node.set_parameters([bad])
        assert not res.successful and res.reason == _wrong_type(expected, bad.type_), res.reason
    assert node.get_parameter("rate").value == 120.0 and node.get_parameter("count").type_ == Parameter.Type.INTEGER
    # The range is checked after the conversion.
    [res] = node.set_parameters([Parameter("rate", Parameter.Type.INTEGER, 5000)])
    assert not res.successful and "rate" in res.reason, res.reason


def test_the_declared_types_are_static(make_node):
    node = make_node("-p", "rate:=150")
    expected = {"rate": ParameterType.PARAMETER_DOUBLE, "count": ParameterType.PARAMETER_INTEGER,
                "edges": ParameterType.PARAMETER_DOUBLE_ARRAY, "mode": ParameterType.PARAMETER_STRING,
                "names": ParameterType.PARAMETER_STRING_ARRAY}
    for d in node.describe_parameters(list(expected)):
        assert (d.name, d.type, d.dynamic_typing) == (d.name, expected[d.name], False)
    # An empty default keeps its array type (rclpy alone would read [] as a byte array).
    [res] = node.set_parameters([Parameter("names", Parameter.Type.STRING_ARRAY, ["a", "b"])])
    assert res.successful, res.reason
    assert node.get_parameter("names").value == ["a", "b"]
    # An empty array of another type is the empty array of the parameter's type.
    [res] = node.set_parameters([Parameter("names", Parameter.Type.INTEGER_ARRAY, [])])
    assert res.successful, res.reason
    assert node.get_parameter("names").type_ == Parameter.Type.STRING_ARRAY
    [res] = node.set_parameters([Parameter("names", Parameter.Type.INTEGER_ARRAY, [1])])
    assert not res.successful and res.reason == _wrong_type(Parameter.Type.STRING_ARRAY, Parameter.Type.INTEGER_ARRAY)
    assert node.describe_parameter("names").type == ParameterType.PARAMETER_STRING_ARRAY


def test_a_bad_startup_value_is_refused_with_its_name(make_node):
    for args, fragment in ((("-p", "rate:=fast"), r"'rate' must be of type float, got str 'fast'"),
                           (("-p", "count:=0"), r"'count' = 0 is below its minimum 1"),
                           (("-p", "mode:=c"), r"'mode' = 'c' is not one of \['a', 'b'\]")):
        with pytest.raises(ParameterRefused, match=fragment):
            make_node(*args)


def test_an_unknown_override_is_refused_with_the_likely_name(make_node):
    with pytest.raises(ParameterRefused) as info:
        make_node("-p", "rat:=1.0")
    assert str(info.value) == "/params_under_test: unknown parameter 'rat' (did you mean 'rate'?)"
    assert isinstance(info.value, ConfigError)
    with pytest.raises(ParameterRefused, match=r"unknown parameter 'zzz'$"):
        make_node(overrides=[Parameter("zzz", Parameter.Type.INTEGER, 1)])


def test_qos_overrides_and_rclpy_parameters_are_legitimate(make_node):
    node = make_node("-p", "use_sim_time:=true", "-p", "qos_overrides./topic.publisher.depth:=5",
                     "-p", "start_type_description_service:=false")
    assert node.get_parameter("use_sim_time").value is True
    refuse_unknown_overrides(node)  # nothing left unknown


# ----------------------------------------------------------------------------- real node processes

CTRL = ("rsc_controller", "internal_force_controller")


def _value(v: ParameterValue):
    return {ParameterType.PARAMETER_DOUBLE: v.double_value, ParameterType.PARAMETER_INTEGER: v.integer_value,
            ParameterType.PARAMETER_STRING: v.string_value}.get(v.type)


def test_a_double_stays_a_double_through_the_parameter_service(tmp_path):
    """The controller's alpha_rate: `-p alpha_rate:=150` and an INTEGER set over DDS; the
    describe_parameters service reports the static type; a string is refused."""
    log = tmp_path / "ctrl.log"
    proc = start_node(*CTRL, ["-r", "__node:=ctrl_types", "-p", "alpha_rate:=150", "-p", "use_sim_time:=false",
                              "-p", "qos_overrides./hand/torque_command.publisher.depth:=10"], log_path=log)
    try:
        with probe_node("rsc_params_probe") as (node, ex):
            get = node.create_client(GetParameters, "/ctrl_types/get_parameters")
            put = node.create_client(SetParameters, "/ctrl_types/set_parameters")
            describe = node.create_client(DescribeParameters, "/ctrl_types/describe_parameters")
            [d] = call_service(ex, describe, DescribeParameters.Request(names=["alpha_rate"])).descriptors
            assert (d.name, d.type, d.dynamic_typing) == ("alpha_rate", ParameterType.PARAMETER_DOUBLE, False)
            assert d.floating_point_range and "[" in d.description  # the unit
            [v] = call_service(ex, get, GetParameters.Request(names=["alpha_rate"])).values
            assert (v.type, v.double_value) == (ParameterType.PARAMETER_DOUBLE, 150.0), log.read_text()
            as_int = ParameterMsg(name="alpha_rate",
                                  value=ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=300))
            [res] = call_service(ex, put, SetParameters.Request(parameters=[as_int])).results
            assert res.successful, res.reason
            [v] = call_service(ex, get, GetParameters.Request(names=["alpha_rate"])).values
            assert (v.type, v.double_value) == (ParameterType.PARAMETER_DOUBLE, 300.0)
            as_str = ParameterMsg(name="alpha_rate",
                                  value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value="fast"))
            [res] = call_service(ex, put, SetParameters.Request(parameters=[as_str])).results
            assert not res.successful
            assert res.reason == _wrong_type(Parameter.Type.DOUBLE, Parameter.Type.STRING), res.reason
            [v] = call_service(ex, get, GetParameters.Request(names=["alpha_rate"])).values
            assert (v.type, _value(v)) == (ParameterType.PARAMETER_DOUBLE, 300.0)
            [d] = call_service(ex, describe, DescribeParameters.Request(names=["alpha_rate"])).descriptors
            assert (d.type, d.dynamic_typing) == (ParameterType.PARAMETER_DOUBLE, False)
    finally:
        code = stop_process(proc)
    text = log.read_text()
    assert code == 0, text
    # The node's log names the parameter that rclpy's reason does not.
    assert "refused: parameter 'alpha_rate' is of type DOUBLE, got STRING 'fast'" in text, text


def _run(package: str, executable: str, *ros_args: str, timeout: float = 30.0) -> subprocess.CompletedProcess:
    cmd = [str(executable_path(package, executable)), "--ros-args", *ros_args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, "RSC_TRACEBACK": ""})


def _refused(proc: subprocess.CompletedProcess) -> list[str]:
    assert proc.returncode == 2, f"exit code {proc.returncode}:\n{proc.stderr}"
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc.stderr.splitlines()


def test_unknown_parameter_on_the_command_line_exits_2_with_one_line():
    lines = _refused(_run(*CTRL, "-p", "alpah_rate:=150.0"))
    assert lines == ["[rsc] refused to start: /internal_force_controller: unknown parameter 'alpah_rate' "
                     "(did you mean 'alpha_rate'?)"]


def test_unknown_parameter_in_a_params_file_exits_2_with_one_line(tmp_path: Path):
    params = tmp_path / "params.yaml"
    params.write_text("/**:\n  ros__parameters:\n    alpha_rate: 100.0\n    hold_tme: 0.1\n")
    lines = _refused(_run(*CTRL, "--params-file", str(params)))
    assert lines == ["[rsc] refused to start: /internal_force_controller: unknown parameter 'hold_tme' "
                     "(did you mean 'hold_time'?)"]


def test_bad_value_and_malformed_arguments_exit_2():
    lines = _refused(_run(*CTRL, "-p", "alpha_rate:=-5.0"))
    assert lines == ["[rsc] refused to start: parameter 'alpha_rate' = -5.0 is below its minimum 0.0"]
    # rcl logs its own "Failed to parse global arguments" line first.
    lines = _refused(_run(*CTRL, "-p", "alpha_rate"))
    assert len(lines) <= 2 and re.match(
        r"\[rsc\] refused to start: bad command-line arguments: .*parameter override rule: '-p alpha_rate'",
        lines[-1]), lines


def test_missing_urdf_exits_2_without_a_traceback(tmp_path: Path):
    missing = tmp_path / "missing.urdf"
    lines = _refused(_run("rsc_grasp_model", "grasp_model", "-p", f"urdf:={missing}"))
    # urdfdom prints two lines of its own before (C++); the refusal names the file.
    assert lines[-1].startswith("[rsc] refused to start: ") and str(missing) in lines[-1], lines


def test_a_node_that_accepts_its_parameters_starts(tmp_path: Path):
    """Control case: use_sim_time and qos overrides next to declared parameters."""
    log = tmp_path / "ctrl.log"
    proc = start_node(*CTRL, ["-r", "__node:=ctrl_ok", "-p", "use_sim_time:=true", "-p", "hold_time:=0.3",
                              "-p", "qos_overrides./slip/state.subscription.depth:=7"], log_path=log)
    try:
        with probe_node("rsc_params_probe2") as (node, ex):
            seen = wait_for(lambda: "ctrl_ok" in [n for n, _ in node.get_node_names_and_namespaces()],
                            timeout=20.0, spin=lambda: ex.spin_once(timeout_sec=0.05))
            assert seen, log.read_text()
    finally:
        code = stop_process(proc)
    assert code == 0, log.read_text()
