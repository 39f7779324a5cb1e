"""``flexobs sweep``: the measured region of attraction beside the certified radii.

Runs observer (10) from many initial estimation errors (radii of ‖w̃(0)‖ times seeded random
directions) for each k1 against one plant run (true-state feedback), on local worker processes
or a Dask cluster (``--scheduler``); each finished run is appended to ``--out`` at once, and
``--resume`` carries on an interrupted sweep. Prints, per k1, the largest radius at which every
sampled run converged beside the certified radii of :func:`flexobs.theory.certify`; ``--plot``
draws them against k1, ``--summary`` saves them.

A run "converged" when V0 of (13) falls below converge_fraction (0.1) × V0(0) within
``--t-final`` and stays there. Near the solution V0 falls like e^{-2 λ t}, λ the slowest decay
rate of the observer's linear error dynamics, so a short ``--t-final`` cannot show it (on the
pendulum λ ≈ 1 1/s: with 1 s, some runs are "unconverged" at every radius); the command warns
when e^{-2 λ t_final} > converge_fraction / 3 for some k1. A run stops as diverged when
max|ξ - x| exceeds 1e6 × max(1, max|ξ(0) - x(0)|), and as failed after 200 000 right-hand-side
evaluations.

``--robot pendulum`` and ``--robot puma560`` are the paper's Examples 1 and 2 (their gains,
reference and start). Any other robot, a registry name or a URDF file with the elastic options
of ``flexobs simulate``, runs with ``--gains`` (default: the robot's default preset, k1
replaced by each swept value), the sigmoid reference of ``flexobs simulate`` (``--amplitude``)
and the tracking controller, from rest at qd(0) with the springs holding the links.
"""

from __future__ import annotations

import argparse
import sys

from ..errors import ArgumentError
from .options import (
    add_robot_options,
    check_output_file,
    finite_number,
    non_negative_integer,
    positive_integer,
    positive_number,
    robot_from_options,
)

__all__ = ["add_sweep_parser"]


