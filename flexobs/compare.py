"""Every estimator on the same logs of the paper's two examples: errors, tuning and cost.

:func:`run_comparison` answers the question a reviewer asks first: is the paper's observer
better than differentiating the encoders, or than a Kalman filter, on the readings a real
controller gets? It records each case as a sampled-data run at 1 kHz, reads it through several
sensor settings, runs every estimator on the same readings and reports the link- and
motor-velocity errors and the cost per sample.

Cases
-----
``"pendulum"``
    Example 1 (:func:`~flexobs.paper.examples.example1_setup` with P1 = 1): the elastic
    pendulum tracking qd = tanh(t/2) under its :class:`~flexobs.TrackingController`. It has no
    gearbox data; its motor encoder is given a gear ratio of :data:`PENDULUM_GEAR_RATIO` = 50.
``"puma560"``
    Example 2, case 1 (:func:`~flexobs.paper.examples.example2_setup`): the PUMA 560 tracking
    qd = (0, tanh(t/2), tanh(t/2), 0, 0, 0), with the gear ratios of the bundled
    ``puma560.sensors.toml`` (Armstrong, Khatib & Burdick 1986).

Each case starts at rest at q = 0 and is recorded with :func:`~flexobs.simulation.sampled.record`
(the controller sees the true state at each sample, its torque is held until the next). The
controller never sees the sensors, so the trajectory does not depend on them: each plant is
integrated once and its true states are read through every sensor setting with
:meth:`~flexobs.sensors.Sensors.measure`, exactly what ``record`` does with those sensors.

Sensor settings (:data:`SETTINGS`, :func:`sensor_settings`), all at 1 kHz
-------------------------------------------------------------------------
``"ideal"``
    Exact readings of q1 and q2, no delay.
``"quantized"``
    2^14 counts per link revolution; 2^17 counts per motor-shaft revolution, the motor turning
    the case's gear ratio times per revolution of q2 (one count is 2π / (2^17 G) rad of q2).
``"noisy"``
    Quantized, plus Gaussian noise of :data:`LINK_NOISE` = 1e-4 rad on y1,
    :data:`MOTOR_NOISE` = 1e-5 rad on y2 (link side), and on the logged torque
    :data:`TORQUE_NOISE_FRACTION` = 0.1 % of each joint's peak |u| in the evaluation run.
``"delayed"``
    Quantized, positions one sample late (the torque is not delayed).
``"model-error"``
    Quantized sensors on a plant that is not the estimators' model: the plant's K and B3 are
    :data:`MODEL_ERROR` ``stiffness`` = +10 % and ``rotor_inertia`` = +10 % larger, and the
    mass, first moment and rotational inertia of every link body ``link_inertia`` = -10 %
    (:func:`perturbed_robot`). The estimators and the controller keep the nominal model.

Estimators (:data:`~flexobs.estimators.catalogue.ESTIMATORS`)
-------------------------------------------------------------
``observer``: observer (10) with the robot's default gains (Example 1 with P1 = 1, Example 2
case 1; :func:`~flexobs.estimators.catalogue.default_gains`), never tuned here, given the
case's reference qd(t). ``finite-difference``, ``high-gain``, ``ekf``: the baselines of
:mod:`flexobs.estimators.baselines` and :mod:`flexobs.estimators.ekf`. Every estimator starts
from the first measurement (positions measured, velocities zero); the errors are measured after
the first ``skip`` = 0.5 s.

Honest tuning
-------------
Each baseline's parameters are chosen by a grid search (:data:`DEFAULT_GRIDS`,
:func:`tune_estimator`) minimising the link- plus motor-velocity RMS error on a TUNING run: the
same case with the reference amplitude scaled by :data:`TUNING_AMPLITUDE` = 0.8 and the sensor
noise drawn with seed ``seed + 1``; the chosen values are then evaluated on the evaluation run
(amplitude 1, seed ``seed``), which the search never sees. Finite differences: the cutoff of the
link and of the motor low-pass [Hz] (no filter is a grid point). High-gain observer: the link
and motor bandwidths [rad/s]. The link and motor channels of these two are independent, so the
best cutoff (bandwidth) of each channel, found on one 1-D grid, is the minimum of the sum over
the whole 2-D grid. EKF: the measurement noise is the sensors' equivalent noise,
sqrt(step² / 12 + noise²) per encoder (floored at :data:`EKF_NOISE_FLOOR` for exact readings);
the process noise is searched on a 2-D grid of spectral densities [(rad/s²)²·s] on the link
accelerations (``acceleration_noise``) and on the motor accelerations (``torque_noise`` =
that density times B3²). A chosen value at the edge of its grid is marked "(grid edge)" in
the table: the best may lie beyond. ``tune=False`` keeps each estimator's defaults (the EKF's
noise still from the sensors).

Metrics
-------
Per (case, setting, estimator), after ``skip``: RMS over joints and samples and peak (max |·|)
of the link-velocity error q̂1' - q1' and of the motor-velocity error q̂2' - q2' [rad/s], and
each joint's RMS. Cost: µs per ``update`` call (median of ``timing_passes`` timed passes over
the evaluation run's samples, the first being the pass whose estimates are reported), beside
the µs of one bare ``pin.aba`` call on the same robot timed just before (median of five loops
of 2000 calls), so that ratios carry from machine to machine. Small matrices run fastest with
a single BLAS thread (``OPENBLAS_NUM_THREADS=1``); on a loaded machine a threaded BLAS can make
the EKF's matrix exponential many times slower.

Outputs (``out_dir``), each written as soon as it is produced
--------------------------------------------------------------
``<case>/<setting>/log.csv`` and ``truth.csv`` (the evaluation run's log and true states),
``tuning-log.csv`` and ``tuning-truth.csv`` (the tuning run's), ``<estimator>.csv`` (its
estimates); and, rewritten after every setting, ``comparison.md`` (the table),
``comparison.csv``, ``comparison.json`` (everything, with the tuning scores and per-joint
errors) and ``comparison.png`` (grouped bars, one panel per case, log scale).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import os
import platform
import statistics
import sys
import time
from dataclasses import dataclass, field
from numbers import Integral, Real
from pathlib import Path

import numpy as np
import pinocchio as pin

from .errors import ArgumentError, ArgumentTypeError, EstimationError, ParameterError
from .estimators.catalogue import ESTIMATORS, default_gains_name, make_estimator
from .estimators.streaming import single_threaded_blas
from .model.reference import SigmoidReference
from .model.registry import bundled_urdf
from .model.robot import ElasticRobot
from .sensors import Sensors
from .simulation.controller import TrackingController
from .simulation.sampled import SensorRun, record

__all__ = [
    "CASES",
    "SETTINGS",
    "DEFAULT_GRIDS",
    "MODEL_ERROR",
    "PlantPerturbation",
    "ComparisonCase",
    "Tuning",
    "ComparisonRow",
    "Comparison",
    "comparison_case",
    "sensor_settings",
    "perturbed_robot",
    "through_sensors",
    "velocity_errors",
    "tune_estimator",
    "estimator_options",
    "run_comparison",
]

#: The cases, in table order.
CASES = ("pendulum", "puma560")
#: The sensor settings, in table order (module docstring).
SETTINGS = ("ideal", "quantized", "noisy", "delayed", "model-error")
#: Sample rate of every setting [Hz].
SAMPLE_RATE = 1000.0
#: Encoder resolutions [bits]: link, motor shaft.
LINK_BITS, MOTOR_BITS = 14, 17
#: Gear ratio given to the pendulum's motor encoder (it has no gearbox data).
PENDULUM_GEAR_RATIO = 50.0
#: Noise standard deviations of the "noisy" setting: y1 [rad], y2 [rad, link side].
LINK_NOISE, MOTOR_NOISE = 1e-4, 1e-5
#: Torque noise of the "noisy" setting, as a fraction of each joint's peak |u|.
TORQUE_NOISE_FRACTION = 1e-3
#: Reference amplitude of the tuning run, relative to the evaluation run's.
TUNING_AMPLITUDE = 0.8
#: The EKF's measurement noise where the readings are exact [rad].
EKF_NOISE_FLOOR = 1e-7
#: Tuning grids. finite-difference: low-pass cutoffs [Hz] (None: no filter); high-gain:
#: bandwidths [rad/s]; ekf: process-noise densities [(rad/s²)²·s] on the link and the motor
#: accelerations, every pair searched.
DEFAULT_GRIDS = {
    "finite-difference": (1.0, 2.0, 3.0, 5.0, 7.0, 10.0, 15.0, 20.0, 30.0, 50.0, 70.0, 100.0,
                          150.0, 200.0, 300.0, 500.0, None),
    "high-gain": (10.0, 15.0, 20.0, 30.0, 50.0, 70.0, 100.0, 150.0, 200.0, 300.0, 500.0,
                  700.0, 1000.0, 1500.0, 2000.0, 3000.0, 5000.0),
    "ekf": {
        "acceleration_noise": (1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0, 1e1, 1e2, 1e3, 1e4),
        "motor_acceleration_noise": (1e-8, 1e-6, 1e-4, 1e-2, 1.0),
    },
}  # fmt: skip
_GRID_OPTION = {"finite-difference": "cutoff", "high-gain": "bandwidth"}
_MOTOR_OPTION = {"finite-difference": "motor_cutoff", "high-gain": "motor_bandwidth"}
_UNITS = {"finite-difference": "Hz", "high-gain": "rad/s"}


# ------------------------------------------------------------------------------ the plant
@dataclass(frozen=True)
class PlantPerturbation:
    """How far the plant is from the estimators' model, as relative changes (0.1 = +10 %).

    Parameters
    ----------
    stiffness : float
        Relative change of K (every entry).
    rotor_inertia : float
        Relative change of B3.
    link_inertia : float
        Relative change of the mass, first moment and rotational inertia of every link body
        (its centre of mass stays where it is).
    """

    stiffness: float = 0.10
    rotor_inertia: float = 0.10
    link_inertia: float = -0.10

    def __post_init__(self) -> None:
        for item in dataclasses.fields(self):
            value = getattr(self, item.name)
            if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value):
                raise ParameterError(
                    f"PlantPerturbation.{item.name} must be a finite relative change, got {value!r}"
                )
            if not value > -1.0:
                raise ParameterError(
                    f"PlantPerturbation.{item.name} must be > -1 (a factor 1 + change > 0), "
                    f"got {value!r}"
                )
            object.__setattr__(self, item.name, float(value))

    def describe(self) -> dict:
        """The three relative changes by name."""
        return dataclasses.asdict(self)


#: The plant error of the "model-error" setting.
MODEL_ERROR = PlantPerturbation()


def perturbed_robot(robot: ElasticRobot, perturbation: PlantPerturbation = MODEL_ERROR):
    """A copy of ``robot`` whose K, B3 and link inertias are changed by ``perturbation``.

    Parameters
    ----------
    robot : ElasticRobot
        The nominal robot; it is not changed.
    perturbation : PlantPerturbation
        Relative changes.

    Returns
    -------
    ElasticRobot
        K' = (1 + stiffness) K [N·m/rad], B3' = (1 + rotor_inertia) B3 [kg·m²], and every
        body's mass [kg], first moment m c [kg·m] and rotational inertia [kg·m²] times
        (1 + link_inertia), on a copy of the Pinocchio model.
    """
    if not isinstance(robot, ElasticRobot):
        raise ArgumentTypeError(f"robot must be an ElasticRobot, got {type(robot).__name__}")
    if not isinstance(perturbation, PlantPerturbation):
        raise ArgumentTypeError(
            f"perturbation must be a PlantPerturbation, got {type(perturbation).__name__}"
        )
    model = pin.Model(robot.model)
    scale = 1.0 + perturbation.link_inertia
    for i in range(1, model.njoints):
        body = model.inertias[i]
        # Mass and inertia about the centre of mass scaled, lever kept: the whole spatial
        # inertia, first moment included, scales by the same factor.
        model.inertias[i] = pin.Inertia(body.mass * scale, body.lever.copy(), body.inertia * scale)
    return ElasticRobot(
        model,
        robot.K * (1.0 + perturbation.stiffness),
        robot.rotor_inertia * (1.0 + perturbation.rotor_inertia),
        name=f"{robot.name} (plant with model error)",
    )


# ------------------------------------------------------------------------------ cases
@dataclass
class ComparisonCase:
    """One example of the comparison: the robot, its references, controllers and encoders.

    Attributes
    ----------
    name : str
        ``"pendulum"`` or ``"puma560"``.
    title : str
    robot : ElasticRobot
        The estimators' (nominal) model.
    reference, tuning_reference : Reference
        qd(t) of the evaluation run and of the tuning run (amplitude x TUNING_AMPLITUDE).
    x0 : numpy.ndarray, shape (4, n)
        Absolute initial state (q1, q1', q2, q2') [rad, rad/s, rad, rad/s].
    gear_ratios : dict of str to float
        Motor-shaft revolutions per revolution of q2, per joint.
    """

    name: str
    title: str
    robot: ElasticRobot
    reference: object
    tuning_reference: object
    x0: np.ndarray
    gear_ratios: dict

    def controller(self, reference) -> TrackingController:
        """The example's tracking controller (nominal model) for ``reference``."""
        return TrackingController(self.robot, reference)


