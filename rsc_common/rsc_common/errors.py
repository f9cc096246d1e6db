"""Configuration errors: what a user wrote wrong, reported in one line (ROS-free).

A :class:`ConfigError` is raised for a bad scenario file, an unknown or invalid node
parameter, a missing file named by the configuration, a bad graph file or ``--set``
override. Every entry point (``rsc`` commands, node executables through
``rsc_common.node_runtime.run_node``) reports it as one line on stderr and exits with
code 2, never with a traceback. It is a ``ValueError``, so existing callers that catch
``ValueError`` keep working.
"""

from __future__ import annotations

import difflib
import functools
import os
import sys
import traceback
from collections.abc import Callable, Iterable

#: Exit code of every RSC entry point for a refused configuration.
EXIT_CONFIG = 2


class ConfigError(ValueError):
    """A configuration value, key or file that is wrong; the message names it (one line)."""

    def __init__(self, message: str) -> None:
        # One line, whatever the cause's text looks like (YAML and pinocchio messages
        # span several lines).
        super().__init__(" ".join(str(message).split()))


def did_you_mean(name: str, known: Iterable[str]) -> str:
    """``" (did you mean 'x'?)"`` for the closest of ``known`` (difflib), or ``""``."""
    close = difflib.get_close_matches(str(name), [str(k) for k in known], n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def one_line(exc: BaseException) -> str:
    """The exception's message on one line (its type name when it has none)."""
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


#: What a command reports as a refused configuration rather than a bug: its own
#: ConfigError, and a file the configuration names that does not exist.
CLI_CONFIG_ERRORS: tuple[type[BaseException], ...] = (ConfigError, FileNotFoundError, NotADirectoryError)


def report(prefix: str, exc: BaseException) -> int:
    """Print ``prefix: message`` as one line on stderr and return :data:`EXIT_CONFIG`.

    With ``RSC_TRACEBACK=1`` in the environment the traceback is printed first (for
    debugging a refusal that should not have happened)."""
    if os.environ.get("RSC_TRACEBACK") == "1":
        traceback.print_exception(exc, file=sys.stderr)
    print(f"{prefix}: {one_line(exc)}", file=sys.stderr, flush=True)
    return EXIT_CONFIG


def exits_on_config_error(prog: str) -> Callable[[Callable[[list[str]], int]], Callable[[list[str]], int]]:
    """Decorate an ``rsc`` command ``f(argv) -> int``: a :data:`CLI_CONFIG_ERRORS` it
    raises becomes one line ``prog: message`` on stderr and exit code 2."""

    def wrap(func: Callable[[list[str]], int]) -> Callable[[list[str]], int]:
        @functools.wraps(func)
        def command(argv: list[str]) -> int:
            try:
                return func(argv)
            except CLI_CONFIG_ERRORS as exc:
                return report(prog, exc)

        return command

    return wrap
