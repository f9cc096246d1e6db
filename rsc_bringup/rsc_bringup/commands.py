"""Basic ``rsc`` commands: run one node as ``ros2 run`` would, list the installed nodes."""

from __future__ import annotations

import argparse
import os
import sys

from ament_index_python.packages import get_packages_with_prefixes

from rsc_common.processes import executable_path, list_executables


def run(argv: list[str]) -> int:
    """Run one node executable (like `ros2 run PKG EXE [--ros-args ...]`)."""
    if not argv or argv[0] in ("-h", "--help"):
        print("usage: rsc run PACKAGE EXECUTABLE [--ros-args ...]\n\n"
              "Resolves PACKAGE's prefix in the ament index and executes lib/PACKAGE/EXECUTABLE\n"
              "with the remaining arguments, exactly as `ros2 run` does on a full ROS install.")
        return 0 if argv else 2
    if len(argv) < 2:
        print("rsc run: need PACKAGE and EXECUTABLE (see 'rsc nodes')", file=sys.stderr)
        return 2
    try:
        path = executable_path(argv[0], argv[1])
    except (FileNotFoundError, KeyError, LookupError) as exc:
        print(f"rsc run: {exc}", file=sys.stderr)
        return 2
    os.execv(str(path), [str(path), *argv[2:]])
    return 0  # not reached


def nodes(argv: list[str]) -> int:
    """List the node executables of the RSC packages (what `rsc run` and `ros2 run` accept)."""
    argparse.ArgumentParser(prog="rsc nodes", description=nodes.__doc__).parse_args(argv)
    for pkg in sorted(p for p in get_packages_with_prefixes() if p.startswith("rsc_")):
        for exe in list_executables(pkg):
            print(f"{pkg} {exe}")
    return 0
