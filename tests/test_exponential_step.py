"""The exponential step of the sampled observer: exactness, stability, its noise map and design."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import block_diag, expm

import flexobs
from flexobs.compare import comparison_case, sensor_settings, through_sensors
from flexobs.compare.metrics import _estimate, velocity_errors
from flexobs.errors import ArgumentError
from flexobs.estimators import design as design_module
from flexobs.estimators.catalogue import default_gains, make_estimator
from flexobs.estimators.design import design_gains
from flexobs.estimators.discrete import (
    SamplePeriodWarning,
    StreamingObserver,
    max_sample_period,
    sampled_configurations,
)
from flexobs.estimators.noise import error_dynamics, phi_functions, predict_error
from flexobs.model.reference import ConstantReference
from flexobs.paper.examples import example1_setup, example2_setup
from flexobs.sensors import Sensors
from flexobs.simulation.sampled import record

TESTS_DIR = Path(__file__).resolve().parent
if str(TESTS_DIR) not in sys.path:  # the linear gantry and its gains live beside this file
    sys.path.insert(0, str(TESTS_DIR))
from test_design import check_conditions_17_22  # noqa: E402
from test_streaming_observer import GANTRY_GAINS, gantry  # noqa: E402

H = 1e-3  # [s], the comparison's 1 kHz


# ---------------------------------------------------------------------- the φ-functions
def test_phi_functions_are_those_of_the_eigenvalues():
    # A diagonalisable matrix with well-separated eigenvalues from slow to fast (h λ from
    # -1e-3 to -300, complex pairs): φ(A) = V φ(Λ) V⁻¹ with the scalar formulas
    # φ1(z) = (e^z - 1) / z, φ2(z) = (e^z - 1 - z) / z². Tolerance 1e-10: V's conditioning.
    rng = np.random.default_rng(2)
    eigenvalues = np.array([-1e-3, -0.5, -3 + 4j, -3 - 4j, -300.0, -40 + 90j, -40 - 90j])
    real = block_diag(-1e-3, -0.5, -300.0, [[-3, 4], [-4, -3]], [[-40, 90], [-90, -40]])
    V = rng.normal(size=(7, 7))
    A = V @ real @ np.linalg.inv(V)
    w, U = np.linalg.eig(A)
    assert np.allclose(np.sort_complex(w), np.sort_complex(eigenvalues), atol=1e-8)
    U_inv = np.linalg.inv(U)
    scalar = (np.exp(w), (np.exp(w) - 1) / w, (np.exp(w) - 1 - w) / w**2)
    for computed, values in zip(phi_functions(A), scalar, strict=True):
        expected = (U * values) @ U_inv
        np.testing.assert_allclose(computed, expected.real, rtol=1e-10, atol=1e-10)
    # the design's vectorised scaling and squaring gives the same, over a batch of scales
    batch = np.stack([A * scale for scale in np.geomspace(1e-4, 10.0, 9)])
    for index, matrices in enumerate(zip(*design_module._batched_phi(batch), strict=True)):
        for computed, expected in zip(matrices, phi_functions(batch[index]), strict=True):
            np.testing.assert_allclose(computed, expected, rtol=1e-11, atol=1e-13)


# ---------------------------------------------------------------------- the step itself
def _exact_linear_solution(observer, xi0, t, y1, y2, u, first_order):
    """The gantry's (linear) observer solved exactly with readings linear between samples.

    An independent formulation: the state (ξ, y, y', u, u') with y' and u' constant over each
    period, one matrix exponential of the (4n + 4n + 2n)-square generator per step.
    """
    n = observer.n
    zero = np.zeros(n)
    jacobian = observer.derivative_jacobian(0.0, xi0, zero, zero, zero)
    offset = observer.derivative(0.0, np.zeros(4 * n), zero, zero, zero)  # ξ' at zero
    A, B = jacobian[:, : 4 * n], jacobian[:, 4 * n :]  # B on (y1, y2, u)
    m = 4 * n + 3 * n
    generator = np.zeros((2 * m - 4 * n + 1, 2 * m - 4 * n + 1))
    generator[: 4 * n, : 4 * n] = A
    generator[: 4 * n, 4 * n : m] = B
    generator[4 * n : m, m : m + 3 * n] = np.eye(3 * n)  # (y, u)' = slopes
    generator[: 4 * n, -1] = offset
    xi = xi0.copy()
    states = [xi.copy()]
    for k in range(t.size - 1):
        h = t[k + 1] - t[k]
        inputs = np.concatenate([y1[k], y2[k], u[k]])
        after = np.concatenate([y1[k + 1], y2[k + 1], u[k + 1] if first_order else u[k]])
        state = np.concatenate([xi, inputs, (after - inputs) / h, [1.0]])
        xi = (expm(generator * h) @ state)[: 4 * n]
        states.append(xi.copy())
    return np.array(states)


@pytest.mark.parametrize("torque_hold", ["zero-order", "first-order"])
def test_on_a_linear_observer_the_step_is_exact_for_readings_linear_between_samples(torque_hold):
    # The gantry's observer is linear; with readings and torque that are random at the samples
    # (so the step meets fast and slow content) and uneven periods, the step must equal the
    # exact solution of (10) for readings linear between samples (the torque linear too with
    # the first-order hold, held otherwise). Tolerance 1e-10 relative to the largest state:
    # rounding of two different matrix exponentials.
    robot = gantry()
    rng = np.random.default_rng(7)
    samples = 60
    t = np.cumsum(rng.uniform(0.5e-3, 3e-3, size=samples))
    y1, y2, u = (rng.normal(scale=0.1, size=(samples, 3)) for _ in range(3))
    streaming = StreamingObserver(robot, GANTRY_GAINS, method="exponential",
                                  torque_hold=torque_hold)  # fmt: skip
    observer = streaming.observer
    estimate = streaming.run(t, y1, y2, u)
    xi0 = observer.initial_state(t[0], None, y1[0], y2[0])
    states = _exact_linear_solution(observer, xi0, t, y1, y2, u, torque_hold == "first-order")
    expected = np.array([observer.estimate_unchecked(t[k], states[k], y1[k], y2[k],
                                                     np.empty(12)).reshape(4, 3)
                         for k in range(samples)])  # fmt: skip
    scale = np.abs(expected).max()
    np.testing.assert_allclose(estimate, expected, rtol=0, atol=1e-10 * scale)


def test_stable_far_beyond_the_ab2_bound_and_never_warns():
    # 20 times AB2's largest stable period: AB2 diverges there, the exponential step decays
    # like the continuous observer (slowest rate ~1 1/s on the gantry: e^-1 per second, so
    # after 40 s the error must be below 1e-12 of where it started... allowed 1e-10 for the
    # faster modes' rounding).
    robot = gantry()
    bound = max_sample_period(
        flexobs.Observer(robot, GANTRY_GAINS, ConstantReference(np.zeros(3))), method="ab2"
    )
    h = 20 * bound
    zeros = np.zeros(3)
    streaming = StreamingObserver(robot, GANTRY_GAINS, method="exponential")
    assert streaming.max_period == np.inf
    streaming.reset(0.0, zeros, zeros, x_hat0=np.full((4, 3), 0.01))
    steps = int(40.0 / h)
    with warnings.catch_warnings():
        warnings.simplefilter("error", SamplePeriodWarning)
        for k in range(1, steps + 1):
            last = streaming.update(h * k, zeros, zeros, zeros)
    assert np.abs(last.x).max() < 1e-10


def test_max_sample_period_of_the_exponential_step_is_infinite():
    _, observer, *_ = example2_setup(1)
    assert max_sample_period(observer, method="exponential") == np.inf
    with pytest.raises(flexobs.ArgumentError, match="method must be one of"):
        max_sample_period(observer, method="euler")


# ---------------------------------------------------------------------- the noise map
def test_error_recursion_reproduces_the_steps_response_to_reading_errors():
    # On the linear gantry the error recursion s_{k+1} = Φ s_k + Γ w_k, x̂ = C s_k + D w_k
    # (noise.error_dynamics) must give the streaming observer's velocity estimates exactly,
    # for random readings and torque about rest (the true state zero), from ξ_0 = 0 and w_0 = 0.
    robot = gantry()
    rng = np.random.default_rng(4)
    samples, n = 300, 3
    w = rng.normal(scale=1e-3, size=(samples, 3 * n))
    w[0] = 0.0
    t = H * np.arange(samples)
    streaming = StreamingObserver(robot, GANTRY_GAINS, method="exponential")
    estimate = streaming.run(t, w[:, :n], w[:, n : 2 * n], w[:, 2 * n :],
                             x_hat0=np.zeros((4, n)))  # fmt: skip
    Phi, Gamma, C, D, J = error_dynamics(streaming.observer, np.zeros(n), H, "exponential")
    np.testing.assert_allclose(Phi, expm(H * J), rtol=1e-12, atol=1e-14)
    s = np.zeros(4 * n)
    predicted = []
    for k in range(samples):
        predicted.append(C @ s + D @ w[k])
        s = Phi @ s + Gamma @ w[k]
    predicted = np.array(predicted).reshape(samples, 2, n)
    # rounding: the readings are 1e-3, the velocity estimates up to ~1e-1
    np.testing.assert_allclose(estimate[:, 1], predicted[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(estimate[:, 3], predicted[:, 1], rtol=0, atol=1e-12)


def test_prediction_method_is_checked():
    robot, observer, *_ = example1_setup(1.0)
    with pytest.raises(ArgumentError, match="RK4 is not predicted"):
        predict_error(robot, observer.gains, Sensors(1000.0), method="rk4")
    with pytest.raises(ArgumentError, match="method must be one of"):
        design_gains(robot, Sensors.quantized(1000.0, gear_ratios=50.0), method="rk4")


# ---------------------------------------------------------------------- the design
@pytest.fixture(scope="module")
def puma():
    case = comparison_case("puma560")
    run = record(case.robot, case.controller(case.reference), Sensors.ideal(1000.0), 2.0,
                 case.x0, reference=case.reference, seed=0)  # fmt: skip
    sensors = sensor_settings(case)["quantized"]
    return case, run, sensors, design_gains(case.robot, sensors, method="exponential")


@pytest.fixture(scope="module")
def pendulum():
    case = comparison_case("pendulum")
    run = record(case.robot, case.controller(case.reference), Sensors.ideal(1000.0), 2.0,
                 case.x0, reference=case.reference, seed=0)  # fmt: skip
    sensors = sensor_settings(case)["quantized"]
    return case, run, sensors, design_gains(case.robot, sensors, method="exponential")


def _check_constraints(robot, design, rate: float) -> None:
    """(17), (22), the rate and the stability, recomputed independently of the design."""
    gains = design.gains
    check_conditions_17_22(robot, gains)
    # rate and stability: the continuous error dynamics at rest over the joint range (for the
    # exponential step the discrete rate is the continuous one, -max Re λ)
    observer = flexobs.Observer(robot, gains, ConstantReference(np.zeros(robot.nv)))
    fastest = 0.0
    for q in sampled_configurations(robot, 16, 0):
        rest, hold = robot.rest_state(q)
        xi = observer.initial_state(0.0, rest, rest[0], rest[2])
        J = observer.derivative_jacobian(0.0, xi, rest[0], rest[2], hold)[:, : 4 * robot.nv]
        eigenvalues = np.linalg.eigvals(J)
        assert -np.max(eigenvalues.real) >= rate * (1 - 1e-9)
        fastest = max(fastest, float(np.max(np.abs(eigenvalues.imag))))
    assert design.rate >= rate and design.method == "exponential"
    assert max_sample_period(observer, method="exponential") == np.inf
    # no error mode oscillates beyond the Nyquist rate (aliasing), on the coupled robot too
    assert fastest * H < np.pi, fastest * H
    again = predict_error(robot, gains, Sensors.ideal(1.0 / H), sample_period=H,
                          method="exponential")  # fmt: skip
    assert again.spectral_radius < 1.0 and again.slowest_rate >= rate


def test_designs_meet_every_constraint(pendulum, puma):
    for case, _, _, design in (pendulum, puma):
        _check_constraints(case.robot, design, 2.0)


def test_a_faster_rate_is_met(pendulum):
    case, _, sensors, _ = pendulum
    design = design_gains(case.robot, sensors, rate=20.0, method="exponential")
    _check_constraints(case.robot, design, 20.0)


def test_poles_go_beyond_the_sample_rate_where_the_ab2_design_cannot(puma):
    # The wrist's locked-motor frequency sqrt(K (B1⁻¹)_66) ~ 5000 rad/s is 5 / h: the
    # exponential design may put error poles there, the AB2 one may not (its bound).
    case, _, _, design = puma
    observer = flexobs.Observer(case.robot, design.gains, ConstantReference(np.zeros(6)))
    rest, hold = case.robot.rest_state(np.zeros(6))
    xi = observer.initial_state(0.0, rest, rest[0], rest[2])
    J = observer.derivative_jacobian(0.0, xi, rest[0], rest[2], hold)[:, :24]
    assert np.max(np.abs(np.linalg.eigvals(J))) * H > 2.0


def test_joint_model_equals_the_full_prediction_for_one_joint(pendulum):
    """For 1 DOF the search's exponential error map is the full one: same RMS as predict_error."""
    case, _, quantized, _ = pendulum
    robot = case.robot
    rng = np.random.default_rng(3)
    noisy = Sensors(1000.0, {"link_counts": 2**12, "motor_counts": 2**15,
                             "link_noise": 1e-4, "torque_noise": 0.05}, {})  # fmt: skip
    for sensors in (quantized, noisy, quantized):
        gains = flexobs.ObserverGains(
            k1=float(rng.uniform(1, 50)), k2=float(rng.uniform(1, 50)),
            P1=float(rng.uniform(1, 2000)), P3=float(rng.uniform(1, 200)),
            P4=float(rng.uniform(0.5, 2)), H11=float(rng.uniform(1, 1000)),
            H31=float(rng.uniform(-5, 5)), H32=float(rng.uniform(1, 1000)),
        )  # fmt: skip
        q = np.array([[rng.uniform(-1, 1)]])
        joint = design_module._joints(robot, sensors, np.vstack([q, q]), 0.0)[0]
        mine = np.sqrt(design_module._paper_variances(gains, joint, 0, 1, H, "exponential") / 2)
        full = predict_error(robot, gains, sensors, sample_period=H, configurations=q,
                             method="exponential")  # fmt: skip
        # the doubling sums Φ^k over 400 s; the modes (rates > 0.5 1/s here) leave < 1e-100
        np.testing.assert_allclose(mine, [full.link_rms[0], full.motor_rms[0]], rtol=1e-8)


