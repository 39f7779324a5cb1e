"""``flexobs simulate ROBOT``: run the observer on one's own robot and save the result.

The robot comes from the registry (a name or a URDF file) with its elastic parameters; the
observer's gains are the paper's choice (25) or a gains file; the links follow a reference
qd(t) under the tracking controller; the result file that is written holds the robot's
description, so ``flexobs replay FILE`` opens it with no robot options.

A gains file is TOML with any of the free gains of observer (10) at its top level; each matrix
is a number (times the identity), a list (the diagonal) or a list of lists (the full matrix);
what it leaves out takes the value of the paper's choice (25):

    # gains.toml
    k1 = 100.0                       # [1/s]
    k2 = 10.0                        # [1/s]
    P1 = [1.0, 170.0, 50.0, 1.0, 1.0, 1.0]
    P3 = 1.0
    P4 = 1.0
    H11 = 1.0                        # [1/s]
    H31 = 0.0                        # [1/s]
    H32 = [[2.0, 0.1], [0.1, 1.0]]   # [1/s] (for a robot of two joints)

With ``--sensors FILE.toml --log LOG`` the command records the run as a real robot would log it
instead (:func:`flexobs.simulation.sampled.record`): a sampled-data loop at the sensors' rate,
the tracking controller fed the true state at each sample and its torque held until the next,
the positions read through the sensor model (:mod:`flexobs.sensors`); it writes the log (CSV, or
a ROS 2 bag) and, with ``--truth TRUTH.csv``, the true states in the estimate CSV format. No
observer runs and no result file is written.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ..errors import ArgumentError, GainError, SimulationError
from .options import (
    add_feedback_option,
    add_robot_options,
    check_output_file,
    check_output_folder,
    finite_number,
    positive_number,
    robot_from_options,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = [
    "add_simulate_parser",
    "read_gains_file",
    "GAIN_KEYS",
    "add_sensor_options",
    "check_sensor_options",
    "record_to_log",
]

#: The keys a gains file may hold: the free gains of observer (10).
GAIN_KEYS = ("k1", "k2", "P1", "P3", "P4", "H11", "H31", "H32")
#: Default amplitude of the sigmoid reference on revolute joints [rad].
DEFAULT_AMPLITUDE = 0.5


def read_gains_file(path: str | Path):
    """The :class:`flexobs.ObserverGains` of a gains file (module docstring).

    Parameters
    ----------
    path : str or pathlib.Path
        The gains TOML file.

    Raises
    ------
    GainError
        If the file is missing, not TOML, holds an unknown key, or gains that violate the
        design conditions.
    """
    from ..estimators.gains import ObserverGains

    path = Path(path)
    try:
        document = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise GainError(f"gains file {str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise GainError(f"gains file {str(path)!r} is not a readable TOML file: {exc}") from exc
    unknown = sorted(set(document) - set(GAIN_KEYS))
    if unknown:
        raise GainError(
            f"gains file {str(path)!r} has unknown keys {unknown}; expected any of "
            f"{', '.join(GAIN_KEYS)}"
        )
    paper = ObserverGains.paper()
    values = {key: document.get(key, getattr(paper, key)) for key in GAIN_KEYS}
    try:
        return ObserverGains(**values)
    except GainError as exc:
        raise GainError(f"gains file {str(path)!r}: {exc}") from exc


def add_simulate_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``simulate`` subcommand.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``flexobs`` command's subcommands.
    """
    parser = subparsers.add_parser(
        "simulate",
        help="run the observer on a robot of your choice and save the result file",
        description="Simulate a robot with elastic joints following a reference under the "
        "tracking controller, with observer (10) running alongside, and save the result "
        "(.npz) with the robot's description, so that 'flexobs replay FILE' opens it without "
        "robot options. The robot starts at rest at the link positions --q0, its motors where "
        "the springs hold the links against gravity (q2 = q1 + K⁻¹ h(q1)).",
    )
    add_robot_options(parser, positional=True)
    observer = parser.add_argument_group("observer")
    observer.add_argument(
        "--gains",
        default="paper",
        metavar="paper|FILE.toml",
        help="the paper's choice (25): k1 = 100, k2 = 10, P1 = P3 = P4 = H11 = H32 = I, "
        "H31 = 0 (default 'paper'); or a TOML file with any of k1, k2 [1/s], P1, P3, P4, "
        "H11, H31, H32 (a number: times the identity; a list: the diagonal; a list of lists: "
        "the matrix), the rest as in (25)",
    )
    reference = parser.add_argument_group("reference qd(t) and start")
    reference.add_argument(
        "--reference",
        choices=("sigmoid", "constant"),
        default="sigmoid",
        help="sigmoid: qd = offset + amplitude·tanh(t/2), the paper's (default); constant: "
        "qd = --set-point",
    )
    per_joint = "one value for every joint or one per joint in joint order"
    reference.add_argument(
        "--amplitude",
        type=finite_number,
        nargs="+",
        metavar="A",
        help=f"sigmoid amplitude, {per_joint} [rad or m] (default {DEFAULT_AMPLITUDE} rad on "
        "revolute joints, 0 on prismatic ones)",
    )
    reference.add_argument(
        "--offset",
        type=finite_number,
        nargs="+",
        metavar="Q",
        help=f"sigmoid value at t = 0, {per_joint} [rad or m] (default 0)",
    )
    reference.add_argument(
        "--set-point",
        type=finite_number,
        nargs="+",
        metavar="Q",
        help=f"the constant reference, {per_joint} [rad or m]; needed with --reference constant",
    )
    reference.add_argument(
        "--q0",
        type=finite_number,
        nargs="+",
        metavar="Q",
        help=f"link positions at t = 0, {per_joint} [rad or m] (default qd(0))",
    )
    reference.add_argument(
        "--velocity-error",
        type=finite_number,
        nargs="+",
        metavar="E",
        help=f"start the observer with its link and motor velocity estimates off by E, "
        f"{per_joint} [rad/s or m/s] (default 0: the estimate starts from the measured "
        "positions with zero velocities, which is exact for a robot starting at rest)",
    )
    run = parser.add_argument_group("run")
    run.add_argument(
        "--t-final", type=positive_number, default=5.0, help="simulated span [s] (default 5)"
    )
    run.add_argument(
        "--sample-time",
        type=positive_number,
        default=0.01,
        help="spacing of the stored samples [s] (default 0.01)",
    )
    add_feedback_option(run)
    run.add_argument(
        "--method",
        help="'auto' (default: chosen from the robot and gains) or a scipy.integrate.solve_ivp "
        "method: RK23, RK45, DOP853, Radau, BDF, LSODA",
    )
    run.add_argument(
        "--out",
        metavar="FILE.npz",
        help="the result file to write (default: ROBOT's name or file stem, with .npz)",
    )
    add_sensor_options(parser)
    parser.set_defaults(handler=run_simulate)
    return parser


