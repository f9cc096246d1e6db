"""Processes of the workspace's executables: resolved, started and stopped the way
``ros2 run`` and a launch file do, and a bounded wait on a condition.

Used by the runners (``rsc_bringup.runner``, the replay of ``rsc_slip_detector``) and by
the tests; test-only helpers are in :mod:`rsc_common.testing`.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

from ament_index_python.packages import get_package_prefix


def executable_path(package: str, executable: str) -> Path:
    """Resolve an executable exactly as ``ros2 run`` does."""
    path = Path(get_package_prefix(package)) / "lib" / package / executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise FileNotFoundError(f"no executable {executable!r} in package {package!r} (looked at {path})")
    return path


def list_executables(package: str) -> list[str]:
    libdir = Path(get_package_prefix(package)) / "lib" / package
    if not libdir.is_dir():
        return []
    return sorted(p.name for p in libdir.iterdir() if p.is_file() and os.access(p, os.X_OK))


def start_node(
    package: str,
    executable: str,
    ros_args: list[str] | None = None,
    env: dict[str, str] | None = None,
    log_path: Path | None = None,
) -> subprocess.Popen:
    """Start ``package/executable`` as its own process with ``--ros-args`` appended.

    Its stdout and stderr go to ``log_path``, or, without one, to this process's stdout
    (never to a pipe nobody drains: a full pipe would block the node's logging).
    """
    cmd = [str(executable_path(package, executable))]
    if ros_args:
        cmd += ["--ros-args", *ros_args]
    if log_path is None:
        return subprocess.Popen(cmd, stderr=subprocess.STDOUT, env=env or os.environ.copy())
    with open(log_path, "wb") as out:  # the child holds its own descriptor
        return subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env or os.environ.copy())


def stop_process(proc: subprocess.Popen, timeout: float = 10.0) -> int:
    """SIGINT, wait up to ``timeout`` seconds, then SIGKILL; return the exit code."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            return -9
    return proc.returncode


def wait_for(condition: Callable[[], bool], timeout: float, spin: Callable[[], None] | None = None) -> bool:
    """Poll ``condition`` (spinning ``spin`` between polls) until true or ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        if spin is not None:
            spin()
        else:
            time.sleep(0.02)
    return condition()
