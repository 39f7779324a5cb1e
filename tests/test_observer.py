"""Tests of :class:`flexobs.Observer`: observer (10), estimates (9), conditions (17), error
equation (12) and its closed-form solutions.

Every identity is checked against an independent computation written here from the paper:
observer (10) solved literally with ``numpy.linalg.solve`` (no ABA), the error equation (12)
from the plant and observer right-hand sides, and the linear error dynamics of the pendulum and
of the PUMA's motors against ``scipy.linalg.expm``. Gains are general (non-diagonal,
non-commuting) unless a test is about the paper's diagonal examples. Random draws come from
``numpy.random.default_rng(seed)`` with hypothesis drawing the seed, so each failure reproduces.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.linalg import expm

import flexobs
from flexobs import ElasticRobot, ObserverGains
from flexobs.estimators.observer import Observer
from flexobs.model.reference import SigmoidReference
from flexobs.paper.examples import T_FINAL, example1, example1_setup, example2, example2_setup
from flexobs.simulation.closed_loop import ClosedLoop
from flexobs.simulation.controller import TrackingController

EPS = np.finfo(float).eps
SEEDS = st.integers(0, 2**32 - 1)
ROBOTS = ("pendulum", "puma", "ur5")


# ---------------------------------------------------------------------------------- helpers
def random_spd(rng: np.random.Generator, n: int, low: float = 0.5, high: float = 3.0) -> np.ndarray:
    """A random symmetric positive definite matrix with eigenvalues in [low, high].

    Returns
    -------
    numpy.ndarray, shape (n, n)
        Exactly symmetric (the average of M and Mᵀ is bit-symmetric).
    """
    basis, _ = np.linalg.qr(rng.standard_normal((n, n)))
    matrix = basis @ np.diag(rng.uniform(low, high, n)) @ basis.T
    return 0.5 * (matrix + matrix.T)


def random_skew(rng: np.random.Generator, n: int, scale: float = 1.0) -> np.ndarray:
    """A random skew-symmetric matrix, shape (n, n)."""
    matrix = scale * rng.standard_normal((n, n))
    return matrix - matrix.T


def general_gains(rng: np.random.Generator, n: int, k1: float = 100.0, k2: float = 10.0):
    """Random non-diagonal gains meeting (22).

    H11 = P1⁻¹ (S1 + A1) with S1 SPD and A1 skew gives Q1 = H11ᵀ P1 + P1 H11 = 2 S1 > 0; H32
    likewise with P3. H31 is an arbitrary (non-symmetric) matrix.

    Returns
    -------
    ObserverGains
    """
    P1, P3, P4 = random_spd(rng, n), random_spd(rng, n), random_spd(rng, n)
    H11 = np.linalg.solve(P1, random_spd(rng, n) + random_skew(rng, n))
    H32 = np.linalg.solve(P3, random_spd(rng, n) + random_skew(rng, n))
    H31 = rng.standard_normal((n, n))
    return ObserverGains(k1=k1, k2=k2, P1=P1, P3=P3, P4=P4, H11=H11, H31=H31, H32=H32)


def conditions_17(gains: ObserverGains, K: np.ndarray, B3: np.ndarray) -> dict:
    """Every matrix of (10) from the free gains by the general form of (17) (NOTES.md).

    Written with explicit inverses, not ``solve``, to differ from the package's arithmetic.

    Returns
    -------
    dict
        k1, k2, P1, P3, P4, H11, H12, H21, H22, H31, H32, H41, H42 (each (n, n)).
    """
    n = K.shape[0]
    m = {name: gains.matrix(name, n) for name in ("P1", "P3", "P4", "H11", "H31", "H32")}
    m["k1"], m["k2"] = float(gains.k1), float(gains.k2)
    m["H21"] = m["P1"]
    m["H12"] = -np.linalg.inv(m["P1"]) @ m["H31"].T @ m["P3"]
    m["H22"] = K
    m["H41"] = np.zeros((n, n))
    m["H42"] = np.linalg.inv(m["P4"]) @ m["P3"] - np.linalg.inv(B3) @ K
    return m


def sinusoid(amplitude: np.ndarray, frequency: np.ndarray, phase: np.ndarray):
    """A reference qd(t) = a sin(ω t + φ) with its derivatives, written independently.

    Returns
    -------
    callable
        t -> array (3, n) of qd [rad], qd' [rad/s], qd'' [rad/s²].
    """

    def function(t: float) -> np.ndarray:
        angle = frequency * t + phase
        return np.array(
            [
                amplitude * np.sin(angle),
                amplitude * frequency * np.cos(angle),
                -amplitude * frequency**2 * np.sin(angle),
            ]
        )

    return function


def random_reference(rng: np.random.Generator, n: int):
    """A random :func:`sinusoid`: amplitudes <= 1 rad, frequencies <= 2 rad/s."""
    return sinusoid(rng.uniform(-1.0, 1.0, n), rng.uniform(0.1, 2.0, n), rng.uniform(0, 6.3, n))


def configuration_box(robot: ElasticRobot) -> tuple[np.ndarray, np.ndarray]:
    """Joint limits, [-pi, pi] where unbounded, shape (n,) each [rad]."""
    lower = np.where(np.isfinite(robot.lower_limits), robot.lower_limits, -math.pi)
    upper = np.where(np.isfinite(robot.upper_limits), robot.upper_limits, math.pi)
    return lower, upper


def random_state(rng: np.random.Generator, robot: ElasticRobot, qd: np.ndarray, k1, k2):
    """A random plant state, observer state and input.

    Link velocities and velocity estimates in [-3, 3] rad/s, spring deflections and position
    errors e1 = y1 - qd - ξ1, e3 = y2 - ξ3 in [-0.1, 0.1] rad, u in [-50, 50] N·m. ξ is built by
    inverting (9) here, independently of :meth:`Observer.initial_state`.

    Parameters
    ----------
    qd : numpy.ndarray, shape (3, n)
        qd, qd', qd'' at the instant.

    Returns
    -------
    state : numpy.ndarray, shape (4 n,)
        (q1, q1', q2, q2').
    xi : numpy.ndarray, shape (4 n,)
    u : numpy.ndarray, shape (n,)
    """
    n = robot.nv
    lower, upper = configuration_box(robot)
    q1 = rng.uniform(lower, upper)
    q1_dot = rng.uniform(-3.0, 3.0, n)
    q2 = q1 + rng.uniform(-0.1, 0.1, n)
    q2_dot = rng.uniform(-3.0, 3.0, n)
    e1 = rng.uniform(-0.1, 0.1, n)
    e3 = rng.uniform(-0.1, 0.1, n)
    link_velocity_hat = rng.uniform(-3.0, 3.0, n)  # x̂2 + qd'
    x4_hat = rng.uniform(-3.0, 3.0, n)
    xi1 = q1 - qd[0] - e1
    xi2 = link_velocity_hat - qd[1] - k1 * e1  # (9): x̂2 = ξ2 + k1 e1
    xi3 = q2 - e3
    xi4 = x4_hat - k2 * e3  # (9): x̂4 = ξ4 + k2 e3
    u = rng.uniform(-50.0, 50.0, n)
    return np.concatenate([q1, q1_dot, q2, q2_dot]), np.concatenate([xi1, xi2, xi3, xi4]), u


def literal_observer(robot: ElasticRobot, m: dict, reference_value, xi, y1, y2, u) -> np.ndarray:
    """ξ' of observer (10) written literally from the paper, (10.2) solved with numpy.

    Parameters
    ----------
    m : dict
        The matrices of :func:`conditions_17`.
    reference_value : numpy.ndarray, shape (3, n)
        qd, qd', qd''.

    Returns
    -------
    numpy.ndarray, shape (4 n,)
    """
    qd, qd_dot, qd_ddot = reference_value
    xi1, xi2, xi3, xi4 = np.split(np.asarray(xi, dtype=float), 4)
    k1, k2 = m["k1"], m["k2"]
    e1 = y1 - qd - xi1
    e3 = y2 - xi3
    velocity = xi2 + k1 * e1 + qd_dot  # ξ2 + k1 (y1 - qd - ξ1) + qd'
    B1 = robot.B1(y1)
    H21t = m["H21"] + k1 * B1 @ m["H11"]
    H22t = m["H22"] + k1 * B1 @ m["H12"]
    H41t = m["H41"] + k2 * m["H31"]
    H42t = m["H42"] + k2 * m["H32"]
    K, B3 = robot.K, robot.B3
    xi1_dot = xi2 + k1 * e1 + m["H11"] @ e1 + m["H12"] @ e3  # (10.1)
    torque = (  # right-hand side of (10.2)
        -robot.C1(y1, velocity) @ velocity
        - K @ (y1 - xi3)
        - robot.h(y1)
        - B1 @ qd_ddot
        + H21t @ e1
        + H22t @ e3
    )
    xi3_dot = xi4 + k2 * e3 + m["H31"] @ e1 + m["H32"] @ e3  # (10.3)
    xi4_dot = (  # (10.4)
        np.linalg.solve(B3, K @ (y1 - xi3)) + np.linalg.solve(B3, u) + H41t @ e1 + H42t @ e3
    )
    return np.concatenate([xi1_dot, np.linalg.solve(B1, torque), xi3_dot, xi4_dot])


def rounding_scales(robot: ElasticRobot, m: dict, reference_value, xi, y1, y2, u) -> dict:
    """Per row of (10), the sum of |coefficient| · |variable| over the raw inputs.

    An implementation may expand e1 = y1 - qd - ξ1 and e3 = y2 - ξ3 into their parts (the
    package does: one affine map of (ξ, y1, y2, u, qd, qd', qd'')); its rounding error is then
    bounded by ~(number of terms) · eps times this sum, not by the size of e1 and e3.

    Returns
    -------
    dict
        ``xi1``, ``xi3``, ``xi4`` [same units as ξ'] and ``torque`` (of (10.2), [N·m]), each of
        shape (n,).
    """
    qd, qd_dot, qd_ddot = np.abs(reference_value)
    xi1, xi2, xi3, xi4 = np.split(np.abs(np.asarray(xi, dtype=float)), 4)
    k1, k2 = m["k1"], m["k2"]
    e1 = np.abs(y1) + qd + xi1  # bounds each part of e1
    e3 = np.abs(y2) + xi3
    spring = np.abs(y1) + xi3
    B1 = robot.B1(y1)
    velocity = xi2 + k1 * e1 + qd_dot
    absolute = {name: np.abs(m[name]) for name in ("H11", "H12", "H21", "H22", "H31", "H32")}
    B3_inv = np.linalg.inv(robot.B3)
    return {
        "xi1": xi2 + k1 * e1 + absolute["H11"] @ e1 + absolute["H12"] @ e3,
        "torque": np.abs(robot.C1(y1, velocity)) @ velocity
        + np.abs(robot.K) @ spring
        + np.abs(robot.h(y1))
        + np.abs(B1) @ qd_ddot
        + (absolute["H21"] + k1 * np.abs(B1) @ absolute["H11"]) @ e1
        + (absolute["H22"] + k1 * np.abs(B1) @ absolute["H12"]) @ e3,
        "xi3": xi4 + k2 * e3 + absolute["H31"] @ e1 + absolute["H32"] @ e3,
        "xi4": np.abs(B3_inv @ robot.K) @ spring
        + np.abs(B3_inv) @ np.abs(u)
        + np.abs(m["H41"] + k2 * m["H31"]) @ e1
        + np.abs(m["H42"] + k2 * m["H32"]) @ e3,
    }


def affine_tolerance(n: int, scale: np.ndarray) -> np.ndarray:
    """Absolute tolerance between two evaluations of an affine row of (10).

    A sum of m products errs by at most ~m eps Σ|products| (the standard dot-product bound);
    the rows have m <= 10 n terms (ten n-vectors of inputs), and both sides round, so
    2 · 10 n eps · ``scale``.
    """
    return 20 * n * EPS * scale


def assert_within(got: np.ndarray, expected: np.ndarray, atol) -> None:
    """Assert |got - expected| <= atol elementwise; ``atol`` may be an array (numpy's
    assert_allclose takes only a scalar)."""
    excess = np.abs(np.asarray(got) - np.asarray(expected)) / atol
    assert np.all(excess <= 1.0), f"max |difference| / tolerance = {np.max(excess):.3g}"


def solve_tolerance(B1: np.ndarray, solution: np.ndarray, torque_scale: float) -> float:
    """Absolute tolerance between two solutions of B1 a = τ computed in different ways.

    A backward-stable solve errs by ~eps (cond(B1) |a| + ‖B1⁻¹‖ |rounding of τ|); the summed
    magnitude ``torque_scale`` of the terms of τ bounds the latter. The factor 100 covers the
    constants of ABA and LU (as in test_robot.fd_tolerance).
    """
    condition = np.linalg.cond(B1)
    inverse_norm = np.linalg.norm(np.linalg.inv(B1), 2)
    return 100 * EPS * (condition * float(np.max(np.abs(solution))) + inverse_norm * torque_scale)


def error_equation_rhs(robot: ElasticRobot, m: dict, reference_value, x, x_hat):
    """x̃' by the error equation (12), written from the paper.

    Parameters
    ----------
    x, x_hat : numpy.ndarray, shape (4, n)
        True state and estimate in error coordinates (6)-(9).

    Returns
    -------
    numpy.ndarray, shape (4, n)
    """
    qd, qd_dot, _ = reference_value
    e = x - x_hat
    y1 = x[0] + qd
    B1 = robot.B1(y1)
    true_velocity = x[1] + qd_dot
    estimated_velocity = x_hat[1] + qd_dot
    coriolis_difference = (
        robot.C1(y1, true_velocity) @ true_velocity
        - robot.C1(y1, estimated_velocity) @ estimated_velocity
    )
    B3_inv_K = np.linalg.inv(robot.B3) @ robot.K
    return np.array(
        [
            e[1] - m["H11"] @ e[0] - m["H12"] @ e[2],
            np.linalg.solve(
                B1,
                -m["k1"] * B1 @ e[1]
                + (robot.K - m["H22"]) @ e[2]
                - m["H21"] @ e[0]
                - coriolis_difference,
            ),
            e[3] - m["H31"] @ e[0] - m["H32"] @ e[2],
            -m["k2"] * e[3] - (B3_inv_K + m["H42"]) @ e[2] - m["H41"] @ e[0],
        ]
    )


def error_derivative_from_rhs(robot, observer, t, state, xi, u):
    """x̃' = x' - x̂' from the plant and observer right-hand sides.

    x1' = q1' - qd', x2' = q1'' - qd'', x3' = q2', x4' = q2''; x̂' by differentiating (9):
    x̂1' = ξ1', x̂2' = ξ2' + k1 (y1' - qd' - ξ1'), x̂3' = ξ3', x̂4' = ξ4' + k2 (y2' - ξ3').

    Returns
    -------
    error_dot : numpy.ndarray, shape (4, n)
    scale : numpy.ndarray, shape (4, n)
        Summed magnitudes of the terms that cancel, for tolerances.
    """
    n = robot.nv
    reference_value = np.array(observer.reference.evaluate(t))
    plant = robot.plant_derivative(state, u).reshape(4, n)
    xi_dot = observer.derivative(t, xi, state[:n], state[2 * n : 3 * n], u).reshape(4, n)
    k1, k2 = observer.matrices.k1, observer.matrices.k2
    x_dot = np.array(
        [plant[0] - reference_value[1], plant[1] - reference_value[2], plant[2], plant[3]]
    )
    x_hat_dot = np.array(
        [
            xi_dot[0],
            xi_dot[1] + k1 * (plant[0] - reference_value[1] - xi_dot[0]),
            xi_dot[2],
            xi_dot[3] + k2 * (plant[2] - xi_dot[2]),
        ]
    )
    # Per row, the summed magnitudes of the terms that cancel in x̃' (for tolerances).
    scale = np.array(
        [
            np.abs(plant[0]) + np.abs(reference_value[1]) + np.abs(xi_dot[0]),
            np.abs(plant[1]) + np.abs(reference_value[2]) + np.abs(xi_dot[1])
            + k1 * (np.abs(plant[0]) + np.abs(reference_value[1]) + np.abs(xi_dot[0])),
            np.abs(plant[2]) + np.abs(xi_dot[2]),
            np.abs(plant[3]) + np.abs(xi_dot[3]) + k2 * (np.abs(plant[2]) + np.abs(xi_dot[2])),
        ]
    )  # fmt: skip
    return x_dot - x_hat_dot, scale


def split_estimate(observer: Observer, t: float, state: np.ndarray, xi: np.ndarray):
    """True state x and estimate x̂ in error coordinates, shape (4, n) each, by (6)-(9) here."""
    n = observer.n
    qd = observer.reference.evaluate(t)
    q1, q1_dot, q2, q2_dot = np.split(state, 4)
    xi1, xi2, xi3, xi4 = np.split(xi, 4)
    x = np.array([q1 - qd[0], q1_dot - qd[1], q2, q2_dot])
    x_hat = np.array(
        [xi1, xi2 + observer.matrices.k1 * (q1 - qd[0] - xi1), xi3,
         xi4 + observer.matrices.k2 * (q2 - xi3)]
    )  # fmt: skip
    assert x.shape == (4, n)
    return x, x_hat


def draw_case(robot: ElasticRobot, seed: int):
    """Random non-diagonal gains, reference, time, plant state, observer state and input."""
    rng = np.random.default_rng(seed)
    n = robot.nv
    gains = general_gains(rng, n, k1=rng.uniform(1.0, 200.0), k2=rng.uniform(1.0, 50.0))
    reference = random_reference(rng, n)
    observer = Observer(robot, gains, reference)
    t = rng.uniform(0.0, 10.0)
    state, xi, u = random_state(rng, robot, reference(t), gains.k1, gains.k2)
    return gains, observer, t, state, xi, u


# ---------------------------------------------------------------------------------- (10)
@pytest.mark.parametrize("name", ROBOTS)
@given(seed=SEEDS)
def test_derivative_is_literal_observer_10(
    request: pytest.FixtureRequest, name: str, seed: int
) -> None:
    robot: ElasticRobot = request.getfixturevalue(name)
    n = robot.nv
    gains, observer, t, state, xi, u = draw_case(robot, seed)
    reference = observer.reference.function  # the sinusoid itself, not the cached copy
    y1, y2 = state[:n], state[2 * n : 3 * n]
    m = conditions_17(gains, robot.K, robot.B3)

    got = observer.derivative(t, xi, y1, y2, u)
    expected = literal_observer(robot, m, reference(t), xi, y1, y2, u)
    scales = rounding_scales(robot, m, reference(t), xi, y1, y2, u)

    # (10.1), (10.3), (10.4): affine rows, summed in another order; see affine_tolerance.
    for block, key in ((0, "xi1"), (2, "xi3"), (3, "xi4")):
        part = slice(block * n, (block + 1) * n)
        assert_within(got[part], expected[part], affine_tolerance(n, scales[key]))
    # (10.2): ABA on the reduced torque vs. LU on the full one (with k1 B1 H11 e1 inside H̃21
    # e1): the rounding of the torque terms, amplified by B1⁻¹; see solve_tolerance.
    B1 = robot.B1(y1)
    atol = solve_tolerance(B1, expected[n : 2 * n], float(np.max(scales["torque"])))
    np.testing.assert_allclose(got[n : 2 * n], expected[n : 2 * n], rtol=0, atol=atol)

    # The (4, n) form and an out buffer give the same bits.
    out = np.full(4 * n, np.nan)
    assert observer.derivative(t, xi.reshape(4, n), y1, y2, u, out=out) is out
    np.testing.assert_array_equal(out, got)


@pytest.mark.parametrize("name", ROBOTS)
@given(seed=SEEDS)
def test_derivative_jacobian_matches_central_differences(
    request: pytest.FixtureRequest, name: str, seed: int
) -> None:
    robot: ElasticRobot = request.getfixturevalue(name)
    rng = np.random.default_rng(seed)
    n = robot.nv
    gains = general_gains(rng, n)
    reference = random_reference(rng, n)
    observer = Observer(robot, gains, reference)
    t = rng.uniform(0.0, 10.0)
    state, xi, u = random_state(rng, robot, reference(t), gains.k1, gains.k2)
    z = np.concatenate([xi, state[:n], state[2 * n : 3 * n], u])

    def f(z: np.ndarray) -> np.ndarray:
        return observer.derivative(t, z[: 4 * n], z[4 * n : 5 * n], z[5 * n : 6 * n], z[6 * n :])

    jacobian = observer.derivative_jacobian(t, xi, state[:n], state[2 * n : 3 * n], u)
    assert jacobian.shape == (4 * n, 7 * n)
    step = 1e-6 * np.maximum(1.0, np.abs(z))  # [same units as each z_j]
    numeric = np.empty_like(jacobian)
    for j in range(7 * n):
        dz = np.zeros(7 * n)
        dz[j] = step[j]
        numeric[:, j] = (f(z + dz) - f(z - dz)) / (2 * step[j])
    # Central differences err by h²/6 |f'''| (truncation; only ABA is nonlinear, in y1, v̂, τ̂)
    # plus ~eps |f| / h (rounding). With h = 1e-6 both stay below 1e-9 of the largest entry
    # of each row, even on the PUMA's light wrist where B1⁻¹ reaches 2.5e4 (measured max
    # 6e-10 over 200 draws per robot); 1e-7 of the row scale leaves a factor > 100.
    row_scale = np.max(np.abs(numeric), axis=1, keepdims=True)
    f_scale = np.max(np.abs(f(z)))
    atol = 1e-7 * row_scale + 1e3 * EPS * f_scale / step.min()
    assert np.all(np.abs(jacobian - numeric) <= atol), np.max(np.abs(jacobian - numeric) / atol)


# ---------------------------------------------------------------------------------- (9)
@pytest.mark.parametrize("name", ROBOTS)
@given(seed=SEEDS)
def test_initial_state_then_estimate_round_trips(
    request: pytest.FixtureRequest, name: str, seed: int
) -> None:
    robot: ElasticRobot = request.getfixturevalue(name)
    rng = np.random.default_rng(seed)
    n = robot.nv
    gains = general_gains(rng, n, k1=rng.uniform(1.0, 200.0), k2=rng.uniform(1.0, 50.0))
    reference = random_reference(rng, n)
    observer = Observer(robot, gains, reference)
    t0 = rng.uniform(0.0, 10.0)
    lower, upper = configuration_box(robot)
    y1 = rng.uniform(lower, upper)
    y2 = y1 + rng.uniform(-0.1, 0.1, n)
    x_hat0 = rng.uniform(-1.0, 1.0, (4, n))  # error coordinates (6)
    qd, qd_dot = np.asarray(reference(t0))[:2]
    absolute = x_hat0 + np.array([qd, qd_dot, np.zeros(n), np.zeros(n)])  # (q̂1, q̂1', q̂2, q̂2')

    xi = observer.initial_state(t0, absolute, y1, y2)
    assert xi.shape == (4 * n,)
    expected_xi = np.concatenate(
        [
            x_hat0[0],
            x_hat0[1] - gains.k1 * (y1 - qd - x_hat0[0]),  # (9) solved for ξ2
            x_hat0[2],
            x_hat0[3] - gains.k2 * (y2 - x_hat0[2]),  # (9) solved for ξ4
        ]
    )
    # k1 times O(pi) numbers, a couple of roundings: ~1e-13 absolute; 1e-12 with margin.
    np.testing.assert_allclose(xi, expected_xi, rtol=0, atol=1e-12 * gains.k1)

    back = observer.estimate(t0, xi, y1, y2)
    # ξ2 = x̂2 - k1 d, then x̂2 = ξ2 + k1 d: exact up to rounding of k1 d (|d| <= 2 pi + 1).
    np.testing.assert_allclose(back, x_hat0, rtol=0, atol=1e-12 * gains.k1)
    # The flat and (4, n) forms of x_hat0 agree, and estimate_many is estimate per sample.
    np.testing.assert_array_equal(observer.initial_state(t0, absolute.reshape(-1), y1, y2), xi)
    many = observer.estimate_many(
        np.array(reference(t0))[None], xi.reshape(1, 4, n), y1[None], y2[None]
    )
    np.testing.assert_allclose(many[0], back, rtol=0, atol=1e-12 * gains.k1)  # same formula


# ---------------------------------------------------------------------------------- (25)
@pytest.mark.parametrize("name", ["pendulum", "puma"])
@given(seed=SEEDS)
def test_paper_preset_is_observer_25(request: pytest.FixtureRequest, name: str, seed: int) -> None:
    robot: ElasticRobot = request.getfixturevalue(name)
    rng = np.random.default_rng(seed)
    n = robot.nv
    k1, k2 = rng.uniform(1.0, 200.0), rng.uniform(1.0, 50.0)
    reference = random_reference(rng, n)
    observer = Observer(robot, ObserverGains.paper(k1=k1, k2=k2), reference)
    t = rng.uniform(0.0, 10.0)
    state, xi, u = random_state(rng, robot, reference(t), k1, k2)
    y1, y2 = state[:n], state[2 * n : 3 * n]
    qd, qd_dot, qd_ddot = reference(t)
    xi1, xi2, xi3, xi4 = np.split(xi, 4)
    identity = np.eye(n)
    B1 = robot.B1(y1)
    K, B3_inv = robot.K, np.linalg.inv(robot.B3)
    velocity = xi2 + k1 * (y1 - qd - xi1) + qd_dot

    # (25), line by line.
    terms1 = [-(k1 + 1) * xi1, xi2, (1 + k1) * (y1 - qd)]
    terms2 = [
        -B1 @ qd_ddot,
        -robot.h(y1),
        K @ (y2 - y1),
        (identity + k1 * B1) @ (y1 - qd - xi1),  # H̃21 = I + k1 B1(y1)
        -robot.C1(y1, velocity) @ velocity,
    ]
    terms3 = [-(k2 + 1) * xi3, xi4, (k2 + 1) * y2]
    terms4 = [-(k2 + 1) * xi3, B3_inv @ K @ y1, ((1 + k2) * identity - K @ B3_inv) @ y2, B3_inv @ u]
    expected2 = np.linalg.solve(B1, sum(terms2))

    got = observer.derivative(t, xi, y1, y2, u).reshape(4, n)
    # (25) regroups the terms of (10) (ξ1 with y1 - qd, ξ3 with y2); both are affine rows in
    # the same raw inputs, so the bound of affine_tolerance holds with the scales of (10).
    m = conditions_17(ObserverGains.paper(k1=k1, k2=k2), K, robot.B3)
    scales = rounding_scales(robot, m, reference(t), xi, y1, y2, u)
    for block, terms, key in ((0, terms1, "xi1"), (2, terms3, "xi3"), (3, terms4, "xi4")):
        assert_within(got[block], sum(terms), affine_tolerance(n, scales[key]))
    atol = solve_tolerance(B1, expected2, float(np.max(scales["torque"])))
    np.testing.assert_allclose(got[1], expected2, rtol=0, atol=atol)  # see solve_tolerance


# ---------------------------------------------------------------------------------- (17)
@pytest.mark.parametrize("name", ROBOTS)
@given(seed=SEEDS)
def test_matrices_follow_general_conditions_17(
    request: pytest.FixtureRequest, name: str, seed: int
) -> None:
    robot: ElasticRobot = request.getfixturevalue(name)
    rng = np.random.default_rng(seed)
    gains = general_gains(rng, robot.nv, k1=rng.uniform(1.0, 200.0), k2=rng.uniform(1.0, 50.0))
    matrices = gains.matrices(robot.K, robot.B3)
    expected = conditions_17(gains, robot.K, robot.B3)
    # solve vs. explicit inverse of well-conditioned SPD matrices (eigenvalues in [0.5, 3]) and
    # of the diagonal B3: a few eps times cond (<= 6) of O(max|H|) numbers; 1e-12 relative.
    for name_ in ("P1", "P3", "P4", "H11", "H12", "H21", "H22", "H31", "H32", "H41", "H42"):
        value = getattr(matrices, name_)
        scale = max(1.0, float(np.max(np.abs(expected[name_]))))
        np.testing.assert_allclose(value, expected[name_], rtol=0, atol=1e-12 * scale)
    k2 = expected["k2"]
    scale = max(1.0, float(np.max(np.abs(expected["H42"]))))
    np.testing.assert_allclose(
        matrices.H41t, k2 * expected["H31"], rtol=0, atol=1e-12 * scale
    )  # H̃41 = H41 + k2 H31, H41 = 0
    np.testing.assert_allclose(
        matrices.H42t, expected["H42"] + k2 * expected["H32"], rtol=0, atol=1e-12 * scale * k2
    )  # H̃42 = H42 + k2 H32
    # (22): Q1 = H11ᵀ P1 + P1 H11 and Q2 = H32ᵀ P3 + P3 H32, symmetric positive definite.
    for Q, H, P in ((matrices.Q1, expected["H11"], expected["P1"]),
                    (matrices.Q2, expected["H32"], expected["P3"])):  # fmt: skip
        np.testing.assert_allclose(Q, H.T @ P + P @ H, rtol=0, atol=1e-12 * np.max(np.abs(Q)))
        assert np.linalg.eigvalsh(0.5 * (Q + Q.T))[0] > 0


def paper_form_17(P1, P3, P4, H31, K, B3) -> tuple[np.ndarray, np.ndarray]:
    """H12 and H42 as the paper prints (17): -P1⁻¹ H31 P3 and P3 P4⁻¹ - K B3⁻¹."""
    H12 = -np.linalg.inv(P1) @ H31 @ P3
    H42 = P3 @ np.linalg.inv(P4) - K @ np.linalg.inv(B3)
    return H12, H42


@given(seed=SEEDS)
def test_paper_form_of_17_agrees_for_diagonal_gains(puma: ElasticRobot, seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = puma.nv
    P1, P3, P4 = (np.diag(rng.uniform(0.5, 3.0, n)) for _ in range(3))
    H31 = np.diag(rng.uniform(-2.0, 2.0, n))
    gains = ObserverGains(
        k1=100.0, k2=10.0, P1=P1, P3=P3, P4=P4, H11=np.diag(rng.uniform(0.5, 3.0, n)),
        H31=H31, H32=np.diag(rng.uniform(0.5, 3.0, n)),
    )  # fmt: skip
    matrices = gains.matrices(puma.K, puma.B3)
    H12, H42 = paper_form_17(P1, P3, P4, H31, puma.K, puma.B3)
    # Diagonal matrices commute: the two forms differ by rounding of O(max|K B3⁻¹|) numbers.
    np.testing.assert_allclose(matrices.H12, H12, rtol=0, atol=1e-13 * np.max(np.abs(H12)))
    np.testing.assert_allclose(matrices.H42, H42, rtol=0, atol=1e-13 * np.max(np.abs(H42)))


@given(seed=SEEDS)
def test_paper_form_of_17_differs_for_non_commuting_gains(ur5: ElasticRobot, seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = ur5.nv
    gains = general_gains(rng, n)
    # A coupled stiffness and unequal rotor inertias, so that K B3⁻¹ ≠ B3⁻¹ K too.
    robot = ElasticRobot(ur5.model, 1000.0 * random_spd(rng, n), rng.uniform(0.1, 1.0, n))
    matrices = gains.matrices(robot.K, robot.B3)
    P1, P3, P4, H31 = (gains.matrix(name, n) for name in ("P1", "P3", "P4", "H31"))
    H12, H42 = paper_form_17(P1, P3, P4, H31, robot.K, robot.B3)
    # Random dense matrices: the commutators are O(1) relative; 1e-3 is far above rounding
    # (1e-13) and far below what a random draw gives (measured >= 0.48 for H12 and >= 0.02 for
    # H42, where K B3⁻¹ ~ 1e4 dominates, over 300 draws).
    assert np.max(np.abs(matrices.H12 - H12)) > 1e-3 * np.max(np.abs(H12))
    assert np.max(np.abs(matrices.H42 - H42)) > 1e-3 * np.max(np.abs(H42))
    # With P4 = P3 the motor term P4⁻¹P3 = P3P4⁻¹ = I and only the K B3⁻¹ ordering differs.
    same = ObserverGains(k1=100.0, k2=10.0, P1=P1, P3=P3, P4=P3, H31=H31)
    expected = np.eye(n) - np.linalg.inv(robot.B3) @ robot.K
    np.testing.assert_allclose(
        same.matrices(robot.K, robot.B3).H42,
        expected,
        rtol=0,
        atol=1e-12 * np.max(np.abs(expected)),
    )  # solve vs. inverse of a diagonal and of an SPD with cond <= 6: rounding only


# ---------------------------------------------------------------------------------- runs
# Integrator settings of the trajectory tests: tight tolerances and 1 ms samples, so that
# central differences of the stored error resolve the k1 = 100 transients (dt k1 = 0.1).
# Example 1 uses the package's default integrator (Radau); the PUMA runs use DOP853, four times
# faster there and as accurate (its stored errors are within 7e-14 of a Radau run at rtol 1e-11
# on Example 2, and within 1.6e-9 of expm on Example 1).
TIGHT = {"rtol": 1e-10, "atol": 1e-12, "sample_time": 1e-3}
PUMA_T_FINAL = 1.0  # [s]: covers the fast transients (time constants <= 0.1 s) of both runs
EXAMPLE1_P1 = (1.0, 10.0, 30.0)


@pytest.fixture(scope="module")
def example1_runs() -> dict:
    """Example 1 for each P1 over 3 s with the default integrator choice, and its objects."""
    runs = {}
    for p1 in EXAMPLE1_P1:
        result = example1(p1, t_final=3.0, **TIGHT)
        robot, observer, controller, _, _ = example1_setup(p1)
        assert result.settings["observer"] == observer.describe()  # the same observer
        runs[p1] = (robot, observer, controller, result)
    return runs


@pytest.fixture(scope="module")
def example2_run() -> tuple:
    """Example 2, case 1, over 1 s."""
    robot, observer, controller, x0, x_hat0 = example2_setup(1)
    result = flexobs.simulate(
        observer, controller, PUMA_T_FINAL, x0, x_hat0, method="DOP853", **TIGHT
    )
    return robot, observer, controller, result


@pytest.fixture(scope="module")
def general_puma_run(puma: ElasticRobot) -> tuple:
    """The PUMA tracking the Example 2 reference with random non-diagonal gains, over 1 s."""
    rng = np.random.default_rng(20240607)
    n = puma.nv
    gains = general_gains(rng, n)
    reference = SigmoidReference([0.0, 1.0, 1.0, 0.0, 0.0, 0.0])
    observer = Observer(puma, gains, reference)
    controller = TrackingController(puma, reference)
    x_hat0 = rng.uniform(-0.05, 0.05, (4, n))  # errors on every joint and every coordinate
    result = flexobs.simulate(
        observer, controller, PUMA_T_FINAL, np.zeros(4 * n), x_hat0,
        method="DOP853", **TIGHT,
    )  # fmt: skip
    return puma, observer, controller, result


def rhs_error_derivatives(robot, observer, controller, result):
    """x̃' from the right-hand sides at every stored sample, and (12) at the same samples.

    Returns
    -------
    from_rhs, from_12 : numpy.ndarray, shape (N, 4, n)
    scale : numpy.ndarray, shape (N, 4, 1)
        Per sample and block, the largest summed magnitude of the terms that cancel.
    """
    loop = ClosedLoop(robot, observer, controller)
    m = conditions_17(observer.gains, robot.K, robot.B3)
    from_rhs = np.empty_like(result.x)
    from_12 = np.empty_like(result.x)
    scale = np.empty((result.t.size, 4, 1))
    for i, t in enumerate(result.t):
        state = np.concatenate([result.q1[i], result.q1_dot[i], result.q2[i], result.q2_dot[i]])
        xi = result.xi[i].reshape(-1)
        u = loop.input(float(t), np.concatenate([state, xi])).copy()  # same u for both sides
        from_rhs[i], terms = error_derivative_from_rhs(robot, observer, float(t), state, xi, u)
        x, x_hat = split_estimate(observer, float(t), state, xi)
        from_12[i] = error_equation_rhs(robot, m, observer.reference.evaluate(float(t)), x, x_hat)
        scale[i] = terms.max(axis=1, keepdims=True)
    return from_rhs, from_12, scale


@pytest.fixture(scope="module", params=["example1", "example2", "general"])
def error_derivatives(request: pytest.FixtureRequest) -> list[tuple]:
    """Per run: the result and :func:`rhs_error_derivatives`, computed once per module.

    ``example1`` holds the three runs of Example 1, ``example2`` case 1 of Example 2 and
    ``general`` the PUMA with non-diagonal gains.
    """
    if request.param == "example1":
        runs = list(request.getfixturevalue("example1_runs").values())
    elif request.param == "example2":
        runs = [request.getfixturevalue("example2_run")]
    else:
        runs = [request.getfixturevalue("general_puma_run")]
    return [(run[3], *rhs_error_derivatives(*run)) for run in runs]


# ---------------------------------------------------------------------------------- (12)
def test_error_equation_12_along_trajectories(error_derivatives: list[tuple]) -> None:
    for result, from_rhs, from_12, scale in error_derivatives:
        assert result.t.size >= 1000
        # x̃' = x' - x̂' cancels terms of summed size ``scale`` (up to ~1e6 on the PUMA's wrist,
        # where B1⁻¹ ~ 2.5e4); each side rounds at a few eps of that, times cond(B1) for x̃2,
        # where (12) solves with B1 (LU) and the plant and observer use ABA. Measured max
        # 6e-13 of the scale; 1e-10 leaves a factor > 100.
        residual = np.abs(from_rhs - from_12)
        assert np.all(residual <= 1e-10 * scale + 1e-14), np.max(residual / (scale + 1e-300))


def test_error_derivative_is_derivative_of_stored_error(error_derivatives: list[tuple]) -> None:
    for result, from_rhs, _, _ in error_derivatives:
        dt = result.settings["sample_time"]
        assert np.allclose(np.diff(result.t), dt, rtol=1e-9, atol=0)  # uniform samples
        error = result.error
        central = (error[2:] - error[:-2]) / (2 * dt)
        # The central difference errs by dt²/6 x̃'''(s), s within one sample of t_i. x̃''' is
        # estimated from the right-hand side as the second difference of x̃' (itself O(dt²)
        # accurate, under 1 % here), maximised over the three samples involved; the factor
        # 1.5 covers the rest. The floor: the stored samples carry the integrator's error, at
        # most 1.6e-9 against the exact solution (test_pendulum_error_is_matrix_exponential:
        # 1.2e-11 with Radau, 1.6e-9 with DOP853 at these tolerances); the difference divides
        # it by dt, so 2e-6 bounds it. Measured: residual - 1.5 (dt² term) <= 4.4e-9 on every
        # run, while the dt² term alone reaches 0.08 (5.9 on the general run) in the
        # k1 = 100 transient, so the test resolves the error derivative to ~1e-7 of its size.
        third = np.abs(from_rhs[2:] - 2 * from_rhs[1:-1] + from_rhs[:-2]) / dt**2
        padded = np.concatenate([third[:1], third, third[-1:]])
        local = np.maximum(np.maximum(padded[:-2], padded[1:-1]), padded[2:])
        bound = 1.5 * dt**2 / 6 * local + 2e-6
        residual = np.abs(central - from_rhs[1:-1])
        assert np.all(residual <= bound), np.max(residual / bound)


# ---------------------------------------------------------------------------------- expm
def pendulum_error_matrix(p1: float) -> np.ndarray:
    """A of x̃' = A x̃ for Example 1: (12) with C1 = 0, B1 = J_L, and the gains of Example 1.

    J_L = 0.4 kg·m², k = 100 N·m/rad, J_R = 0.02 kg·m² (paper), k1 = 100, k2 = 10,
    H11 = H32 = P3 = P4 = 1, H31 = 0; by (17) H21 = P1, H12 = 0, H22 = k, H41 = 0,
    H42 = P3/P4 - k/J_R, so B3⁻¹K + H42 = 1.
    """
    J_L, k, J_R, k1, k2 = 0.4, 100.0, 0.02, 100.0, 10.0
    H11, H12, H21, H22, H31, H32, H41 = 1.0, 0.0, p1, k, 0.0, 1.0, 0.0
    H42 = 1.0 - k / J_R
    return np.array(
        [
            [-H11, 1.0, -H12, 0.0],
            [-H21 / J_L, -k1, (k - H22) / J_L, 0.0],
            [-H31, 0.0, -H32, 1.0],
            [-H41, 0.0, -(k / J_R + H42), -k2],
        ]
    )


@pytest.mark.parametrize("p1", EXAMPLE1_P1)
def test_pendulum_error_is_matrix_exponential(example1_runs: dict, p1: float) -> None:
    robot, _, _, result = example1_runs[p1]
    np.testing.assert_allclose(robot.B1([0.7]), [[0.4]], rtol=0, atol=1e-12)  # B1 = J_L
    A = pendulum_error_matrix(p1)
    error = result.error[:, :, 0]
    np.testing.assert_allclose(error[0], [0.0, -0.51, 0.0, -0.01], rtol=0, atol=1e-15)  # (9)
    expected = np.array([expm(A * t) @ error[0] for t in result.t])
    # The integrator keeps each step's local error below rtol |s| + atol ~ 1e-10 (states are
    # O(1)); x̃2 = x2 - ξ2 - k1 (q1 - qd - ξ1) adds k1 = 100 times the errors of q1 and ξ1, so
    # ~2e-8 per step, and the error dynamics are contracting (eigenvalues of A in [-100, -1]),
    # so the global error stays of that order. 1e-7 is five times it; measured 1.2e-11.
    np.testing.assert_allclose(error, expected, rtol=0, atol=1e-7)


@pytest.mark.parametrize("case", [1, 2, 3])
def test_puma_motor_errors_are_matrix_exponential(
    example2_run: tuple, puma: ElasticRobot, case: int
) -> None:
    if case == 1:
        _, _, _, result = example2_run
    else:  # 2 s: the slowest motor-error mode (eigenvalue near -1 /s) has fallen by e²
        result = example2(case, t_final=2.0, method="DOP853", rtol=1e-10, atol=1e-12)
    n = puma.nv
    m = conditions_17(ObserverGains.example2(case), puma.K, puma.B3)
    np.testing.assert_array_equal(m["H31"], 0.0)  # the condition for decoupling
    # With H31 = 0, (12) gives x̃3' = x̃4 - H32 x̃3 and, by (17),
    # x̃4' = -k2 x̃4 - (B3⁻¹K + H42) x̃3 = -k2 x̃4 - P4⁻¹ P3 x̃3: no link-side terms.
    A = np.block(
        [
            [-m["H32"], np.eye(n)],
            [-np.linalg.inv(m["P4"]) @ m["P3"], -m["k2"] * np.eye(n)],
        ]
    )
    assert np.max(np.linalg.eigvals(A).real) < 0
    motor_error = np.concatenate([result.error[:, 2], result.error[:, 3]], axis=1)
    np.testing.assert_allclose(motor_error[0, [1, 2, 7, 8]], [0, 0, -0.01, -0.01], atol=1e-15)
    expected = np.array([expm(A * t) @ motor_error[0] for t in result.t])
    # The motor states are O(1) with local errors ~rtol = 1e-10 and no k1 amplification,
    # and the dynamics are contracting (all eigenvalues of A have negative real parts), so
    # the global error stays of that order; 1e-9 is ten times it. Measured <= 2e-14.
    np.testing.assert_allclose(motor_error, expected, rtol=0, atol=1e-9)


@pytest.mark.parametrize("p1", EXAMPLE1_P1)
def test_pendulum_error_is_matrix_exponential_over_fig_1(p1: float) -> None:
    """Fig. 1's full 10 s at 10 ms samples (about 2.5 s each: Radau's steps grow as x̃ decays)."""
    result = example1(p1, t_final=T_FINAL, rtol=1e-10, atol=1e-12, sample_time=1e-2)
    A = pendulum_error_matrix(p1)
    error = result.error[:, :, 0]
    expected = np.array([expm(A * t) @ error[0] for t in result.t])
    # As in the short variant: ~2e-8 local error in x̃2, contracting dynamics.
    np.testing.assert_allclose(error, expected, rtol=0, atol=1e-7)
