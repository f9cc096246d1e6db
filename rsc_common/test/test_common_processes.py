"""DirClaim: one run per folder, released at its end or with its process."""

import subprocess
import sys

import pytest

from rsc_common.processes import DirClaim, DirInUse


def test_a_second_claim_on_a_held_folder_is_refused_with_the_holder_named(tmp_path):
    first = DirClaim(tmp_path / "run")
    first.acquire()
    assert first.held and (tmp_path / "run").is_dir()
    second = DirClaim(tmp_path / "run")
    with pytest.raises(DirInUse, match=r"run is in use by another run \(pid \d+\).*--work-dir"):
        second.acquire()
    assert not second.held
    first.release()
    second.acquire()  # free again once the first run released it
    assert second.held
    second.release()


def test_another_folder_is_not_affected(tmp_path):
    a, b = DirClaim(tmp_path / "a"), DirClaim(tmp_path / "b")
    a.acquire()
    b.acquire()
    assert a.held and b.held
    a.release()
    b.release()


def test_a_claim_dies_with_its_process(tmp_path):
    """A run that is killed leaves no stale claim: the lock goes with its process."""
    code = (
        "import sys; from rsc_common.processes import DirClaim; "
        f"claim = DirClaim({str(tmp_path)!r}); claim.acquire(); print('held', flush=True); sys.stdin.read()"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "held"
        with pytest.raises(DirInUse, match=f"pid {proc.pid}"):
            DirClaim(tmp_path).acquire()
    finally:
        proc.kill()
        proc.wait()
    claim = DirClaim(tmp_path)
    claim.acquire()
    assert claim.held
    claim.release()
