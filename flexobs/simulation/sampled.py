"""Sampled-data runs recorded through a sensor model, as on a real robot, and written as logs.

:func:`record` runs the closed loop the way a digital controller does: at each sample
t_k = k / sample_rate the controller sees the true plant state x(t_k) and computes u_k, which is
held (zero-order hold) until t_{k+1}; the plant, model (1), is integrated over each interval
[t_k, t_{k+1}] with u_k constant. The true states are then read through the
:class:`flexobs.sensors.Sensors` (quantization, noise, delay), which gives what an estimator
would see: y1, y2 and the logged torque. No estimator runs here; a :class:`SensorRun` writes the
log (:meth:`SensorRun.write_log`) and the true states (:meth:`SensorRun.write_truth`) to compare
estimates with.

Integration
-----------
One :func:`scipy.integrate.solve_ivp` call per sample interval (the held torque jumps at every
sample, where a solver must restart), DOP853 at rtol 1e-10 and atol 1e-12 by default, each call
starting from the last step size of the previous one. DOP853 suits model (1): nothing damps the
elastic modes, so an implicit method must follow their oscillation as closely as an explicit
one and pays for its factorisations on top.

Cost, measured on the PUMA 560 of Example 2 (modes up to 806 Hz, 5064 rad/s) with its tracking
controller at 1 kHz, on two shared cores (other jobs running, so times vary by a factor 2):
DOP853 at rtol 1e-10 takes 73k right-hand-side evaluations per second of simulated time over
the first second (93k over 5 s), 0.9 to 2.2 s of computing per simulated second. Over the first
0.3 s its states differ from a DOP853 run at rtol 1e-13 by 1.2e-9 at most; at rtol 1e-9 it
takes 0.7 times as long and errs by 1.1e-8; LSODA at 1e-10 costs about as much as DOP853 (4e-9),
RK45 1.3 times, Radau 8 times. The elastic pendulum of Example 1 takes 25k evaluations per
simulated second (two DOP853 steps per sample: the per-sample restart dominates), 0.3 to 0.6 s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from .._validate import as_number, as_vector
from ..errors import ArgumentError, ArgumentTypeError, SimulationError
from ..model.reference import Reference, as_reference
from ..model.robot import ElasticRobot
from ..sensors import Sensors

__all__ = ["SensorRun", "record", "LOG_FORMATS"]

#: The formats :meth:`SensorRun.write_log` writes.
LOG_FORMATS = ("csv", "rosbag2")


@dataclass
class SensorRun:
    """A sampled-data run and what its sensors read.

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times t_k = k / sample_rate [s].
    x : numpy.ndarray, shape (N, 4, n)
        True absolute states at the samples, rows q1 [rad or m], q1' [rad/s or m/s],
        q2 [rad or m, link side], q2' [rad/s or m/s].
    u : numpy.ndarray, shape (N, n)
        Torques applied over [t_k, t_{k+1}) [N·m or N].
    y1, y2 : numpy.ndarray, shape (N, n)
        Measured link and motor positions (link side) [rad or m].
    u_measured : numpy.ndarray, shape (N, n)
        The logged torque: ``u`` with the sensors' torque noise [N·m or N].
    qd : numpy.ndarray, shape (N, n), or None
        The link reference at the samples [rad or m], when the run had one.
    robot : ElasticRobot
    sensors : Sensors
    seed : int
        The seed of the sensor noise; the same seed gives the same readings.
    stats : dict
        Integrator settings and counts (method, rtol, atol, right-hand-side evaluations).
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    y1: np.ndarray
    y2: np.ndarray
    u_measured: np.ndarray
    qd: np.ndarray | None
    robot: ElasticRobot
    sensors: Sensors
    seed: int
    stats: dict

    def write_log(self, path, format: str = "csv", **options) -> Path:  # noqa: A002
        """Write the measurements as a log: a log CSV, or a ROS 2 bag.

        Parameters
        ----------
        path : str or path-like
            The CSV file, or the bag's folder.
        format : {"csv", "rosbag2"}
        **options
            Passed to the bag writer (:func:`flexobs.io.rosbag.write_bag`: topic names,
            storage).

        Returns
        -------
        pathlib.Path
        """
        if format not in LOG_FORMATS:
            raise ArgumentError(f"format must be one of {', '.join(LOG_FORMATS)}, got {format!r}")
        names = self.robot.joint_names
        if format == "csv":
            if options:
                raise ArgumentError(f"options {sorted(options)} belong to rosbag2 logs, not csv")
            from ..io.logs import write_log

            return write_log(path, names, self.t, self.y1, self.y2, self.u_measured, self.qd,
                             comment=self._comment())  # fmt: skip
        from ..io.rosbag import write_bag

        return write_bag(path, names, self.t, self.y1, self.y2, self.u_measured, **options)

    def write_truth(self, path) -> Path:
        """Write the true states in the estimate CSV format (t, q1_J, dq1_J, q2_J, dq2_J).

        Parameters
        ----------
        path : str or path-like
            The CSV file to write.
        """
        from ..io.logs import EstimateWriter

        with EstimateWriter(path, self.robot.joint_names) as writer:
            writer.write(self.t, self.x)
        return Path(path)

    def _comment(self) -> str:
        description = self.sensors.describe()
        return (
            f"flexobs sampled-data run of robot {self.robot.name!r} ({self.robot.nv} joints), "
            f"{self.t.size} samples at {self.sensors.sample_rate:g} Hz, noise seed {self.seed}\n"
            f"sensors: {description}"
        )