def comparison_case(name: str) -> ComparisonCase:
    """The case ``name`` of :data:`CASES` (module docstring)."""
    from .paper.examples import example1_setup, example2_setup

    if name == "pendulum":
        robot, observer, _, x0, _ = example1_setup(1.0)
        title = "Example 1, elastic pendulum"
        ratios = {robot.joint_names[0]: PENDULUM_GEAR_RATIO}
    elif name == "puma560":
        robot, observer, _, x0, _ = example2_setup(1)
        title = "Example 2, PUMA 560"
        file = Sensors.from_toml(bundled_urdf("puma560").with_name("puma560.sensors.toml"))
        ratios = {joint: file.joint(joint).gear_ratio for joint in robot.joint_names}
    else:
        raise ArgumentError(f"case must be one of {', '.join(CASES)}, got {name!r}")
    reference = observer.reference
    tuning = SigmoidReference(reference.amplitude * TUNING_AMPLITUDE, reference.offset)
    return ComparisonCase(name, title, robot, reference, tuning, np.reshape(x0, (4, -1)), ratios)


def sensor_settings(case: ComparisonCase, peak_torque=None) -> dict:
    """The sensors of every setting of :data:`SETTINGS` for ``case`` (module docstring).

    Parameters
    ----------
    case : ComparisonCase
    peak_torque : array_like, shape (n,), optional
        Peak |u| per joint [N·m], which scales the "noisy" setting's torque noise; no torque
        noise without it.

    Returns
    -------
    dict of str to Sensors
    """
    names = case.robot.joint_names
    default = {"link_counts": 2**LINK_BITS, "motor_counts": 2**MOTOR_BITS}
    ratios = {joint: {"gear_ratio": float(case.gear_ratios[joint])} for joint in names}
    noisy = {joint: dict(table) for joint, table in ratios.items()}
    if peak_torque is not None:
        peak = np.abs(np.asarray(peak_torque, dtype=float)).reshape(-1)
        if peak.shape != (len(names),) or not np.all(np.isfinite(peak)):
            raise ArgumentError(
                f"peak_torque must be {len(names)} finite numbers [N·m], got {peak_torque!r}"
            )
        for joint, value in zip(names, peak, strict=True):
            noisy[joint]["torque_noise"] = TORQUE_NOISE_FRACTION * float(value)
    quantized = Sensors(SAMPLE_RATE, default, ratios)
    return {
        "ideal": Sensors.ideal(SAMPLE_RATE),
        "quantized": quantized,
        "noisy": Sensors(SAMPLE_RATE, {**default, "link_noise": LINK_NOISE,
                                       "motor_noise": MOTOR_NOISE}, noisy),
        "delayed": dataclasses.replace(quantized, delay=1),
        "model-error": quantized,
    }  # fmt: skip


