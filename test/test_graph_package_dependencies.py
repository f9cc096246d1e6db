"""Every package.xml declares what its package imports, and no product package depends on
the simulator or the experiment harnesses.

The imports are read from the sources (every ``import`` statement, those inside functions
too), so a lazy import is a dependency like any other. A module's code needs an
``exec_depend`` (or ``depend``); a test's, a ``test_depend`` or an ``exec_depend``.
Dependency keys are rosdep keys where rosdep has one (``python3-numpy``, ``pinocchio``)
and the pip name otherwise (``rosbags``, ``mcap``): see :data:`KEYS`.
"""

from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = sorted(p.parent for p in ROOT.glob("rsc_*/package.xml"))

#: Import name -> dependency key, for everything that is not a ROS package of that name.
KEYS = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "mpl_toolkits": "python3-matplotlib",
    "torch": "python3-torch",
    "tqdm": "python3-tqdm",
    "pytest": "python3-pytest",
    "hypothesis": "python3-hypothesis",
    "pinocchio": "pinocchio",
    "proxsuite": "proxsuite",
    # pip only (no rosdep key): the names requirements.in installs
    "pybullet": "pybullet",
    "pybullet_data": "pybullet",
    "pybullet_utils": "pybullet",
    "mcap": "mcap",
    "mcap_ros2": "mcap-ros2-support",
    "rosbags": "rosbags",
    "cvxpy": "cvxpy",
    "osqp": "osqp",
    "clarabel": "clarabel",
}
#: ROS packages imported under their own name.
ROS = {"rclpy", "rcl_interfaces", "builtin_interfaces", "ament_index_python", "launch", "launch_ros",
       "rosidl_runtime_py", "rpyutils", "domain_coordinator"}
#: The product: what runs on a robot. None may need the simulator or the harnesses.
PRODUCT = {"rsc_common", "rsc_msgs", "rsc_description", "rsc_sensing", "rsc_slip_detector", "rsc_grasp_model",
           "rsc_controller", "rsc_bag"}
SIMULATION = {"rsc_sim_bridge", "rsc_experiments", "pybullet"}


def declared(pkg: Path) -> dict[str, set[str]]:
    """{"exec": keys, "test": keys} of a package.xml (``depend`` counts as both)."""
    out: dict[str, set[str]] = {"exec": set(), "test": set(), "build": set()}
    for el in ET.parse(pkg / "package.xml").getroot():
        kind = {"depend": ("exec", "test", "build"), "exec_depend": ("exec",), "test_depend": ("test",),
                "build_depend": ("build",), "buildtool_depend": ("build",)}.get(el.tag, ())
        for k in kind:
            out[k].add((el.text or "").strip())
    return out


def imported(files: list[Path]) -> dict[str, set[str]]:
    """Top-level import names of ``files`` (absolute imports only) -> the files importing them."""
    out: dict[str, set[str]] = {}
    for f in files:
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"), str(f))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for n in names:
                out.setdefault(n.split(".")[0], set()).add(str(f.relative_to(ROOT)) if f.is_relative_to(ROOT) else str(f))
    return out


def key_of(name: str) -> str | None:
    """The dependency key of an import name; None for the standard library."""
    if name in sys.stdlib_module_names or name == "__future__":
        return None
    if name in KEYS:
        return KEYS[name]
    if name.startswith("rsc_") or name in ROS or name.endswith(("_msgs", "_interfaces")):
        return name
    raise AssertionError(f"import {name!r}: unknown third-party module; add its dependency key to KEYS")


def sources(pkg: Path) -> list[Path]:
    return sorted(p for p in (pkg / pkg.name).rglob("*.py")) + sorted((pkg / "launch").glob("*.py"))


def _tests(pkg: Path) -> list[Path]:
    return sorted((pkg / "test").rglob("*.py"))


def test_the_workspace_has_the_packages_this_test_checks():
    names = {p.name for p in PACKAGES}
    assert names >= PRODUCT and {"rsc_sim_bridge", "rsc_experiments", "rsc_bringup"} <= names, names
    assert all(sources(p) for p in PACKAGES if p.name != "rsc_msgs")  # the scan finds the code


@pytest.mark.parametrize("pkg", PACKAGES, ids=lambda p: p.name)
def test_every_import_is_declared_in_package_xml(pkg):
    deps = declared(pkg)
    missing = []
    for kind, files, allowed in (("exec_depend", sources(pkg), deps["exec"]),
                                 ("test_depend", _tests(pkg), deps["exec"] | deps["test"])):
        for name, where in sorted(imported(files).items()):
            key = key_of(name)
            if key is not None and key != pkg.name and key not in allowed:
                missing.append(f"{kind} {key} (import {name} in {', '.join(sorted(where)[:3])})")
    assert not missing, f"{pkg.name}/package.xml lacks:\n  " + "\n  ".join(missing)


def _closure(name: str, kinds: tuple[str, ...]) -> set[str]:
    by_name = {p.name: p for p in PACKAGES}
    seen: set[str] = set()
    todo = [name]
    while todo:
        n = todo.pop()
        if n not in by_name:
            continue
        deps = declared(by_name[n])
        for k in (kinds if n == name else ("exec",)):  # a dependency's tests are not ours
            for d in deps[k] - seen:
                seen.add(d)
                todo.append(d)
    return seen


@pytest.mark.parametrize("name", sorted(PRODUCT), ids=str)
def test_no_product_package_needs_the_simulator(name):
    """Neither at run time nor for its tests, directly or through another package: the
    product installs and is tested on a robot's computer without pybullet."""
    bad = _closure(name, ("exec", "test")) & SIMULATION
    assert not bad, f"{name} depends on {sorted(bad)}"


def test_the_checks_catch_an_undeclared_import(tmp_path):
    """The scan sees a lazy import inside a function, and the check names it."""
    pkg = tmp_path / "rsc_probe"
    (pkg / "rsc_probe").mkdir(parents=True)
    (pkg / "package.xml").write_text("<package format='3'><name>rsc_probe</name>"
                                     "<exec_depend>python3-numpy</exec_depend></package>")
    (pkg / "rsc_probe" / "m.py").write_text("import numpy\n\ndef f():\n    import scipy.signal\n")
    names = {key_of(n) for n in imported(sorted((pkg / "rsc_probe").glob("*.py")))}
    assert names == {"python3-numpy", "python3-scipy"}
    assert names - declared(pkg)["exec"] == {"python3-scipy"}
