"""The ``flexobs`` command line.

Every subcommand turns a :class:`~flexobs.FlexobsError` into one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import sys

from ..errors import ArgumentError, FlexobsError
from .replay import add_replay_options, add_replay_parser, replay_results

__all__ = ["main", "build_parser"]


def _cmd_info(args: argparse.Namespace) -> int:
    from ..model.registry import load

    robot = load(args.robot, args.stiffness, args.rotor_inertia)
    print(robot.table())
    return 0


def _add_info(subparsers) -> None:
    parser = subparsers.add_parser(
        "info",
        help="print the joints, limits, stiffness and rotor inertia of a robot",
        description="Print the joints of a robot with their limits, stiffness and rotor inertia.",
    )
    parser.add_argument(
        "robot",
        metavar="URDF_OR_MODEL_NAME",
        help="a URDF file, a bundled model (elastic_pendulum, puma560) or an example-robot-data "
        "robot (ur5, panda, double_pendulum)",
    )
    parser.add_argument("--stiffness", type=float, help="joint stiffness for every joint [N·m/rad]")
    parser.add_argument("--rotor-inertia", type=float, help="rotor inertia for every joint [kg·m²]")
    parser.set_defaults(handler=_cmd_info)


def _add_run_options(parser, default_out: str) -> None:
    parser.add_argument(
        "--out", default=default_out, help=f"folder for data, figures and summary ({default_out})"
    )
    parser.add_argument(
        "--x-hat0-reading",
        choices=("literal", "velocity"),
        default="literal",
        help="read x̂2(0) = 0.01 literally as an estimate of q1' - qd' (default), or as an "
        "estimate of q1'",
    )
    parser.add_argument(
        "--feedback",
        choices=("state", "estimate"),
        default="state",
        help="feed the tracking controller the true state (default) or the observer's estimates",
    )
    parser.add_argument("--t-final", type=float, default=10.0, help="simulated span [s] (10)")
    parser.add_argument(
        "--jobs", type=int, default=2, help="simulations run in parallel processes (2)"
    )


def _specs(args, example: int, values):
    from ..paper.reproduce import example1_runs, example2_runs

    options = {
        "x_hat0_reading": args.x_hat0_reading,
        "feedback": args.feedback,
        "t_final": args.t_final,
    }
    if not (args.t_final > 0):
        raise ArgumentError(f"--t-final must be positive [s], got {args.t_final}")
    if args.jobs < 1:
        raise ArgumentError(f"--jobs must be at least 1, got {args.jobs}")
    return example1_runs(values, **options) if example == 1 else example2_runs(values, **options)


def _cmd_example(args: argparse.Namespace) -> int:
    from ..paper.reproduce import reproduce

    example = 1 if args.command == "example1" else 2
    values = args.p1 if example == 1 else args.case
    specs = _specs(args, example, values)
    results = reproduce(args.out, specs, jobs=args.jobs)
    if getattr(args, "replay", False) or getattr(args, "html", None):
        replay_results(args, [results[spec.name] for spec in specs])
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from ..paper.reproduce import reproduce

    specs = _specs(args, 1, args.p1) + _specs(args, 2, args.case)
    reproduce(args.out, specs, jobs=args.jobs)
    return 0


def _add_examples(subparsers) -> None:
    example1 = subparsers.add_parser(
        "example1",
        help="Example 1: the elastic pendulum, Fig. 1",
        description="Run Example 1 of the paper (one elastic link) for the given P1 = H21, save "
        "the data, draw Fig. 1 and print a summary.",
    )
    example1.add_argument(
        "--p1", type=_positive_float, nargs="+", default=[1.0, 10.0, 30.0],
        help="values of P1 = H21 (1 10 30)",
    )  # fmt: skip
    _add_run_options(example1, "out/example1")
    example2 = subparsers.add_parser(
        "example2",
        help="Example 2: the PUMA 560, Figs. 2 and 3",
        description="Run Example 2 of the paper (PUMA 560) for the given cases, save the data, "
        "draw Figs. 2 and 3 and print a summary.",
    )
    example2.add_argument(
        "--case", type=int, nargs="+", choices=(1, 2, 3), default=[1, 2, 3],
        help="gain cases (1 2 3)",
    )  # fmt: skip
    _add_run_options(example2, "out/example2")
    for parser in (example1, example2):
        add_replay_options(parser)
        parser.set_defaults(handler=_cmd_example)
    reproduce = subparsers.add_parser(
        "reproduce",
        help="both examples, every case: data, Figs. 1-3 and a summary table",
        description="Reproduce the simulations of the paper: Example 1 for P1 = 1, 10, 30 and "
        "Example 2 cases 1-3, with data files, figures and a summary table in --out.",
    )
    _add_run_options(reproduce, "out/reproduce")
    reproduce.set_defaults(handler=_cmd_reproduce, p1=[1.0, 10.0, 30.0], case=[1, 2, 3])


def _positive_float(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``flexobs`` command."""
    parser = argparse.ArgumentParser(
        prog="flexobs",
        description="Nonlinear velocity observers for robots with elastic joints.",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    _add_info(subparsers)
    _add_examples(subparsers)
    add_replay_parser(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "handler", None) is None:
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.handler(args) or 0)
    except FlexobsError as exc:
        print(f"flexobs {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"flexobs {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
