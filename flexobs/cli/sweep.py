"""``flexobs sweep``: being written (registered now so that its module can be filled in alone)."""

from __future__ import annotations

import argparse

__all__ = ["add_sweep_parser"]


def add_sweep_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``sweep`` subcommand."""
    parser = subparsers.add_parser("sweep", help=argparse.SUPPRESS)
    parser.set_defaults(handler=None)
    return parser
