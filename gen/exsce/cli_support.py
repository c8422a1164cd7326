"""What every exsce command line shares: dispatch to a sub-command and the error contract.

A user mistake (an :class:`~exsce.errors.ExsceError`, or an OS error on a path the user gave)
ends with ``PROG: error: …`` on standard error and exit status 2, never a traceback; Ctrl-C
exits 130; a closed output pipe (``| head``) ends quietly.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from exsce.errors import ExsceError

EXIT_USAGE = 2


def run_command(prog: str, parser: argparse.ArgumentParser, argv: Sequence[str] | None) -> int:
    """Parse ``argv`` (default: ``sys.argv[1:]``), run the chosen sub-command's ``func``, and
    turn user errors into a message and exit status 2."""
    args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
    func: Callable[[argparse.Namespace], int] | None = getattr(args, "func", None)
    if func is None:
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        return func(args)
    except ExsceError as exc:
        print(f"{prog}: error: {exc.render()}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader of our output went away (e.g. `| head`)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except OSError as exc:  # last resort, e.g. Path.exists() on a folder we may not search
        where = user_path_of(exc, args)
        if where is None:
            raise  # not about a path the user gave: a bug, keep its traceback
        print(f"{prog}: error: {where}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE


def user_path_of(exc: OSError, args: argparse.Namespace) -> str | None:
    """The path of ``exc`` when it is, lies in, or leads to a path given on the command line."""
    if exc.filename is None:
        return None
    failed = os.path.abspath(os.fsdecode(exc.filename))
    for value in vars(args).values():
        for given in value if isinstance(value, list) else [value]:
            if isinstance(given, Path | str) and given:
                mine = os.path.abspath(given)
                if os.path.commonpath([failed, mine]) in (failed, mine):
                    return os.fsdecode(exc.filename)
    return None
