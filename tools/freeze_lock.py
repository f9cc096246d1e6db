"""Print exact pins of the wheels installed in this environment, for requirements.lock.

`pip freeze` also lists the Python packages that the ROS wheels embed as .egg-info
(action_msgs, geometry_msgs, ...); those are not on the package index, so keep only the
distributions installed from wheels (.dist-info) and leave out pip and wheel (setuptools stays pinned: colcon builds with it).
"""

from __future__ import annotations

import sys
from importlib.metadata import distributions

SKIP = {"pip", "wheel"}


def main(regenerate: str = "make lock") -> None:
    pins = set()
    for d in distributions():
        path = getattr(d, "_path", None)
        name = d.metadata["Name"]
        if path is None or not str(path).endswith(".dist-info") or name.lower() in SKIP:
            continue
        pins.add(f"{name}=={d.version}")
    print("# Exact pins of every Python package of the RSC workspace (from a working setup).")
    print(f"# Edit requirements.in, then regenerate with: {regenerate}")
    for p in sorted(pins, key=str.lower):
        print(p)


if __name__ == "__main__":
    main(*sys.argv[1:2])