def _setting_description(name: str) -> str:
    return {
        "ideal": "exact readings",
        "quantized": f"2^{LINK_BITS} link, 2^{MOTOR_BITS} motor-shaft counts/rev",
        "noisy": f"quantized + noise {LINK_NOISE:g} rad link, {MOTOR_NOISE:g} rad motor, "
        f"{100 * TORQUE_NOISE_FRACTION:g} % of peak torque",
        "delayed": "quantized, positions 1 sample late",
        "model-error": f"quantized; plant K {100 * MODEL_ERROR.stiffness:+g} %, B3 "
        f"{100 * MODEL_ERROR.rotor_inertia:+g} %, link inertias "
        f"{100 * MODEL_ERROR.link_inertia:+g} %",
    }[name]


def through_sensors(run: SensorRun, sensors: Sensors, seed: int) -> SensorRun:
    """The same true run read through other ``sensors`` with noise ``seed``.

    The readings are those :func:`~flexobs.simulation.sampled.record` makes with these sensors
    and seed (the controller sees the true state, so the trajectory does not change).
    """
    robot = run.robot
    y1, y2, u_measured = sensors.measure(
        run.x[:, 0], run.x[:, 2], run.u, joint_names=robot.joint_names,
        joint_types=robot.joint_types, seed=int(seed),
    )  # fmt: skip
    return dataclasses.replace(run, y1=y1, y2=y2, u_measured=u_measured, sensors=sensors,
                               seed=int(seed))  # fmt: skip


