"""Every streaming estimator by name, with its default settings for a robot.

``make_estimator(name, robot, ...)`` builds any of

- ``"observer"``: observer (10) of the paper, sampled (:class:`.discrete.StreamingObserver`);
- ``"finite-difference"``: backward differences through a first-order low-pass
  (:class:`.baselines.FiniteDifference`);
- ``"high-gain"``: a model-free linear high-gain observer per encoder
  (:class:`.baselines.HighGainObserver`);
- ``"ekf"``: an extended Kalman filter on the full elastic-joint model
  (:class:`.ekf.ExtendedKalmanFilter`).

Observer gains: a preset name or :class:`flexobs.ObserverGains`. The presets are ``paper``
(the paper's choice (25): k1 = 100, k2 = 10, P1 = P3 = P4 = H11 = H32 = I, H31 = 0),
``example1`` (Example 1 with P1 = H21 = 1) and ``example2-case1`` ... ``example2-case3``
(Example 2, ``example2`` = case 1), and ``auto``: gains designed for the sensors
(:func:`.design.design_gains`, which needs ``sensors=``), designed for the exponential step
(:data:`AUTO_METHOD`) unless ``method="ab2"`` is asked for; the observer then runs the step the
gains were designed for (also when ``gains=`` is a :class:`.design.GainDesign`). The default
for each robot is :func:`default_gains`: the bundled elastic pendulum takes ``example1``, the
bundled PUMA 560 ``example2-case1``, every other robot ``paper``.

With ``sensors=``, the EKF's measurement noise defaults to the sensors' equivalent noise
(quantization step / √12 and noise, in squares; at least 1e-7 rad).
"""

from __future__ import annotations

import numpy as np

from ..errors import ArgumentError, ArgumentTypeError, GainError
from ..model.robot import ElasticRobot
from .gains import EXAMPLE2_CASES, ObserverGains

__all__ = [
    "AUTO_METHOD",
    "ESTIMATORS",
    "GAIN_PRESETS",
    "default_gains",
    "default_gains_name",
    "ekf_noise_options",
    "gains_preset",
    "make_estimator",
]

#: Names accepted by :func:`make_estimator` (and ``flexobs estimate --estimator``).
ESTIMATORS = ("observer", "finite-difference", "high-gain", "ekf")

#: Names of the observer gain presets; "auto" designs gains for the sensors.
GAIN_PRESETS = (
    "paper", "example1", "example2", *(f"example2-case{c}" for c in EXAMPLE2_CASES), "auto",
)  # fmt: skip
#: Smallest EKF measurement noise taken from sensors [rad]: exact readings still get some.
EKF_NOISE_FLOOR = 1e-7

#: The step gains "auto" are designed for (and run with) unless another is asked for: the
#: exponential step lets the design put error poles beyond 1 / h (design.py).
AUTO_METHOD = "exponential"

#: Default preset of the bundled robots; any other robot takes "paper".
_ROBOT_DEFAULTS = {"elastic_pendulum": "example1", "puma560": "example2-case1"}


def gains_preset(name: str) -> ObserverGains:
    """The :class:`flexobs.ObserverGains` of a preset (module docstring).

    Parameters
    ----------
    name : str
        One of :data:`GAIN_PRESETS` except ``"auto"``.

    Returns
    -------
    ObserverGains
    """
    if name == "paper":
        return ObserverGains.paper()
    if name == "example1":
        return ObserverGains.example1(1.0)
    if name == "example2":
        return ObserverGains.example2(1)
    if name.startswith("example2-case") and name[len("example2-case") :] in {
        str(case) for case in EXAMPLE2_CASES
    }:
        return ObserverGains.example2(int(name[len("example2-case") :]))
    if name == "auto":
        raise GainError("gains 'auto' are designed for sensors: use make_estimator(..., sensors=)")
    raise GainError(f"gains preset must be one of {', '.join(GAIN_PRESETS)}, got {name!r}")


def default_gains_name(robot: ElasticRobot) -> str:
    """The preset name of :func:`default_gains` for ``robot``.

    Parameters
    ----------
    robot : ElasticRobot

    Returns
    -------
    str
    """
    source = robot.source
    if source.get("kind") == "bundled":
        return _ROBOT_DEFAULTS.get(source.get("name"), "paper")
    return "paper"


