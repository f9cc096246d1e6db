"""Conversions between ROS messages and numpy / float seconds."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Time


def stamp_to_sec(stamp: Time) -> float:
    """Seconds of a ``builtin_interfaces/Time``."""
    return stamp.sec + stamp.nanosec * 1e-9


def sec_to_stamp(t: float) -> Time:
    """``builtin_interfaces/Time`` of ``t`` seconds (t >= 0), rounded to the nanosecond."""
    ns = round(t * 1e9)
    if ns < 0:
        raise ValueError(f"time must be >= 0, got {t!r} s")
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def stamp_to_ns(stamp: Time) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def matrix_from(data: Sequence[float], rows: int, cols: int, what: str) -> np.ndarray:
    """Row-major ``float64[]`` to an array of shape (rows, cols), checking the length."""
    arr = np.asarray(data, dtype=float)
    if arr.size != rows * cols:
        raise ValueError(f"{what}: expected {rows}x{cols}={rows * cols} values, got {arr.size}")
    return arr.reshape(rows, cols)