def _check_controller(controller, n: int) -> None:
    if not callable(getattr(controller, "torque", None)):
        raise ArgumentTypeError(
            f"controller must have a torque(t, q1, q1_dot, q2, q2_dot, out) method, got "
            f"{type(controller).__name__}"
        )
    size = getattr(controller, "n", n)
    if size != n:
        raise ArgumentError(f"controller is for {size} joints, the robot has {n}")


def record(
    robot: ElasticRobot,
    controller,
    sensors: Sensors,
    t_final: float,
    x0=None,
    *,
    reference=None,
    seed: int | None = None,
    progress: bool = False,
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> SensorRun:
    """Record a sampled-data closed-loop run through a sensor model (module docstring).

    Parameters
    ----------
    robot : ElasticRobot
        The plant, model (1).
    controller : Controller
        Called at each sample with the true state, ``controller.torque(t, q1, q1', q2, q2',
        out)``; its torque is held until the next sample.
    sensors : Sensors
        The sample rate and what is measured.
    t_final : float
        Span [s]; the samples are t_k = k / sample_rate for t_k <= t_final (up to rounding).
    x0 : array_like, shape (4 n,) or (4, n), optional
        Absolute initial state (q1, q1', q2, q2') [rad, rad/s, rad, rad/s]; rest at zero by
        default.
    reference : Reference, optional
        The link reference, sampled into :attr:`SensorRun.qd` (and the log's qd columns).
    seed : int, optional
        Seed of the sensor noise; by default ``sensors.seed``, else a fresh one (kept in the
        result).
    progress : bool
        Show a tqdm progress bar.
    rtol, atol : float
        Tolerances of the integrator (DOP853): relative [-] and absolute, in the units of each
        state component [rad, rad/s].

    Returns
    -------
    SensorRun

    Raises
    ------
    SensorError
        If the sensors name joints the robot does not have.
    SimulationError
        If the integrator fails, or the state or the torque become non-finite.
    """
    if not isinstance(robot, ElasticRobot):
        raise ArgumentTypeError(f"robot must be an ElasticRobot, got {type(robot).__name__}")
    if not isinstance(sensors, Sensors):
        raise ArgumentTypeError(f"sensors must be a Sensors, got {type(sensors).__name__}")
    n = robot.nv
    _check_controller(controller, n)
    t_final = as_number(t_final, "t_final", " [s]", positive=True)
    rtol = as_number(rtol, "rtol", positive=True)
    atol = as_number(atol, "atol", positive=True)
    sensors.for_joints(robot.joint_names, robot.joint_types)  # names checked before the run
    if reference is not None and not isinstance(reference, Reference):
        reference = as_reference(reference, n)
    if reference is not None and reference.n != n:
        raise ArgumentError(f"reference is for {reference.n} joints, the robot has {n}")
    if seed is None:
        seed = sensors.seed
    if seed is None:
        seed = int(np.random.SeedSequence().entropy)
    elif isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ArgumentError(f"seed must be a whole number >= 0, got {seed!r}")
    if x0 is None:
        state = np.zeros(4 * n)
    else:
        try:
            state = np.array(x0, dtype=float).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise ArgumentTypeError(f"x0 must be an array of shape (4, {n}), got {x0!r}") from exc
        state = as_vector(state, 4 * n, "x0").copy()

    rate = sensors.sample_rate
    count = int(math.floor(t_final * rate * (1.0 + 1e-12))) + 1  # t_final itself, if on the grid
    t = np.arange(count) / rate
    x = np.empty((count, 4, n))
    u = np.empty((count, n))
    held = np.zeros(n)

    def derivative(_t, s):
        # A new array per call: the Runge-Kutta stages keep the arrays they are given.
        return robot.plant_derivative_unchecked(s, held, np.empty(4 * n))

    evaluations = 0
    step = None
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=count, desc=f"record {robot.name}", unit="sample")
    try:
        for k in range(count):
            x[k] = state.reshape(4, n)
            q1, dq1, q2, dq2 = x[k]
            controller.torque(float(t[k]), q1, dq1, q2, dq2, held)
            if not np.all(np.isfinite(held)):
                raise SimulationError(
                    f"the controller's torque at t = {t[k]:g} s (sample {k}) is not finite: {held}"
                )
            u[k] = held
            if bar is not None:
                bar.update(1)
            if k == count - 1:
                break
            options = {} if step is None else {"first_step": min(step, t[k + 1] - t[k])}
            solution = solve_ivp(derivative, (t[k], t[k + 1]), state, method="DOP853",
                                 rtol=rtol, atol=atol, **options)  # fmt: skip
            evaluations += solution.nfev
            if solution.status != 0 or not np.all(np.isfinite(solution.y[:, -1])):
                raise SimulationError(
                    f"the plant could not be integrated from t = {t[k]:g} s to {t[k + 1]:g} s "
                    f"(sample {k}): {solution.message}"
                )
            if solution.t.size > 1:
                step = float(np.max(np.diff(solution.t)))  # the last step may be cut short
            state = solution.y[:, -1].copy()
    finally:
        if bar is not None:
            bar.close()

    y1, y2, u_measured = sensors.measure(
        x[:, 0], x[:, 2], u, joint_names=robot.joint_names, joint_types=robot.joint_types,
        seed=int(seed),
    )  # fmt: skip
    qd = None
    if reference is not None:
        qd = reference.evaluate_many(t)[:, 0].copy()
    stats = {"method": "DOP853", "rtol": rtol, "atol": atol, "nfev": evaluations}
    return SensorRun(t, x, u, y1, y2, u_measured, qd, robot, sensors, int(seed), stats)
