"""The comparison's cases and sensor settings: the plant error, the examples, the encoders."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from numbers import Real

import numpy as np
import pinocchio as pin

from ..errors import ArgumentError, ArgumentTypeError, ParameterError
from ..model.reference import SigmoidReference
from ..model.registry import bundled_urdf
from ..model.robot import ElasticRobot
from ..sensors import Sensors
from ..simulation.controller import TrackingController
from ..simulation.sampled import SensorRun

__all__ = [
    "CASES",
    "SETTINGS",
    "MODEL_ERROR",
    "PlantPerturbation",
    "ComparisonCase",
    "comparison_case",
    "sensor_settings",
    "perturbed_robot",
    "through_sensors",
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


# ------------------------------------------------------------------------------ the plant
@dataclass(frozen=True)
class PlantPerturbation:
    """How far the plant is from the estimators' model, as relative changes (0.1 = +10 %).

    Parameters
    ----------
    stiffness : float
        Relative change of K (every entry) [-].
    rotor_inertia : float
        Relative change of B3 [-].
    link_inertia : float
        Relative change of the mass, first moment and rotational inertia of every link body
        (its centre of mass stays where it is) [-].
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
        Motor-shaft revolutions per revolution of q2, per joint [-].
    """

    name: str
    title: str
    robot: ElasticRobot
    reference: object
    tuning_reference: object
    x0: np.ndarray
    gear_ratios: dict

    def controller(self, reference) -> TrackingController:
        """The example's tracking controller (nominal model) for ``reference``.

        Parameters
        ----------
        reference : Reference
            The link reference qd(t).
        """
        return TrackingController(self.robot, reference)


def comparison_case(name: str) -> ComparisonCase:
    """The case ``name`` of :data:`CASES` (module docstring).

    Parameters
    ----------
    name : str
        "pendulum" or "puma560".
    """
    from ..paper.examples import example1_setup, example2_setup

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

    The readings are those :func:`flexobs.simulation.sampled.record` makes with these sensors
    and seed (the controller sees the true state, so the trajectory does not change).

    Parameters
    ----------
    run : SensorRun
        The recorded run.
    sensors : Sensors
        The other sensors.
    seed : int
        Seed of their noise.
    """
    robot = run.robot
    y1, y2, u_measured = sensors.measure(
        run.x[:, 0], run.x[:, 2], run.u, joint_names=robot.joint_names,
        joint_types=robot.joint_types, seed=int(seed),
    )  # fmt: skip
    return dataclasses.replace(run, y1=y1, y2=y2, u_measured=u_measured, sensors=sensors,
                               seed=int(seed))  # fmt: skip