def add_sweep_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``sweep`` subcommand.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``flexobs`` command's subcommands.
    """
    from ..estimators.catalogue import GAIN_PRESETS
    from ..sweep.plan import DEFAULT_AMPLITUDE, SWEEP_ROBOTS

    parser = subparsers.add_parser(
        "sweep",
        help="measure the observer's region of attraction against k1 (many runs, in parallel)",
        description="Run the observer from initial estimation errors of growing size (seeded "
        "random directions) for a list of k1 values against one plant run of the robot "
        "(controller fed the true state), in parallel; record every run as it finishes; print "
        "per k1 the largest radius at which every run converged beside the certified radii "
        "(Theorem 1). A run converged when V0 of (13) falls below 0.1 V0(0) within --t-final "
        "and stays there; near the solution V0 falls like exp(-2 rate t), rate the slowest "
        "decay rate of the observer's linear error dynamics, so a short --t-final cannot show "
        "it (pendulum: rate ~1 1/s, with 1 s some runs are 'unconverged' at every radius): a "
        "warning names the k1 values for which exp(-2 rate t_final) > 0.1 / 3. A run is "
        "diverged once max|xi - x| exceeds 1e6 max(1, max|xi(0) - x(0)|), failed after "
        "200000 right-hand-side evaluations. The certified radii use alpha1 = the plant run's "
        "peak link speed and robot bounds over the joint range the run covers.",
    )
    add_robot_options(parser, positional=False)
    examples = "; ".join(f"{k}: {v}" for k, v in SWEEP_ROBOTS.items())
    for action in parser._actions:  # the --robot of add_robot_options, made required here
        if action.dest == "robot":
            action.required = True
            action.metavar = "NAME_OR_URDF"
            action.help = (
                f"the paper's examples by name ({examples}: their gains, reference and start), "
                "or any robot: a robot name (the bundled elastic_pendulum, or an "
                "example-robot-data robot such as ur5 or panda: 'flexobs robots' lists them) or "
                "a URDF file, with the elastic parameters below, --gains and --amplitude"
            )
    own = parser.add_argument_group(
        "observer and reference of a robot other than the paper's examples"
    )
    presets = [name for name in GAIN_PRESETS if name != "auto"]
    own.add_argument(
        "--gains", metavar="PRESET|FILE.toml",
        help=f"a preset ({', '.join(presets)}) or a gains TOML file (the format of 'flexobs "
        "simulate --help'); k1 is replaced by each --k1 value; default: example1 for "
        "elastic_pendulum, example2-case1 for the bundled puma560, paper for every other robot",
    )  # fmt: skip
    own.add_argument(
        "--amplitude", type=finite_number, nargs="+", metavar="A",
        help="amplitude of the sigmoid reference qd = A·tanh(t/2), one value for every joint "
        f"or one per joint in joint order [rad or m] (default {DEFAULT_AMPLITUDE} rad on "
        "revolute joints, 0 on prismatic ones); the robot starts at rest at qd(0) = 0",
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
        help="span of each run [s] (default: 2); 'converged' needs V0 < 0.1 V0(0) by then, "
        "which the slowest error mode may not allow in a short span (a warning says so)",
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


def _robot_parts(args: argparse.Namespace) -> dict:
    """``robot``, ``gains``, ``reference`` of the plan from the command line."""
    from ..estimators.catalogue import GAIN_PRESETS, default_gains_name, gains_preset
    from ..sweep.plan import DEFAULT_AMPLITUDE, SWEEP_ROBOTS

    own = [
        option
        for option, value in (
            ("--stiffness", args.stiffness), ("--rotor-inertia", args.rotor_inertia),
            ("--elastic-params", args.elastic_params), ("--gains", args.gains),
            ("--amplitude", args.amplitude),
        )
        if value is not None
    ]  # fmt: skip
    if args.robot in SWEEP_ROBOTS:
        if own:
            raise ArgumentError(
                f"{own[0]} belongs to a robot of one's own; --robot {args.robot} is the paper's "
                f"{SWEEP_ROBOTS[args.robot]}, with its own parameters, gains and reference "
                "(name the robot's URDF file instead to choose them)"
            )
        return {"robot": args.robot}
    robot = robot_from_options(args, args.robot)
    name = args.gains or default_gains_name(robot)
    if name == "auto":
        raise ArgumentError(
            "--gains auto designs gains for sensors, which a sweep has none of; give a preset "
            "or a gains TOML file"
        )
    if name in GAIN_PRESETS:
        gains = gains_preset(name)
    else:
        from .simulate import read_gains_file

        gains = read_gains_file(name)
    reference = None
    if args.amplitude is not None:
        import numpy as np

        from ..model.reference import SigmoidReference
        from .simulate import _vector

        revolute = np.array([kind == "revolute" for kind in robot.joint_types], dtype=float)
        default = DEFAULT_AMPLITUDE * revolute
        reference = SigmoidReference(_vector(args.amplitude, robot, "--amplitude", default))
    return {"robot": robot, "gains": gains, "reference": reference}


def _run_sweep(args: argparse.Namespace) -> int:
    from ..sweep import SweepPlan, format_table, plot_sweep, run_sweep, write_summary

    plan = SweepPlan(
        **_robot_parts(args),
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
        f"{plan.label}: {plan.size} runs ({result.new_runs} new, {result.wall_time:.1f} s), "
        f"recorded in {out}"
    )
    print(format_table(result.summaries), end="")
    inputs = result.certificate_inputs
    if inputs is not None:
        box = ", ".join(f"[{a:.4g}, {b:.4g}]" for a, b in zip(inputs["lower"], inputs["upper"],
                                                             strict=True))  # fmt: skip
        print(f"certified for alpha1 = {inputs['alpha1']:.6g} rad/s ({inputs['alpha1_source']}), "
              f"bounds over the joint box {box} [rad or m]")  # fmt: skip
    if args.summary:
        write_summary(args.summary, result.summaries, plan, inputs)
    if args.plot:
        plot_sweep(
            result.summaries, args.plot, title=f"{plan.label}: region of attraction",
            radii=plan.radii,
        )  # fmt: skip
    return 0