# ------------------------------------------------------------------------------ metrics
def velocity_errors(t, x_hat, x_true, skip: float) -> dict:
    """RMS and peak velocity errors after ``skip``.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times [s].
    x_hat, x_true : array_like, shape (N, 4, n)
        Estimated and true (q1, q1', q2, q2') [rad, rad/s, rad, rad/s].
    skip : float
        Samples with t < t[0] + skip are left out [s].

    Returns
    -------
    dict
        ``link_rms``, ``link_peak``, ``motor_rms``, ``motor_peak`` [rad/s] (RMS over joints
        and samples, max |error|), ``link_rms_per_joint``, ``motor_rms_per_joint`` (lists, n)
        and ``samples`` (how many were measured).
    """
    t = np.asarray(t, dtype=float)
    x_hat = np.asarray(x_hat, dtype=float)
    x_true = np.asarray(x_true, dtype=float)
    if x_hat.shape != x_true.shape or x_hat.ndim != 3 or x_hat.shape[:2] != (t.size, 4):
        raise ArgumentError(
            f"x_hat {x_hat.shape} and x_true {x_true.shape} must both be ({t.size}, 4, n)"
        )
    kept = t >= t[0] + skip - 1e-9 * max(1.0, abs(skip))  # t on the sample grid, up to rounding
    if not kept.any():
        raise ArgumentError(f"skip = {skip!r} s leaves no samples of a run of {t[-1] - t[0]} s")
    result = {"samples": int(kept.sum())}
    for label, row in (("link", 1), ("motor", 3)):
        error = x_hat[kept, row] - x_true[kept, row]
        result[f"{label}_rms"] = float(np.sqrt(np.mean(error**2)))
        result[f"{label}_peak"] = float(np.max(np.abs(error)))
        result[f"{label}_rms_per_joint"] = np.sqrt(np.mean(error**2, axis=0)).tolist()
    return result


def _estimate(estimator, run: SensorRun, samples: int | None = None):
    """Estimates (N, 4, n) over the run (or its first ``samples``), and s per update."""
    count = run.t.size if samples is None else min(samples, run.t.size)
    times = run.t[:count].tolist()
    y1, y2, u = run.y1, run.y2, run.u_measured
    x = np.empty((count, 4, estimator.n))
    with single_threaded_blas():  # as in a control loop (see single_threaded_blas)
        x[0] = estimator.reset(times[0], y1[0], y2[0], None, u[0]).x
        update = estimator.update
        start = time.perf_counter()
        for k in range(1, count):
            x[k] = update(times[k], y1[k], y2[k], u[k]).x
        elapsed = time.perf_counter() - start
    return x, elapsed / max(count - 1, 1)


def _aba_microseconds(robot: ElasticRobot, x: np.ndarray, calls: int = 2000) -> float:
    """µs of one bare ``pin.aba`` call at state ``x`` (4, n), median of five loops."""
    model = robot.model
    data = model.createData()
    q, v = x[0].copy(), x[1].copy()
    tau = np.zeros(robot.nv)
    loops = []
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(calls):
            pin.aba(model, data, q, v, tau)
        loops.append((time.perf_counter() - start) / calls * 1e6)
    return float(statistics.median(loops))


# ------------------------------------------------------------------------------ tuning
@dataclass
class Tuning:
    """A grid search of one estimator on a tuning run.

    Attributes
    ----------
    estimator : str
    options : dict
        The chosen options (passed to :func:`~flexobs.estimators.catalogue.make_estimator`).
    parameter : str
        The chosen values, in words with units.
    scores : list of dict
        Every grid point: ``options`` and its ``link_rms``, ``motor_rms`` [rad/s] on the tuning
        run (inf when the estimator diverged; None in JSON).
    """

    estimator: str
    options: dict
    parameter: str
    scores: list = field(default_factory=list)

    def describe(self) -> dict:
        return {"estimator": self.estimator, "options": _jsonable(self.options),
                "parameter": self.parameter, "scores": _jsonable(self.scores)}  # fmt: skip


def estimator_options(name: str, robot: ElasticRobot, sensors: Sensors) -> dict:
    """Options every run of ``name`` takes from the sensors: the EKF's measurement noise.

    The EKF's ``link_noise`` and ``motor_noise`` [rad] are the sensors' equivalent noise
    (quantization step / sqrt(12) and noise, in squares), at least :data:`EKF_NOISE_FLOOR`.
    """
    if name != "ekf":
        return {}
    link, motor = sensors.equivalent_noise(robot.joint_names, robot.joint_types)
    return {
        "link_noise": np.maximum(link, EKF_NOISE_FLOOR),
        "motor_noise": np.maximum(motor, EKF_NOISE_FLOOR),
    }


def _check_grid(name: str, grid):
    """A tuning grid, checked (see :data:`DEFAULT_GRIDS`)."""
    if name == "ekf":
        if not isinstance(grid, dict) or set(grid) != set(DEFAULT_GRIDS["ekf"]):
            raise ArgumentError(
                f"the ekf grid must be a dict with keys {', '.join(DEFAULT_GRIDS['ekf'])} "
                f"[(rad/s²)²·s], got {grid!r}"
            )
        return {key: _grid_values(f"ekf {key}", values, allow_none=False)
                for key, values in grid.items()}  # fmt: skip
    return _grid_values(f"{name} {_GRID_OPTION[name]}", grid, allow_none=name != "high-gain")


def _grid_values(label: str, values, *, allow_none: bool) -> tuple:
    if isinstance(values, (str, bytes)) or not hasattr(values, "__iter__"):
        raise ArgumentError(f"the {label} grid must be a sequence of numbers, got {values!r}")
    values = tuple(values)
    if not values:
        raise ArgumentError(f"the {label} grid is empty")
    for value in values:
        if value is None and allow_none:
            continue
        if (
            isinstance(value, bool)
            or not isinstance(value, Real)
            or not (math.isfinite(value) and value > 0)
        ):
            extra = " or None (no filter)" if allow_none else ""
            raise ArgumentError(
                f"the {label} grid must hold positive finite numbers{extra}, got {value!r}"
            )
    return values


def _score(name, robot, run, skip, options, reference):
    """Link and motor RMS [rad/s] of ``name`` with ``options`` on ``run`` (inf: diverged)."""
    extra = {"reference": reference} if name == "observer" else {}
    estimator = make_estimator(name, robot, **extra, **options)
    try:
        x_hat, _ = _estimate(estimator, run)
    except EstimationError:
        return math.inf, math.inf
    errors = velocity_errors(run.t, x_hat, run.x, skip)
    return errors["link_rms"], errors["motor_rms"]


