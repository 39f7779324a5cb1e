"""``flexobs certify``: being written (registered now so that its module can be filled in alone)."""

from __future__ import annotations

import argparse

__all__ = ["add_certify_parser"]


def add_certify_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``certify`` subcommand."""
    parser = subparsers.add_parser("certify", help=argparse.SUPPRESS)
    parser.set_defaults(handler=None)
    return parser
