"""``flexobs sweep``: the measured region of attraction beside the certified radii.

Runs observer (10) from many initial estimation errors (radii of ‖w̃(0)‖ times seeded random
directions) for each k1 against one plant run of the example (true-state feedback), on local
worker processes or a Dask cluster (``--scheduler``); each finished run is appended to
``--out`` at once, and ``--resume`` carries on an interrupted sweep. Prints, per k1, the
largest radius at which every sampled run converged beside the certified radii of
:func:`flexobs.theory.certify`; ``--plot`` draws them against k1, ``--summary`` saves them.
"""

from __future__ import annotations

import argparse
import sys

from .options import (
    check_output_file,
    non_negative_integer,
    positive_integer,
    positive_number,
)

__all__ = ["add_sweep_parser"]


def add_sweep_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``sweep`` subcommand."""
    from ..sweep.plan import SWEEP_ROBOTS

    parser = subparsers.add_parser(
        "sweep",
        help="measure the observer's region of attraction against k1 (many runs, in parallel)",
        description="Run the observer from initial estimation errors of growing size (seeded "
        "random directions) for a list of k1 values against one plant run of the paper's "
        "example, in parallel; record every run as it finishes; print per k1 the largest "
        "radius at which every run converged beside the certified radii (Theorem 1).",
    )
    parser.add_argument(
        "--robot", required=True, choices=sorted(SWEEP_ROBOTS),
        help="; ".join(f"{k}: {v}" for k, v in SWEEP_ROBOTS.items()),
    )  # fmt: skip
    parser.add_argument(
        "--k1", type=positive_number, nargs="+", metavar="K1",
        help="k1 values [1/s] (default: 1 3 10 30 100 300 1000)",
    )  # fmt: skip
    radii = parser.add_mutually_exclusive_group()
    radii.add_argument(
        "--radii", type=positive_number, nargs="+", metavar="R",
        help="radii of the initial error ‖w̃(0)‖ (mixed units rad, rad/s)",
    )  # fmt: skip
    radii.add_argument(
        "--radius-range", nargs=3, metavar=("A", "B", "N"),
        help="N radii from A to B, evenly spaced in log (default: 0.01 1000 11)",
    )  # fmt: skip
    parser.add_argument(
        "--directions", type=positive_integer, default=8, metavar="M",
        help="random directions per radius (default: 8)",
    )  # fmt: skip
    parser.add_argument(
        "--t-final", type=positive_number, default=2.0, metavar="T",
        help="span of each run [s] (default: 2)",
    )  # fmt: skip
    parser.add_argument(
        "--seed", type=non_negative_integer, default=0, metavar="S",
        help="seed of the directions (default: 0)",
    )  # fmt: skip
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--workers", type=positive_integer, metavar="N",
        help="local worker processes (default: the number of CPUs)",
    )  # fmt: skip
    where.add_argument(
        "--scheduler", metavar="ADDR",
        help="address of a Dask scheduler (tcp://HOST:PORT): the runs become its tasks",
    )  # fmt: skip
    parser.add_argument("--out", required=True, metavar="FILE", help="sweep file (JSON lines)")
    parser.add_argument(
        "--resume", action="store_true",
        help="carry on the sweep in --out, skipping the runs it holds",
    )  # fmt: skip
    parser.add_argument("--plot", metavar="PNG", help="draw the radii against k1 into this file")
    parser.add_argument(
        "--summary", metavar="PATH", help="save the per-k1 table (.csv: CSV, else JSON)",
    )  # fmt: skip
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(handler=_run_sweep)
    return parser


def _radii(args) -> tuple:
    from ..errors import ArgumentError
    from ..sweep.plan import geometric_radii

    if args.radii:
        return tuple(args.radii)
    low, high, count = args.radius_range or ("0.01", "1000", "11")
    try:
        low, high, count = positive_number(low), positive_number(high), positive_integer(count)
    except argparse.ArgumentTypeError as exc:
        raise ArgumentError(f"--radius-range {' '.join(args.radius_range)}: {exc}") from None
    if high < low:
        raise ArgumentError(f"--radius-range must increase, got {low:g} to {high:g}")
    return geometric_radii(low, high, count)


def _run_sweep(args: argparse.Namespace) -> int:
    from ..sweep import SweepPlan, format_table, plot_sweep, run_sweep, write_summary

    plan = SweepPlan(
        robot=args.robot,
        k1=tuple(args.k1 or (1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0)),
        radii=_radii(args),
        directions=args.directions,
        seed=args.seed,
        t_final=args.t_final,
    )
    out = check_output_file(args.out, "--out")
    for option in ("plot", "summary"):
        if getattr(args, option):
            check_output_file(getattr(args, option), f"--{option}")
    result = run_sweep(
        plan, out, resume=args.resume, workers=args.workers, scheduler=args.scheduler,
        progress=not args.quiet and sys.stderr.isatty(),
    )  # fmt: skip
    print(
        f"{plan.robot}: {plan.size} runs ({result.new_runs} new, {result.wall_time:.1f} s), "
        f"recorded in {out}"
    )
    print(format_table(result.summaries), end="")
    if args.summary:
        write_summary(args.summary, result.summaries, plan)
    if args.plot:
        plot_sweep(
            result.summaries, args.plot, title=f"{plan.robot}: region of attraction",
            radii=plan.radii,
        )  # fmt: skip
    return 0
