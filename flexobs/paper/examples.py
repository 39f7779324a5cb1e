"""The paper's two simulation examples, with exactly its parameters.

Example 1: the 1-DOF elastic link, k1 = 100, k2 = 10, P3 = P4 = H11 = H32 = 1,
H12 = H31 = H41 = 0, H22 = k, P1 = H21 in {1, 10, 30} (Fig. 1).
Example 2: the PUMA 560, qd = (0, tanh(t/2), tanh(t/2), 0, 0, 0), cases 1-3 (Figs. 2, 3).

Both start the robot at rest at q = 0 and the observer at x̂2(0) = x̂4(0) = 0.01 on the moving
joints, the rest 0. The paper writes these in the error coordinates (6)-(7), where
x2 = q1' - qd' = -½ at t = 0; taken literally (``x_hat0_reading="literal"``, the default) the
initial link-velocity error is x̃2(0) = -0.51. Reading 0.01 as an estimate of q1'(0) instead
(``x_hat0_reading="velocity"``) gives x̃2(0) = -0.01. The setups return x̂(0) absolute,
(q̂1, q̂1', q̂2, q̂2') = x̂ + (qd, qd', 0, 0) at t = 0, the convention of
:func:`flexobs.simulate`; the initial conditions are those of 0.1, where x̂(0) was given in
error coordinates.

The tracking input is not given in the paper; both examples use
:class:`flexobs.TrackingController` fed with the true state unless ``feedback="estimate"``.
"""

from __future__ import annotations

import numpy as np

from .._validate import as_number
from ..errors import ArgumentError, GainError
from ..estimators.gains import EXAMPLE2_CASES, ObserverGains, check_example2_case
from ..estimators.observer import Observer
from ..io.results import SimulationResult
from ..model.reference import SigmoidReference
from ..model.registry import elastic_pendulum, puma560
from ..model.robot import ElasticRobot
from ..simulation.closed_loop import simulate
from ..simulation.controller import TrackingController

__all__ = [
    "example1",
    "example2",
    "example1_setup",
    "example2_setup",
    "EXAMPLE1_P1",
    "EXAMPLE2_CASES",
    "X_HAT0_READINGS",
    "T_FINAL",
]

#: The values of P1 = H21 drawn in Fig. 1.
EXAMPLE1_P1 = (1.0, 10.0, 30.0)
#: How the initial estimates are read (see the module docstring).
X_HAT0_READINGS = ("literal", "velocity")
#: Default simulated span [s]: long enough for every error to fall by more than 1e6.
T_FINAL = 10.0


def _initial_estimates(moving, reference0: np.ndarray, reading: str) -> np.ndarray:
    """The paper's x̂(0), 0.01 on x̂2 and x̂4 of the moving joints, made absolute.

    ``reference0`` is (qd, qd', qd'') at t = 0, shape (3, n). Returns (q̂1, q̂1', q̂2, q̂2'),
    shape (4, n), the convention of :func:`flexobs.simulate`.
    """
    if reading not in X_HAT0_READINGS:
        raise ArgumentError(f"x_hat0_reading must be one of {X_HAT0_READINGS}, got {reading!r}")
    n = reference0.shape[1]
    x_hat0 = np.zeros((4, n))  # the paper's error coordinates (6)
    x_hat0[1, moving] = 0.01
    x_hat0[3, moving] = 0.01
    if reading == "velocity":
        x_hat0[1] -= reference0[1]  # 0.01 estimates q1'(0) = x2(0) + qd'(0)
    absolute = x_hat0.copy()
    absolute[0] += reference0[0]  # q̂1 = x̂1 + qd
    absolute[1] += reference0[1]  # q̂1' = x̂2 + qd'
    return absolute