def default_gains(robot: ElasticRobot) -> ObserverGains:
    """The observer gains a robot gets when none are given (module docstring).

    Parameters
    ----------
    robot : ElasticRobot

    Returns
    -------
    ObserverGains
    """
    return gains_preset(default_gains_name(robot))


def make_estimator(
    name: str, robot: ElasticRobot, *, gains=None, reference=None, sensors=None, **options
):
    """Build the streaming estimator ``name`` for ``robot``.

    Parameters
    ----------
    name : str
        One of :data:`ESTIMATORS`.
    robot : ElasticRobot
        The model the estimator uses (its joints, and for the observer and the EKF its
        dynamics).
    gains : ObserverGains, GainDesign or str, optional
        For the observer: gains, a design (its gains, run with the step it was designed for)
        or a preset name; default :func:`default_gains`.
    reference : Reference or callable, optional
        For the observer: qd(t) (the estimates are absolute either way; qd only changes the
        coordinates (10) is integrated in). Default qd = 0.
    sensors : Sensors, optional
        The sensors of the data: needed by ``gains="auto"`` (the design, at their sample
        period), and the EKF's default measurement noise.
    **options
        Passed to the estimator's class: ``method``, ``torque_hold`` for the observer;
        ``cutoff``, ``motor_cutoff`` [Hz] for finite differences; ``bandwidth``,
        ``motor_bandwidth`` [rad/s] for the high-gain observer; the noise settings of the EKF.

    Returns
    -------
    StreamingEstimator
    """
    if not isinstance(robot, ElasticRobot):
        raise ArgumentTypeError(f"robot must be an ElasticRobot, got {type(robot).__name__}")
    if name not in ESTIMATORS:
        raise ArgumentError(f"estimator must be one of {', '.join(ESTIMATORS)}, got {name!r}")
    if name != "observer" and (gains is not None or reference is not None):
        raise ArgumentError(f"gains and reference belong to the observer, not to {name!r}")
    if name == "observer":
        from .design import DESIGN_METHODS, GainDesign, design_gains
        from .discrete import StreamingObserver

        if gains is None:
            gains = default_gains(robot)
        elif isinstance(gains, str) and gains == "auto":
            if sensors is None:
                raise ArgumentError(
                    "gains 'auto' designs the gains for the sensors: give sensors= (a Sensors, "
                    "or --sensors FILE.toml on the command line)"
                )
            method = options.get("method") or AUTO_METHOD
            if method not in DESIGN_METHODS:
                raise ArgumentError(
                    f"gains 'auto' are designed for a method of {DESIGN_METHODS}, got {method!r}"
                )
            gains = design_gains(robot, sensors, method=method)
        elif isinstance(gains, str):
            gains = gains_preset(gains)
        if isinstance(gains, GainDesign):
            asked = options.get("method")
            if asked is not None and asked != gains.method:
                raise ArgumentError(
                    f"the gains were designed for method {gains.method!r}, got method {asked!r}"
                )
            options = {**options, "method": gains.method}
            gains = gains.gains
        return StreamingObserver(robot, gains, reference, **options)
    if name == "finite-difference":
        from .baselines import FiniteDifference

        return FiniteDifference(robot, **options)
    if name == "high-gain":
        from .baselines import HighGainObserver

        return HighGainObserver(robot, **options)
    from .ekf import ExtendedKalmanFilter

    if sensors is not None:
        options = {**ekf_noise_options(robot, sensors), **options}
    return ExtendedKalmanFilter(robot, **options)


def ekf_noise_options(robot: ElasticRobot, sensors) -> dict:
    """The EKF's ``link_noise`` and ``motor_noise`` [rad or m] for readings from ``sensors``.

    The sensors' equivalent noise per encoder (quantization step / √12 and noise, in squares),
    at least ``EKF_NOISE_FLOOR`` so that exact readings still get a positive covariance.

    Parameters
    ----------
    robot : ElasticRobot
    sensors : Sensors

    Returns
    -------
    dict
        ``link_noise`` and ``motor_noise``, each shape (n,) [rad or m].
    """
    link, motor = sensors.equivalent_noise(robot.joint_names, robot.joint_types)
    return {
        "link_noise": np.maximum(link, EKF_NOISE_FLOOR),
        "motor_noise": np.maximum(motor, EKF_NOISE_FLOOR),
    }
