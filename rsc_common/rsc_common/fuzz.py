"""Hypothesis strategies for ROS messages (test support; needs ``hypothesis``).

:func:`messages` builds any message type from its ``get_fields_and_field_types()``: every
integer over its full width (uint64 up to 2^64 - 1, negative int32 seconds), floats with
NaN, inf and, for float64, 1e300, strings from a small alphabet plus the names a test
passes, arrays empty to ``max_size``; nested messages recursively. ``overrides`` force
fields by dotted path (``{"header.stamp.sec": st.just(5)}``) or by type
(``{"builtin_interfaces/Time": stamps()}``).

:func:`mutations` starts from a valid message and replaces one to ``max_fields`` of its
fields with generated values: the form that reaches past the first check of a node.
"""

from __future__ import annotations

import array
import copy
import importlib
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from hypothesis import strategies as st

INT_RANGES: dict[str, tuple[int, int]] = {
    "int8": (-(2**7), 2**7 - 1), "uint8": (0, 2**8 - 1), "int16": (-(2**15), 2**15 - 1), "uint16": (0, 2**16 - 1),
    "int32": (-(2**31), 2**31 - 1), "uint32": (0, 2**32 - 1), "int64": (-(2**63), 2**63 - 1),
    "uint64": (0, 2**64 - 1), "char": (0, 255),
}
_FLOAT32 = ("float", "float32")
_FLOAT64 = ("double", "float64")

#: Floats a field should survive: besides random ones, the special and extreme values.
SPECIAL_FLOATS64 = (0.0, -0.0, 1.0, -1.0, 1e-300, 1e300, -1e300, float("inf"), float("-inf"), float("nan"))
SPECIAL_FLOATS32 = (0.0, -0.0, 1.0, -1.0, 1e-38, 3.4e38, -3.4e38, float("inf"), float("-inf"), float("nan"))


def ints(typ: str) -> st.SearchStrategy[int]:
    """Any value of the integer type, its bounds and 0 / 2^63 boundaries more often."""
    lo, hi = INT_RANGES[typ]
    edges = sorted({v for v in (lo, hi, 0, 1, -1, 2**31 - 1, 2**31, 2**63 - 1, 2**63) if lo <= v <= hi})
    return st.one_of(st.sampled_from(edges), st.integers(lo, hi))


def floats(typ: str = "float64") -> st.SearchStrategy[float]:
    """Any float the field can hold (float32: representable ones), specials more often."""
    if typ in _FLOAT32:
        return st.one_of(st.sampled_from(SPECIAL_FLOATS32), st.floats(width=32))
    return st.one_of(st.sampled_from(SPECIAL_FLOATS64), st.floats())


def strings(names: Sequence[str] = ()) -> st.SearchStrategy[str]:
    """Short strings, and the given names (known ones, to make duplicates and reorderings)."""
    free = st.text(alphabet="abcdefghijklmnopqrstuvwxyz_0123456789", max_size=16)
    return st.one_of(st.sampled_from(list(names)), free) if names else free


def stamps() -> st.SearchStrategy[Any]:
    """``builtin_interfaces/Time`` over the full int32 / uint32 range (negative, zero, huge)."""
    from builtin_interfaces.msg import Time

    return st.builds(Time, sec=ints("int32"), nanosec=ints("uint32"))


def message_type(typ: str) -> type:
    """The class of ``"pkg/Type"`` or ``"pkg/msg/Type"``."""
    parts = typ.split("/")
    return getattr(importlib.import_module(f"{parts[0]}.msg"), parts[-1])


def _scalar(typ: str, path: str, overrides: Mapping[str, st.SearchStrategy], names: Sequence[str],
            max_size: int, depth: int) -> st.SearchStrategy[Any]:
    if typ in INT_RANGES:
        return ints(typ)
    if typ in _FLOAT32 or typ in _FLOAT64:
        return floats(typ)
    if typ in ("boolean", "bool"):
        return st.booleans()
    if typ in ("byte", "octet"):
        return st.binary(min_size=1, max_size=1)
    if typ == "string" or typ.startswith("string<") or typ in ("wstring",):
        return strings(names)
    if typ in overrides:
        return overrides[typ]
    return messages(message_type(typ), overrides, names, max_size, _path=path, _depth=depth + 1)


