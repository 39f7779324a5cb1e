"""The ``flexobs`` command line.

Subcommands: ``info`` and ``robots`` (:mod:`.robots`), ``simulate`` (:mod:`.simulate`),
``replay`` (:mod:`.replay`), and the paper's ``example1``, ``example2`` and ``reproduce``
(:mod:`.examples`); the options they share are in :mod:`.options`.

Every subcommand turns a :class:`flexobs.FlexobsError`, and any file it cannot read or write,
into one line on stderr and exit code 2; malformed options (not a number, not finite, out of
range) are refused the same way while the arguments are parsed, before any work is done.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings

from ..errors import FlexobsError
from .certify import add_certify_parser
from .compare import add_compare_parser
from .estimate import add_estimate_parser
from .examples import add_example_parsers
from .replay import add_replay_parser
from .robots import add_info_parser, add_robots_parser
from .simulate import add_simulate_parser
from .sweep import add_sweep_parser

__all__ = ["main", "build_parser"]


class _Parser(argparse.ArgumentParser):
    """An argument parser whose refusals are one line, like every other error of the CLI."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``flexobs`` command."""
    from .._version import __version__

    parser = _Parser(
        prog="flexobs",
        description="Nonlinear velocity observers for robots with elastic joints.",
    )
    parser.add_argument("--version", action="version", version=f"flexobs {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    add_info_parser(subparsers)
    add_robots_parser(subparsers)
    add_simulate_parser(subparsers)
    add_replay_parser(subparsers)
    add_estimate_parser(subparsers)
    add_example_parsers(subparsers)
    add_compare_parser(subparsers)
    add_certify_parser(subparsers)
    add_sweep_parser(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after ``flexobs``; by default ``sys.argv[1:]``.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "handler", None) is None:
        parser.print_help(sys.stderr)
        return 2
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _one_line_warning(args)
            return int(args.handler(args) or 0)
    except FlexobsError as exc:
        _error(args, exc)
        return 2
    except BrokenPipeError:  # the reader of stdout went away (``flexobs robots | head``)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except OSError as exc:  # a file that cannot be read or written, found only when it is
        _error(args, exc)
        return 2
    except KeyboardInterrupt:
        print(f"flexobs {args.command}: interrupted", file=sys.stderr)
        return 130


def _one_line_warning(args: argparse.Namespace):
    """A ``warnings.showwarning`` that prints ``flexobs COMMAND: warning: MESSAGE``."""

    def show(message, category, filename, lineno, file=None, line=None):
        text = " ".join(str(message).split())
        print(f"flexobs {args.command}: warning: {text}", file=file or sys.stderr)

    return show


def _error(args: argparse.Namespace, exc: BaseException) -> None:
    message = " ".join(str(exc).split())  # one line, whatever the exception holds
    print(f"flexobs {args.command}: error: {message}", file=sys.stderr)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