def _simulated(case, run, sensors, gains):
    evaluation = through_sensors(run, sensors, 0)
    estimator = make_estimator("observer", case.robot, gains=gains, reference=case.reference)
    x_hat, _ = _estimate(estimator, evaluation)
    errors = velocity_errors(evaluation.t, x_hat, evaluation.x, 0.5)
    return np.array(errors["link_rms_per_joint"]), np.array(errors["motor_rms_per_joint"])


def test_pendulum_designed_gains_beat_the_paper(pendulum):
    case, run, sensors, design = pendulum
    assert design.designed.link_rms[0] < 0.02 * design.paper.link_rms[0]  # measured 58x
    assert design.designed.motor_rms[0] < design.paper.motor_rms[0]
    paper_link, paper_motor = _simulated(case, run, sensors, default_gains(case.robot))
    link, motor = _simulated(case, run, sensors, design)
    # simulated on the quantized run: measured 1.1e-4 against 1.2e-2 rad/s (110x); asked 30x
    assert link[0] < paper_link[0] / 30
    assert motor[0] < paper_motor[0]


def test_puma_designed_gains_reach_the_issue_target(puma):
    """Issue 9's target on the quantized PUMA: 10x the paper's gains over all joints."""
    case, run, sensors, design = puma
    # predicted: 5x lower on every joint's link velocity (measured 9.8x on joint 4, 14-53x on
    # the others), 10x pooled (measured 53x: the wrist dominates), lower motor velocities
    assert np.all(design.designed.link_rms < design.paper.link_rms / 5)
    pooled_prediction = np.sqrt(np.mean(design.designed.link_rms**2))
    assert pooled_prediction < np.sqrt(np.mean(design.paper.link_rms**2)) / 10
    assert np.all(design.designed.motor_rms < design.paper.motor_rms)
    paper_link, paper_motor = _simulated(case, run, sensors, default_gains(case.robot))
    link, motor = _simulated(case, run, sensors, design)
    # simulated: pooled link-velocity RMS over all joints 10x lower (measured 67x), each joint
    # lower (joint 1, which hardly moves, measured 6.5x); the motor velocities lower pooled
    pooled = np.sqrt(np.mean(link**2))
    assert pooled < np.sqrt(np.mean(paper_link**2)) / 10, (link, paper_link)
    assert np.all(link < paper_link), (link, paper_link)
    assert np.sqrt(np.mean(motor**2)) < np.sqrt(np.mean(paper_motor**2))


