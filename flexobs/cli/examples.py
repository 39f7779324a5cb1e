"""``flexobs example1``, ``example2`` and ``reproduce``: the paper's simulations.

``example1`` and ``example2`` with ``--sensors FILE.toml --log LOG [--truth TRUTH.csv]`` record
the example's run (its robot, tracking controller, reference and initial state) as a sampled-data
loop through the sensor model and write it as a log with its reference (``qd_J`` columns),
instead of reproducing the figures; see :func:`flexobs.cli.simulate.record_to_log`.
"""

from __future__ import annotations

import argparse

from ..estimators.gains import EXAMPLE2_CASES
from .options import (
    add_feedback_option,
    check_output_file,
    check_output_folder,
    positive_integer,
    positive_number,
)
from .replay import add_replay_options, replay_results
from .simulate import add_sensor_options, check_sensor_options, record_to_log

__all__ = ["add_example_parsers"]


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
    add_feedback_option(parser)
    parser.add_argument(
        "--t-final", type=positive_number, default=10.0, help="simulated span [s] (10)"
    )
    parser.add_argument(
        "--jobs", type=positive_integer, default=2, help="simulations run in parallel processes (2)"
    )


def _specs(args, example: int, values):
    from ..paper.reproduce import example1_runs, example2_runs

    options = {
        "x_hat0_reading": args.x_hat0_reading,
        "feedback": args.feedback,
        "t_final": args.t_final,
    }
    return example1_runs(values, **options) if example == 1 else example2_runs(values, **options)


def _record_example(args: argparse.Namespace, example: int, checked) -> int:
    """Record the example's run through the sensors; the observer's settings play no part."""
    from ..paper.examples import example1_setup, example2_setup

    if example == 1:
        robot, _, controller, x0, _ = example1_setup(args.p1[0])
    else:
        robot, _, controller, x0, _ = example2_setup(args.case[0])
    return record_to_log(checked, robot, controller, controller.reference, x0, args.t_final)


def _run_example(args: argparse.Namespace) -> int:
    from ..paper.reproduce import reproduce

    example = 1 if args.command == "example1" else 2
    refused = {"--replay": args.replay, "--html": args.html,
               "--feedback": None if args.feedback == "state" else args.feedback}  # fmt: skip
    checked = check_sensor_options(args, refused)
    if checked is not None:
        return _record_example(args, example, checked)
    check_output_folder(args.out, "--out")
    if args.html is not None:
        check_output_file(args.html, "--html")
    values = args.p1 if example == 1 else args.case
    specs = _specs(args, example, values)
    results = reproduce(args.out, specs, jobs=args.jobs)
    if args.replay or args.html is not None:
        replay_results(args, [results[spec.name] for spec in specs])
    return 0


def _run_reproduce(args: argparse.Namespace) -> int:
    from ..paper.reproduce import reproduce

    check_output_folder(args.out, "--out")
    specs = _specs(args, 1, args.p1) + _specs(args, 2, args.case)
    reproduce(args.out, specs, jobs=args.jobs)
    return 0


def add_example_parsers(subparsers) -> None:
    """Register ``example1``, ``example2`` and ``reproduce``.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``flexobs`` command's subcommands.
    """
    example1 = subparsers.add_parser(
        "example1",
        help="Example 1: the elastic pendulum, Fig. 1",
        description="Run Example 1 of the paper (one elastic link) for the given P1 = H21, save "
        "the data, draw Fig. 1 and print a summary.",
    )
    example1.add_argument(
        "--p1", type=positive_number, nargs="+", default=[1.0, 10.0, 30.0],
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
        "--case", type=positive_integer, nargs="+", choices=tuple(EXAMPLE2_CASES),
        default=list(EXAMPLE2_CASES),
        help="gain cases (1 2 3)",
    )  # fmt: skip
    _add_run_options(example2, "out/example2")
    for parser in (example1, example2):
        add_replay_options(parser)
        add_sensor_options(parser)
        parser.set_defaults(handler=_run_example)
    reproduce = subparsers.add_parser(
        "reproduce",
        help="both examples, every case: data, Figs. 1-3 and a summary table",
        description="Reproduce the simulations of the paper: Example 1 for P1 = 1, 10, 30 and "
        "Example 2 cases 1-3, with data files, figures and a summary table in --out.",
    )
    _add_run_options(reproduce, "out/reproduce")
    reproduce.set_defaults(handler=_run_reproduce, p1=[1.0, 10.0, 30.0], case=[1, 2, 3])
