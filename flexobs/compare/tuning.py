"""Honest tuning of the baselines: the grids, the sensors' options and the grid search."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from numbers import Real

from ..errors import ArgumentError, EstimationError
from ..estimators.catalogue import (
    default_gains_name,
    ekf_noise_options,
    make_estimator,
)
from ..model.robot import ElasticRobot
from ..sensors import Sensors
from ._json import _jsonable
from .metrics import _estimate, velocity_errors

__all__ = ["DEFAULT_GRIDS", "Tuning", "tune_estimator", "estimator_options"]

#: The EKF's measurement noise where the readings are exact [rad].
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


@dataclass
class Tuning:
    """A grid search of one estimator on a tuning run.

    Attributes
    ----------
    estimator : str
    options : dict
        The chosen options (passed to :func:`flexobs.estimators.catalogue.make_estimator`).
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
        """A JSON-serialisable description."""
        return {"estimator": self.estimator, "options": _jsonable(self.options),
                "parameter": self.parameter, "scores": _jsonable(self.scores)}  # fmt: skip


def estimator_options(name: str, robot: ElasticRobot, sensors: Sensors) -> dict:
    """Options every run of ``name`` takes from the sensors: the EKF's measurement noise.

    The EKF's ``link_noise`` and ``motor_noise`` [rad]: the sensors' equivalent noise, as
    :func:`flexobs.estimators.catalogue.ekf_noise_options` gives it.

    Parameters
    ----------
    name : str
        The estimator's name.
    robot : ElasticRobot
        The robot.
    sensors : Sensors
        The sensors the readings come from.
    """
    return ekf_noise_options(robot, sensors) if name == "ekf" else {}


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