def test_prediction_stays_honest_for_the_designed_gains(puma):
    # Fast modes follow every new sample: the prediction's discrete map includes that. The
    # noise response (estimate from noisy readings minus estimate from exact ones) of the
    # designed gains under Gaussian reading noise, against the prediction at the run's
    # configurations: same allowance as for the AB2 prediction (0.67-1.5).
    case, run, _, design = puma
    robot = case.robot
    sensors = Sensors(1000.0, default={"link_noise": 1e-6, "motor_noise": 1e-7})
    t, q1, q2, u = run.t, run.x[:, 0], run.x[:, 2], run.u
    exact = make_estimator("observer", robot, gains=design).run(t, q1, q2, u)
    y1, y2, u_read = sensors.measure(q1, q2, u, joint_names=robot.joint_names, seed=5)
    noisy = make_estimator("observer", robot, gains=design).run(t, y1, y2, u_read)
    late = t >= 0.5
    difference = noisy[late] - exact[late]
    link = np.sqrt(np.mean(difference[:, 1] ** 2, axis=0))
    motor = np.sqrt(np.mean(difference[:, 3] ** 2, axis=0))
    prediction = predict_error(robot, design.gains, sensors, configurations=run.x[::100, 0],
                               method="exponential")  # fmt: skip
    for simulated, predicted in ((link, prediction.link_rms), (motor, prediction.motor_rms)):
        ratio = simulated / predicted
        assert np.all((ratio > 0.67) & (ratio < 1.5)), ratio