def _default_parameter(name: str, options: dict, robot: ElasticRobot) -> str:
    if name == "observer":
        return f"gains {default_gains_name(robot)} (not tuned)"
    if name in _GRID_OPTION:
        estimator = make_estimator(name, robot, **options)
        described = estimator.describe()
        link, motor = described.get(_GRID_OPTION[name]), described.get(_MOTOR_OPTION[name])
        return _pair_text(name, _first(link), _first(motor)) + " (default)"
    return "defaults; R from the sensors"


def _first(value):
    return value[0] if isinstance(value, (list, tuple)) else value


def _value_text(value, unit: str) -> str:
    return "no filter" if value is None else f"{value:g} {unit}"


def _edge(value, grid) -> str:
    """The mark " (grid edge)" when ``value`` is the smallest or largest number of ``grid``.

    A best value at an edge may lie beyond the grid; None (no filter) is no edge: it is the
    limit of an ever higher cutoff, reached.
    """
    numbers = [v for v in grid if v is not None]
    if value is None or len(numbers) < 2 or value not in (min(numbers), max(numbers)):
        return ""
    return " (grid edge)"


def _pair_text(name: str, link, motor, grid=()) -> str:
    unit = _UNITS[name]
    word = "cutoff" if name == "finite-difference" else "bandwidth"
    return (f"{word} {_value_text(link, unit)}{_edge(link, grid)}, motor "
            f"{_value_text(motor, unit)}{_edge(motor, grid)}")  # fmt: skip


def tune_estimator(name, robot, run, grid=None, *, skip=0.5, base_options=None) -> Tuning:
    """Choose ``name``'s parameters on the grid by the link + motor RMS error on ``run``.

    Parameters
    ----------
    name : {"finite-difference", "high-gain", "ekf"}
    robot : ElasticRobot
        The estimators' model.
    run : SensorRun
        The tuning run (true states and readings).
    grid : sequence or dict, optional
        As in :data:`DEFAULT_GRIDS` (the default).
    skip : float
        Errors count after this time [s].
    base_options : dict, optional
        Options every grid point takes (the EKF's measurement noise,
        :func:`estimator_options`).

    Returns
    -------
    Tuning
        For finite differences and the high-gain observer, each grid value is run with the same
        value on both channels, and the link and the motor channel each take their best value:
        the channels are independent, so this pair minimises link + motor RMS over the whole
        2-D grid. For the EKF, every (link, motor) process-noise pair is run and the best sum
        is kept (``torque_noise`` = motor density x B3² [(N·m)²·s]).
    """
    if name not in ("finite-difference", "high-gain", "ekf"):
        raise ArgumentError(
            f"only finite-difference, high-gain and ekf are tuned, got {name!r} (the observer's "
            "gains are the robot's default)"
        )
    grid = _check_grid(name, DEFAULT_GRIDS[name] if grid is None else grid)
    base = dict(base_options or {})
    scores = []
    if name == "ekf":
        best, best_sum = None, math.inf
        for link in grid["acceleration_noise"]:
            for motor in grid["motor_acceleration_noise"]:
                options = {**base, "acceleration_noise": link,
                           "torque_noise": motor * robot.rotor_inertia**2}  # fmt: skip
                link_rms, motor_rms = _score(name, robot, run, skip, options, None)
                scores.append({"acceleration_noise": link, "motor_acceleration_noise": motor,
                               "link_rms": link_rms, "motor_rms": motor_rms})  # fmt: skip
                if link_rms + motor_rms < best_sum:
                    best, best_sum = (link, motor, options), link_rms + motor_rms
        if best is None:  # every point diverged: keep the first, the table says it diverged
            link, motor = grid["acceleration_noise"][0], grid["motor_acceleration_noise"][0]
            best = (link, motor, {**base, "acceleration_noise": link,
                                  "torque_noise": motor * robot.rotor_inertia**2})  # fmt: skip
        link, motor, options = best
        text = (f"q1'' {link:g}{_edge(link, grid['acceleration_noise'])}, q2'' {motor:g}"
                f"{_edge(motor, grid['motor_acceleration_noise'])} (rad/s²)²·s")  # fmt: skip
        return Tuning(name, options, text, scores)
    key, motor_key = _GRID_OPTION[name], _MOTOR_OPTION[name]
    for value in grid:
        options = {**base, key: value, motor_key: value}
        link_rms, motor_rms = _score(name, robot, run, skip, options, None)
        scores.append({key: value, "link_rms": link_rms, "motor_rms": motor_rms})
    link_best = min(range(len(grid)), key=lambda i: scores[i]["link_rms"])
    motor_best = min(range(len(grid)), key=lambda i: scores[i]["motor_rms"])
    motor_value = grid[motor_best]
    if motor_value is None:  # no motor filter: None would take the link's cutoff
        motor_value = math.inf
    options = {**base, key: grid[link_best], motor_key: motor_value}
    text = _pair_text(name, grid[link_best], grid[motor_best], grid)
    return Tuning(name, options, text, scores)


# ------------------------------------------------------------------------------ results
@dataclass
class ComparisonRow:
    """One estimator on one setting of one case.

    Attributes
    ----------
    case, setting, estimator : str
    parameter : str
        Its setting in words (tuned value, default, gains preset).
    options : dict
        The options it was built with.
    link_rms, link_peak, motor_rms, motor_peak : float
        Velocity errors after ``skip`` [rad/s]; NaN if it diverged.
    link_rms_per_joint, motor_rms_per_joint : list of float
        Per joint [rad/s].
    us_per_sample : float
        Median µs per ``update`` call.
    aba_us : float
        µs of one bare ``pin.aba`` call on the case's robot, timed just before the estimator.
    diverged : str or None
        The error message when the estimator diverged.
    tuning : dict or None
        :meth:`Tuning.describe` of its grid search.
    estimate_file : str or None
        Its estimate CSV, relative to the output folder.
    """

    case: str
    setting: str
    estimator: str
    parameter: str
    options: dict
    link_rms: float
    link_peak: float
    motor_rms: float
    motor_peak: float
    link_rms_per_joint: list
    motor_rms_per_joint: list
    us_per_sample: float
    aba_us: float
    diverged: str | None = None
    tuning: dict | None = None
    estimate_file: str | None = None

    @property
    def aba_ratio(self) -> float:
        """Cost per sample in bare ABA calls."""
        return self.us_per_sample / self.aba_us

    def describe(self) -> dict:
        values = dataclasses.asdict(self)
        values["aba_ratio"] = self.aba_ratio
        return _jsonable(values)


