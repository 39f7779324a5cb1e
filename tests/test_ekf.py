"""Tests of the extended Kalman filter on model (1): prediction, update, convergence, stability."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import quad_vec, solve_ivp

import flexobs
from flexobs.errors import ArgumentError, ArgumentTypeError, EstimationError, SampleError
from flexobs.estimators.ekf import ExtendedKalmanFilter
from flexobs.model.robot import ElasticRobot

PERIOD = 1e-3  # [s], 1 kHz


def _coupled_puma() -> ElasticRobot:
    """The PUMA 560 with a non-diagonal (still positive definite) stiffness matrix."""
    puma = flexobs.models.load("puma560")
    K = puma.K.copy()
    K[0, 1] = K[1, 0] = 2000.0
    K[1, 2] = K[2, 1] = -1000.0
    K[3, 4] = K[4, 3] = 200.0
    return ElasticRobot(puma.model, K, puma.rotor_inertia, name="coupled puma560")


ROBOTS = {
    "elastic_pendulum": lambda: flexobs.models.load("elastic_pendulum"),
    "puma560": lambda: flexobs.models.load("puma560"),
    "coupled_puma560": _coupled_puma,
}


def _flow(robot, x, u, h):
    """Model (1) integrated over h with u held, tight tolerances (far below the tested errors)."""
    solution = solve_ivp(
        lambda t, s: robot.plant_derivative(s, u), (0.0, h), x, method="DOP853", rtol=1e-12,
        atol=1e-14,
    )  # fmt: skip
    return solution.y[:, -1]


def _truth(robot, samples, seed=0):
    """A true sampled run of model (1): gravity-holding torque plus a sine, held per sample.

    Returns t (N,), x (N, 4 n) and the held torques u (N, n).
    """
    n = robot.nv
    rng = np.random.default_rng(seed)
    q1 = rng.uniform(-0.5, 0.5, n)
    hold = robot.h(q1)
    x = np.concatenate([q1, np.zeros(n), q1 + np.linalg.solve(robot.K, hold), np.zeros(n)])
    t = PERIOD * np.arange(samples)
    u = hold + 2.0 * np.sin(10.0 * t)[:, None] * np.linspace(1.0, 0.5, n)
    states = [x]
    for k in range(samples - 1):
        x = solve_ivp(
            lambda s, z, k=k: robot.plant_derivative(z, u[k]), (0.0, PERIOD), x, method="DOP853",
            rtol=1e-10, atol=1e-12,
        ).y[:, -1]  # fmt: skip
        states.append(x)
    return t, np.array(states), u


@pytest.fixture(scope="module")
def runs():
    """One true run per robot, computed once (the PUMA's 1 s takes about a second)."""
    cache = {}

    def get(name, samples):
        if (name, samples) not in cache:
            cache[name, samples] = (ROBOTS[name](),) + _truth(ROBOTS[name](), samples)
        return cache[name, samples]

    return get


# ---------------------------------------------------------------------- prediction
@pytest.mark.parametrize(
    "name, periods",
    [
        ("elastic_pendulum", (2e-2, 1e-2, 5e-3)),
        # the PUMA's elastic modes (5e3 rad/s here) need ω h < 1 for the asymptotic regime
        ("puma560", (1.25e-4, 6.25e-5, 3.125e-5)),
        ("coupled_puma560", (1.25e-4, 6.25e-5, 3.125e-5)),
    ],
)
def test_prediction_matches_a_fine_integration_to_second_order(name, periods):
    robot = ROBOTS[name]()
    n = robot.nv
    rng = np.random.default_rng(1)
    q1 = rng.uniform(-1, 1, n)
    x = np.concatenate([q1, rng.uniform(-1, 1, n), q1 + 0.01 * rng.uniform(-1, 1, n),
                        rng.uniform(-1, 1, n)])  # fmt: skip
    u = rng.uniform(-1, 1, n)
    errors = []
    for h in periods:
        ekf = ExtendedKalmanFilter(robot)
        ekf.reset(0.0, x[:n], x[2 * n : 3 * n], x_hat0=x, u=u)
        ekf._x[:] = x  # predict from x itself, not from the update of the first sample
        assert ekf._predict(h)
        errors.append(np.max(np.abs(ekf._x_new - _flow(robot, x, u, h))))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    # Exponential Rosenbrock-Euler is second order: local error O(h³), halving h divides it
    # by 8; explicit or exponential Euler without the Jacobian would give 4.
    assert np.all(ratios > 6.5), (errors, ratios)


@pytest.mark.parametrize("name", ["elastic_pendulum", "coupled_puma560"])
def test_covariance_prediction_is_F_P_Ft_plus_the_van_loan_integral(name):
    robot = ROBOTS[name]()
    n = robot.nv
    N = 4 * n
    rng = np.random.default_rng(2)
    x = np.concatenate([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(-1, 1, n),
                        rng.uniform(-1, 1, n)])  # fmt: skip
    u = rng.uniform(-1, 1, n)
    acceleration, torque = rng.uniform(0.5, 2.0, n), rng.uniform(0.01, 0.1, n)
    ekf = ExtendedKalmanFilter(robot, acceleration_noise=acceleration, torque_noise=torque)
    ekf.reset(0.0, x[:n], x[2 * n : 3 * n], u=u)
    root = rng.standard_normal((N, N))
    P = root @ root.T + np.eye(N)
    ekf._x[:] = x
    ekf._P[:] = P
    assert ekf._predict(PERIOD)
    J = robot.plant_jacobian(x, u)[:, :N]
    F = scipy.linalg.expm(J * PERIOD)
    G = np.zeros((N, 2 * n))  # noise inputs: q1'' directly, q2'' through B3⁻¹
    G[n : 2 * n, :n] = np.eye(n)
    G[3 * n :, n:] = np.diag(1.0 / robot.rotor_inertia)
    Qc = np.diag(np.concatenate([acceleration, torque]))
    Qd, _ = quad_vec(
        lambda s: scipy.linalg.expm(J * s) @ G @ Qc @ G.T @ scipy.linalg.expm(J * s).T,
        0.0,
        PERIOD,
        epsrel=1e-12,
    )
    expected = F @ P @ F.T + Qd
    # 1e-10 relative: quadrature tolerance 1e-12 and the exponentials' rounding
    np.testing.assert_allclose(ekf._P_new, expected, rtol=0, atol=1e-10 * np.abs(expected).max())
    assert np.array_equal(ekf._P_new, ekf._P_new.T)  # symmetrised exactly
    np.testing.assert_array_equal(ekf._P, P)  # the state is untouched by a prediction
    ekf._P[:] = 0.0  # Q_d alone, which F P Fᵀ dwarfs above
    assert ekf._predict(PERIOD)
    np.testing.assert_allclose(ekf._P_new, Qd, rtol=0, atol=1e-10 * np.abs(Qd).max())
    # The trapezoid rule, on the slow pendulum, agrees with Van Loan to O((ω h)²)
    if name == "elastic_pendulum":
        trapezoid = ExtendedKalmanFilter(
            robot, acceleration_noise=acceleration, torque_noise=torque,
            noise_discretisation="trapezoid",
        )  # fmt: skip
        trapezoid.reset(0.0, x[:n], x[2 * n : 3 * n], u=u)
        trapezoid._x[:] = x
        trapezoid._P[:] = 0.0
        assert trapezoid._predict(PERIOD)
        omega = np.max(np.abs(np.linalg.eigvals(J)))
        np.testing.assert_allclose(
            trapezoid._P_new, Qd, rtol=0, atol=(omega * PERIOD) ** 2 * np.abs(Qd).max()
        )


def test_measurement_update_is_the_kalman_update():
    robot = ROBOTS["coupled_puma560"]()
    n, N = robot.nv, 4 * robot.nv
    rng = np.random.default_rng(3)
    link, motor = rng.uniform(1e-4, 1e-3, n), rng.uniform(1e-5, 1e-4, n)
    ekf = ExtendedKalmanFilter(robot, link_noise=link, motor_noise=motor)
    root = rng.standard_normal((N, N)) * 1e-2
    P = root @ root.T + 1e-6 * np.eye(N)
    x = rng.standard_normal(N)
    y1, y2 = x[:n] + 1e-3 * rng.standard_normal(n), x[2 * n : 3 * n] + rng.standard_normal(n)
    ekf._x_new[:] = x
    ekf._P_new[:] = P
    ekf._correct(y1, y2)
    H = np.zeros((2 * n, N))
    H[:n, :n] = np.eye(n)
    H[n:, 2 * n : 3 * n] = np.eye(n)
    R = np.diag(np.concatenate([link, motor]) ** 2)
    gain = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    expected_x = x + gain @ (np.concatenate([y1, y2]) - H @ x)
    expected_P = (np.eye(N) - gain @ H) @ P  # equals Joseph's form for the optimal gain
    # 1e-9 relative: S is ill-conditioned (variances from 1e-10 to 1e-4) and inverted here
    np.testing.assert_allclose(ekf._x_new, expected_x, rtol=0, atol=1e-9 * np.abs(expected_x).max())
    np.testing.assert_allclose(ekf._P_new, expected_P, rtol=0, atol=1e-9 * np.abs(P).max())
    assert np.array_equal(ekf._P_new, ekf._P_new.T)


def test_first_sample_starts_from_the_measurements_or_updates_x_hat0():
    robot = ROBOTS["puma560"]()
    n = robot.nv
    rng = np.random.default_rng(4)
    y1, y2 = rng.standard_normal(n), rng.standard_normal(n)
    ekf = ExtendedKalmanFilter(robot, link_noise=1e-3, motor_noise=1e-4, initial_velocity_std=2.0)
    start = ekf.reset(0.0, y1, y2)
    np.testing.assert_array_equal(start.x, [y1, np.zeros(n), y2, np.zeros(n)])
    np.testing.assert_array_equal(
        ekf.covariance, np.diag(np.concatenate([[1e-3] * n, [2.0] * n, [1e-4] * n, [2.0] * n]) ** 2)
    )
    x_hat0 = rng.standard_normal((4, n))
    start = ekf.reset(0.0, y1, y2, x_hat0=x_hat0)
    # prior variance = measurement variance, uncorrelated: the update averages the positions
    # and leaves the velocities (14 digits: one solve of a diagonal system)
    np.testing.assert_allclose(start.q1, (x_hat0[0] + y1) / 2, rtol=1e-14)
    np.testing.assert_allclose(start.q2, (x_hat0[2] + y2) / 2, rtol=1e-14)
    np.testing.assert_array_equal(start.dq1, x_hat0[1])
    np.testing.assert_array_equal(start.dq2, x_hat0[3])


# ---------------------------------------------------------------------- whole runs
@pytest.mark.parametrize("name", ["elastic_pendulum", "puma560", "coupled_puma560"])
def test_converges_to_the_true_velocities(name, runs):
    robot, t, x, u = runs(name, 400)
    n = robot.nv
    rng = np.random.default_rng(5)
    link, motor = 1e-6, 1e-7  # [rad], encoder noise
    y1 = x[:, :n] + link * rng.standard_normal((len(t), n))
    y2 = x[:, 2 * n : 3 * n] + motor * rng.standard_normal((len(t), n))
    x_hat0 = x[0].reshape(4, n).copy()
    x_hat0[1] += 0.5  # [rad/s], wrong initial velocities
    x_hat0[3] -= 0.5
    ekf = ExtendedKalmanFilter(
        robot, link_noise=link, motor_noise=motor, acceleration_noise=1e-4, torque_noise=1e-6
    )
    estimates = ekf.run(t, y1, y2, u, x_hat0=x_hat0)
    true = x.reshape(-1, 4, n)
    late = t >= 0.1
    error1 = estimates[late, 1] - true[late, 1]
    error2 = estimates[late, 3] - true[late, 3]
    # After 0.1 s, 5e-3 rad/s, 1 % of the initial error: the floor is the encoder noise times
    # the undamped elastic modes' frequencies (1e-6 rad x 1e3-1e4 rad/s), which a filter told
    # that the model is nearly exact averages down over the samples; measured 2.7e-3 at most.
    assert np.max(np.abs(error1)) < 5e-3
    assert np.max(np.abs(error2)) < 1e-3  # motor side: 10 times finer encoder, measured 6e-4
    assert np.sqrt(np.mean(error1**2)) < 1e-3  # measured 2.4e-4 (pendulum) to 4.7e-4 (PUMA)
    # the positions are filtered, not just the measurements
    assert np.max(np.abs(estimates[late, 0] - true[late, 0])) < 3 * link


def test_stays_stable_at_1_khz_on_the_puma_where_explicit_euler_diverges(runs):
    robot, t, x, u = runs("puma560", 1000)
    n = robot.nv
    N = 4 * n
    J = robot.plant_jacobian(x[0], u[0])[:, :N]
    # explicit Euler's amplification |1 + λ h| on the stiffest elastic mode
    assert np.max(np.abs(1.0 + np.linalg.eigvals(J) * PERIOD)) > 5.0
    rng = np.random.default_rng(6)
    y1 = x[:, :n] + 1e-5 * rng.standard_normal((len(t), n))
    y2 = x[:, 2 * n : 3 * n] + 1e-6 * rng.standard_normal((len(t), n))
    for method in ("van-loan", "trapezoid"):
        ekf = ExtendedKalmanFilter(
            robot, link_noise=1e-5, motor_noise=1e-6, noise_discretisation=method
        )
        estimates = ekf.run(t, y1, y2, u)  # default noise settings, started from rest
        error = estimates[t >= 0.2] - x[t >= 0.2].reshape(-1, 4, n)
        # 0.1 rad/s, 5 % of the 2 rad/s peak velocity: default (loose) process noise, 1 s long,
        # no growth; measured 0.08 (wrist) and 0.008 (motor side)
        assert np.max(np.abs(error[:, 1])) < 0.1
        assert np.max(np.abs(error[:, 3])) < 0.02
        assert np.max(np.abs(error[-200:, 1])) < 0.1  # no drift at the end
        P = ekf.covariance
        assert np.array_equal(P, P.T) and np.linalg.eigvalsh(P)[0] > 0


# ---------------------------------------------------------------------- the interface
def test_a_rejected_sample_leaves_the_state_exactly_as_it_was():
    robot = ROBOTS["coupled_puma560"]()
    n = robot.nv
    rng = np.random.default_rng(7)
    y = 0.1 * rng.standard_normal((4, n))
    ekf, twin = ExtendedKalmanFilter(robot), ExtendedKalmanFilter(robot)
    for e in (ekf, twin):
        e.reset(0.0, y[0], y[0], u=y[1])
        e.update(1e-3, y[1], y[1], y[2])
    bad = y[2].copy()
    bad[1] = math.inf
    rejected = [
        (2e-3, bad, y[2], y[3], "y1 is not finite for joint\\(s\\) joint2"),
        (2e-3, y[2], y[2], y[3][:2], "u has shape \\(2,\\), expected \\(6,\\)"),
        (1e-3, y[2], y[2], y[3], "is not after the previous"),
        (math.nan, y[2], y[2], y[3], "t must be finite"),
    ]
    for t, y1, y2, u, message in rejected:
        with pytest.raises(SampleError, match=message):
            ekf.update(t, y1, y2, u)
    np.testing.assert_array_equal(ekf.covariance, twin.covariance)
    for k in range(2):
        t = 2e-3 + k * 0.7e-3
        np.testing.assert_array_equal(
            ekf.update(t, y[k + 2], y[k + 2], y[0]).x, twin.update(t, y[k + 2], y[k + 2], y[0]).x
        )
    np.testing.assert_array_equal(ekf.covariance, twin.covariance)


def test_constructor_checks_and_describe():
    robot = ROBOTS["elastic_pendulum"]()
    with pytest.raises(ArgumentTypeError, match="robot must be an ElasticRobot, got int"):
        ExtendedKalmanFilter(3)
    with pytest.raises(ArgumentError, match="link_noise must be positive and finite"):
        ExtendedKalmanFilter(robot, link_noise=0.0)
    with pytest.raises(ArgumentError, match="acceleration_noise must be non-negative"):
        ExtendedKalmanFilter(robot, acceleration_noise=-1.0)
    with pytest.raises(
        ArgumentError, match="noise_discretisation must be one of van-loan, trapezoid"
    ):
        ExtendedKalmanFilter(robot, noise_discretisation="euler")
    ekf = ExtendedKalmanFilter(robot, torque_noise=0.0)
    assert ekf.name == "ekf" and ekf.joint_names == robot.joint_names
    assert ekf.describe() == {
        "estimator": "ekf",
        "link_noise": [1e-4],
        "motor_noise": [1e-5],
        "acceleration_noise": [1.0],
        "torque_noise": [0.0],
        "initial_velocity_std": [1.0],
        "prediction": "exponential Rosenbrock-Euler",
        "noise_discretisation": "van-loan",
    }


def test_the_torque_of_a_sample_acts_only_after_it():
    robot = ROBOTS["coupled_puma560"]()
    n = robot.nv
    rng = np.random.default_rng(8)
    y1, y2, u0 = 0.1 * rng.standard_normal((3, n))
    held, changed = ExtendedKalmanFilter(robot), ExtendedKalmanFilter(robot)
    first = []
    for ekf, u1 in ((held, u0), (changed, u0 + 50.0)):
        ekf.reset(0.0, y1, y2, u=u0)
        first.append(ekf.update(1e-3, y1, y2, u1).x)
    # u1 is held over [t1, t2): the estimate at t1 cannot depend on it, the next one must
    np.testing.assert_array_equal(first[0], first[1])
    later_held = held.update(2e-3, y1, y2, u0)
    later_changed = changed.update(2e-3, y1, y2, u0)
    assert np.max(np.abs(later_changed.dq2 - later_held.dq2)) > 1e-3


def test_a_diverging_prediction_raises_and_keeps_the_state(monkeypatch):
    robot = ROBOTS["puma560"]()
    n = robot.nv
    y = np.zeros(n)
    ekf, twin = ExtendedKalmanFilter(robot), ExtendedKalmanFilter(robot)
    for e in (ekf, twin):
        e.reset(0.0, y, y)
        e.update(1e-3, y + 1e-4, y, y)
    healthy = robot.plant_derivative_unchecked

    def broken(state, u, out):
        healthy(state, u, out)
        out[0] = math.nan
        return out

    monkeypatch.setattr(robot, "plant_derivative_unchecked", broken)
    with pytest.raises(EstimationError, match="ekf: the estimate at t = 0.002 s is not finite"):
        ekf.update(2e-3, y, y, y)
    monkeypatch.undo()
    np.testing.assert_array_equal(ekf.update(2e-3, y, y, y).x, twin.update(2e-3, y, y, y).x)
    np.testing.assert_array_equal(ekf.covariance, twin.covariance)
