"""The rsc command line without the simulator (a Python with no pybullet wheel): a command
that needs it says so in one line and exits 2, the help marks it, the others work."""

from __future__ import annotations

import sys
from importlib.metadata import EntryPoint

import pytest

from rsc_bringup import cli

MODULE = '''
"""Fake commands."""

from rsc_bringup.cli import needs_simulator


def plain(argv):
    """A command that needs no simulator."""
    return 0


def simulated(argv):
    """A command that imports the simulator when it runs."""
    import pybullet  # noqa: F401

    return 0


@needs_simulator
def graph_with_sim(argv):
    """A command whose simulator runs in another process."""
    return 0


def broken(argv):
    """A command with another missing module."""
    import no_such_module_rsc  # noqa: F401

    return 0
'''


@pytest.fixture
def commands(tmp_path, monkeypatch):
    (tmp_path / "rsc_fake_cmds.py").write_text(MODULE)
    (tmp_path / "rsc_fake_sim_cmds.py").write_text('"""Imports the simulator at load."""\nimport pybullet_data\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    # pybullet may be installed here (3.11): hide it as a Python without its wheel would.
    for name in cli.SIMULATOR_MODULES:
        monkeypatch.setitem(sys.modules, name, None)
    eps = {
        "plain": EntryPoint("plain", "rsc_fake_cmds:plain", cli.GROUP),
        "simulated": EntryPoint("simulated", "rsc_fake_cmds:simulated", cli.GROUP),
        "broken": EntryPoint("broken", "rsc_fake_cmds:broken", cli.GROUP),
        "graph_with_sim": EntryPoint("graph_with_sim", "rsc_fake_cmds:graph_with_sim", cli.GROUP),
        "sim.at_load": EntryPoint("sim.at_load", "rsc_fake_sim_cmds:run", cli.GROUP),
    }
    monkeypatch.setattr(cli, "_commands", lambda: eps)
    return eps


def test_a_command_that_needs_the_simulator_says_so(commands, capsys):
    assert cli.main(["plain"]) == 0
    for argv, shown in ((["simulated"], "simulated"), (["sim", "at_load", "--x"], "sim at_load"),
                        (["graph_with_sim"], "graph_with_sim")):
        assert cli.main(argv) == 2
        err = capsys.readouterr().err
        assert err == f"rsc {shown}: {cli.NO_SIMULATOR}\n"
    # Another missing module is not the simulator's: its error is not hidden.
    with pytest.raises(ModuleNotFoundError, match="no_such_module_rsc"):
        cli.main(["broken"])


def test_the_help_marks_the_commands_that_need_the_simulator(commands, capsys):
    assert cli.main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "sim at_load" in out and "(needs the simulator: pybullet is not installed)" in out
    assert "A command that needs no simulator." in out
