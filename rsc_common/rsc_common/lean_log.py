"""A node's log calls without rclpy's per-call source inspection: ~6 us instead of 0.3-40 ms.

rclpy's ``RcutilsLogger.log`` identifies its caller at every call with
``inspect.getframeinfo``, which reads source lines and, through ``inspect.getmodule``, walks
``sys.modules``: measured here (``./rsc bench log``), in a process that has imported torch
and scipy as the detector has, the first call of a process takes ~25-40 ms of CPU and each
later one ~0.35 ms. A node that warns in its message callback then stalls its stream: the
controller's first warning froze it for ~40 ms, and its depth-10 slip-state queue lost ~25
slip states (``./rsc bench graph --modes alone:internal_force_controller``, issue 11).

:class:`LeanLogger` sends a plain call (no ``throttle_duration_sec``, ``once`` or
``skip_first``) straight to rcutils, as rclpy does in the end: the same severity check,
the same output and ``/rosout`` record, with the caller's function, file and line taken
from the frame itself. A call with filter arguments goes through rclpy's own path
unchanged. :func:`lean_logging` switches a node's logger (the object the node and its
helpers already hold) to it; :func:`rsc_common.node_runtime.spin` does so for every node
it spins.
"""

from __future__ import annotations

import sys
from typing import Any

import rclpy.impl.rcutils_logger as _rcutils_logger
import rclpy.logging
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.impl.rcutils_logger import RcutilsLogger
from rclpy.logging import LoggingSeverity
from rclpy.node import Node

#: Frames skipped to find the caller: rclpy's logger methods (``warning`` calls ``log``) and this module.
_INTERNAL = frozenset({_rcutils_logger.__file__, rclpy.logging.__file__, __file__})


class LeanLogger(RcutilsLogger):
    """An ``RcutilsLogger`` whose plain calls skip rclpy's caller inspection (see the module)."""

    def log(self, message: Any, severity: Any, **kwargs: Any) -> bool:
        if kwargs:  # a logging filter (throttle, once, skip_first) or another logger name: rclpy's path
            return super().log(message, severity, **kwargs)
        severity = LoggingSeverity(severity)
        if not _rclpy.rclpy_logging_logger_is_enabled_for(self.name, severity):
            return False
        frame = sys._getframe(1)
        while frame.f_back is not None and frame.f_code.co_filename in _INTERNAL:
            frame = frame.f_back
        code = frame.f_code
        _rclpy.rclpy_logging_rcutils_log(severity, self.name, str(message), code.co_name, code.co_filename,
                                         frame.f_lineno)
        return True

    def get_child(self, name: str) -> LeanLogger:
        child = super().get_child(name)
        child.__class__ = LeanLogger
        return child


def lean_logging(node: Node) -> LeanLogger:
    """Switch ``node``'s logger to :class:`LeanLogger` in place (every holder of it sees the
    switch) and return it."""
    logger = node.get_logger()
    if isinstance(logger, RcutilsLogger) and not isinstance(logger, LeanLogger):
        logger.__class__ = LeanLogger
    return logger
