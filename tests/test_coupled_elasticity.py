"""Coupled elasticity: a full stiffness K and a rotor inertia B3 that differs per joint.

With a scalar K (or any K that commutes with B3) the products B3⁻¹K and K B3⁻¹ are equal, and
so are the paper's printed (17) and its general form; a slip in the order of a product then
passes unseen. Here the PUMA 560 and the UR5 get a full symmetric positive definite K (every
pair of joints coupled, see ``conftest.coupled_stiffness``) and their own per-joint B3, for
which B3⁻¹K and K B3⁻¹ differ by 40 % of their size, and gains whose P3 and P4 do not commute.
Against computations written here from the paper, each in another form than the package's:

* observer (10) as residuals of its equations multiplied through, B1(y1) ξ2' = ... and
  B3 ξ4' = ..., with no inverse of B1 or B3 and the matrices of (17) in its general form;
* model (1) as residuals, B1 q1'' + C1 q1' + K (q1 - q2) + h = 0 and B3 q2'' - K (q1 - q2) = u;
* the same residuals for the closed loop's right-hand side, which assembles plant, controller
  and observer its own way, in both feedback modes;
* the error equation (12), at random states and, integrated beside the closed loop, along a
  simulated trajectory;
* V0' = (18), with V0 of (13) differentiated numerically along the flow (no B1', no (12)).

Tolerances are written next to each comparison. Random draws come from
``numpy.random.default_rng(seed)`` with hypothesis drawing the seed.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from flexobs import ElasticRobot, ObserverGains
from flexobs.estimators.literal import LiteralObserver
from flexobs.estimators.observer import Observer
from flexobs.simulation.closed_loop import ClosedLoop
from flexobs.simulation.controller import TrackingController

EPS = np.finfo(float).eps
SEEDS = st.integers(0, 2**32 - 1)
EXAMPLES = settings(max_examples=30)  # per robot; each draw is a few Pinocchio calls


# ---------------------------------------------------------------------------------- draws
def random_spd(rng: np.random.Generator, n: int) -> np.ndarray:
    """Symmetric positive definite, eigenvalues in [0.5, 3], random eigenvectors; (n, n)."""
    basis, _ = np.linalg.qr(rng.standard_normal((n, n)))
    matrix = basis @ np.diag(rng.uniform(0.5, 3.0, n)) @ basis.T
    return 0.5 * (matrix + matrix.T)


def free_gains(rng: np.random.Generator, n: int) -> dict:
    """The free choices of (17), all full: k1, k2, P1, P3, P4, H11, H31, H32.

    H11 = P1⁻¹ (S + A) with S symmetric positive definite and A skew gives
    Q1 = H11ᵀ P1 + P1 H11 = 2 S > 0, so (22) holds; likewise H32 with P3.
    """

    def skew() -> np.ndarray:
        a = rng.standard_normal((n, n))
        return a - a.T

    P1, P3, P4 = random_spd(rng, n), random_spd(rng, n), random_spd(rng, n)
    return {
        "k1": float(rng.uniform(50.0, 150.0)),
        "k2": float(rng.uniform(5.0, 20.0)),
        "P1": P1,
        "P3": P3,
        "P4": P4,
        "H11": np.linalg.solve(P1, random_spd(rng, n) + skew()),
        "H31": rng.standard_normal((n, n)),
        "H32": np.linalg.solve(P3, random_spd(rng, n) + skew()),
    }


def matrices_17(free: dict, K: np.ndarray, B3: np.ndarray) -> dict:
    """All matrices of (10) by the general (17) of the reading notes, with explicit inverses.

    H21 = P1, H12 = -P1⁻¹ H31ᵀ P3, H22 = K, H41 = 0, H42 = P4⁻¹ P3 - B3⁻¹ K, and
    H̃41 = H41 + k2 H31, H̃42 = H42 + k2 H32.
    """
    m = dict(free)
    n = K.shape[0]
    m["H21"] = free["P1"]
    m["H12"] = -np.linalg.inv(free["P1"]) @ free["H31"].T @ free["P3"]
    m["H22"] = K
    m["H41"] = np.zeros((n, n))
    m["H42"] = np.linalg.inv(free["P4"]) @ free["P3"] - np.linalg.inv(B3) @ K
    m["H41t"] = m["H41"] + free["k2"] * free["H31"]
    m["H42t"] = m["H42"] + free["k2"] * free["H32"]
    return m


def sinusoid(rng: np.random.Generator, n: int):
    """qd(t) = a sin(ω t + φ) with its two derivatives, shape (3, n) [rad, rad/s, rad/s²]."""
    a, w, phi = rng.uniform(-1.0, 1.0, n), rng.uniform(0.1, 2.0, n), rng.uniform(0.0, 6.3, n)

    def reference(t: float) -> np.ndarray:
        angle = w * t + phi
        return np.array([a * np.sin(angle), a * w * np.cos(angle), -a * w**2 * np.sin(angle)])

    return reference


def draw(robot: ElasticRobot, seed: int):
    """Gains, reference, time, and a plant state, observer state and input off each other.

    Link and motor velocities and their estimates in [-3, 3] rad/s, spring deflections and the
    observer's position errors e1 = y1 - qd - ξ1, e3 = y2 - ξ3 in [-0.1, 0.1] rad, u in
    [-50, 50] N·m; configurations within the joint limits ([-π, π] where unbounded).

    Returns
    -------
    m : dict
        :func:`matrices_17`.
    observer : Observer
    reference : callable
    t : float
    state : numpy.ndarray, shape (4 n,)
        (q1, q1', q2, q2') [rad, rad/s, rad, rad/s].
    xi : numpy.ndarray, shape (4 n,)
    u : numpy.ndarray, shape (n,)
    """
    rng = np.random.default_rng(seed)
    n = robot.nv
    free = free_gains(rng, n)
    m = matrices_17(free, robot.K, robot.B3)
    reference = sinusoid(rng, n)
    observer = Observer(robot, ObserverGains(**free), reference)
    t = float(rng.uniform(0.0, 10.0))
    qd = reference(t)
    lower = np.where(np.isfinite(robot.lower_limits), robot.lower_limits, -np.pi)
    upper = np.where(np.isfinite(robot.upper_limits), robot.upper_limits, np.pi)
    q1 = rng.uniform(lower, upper)
    q2 = q1 + rng.uniform(-0.1, 0.1, n)
    state = np.concatenate([q1, rng.uniform(-3.0, 3.0, n), q2, rng.uniform(-3.0, 3.0, n)])
    e1, e3 = rng.uniform(-0.1, 0.1, n), rng.uniform(-0.1, 0.1, n)
    xi1 = q1 - qd[0] - e1
    xi2 = rng.uniform(-3.0, 3.0, n) - qd[1] - m["k1"] * e1  # x̂2 + qd' in [-3, 3], by (9)
    xi3 = q2 - e3
    xi4 = rng.uniform(-3.0, 3.0, n) - m["k2"] * e3  # x̂4 in [-3, 3], by (9)
    u = rng.uniform(-50.0, 50.0, n)
    return m, observer, reference, t, state, np.concatenate([xi1, xi2, xi3, xi4]), u


def error_coordinates(m: dict, qd: np.ndarray, s: np.ndarray, n: int):
    """x of (6), x̂ of (9) and x̃ = x - x̂ from s = (q1, q1', q2, q2', ξ); shape (4, n) each."""
    q1, q1_dot, q2, q2_dot, xi1, xi2, xi3, xi4 = s.reshape(8, n)
    x = np.array([q1 - qd[0], q1_dot - qd[1], q2, q2_dot])
    x_hat = np.array([xi1, xi2 + m["k1"] * (q1 - qd[0] - xi1), xi3, xi4 + m["k2"] * (q2 - xi3)])
    return x, x_hat, x - x_hat


def error_equation_12(robot: ElasticRobot, m: dict, qd: np.ndarray, x, x_hat) -> np.ndarray:
    """x̃' by (12), shape (4, n).

    x̃1' = x̃2 - H11 x̃1 - H12 x̃3
    B1 x̃2' = -k1 B1 x̃2 - C1(q1, q1') q1' + C1(q1, v̂) v̂ - H21 x̃1 + (K - H22) x̃3
    x̃3' = x̃4 - H31 x̃1 - H32 x̃3
    x̃4' = -k2 x̃4 - H41 x̃1 - (B3⁻¹K + H42) x̃3
    with q1 = x1 + qd, q1' = x2 + qd', v̂ = x̂2 + qd'.
    """
    e = x - x_hat
    q1, q1_dot, v_hat = x[0] + qd[0], x[1] + qd[1], x_hat[1] + qd[1]
    B1 = robot.B1(q1)
    link = (
        -m["k1"] * B1 @ e[1]
        - robot.C1(q1, q1_dot) @ q1_dot
        + robot.C1(q1, v_hat) @ v_hat
        - m["H21"] @ e[0]
        + (robot.K - m["H22"]) @ e[2]
    )
    return np.array(
        [
            e[1] - m["H11"] @ e[0] - m["H12"] @ e[2],
            np.linalg.solve(B1, link),
            e[3] - m["H31"] @ e[0] - m["H32"] @ e[2],
            -m["k2"] * e[3]
            - m["H41"] @ e[0]
            - (np.linalg.inv(robot.B3) @ robot.K + m["H42"]) @ e[2],
        ]
    )


# ---------------------------------------------------------------------------------- the robots
def test_coupled_robots_do_not_commute(coupled_robot: ElasticRobot) -> None:
    """Precondition of every test here: K is full and B3⁻¹K differs from K B3⁻¹ by O(1)."""
    K, B3_inv = coupled_robot.K, np.linalg.inv(coupled_robot.B3)
    off_diagonal = K - np.diag(np.diag(K))
    assert np.linalg.norm(off_diagonal) > 0.1 * np.linalg.norm(np.diag(K))
    assert np.ptp(np.diag(coupled_robot.B3)) > 0.5 * np.max(np.diag(coupled_robot.B3))
    commutator = B3_inv @ K - K @ B3_inv
    assert np.linalg.norm(commutator) > 0.2 * np.linalg.norm(B3_inv @ K)
    np.testing.assert_array_equal(K, K.T)  # the fixture symmetrises exactly
    assert np.linalg.eigvalsh(K)[0] > 0


# ---------------------------------------------------------------------------------- (10)
def residuals_10(robot, m, qd_all, xi, y1, y2, u, xi_dot, u_size=None) -> dict:
    """Residuals of (10) multiplied through, over their rounding tolerance; label -> max ratio.

    (10.1)  ξ1' - x̂2 - H11 e1 - H12 e3
    (10.2)  B1(y1) ξ2' + C1(y1, v̂) v̂ + K (y1 - ξ3) + h(y1) + B1(y1) qd'' - H̃21 e1 - H̃22 e3
    (10.3)  ξ3' - ξ4 - k2 e3 - H31 e1 - H32 e3
    (10.4)  B3 ξ4' - K (y1 - ξ3) - u - B3 H̃41 e1 - B3 H̃42 e3
    with e1 = y1 - qd - ξ1, e3 = y2 - ξ3, x̂2 = ξ2 + k1 e1, v̂ = x̂2 + qd',
    H̃21 = H21 + k1 B1(y1) H11, H̃22 = H22 + k1 B1(y1) H12.

    Rounding. The package expands e1 = y1 - qd - ξ1, e3 = y2 - ξ3 and y1 - ξ3 into their parts,
    so each part rounds relative to its own size: |e1| -> |y1| + |qd| + |ξ1| etc. (10.2) comes
    from ABA, backward stable in practice, so B1 ξ2' - τ is of the order eps times the sizes of
    the terms, without cond(B1). Each tolerance is c eps times the sum of |coefficient| |part|
    over the terms of its row, with c = 100 n (ten n-vector parts, rounding on both sides, and
    a factor 10 for ABA's recursion). ``u_size`` [N·m] is the size of the terms u is made of
    (default |u|).
    """
    n = robot.nv
    qd, qd_dot, qd_ddot = qd_all
    xi1, xi2, xi3, xi4 = xi.reshape(4, n)
    d1, d2, d3, d4 = xi_dot.reshape(4, n)
    e1, e3 = y1 - qd - xi1, y2 - xi3
    x2_hat = xi2 + m["k1"] * e1  # (9)
    v_hat = x2_hat + qd_dot
    B1 = robot.B1(y1)
    H21t = m["H21"] + m["k1"] * B1 @ m["H11"]  # H̃21 = H21 + k1 B1(y1) H11
    H22t = m["H22"] + m["k1"] * B1 @ m["H12"]  # H̃22 = H22 + k1 B1(y1) H12
    C1 = robot.C1(y1, v_hat)
    B3 = robot.B3
    residuals = [
        d1 - x2_hat - m["H11"] @ e1 - m["H12"] @ e3,  # (10.1)
        B1 @ d2 + C1 @ v_hat + robot.K @ (y1 - xi3) + robot.h(y1) + B1 @ qd_ddot
        - H21t @ e1 - H22t @ e3,  # (10.2)
        d3 - xi4 - m["k2"] * e3 - m["H31"] @ e1 - m["H32"] @ e3,  # (10.3)
        B3 @ d4 - robot.K @ (y1 - xi3) - u - B3 @ m["H41t"] @ e1 - B3 @ m["H42t"] @ e3,  # (10.4)
    ]  # fmt: skip
    a = np.abs
    e1_size, e3_size, spring_size = a(y1) + a(qd) + a(xi1), a(y2) + a(xi3), a(y1) + a(xi3)
    v_size = a(xi2) + m["k1"] * e1_size + a(qd_dot)
    scales = [
        a(d1) + a(xi2) + m["k1"] * e1_size + a(m["H11"]) @ e1_size + a(m["H12"]) @ e3_size,
        a(B1) @ a(d2) + 2 * a(C1) @ v_size + a(robot.K) @ spring_size + a(robot.h(y1))
        + a(B1) @ a(qd_ddot) + a(H21t) @ e1_size + a(H22t) @ e3_size,
        a(d3) + a(xi4) + m["k2"] * e3_size + a(m["H31"]) @ e1_size + a(m["H32"]) @ e3_size,
        a(B3) @ a(d4) + a(robot.K) @ spring_size + (a(u) if u_size is None else u_size)
        + a(B3 @ m["H41t"]) @ e1_size + a(B3 @ m["H42t"]) @ e3_size,
    ]  # fmt: skip
    labels = ("(10.1)", "(10.2)", "(10.3)", "(10.4)")
    return {
        label: float(np.max(a(residual) / (100 * n * EPS * scale)))
        for label, residual, scale in zip(labels, residuals, scales, strict=True)
    }


def residuals_1(robot: ElasticRobot, state, u, state_dot, u_size=None) -> dict:
    """Residuals of model (1) over their rounding tolerance; label -> max ratio.

    links:  B1(q1) q1'' + C1(q1, q1') q1' + K (q1 - q2) + h(q1)
    rotors: B3 q2'' - K (q1 - q2) - u
    and the kinematic rows q1' and q2', which must be copied exactly. As for (10): ABA's
    residual is eps times the sizes of the terms (no cond(B1)); 100 n eps of the summed
    magnitudes, the spring's parts q1 and q2 each at their own size.
    """
    n = robot.nv
    q1, q1_dot, q2, q2_dot = state.reshape(4, n)
    d = state_dot.reshape(4, n)
    B1, C1, h = robot.B1(q1), robot.C1(q1, q1_dot), robot.h(q1)
    spring = robot.K @ (q1 - q2)
    links = B1 @ d[1] + C1 @ q1_dot + spring + h  # (1), links: = 0
    rotors = robot.B3 @ d[3] - spring - u  # (1), rotors: = 0
    a = np.abs
    spring_size = a(robot.K) @ (a(q1) + a(q2))
    link_scale = a(B1) @ a(d[1]) + 2 * a(C1) @ a(q1_dot) + spring_size + a(h)
    rotor_scale = a(robot.B3) @ a(d[3]) + spring_size + (a(u) if u_size is None else u_size)
    return {
        "q1' copied": 0.0 if np.array_equal(d[0], q1_dot) else np.inf,
        "links": float(np.max(a(links) / (100 * n * EPS * link_scale))),
        "q2' copied": 0.0 if np.array_equal(d[2], q2_dot) else np.inf,
        "rotors": float(np.max(a(rotors) / (100 * n * EPS * rotor_scale))),
    }


@EXAMPLES
@given(seed=SEEDS)
def test_observer_satisfies_10_multiplied_through(coupled_robot: ElasticRobot, seed: int) -> None:
    robot = coupled_robot
    n = robot.nv
    m, observer, reference, t, state, xi, u = draw(robot, seed)
    y1, y2 = state[:n], state[2 * n : 3 * n]
    xi_dot = observer.derivative(t, xi, y1, y2, u)
    ratios = residuals_10(robot, m, reference(t), xi, y1, y2, u, xi_dot)
    # Measured over 200 draws per robot: at most 1.4e-3 of the tolerance, while a K B3⁻¹ in
    # place of B3⁻¹K exceeds it by > 1e8.
    assert max(ratios.values()) <= 1.0, ratios


def test_literal_observer_agrees_with_coupled_elasticity(coupled_robot: ElasticRobot) -> None:
    """LiteralObserver, which forms H̃41 and H̃42 itself, agrees with the observer here too."""
    robot = coupled_robot
    n = robot.nv
    for seed in range(10):
        m, observer, reference, t, state, xi, u = draw(robot, seed)
        literal = LiteralObserver(robot, observer.gains, reference)
        y1, y2 = state[:n], state[2 * n : 3 * n]
        expected = observer.derivative(t, xi, y1, y2, u)
        got = literal.derivative_unchecked(t, xi, y1, y2, u, np.empty(4 * n))
        # Same bound as test_literal: 1e-10 relative per block (rounding times cond(B1) <= 1e5
        # in (10.2), reordered sums elsewhere); a wrong term is an O(1) difference.
        for block in range(4):
            part = slice(block * n, (block + 1) * n)
            error = np.linalg.norm(got[part] - expected[part])
            assert error <= 1e-10 * np.linalg.norm(expected[part]), (block, error)


# ---------------------------------------------------------------------------------- (1)
@EXAMPLES
@given(seed=SEEDS)
def test_plant_satisfies_model_1(coupled_robot: ElasticRobot, seed: int) -> None:
    robot = coupled_robot
    _, _, _, _, state, _, u = draw(robot, seed)
    ratios = residuals_1(robot, state, u, robot.plant_derivative(state, u))
    # Measured over 200 draws per robot: at most 6.3e-4 of the tolerance.
    assert max(ratios.values()) <= 1.0, ratios


# ---------------------------------------------------------------------------------- the loop
@pytest.mark.parametrize("feedback", ["state", "estimate"])
@settings(max_examples=15)  # per robot and mode; building a TrackingController takes ~0.2 s
@given(seed=SEEDS)
def test_closed_loop_is_model_1_and_observer_10(
    coupled_robot: ElasticRobot, feedback: str, seed: int
) -> None:
    """ClosedLoop's right-hand side satisfies (1) and (10) with the controller's input.

    The loop may assemble plant, controller, estimates (9) and observer its own way (into one
    matrix); here the input is recomputed by calling the controller with the true state or the
    estimates (9) formed in this test, and the loop's s' is checked with the residuals above.
    """
    robot = coupled_robot
    n = robot.nv
    m, observer, reference, t, state, xi, _ = draw(robot, seed)
    loop = ClosedLoop(robot, observer, TrackingController(robot, reference), feedback)
    s = np.concatenate([state, xi])
    s_dot = loop(t, s, np.empty(8 * n)).copy()
    loop_input = loop.input(t, s).copy()

    qd = reference(t)
    q1, q1_dot, q2, q2_dot = state.reshape(4, n)
    xi1, xi2, xi3, xi4 = xi.reshape(4, n)
    a = np.abs
    if feedback == "state":
        fed = np.concatenate([q1, q1_dot, q2, q2_dot])
        fed_size = a(fed)
    else:  # (9): q̂1' = ξ2 + k1 (y1 - qd - ξ1) + qd', q̂2' = x̂4 = ξ4 + k2 (y2 - ξ3)
        _, x_hat, _ = error_coordinates(m, qd, s, n)
        fed = np.concatenate([q1, x_hat[1] + qd[1], q2, x_hat[3]])
        fed_size = np.concatenate(
            [a(q1), a(xi2) + m["k1"] * (a(q1) + a(qd[0]) + a(xi1)) + a(qd[1]), a(q2),
             a(xi4) + m["k2"] * (a(q2) + a(xi3))]
        )  # fmt: skip
    controller = loop.controller
    fed_parts = fed.reshape(4, n)
    u = controller.torque(t, *fed_parts, np.empty(n)).copy()
    # u = w(t) + (∂u/∂fed) fed: the loop may sum it in another order, so u rounds at eps times
    # |w| + |∂u/∂fed| |parts of fed|; 100 n eps of that.
    slope = controller.torque_jacobian(t)
    u_size = a(u - slope @ fed) + a(slope) @ fed_size
    assert np.all(a(loop_input - u) <= 100 * n * EPS * u_size), np.max(a(loop_input - u) / u_size)

    plant = residuals_1(robot, state, u, s_dot[: 4 * n], u_size)
    estimator = residuals_10(robot, m, qd, xi, q1, q2, u, s_dot[4 * n :], u_size)
    # The tolerances of residuals_1 and residuals_10, with u's rounding in u_size; measured
    # over 200 draws per robot and mode: at most 1.7e-3 of them (and of u's).
    assert max(plant.values()) <= 1.0, plant
    assert max(estimator.values()) <= 1.0, estimator


# ---------------------------------------------------------------------------------- (12)
@EXAMPLES
@given(seed=SEEDS)
def test_error_equation_12_at_random_states(coupled_robot: ElasticRobot, seed: int) -> None:
    """x̃' from the plant and observer right-hand sides, by differentiating (6)-(9), is (12)."""
    robot = coupled_robot
    n = robot.nv
    m, observer, reference, t, state, xi, u = draw(robot, seed)
    qd = reference(t)
    plant = robot.plant_derivative(state, u).reshape(4, n)
    xi_dot = observer.derivative(t, xi, state[:n], state[2 * n : 3 * n], u).reshape(4, n)
    # x' = (q1' - qd', q1'' - qd'', q2', q2''); x̂' from (9): x̂2' = ξ2' + k1 (q1' - qd' - ξ1'),
    # x̂4' = ξ4' + k2 (q2' - ξ3').
    x_dot = np.array([plant[0] - qd[1], plant[1] - qd[2], plant[2], plant[3]])
    x_hat_dot = np.array(
        [xi_dot[0], xi_dot[1] + m["k1"] * (plant[0] - qd[1] - xi_dot[0]),
         xi_dot[2], xi_dot[3] + m["k2"] * (plant[2] - xi_dot[2])]
    )  # fmt: skip
    x, x_hat, _ = error_coordinates(m, qd, np.concatenate([state, xi]), n)
    expected = error_equation_12(robot, m, qd, x, x_hat)
    # x̃' = x' - x̂' cancels terms of the summed size below (B1⁻¹ K (q1 - q2) in both q1'' and
    # ξ2', B3⁻¹ K (q1 - q2) in q2'' and ξ4': up to 1e6 on the PUMA's wrist). Each side rounds
    # at eps times that, times cond(B1) <= 1e5 for x̃2 (ABA against an LU solve of (12)); 1e-10
    # of the scale is ~5 times eps cond(B1). Measured over 200 draws: <= 1.7e-13 of it.
    a = np.abs
    scale = np.array(
        [a(plant[0]) + a(qd[1]) + a(xi_dot[0]),
         a(plant[1]) + a(qd[2]) + a(xi_dot[1]) + m["k1"] * (a(plant[0]) + a(qd[1]) + a(xi_dot[0])),
         a(plant[2]) + a(xi_dot[2]),
         a(plant[3]) + a(xi_dot[3]) + m["k2"] * (a(plant[2]) + a(xi_dot[2]))]
    ).max(axis=1, keepdims=True)  # fmt: skip
    residual = a((x_dot - x_hat_dot) - expected)
    assert np.all(residual <= 1e-10 * scale), np.max(residual / scale)


def test_error_equation_12_along_a_simulated_trajectory(coupled_robot: ElasticRobot) -> None:
    """(12), integrated beside the closed loop from x̃(0), stays equal to x̃ of the trajectory.

    The closed loop (plant, tracking controller fed by the observer's estimates, observer) is
    integrated together with z' = (12)(t, s): if the package's right-hand sides obey (12), z(t)
    and x̃(s(t)) solve the same equation from the same start and differ only by the
    integrator's error. The initial estimate is set here, as ξ(0), off the truth on every joint.
    """
    robot = coupled_robot
    n = robot.nv
    rng = np.random.default_rng(12)
    free = free_gains(rng, n)
    m = matrices_17(free, robot.K, robot.B3)
    reference = sinusoid(rng, n)
    observer = Observer(robot, ObserverGains(**free), reference)
    loop = ClosedLoop(robot, observer, TrackingController(robot, reference), "estimate")
    qd0 = reference(0.0)
    q1 = qd0[0] + rng.uniform(-0.05, 0.05, n)
    x0 = np.concatenate([q1, np.zeros(n), q1, np.zeros(n)])  # at rest, springs relaxed
    x_hat0 = np.array([q1 - qd0[0], -qd0[1], q1, np.zeros(n)]) + rng.uniform(-0.05, 0.05, (4, n))
    xi0 = x_hat0.copy()  # (9) inverted: ξ1 = x̂1, ξ3 = x̂3, ...
    xi0[1] -= m["k1"] * (q1 - qd0[0] - x_hat0[0])
    xi0[3] -= m["k2"] * (q1 - x_hat0[2])
    s0 = np.concatenate([x0, xi0.reshape(-1)])
    z0 = error_coordinates(m, qd0, s0, n)[2].reshape(-1)
    np.testing.assert_allclose(z0, (np.array([q1 - qd0[0], -qd0[1], q1, np.zeros(n)]) - x_hat0)
                               .reshape(-1), rtol=0, atol=1e-12 * m["k1"])  # fmt: skip

    def augmented(t: float, y: np.ndarray) -> np.ndarray:
        s = y[: 8 * n]
        x, x_hat, _ = error_coordinates(m, reference(t), s, n)
        z_dot = error_equation_12(robot, m, reference(t), x, x_hat).reshape(-1)
        return np.concatenate([loop(t, s, np.empty(8 * n)), z_dot])

    def diverged(t: float, y: np.ndarray) -> float:
        return 1e3 - np.max(np.abs(y))  # a wrong right-hand side can blow up: stop, not crawl

    diverged.terminal = True
    t_final = 0.2  # [s]: ten link-error time constants 1/k1, one to four motor ones 1/k2
    solution = solve_ivp(augmented, (0.0, t_final), np.concatenate([s0, z0]), method="DOP853",
                         rtol=1e-10, atol=1e-12, t_eval=np.linspace(0.0, t_final, 21),
                         events=diverged)  # fmt: skip
    assert solution.status == 0, f"stopped at t = {solution.t[-1]:.3g} s: {solution.message}"
    worst = 0.0
    for i, t in enumerate(solution.t):
        y = solution.y[:, i]
        error = error_coordinates(m, reference(t), y[: 8 * n], n)[2].reshape(-1)
        # The integrator keeps local errors below rtol |y| + atol (|y| <= ~10), and the error
        # dynamics contract, so z and the states stay within ~1e-9 of the exact solution; x̃2
        # adds k1 (<= 150) times the errors of q1 and ξ1. 1e-6 bounds both; measured 2.4e-11
        # (PUMA) and 3.6e-13 (UR5).
        # The initial x̃ is 0.05 per entry and decays, so 1e-6 is far below its size.
        worst = max(worst, float(np.max(np.abs(y[8 * n :] - error))))
    assert worst <= 1e-6, worst
    assert np.max(np.abs(z0)) > 0.01  # the run starts with an error worth tracking


# ---------------------------------------------------------------------------------- (18)
def v0_13(robot: ElasticRobot, m: dict, qd: np.ndarray, s: np.ndarray) -> float:
    """V0 of (13): ½ (x̃1ᵀ P1 x̃1 + x̃2ᵀ B1(q1) x̃2 + x̃3ᵀ P3 x̃3 + x̃4ᵀ P4 x̃4)."""
    n = robot.nv
    e = error_coordinates(m, qd, s, n)[2]
    B1 = robot.B1(s[:n])
    return 0.5 * float(
        e[0] @ m["P1"] @ e[0] + e[1] @ B1 @ e[1] + e[2] @ m["P3"] @ e[2] + e[3] @ m["P4"] @ e[3]
    )


@EXAMPLES
@given(seed=SEEDS)
def test_v0_derivative_along_the_flow_is_18(coupled_robot: ElasticRobot, seed: int) -> None:
    """d/dt V0(t, s(t)) by central differences along s' of the package equals (18)."""
    robot = coupled_robot
    n = robot.nv
    m, observer, reference, t, state, xi, u = draw(robot, seed)
    s = np.concatenate([state, xi])
    flow = np.concatenate(
        [
            robot.plant_derivative(state, u),
            observer.derivative(t, xi, state[:n], state[2 * n : 3 * n], u),
        ]
    )

    def difference(h: float) -> float:
        return (v0_13(robot, m, reference(t + h), s + h * flow)
                - v0_13(robot, m, reference(t - h), s - h * flow)) / (2 * h)  # fmt: skip

    qd = reference(t)
    x, x_hat, e = error_coordinates(m, qd, s, n)
    q1, v_hat = state[:n], x_hat[1] + qd[1]
    link = m["k1"] * robot.B1(q1) + robot.C1(q1, v_hat)
    terms = np.array(
        [e[0] @ m["P1"] @ m["H11"] @ e[0], e[1] @ link @ e[1],
         e[2] @ m["P3"] @ m["H32"] @ e[2], m["k2"] * e[3] @ m["P4"] @ e[3]]
    )  # fmt: skip
    by_18 = -float(np.sum(terms))  # (18)

    h = 1e-6  # [s]
    by_difference = difference(h)
    # Truncation: h²/6 times the third derivative along the line, estimated by the change
    # from step 2h (which has four times the truncation error): |D(2h) - D(h)| is three times
    # the truncation of D(h). Rounding: V0 at each end is a sum of x̃ᵢᵀ Wᵢ x̃ᵢ with x̃ rounded
    # at eps times the sizes of its parts (k1 |q1| etc.), so ~eps Σ |Wᵢ x̃ᵢ| sizeᵢ per end,
    # divided by h; 100 times it covers the products and the two ends. Measured over 200
    # draws per robot: |difference - (18)| <= 1.7e-2 of this tolerance, 4e-10 of Σ|terms|.
    truncation = abs(difference(2 * h) - by_difference)
    q1_dot, q2 = state[n : 2 * n], state[2 * n : 3 * n]
    xi1, xi2, xi3, xi4 = xi.reshape(4, n)
    a = np.abs
    sizes = np.array(
        [a(q1) + a(qd[0]) + a(xi1),
         a(q1_dot) + a(qd[1]) + a(xi2) + m["k1"] * (a(q1) + a(qd[0]) + a(xi1)),
         a(q2) + a(xi3), a(state[3 * n :]) + a(xi4) + m["k2"] * (a(q2) + a(xi3))]
    )  # fmt: skip
    weights = (m["P1"], robot.B1(q1), m["P3"], m["P4"])
    rounding = 100 * EPS / h * sum(float(a(W @ e[i]) @ sizes[i]) for i, W in enumerate(weights))
    tolerance = truncation + rounding + 1e-12 * float(np.sum(a(terms)))
    assert abs(by_difference - by_18) <= tolerance, (by_difference, by_18, tolerance)