def example1_setup(p1: float, x_hat0_reading: str = "literal"):
    """Robot, observer, controller, x0 and x̂(0) (absolute) of Example 1 for P1 = ``p1``.

    Parameters
    ----------
    p1 : float
        P1 = H21 [N·m/rad].
    x_hat0_reading : {"literal", "velocity"}
        How x̂2(0) = 0.01 is read (module docstring).
    """
    p1 = as_number(p1, "p1", positive=True, error=GainError)
    robot = elastic_pendulum()
    reference = SigmoidReference([1.0])
    observer = Observer(robot, ObserverGains.example1(p1), reference)
    controller = TrackingController(robot, reference)
    x0 = np.zeros(4)
    x_hat0 = _initial_estimates([0], reference.evaluate(0.0).copy(), x_hat0_reading)
    return robot, observer, controller, x0, x_hat0


def example2_setup(case: int, x_hat0_reading: str = "literal", robot: ElasticRobot | None = None):
    """Robot, observer, controller, x0 and x̂(0) (absolute) of Example 2, ``case`` 1, 2 or 3.

    Parameters
    ----------
    case : int
        Case of Example 2, 1, 2 or 3 [-].
    x_hat0_reading : {"literal", "velocity"}
        How x̂2(0) = 0.01 is read (module docstring).
    robot : ElasticRobot, optional
        Replaces the bundled PUMA 560 (same joints).
    """
    case = check_example2_case(case)
    robot = robot or puma560()
    reference = SigmoidReference([0.0, 1.0, 1.0, 0.0, 0.0, 0.0])
    observer = Observer(robot, ObserverGains.example2(case), reference)
    controller = TrackingController(robot, reference)
    x0 = np.zeros(24)
    x_hat0 = _initial_estimates([1, 2], reference.evaluate(0.0).copy(), x_hat0_reading)
    return robot, observer, controller, x0, x_hat0


def example1(
    p1: float = 1.0,
    *,
    x_hat0_reading: str = "literal",
    t_final: float = T_FINAL,
    feedback: str = "state",
    **simulate_options,
) -> SimulationResult:
    """Run Example 1 for P1 = H21 = ``p1`` (1, 10 or 30 in Fig. 1).

    Parameters
    ----------
    p1 : float
        P1 = H21 [N·m/rad].
    x_hat0_reading : {"literal", "velocity"}
        How x̂2(0) = 0.01 is read (module docstring).
    t_final : float
        Simulated span [s].
    feedback : {"state", "estimate"}
        What the tracking controller sees.
    **simulate_options
        Passed to :func:`flexobs.simulate` (rtol, atol, sample_time, progress, ...).
    """
    robot, observer, controller, x0, x_hat0 = example1_setup(p1, x_hat0_reading)
    settings = {"example": 1, "p1": float(p1), "x_hat0_reading": x_hat0_reading}
    return simulate(
        observer, controller, t_final, x0, x_hat0,
        plant=robot, feedback=feedback, settings=settings, **simulate_options,
    )  # fmt: skip


def example2(
    case: int = 1,
    *,
    x_hat0_reading: str = "literal",
    t_final: float = T_FINAL,
    feedback: str = "state",
    robot: ElasticRobot | None = None,
    **simulate_options,
) -> SimulationResult:
    """Run Example 2 (PUMA 560) for ``case`` 1, 2 or 3 (Figs. 2, 3).

    Parameters
    ----------
    case : int
        Case of Example 2, 1, 2 or 3 [-].
    x_hat0_reading : {"literal", "velocity"}
        How x̂2(0) = 0.01 is read (module docstring).
    t_final : float
        Simulated span [s].
    feedback : {"state", "estimate"}
        What the tracking controller sees.
    robot : ElasticRobot, optional
        Replaces the bundled PUMA 560 (same joints), e.g. one with other stiffness values.
    **simulate_options
        Passed to :func:`flexobs.simulate` (rtol, atol, sample_time, progress, ...).
    """
    robot, observer, controller, x0, x_hat0 = example2_setup(case, x_hat0_reading, robot)
    p = EXAMPLE2_CASES[case]
    settings = {
        "example": 2,
        "case": int(case),
        "p": list(p),
        "x_hat0_reading": x_hat0_reading,
    }
    return simulate(
        observer, controller, t_final, x0, x_hat0,
        plant=robot, feedback=feedback, settings=settings, **simulate_options,
    )  # fmt: skip
