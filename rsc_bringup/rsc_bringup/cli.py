"""The ``rsc`` command line: one entry point that dispatches to the packages' commands.

Each package registers its subcommands in the ``rsc.commands`` entry-point group of its
setup.py, as ``"name = module:function"`` (``function(argv: list[str]) -> int``). A dotted
name (``bench.grasp``) becomes a two-word command (``rsc bench grasp``). The first line of
the function's docstring is its help text.
"""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Callable
from importlib.metadata import EntryPoint, entry_points

GROUP = "rsc.commands"

#: The simulator's modules: an optional extra (requirements-sim.in), absent on a Python
#: without a pybullet wheel unless `RSC_WITH_SIM=1 make setup` built it.
SIMULATOR_MODULES = ("pybullet", "pybullet_data")
NO_SIMULATOR = (
    "needs the simulator (pybullet), which is not installed for this Python; "
    "RSC_WITH_SIM=1 make setup builds it from source"
)


def _needs_simulator(exc: BaseException) -> bool:
    return isinstance(exc, ModuleNotFoundError) and (exc.name or "").split(".")[0] in SIMULATOR_MODULES


def simulator_installed() -> bool:
    """Whether pybullet can be imported (without importing it)."""
    return importlib.util.find_spec(SIMULATOR_MODULES[0]) is not None


def needs_simulator(func: Callable[[list[str]], int]) -> Callable[[list[str]], int]:
    """Mark a command that runs the simulator, maybe in another process (a graph's
    sim_bridge): without pybullet, :func:`main` says so before running it."""
    func.needs_simulator = True  # type: ignore[attr-defined]
    return func


def _commands() -> dict[str, EntryPoint]:
    return {ep.name: ep for ep in entry_points(group=GROUP)}


def _summary(ep: EntryPoint) -> str:
    try:
        doc = ep.load().__doc__ or ""
    except Exception as exc:  # noqa: BLE001 - a broken plugin must not hide the others
        if _needs_simulator(exc):
            return "(needs the simulator: pybullet is not installed)"
        return f"(cannot load {ep.value}: {exc})"
    return doc.strip().splitlines()[0] if doc.strip() else ""


def usage(cmds: dict[str, EntryPoint]) -> str:
    lines = [
        "usage: rsc COMMAND [ARGS...]",
        "",
        "Reactive Slip Control: the command line of the RSC workspace.",
        "",
        "commands:",
    ]
    width = max((len(n.replace(".", " ")) for n in cmds), default=10) + 2
    for name in sorted(cmds):
        lines.append(f"  {name.replace('.', ' '):<{width}}{_summary(cmds[name])}")
    if not cmds:
        lines.append("  (none registered: is the workspace built? run 'make setup')")
    lines += ["", "'rsc COMMAND --help' tells more about each command."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    cmds = _commands()
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(usage(cmds))
        return 0
    # Longest match first: "bench grasp" before "bench".
    for n_words in (2, 1):
        name = ".".join(argv[:n_words])
        if len(argv) >= n_words and name in cmds:
            try:
                func = cmds[name].load()
                if getattr(func, "needs_simulator", False) and not simulator_installed():
                    raise ModuleNotFoundError(f"No module named {SIMULATOR_MODULES[0]!r}", name=SIMULATOR_MODULES[0])
                return int(func(argv[n_words:]) or 0)
            except ModuleNotFoundError as exc:
                if not _needs_simulator(exc):
                    raise
                print(f"rsc {name.replace('.', ' ')}: {NO_SIMULATOR}", file=sys.stderr)
                return 2
    group = [n for n in cmds if n.startswith(argv[0] + ".")]
    if group:
        print(f"rsc {argv[0]}: choose one of: {', '.join(sorted(g.split('.', 1)[1] for g in group))}", file=sys.stderr)
    else:
        print(f"rsc: unknown command {argv[0]!r}\n\n{usage(cmds)}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
