"""`make setup` fails with a message that says what is missing and what to do."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def workspace(tmp_path: Path) -> Path:
    """A bare copy of the setup machinery (tools/ + the lock), no packages."""
    shutil.copytree(ROOT / "tools", tmp_path / "tools")
    shutil.copy(ROOT / "requirements.lock", tmp_path / "requirements.lock")
    return tmp_path


def _setup(ws: Path, **env: str) -> subprocess.CompletedProcess:
    e = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "RSC_PYTHON")}
    e.update(env)
    return subprocess.run(["bash", str(ws / "tools" / "setup.sh")], capture_output=True, text=True, env=e, timeout=300)


def test_wrong_interpreter_is_named(workspace):
    r = _setup(workspace, RSC_PYTHON="/nonexistent/python3.11")
    assert r.returncode == 1
    assert "RSC_PYTHON=/nonexistent/python3.11 is not a working CPython 3.11" in r.stderr
    assert "Traceback" not in r.stderr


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