def add_sensor_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--sensors``, ``--log``, ``--log-format`` and ``--truth``: record through sensors.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The subcommand's parser.
    """
    group = parser.add_argument_group(
        "record through sensors",
        "With --sensors, record a sampled-data run (controller fed the true state at each "
        "sample, torque held until the next) through the sensor model and write it as a log, "
        "instead of running the observer.",
    )
    group.add_argument(
        "--sensors",
        metavar="FILE.toml",
        help="a sensor file: sample_rate [Hz], delay [samples], seed, and [default] and "
        "[joints.<joint name>] tables of link_counts, motor_counts (counts per revolution), "
        "gear_ratio, link_noise, motor_noise [rad or m], torque_noise [N·m or N]",
    )
    group.add_argument(
        "--log",
        metavar="LOG",
        help="the log to write (needs --sensors): a CSV file, or a ROS 2 bag folder",
    )
    group.add_argument(
        "--log-format",
        choices=("csv", "rosbag2"),
        help="format of --log (default: csv for a name ending in .csv, else rosbag2)",
    )
    group.add_argument(
        "--truth",
        metavar="TRUTH.csv",
        help="also write the true states at the samples, in the estimate CSV format (t, q1_J, "
        "dq1_J, q2_J, dq2_J)",
    )


def check_sensor_options(args: argparse.Namespace, refused: dict | None = None):
    """The sensors and output paths of ``--sensors``, ``--log``, ``--truth``, or None.

    ``refused`` maps option names to their values that make no sense with ``--sensors`` (given
    when not None or True). Everything is checked before any work is done.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    refused : dict of str to object, optional
        Option name -> its value.

    Returns
    -------
    (Sensors, pathlib.Path, str, pathlib.Path or None) or None
        Sensors, log path, log format and truth path; None without ``--sensors``.
    """
    from ..sensors import Sensors

    if args.sensors is None:
        for option, value in (("--log", args.log), ("--log-format", args.log_format),
                              ("--truth", args.truth)):  # fmt: skip
            if value is not None:
                raise ArgumentError(f"{option} needs --sensors FILE.toml (the sensor model)")
        return None
    if args.log is None:
        raise ArgumentError("--sensors needs --log LOG (the log to write)")
    for option, value in (refused or {}).items():
        if value is not None and value is not False:
            raise ArgumentError(
                f"{option} belongs to the observer's run, not to recording a log with --sensors"
            )
    log_format = args.log_format or ("csv" if args.log.lower().endswith(".csv") else "rosbag2")
    if log_format == "csv":
        log = check_output_file(args.log, "--log")
    else:
        log = Path(args.log)
        if log.exists():
            raise ArgumentError(
                f"--log {str(log)!r} exists; a ROS 2 bag is written to a new folder"
            )
        check_output_folder(log, "--log")
    truth = None if args.truth is None else check_output_file(args.truth, "--truth")
    return Sensors.from_toml(args.sensors), log, log_format, truth


def record_to_log(checked, robot, controller, reference, x0, t_final: float) -> int:
    """Record a run (:func:`flexobs.simulation.sampled.record`) and write its log and truth.

    Prints one line; returns 0.

    Parameters
    ----------
    checked : tuple
        What :func:`check_sensor_options` returned.
    robot : ElasticRobot
        The plant.
    controller : Controller
        The controller, fed the true state at each sample.
    reference : Reference
        The link reference, written to the log.
    x0 : numpy.ndarray, shape (4, n)
        Absolute initial state (q1, q1', q2, q2') [rad, rad/s, rad, rad/s].
    t_final : float
        Span [s].
    """
    from ..simulation.sampled import record

    sensors, log, log_format, truth = checked
    run = record(robot, controller, sensors, t_final, x0, reference=reference,
                 progress=sys.stderr.isatty())  # fmt: skip
    written = run.write_log(log, log_format)
    message = (
        f"wrote {written}: robot {robot.name!r} ({robot.nv} joints), {run.t.size} samples at "
        f"{sensors.sample_rate:g} Hz over {run.t[-1]:g} s, noise seed {run.seed}"
    )
    if truth is not None:
        message += f"; true states in {run.write_truth(truth)}"
    print(message, flush=True)
    return 0


def _out_path(args: argparse.Namespace) -> Path:
    if args.out is not None:
        out = Path(args.out)
        return out if out.suffix == ".npz" else out.with_name(out.name + ".npz")
    return Path(Path(args.robot).stem + ".npz")


def _vector(values, robot, option: str, default: np.ndarray) -> np.ndarray:
    """One value for every joint, or one per joint; ``default`` when not given."""
    if values is None:
        return default
    if len(values) == 1:
        return np.full(robot.nv, values[0])
    if len(values) != robot.nv:
        raise ArgumentError(
            f"{option} has {len(values)} values; give one, or one per joint of robot "
            f"{robot.name!r} ({robot.nv}: {', '.join(robot.joint_names)})"
        )
    return np.array(values, dtype=float)


def _reference(args: argparse.Namespace, robot):
    from ..model.reference import ConstantReference, SigmoidReference

    zeros = np.zeros(robot.nv)
    if args.reference == "constant":
        for option, value in (("--amplitude", args.amplitude), ("--offset", args.offset)):
            if value is not None:
                raise ArgumentError(f"{option} belongs to --reference sigmoid, not constant")
        if args.set_point is None:
            raise ArgumentError("--reference constant needs --set-point [rad or m]")
        return ConstantReference(_vector(args.set_point, robot, "--set-point", zeros))
    if args.set_point is not None:
        raise ArgumentError("--set-point belongs to --reference constant, not sigmoid")
    revolute = np.array([kind == "revolute" for kind in robot.joint_types])
    amplitude = _vector(args.amplitude, robot, "--amplitude", DEFAULT_AMPLITUDE * revolute)
    offset = _vector(args.offset, robot, "--offset", zeros)
    return SigmoidReference(amplitude, offset)


def run_simulate(args: argparse.Namespace) -> int:
    """Handler of ``flexobs simulate``."""
    from ..estimators.gains import ObserverGains
    from ..estimators.observer import Observer
    from ..simulation.closed_loop import simulate
    from ..simulation.controller import TrackingController

    refused = {"--out": args.out, "--velocity-error": args.velocity_error,
               "--method": args.method, "--gains": None if args.gains == "paper" else args.gains,
               "--feedback": None if args.feedback == "state" else args.feedback}  # fmt: skip
    sensing = check_sensor_options(args, refused)
    if sensing is None:
        out = check_output_file(_out_path(args), "--out")
        gains = ObserverGains.paper() if args.gains == "paper" else read_gains_file(args.gains)
    robot = robot_from_options(args, args.robot)
    reference = _reference(args, robot)
    q0 = _vector(args.q0, robot, "--q0", reference.evaluate(0.0)[0].copy())
    controller = TrackingController(robot, reference)
    n = robot.nv
    x0 = robot.rest_state(q0)[0].reshape(-1)  # K (q1 - q2) + h = 0
    if sensing is not None:
        return record_to_log(sensing, robot, controller, reference, x0, args.t_final)
    observer = Observer(robot, gains, reference)
    options = {"feedback": args.feedback, "sample_time": args.sample_time}
    if args.velocity_error is not None:
        error = _vector(args.velocity_error, robot, "--velocity-error", np.zeros(n))
        x_hat0 = x0.copy()  # absolute (q̂1, q̂1', q̂2, q̂2'): exact positions, wrong velocities
        x_hat0[n : 2 * n] += error
        x_hat0[3 * n :] += error
        options["x_hat0"] = x_hat0
    if args.method is not None:
        options["method"] = args.method
    settings = {
        "command": "simulate",
        "gains_source": args.gains,
        "reference_kind": args.reference,
    }
    try:
        result = simulate(observer, controller, args.t_final, x0, settings=settings, **options)
    except SimulationError as exc:
        if exc.result is None:
            raise
        written = exc.result.save(out)
        raise SimulationError(f"{exc}; what was computed is in {written}", exc.result) from exc
    written = result.save(out)
    norm = result.error_norm
    print(
        f"wrote {written}: robot {robot.name!r} ({n} joints), {result.t.size} samples over "
        f"{result.t[-1]:g} s; observer error |x̃| {norm[0]:.3g} at t = 0, {norm[-1]:.3g} at "
        f"t = {result.t[-1]:g} s",
        flush=True,
    )
    return 0
