"""Message types for bag I/O without ROS: the rosbags typestore of ROS 2 Jazzy plus every
rsc_msgs message, and a message back-end on its dataclasses."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from rsc_description.paths import shipped_path


def rsc_msgs_dir() -> Path:
    """Folder of the rsc_msgs .msg files (installed share folder, else the source tree)."""
    p = shipped_path("rsc_msgs", "msg", Path(__file__).resolve().parents[2] / "rsc_msgs")
    if p.is_dir():
        return p
    raise FileNotFoundError("rsc_msgs message definitions not found (ament index or source tree)")


@lru_cache(maxsize=1)
def typestore() -> Any:
    """rosbags typestore: ROS 2 Jazzy types plus every rsc_msgs message."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    types: dict = {}
    for f in sorted(rsc_msgs_dir().glob("*.msg")):
        types.update(get_types_from_msg(f.read_text(encoding="utf-8"), f"rsc_msgs/msg/{f.stem}"))
    ts.register(types)
    return ts


class RosbagsTypes:
    """Message back-end on rosbags dataclasses (used by :mod:`rsc_sim_bridge.messages` to
    build messages for a bag without rclpy)."""

    def __init__(self) -> None:
        self.ts = typestore()
        self._cache: dict[str, Any] = {}

    def __call__(self, typename: str) -> Any:
        t = self._cache.get(typename)
        if t is None:
            t = self._cache[typename] = self.ts.types[typename]
        return t

    @staticmethod
    def f64(x: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(x, dtype=np.float64)

    @staticmethod
    def f32(x: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(x, dtype=np.float32)

    def serialize(self, msg: Any, typename: str) -> bytes:
        return bytes(self.ts.serialize_cdr(msg, typename))
