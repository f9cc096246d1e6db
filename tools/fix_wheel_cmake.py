"""Repair the CMake exports of the ROS 2 Jazzy wheels (ENVIRONMENT.md, quirk 2).

The wheels were built on a manylinux image and their exported CMake files name that
machine's Python and numpy include directories, which CMake then refuses ("includes
non-existent path"). Rewrite them to this interpreter's directories. Idempotent.
"""

from __future__ import annotations

import sys
import sysconfig
from pathlib import Path

import numpy

BUILD_PY_INCLUDE = "/opt/python/cp311-cp311/include/python3.11"
BUILD_NP_INCLUDE = "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"


def main(venv: str) -> int:
    py_include = sysconfig.get_paths()["include"]
    np_include = numpy.get_include()
    fixed = 0
    for path in sorted(Path(venv, "share").glob("*/cmake/*.cmake")):
        text = path.read_text(encoding="utf-8", errors="surrogateescape")
        if BUILD_PY_INCLUDE not in text and BUILD_NP_INCLUDE not in text:
            continue
        # numpy first: its path starts with the Python prefix of the build machine.
        new = text.replace(BUILD_NP_INCLUDE, np_include).replace(BUILD_PY_INCLUDE, py_include)
        path.write_text(new, encoding="utf-8", errors="surrogateescape")
        fixed += 1
    if fixed:
        print(f"[setup] repaired {fixed} CMake export file(s) of the ROS wheels")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else sys.prefix))
