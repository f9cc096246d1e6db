"""Conversions between ROS messages and numpy / float seconds.

ROS-free to import: a stamp is anything with ``sec`` and ``nanosec`` (a rclpy message, an
mcap- or rosbags-decoded one); only :func:`sec_to_stamp` builds a ``builtin_interfaces``
message, and imports it then."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from builtin_interfaces.msg import Time

#: Range of ``builtin_interfaces/Time.sec`` (int32) and ``nanosec`` (uint32) on the wire.
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1
UINT32_MAX = 2**32 - 1
NSEC_PER_SEC = 1_000_000_000


def stamp_to_sec(stamp: Time) -> float:
    """Seconds of a ``builtin_interfaces/Time``.

    Never raises on a wire value: any int32 ``sec`` and uint32 ``nanosec`` (even one of
    10^9 or more, which a valid stamp never has) give a finite float. Whether the stamp
    is acceptable is :func:`rsc_common.validation.check_stamp`'s question.
    """
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def sec_to_stamp(t: float) -> Time:
    """``builtin_interfaces/Time`` of ``t`` seconds, rounded to the nanosecond.

    Raises
    ------
    ValueError
        If ``t`` is not finite, negative, or beyond the int32 seconds of the message
        (it would wrap to 1901). A node turns this into a dropped message, never a crash.
    """
    t = float(t)
    if not math.isfinite(t):
        raise ValueError(f"time must be finite, got {t!r} s")
    ns = round(t * 1e9)
    if ns < 0:
        raise ValueError(f"time must be >= 0, got {t!r} s")
    sec, nanosec = divmod(ns, NSEC_PER_SEC)
    if sec > INT32_MAX:
        raise ValueError(f"time must be < 2^31 s (int32 seconds of builtin_interfaces/Time), got {t!r} s")
    from builtin_interfaces.msg import Time

    return Time(sec=sec, nanosec=nanosec)


def stamp_to_ns(stamp: Time) -> int:
    """Integer nanoseconds of a stamp (exact for any int32/uint32 pair)."""
    return int(stamp.sec) * NSEC_PER_SEC + int(stamp.nanosec)


def matrix_from(data: Sequence[float], rows: int, cols: int, what: str) -> np.ndarray:
    """Row-major ``float64[]`` to an array of shape (rows, cols), checking the length."""
    arr = np.asarray(data, dtype=float)
    if arr.size != rows * cols:
        raise ValueError(f"{what}: expected {rows}x{cols}={rows * cols} values, got {arr.size}")
    return arr.reshape(rows, cols)


class NamedOrder:
    """Reorders named vectors (``JointState.position``, ``TorqueCommand.effort``) into a
    fixed name order, with the index cached per incoming name tuple.

    Parameters
    ----------
    target : sequence of str
        The order wanted (e.g. JOINT_NAMES).
    what, unit : str
        How the reasons name the message and its values ("joint state", "positions").
    """

    def __init__(self, target: Sequence[str], what: str, unit: str) -> None:
        self.target = tuple(target)
        self.what, self.unit = what, unit
        self._index: dict[tuple[str, ...], np.ndarray | None] = {}

    def reorder(self, names: Sequence[str], values: Sequence[float]) -> tuple[np.ndarray | None, str]:
        """(values in target order, "") or (None, why the message is unusable)."""
        names = tuple(names)
        if len(values) != len(names):
            return None, f"{self.what} with {len(names)} names but {len(values)} {self.unit}"
        order = self._index.get(names, False)
        if order is False:
            where = {n: i for i, n in enumerate(names)}
            idx = [where.get(n) for n in self.target]
            order = self._index[names] = None if None in idx else np.asarray(idx, dtype=int)
        if order is None:
            return None, f"{self.what} lacks joints {sorted(set(self.target) - set(names))}"
        out = np.asarray(values, dtype=float)[order]
        if not np.isfinite(out).all():
            return None, f"{self.what} with non-finite {self.unit}"
        return out, ""
