"""Processes of the workspace's executables: resolved, started and stopped the way
``ros2 run`` and a launch file do, and a bounded wait on a condition.

Used by the runners (``rsc_bringup.runner``, the replay of ``rsc_slip_detector``) and by
the tests; test-only helpers are in :mod:`rsc_common.testing`.
"""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO

from ament_index_python.packages import get_package_prefix


def executable_path(package: str, executable: str) -> Path:
    """Resolve an executable exactly as ``ros2 run`` does."""
    path = Path(get_package_prefix(package)) / "lib" / package / executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise FileNotFoundError(f"no executable {executable!r} in package {package!r} (looked at {path})")
    return path


class DirInUse(RuntimeError):
    """Another run holds the folder (:class:`DirClaim`)."""


class DirClaim:
    """An exclusive claim on a run's folder for as long as the run lasts.

    Two runs writing one folder overwrite each other's parameter file and logs: the nodes of
    the later one may start with the earlier one's parameters (another model, another
    scenario) and nothing says so. A claim is an advisory ``flock`` on ``<folder>/.claim``,
    released by :meth:`release` or when the process ends (a crashed run leaves no stale
    claim). The file keeps the pid of the holder, for the error message.
    """

    FILE = ".claim"

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self._file: IO[str] | None = None

    def acquire(self) -> None:
        """Claim the folder (creating it).

        Raises
        ------
        DirInUse
            If another process (or another claim in this one) holds it.
        """
        if self._file is not None:
            return
        self.folder.mkdir(parents=True, exist_ok=True)
        f = open(self.folder / self.FILE, "a+")  # noqa: SIM115 - held open for the claim's lifetime
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            holder = f.read().strip() or "unknown"
            f.close()
            raise DirInUse(
                f"{self.folder} is in use by another run (pid {holder}); give this run a folder of its own "
                "(--work-dir) or wait for the other to end"
            ) from None
        f.seek(0)
        f.truncate()
        f.write(f"{os.getpid()}\n")
        f.flush()
        self._file = f

    def release(self) -> None:
        if self._file is not None:
            fcntl.flock(self._file, fcntl.LOCK_UN)
            self._file.close()
            self._file = None

    @property
    def held(self) -> bool:
        return self._file is not None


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
