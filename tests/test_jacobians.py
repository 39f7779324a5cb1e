"""Analytical Jacobians against central differences, on robots with coupled elasticity.

The implicit integrators use ``ElasticRobot.plant_jacobian``, ``Observer.derivative_jacobian``
and ``ClosedLoop.jacobian``; a wrong entry there only slows the integration down (Newton
converges worse), so no trajectory test notices it. Each is compared here with central
differences of the right-hand side it claims to differentiate, at states where the robot is off
the reference and the observer off the truth (``test_coupled_elasticity.draw``), on the PUMA 560
and the UR5 with a full K and per-joint B3, and with full, non-commuting observer gains.
``ClosedLoop.jacobian`` is checked in both feedback modes, for a controller the loop folds into
its affine matrix (TrackingController) and for one it must treat as opaque.

Tolerance, per entry (see :func:`assert_jacobian`): the truncation error of the difference,
estimated from the change between steps h and 2h, plus its rounding error, a small multiple of
eps times the size of the row's terms divided by h.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flexobs import ElasticRobot
from flexobs.simulation.closed_loop import ClosedLoop
from flexobs.simulation.controller import Controller, TrackingController

TESTS_DIR = Path(__file__).resolve().parent
if str(TESTS_DIR) not in sys.path:  # the random coupled-elasticity cases live beside this file
    sys.path.insert(0, str(TESTS_DIR))
from test_coupled_elasticity import draw  # noqa: E402

EPS = np.finfo(float).eps
SEEDS = st.integers(0, 2**32 - 1)
EXAMPLES = settings(max_examples=10)  # per robot and mode; each draw is 2 x 2 x 8 n evaluations
RELATIVE_STEP = 1e-5  # h_j = 1e-5 max(1, |z_j|): near eps^(1/3), where the two errors balance


def central_differences(f, z: np.ndarray, step: np.ndarray) -> np.ndarray:
    """(f(z + h_j e_j) - f(z - h_j e_j)) / (2 h_j) for every j, shape (len(f(z)), len(z))."""
    columns = []
    for j in range(z.size):
        dz = np.zeros(z.size)
        dz[j] = step[j]
        columns.append((f(z + dz) - f(z - dz)) / (2.0 * step[j]))
    return np.column_stack(columns)


def assert_jacobian(jacobian: np.ndarray, f, z: np.ndarray, label: str) -> float:
    """Assert ``jacobian`` is the derivative of ``f`` at ``z``, entry by entry.

    D(h) = central differences with step h. Its truncation error is h²/6 f''' per entry, so
    D(2h) - D(h) is three times the truncation of D(h): |D(2h) - D(h)| bounds it. Its rounding
    error is that of f's evaluation, ~eps times the size of the terms that f's row sums,
    divided by h_j. The terms' size is estimated from the differences, independently of the
    Jacobian under test: s_i = |f_i(z)| + Σ_j |D_ij| |z_j| (an affine row's exact term sizes;
    ABA's rows are near enough to affine over one step). The allowance 20 eps s_i / h_j covers
    both evaluations and the rounding of z ± h. Measured over 40 draws per robot: the rounding
    part of |jacobian - D(h)| reaches 134 eps s_i / h_j only where truncation dominates, and
    |jacobian - D(h)| stays within 0.33 of the tolerance, the 1/3 that the truncation estimate
    predicts when it dominates.

    Returns
    -------
    float
        The largest |jacobian - D(h)| / tolerance.
    """
    step = RELATIVE_STEP * np.maximum(1.0, np.abs(z))
    fine = central_differences(f, z, step)
    coarse = central_differences(f, z, 2.0 * step)
    size = np.abs(f(z)) + np.abs(fine) @ np.abs(z)
    tolerance = np.abs(coarse - fine) + 20.0 * EPS * size[:, None] / step[None, :]
    excess = np.abs(jacobian - fine) / tolerance
    worst = np.unravel_index(np.argmax(excess), excess.shape)
    assert excess[worst] <= 1.0, (
        f"{label}: entry {worst} is {jacobian[worst]:.6g}, central differences give "
        f"{fine[worst]:.6g} (tolerance {tolerance[worst]:.3g})"
    )
    return float(excess[worst])


class OpaqueController(Controller):
    """A controller the closed loop cannot fold into its affine matrix: it only offers
    ``torque`` and ``torque_jacobian`` (here those of a TrackingController)."""

    def __init__(self, inner: TrackingController) -> None:
        self.inner = inner
        self.n = inner.n

    def torque(self, t, q1, q1_dot, q2, q2_dot, out: np.ndarray) -> np.ndarray:
        return self.inner.torque(t, q1, q1_dot, q2, q2_dot, out)

    def torque_jacobian(self, t: float) -> np.ndarray:
        return self.inner.torque_jacobian(t)

    def affine_gain(self):
        return None


# ---------------------------------------------------------------------------------- plant
@EXAMPLES
@given(seed=SEEDS)
def test_plant_jacobian_is_the_derivative(coupled_robot: ElasticRobot, seed: int) -> None:
    robot = coupled_robot
    n = robot.nv
    _, _, _, _, state, _, u = draw(robot, seed)
    z = np.concatenate([state, u])
    jacobian = robot.plant_jacobian(state, u)
    assert jacobian.shape == (4 * n, 5 * n)
    assert_jacobian(jacobian, lambda z: robot.plant_derivative(z[: 4 * n], z[4 * n :]), z, "plant")


# ---------------------------------------------------------------------------------- observer
@EXAMPLES
@given(seed=SEEDS)
def test_observer_derivative_jacobian_is_the_derivative(
    coupled_robot: ElasticRobot, seed: int
) -> None:
    robot = coupled_robot
    n = robot.nv
    _, observer, _, t, state, xi, u = draw(robot, seed)
    y1, y2 = state[:n], state[2 * n : 3 * n]
    z = np.concatenate([xi, y1, y2, u])

    def f(z: np.ndarray) -> np.ndarray:
        return observer.derivative(t, z[: 4 * n], z[4 * n : 5 * n], z[5 * n : 6 * n], z[6 * n :])

    jacobian = observer.derivative_jacobian(t, xi, y1, y2, u)
    assert jacobian.shape == (4 * n, 7 * n)
    assert_jacobian(jacobian, f, z, "observer")


@EXAMPLES
@given(seed=SEEDS)
def test_observer_derivative_and_jacobian_is_both_in_one(
    coupled_robot: ElasticRobot, seed: int
) -> None:
    # The exponential step's one call: ξ' as derivative() gives it (the ABA result taken from the
    # ABA derivatives instead of its own call: rounding, 1e-12 of the largest entry) and the
    # Jacobian of derivative_jacobian, exactly (the same computation).
    robot = coupled_robot
    n = robot.nv
    _, observer, _, t, state, xi, u = draw(robot, seed)
    y1, y2 = state[:n], state[2 * n : 3 * n]
    out = np.empty(4 * n)
    jacobian = observer.derivative_and_jacobian(t, xi, y1, y2, u, out)
    expected = observer.derivative(t, xi, y1, y2, u)
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-12 * np.abs(expected).max())
    np.testing.assert_array_equal(jacobian, observer.derivative_jacobian(t, xi, y1, y2, u))


# ---------------------------------------------------------------------------------- closed loop
@pytest.mark.parametrize("feedback", ["state", "estimate"])
@pytest.mark.parametrize("opaque", [False, True], ids=["affine-controller", "opaque-controller"])
@EXAMPLES
@given(seed=SEEDS)
def test_closed_loop_jacobian_is_the_derivative(
    coupled_robot: ElasticRobot, feedback: str, opaque: bool, seed: int
) -> None:
    robot = coupled_robot
    n = robot.nv
    _, observer, reference, t, state, xi, _ = draw(robot, seed)
    controller = TrackingController(robot, reference)
    loop = ClosedLoop(robot, observer, OpaqueController(controller) if opaque else controller,
                      feedback)  # fmt: skip
    s = np.concatenate([state, xi])
    jacobian = loop.jacobian(t, s)
    assert jacobian.shape == (8 * n, 8 * n)
    assert_jacobian(jacobian, lambda s: loop(t, s, np.empty(8 * n)).copy(), s, feedback)
