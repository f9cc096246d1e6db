"""Decode the high-rate sensor messages from their serialized (CDR) bytes, straight into numpy.

rclpy converts every message it takes into Python objects: for a ``sensor_msgs/JointState``
of 14 joints that is ~40 us of one core more than taking its bytes (``raw=True``), plus the
lists the node then turns back into arrays. The nodes take the four streams that arrive
at ~1 kHz (joint states, tau_base, PzE chunks) as bytes and decode them here instead.

A :class:`Layout` is a message's field list, in definition order. :meth:`Layout.decode`
walks the bytes with the alignment rules of plain CDR (XCDR1, as rmw_fastrtps and
rosbag2 write it: a 4-byte encapsulation header, then each primitive aligned to its size
from the end of that header, and a sequence's elements aligned only when it has any). It
returns a :class:`Decoded` whose attributes have the message's field names
(``msg.header.stamp.sec``, ``msg.name``, ``msg.effort``), so a node's callback takes either
a decoded message or an rclpy one. Numeric sequences are read-only numpy views on the
bytes; string sequences are tuples. A stream's messages share their structure (the same
joint names, frame id and array lengths), so each decode first compares the bytes that
fix the structure (everything but the values) with the last message decoded in full;
when they are equal the values are read at the known offsets (~4 us for a JointState
against ~16 us for the walk).

Malformed bytes (truncated, a length beyond the end, an unknown encapsulation, text that
is not UTF-8) raise :class:`CdrError` naming the field. ``rsc_common/test/test_common_cdr.py``
checks every layout against rclpy's own deserializer on generated messages and against the
message definitions. ROS-free.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["JOINT_STATE", "PZE_CHUNK", "TORQUE_COMMAND", "CdrError", "Decoded", "Layout"]


class CdrError(ValueError):
    """Bytes that are not a well-formed serialized message (the reason names the field)."""


class Decoded:
    """A decoded message: one attribute per field (``header`` has ``stamp.sec``, ``stamp.nanosec``, ``frame_id``)."""

    def __init__(self, **fields: Any) -> None:
        self.__dict__.update(fields)

    def __repr__(self) -> str:
        return f"Decoded({', '.join(f'{k}={v!r}' for k, v in self.__dict__.items())})"


_SCALARS = {"uint8": ("B", 1), "int32": ("i", 4), "uint32": ("I", 4), "uint64": ("Q", 8), "float64": ("d", 8),
            "float32": ("f", 4)}
_ARRAYS = {"float64[]": ("f8", 8), "float32[]": ("f4", 4)}
_KINDS = {"header", "string", "string[]", *_SCALARS, *_ARRAYS}


class Layout:
    """The fields of one message type, in definition order: ``(name, kind)`` pairs.

    Kinds: ``header`` (std_msgs/Header), ``string``, ``string[]``, ``uint8``, ``int32``,
    ``uint32``, ``uint64``, ``float32``, ``float64``, ``float32[]``, ``float64[]``.
    """

    def __init__(self, type_name: str, fields: Sequence[tuple[str, str]]) -> None:
        bad = [k for _, k in fields if k not in _KINDS]
        if bad:
            raise ValueError(f"{type_name}: unknown field kinds {bad}")
        self.type_name = type_name
        self.fields = tuple(fields)
        # The structure of the last message decoded in full: (its length, the bytes that fix
        # its structure with their offsets, where each field's value is, the values of its
        # strings); see decode.
        self._fast: tuple[int, list[tuple[int, bytes]], list[tuple[str, str, int, int]], dict[str, Any]] | None = None

    def decode(self, data: bytes | bytearray | memoryview) -> Decoded:
        """The message in ``data`` (CdrError naming the field if it is malformed).

        Bytes after the last field are ignored (rmw's buffers carry alignment padding)."""
        buf = bytes(data)
        fast = self._fast
        if fast is not None and len(buf) == fast[0] and all(buf.startswith(b, a) for a, b in fast[1]):
            return self._values(buf, fast[2], fast[3])
        return self.decode_with_end(buf)[0]

    def _values(self, buf: bytes, plan: list[tuple[str, str, int, int]], static: dict[str, Any]) -> Decoded:
        """The fields of a message whose structure is the one seen last (the fast path)."""
        end = "<" if buf[1] == 1 else ">"
        out: dict[str, Any] = {}
        for name, kind, at, count in plan:
            if kind == "header":
                sec, nanosec = struct.unpack_from(end + "iI", buf, at)
                out[name] = Decoded(stamp=Decoded(sec=sec, nanosec=nanosec), frame_id=static[name])
            elif kind in _ARRAYS:
                out[name] = np.frombuffer(buf, dtype=end + _ARRAYS[kind][0], count=count, offset=at)
            elif kind in _SCALARS:
                out[name] = struct.unpack_from(end + _SCALARS[kind][0], buf, at)[0]
            else:
                out[name] = static[name]
        return Decoded(**out)

    def decode_with_end(self, data: bytes | bytearray | memoryview) -> tuple[Decoded, int]:
        """The message and the offset just after its last field (no fast path)."""
        buf = bytes(data)
        n = len(buf)
        if n < 4:
            raise CdrError(f"{self.type_name}: {n} bytes, fewer than the 4 of the CDR encapsulation header")
        if buf[0] != 0 or buf[1] not in (0, 1):
            raise CdrError(f"{self.type_name}: unknown CDR encapsulation {buf[:2].hex()} (expected CDR_LE/CDR_BE)")
        end = "<" if buf[1] == 1 else ">"
        pos = 4
        out: dict[str, Any] = {}
        # For the fast path: the bytes that fix the structure (lengths, strings) and where
        # the values are; a later message with the same structure bytes has the same offsets.
        spans: list[tuple[int, int]] = []
        plan: list[tuple[str, str, int, int]] = []
        static: dict[str, Any] = {}
        mark = 0  # start of the current structure span

        def take(size: int, field: str, count: int = 1) -> int:
            nonlocal pos
            pos += (-(pos - 4)) % size
            start = pos
            pos += size * count
            if pos > n:
                raise CdrError(f"{self.type_name}.{field}: message ends at byte {n}, the field needs {pos}")
            return start

        def u32(field: str) -> int:
            return struct.unpack_from(end + "I", buf, take(4, field))[0]

        def string(field: str) -> str:
            length = u32(field)
            start = take(1, field, length)
            if length == 0:  # not written by rmw (an empty string is length 1, its NUL)
                return ""
            try:
                return buf[start : start + length - 1].decode("utf-8")
            except UnicodeDecodeError as exc:
                raise CdrError(f"{self.type_name}.{field}: not UTF-8 text ({exc.reason})") from None

        def value_at(start: int, stop: int) -> None:
            nonlocal mark
            spans.append((mark, start))
            mark = stop

        for name, kind in self.fields:
            if kind == "header":
                at = take(4, f"{name}.stamp", 2)
                value_at(at, at + 8)
                sec, nanosec = struct.unpack_from(end + "iI", buf, at)
                static[name] = frame_id = string(f"{name}.frame_id")
                out[name] = Decoded(stamp=Decoded(sec=sec, nanosec=nanosec), frame_id=frame_id)
                plan.append((name, kind, at, 1))
            elif kind == "string":
                static[name] = out[name] = string(name)
                plan.append((name, kind, 0, 0))
            elif kind == "string[]":
                count = u32(name)
                if count > (n - pos) // 4:  # every string takes at least its 4-byte length
                    raise CdrError(f"{self.type_name}.{name}: {count} strings cannot fit in the {n - pos} bytes left")
                static[name] = out[name] = tuple(string(f"{name}[{i}]") for i in range(count))
                plan.append((name, kind, 0, 0))
            elif kind in _ARRAYS:
                dtype, size = _ARRAYS[kind]
                count = u32(name)
                if count > (n - pos) // size:
                    raise CdrError(f"{self.type_name}.{name}: {count} values cannot fit in the {n - pos} bytes left")
                start = take(size, name, count) if count else pos
                value_at(start, pos)
                out[name] = np.frombuffer(buf, dtype=end + dtype, count=count, offset=start)
                plan.append((name, kind, start, count))
            else:
                code, size = _SCALARS[kind]
                at = take(size, name)
                value_at(at, pos)
                out[name] = struct.unpack_from(end + code, buf, at)[0]
                plan.append((name, kind, at, 1))
        spans.append((mark, n))
        self._fast = (n, [(a, buf[a:b]) for a, b in spans if b > a], plan, static)
        return Decoded(**out), pos

    def matches(self, fields_and_types: dict[str, str]) -> bool:
        """True if an rclpy message class's ``get_fields_and_field_types()`` is this layout."""
        ours = {"header": "std_msgs/Header", "string": "string", "string[]": "sequence<string>",
                "float64[]": "sequence<double>", "float32[]": "sequence<float>", "float64": "double",
                "float32": "float", "uint8": "uint8", "int32": "int32", "uint32": "uint32", "uint64": "uint64"}
        return list(fields_and_types.items()) == [(n, ours[k]) for n, k in self.fields]


#: sensor_msgs/msg/JointState
JOINT_STATE = Layout("sensor_msgs/msg/JointState", [
    ("header", "header"), ("name", "string[]"), ("position", "float64[]"), ("velocity", "float64[]"),
    ("effort", "float64[]"),
])
#: rsc_msgs/msg/TorqueCommand
TORQUE_COMMAND = Layout("rsc_msgs/msg/TorqueCommand", [
    ("header", "header"), ("stamp_source", "uint8"), ("joint_names", "string[]"), ("effort", "float64[]"),
    ("delta_effort", "float64[]"), ("source", "string"),
])
#: rsc_msgs/msg/PzeChunk
PZE_CHUNK = Layout("rsc_msgs/msg/PzeChunk", [
    ("header", "header"), ("sample_rate", "float64"), ("first_sample_index", "uint64"), ("num_channels", "uint32"),
    ("num_samples", "uint32"), ("channel_names", "string[]"), ("data", "float32[]"),
])
