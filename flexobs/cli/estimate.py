"""``flexobs estimate --robot ROBOT LOG --out EST.csv``: run an estimator over a recorded log.

The log is a log CSV or a ROS 2 bag (formats in :mod:`flexobs.io.logs` and
:mod:`flexobs.io.rosbag`); the estimates are written as an estimate CSV (``t``, then
``q1_J, dq1_J, q2_J, dq2_J`` per joint), which appears at ``--out`` only when the whole log has
been estimated. ``--truth`` compares with known true states (a truth CSV in the estimate
format, as ``flexobs simulate --sensors ... --truth`` writes) and prints the RMS errors.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from ..errors import ArgumentError
from ..estimators.catalogue import ESTIMATORS, GAIN_PRESETS, default_gains_name
from .options import (
    add_robot_options,
    check_output_file,
    non_negative_number,
    positive_number,
    robot_from_options,
)

__all__ = ["add_estimate_parser", "ESTIMATOR_OPTIONS"]

#: Which options belong to which estimator (others refuse them).
ESTIMATOR_OPTIONS = {
    "observer": ("gains", "method", "torque_hold"),
    "finite-difference": ("cutoff", "motor_cutoff"),
    "high-gain": ("bandwidth", "motor_bandwidth"),
    "ekf": ("link_noise", "motor_noise", "acceleration_noise", "torque_noise"),
}


def add_estimate_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``estimate`` subcommand.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``flexobs`` command's subcommands.
    """
    parser = subparsers.add_parser(
        "estimate",
        help="estimate link and motor velocities from a recorded log (CSV or ROS 2 bag)",
        description="Run a streaming estimator over a log of sampled link and motor positions "
        "and torques, sample by sample as in a control loop, and write the estimated "
        "positions and velocities (t, q1_J, dq1_J, q2_J, dq2_J) to an estimate CSV.",
    )
    parser.add_argument(
        "log", metavar="LOG", nargs="?", help="a log CSV, or a ROS 2 bag (folder, .db3 or .mcap)"
    )
    add_robot_options(parser, positional=False)
    parser.add_argument("--out", metavar="EST.csv", required=True, help="the estimate CSV to write")
    parser.add_argument(
        "--estimator",
        choices=ESTIMATORS,
        default="observer",
        help="observer: observer (10) of the paper (default); finite-difference: backward "
        "differences through a first-order low-pass; high-gain: a model-free linear observer "
        "per encoder; ekf: an extended Kalman filter on the elastic-joint model",
    )
    parser.add_argument("--plot", metavar="EST.png", help="also draw the estimated velocities")
    parser.add_argument(
        "--sensors",
        metavar="FILE.toml",
        help="the sensors that made the log (the sensor TOML): needed by --gains auto, and "
        "the EKF's measurement noise unless --link-noise/--motor-noise give it",
    )
    parser.add_argument(
        "--truth",
        metavar="TRUTH.csv",
        help="true states at the log's samples (estimate CSV format): print the RMS errors and "
        "draw them with --plot",
    )
    parser.add_argument(
        "--skip",
        type=non_negative_number,
        default=0.5,
        metavar="S",
        help="with --truth, leave the first S seconds out of the RMS errors (default 0.5)",
    )
    bags = parser.add_argument_group("ROS 2 bags")
    from ..io.logs import DEFAULT_LINK_TOPIC, DEFAULT_MOTOR_TOPIC

    bags.add_argument(
        "--link-topic",
        default=DEFAULT_LINK_TOPIC,
        help=f"JointState topic of the link encoders (default {DEFAULT_LINK_TOPIC})",
    )
    bags.add_argument(
        "--motor-topic",
        default=DEFAULT_MOTOR_TOPIC,
        help="JointState topic of the motor encoders, positions and efforts "
        f"(default {DEFAULT_MOTOR_TOPIC})",
    )
    observer = parser.add_argument_group("observer (--estimator observer)")
    observer.add_argument(
        "--gains",
        metavar="PRESET|FILE.toml",
        help=f"a preset ({', '.join(GAIN_PRESETS)}; auto: designed for --sensors) or a gains "
        "TOML file (the format of 'flexobs simulate --help'); default: example1 for "
        "elastic_pendulum, example2-case1 for puma560, paper for every other robot",
    )
    observer.add_argument(
        "--method",
        choices=("ab2", "rk4", "exponential"),
        help="discretisation: ab2 (default, except with --gains auto; one evaluation of (10) per "
        "sample), rk4 (four) or exponential (an exponential Rosenbrock step, stable at any "
        "period; the default with --gains auto, whose gains are designed for the method)",
    )
    observer.add_argument(
        "--torque-hold",
        choices=("zero-order", "first-order"),
        help="the torque between samples: held (default, a digital "
        "controller's) or linear (a sampled continuous signal)",
    )
    per_joint = "one value, or one per joint in joint order"
    fd = parser.add_argument_group("finite differences (--estimator finite-difference)")
    fd.add_argument(
        "--cutoff",
        type=positive_number,
        nargs="+",
        metavar="HZ",
        help=f"low-pass cut-off of the link velocity [Hz], {per_joint} (default 20)",
    )
    fd.add_argument(
        "--motor-cutoff",
        type=positive_number,
        nargs="+",
        metavar="HZ",
        help="the same for the motor velocity [Hz] (default: --cutoff)",
    )
    hg = parser.add_argument_group("high-gain observer (--estimator high-gain)")
    hg.add_argument(
        "--bandwidth",
        type=positive_number,
        nargs="+",
        metavar="RAD/S",
        help=f"double pole of the link observers [rad/s], {per_joint} (default 100)",
    )
    hg.add_argument(
        "--motor-bandwidth",
        type=positive_number,
        nargs="+",
        metavar="RAD/S",
        help="the same for the motor observers [rad/s] (default: --bandwidth)",
    )
    ekf = parser.add_argument_group("extended Kalman filter (--estimator ekf)")
    ekf.add_argument(
        "--link-noise",
        type=positive_number,
        nargs="+",
        metavar="RAD",
        help="standard deviation of the link-encoder readings [rad or m] (default 1e-4)",
    )
    ekf.add_argument(
        "--motor-noise",
        type=positive_number,
        nargs="+",
        metavar="RAD",
        help="standard deviation of the motor-encoder readings, link side "
        "[rad or m] (default 1e-5)",
    )
    ekf.add_argument(
        "--acceleration-noise",
        type=positive_number,
        nargs="+",
        metavar="Q",
        help="spectral density of the model error on q1'' [(rad/s²)²·s] (default 1)",
    )
    ekf.add_argument(
        "--torque-noise",
        type=positive_number,
        nargs="+",
        metavar="Q",
        help="spectral density of the torque error [(N·m)²·s] (default 1e-2)",
    )
    # Options of one value per joint take every word up to the next option, LOG included when
    # it follows them (``--stiffness 1e4 LOG``): they accept any word here and
    # :func:`_take_log_back` returns a trailing non-number to LOG.
    for action in parser._actions:
        if action.dest in _PER_JOINT_OPTIONS:
            action.type = _number_or_word
    parser.set_defaults(handler=run_estimate)
    return parser