_CSV_COLUMNS = (
    "case", "setting", "estimator", "parameter", "link_rms", "link_peak", "motor_rms",
    "motor_peak", "us_per_sample", "aba_us", "aba_ratio", "diverged",
)  # fmt: skip


@dataclass
class Comparison:
    """The comparison's results: one :class:`ComparisonRow` per (case, setting, estimator).

    Attributes
    ----------
    rows : list of ComparisonRow
    cases : dict
        Per case: title, robot, gear ratios, reference amplitudes, ``aba_us``, recording times.
    settings : dict
        Per setting: description, sensors (:meth:`Sensors.describe` per case) and plant error.
    options : dict
        duration, skip, seed, tune, grids, estimators, timing passes.
    environment : dict
        Versions and BLAS threads setting, for the cost figures.
    """

    rows: list = field(default_factory=list)
    cases: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)
    environment: dict = field(default_factory=dict)

    def table(self) -> str:
        """The results as a Markdown table (the best RMS of each group in bold)."""
        skip = self.options.get("skip", 0.5)
        tuned = self.options.get("tune", True)
        lines = [
            f"Velocity errors [rad/s] after the first {skip:g} s, over all joints (RMS over "
            "joints and samples; peak = max |error|); cost in µs per update and in bare "
            "`pin.aba` calls. "
            + ("Baselines tuned by grid search on a separate tuning run (reference amplitude "
               f"x{TUNING_AMPLITUDE:g}, other noise seed); the observer keeps the robot's "
               "default gains." if tuned else "Every estimator at its defaults (not tuned).")
            + f" Sample rate {SAMPLE_RATE:g} Hz.",
            "",
            "| case | sensors | estimator | parameters | link RMS | link peak | motor RMS "
            "| motor peak | µs/sample | x ABA |",
            "|---|---|---|---|---:|---:|---:|---:|---:|---:|",
        ]  # fmt: skip
        for row in self.rows:
            group = [r for r in self.rows if (r.case, r.setting) == (row.case, row.setting)]
            cells = []
            for key in ("link_rms", "link_peak", "motor_rms", "motor_peak"):
                value = getattr(row, key)
                text = "diverged" if not math.isfinite(value) else f"{value:.2e}"
                finite = [getattr(r, key) for r in group if math.isfinite(getattr(r, key))]
                if key.endswith("rms") and finite and value == min(finite) and len(group) > 1:
                    text = f"**{text}**"
                cells.append(text)
            lines.append(
                f"| {row.case} | {row.setting} | {row.estimator} | {row.parameter} | "
                + " | ".join(cells)
                + f" | {row.us_per_sample:.1f} | {row.aba_ratio:.1f} |"
            )
        for name, case in self.cases.items():
            if "aba_us" in case:
                lines.append("")
                lines.append(f"One bare `pin.aba` call on {name}: {case['aba_us']:.2f} µs "
                             "(median over the rows; each row's ratio uses its own "
                             "measurement).")  # fmt: skip
        lines.append("")
        for name, setting in self.settings.items():
            lines.append(f"- {name}: {setting['description']}")
        return "\n".join(lines) + "\n"

    def to_dict(self) -> dict:
        """Everything, JSON-serialisable."""
        return _jsonable({
            "rows": [row.describe() for row in self.rows],
            "cases": self.cases,
            "settings": self.settings,
            "options": self.options,
            "environment": self.environment,
        })  # fmt: skip

    def csv_text(self) -> str:
        """The table as CSV: one row per estimator, the columns of the Markdown table."""
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(_CSV_COLUMNS)
        for row in self.rows:
            values = row.describe()
            writer.writerow(["" if values[key] is None else (repr(values[key])
                             if isinstance(values[key], float) else values[key])
                             for key in _CSV_COLUMNS])  # fmt: skip
        return out.getvalue()

    def save(self, folder) -> dict:
        """Write comparison.md, .csv, .json and .png into ``folder``; returns their paths."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        paths = {
            "md": folder / "comparison.md",
            "csv": folder / "comparison.csv",
            "json": folder / "comparison.json",
            "png": folder / "comparison.png",
        }
        _write_text(paths["md"], self.table())
        _write_text(paths["csv"], self.csv_text())
        _write_text(paths["json"], json.dumps(self.to_dict(), indent=1, allow_nan=True) + "\n")
        self.plot(paths["png"])
        return paths

    def plot(self, path) -> Path:
        """Grouped bars of link- and motor-velocity RMS error, one panel per case, log scale."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        cases = list(dict.fromkeys(row.case for row in self.rows)) or list(self.cases)
        estimators = list(dict.fromkeys(row.estimator for row in self.rows))
        figure = Figure(figsize=(11, 3.6 * max(len(cases), 1)), layout="constrained")
        FigureCanvasAgg(figure)
        colours = {"observer": "tab:red", "finite-difference": "tab:blue",
                   "high-gain": "tab:green", "ekf": "tab:purple"}  # fmt: skip
        axes = figure.subplots(max(len(cases), 1), 1, squeeze=False)[:, 0]
        width = 0.8 / max(2 * len(estimators), 1)
        for axis, case in zip(axes, cases, strict=False):
            settings = list(dict.fromkeys(r.setting for r in self.rows if r.case == case))
            for j, estimator in enumerate(estimators):
                pairs = (("link_rms", None, "link"), ("motor_rms", "//", "motor"))
                for c, (key, hatch, channel) in enumerate(pairs):
                    values = []
                    for setting in settings:
                        match = [r for r in self.rows if (r.case, r.setting, r.estimator)
                                 == (case, setting, estimator)]  # fmt: skip
                        value = getattr(match[0], key) if match else math.nan
                        values.append(value if math.isfinite(value) and value > 0 else math.nan)
                    offset = (2 * j + c - len(estimators) + 0.5) * width
                    axis.bar(np.arange(len(settings)) + offset, values, width,
                             color=colours.get(estimator, f"C{j}"), hatch=hatch,
                             alpha=1.0 if hatch is None else 0.55, edgecolor="black",
                             linewidth=0.3, label=f"{estimator}, {channel}")  # fmt: skip
            axis.set_xticks(np.arange(len(settings)), settings)
            axis.set_yscale("log")
            axis.set_ylabel("velocity RMS error [rad/s]")
            title = self.cases.get(case, {}).get("title", case)
            axis.set_title(f"{title}: link (solid) and motor (hatched) velocity")
            axis.grid(axis="y", which="both", alpha=0.3)
        if cases:
            handles, labels = axes[0].get_legend_handles_labels()
            figure.legend(handles, labels, loc="outside lower center", ncol=4, fontsize="small")
        path = Path(path)
        temporary = path.with_name(f".{path.name}.tmp")
        figure.savefig(temporary, dpi=110, format="png")
        os.replace(temporary, path)
        return path


