"""Lyapunov function (13) of the observer error: with conditions (17), V0' is (18).

V0' is computed by (14) from x̃' of the plant and observer right-hand sides (as in
test_observer), with B1' = d/dt B1(q1(t)) by central differences along q1', and compared with
the closed form (18). A negative control shows the comparison can fail: with the paper's
printed form of (17) (no transpose on H31, P3 P4⁻¹ instead of P4⁻¹ P3), which differs from the
general form for non-commuting gains, the cross terms of (15) no longer cancel and V0' misses
(18) by exactly them. Gains are random, non-diagonal and non-commuting; hypothesis draws the
seeds of ``numpy.random.default_rng``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from flexobs import ElasticRobot, ObserverGains
from flexobs.estimators.observer import Observer

TESTS_DIR = Path(__file__).resolve().parent
if str(TESTS_DIR) not in sys.path:  # the random gains and states live beside this file
    sys.path.insert(0, str(TESTS_DIR))
from test_observer import (  # noqa: E402
    conditions_17,
    draw_case,
    error_derivative_from_rhs,
    error_equation_rhs,
    general_gains,
    random_reference,
    random_state,
    split_estimate,
)

SEEDS = st.integers(0, 2**32 - 1)
ROBOTS = ("pendulum", "puma", "ur5")
FD_STEP = 1e-6  # time step of the central difference for B1' [s]


# ---------------------------------------------------------------------------------- helpers
def B1_dot(robot: ElasticRobot, q1: np.ndarray, q1_dot: np.ndarray) -> np.ndarray:
    """d/dt B1(q1(t)) = (B1(q1 + e q1') - B1(q1 - e q1')) / (2 e), shape (n, n).

    For |q1'| <= 3 rad/s test_robot measured truncation plus rounding <= 9e-10 max|B1| per
    entry at e = 1e-6 on the UR5 and the Panda; 1e-8 max|B1| (see :func:`fd_bound`) is ten
    times that.
    """
    e = FD_STEP
    return (robot.B1(q1 + e * q1_dot) - robot.B1(q1 - e * q1_dot)) / (2 * e)


def v0_dot_by_14(P1, B1, B1_dot_, P3, P4, e: np.ndarray, e_dot: np.ndarray) -> tuple:
    """V0' by (14) and the sizes of its terms.

    Parameters
    ----------
    e, e_dot : numpy.ndarray, shape (4, n)
        x̃ and x̃'.

    Returns
    -------
    value : float
    magnitude : numpy.ndarray, shape (4,)
        ‖x̃_i‖ ‖W_i‖ for W = P1, B1, P3, P4: multiplies an error in x̃_i' into an error of V0'.
    """
    value = (
        0.5 * e[1] @ B1_dot_ @ e[1]
        + e[0] @ P1 @ e_dot[0]
        + e[1] @ B1 @ e_dot[1]
        + e[2] @ P3 @ e_dot[2]
        + e[3] @ P4 @ e_dot[3]
    )
    magnitude = np.array(
        [np.linalg.norm(e[i]) * np.linalg.norm(W, 2) for i, W in enumerate((P1, B1, P3, P4))]
    )
    return float(value), magnitude


def v0_dot_by_18(robot: ElasticRobot, m: dict, q1, estimated_velocity, e: np.ndarray) -> float:
    """V0' in the closed form (18).

    -x̃1ᵀ P1 H11 x̃1 - x̃2ᵀ (k1 B1(q1) + C1(q1, x̂2 + qd')) x̃2 - x̃3ᵀ P3 H32 x̃3 - k2 x̃4ᵀ P4 x̃4
    """
    link = m["k1"] * robot.B1(q1) + robot.C1(q1, estimated_velocity)
    return float(
        -e[0] @ m["P1"] @ m["H11"] @ e[0]
        - e[1] @ link @ e[1]
        - e[2] @ m["P3"] @ m["H32"] @ e[2]
        - m["k2"] * e[3] @ m["P4"] @ e[3]
    )


def fd_bound(robot: ElasticRobot, B1: np.ndarray, e: np.ndarray) -> float:
    """Error of ½ x̃2ᵀ B1' x̃2 from the difference quotient: ½ n · 1e-8 max|B1| · ‖x̃2‖²."""
    return 0.5 * robot.nv * 1e-8 * float(np.max(np.abs(B1))) * float(e[1] @ e[1])


# ---------------------------------------------------------------------------------- (18)
@pytest.mark.parametrize("name", ROBOTS)
@given(seed=SEEDS)
def test_v0_derivative_is_18(request: pytest.FixtureRequest, name: str, seed: int) -> None:
    robot: ElasticRobot = request.getfixturevalue(name)
    gains, observer, t, state, xi, u = draw_case(robot, seed)
    n = robot.nv
    q1, q1_dot = state[:n], state[n : 2 * n]
    m = conditions_17(gains, robot.K, robot.B3)
    x, x_hat = split_estimate(observer, t, state, xi)
    e = x - x_hat
    e_dot, scale = error_derivative_from_rhs(robot, observer, t, state, xi, u)
    B1 = robot.B1(q1)

    by_14, magnitude = v0_dot_by_14(m["P1"], B1, B1_dot(robot, q1, q1_dot), m["P3"], m["P4"], e,
                                    e_dot)  # fmt: skip
    qd_dot = observer.reference.evaluate(t)[1]
    by_18 = v0_dot_by_18(robot, m, q1, x_hat[1] + qd_dot, e)

    # Two error sources: B1' by differences (fd_bound) and the rounding of x̃' = x' - x̂', at
    # most 1e-10 of the summed magnitudes ``scale`` of the cancelling terms (bound of
    # test_error_equation_12_along_trajectories, measured 6e-13), carried into V0' by ‖x̃_i‖‖W_i‖.
    # (18) also uses property (5), C1(q, y) z = C1(q, z) y, which Pinocchio's C1 meets to
    # ~1e-15 relative (test_robot).
    tolerance = fd_bound(robot, B1, e) + 1e-10 * float(magnitude @ np.linalg.norm(scale, axis=1))
    assert abs(by_14 - by_18) <= tolerance, (by_14, by_18, tolerance)

    # The same identity with x̃' from the error equation (12) written in test_observer.
    e_dot_12 = error_equation_rhs(robot, m, observer.reference.evaluate(t), x, x_hat)
    by_14_from_12, _ = v0_dot_by_14(m["P1"], B1, B1_dot(robot, q1, q1_dot), m["P3"], m["P4"],
                                    e, e_dot_12)  # fmt: skip
    assert abs(by_14_from_12 - by_18) <= tolerance, (by_14_from_12, by_18, tolerance)


# ---------------------------------------------------------------------------------- control
@pytest.mark.parametrize("name", ["puma", "ur5"])
@given(seed=SEEDS)
def test_v0_derivative_misses_18_with_the_printed_conditions(
    request: pytest.FixtureRequest, name: str, seed: int
) -> None:
    """Negative control: H12 = -P1⁻¹ H31 P3 and H42 = P3 P4⁻¹ - K B3⁻¹ as printed in (17).

    The cross terms left over are bilinear, x̃1ᵀ (H31 P3 - H31ᵀ P3) x̃3 + x̃4ᵀ D x̃3, and can
    nearly cancel at one state by chance (measured once in 300 draws down to 1e-7 of V0'), so
    the failure is asserted on the worst of eight random states per gain draw.
    """
    robot: ElasticRobot = request.getfixturevalue(name)
    gains, observer, t, _, _, _ = draw_case(robot, seed)
    rng = np.random.default_rng([seed, 1])
    n = robot.nv
    right = conditions_17(gains, robot.K, robot.B3)
    wrong = dict(right)
    wrong["H12"] = -np.linalg.inv(right["P1"]) @ right["H31"] @ right["P3"]
    wrong["H42"] = right["P3"] @ np.linalg.inv(right["P4"]) - robot.K @ np.linalg.inv(robot.B3)
    reference_value = observer.reference.evaluate(t).copy()
    worst = 0.0
    for _ in range(8):
        state, xi, _ = random_state(rng, robot, reference_value, gains.k1, gains.k2)
        q1, q1_dot = state[:n], state[n : 2 * n]
        x, x_hat = split_estimate(observer, t, state, xi)
        e = x - x_hat
        B1 = robot.B1(q1)
        e_dot = error_equation_rhs(robot, wrong, reference_value, x, x_hat)  # (12), wrong gains
        by_14, magnitude = v0_dot_by_14(
            wrong["P1"], B1, B1_dot(robot, q1, q1_dot), wrong["P3"], wrong["P4"], e, e_dot
        )
        by_18 = v0_dot_by_18(robot, wrong, q1, x_hat[1] + reference_value[1], e)
        # The cross terms of (15) that (17) is meant to cancel.
        cross = (
            -e[0] @ wrong["P1"] @ wrong["H12"] @ e[2]
            - e[2] @ wrong["P3"] @ wrong["H31"] @ e[0]
            + e[2] @ wrong["P3"] @ e[3]
            - e[3] @ wrong["P4"] @ (np.linalg.solve(robot.B3, robot.K) + wrong["H42"]) @ e[2]
        )
        # (12) is evaluated directly (no cancellation of x' against x̂'), so x̃' rounds at
        # ~cond(B1) eps of its size; 1e-10 of ‖x̃'‖ bounds that, plus the B1' error.
        tolerance = fd_bound(robot, B1, e) + 1e-10 * float(
            magnitude @ np.linalg.norm(e_dot, axis=1)
        )
        # V0' misses (18) by exactly the uncancelled cross terms ...
        assert abs(by_14 - by_18 - cross) <= tolerance, (by_14 - by_18, cross, tolerance)
        worst = max(worst, abs(by_14 - by_18) / tolerance)
    # ... which are far beyond the tolerance that the right conditions meet (measured over
    # 300 draws: the worst of eight states exceeds it at least 6e3 times; the right
    # conditions stay below 1e-3 of it).
    assert worst > 1e3, worst


# ---------------------------------------------------------------------------------- (24)
@pytest.mark.parametrize("name", ["pendulum", "ur5"])
@given(seed=SEEDS, beta0=st.floats(0.1, 10.0))
def test_v0_derivative_bound_24_in_the_region_of_theorem_1(
    request: pytest.FixtureRequest, name: str, seed: int, beta0: float
) -> None:
    """V0' <= -γ3 ‖w̃‖² at a state of region (20), k1 chosen by (21) for that region.

    The region's constants are taken at the drawn state: α1 = ‖q1'‖, α2 = ‖x̃2‖,
    B1m = λm(B1(q1)), C1M = ‖C1(q1, v̂)‖ / ‖v̂‖ with v̂ = x̂2 + qd' (bound (4) at v̂), so (19)-(24)
    are checked as a chain of inequalities at one point, on the real observer.
    """
    robot: ElasticRobot = request.getfixturevalue(name)
    rng = np.random.default_rng(seed)
    n = robot.nv
    template = general_gains(rng, n)
    reference = random_reference(rng, n)
    t = rng.uniform(0.0, 10.0)
    qd = reference(t)
    # The state, drawn with a provisional k1: x̂2 = ξ2 + k1 e1 does not depend on it.
    state, xi, u = random_state(rng, robot, qd, template.k1, template.k2)
    q1, q1_dot = state[:n], state[n : 2 * n]
    probe = Observer(robot, template, reference)
    x, x_hat = split_estimate(probe, t, state, xi)
    estimated_velocity = x_hat[1] + qd[1]
    alpha1, alpha2 = np.linalg.norm(q1_dot), np.linalg.norm(x[1] - x_hat[1])
    B1m = np.linalg.eigvalsh(robot.B1(q1))[0]
    speed = np.linalg.norm(estimated_velocity)
    C1M = np.linalg.norm(robot.C1(q1, estimated_velocity), 2) / speed if speed > 0 else 0.0
    k1 = (beta0 + C1M * (alpha1 + alpha2)) / B1m  # (21), with equality
    gains = ObserverGains(
        k1=float(k1), k2=template.k2, P1=template.P1, P3=template.P3, P4=template.P4,
        H11=template.H11, H31=template.H31, H32=template.H32,
    )  # fmt: skip
    observer = Observer(robot, gains, reference)
    xi = xi.copy()
    xi[n : 2 * n] = x_hat[1] - k1 * (x[0] - x_hat[0])  # the same estimates with the new k1
    x, x_hat_new = split_estimate(observer, t, state, xi)
    np.testing.assert_allclose(x_hat_new, x_hat, rtol=0, atol=1e-9 * k1)  # rounding of k1 e1
    e = x - x_hat_new

    m = conditions_17(gains, robot.K, robot.B3)
    e_dot, scale = error_derivative_from_rhs(robot, observer, t, state, xi, u)
    B1 = robot.B1(q1)
    by_14, magnitude = v0_dot_by_14(m["P1"], B1, B1_dot(robot, q1, q1_dot), m["P3"], m["P4"], e,
                                    e_dot)  # fmt: skip
    Q1 = m["H11"].T @ m["P1"] + m["P1"] @ m["H11"]
    Q2 = m["H32"].T @ m["P3"] + m["P3"] @ m["H32"]
    gamma3 = min(
        0.5 * np.linalg.eigvalsh(Q1)[0],
        beta0,
        0.5 * np.linalg.eigvalsh(Q2)[0],
        m["k2"] * np.linalg.eigvalsh(m["P4"])[0],
    )
    # Same error budget as test_v0_derivative_is_18.
    tolerance = fd_bound(robot, B1, e) + 1e-10 * float(magnitude @ np.linalg.norm(scale, axis=1))
    assert by_14 <= -gamma3 * float(np.sum(e * e)) + tolerance
