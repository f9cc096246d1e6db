"""Test helpers shared by the packages' ROS tests and the whole-graph tests: a service
call that retries, seeded message filling, a probe node in a private context, a CPU hog.

Starting and stopping the executables is :mod:`rsc_common.processes`.
"""

from __future__ import annotations

import contextlib
import os
import random
import subprocess
import sys
import time
from collections.abc import Iterator
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node


def call_service(ex: SingleThreadedExecutor, client: Any, request: Any, timeout: float = 20.0) -> Any:
    """Call a service and wait for the answer; a request sent before the server's reply
    writer has matched this client's reader is answered into the void (DDS discovery is
    per endpoint), so an unanswered request is sent again, within ``timeout`` in all. The
    requests used here are idempotent (parameter gets, refused or repeated sets)."""
    assert client.wait_for_service(timeout_sec=timeout), f"service {client.srv_name} not available"
    deadline = time.monotonic() + timeout
    while True:
        future = client.call_async(request)
        ex.spin_until_future_complete(future, timeout_sec=min(2.0, max(0.0, deadline - time.monotonic())))
        if future.done() or time.monotonic() >= deadline:
            break
        client.remove_pending_request(future)
    assert future.done(), f"no answer from {client.srv_name} in {timeout} s"
    return future.result()


def fill_message(msg_type: type, seed: int, _depth: int = 0) -> Any:
    """A message of ``msg_type`` with every field set from a seeded generator.

    Floats are multiples of 1/8 so they survive float32 exactly; arrays have 1-4
    elements; nested messages are filled recursively. The same seed gives an equal
    message in any process.
    """
    rng = random.Random(seed)
    msg = msg_type()
    for name, typ in msg_type.get_fields_and_field_types().items():
        setattr(msg, name, _value_for(typ, rng, msg_type, name, _depth))
    return msg


_INT_RANGES = {
    "int8": (-128, 127), "uint8": (0, 255), "int16": (-2**15, 2**15 - 1), "uint16": (0, 2**16 - 1),
    "int32": (-2**31, 2**31 - 1), "uint32": (0, 2**32 - 1), "int64": (-2**63, 2**63 - 1), "uint64": (0, 2**64 - 1),
    "byte": (0, 255), "char": (0, 255), "octet": (0, 255),
}


def _scalar(typ: str, rng: random.Random, msg_type: type, name: str, depth: int) -> Any:
    if typ in ("float", "double", "float32", "float64"):
        return rng.randint(-4000, 4000) / 8.0
    if typ == "boolean" or typ == "bool":
        return rng.random() < 0.5
    if typ in _INT_RANGES:
        lo, hi = _INT_RANGES[typ]
        v = rng.randint(lo, hi)
        return bytes([v]) if typ in ("byte", "octet") else v
    if typ == "string" or typ.startswith("string<"):
        return "".join(rng.choice("abcdefghijk_0123") for _ in range(rng.randint(0, 12)))
    if typ == "builtin_interfaces/Time":
        from builtin_interfaces.msg import Time

        return Time(sec=rng.randint(0, 2**31 - 1), nanosec=rng.randint(0, 999_999_999))
    # A nested message type "pkg/Type".
    import importlib

    pkg, _, cls = typ.partition("/")
    nested = getattr(importlib.import_module(f"{pkg}.msg"), cls)
    return fill_message(nested, rng.randint(0, 2**31), depth + 1)


def _value_for(typ: str, rng: random.Random, msg_type: type, name: str, depth: int) -> Any:
    if typ.startswith("sequence<"):
        inner = typ[len("sequence<"):].rstrip(">").split(",")[0].strip()
        n = rng.randint(1, 4)
        vals = [_scalar(inner, rng, msg_type, name, depth) for _ in range(n)]
        if inner in ("float", "double", "float32", "float64", "boolean") or inner in _INT_RANGES:
            import array

            code = {"float": "f", "float32": "f", "double": "d", "float64": "d"}.get(inner)
            if code:
                return array.array(code, vals)
        return vals
    if "[" in typ and typ.endswith("]"):
        inner, _, count = typ[:-1].partition("[")
        return [_scalar(inner, rng, msg_type, name, depth) for _ in range(int(count))]
    return _scalar(typ, rng, msg_type, name, depth)


@contextlib.contextmanager
def probe_node(name: str = "rsc_test_probe") -> Iterator[tuple[Node, SingleThreadedExecutor]]:
    """A node in a private Context with its own executor, shut down on exit.

    Tests spin it with bounded ``executor.spin_once`` loops (see :func:`wait_for`).
    """
    ctx = Context()
    rclpy.init(context=ctx)
    node = Node(name, context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        yield node, ex
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


@contextlib.contextmanager
def cpu_hog(enabled: bool = True, seconds: float = 300.0) -> Iterator[None]:
    """A busy loop on every core, bounded in time (``seconds``), while the block runs; or
    nothing when not ``enabled``. For tests that must hold on a loaded machine."""
    procs: list[subprocess.Popen] = []
    if enabled:
        code = f"import time\nend = time.monotonic() + {seconds}\nwhile time.monotonic() < end: pass"
        procs = [subprocess.Popen([sys.executable, "-c", code]) for _ in range(os.cpu_count() or 2)]
    try:
        yield
    finally:
        for p in procs:
            p.kill()
            p.wait()