def field_values(typ: str, path: str = "", overrides: Mapping[str, st.SearchStrategy] | None = None,
                 names: Sequence[str] = (), max_size: int = 16, _depth: int = 0) -> st.SearchStrategy[Any]:
    """Values of one field of type ``typ`` (as ``get_fields_and_field_types`` spells it)."""
    overrides = overrides or {}
    if path in overrides:
        return overrides[path]
    if typ.startswith("sequence<"):
        inner, _, bound = typ[len("sequence<"):-1].partition(",")
        inner = inner.strip()
        hi = min(int(bound), max_size) if bound.strip() else max_size
        if _depth > 2:  # nested sequences of messages: keep examples small
            hi = min(hi, 2)
        elem = _scalar(inner, path, overrides, names, max_size, _depth)
        values = st.lists(elem, max_size=hi)
        code = "f" if inner in _FLOAT32 else "d" if inner in _FLOAT64 else None
        return values.map(lambda v, c=code: array.array(c, v)) if code else values
    if typ.endswith("]") and "[" in typ:
        inner, _, count = typ[:-1].partition("[")
        n = int(count.lstrip("<="))
        elem = _scalar(inner, path, overrides, names, max_size, _depth)
        return st.lists(elem, min_size=0 if count.startswith("<=") else n, max_size=n)
    return _scalar(typ, path, overrides, names, max_size, _depth)


def messages(msg_type: type, overrides: Mapping[str, st.SearchStrategy] | None = None, names: Sequence[str] = (),
             max_size: int = 16, _path: str = "", _depth: int = 0) -> st.SearchStrategy[Any]:
    """Messages of ``msg_type`` with every field generated (see the module docstring).

    Parameters
    ----------
    msg_type : type
        A generated ROS message class.
    overrides : mapping, optional
        Strategies forcing fields, by dotted path from the message or by type name.
    names : sequence of str
        Strings the string fields draw from (besides random ones).
    max_size : int
        Longest generated unbounded array.
    """
    overrides = overrides or {}
    fields = msg_type.get_fields_and_field_types()
    strategies = {}
    for name, typ in fields.items():
        path = f"{_path}.{name}" if _path else name
        strategies[name] = field_values(typ, path, overrides, names, max_size, _depth)
    return st.fixed_dictionaries(strategies).map(lambda kw: msg_type(**kw))


def mutations(base: Callable[[], Any] | Any, fields: Sequence[str] | None = None, max_fields: int = 2,
              overrides: Mapping[str, st.SearchStrategy] | None = None, names: Sequence[str] = (),
              max_size: int = 16) -> st.SearchStrategy[Any]:
    """A valid message (``base``, or ``base()``) with 1 to ``max_fields`` fields replaced.

    ``fields`` are dotted paths to choose from (default: every top-level field and the
    header's stamp parts); the replacement values come from :func:`field_values`.
    """
    proto = base() if callable(base) else base
    types = _field_types(type(proto))
    choices = list(fields) if fields is not None else [p for p in types if p.count(".") <= 2]

    @st.composite
    def build(draw: Callable[[st.SearchStrategy[Any]], Any]) -> Any:
        msg = copy.deepcopy(base() if callable(base) else base)
        chosen = draw(st.lists(st.sampled_from(choices), min_size=1, max_size=max_fields, unique=True))
        for path in chosen:
            value = draw(field_values(types[path], path, overrides, names, max_size))
            _set_path(msg, path, value)
        return msg

    return build()


def _field_types(msg_type: type, prefix: str = "", depth: int = 0) -> dict[str, str]:
    """Dotted path -> type of every field, nested messages included (not inside arrays)."""
    out: dict[str, str] = {}
    for name, typ in msg_type.get_fields_and_field_types().items():
        path = f"{prefix}{name}"
        out[path] = typ
        if "/" in typ and not typ.startswith("sequence<") and not typ.endswith("]") and depth < 3:
            out.update(_field_types(message_type(typ), f"{path}.", depth + 1))
    return out


def _set_path(msg: Any, path: str, value: Any) -> None:
    *parents, last = path.split(".")
    obj = msg
    for p in parents:
        obj = getattr(obj, p)
    setattr(obj, last, value)


def non_finite_fields(msg: Any, path: str = "") -> list[str]:
    """Paths of every non-finite float in a message (nested, arrays included): [] if none."""
    import math

    bad: list[str] = []
    for name in msg.get_fields_and_field_types():
        v = getattr(msg, name)
        p = f"{path}.{name}" if path else name
        if isinstance(v, float):
            if not math.isfinite(v):
                bad.append(p)
        elif hasattr(v, "get_fields_and_field_types"):
            bad += non_finite_fields(v, p)
        elif isinstance(v, (list, tuple, array.array)) or type(v).__name__ == "ndarray":
            for i, e in enumerate(v):
                if isinstance(e, float) or type(e).__name__.startswith("float"):
                    if not math.isfinite(float(e)):
                        bad.append(f"{p}[{i}]")
                elif hasattr(e, "get_fields_and_field_types"):
                    bad += non_finite_fields(e, f"{p}[{i}]")
    return bad


__all__ = [
    "INT_RANGES",
    "field_values",
    "floats",
    "ints",
    "message_type",
    "messages",
    "mutations",
    "non_finite_fields",
    "stamps",
    "strings",
]