#: Options that take one value per joint (nargs="+").
_PER_JOINT_OPTIONS = (
    "stiffness",
    "rotor_inertia",
    "cutoff",
    "motor_cutoff",
    "bandwidth",
    "motor_bandwidth",
    "link_noise",
    "motor_noise",
    "acceleration_noise",
    "torque_noise",
)


def _number_or_word(text: str):
    """argparse type: a positive number, or the word itself (LOG after a per-joint option)."""
    try:
        return positive_number(text)
    except argparse.ArgumentTypeError:
        return text


def _take_log_back(args: argparse.Namespace) -> None:
    """Move a LOG swallowed by a per-joint option back to ``args.log``; refuse other words."""
    for name in _PER_JOINT_OPTIONS:
        values = getattr(args, name)
        if values is None:
            continue
        words = [value for value in values if isinstance(value, str)]
        option = "--" + name.replace("_", "-")
        if words and args.log is None and values[-1] == words[-1] and len(words) == 1:
            args.log = values.pop()
            if not values:
                raise ArgumentError(f"{option} needs at least one value before LOG")
            continue
        if words:
            raise ArgumentError(f"{option}: expected a positive number, got {words[0]!r}")
    if args.log is None:
        raise ArgumentError("LOG is needed: a log CSV or a ROS 2 bag")


def _values(values):
    if values is None:
        return None
    return values[0] if len(values) == 1 else np.array(values)