# ---------------------------------------------------------------------- estimators from designs
def test_estimators_run_the_step_their_gains_were_designed_for(pendulum):
    case, _, sensors, design = pendulum
    robot = case.robot
    assert make_estimator("observer", robot, gains=design).method == "exponential"
    auto = make_estimator("observer", robot, gains="auto", sensors=sensors)
    assert auto.method == "exponential"
    assert auto.observer.gains.describe() == design.gains.describe()  # same seed, same design
    ab2 = make_estimator("observer", robot, gains="auto", sensors=sensors, method="ab2")
    assert ab2.method == "ab2"
    assert ab2.observer.gains.describe() == design_gains(robot, sensors).gains.describe()
    with pytest.raises(ArgumentError, match="designed for method 'exponential'"):
        make_estimator("observer", robot, gains=design, method="ab2")
    with pytest.raises(ArgumentError, match="gains 'auto' are designed for a method"):
        make_estimator("observer", robot, gains="auto", sensors=sensors, method="rk4")
    assert "exponential step" in design.report()


def test_on_the_puma_the_step_linearises_at_the_old_sample():
    # Exponential Rosenbrock-Euler: ξ1 = ξ0 + s(h), where s solves the linear equation
    # s' = J0 s + g0 + (τ / h) Δg, s(0) = 0, with J0 the ξ-Jacobian of (10) at the OLD sample
    # (t0, ξ0, y(t0), u0), g0 the right-hand side there and Δg its change to the new readings.
    # That linear equation is solved here by solve_ivp instead of φ-functions. The readings move
    # fast (0.05 rad over a 10 ms period, all joints, from a configuration away from zero), so
    # a Jacobian taken at the new sample differs from J0 by far more than the tolerance below:
    # 1e-9 of the step, solve_ivp at rtol 1e-12 against two rounding-level matrix exponentials.
    from scipy.integrate import solve_ivp

    robot = flexobs.models.puma560()
    streaming = StreamingObserver(robot, flexobs.ObserverGains.example2(1), method="exponential")
    observer = streaming.observer
    rng = np.random.default_rng(11)
    n = robot.nv
    h = 0.01
    y1_0, y2_0 = rng.uniform(-0.6, 0.6, size=n), rng.uniform(-0.6, 0.6, size=n)
    y1_1, y2_1 = y1_0 + 0.05, y2_0 + 0.05
    u = rng.normal(scale=2.0, size=n)
    x_hat0 = np.vstack([y1_0, rng.normal(size=n), y2_0, rng.normal(size=n)])
    streaming.reset(0.0, y1_0, y2_0, x_hat0, u)
    estimate = streaming.update(h, y1_1, y2_1, u)
    xi0 = observer.initial_state(0.0, x_hat0, y1_0, y2_0)
    g0 = observer.derivative(0.0, xi0, y1_0, y2_0, u)
    delta_g = observer.derivative(h, xi0, y1_1, y2_1, u) - g0
    J0 = observer.derivative_jacobian(0.0, xi0, y1_0, y2_0, u)[:, : 4 * n]
    solution = solve_ivp(lambda tau, s: J0 @ s + g0 + (tau / h) * delta_g, (0.0, h),
                         np.zeros(4 * n), method="Radau", rtol=1e-12, atol=1e-14)  # fmt: skip
    xi1 = xi0 + solution.y[:, -1]
    expected = observer.estimate(h, xi1, y1_1, y2_1).reshape(4, n)
    got = np.vstack([estimate.q1, estimate.dq1, estimate.q2, estimate.dq2])
    scale = np.abs(solution.y[:, -1]).max()
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9 * scale)