def _write_text(path: Path, text: str) -> None:
    temporary = path.with_name(f".{path.name}.tmp")
    temporary.write_text(text, encoding="utf-8")
    os.replace(temporary, path)


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None  # JSON has no inf or NaN: no filter, diverged, not measured
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    if hasattr(value, "describe"):
        return _jsonable(value.describe())
    return repr(value)


# ------------------------------------------------------------------------------ the run
def _check_names(values, valid: tuple, label: str) -> tuple:
    if isinstance(values, str):
        values = (values,)
    try:
        values = tuple(values)
    except TypeError:
        raise ArgumentTypeError(f"{label} must be a sequence of names, got {values!r}") from None
    unknown = [v for v in values if v not in valid]
    if unknown or not values:
        what = f"unknown {label} {', '.join(map(repr, unknown))}" if unknown else f"no {label}"
        raise ArgumentError(f"{what}; choose from {', '.join(valid)}")
    return tuple(dict.fromkeys(values))


def _positive(value, label: str, unit: str) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, Real)
        or not (math.isfinite(value) and value > 0)
    ):
        raise ArgumentError(f"{label} must be a positive finite number {unit}, got {value!r}")
    return float(value)


def _environment() -> dict:
    import scipy

    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "pinocchio": pin.__version__,
        "machine": platform.machine(),
        "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"),
    }


def run_comparison(
    cases=CASES,
    settings=None,
    duration: float = 3.0,
    skip: float = 0.5,
    out_dir=None,
    seed: int = 0,
    tune: bool = True,
    progress: bool = True,
    *,
    estimators=ESTIMATORS,
    grids=None,
    timing_passes: int = 3,
) -> Comparison:
    """Run every estimator on every case and sensor setting (module docstring).

    Parameters
    ----------
    cases : sequence of str
        From :data:`CASES`.
    settings : sequence of str, optional
        From :data:`SETTINGS`; all by default.
    duration : float
        Span of each run [s].
    skip : float
        Errors count after this time [s], 0 <= skip < duration.
    out_dir : str or path-like, optional
        Folder for the logs, estimates and tables (module docstring); nothing is written
        without it.
    seed : int
        Noise seed of the evaluation runs; the tuning runs take ``seed + 1``.
    tune : bool
        Tune the baselines by grid search on the tuning runs; otherwise their defaults.
    progress : bool
        A line on stderr per case and setting.
    estimators : sequence of str
        From :data:`~flexobs.estimators.catalogue.ESTIMATORS`.
    grids : dict, optional
        Tuning grids per estimator, replacing those of :data:`DEFAULT_GRIDS` it names.
    timing_passes : int
        Timed passes per estimator (>= 1): the evaluation pass and ``timing_passes - 1`` more
        over the run's first 1000 samples; the cost is their median.

    Returns
    -------
    Comparison

    Raises
    ------
    ArgumentError
        Unknown case, setting or estimator names, a duration, skip, seed, grid or number of
        passes out of range.
    """
    cases = _check_names(cases, CASES, "cases")
    settings = _check_names(SETTINGS if settings is None else settings, SETTINGS, "settings")
    estimators = _check_names(estimators, ESTIMATORS, "estimators")
    duration = _positive(duration, "duration", "[s]")
    if isinstance(skip, bool) or not isinstance(skip, Real) or not 0 <= skip < duration:
        raise ArgumentError(f"skip must be a number of seconds in [0, duration = {duration:g}), "
                            f"got {skip!r}")  # fmt: skip
    if isinstance(seed, bool) or not isinstance(seed, Integral) or seed < 0:
        raise ArgumentError(f"seed must be a whole number >= 0, got {seed!r}")
    if not isinstance(tune, bool):
        raise ArgumentTypeError(f"tune must be True or False, got {tune!r}")
    if (
        isinstance(timing_passes, bool)
        or not isinstance(timing_passes, Integral)
        or (timing_passes < 1)
    ):
        raise ArgumentError(f"timing_passes must be a whole number >= 1, got {timing_passes!r}")
    chosen_grids = dict(DEFAULT_GRIDS)
    if grids is not None:
        if not isinstance(grids, dict):
            raise ArgumentTypeError(f"grids must be a dict estimator -> grid, got {grids!r}")
        unknown = sorted(set(grids) - set(DEFAULT_GRIDS))
        if unknown:
            raise ArgumentError(
                f"grids for {', '.join(map(repr, unknown))}: only "
                f"{', '.join(DEFAULT_GRIDS)} are tuned"
            )
        chosen_grids.update(grids)
    chosen_grids = {name: _check_grid(name, grid) for name, grid in chosen_grids.items()}
    skip = float(skip)
    seed = int(seed)
    out = None if out_dir is None else Path(out_dir)
    if out is not None:
        if out.exists() and not out.is_dir():
            raise ArgumentError(f"out_dir {str(out)!r} is a file, not a folder")
        out.mkdir(parents=True, exist_ok=True)

    comparison = Comparison(
        options={
            "duration": duration, "skip": skip, "seed": seed, "tuning_seed": seed + 1,
            "tune": tune, "tuning_amplitude": TUNING_AMPLITUDE, "sample_rate": SAMPLE_RATE,
            "estimators": list(estimators),
            "grids": {k: v for k, v in chosen_grids.items() if k in estimators} if tune else {},
            "timing_passes": timing_passes,
        },
        environment=_environment(),
    )  # fmt: skip
    for setting in settings:
        comparison.settings[setting] = {"description": _setting_description(setting),
                                        "sensors": {}}  # fmt: skip
        if setting == "model-error":
            comparison.settings[setting]["plant_error"] = MODEL_ERROR.describe()

    def say(text: str) -> None:
        if progress:
            print(f"flexobs compare: {text}", file=sys.stderr, flush=True)

    for case_name in cases:
        case = comparison_case(case_name)
        robot = case.robot
        started = time.perf_counter()
        plants = {"nominal": robot}
        if "model-error" in settings:
            plants["perturbed"] = perturbed_robot(robot, MODEL_ERROR)
        runs = {}
        ideal = Sensors.ideal(SAMPLE_RATE)
        for plant_name, plant in plants.items():
            for role, reference in (("evaluation", case.reference),
                                    ("tuning", case.tuning_reference)):  # fmt: skip
                runs[plant_name, role] = record(
                    plant, case.controller(reference), ideal, duration, case.x0,
                    reference=reference, seed=seed,
                )  # fmt: skip
        record_seconds = time.perf_counter() - started
        peak_torque = np.max(np.abs(runs["nominal", "evaluation"].u), axis=0)
        sensors_by_setting = sensor_settings(case, peak_torque)
        comparison.cases[case_name] = {
            "title": case.title,
            "robot": robot.name,
            "joints": list(robot.joint_names),
            "gains": default_gains_name(robot),
            "gear_ratios": case.gear_ratios,
            "reference_amplitude": case.reference.amplitude.tolist(),
            "tuning_reference_amplitude": case.tuning_reference.amplitude.tolist(),
            "peak_torque": peak_torque.tolist(),
            "record_seconds": record_seconds,
        }
        say(f"{case_name}: recorded {len(runs)} runs of {duration:g} s in {record_seconds:.1f} s")
        for setting in settings:
            setting_started = time.perf_counter()
            sensors = sensors_by_setting[setting]
            comparison.settings[setting]["sensors"][case_name] = sensors.describe()
            plant = "perturbed" if setting == "model-error" else "nominal"
            evaluation = through_sensors(runs[plant, "evaluation"], sensors, seed)
            tuning_run = through_sensors(runs[plant, "tuning"], sensors, seed + 1)
            folder = None
            if out is not None:
                folder = out / case_name / setting
                folder.mkdir(parents=True, exist_ok=True)
                evaluation.write_log(folder / "log.csv")
                evaluation.write_truth(folder / "truth.csv")
                tuning_run.write_log(folder / "tuning-log.csv")
                tuning_run.write_truth(folder / "tuning-truth.csv")
            for name in estimators:
                row = _evaluate(name, case, sensors, evaluation, tuning_run, skip, tune,
                                chosen_grids, timing_passes, folder, out)  # fmt: skip
                row.setting = setting
                comparison.rows.append(row)
            costs = [row.aba_us for row in comparison.rows if row.case == case_name]
            comparison.cases[case_name]["aba_us"] = float(statistics.median(costs))
            if out is not None:
                comparison.save(out)
            say(f"{case_name} / {setting}: {len(estimators)} estimators in "
                f"{time.perf_counter() - setting_started:.1f} s")  # fmt: skip
    if out is not None:
        comparison.save(out)
    return comparison


