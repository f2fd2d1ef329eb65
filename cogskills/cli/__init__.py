"""The ``cogskills`` command line.

The library's own command families (the skill memory, the reports, the export
of run logs) live in modules of this package; the commands that need a world
or the trainers (``record``, ``run``, ``pipeline``, ``train``...) belong to the
packages above the library and reach the command line through the entry-point
group ``cogskills.commands``, the way pytest and flake8 find their plugins.
Each entry point names a function ``add_commands(subparsers)``.

Commands return an exit code: 0 on success, 2 on bad input or a database
that cannot serve (one line on stderr naming the field, or what happened, and
the fix), 1 on a failure that is not the input's (one line; ``-v`` adds the
traceback).  A command whose output pipe closes early (``| head``) stops
without a message, with the shell's code for ``SIGPIPE`` (141).

``-v/--verbose`` is accepted before the command and after it (``cogskills -v
memory stats`` and ``cogskills memory stats -v``), as often as wanted; every
command that prints results takes ``--json`` and then prints one strict JSON
object (no ``NaN`` or ``Infinity``) as the last line of stdout.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import select
import signal
import sys
from collections.abc import Callable, Sequence
from importlib.metadata import EntryPoint, entry_points
from typing import Any

from memory_db import MemoryDBError

from ..validation import ValidationError

__all__ = [
    "COMMAND_GROUP",
    "EXIT_BAD_INPUT",
    "EXIT_BROKEN_PIPE",
    "EXIT_FAILURE",
    "EXIT_OK",
    "UsageError",
    "add_global_options",
    "build_parser",
    "verbosity",
    "main",
]

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_BAD_INPUT = 2
#: a command whose output pipe closed, as the shell reports one ended by SIGPIPE (128 + 13)
EXIT_BROKEN_PIPE = 128 + signal.SIGPIPE

#: the destination of ``-v`` on the parser of each command level: ``verbose``, ``verbose_1``, ``verbose_2``...
_VERBOSE = "verbose"

#: entry-point group of the command families other packages provide
COMMAND_GROUP = "cogskills.commands"

#: the library's own command modules, in the order their commands appear in ``--help``
_COMMAND_MODULES = (
    "cogskills.cli._memory",
    "cogskills.cli._report",
    "cogskills.cli._export",
    "cogskills.cli._completion",
)

log = logging.getLogger(__name__)


class UsageError(Exception):
    """Bad command-line input; reported as one line with exit code 2."""


def _plugins() -> list[EntryPoint]:
    return sorted(entry_points(group=COMMAND_GROUP), key=lambda ep: ep.name)


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser: the library's commands, then every plugin's."""
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="cogskills",
        description="Learned manipulation skills for underwater intervention robots.",
    )
    parser.add_argument("--version", action="version", version=f"cogskills {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _COMMAND_MODULES:
        importlib.import_module(name).add_commands(sub)
    for ep in _plugins():
        try:
            add: Callable[[argparse._SubParsersAction[argparse.ArgumentParser]], None] = ep.load()
            add(sub)
        except Exception as exc:
            print(
                f"cogskills: warning: the commands of {ep.name!r} ({ep.value}) could not be loaded: "
                f"{type(exc).__name__}: {_one_line(exc)}",
                file=sys.stderr,
            )
    add_global_options(parser)
    return parser


class _Count(argparse.Action):
    """``-v`` after a command: counts like ``action="count"``, and stays absent when not given."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any) -> None:
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: Any,
        option_string: str | None = None,
    ) -> None:
        setattr(namespace, self.dest, getattr(namespace, self.dest, 0) + 1)


def _subparsers(parser: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
    """The parsers of ``parser``'s commands (each once, aliases left out)."""
    found: dict[int, argparse.ArgumentParser] = {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                found.setdefault(id(child), child)
    return list(found.values())


def add_global_options(parser: argparse.ArgumentParser, depth: int = 1) -> None:
    """Accept ``-v/--verbose`` after every command and sub-command of ``parser`` too.

    Each level counts into its own destination (``verbose_1`` for a command,
    ``verbose_2`` for a sub-command...), left absent when not given, so a
    ``-v`` given at one level is never reset by another; :func:`verbosity`
    adds them up.
    """
    for child in _subparsers(parser):
        if not any("--verbose" in a.option_strings for a in child._actions):
            child.add_argument(
                "-v",
                "--verbose",
                action=_Count,
                dest=f"{_VERBOSE}_{depth}",
                help="more log output (also accepted before the command)",
            )
        add_global_options(child, depth + 1)


def verbosity(args: argparse.Namespace) -> int:
    """How many ``-v`` were given, before the command and after it."""
    return sum(
        int(v)
        for k, v in vars(args).items()
        if k == _VERBOSE or (k.startswith(f"{_VERBOSE}_") and k.removeprefix(f"{_VERBOSE}_").isdigit())
    )


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _stdout_closed() -> bool:
    """True when stdout is a pipe whose reader has gone (poll reports an error on it)."""
    try:
        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        return any(events & select.POLLERR for _fd, events in poller.poll(0))
    except (OSError, ValueError, AttributeError):  # no poll on this platform, or stdout no file
        return False


def _closed_pipe() -> int:
    """The reader of stdout went away (``cogskills memory ls | head -1``): stop quietly.

    Python would report the unwritten rest at exit; stdout is pointed at
    ``/dev/null`` instead, and the exit code is the shell's for a command
    ended by ``SIGPIPE``.
    """
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # stdout is no file (already closed or replaced)
        pass
    return EXIT_BROKEN_PIPE


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``cogskills`` console command."""
    parser = build_parser()
    args = parser.parse_args(argv)
    args.verbose = verbosity(args)
    logging.basicConfig(
        level=logging.WARNING - 10 * min(args.verbose, 2),
        format="%(levelname)s %(name)s: %(message)s",
    )
    if not getattr(args, "func", None):
        parser.print_usage(sys.stderr)
        print("cogskills: error: give a command (cogskills --help lists them)", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        try:
            code = int(args.func(args) or EXIT_OK)
            sys.stdout.flush()  # a closed pipe shows here, not at exit
            return code
        except BrokenPipeError:
            if not _stdout_closed():
                raise  # a pipe of the command's own (e.g. to a worker), not its output: a failure
            return _closed_pipe()
    except (ValidationError, UsageError, MemoryDBError) as exc:
        print(f"cogskills {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if args.verbose:
            log.exception("cogskills %s failed", args.command)
        print(
            f"cogskills {args.command}: failed: {type(exc).__name__}: {_one_line(exc)} (run with -v for the traceback)",
            file=sys.stderr,
        )
        return EXIT_FAILURE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
