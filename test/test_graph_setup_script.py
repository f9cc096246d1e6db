"""`make setup` fails with a message that says what is missing and what to do; it takes the
lock file of its Python's version and refuses a version that has none (fake interpreters,
no network)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def workspace(tmp_path: Path) -> Path:
    """A bare copy of the setup machinery (tools/ + the locks), no packages."""
    shutil.copytree(ROOT / "tools", tmp_path / "tools")
    for f in ("requirements.lock", "requirements-py312.lock", "requirements-sim.in"):
        shutil.copy(ROOT / f, tmp_path / f)
    return tmp_path


# A fake CPython X.Y: it answers every `-c` with its version (the setup's version query;
# `import venv, ensurepip` passes), `-m venv DIR` makes DIR/bin/python a copy of itself,
# and its pip fails at once, naming what it was asked to install.
FAKE_PYTHON = """#!/bin/sh
if [ "$1" = -m ] && [ "$2" = venv ]; then mkdir -p "$3/bin" && cp "$0" "$3/bin/python" && exit 0; fi
if [ "$1" = -m ] && [ "$2" = pip ]; then shift 2; echo "ERROR: fake pip $*"; exit 1; fi
echo {version}
"""


def _fake_python(where: Path, version: str, name: str | None = None) -> Path:
    where.mkdir(parents=True, exist_ok=True)
    exe = where / (name or f"python{version}")
    exe.write_text(FAKE_PYTHON.format(version=version))
    exe.chmod(0o755)
    return exe


def _setup(ws: Path, **env: str) -> subprocess.CompletedProcess:
    e = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "RSC_PYTHON")}
    e.update(env)
    return subprocess.run(["bash", str(ws / "tools" / "setup.sh")], capture_output=True, text=True, env=e, timeout=300)


SUPPORTED = "Supported versions (one lock file each): 3.11 (requirements.lock), 3.12 (requirements-py312.lock)."


def test_wrong_interpreter_is_named(workspace):
    r = _setup(workspace, RSC_PYTHON="/nonexistent/python3.11")
    assert r.returncode == 1
    assert "RSC_PYTHON=/nonexistent/python3.11 is not a working CPython interpreter" in r.stderr
    assert SUPPORTED in r.stderr
    assert "Traceback" not in r.stderr


def test_a_python_without_a_lock_is_refused_with_the_supported_versions(workspace, tmp_path):
    py = _fake_python(tmp_path / "bin", "3.13")
    r = _setup(workspace, RSC_PYTHON=str(py))
    assert r.returncode == 1
    assert f"RSC_PYTHON={py} is CPython 3.13, which has no lock file here." in r.stderr
    assert SUPPORTED in r.stderr and f"make lock PYTHON={py}" in r.stderr
    assert not (workspace / ".venv").exists()


@pytest.mark.parametrize(("version", "lock"), [("3.11", "requirements.lock"), ("3.12", "requirements-py312.lock")])
def test_the_lock_is_chosen_by_the_version(workspace, tmp_path, version, lock):
    py = _fake_python(tmp_path / "bin", version)
    r = _setup(workspace, RSC_PYTHON=str(py))
    assert f"creating {workspace}/.venv with {py} (CPython {version}, pins: {lock})" in r.stdout
    # The fake pip fails at once: the setup says which lock it was installing.
    assert r.returncode == 1 and f"pip install -r {lock} failed" in r.stderr, r.stderr
    assert f"-r {workspace}/{lock}" in r.stderr
    # Again without RSC_PYTHON: the venv's version keeps its lock.
    r = _setup(workspace)
    assert r.returncode == 1 and f"pip install -r {lock} failed" in r.stderr, r.stderr


def test_a_lock_file_makes_its_version_supported(workspace, tmp_path):
    (workspace / "requirements-py313.lock").write_text("# a future Python\n")
    py = _fake_python(tmp_path / "bin", "3.13")
    r = _setup(workspace, RSC_PYTHON=str(py))
    assert "(CPython 3.13, pins: requirements-py313.lock)" in r.stdout
    assert r.returncode == 1 and "pip install -r requirements-py313.lock failed" in r.stderr, r.stderr


def test_the_search_takes_python311_first(workspace, tmp_path):
    bindir = tmp_path / "bin"
    _fake_python(bindir, "3.11")
    _fake_python(bindir, "3.12")
    r = _setup(workspace, PATH=f"{bindir}:{os.environ['PATH']}")
    assert f"with {bindir}/python3.11 (CPython 3.11, pins: requirements.lock)" in r.stdout, r.stdout + r.stderr


def test_the_venv_check_follows_the_chosen_version(workspace, tmp_path):
    _fake_python(workspace / ".venv" / "bin", "3.11", name="python")
    py312 = _fake_python(tmp_path / "bin", "3.12")
    r = _setup(workspace, RSC_PYTHON=str(py312))
    assert r.returncode == 1
    assert f"{workspace}/.venv has CPython 3.11, not 3.12 (RSC_PYTHON={py312})" in r.stderr
    assert f"rm -rf .venv && RSC_PYTHON={py312} make setup" in r.stderr
    # A venv of a version without a lock is refused too.
    _fake_python(workspace / ".venv" / "bin", "3.10", name="python")
    r = _setup(workspace)
    assert r.returncode == 1 and ".venv has CPython 3.10, which has no lock file here" in r.stderr
    assert SUPPORTED in r.stderr


def test_each_lock_pins_every_requirement_and_the_simulator_only_where_it_has_a_wheel():
    def names(path: Path) -> set[str]:
        out = set()
        for line in path.read_text().splitlines():
            line = line.split("#")[0].strip()
            if line and not line.startswith("-"):
                out.add(re.split(r"[\[=<>; ]", line)[0].lower().replace("_", "-"))
        return out

    product, sim = names(ROOT / "requirements.in"), names(ROOT / "requirements-sim.in")
    assert sim == {"pybullet"} and not product & sim
    py311, py312 = names(ROOT / "requirements.lock"), names(ROOT / "requirements-py312.lock")
    assert product <= py311 and product <= py312, (product - py311, product - py312)
    assert "pybullet" in py311 and "pybullet" not in py312


def test_broken_venv_says_how_to_recover(workspace):
    bindir = workspace / ".venv" / "bin"
    bindir.mkdir(parents=True)
    (bindir / "python").write_text("#!/bin/sh\nexit 1\n")
    (bindir / "python").chmod(0o755)
    r = _setup(workspace)
    assert r.returncode == 1
    assert "is broken" in r.stderr and "rm -rf .venv && make setup" in r.stderr


def test_no_package_index_is_reported_as_such(workspace):
    # An index on a closed local port: pip fails at once, as without network.
    r = _setup(
        workspace,
        PIP_INDEX_URL="http://127.0.0.1:9/simple",
        PIP_FIND_LINKS="",
        PIP_NO_CACHE_DIR="1",
        PIP_RETRIES="0",
        PIP_TIMEOUT="2",
    )
    assert r.returncode == 1
    assert "could not download the pinned packages" in r.stderr
    assert "reach the Python package index" in r.stderr
    assert "Traceback" not in r.stderr