def estimator_from_options(args: argparse.Namespace, robot):
    """The estimator the options ask for, refusing options of another estimator."""
    from ..estimators.catalogue import make_estimator

    options = {}
    for estimator, names in ESTIMATOR_OPTIONS.items():
        for name in names:
            value = getattr(args, name)
            if value is None:
                continue
            if estimator != args.estimator:
                raise ArgumentError(
                    f"--{name.replace('_', '-')} belongs to --estimator {estimator}, not to "
                    f"--estimator {args.estimator}"
                )
            options[name] = value
    gains = options.pop("gains", None)
    if gains is not None and gains not in GAIN_PRESETS:
        from .simulate import read_gains_file

        gains = read_gains_file(gains)
    options = {
        name: _values(value) if isinstance(value, list) else value
        for name, value in options.items()
    }
    sensors = None
    if args.sensors is not None:
        from ..sensors import Sensors

        sensors = Sensors.from_toml(args.sensors)
    if gains == "auto" and sensors is None:
        raise ArgumentError("--gains auto needs --sensors FILE.toml: the gains are made for them")
    if args.estimator == "observer":
        return make_estimator("observer", robot, gains=gains, sensors=sensors, **options)
    return make_estimator(args.estimator, robot, sensors=sensors, **options)


def run_estimate(args: argparse.Namespace) -> int:
    """Handler of ``flexobs estimate``."""
    from ..estimators.offline import estimate_log
    from ..io.logs import read_estimates

    _take_log_back(args)
    if args.robot is None:
        raise ArgumentError("--robot ROBOT is needed: a robot name or a URDF file")
    out = check_output_file(args.out, "--out")
    plot = None if args.plot is None else check_output_file(args.plot, "--plot")
    robot = robot_from_options(args, args.robot)
    estimator = estimator_from_options(args, robot)
    truth = None if args.truth is None else read_estimates(args.truth, robot.joint_names)
    run = estimate_log(
        estimator,
        args.log,
        out,
        joint_types=robot.joint_types,
        keep=True,
        link_topic=args.link_topic,
        motor_topic=args.motor_topic,
    )
    gains = ""
    if args.estimator == "observer":
        if args.gains is None:
            gains = f", gains {default_gains_name(robot)}"
        elif args.gains == "auto":
            gains = (f", gains designed for {args.sensors} (k1 {estimator.observer.gains.k1:g}, "
                     f"{estimator.method} step)")  # fmt: skip
        else:
            gains = f", gains {args.gains}"
    print(
        f"{run.samples} samples, t = {run.t_first:g} to {run.t_last:g} s, estimated by "
        f"{estimator.name}{gains} at {run.rows_per_second:,.0f} samples/s; wrote {run.out}"
    )
    if truth is not None:
        _report_errors(run, truth, robot.joint_names, args.skip)
    if plot is not None:
        from ..estimate_figures import plot_estimates

        written = plot_estimates(
            run.t,
            run.x,
            plot,
            joint_names=robot.joint_names,
            truth=None if truth is None else _aligned(run, truth),
            title=f"{robot.name}: {estimator.name} on {args.log}",
        )
        print(f"wrote {written}")
    return 0


def _aligned(run, truth):
    true_t, true_x = truth
    if true_t.shape != run.t.shape or np.max(np.abs(true_t - run.t)) > 1e-9:
        raise ArgumentError(
            f"--truth holds {true_t.size} samples at other times than the log's {run.t.size}"
        )
    return true_t, true_x


def _report_errors(run, truth, joint_names, skip: float) -> None:
    true_t, true_x = _aligned(run, truth)
    keep = run.t >= run.t_first + skip
    if not keep.any():
        raise ArgumentError(
            f"--skip {skip} s leaves no sample of the {run.t_last - run.t_first:g} s log"
        )
    error = run.x[keep] - true_x[keep]
    rms = np.sqrt(np.mean(error**2, axis=0))  # (4, n)
    print(f"RMS error after the first {skip:g} s [rad/s]:")
    width = max(len(name) for name in joint_names)
    print(f"  {'joint':<{width}}  {'link q1_dot':>12}  {'motor q2_dot':>12}")
    for j, name in enumerate(joint_names):
        print(f"  {name:<{width}}  {rms[1, j]:12.4g}  {rms[3, j]:12.4g}")
    sys.stdout.flush()