def _evaluate(name, case, sensors, evaluation, tuning_run, skip, tune, grids, passes, folder,
              out) -> ComparisonRow:  # fmt: skip
    """Tune (baselines), run, time and score one estimator on one setting."""
    robot = case.robot
    base = estimator_options(name, robot, sensors)
    tuning = None
    if name == "observer":
        options = {}
        parameter = _default_parameter(name, options, robot)
    elif tune:
        tuning = tune_estimator(name, robot, tuning_run, grids[name], skip=skip,
                                base_options=base)  # fmt: skip
        options, parameter = tuning.options, tuning.parameter
    else:
        options = base
        parameter = _default_parameter(name, options, robot)
    extra = {"reference": case.reference} if name == "observer" else {}
    estimator = make_estimator(name, robot, **extra, **options)
    # One bare ABA call timed right before the estimator: on a shared machine the ratio of
    # the two is steadier than either.
    aba_us = _aba_microseconds(robot, evaluation.x[evaluation.t.size // 2])
    diverged = None
    try:
        x_hat, seconds = _estimate(estimator, evaluation)
        costs = [seconds]
        for _ in range(passes - 1):
            costs.append(_estimate(estimator, evaluation, 1000)[1])
        cost = statistics.median(costs) * 1e6
    except EstimationError as exc:
        diverged = str(exc)
        x_hat, cost = None, math.nan
    if x_hat is not None:
        errors = velocity_errors(evaluation.t, x_hat, evaluation.x, skip)
    else:
        nan = [math.nan] * robot.nv
        errors = {"link_rms": math.nan, "link_peak": math.nan, "motor_rms": math.nan,
                  "motor_peak": math.nan, "link_rms_per_joint": nan,
                  "motor_rms_per_joint": nan}  # fmt: skip
    estimate_file = None
    if folder is not None and x_hat is not None:
        from .io.logs import EstimateWriter

        path = folder / f"{name}.csv"
        with EstimateWriter(path, robot.joint_names) as writer:
            writer.write(evaluation.t, x_hat)
        estimate_file = path.relative_to(out).as_posix()
    return ComparisonRow(
        case=case.name, setting="", estimator=name, parameter=parameter,
        options=_jsonable(options), link_rms=errors["link_rms"], link_peak=errors["link_peak"],
        motor_rms=errors["motor_rms"], motor_peak=errors["motor_peak"],
        link_rms_per_joint=errors["link_rms_per_joint"],
        motor_rms_per_joint=errors["motor_rms_per_joint"], us_per_sample=cost, aba_us=aba_us,
        diverged=diverged, tuning=None if tuning is None else tuning.describe(),
        estimate_file=estimate_file,
    )  # fmt: skip
