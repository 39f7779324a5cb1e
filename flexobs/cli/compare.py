"""``flexobs compare``: every estimator on the same logs of both examples, as a table and a plot.

Runs :func:`flexobs.compare.run_comparison`: the paper's two examples recorded at 1 kHz through
ideal, quantized, noisy and delayed sensors and against a plant with model error; the
baselines tuned by grid search on a separate tuning run; the observer with the robot's default
gains. Writes the logs, true states and estimates of every case and setting, and
comparison.md, comparison.csv, comparison.json and comparison.png into ``--out-dir``, each as
soon as it is ready, and prints the Markdown table.
"""

from __future__ import annotations

import argparse

from ..compare import CASES, SETTINGS
from ..compare.run import COMPARED
from .options import (
    check_output_folder,
    non_negative_integer,
    non_negative_number,
    positive_number,
)

__all__ = ["add_compare_parser"]


def add_compare_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``compare`` subcommand.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``flexobs`` command's subcommands.
    """
    parser = subparsers.add_parser(
        "compare",
        help="compare the observer with finite differences, a high-gain observer and an EKF",
        description="Run every estimator on the same sampled logs of the paper's two examples "
        "(elastic pendulum, PUMA 560) at 1 kHz under several sensor settings and a plant with "
        "model error; tune the baselines by grid search on a separate tuning run; write the "
        "logs, estimates, a table (Markdown, CSV, JSON) and a plot, and print the table.",
    )
    parser.add_argument(
        "--out-dir", default="comparison", metavar="DIR",
        help="output folder (default: comparison)",
    )  # fmt: skip
    parser.add_argument(
        "--cases", nargs="+", choices=CASES, default=list(CASES), metavar="CASE",
        help=f"cases to run, from {', '.join(CASES)} (default: all)",
    )  # fmt: skip
    parser.add_argument(
        "--settings", nargs="+", choices=SETTINGS, default=list(SETTINGS), metavar="SETTING",
        help=f"sensor settings, from {', '.join(SETTINGS)} (default: all)",
    )  # fmt: skip
    parser.add_argument(
        "--estimators", nargs="+", choices=COMPARED, default=list(COMPARED),
        metavar="NAME", help=f"estimators, from {', '.join(COMPARED)} (observer-designed: "
        "the observer with gains designed for each setting's sensors; default: all)",
    )  # fmt: skip
    parser.add_argument(
        "--duration", type=positive_number, default=3.0, metavar="S",
        help="span of each run [s] (default: 3)",
    )  # fmt: skip
    parser.add_argument(
        "--skip", type=non_negative_number, default=0.5, metavar="S",
        help="errors are measured after this time [s] (default: 0.5)",
    )  # fmt: skip
    parser.add_argument(
        "--no-tune", dest="tune", action="store_false",
        help="keep every estimator's default settings instead of tuning the baselines",
    )  # fmt: skip
    parser.add_argument(
        "--seed", type=non_negative_integer, default=0, metavar="N",
        help="noise seed of the evaluation runs; the tuning runs take N + 1 (default: 0)",
    )  # fmt: skip
    parser.add_argument(
        "--gains", metavar="PRESET|FILE.toml",
        help="gains of the 'observer' rows: a preset (paper, example1, example2-case1, ...; "
        "auto: designed for each setting's sensors) or a gains TOML file; default: each "
        "robot's (example1 for the pendulum, example2-case1 for the PUMA 560)",
    )  # fmt: skip
    parser.add_argument(
        "--quiet", action="store_true", help="no progress lines on stderr",
    )  # fmt: skip
    parser.set_defaults(handler=_run_compare)
    return parser


def _gains(value):
    """A preset name as it is, a gains file read; None stays None."""
    from ..estimators.catalogue import GAIN_PRESETS
    from .simulate import read_gains_file

    if value is None or value in GAIN_PRESETS:
        return value
    return read_gains_file(value)


def _run_compare(args: argparse.Namespace) -> int:
    from ..compare import run_comparison
    from ..errors import ArgumentError

    if not args.skip < args.duration:
        raise ArgumentError(
            f"--skip {args.skip:g} s must be shorter than --duration {args.duration:g} s"
        )
    out_dir = check_output_folder(args.out_dir, "--out-dir")
    comparison = run_comparison(
        cases=args.cases, settings=args.settings, duration=args.duration, skip=args.skip,
        out_dir=out_dir, seed=args.seed, observer_gains=_gains(args.gains), tune=args.tune,
        progress=not args.quiet,
        estimators=args.estimators,
    )  # fmt: skip
    print(comparison.table(), end="")
    return 0
