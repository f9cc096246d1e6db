"""Repair the CMake exports of the ROS 2 Jazzy wheels (ENVIRONMENT.md, quirk 2).

The wheels were built on a manylinux image and their exported CMake files name that
machine's Python and numpy include directories, which CMake then refuses ("includes
non-existent path"). Rewrite them to this interpreter's directories. Idempotent.
"""

from __future__ import annotations

import re
import sys
import sysconfig
from pathlib import Path

import numpy

# The manylinux build image's interpreters: /opt/python/cp311-cp311 for the 3.11 wheels,
# /opt/python/cp312-cp312 for the 3.12 ones (any cpXY-cpXY[t] matches).
_PREFIX = r"/opt/python/cp3\d+-cp3\d+t?"
BUILD_NP_INCLUDE = re.compile(_PREFIX + r"/lib/python3\.\d+t?/site-packages/numpy/_core/include")
BUILD_PY_INCLUDE = re.compile(_PREFIX + r"/include/python3\.\d+t?")


def main(venv: str) -> int:
    py_include = sysconfig.get_paths()["include"]
    np_include = numpy.get_include()
    fixed = 0
    for path in sorted(Path(venv, "share").glob("*/cmake/*.cmake")):
        text = path.read_text(encoding="utf-8", errors="surrogateescape")
        if "/opt/python/cp3" not in text:
            continue
        # numpy first: its path starts with the Python prefix of the build machine.
        new = BUILD_PY_INCLUDE.sub(lambda _: py_include, BUILD_NP_INCLUDE.sub(lambda _: np_include, text))
        if new == text:
            continue
        path.write_text(new, encoding="utf-8", errors="surrogateescape")
        fixed += 1
    if fixed:
        print(f"[setup] repaired {fixed} CMake export file(s) of the ROS wheels")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else sys.prefix))