# -- driving a node in-process --------------------------------------------------------------
class InProcess:
    """A node under test and a probe node in one private Context and one executor.

    Messages go through real DDS on the test's domain (``ROS_DOMAIN_ID``, set by the
    tree's conftest). Use as a context manager::

        with InProcess(PzeStreamNode, {"restart_after": 1.0}) as h:
            pub = h.publisher(PzeChunk, "tactile/pze/raw")
            got = h.collect(PzeFeatures, "tactile/pze/features")
            h.wait(lambda: pub.get_subscription_count() > 0)

    Parameters
    ----------
    factory : callable
        The node class (it must accept rclpy ``Node`` keyword arguments).
    parameters : mapping, optional
        Parameter overrides (``qos_overrides.*`` included).
    """

    def __init__(self, factory: Callable[..., Any], parameters: Mapping[str, Any] | None = None) -> None:
        self.factory = factory
        self.parameters = dict(parameters or {})

    def __enter__(self) -> InProcess:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.parameter import Parameter

        self.ctx = Context()
        rclpy.init(context=self.ctx)
        try:
            overrides = [Parameter(k, value=v) for k, v in self.parameters.items()]
            self.node = self.factory(context=self.ctx, parameter_overrides=overrides)
            self.probe = Node("fuzz_probe", context=self.ctx)
            self.ex = SingleThreadedExecutor(context=self.ctx)
            self.ex.add_node(self.node)
            self.ex.add_node(self.probe)
        except BaseException:
            rclpy.try_shutdown(context=self.ctx)
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        import rclpy

        self.ex.shutdown()
        self.probe.destroy_node()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)

    def publisher(self, msg_type: type, topic: str, qos: Any = None) -> Any:
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        qos = qos or QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        return self.probe.create_publisher(msg_type, topic, qos)

    def collect(self, msg_type: type, topic: str, qos: Any = None) -> list[Any]:
        """A list that fills with every message received on ``topic``."""
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        qos = qos or QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        got: list[Any] = []
        self.probe.create_subscription(msg_type, topic, got.append, qos)
        return got

    def count_calls(self, topic: str) -> list[int]:
        """``[n]``: how many messages the node's callback for ``topic`` has run on (it wraps
        the callback; a test waits on it to know a message was handled, not sent)."""
        n = [0]
        for sub in self.node.subscriptions:
            if sub.topic_name.lstrip("/") == topic.lstrip("/"):
                inner = sub.callback

                def counted(msg: Any, inner: Callable[[Any], None] = inner) -> None:
                    n[0] += 1
                    inner(msg)

                sub.callback = counted
                return n
        raise KeyError(f"the node has no subscription on {topic!r}")

    def spin(self, timeout: float = 0.01) -> None:
        self.ex.spin_once(timeout_sec=timeout)

    def wait(self, condition: Callable[[], bool], timeout: float = 10.0) -> bool:
        """Spin until ``condition()`` (True) or ``timeout`` seconds (False)."""
        import time

        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                return False
            self.ex.spin_once(timeout_sec=0.005)
        return True

    def settle(self, n: int = 20) -> None:
        """Run what is ready without blocking (at most ``n`` callbacks)."""
        for _ in range(n):
            self.ex.spin_once(timeout_sec=0.0)


class PolledFeed:
    """Feeds a node's *polled* subscription (no callback: the node takes its messages when it
    needs them) and waits until the node has handled each message sent.

    Parameters
    ----------
    h : InProcess
    msg_type, topic :
        The subscription's type and topic.
    handler : str
        Name of the node method that handles one message (wrapped to count calls).
    take : callable
        What the node does before it uses the stream (e.g. ``node.take_joints``).
    """

    def __init__(self, h: InProcess, msg_type: type, topic: str, handler: str, take: Callable[[], None]) -> None:
        self.h, self.topic, self.take = h, topic, take
        self.pub = h.publisher(msg_type, topic)
        self.handled = 0
        self.sent = 0
        inner = getattr(h.node, handler)

        def counted(msg: Any) -> None:
            self.handled += 1
            inner(msg)

        setattr(h.node, handler, counted)

    def send(self, msg: Any) -> None:
        self.sent += 1
        self.pub.publish(msg)

        def taken() -> bool:
            self.take()
            return self.handled >= self.sent

        assert self.h.wait(taken), f"a {self.topic} message never reached the node"


def reliable_overrides(*topics: tuple[str, str], depth: int = 1000) -> dict[str, Any]:
    """``qos_overrides`` making each (topic, "publisher" | "subscription") reliable and deep."""
    out: dict[str, Any] = {}
    for topic, kind in topics:
        out[f"qos_overrides.{topic}.{kind}.reliability"] = "reliable"
        out[f"qos_overrides.{topic}.{kind}.depth"] = depth
    return out
