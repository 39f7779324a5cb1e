"""``flexobs info ROBOT`` (a robot's joints and elastic layer) and ``flexobs robots`` (names)."""

from __future__ import annotations

import argparse
from pathlib import Path

from .options import add_robot_options, robot_from_options

__all__ = ["add_info_parser", "add_robots_parser"]


def add_info_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``info`` subcommand.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``flexobs`` command's subcommands.
    """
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
    given = (args.stiffness, args.rotor_inertia, args.elastic_params)
    links = None if any(value is not None for value in given) else _links_only(args.robot)
    if links is None:
        print(robot_from_options(args, args.robot).table())
        return 0
    print(links)
    return 0


def _links_only(name: str) -> str | None:
    """The joint table of a robot that comes without elastic parameters, else None.

    So that ``flexobs info ur5`` shows the joints, their order and types, which is what one
    needs to give one stiffness per joint.
    """
    from ..model import registry
    from ..model.elastic_params import elastic_parameters_path
    from ..model.robot import ElasticRobot
    from ..model.urdf_loading import load_urdf

    if name in registry.EXAMPLE_ROBOTS:
        path = registry.example_robot_urdf(name)
    elif name not in registry.BUNDLED_MODELS and Path(name).is_file():
        path = Path(name)
        if elastic_parameters_path(path).is_file():
            return None
    else:
        return None
    loaded = load_urdf(path)
    # Unit values only to build the joint list; no elastic value is shown.
    robot = ElasticRobot(loaded.model, 1.0, 1.0)
    lines = [
        f"robot {name!r}: {robot.nv} joints, no elastic parameters given (add --stiffness and "
        "--rotor-inertia, one value or one per joint in this order, or --elastic-params)",
        f"{'joint':<24} {'type':<10} {'lower':>10} {'upper':>10}   units of q, K, B3",
    ]
    for i, joint in enumerate(robot.joint_names):
        revolute = robot.joint_types[i] == "revolute"
        units = "[rad, N·m/rad, kg·m²]" if revolute else "[m, N/m, kg]"
        lines.append(
            f"{joint:<24} {robot.joint_types[i]:<10} {robot.lower_limits[i]:>10.4g} "
            f"{robot.upper_limits[i]:>10.4g}   {units}"
        )
    return "\n".join(lines)


def add_robots_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``robots`` subcommand.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``flexobs`` command's subcommands.
    """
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
        print(f"  {name:<28} {_joint_counts(registry.robot_urdf(name))}")
    print("example-robot-data robots (give --stiffness and --rotor-inertia):")
    for name in registry.EXAMPLE_ROBOTS:
        print(f"  {name:<28} {_joint_counts(registry.robot_urdf(name))}")
    return 0


def _joint_counts(path: Path) -> str:
    """``'6 joints: 6 revolute'`` for the URDF at ``path``."""
    from ..model.robot import ElasticRobot
    from ..model.urdf_loading import load_urdf

    robot = ElasticRobot(load_urdf(path).model, 1.0, 1.0)  # unit values: only the joints count
    kinds = [f"{robot.joint_types.count(kind)} {kind}" for kind in ("revolute", "prismatic")]
    joints = "1 joint" if robot.nv == 1 else f"{robot.nv} joints"
    return f"{joints}: {', '.join(k for k in kinds if not k.startswith('0 '))}"
