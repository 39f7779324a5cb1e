"""Options shared by the subcommands: number types, the robot options, and output paths.

Every number an option takes goes through one of the argparse types here, so that a value that
is not a number, not finite or out of range stops the command while its arguments are parsed,
before any work is done or any folder is made.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from .._validate import as_number
from ..errors import ArgumentError, FlexobsError
from ..simulation.closed_loop import FEEDBACK_SOURCES

__all__ = [
    "positive_number",
    "finite_number",
    "non_negative_number",
    "non_negative_integer",
    "positive_integer",
    "add_robot_options",
    "robot_from_options",
    "elastic_overrides",
    "check_output_file",
    "check_output_folder",
    "STIFFNESS_UNITS",
    "ROTOR_INERTIA_UNITS",
]

STIFFNESS_UNITS = "N·m/rad for a revolute joint, N/m for a prismatic one"
ROTOR_INERTIA_UNITS = "kg·m² for a revolute joint, kg for a prismatic one"


def _number(text: str, positive: bool) -> float:
    try:
        value = float(text)
    except ValueError:
        value = text  # as_number names it as given
    try:
        return as_number(value, "value", positive=positive)
    except FlexobsError:
        what = "a positive number" if positive else "a finite number"
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None


def positive_number(text: str) -> float:
    """argparse type: a finite number > 0 (refuses 'abc', nan, inf, 0, -1).

    Parameters
    ----------
    text : str
        The option's value as typed.
    """
    return _number(text, positive=True)


def finite_number(text: str) -> float:
    """argparse type: a finite number of either sign (refuses 'abc', nan, inf).

    Parameters
    ----------
    text : str
        The option's value as typed.
    """
    return _number(text, positive=False)


def non_negative_number(text: str) -> float:
    """argparse type: a finite number >= 0 (refuses 'abc', nan, inf, -1).

    Parameters
    ----------
    text : str
        The option's value as typed.
    """
    value = _number(text, positive=False)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return value


def non_negative_integer(text: str) -> int:
    """argparse type: a whole number >= 0 (a seed, a count that may be zero).

    Parameters
    ----------
    text : str
        The option's value as typed.
    """
    return _integer(text, 0, "a whole number >= 0")


def positive_integer(text: str) -> int:
    """argparse type: an integer >= 1.

    Parameters
    ----------
    text : str
        The option's value as typed.
    """
    return _integer(text, 1, "a positive integer")


def _integer(text: str, smallest: int, expected: str) -> int:
    """``text`` as an integer of at least ``smallest``; else the argparse error naming it."""
    try:
        value = int(text)
    except ValueError:
        value = smallest - 1
    if value < smallest:
        raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
    return value


def add_feedback_option(parser) -> None:
    """``--feedback state|estimate``: what the tracking controller is fed."""
    parser.add_argument(
        "--feedback",
        choices=FEEDBACK_SOURCES,
        default="state",
        help="feed the tracking controller the true state (default) or the observer's estimates",
    )


def add_robot_options(parser, *, positional: bool) -> None:
    """Add the robot (positional ``ROBOT`` or ``--robot``) and its elastic parameters.

    ``--stiffness`` and ``--rotor-inertia`` take one value for every joint or one per joint in
    joint order; ``--elastic-params`` takes an elastic-parameters TOML file. Explicit values
    override the file's.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The subcommand's parser.
    positional : bool
        The robot as a positional ``ROBOT`` rather than ``--robot``.
    """
    robot_help = (
        "a robot name (the bundled elastic_pendulum and puma560, or an example-robot-data "
        "robot such as ur5 or panda: 'flexobs robots' lists them) or a URDF file"
    )
    if positional:
        parser.add_argument("robot", metavar="ROBOT", help=robot_help)
    else:
        parser.add_argument(
            "--robot",
            metavar="ROBOT",
            help=robot_help + " (default: the robot the result describes)",
        )
    group = parser.add_argument_group(
        "elastic parameters",
        "Values given here override those of --elastic-params; replay then takes the "
        "values stored in the result, and last the <stem>.elastic.toml beside a URDF.",
    )
    group.add_argument(
        "--stiffness",
        type=positive_number,
        nargs="+",
        metavar="K",
        help=f"joint stiffness: one value for every joint, or one per joint in joint order "
        f"[{STIFFNESS_UNITS}]",
    )
    group.add_argument(
        "--rotor-inertia",
        type=positive_number,
        nargs="+",
        metavar="B3",
        help=f"rotor inertia reflected to the link side, the diagonal of B3: one value for "
        f"every joint, or one per joint in joint order [{ROTOR_INERTIA_UNITS}]",
    )
    group.add_argument(
        "--elastic-params",
        metavar="FILE.toml",
        help="an elastic-parameters file: a [joints.<joint name>] table per joint with "
        f"stiffness [{STIFFNESS_UNITS}] and rotor_inertia [{ROTOR_INERTIA_UNITS}]",
    )


def _per_joint(values):
    """One value for all joints (a float) or the list of per-joint values; None stays None."""
    if values is None:
        return None
    return values[0] if len(values) == 1 else list(values)


def elastic_overrides(args: argparse.Namespace) -> tuple:
    """(stiffness, rotor_inertia) given on the command line, each None when not given.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    return _per_joint(args.stiffness), _per_joint(args.rotor_inertia)


def robot_from_options(args: argparse.Namespace, name: str):
    """The robot ``name`` (registry name or URDF) with the elastic options of ``args``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    name : str
        A registry name or a URDF path.
    """
    from ..model.registry import load

    stiffness, rotor_inertia = elastic_overrides(args)
    return load(name, stiffness, rotor_inertia, parameters_file=args.elastic_params)


def _first_existing(path: Path) -> Path:
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def _check_creatable(path: Path, option: str) -> None:
    """ArgumentError unless ``path``, which does not exist, and its missing folders can be made."""
    existing = _first_existing(path)
    if not existing.is_dir():
        raise ArgumentError(
            f"{option} {str(path)!r} cannot be written: {str(existing)!r} is a file, not a folder"
        )
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ArgumentError(
            f"{option} {str(path)!r} cannot be written: the folder {str(existing)!r} is not "
            "writable"
        )


def check_output_file(path: str | Path, option: str) -> Path:
    """Check, before any work, that a file can be written at ``path``; nothing is made.

    Parameters
    ----------
    path : str or pathlib.Path
        The file to be written.
    option : str
        The option that gave it, for the error message.

    Raises
    ------
    ArgumentError
        If ``path`` is a folder, or lies under a file, or under a folder that is not writable.
    """
    path = Path(path)
    if path.is_dir():
        raise ArgumentError(f"{option} {str(path)!r} is a folder; give a file name")
    if path.exists():
        if not os.access(path, os.W_OK):
            raise ArgumentError(f"{option} {str(path)!r} exists and is not writable")
        return path
    _check_creatable(path, option)
    return path


def check_output_folder(path: str | Path, option: str) -> Path:
    """Check, before any work, that a folder can be made (or written) at ``path``.

    Parameters
    ----------
    path : str or pathlib.Path
        The folder to be written.
    option : str
        The option that gave it, for the error message.

    Raises
    ------
    ArgumentError
        If ``path`` is a file, or lies under a file, or under a folder that is not writable.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ArgumentError(f"{option} {str(path)!r} is a file, not a folder")
    if path.is_dir():
        if not os.access(path, os.W_OK | os.X_OK):
            raise ArgumentError(f"{option} {str(path)!r} is a folder that is not writable")
        return path
    _check_creatable(path, option)
    return path
