"""``flexobs info ROBOT`` (a robot's joints and elastic layer) and ``flexobs robots`` (names)."""

from __future__ import annotations

import argparse

from .options import add_robot_options, robot_from_options

__all__ = ["add_info_parser", "add_robots_parser"]


def add_info_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``info`` subcommand."""
    parser = subparsers.add_parser(
        "info",
        help="print the joints, limits, stiffness and rotor inertia of a robot",
        description="Print the joints of a robot with their type, limits, stiffness and rotor "
        "inertia, in the units of each joint type.",
    )
    add_robot_options(parser, positional=True)
    parser.set_defaults(handler=_run_info)
    return parser


def _run_info(args: argparse.Namespace) -> int:
    print(robot_from_options(args, args.robot).table())
    return 0


def add_robots_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``robots`` subcommand."""
    parser = subparsers.add_parser(
        "robots",
        help="list the robot names flexobs knows",
        description="List the robots known by name: the models bundled with flexobs (with "
        "their elastic parameters) and the example-robot-data robots (without: give "
        "--stiffness and --rotor-inertia). Any URDF file can be named by its path instead.",
    )
    parser.set_defaults(handler=_run_robots)
    return parser


def _run_robots(args: argparse.Namespace) -> int:
    from ..model import registry

    print("bundled models (elastic parameters included):")
    for name in registry.BUNDLED_MODELS:
        print(f"  {name}")
    print("example-robot-data robots (give --stiffness and --rotor-inertia):")
    for name, file in registry.EXAMPLE_ROBOTS.items():
        print(f"  {name:<28} {file}")
    return 0
