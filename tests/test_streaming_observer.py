"""The paper's observer on sampled measurements: order, ramp exactness, stability bound, samples."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg import expm

import flexobs
from flexobs.errors import EstimationError, SampleError
from flexobs.estimators.discrete import (
    SamplePeriodWarning,
    StreamingObserver,
    max_sample_period,
)
from flexobs.paper.examples import example1_setup, example2_setup


def gantry() -> flexobs.ElasticRobot:
    """A 3-DOF Cartesian gantry without gravity: constant B1, no Coriolis, so (10) is linear
    and a motion at constant velocity with no spring deflection is an exact plant trajectory.
    Full (non-diagonal) K and distinct rotor inertias, the general case the docs promise."""
    model = pin.Model()
    parent = 0
    for index, (joint, mass) in enumerate(
        ((pin.JointModelPX(), 3.0), (pin.JointModelPY(), 2.0), (pin.JointModelPZ(), 1.0))
    ):
        parent = model.addJoint(parent, joint, pin.SE3.Identity(), f"axis{index}")
        inertia = pin.Inertia(mass, np.zeros(3), np.diag([0.01, 0.02, 0.03]))
        model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
    model.gravity.setZero()
    K = np.array([[400.0, 50.0, 0.0], [50.0, 300.0, 20.0], [0.0, 20.0, 200.0]])
    return flexobs.ElasticRobot(model, K, [0.5, 1.0, 2.0])


GANTRY_GAINS = flexobs.ObserverGains(
    k1=100.0,
    k2=10.0,
    P1=[[3.0, 1.0, 0.0], [1.0, 2.0, 0.5], [0.0, 0.5, 1.0]],
    H11=2.0,
    H31=0.1,
    H32=[1.0, 2.0, 3.0],
)


# ---------------------------------------------------------------------- against continuous time
@pytest.fixture(scope="module", params=["example1", "example2"])
def continuous_run(request):
    """A closed-loop run of an example with its continuous-time observer, densely sampled."""
    if request.param == "example1":
        robot, observer, controller, x0, x_hat0 = example1_setup(1.0)
    else:
        robot, observer, controller, x0, x_hat0 = example2_setup(1)
    result = flexobs.simulate(
        observer, controller, 1.5, x0, x_hat0, plant=robot, sample_time=0.25e-3,
        rtol=1e-11, atol=1e-12,
    )  # fmt: skip
    reference = result.reference
    truth_estimate = result.x_hat.copy()  # the continuous observer's estimate, made absolute
    truth_estimate[:, 0] += reference[:, 0]
    truth_estimate[:, 1] += reference[:, 1]
    q1 = result.x[:, 0] + reference[:, 0]
    return observer, x_hat0, result.t, q1, result.x[:, 2], result.u, truth_estimate


def _errors(continuous_run, method, strides, jitter=None):
    observer, x_hat0, t, q1, q2, u, continuous = continuous_run
    errors = []
    for stride in strides:
        index = np.arange(0, t.size, stride)
        if jitter is not None:  # a fixed pattern of uneven periods, scaled with the period
            index = index[: index.size - 1]
            index[1:] += (jitter[: index.size - 1] * stride).astype(int)
        streaming = StreamingObserver.from_observer(
            observer, method=method, torque_hold="first-order"
        )
        estimate = streaming.run(t[index], q1[index], q2[index], u[index], x_hat0=x_hat0)
        error = estimate - continuous[index]
        errors.append([np.abs(error[:, 1]).max(), np.abs(error[:, 3]).max()])
    return np.array(errors)


@pytest.mark.parametrize("method", ["ab2", "rk4", "exponential"])
def test_streaming_observer_converges_to_the_continuous_one_at_second_order(continuous_run, method):
    # Periods 4, 2, 1, 0.5 ms. The controller's torque is a continuous signal here, so the
    # first-order torque hold is the faithful one. Both methods are second order: the
    # measurements are known only at the samples and interpolated linearly (RK4 with a much
    # smaller constant). Halving the period must divide the error by 4 (3.5-4.5 allows for
    # the higher-order terms still visible at 4 ms; a first-order scheme gives 2).
    errors = _errors(continuous_run, method, (16, 8, 4, 2))
    ratios = errors[:-1] / errors[1:]
    assert np.all((ratios > 3.5) & (ratios < 4.5)), (errors, ratios)


def test_exponential_step_is_more_accurate_than_ab2_at_1ms(continuous_run):
    # Largest velocity errors at 1 ms against the continuous observer, measured: Example 1
    # link 3.2e-5 (AB2 2.5e-3), motor 2.0e-4 (9.8e-4); Example 2 link 5.3e-4 (3.6e-3), motor
    # 1.3e-4 (6.2e-4): 4.6 to 77 times smaller. Asked: 3 times smaller on both velocities.
    exponential = _errors(continuous_run, "exponential", (4,))[0]
    ab2 = _errors(continuous_run, "ab2", (4,))[0]
    assert np.all(exponential < ab2 / 3), (exponential, ab2)


def test_uneven_sample_periods_keep_second_order(continuous_run):
    # Each sample shifted by 0 or h/2 at random (h = 2, 1, 0.5 ms), so periods are h/2, h or
    # 3h/2 in a fixed pattern: the variable-step Adams-Bashforth weights must use the ratio of
    # successive periods, else the order drops to one (ratio 2).
    jitter = np.random.default_rng(3).integers(0, 2, size=10_000) / 2.0
    errors = _errors(continuous_run, "ab2", (8, 4, 2), jitter=jitter)
    ratios = errors[:-1] / errors[1:]
    assert np.all((ratios > 3.3) & (ratios < 4.7)), (errors, ratios)


def test_zero_order_torque_hold_is_first_order_on_a_continuous_torque(continuous_run):
    # With a continuous torque held over each period the motor velocity error is O(h): the
    # hold is right for a digital controller's torque, not for this signal.
    observer, x_hat0, t, q1, q2, u, continuous = continuous_run
    errors = []
    for stride in (8, 4, 2):
        index = np.arange(0, t.size, stride)
        streaming = StreamingObserver.from_observer(observer)
        estimate = streaming.run(t[index], q1[index], q2[index], u[index], x_hat0=x_hat0)
        errors.append(np.abs(estimate[:, 3] - continuous[index, 3]).max())
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 1.7) & (ratios < 2.6)), (errors, ratios)


# ---------------------------------------------------------------------- no feedthrough bias
def _ramp(n, samples, period):
    velocity = np.linspace(0.3, 0.9, n)
    t = period * np.arange(samples)
    positions = t[:, None] * velocity
    return velocity, t, positions


@pytest.mark.parametrize("method", ["ab2", "rk4", "exponential"])
def test_ramp_of_constant_velocity_is_estimated_without_bias(method):
    robot = gantry()
    velocity, t, positions = _ramp(3, 3000, 1e-3)
    streaming = StreamingObserver(robot, GANTRY_GAINS, method=method)
    # Started at rest, away from the truth: after the transient (slowest mode ~1 s⁻¹ for
    # these gains, 3 s) only rounding may remain.
    estimate = streaming.run(t, positions, positions, np.zeros_like(positions))
    # Started on the truth: exact from the first sample (the first step is Euler, exact here).
    exact = StreamingObserver(robot, GANTRY_GAINS, method=method).run(
        t, positions, positions, np.zeros_like(positions),
        x_hat0=np.vstack([np.zeros(3), velocity, np.zeros(3), velocity]),
    )  # fmt: skip
    # Rounding: positions up to 3 m with k1 = 100 amplifying e1 gives ~1e-12.
    np.testing.assert_allclose(exact[:, 1], np.broadcast_to(velocity, (3000, 3)), atol=1e-10)
    np.testing.assert_allclose(exact[:, 3], np.broadcast_to(velocity, (3000, 3)), atol=1e-10)
    transient = np.abs(estimate[-1, 1] - velocity).max()
    assert transient < 5e-2 * np.exp(-1.0 * 3.0) * 20  # decayed with the slowest mode


def test_holding_the_measurements_would_bias_the_link_velocity_by_k1_h_over_2():
    # The scheme the streaming observer avoids: (10) integrated exactly with y1, y2 held over
    # each period. The gantry's observer is linear (ξ' = A ξ + B y), so that is ξ_{k+1} =
    # Φ ξ_k + Γ y_k with Φ = exp(A h). On the ramp it settles at a bias near k1 h q1' / 2.
    robot = gantry()
    n, period = 3, 1e-3
    velocity, t, positions = _ramp(n, 4000, period)
    observer = flexobs.Observer(robot, GANTRY_GAINS, flexobs.ConstantReference(np.zeros(n)))
    xi0 = observer.initial_state(0.0, np.vstack([np.zeros(n), velocity, np.zeros(n), velocity]),
                                 np.zeros(n), np.zeros(n))  # fmt: skip
    jacobian = observer.derivative_jacobian(0.0, xi0, np.zeros(n), np.zeros(n), np.zeros(n))
    A, B = jacobian[:, : 4 * n], jacobian[:, 4 * n : 6 * n]
    augmented = np.zeros((6 * n, 6 * n))
    augmented[: 4 * n, : 4 * n] = A * period
    augmented[: 4 * n, 4 * n :] = B * period
    transition = expm(augmented)
    Phi, Gamma = transition[: 4 * n, : 4 * n], transition[: 4 * n, 4 * n :]
    xi = xi0
    for k in range(t.size - 1):
        xi = Phi @ xi + Gamma @ np.concatenate([positions[k], positions[k]])
    held = observer.estimate_unchecked(t[-1], xi, positions[-1], positions[-1], np.empty(4 * n))
    bias = held[n : 2 * n] - velocity
    np.testing.assert_allclose(bias, 100.0 * period / 2 * velocity, rtol=0.25)
    streaming = StreamingObserver(robot, GANTRY_GAINS).run(
        t, positions, positions, np.zeros_like(positions), x_hat0=np.vstack(
            [np.zeros(n), velocity, np.zeros(n), velocity]),
    )  # fmt: skip
    assert np.abs(streaming[-1, 1] - velocity).max() < 1e-6 * np.abs(bias).min()


# ---------------------------------------------------------------------- stability bound
def _companion_radius(method, A, h):
    """Spectral radius of the discretised linear observer, built independently of the code."""
    size = A.shape[0]
    if method == "rk4":
        Z = A * h
        step = np.eye(size) + Z @ (np.eye(size) + Z @ (np.eye(size) / 2 + Z @ (
            np.eye(size) / 6 + Z / 24)))  # fmt: skip
        return np.abs(np.linalg.eigvals(step)).max()
    companion = np.block([[np.eye(size) + 1.5 * h * A, -0.5 * h * A],
                          [np.eye(size), np.zeros((size, size))]])  # fmt: skip
    return np.abs(np.linalg.eigvals(companion)).max()


@pytest.mark.parametrize("method", ["ab2", "rk4"])
def test_max_sample_period_is_the_edge_of_stability(method):
    robot = gantry()
    observer = flexobs.Observer(robot, GANTRY_GAINS, flexobs.ConstantReference(np.zeros(3)))
    bound = max_sample_period(observer, method=method)
    xi = observer.initial_state(0.0, None, np.zeros(3), np.zeros(3))
    A = observer.derivative_jacobian(0.0, xi, np.zeros(3), np.zeros(3), np.zeros(3))[:, :12]
    # Just inside and just outside: the radius crosses 1 at the bound (1 % either side).
    assert _companion_radius(method, A, 0.99 * bound) <= 1.0 + 1e-12
    assert _companion_radius(method, A, 1.01 * bound) > 1.0


def test_above_the_bound_the_estimate_diverges_and_the_observer_warns_once():
    robot = gantry()
    streaming = StreamingObserver(robot, GANTRY_GAINS)
    bound = streaming.max_period
    zeros = np.zeros(3)
    streaming.reset(0.0, zeros, zeros, x_hat0=np.full((4, 3), 0.01))
    with pytest.warns(SamplePeriodWarning, match="exceeds"):
        streaming.update(1.2 * bound, zeros, zeros, zeros)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", SamplePeriodWarning)  # no second warning
        sizes = []
        for k in range(2, 400):
            try:
                sizes.append(np.abs(streaming.update(1.2 * bound * k, zeros, zeros, zeros).x).max())
            except EstimationError:
                sizes.append(np.inf)
                break
    assert sizes[-1] > 1e3 * 0.01  # grew by three orders of magnitude or more
    calm = StreamingObserver(robot, GANTRY_GAINS)
    calm.reset(0.0, zeros, zeros, x_hat0=np.full((4, 3), 0.01))
    for k in range(1, 400):
        last = calm.update(0.8 * bound * k, zeros, zeros, zeros)
    assert np.abs(last.x).max() < 0.01


def test_max_sample_period_of_the_examples():
    # Measured values, kept in the module docstring and the README: a change here is a change
    # of the discretisation or of the stability computation.
    _, observer1, *_ = example1_setup(1.0)
    _, observer2, *_ = example2_setup(1)
    assert max_sample_period(observer1) == pytest.approx(10.0e-3, rel=0.01)
    assert max_sample_period(observer2) == pytest.approx(5.24e-3, rel=0.02)
    assert max_sample_period(observer2, method="rk4") == pytest.approx(17.5e-3, rel=0.02)


# ---------------------------------------------------------------------- samples
def test_reset_without_x_hat0_starts_from_the_measurements():
    robot = gantry()
    y1, y2 = np.array([0.1, -0.2, 0.3]), np.array([0.15, -0.25, 0.35])
    estimate = StreamingObserver(robot, GANTRY_GAINS).reset(2.0, y1, y2)
    assert estimate.t == 2.0
    # (9) evaluated on ξ(t0): exact up to the rounding of ξ2 = -k1 e1 + ... (k1 = 100).
    np.testing.assert_allclose(estimate.q1, y1, atol=1e-14)
    np.testing.assert_allclose(estimate.q2, y2, atol=1e-14)
    np.testing.assert_allclose(estimate.dq1, 0.0, atol=1e-13)
    np.testing.assert_allclose(estimate.dq2, 0.0, atol=1e-13)


def test_estimates_are_absolute_whatever_the_reference():
    # The same measurements with qd = 0 and with the example's sigmoid reference: the absolute
    # estimates agree up to the discretisation error (the reference changes only the
    # coordinates in which (10) is integrated; ~1e-4 rad/s at 1 ms on this run).
    robot, observer, controller, x0, x_hat0 = example1_setup(1.0)
    result = flexobs.simulate(observer, controller, 1.0, x0, x_hat0, plant=robot,
                              sample_time=1e-3)  # fmt: skip
    q1 = result.x[:, 0] + result.reference[:, 0]
    with_reference = StreamingObserver.from_observer(observer, torque_hold="first-order").run(
        result.t, q1, result.x[:, 2], result.u, x_hat0=x_hat0)  # fmt: skip
    without = StreamingObserver(robot, observer.gains, torque_hold="first-order").run(
        result.t, q1, result.x[:, 2], result.u, x_hat0=x_hat0)  # fmt: skip
    np.testing.assert_allclose(with_reference, without, atol=5e-3)
    assert np.abs(with_reference[:, 1] - result.x_hat[:, 1] - result.reference[:, 1]).max() < 5e-3


def _twins(method="ab2"):
    robot = gantry()
    rng = np.random.default_rng(11)
    first, second = (StreamingObserver(robot, GANTRY_GAINS, method=method) for _ in range(2))
    samples = [(0.001 * k, rng.normal(size=3), rng.normal(size=3), rng.normal(size=3))
               for k in range(6)]  # fmt: skip
    for streaming in (first, second):
        streaming.reset(*samples[0][:3], u=samples[0][3])
        for sample in samples[1:4]:
            streaming.update(*sample)
    return first, second, samples


BAD_SAMPLES = {
    "nan link": (lambda s: (s[0], np.array([np.nan, 0, 0]), s[2], s[3]), "y1 is not finite"),
    "inf motor": (lambda s: (s[0], s[1], np.array([0, np.inf, 0]), s[3]), "y2 is not finite"),
    "nan torque": (lambda s: (s[0], s[1], s[2], np.array([0, 0, np.nan])), "u is not finite"),
    "short": (lambda s: (s[0], s[1][:2], s[2], s[3]), r"y1 has shape \(2,\)"),
    "same time": (lambda s: (0.003, s[1], s[2], s[3]), "is not after the previous"),
    "earlier": (lambda s: (0.001, s[1], s[2], s[3]), "is not after the previous"),
    "nan time": (lambda s: (float("nan"), s[1], s[2], s[3]), "t must be finite"),
    "text": (lambda s: (s[0], ["a", "b", "c"], s[2], s[3]), "y1 must be 3 numbers"),
}


@pytest.mark.parametrize("method", ["ab2", "rk4", "exponential"])
@pytest.mark.parametrize("case", sorted(BAD_SAMPLES))
def test_a_rejected_sample_leaves_the_state_exactly_as_it_was(method, case):
    first, second, samples = _twins(method)
    make, message = BAD_SAMPLES[case]
    with pytest.raises(SampleError, match=message):
        first.update(*make(samples[4]))
    assert first.t == second.t and first.samples == second.samples
    for sample in samples[4:]:
        np.testing.assert_array_equal(first.update(*sample).x, second.update(*sample).x)


@pytest.mark.parametrize("method", ["ab2", "exponential"])
def test_a_diverged_estimate_is_refused_and_the_state_kept(method):
    first, second, samples = _twins(method)
    huge = np.full(3, 1e200)  # finite, but the estimate overflows
    with pytest.raises(EstimationError, match="not finite"):
        first.update(samples[4][0], huge, huge, samples[4][3])
    for sample in samples[4:]:
        np.testing.assert_array_equal(first.update(*sample).x, second.update(*sample).x)


def test_update_before_reset_and_bad_options_are_refused():
    robot = gantry()
    with pytest.raises(SampleError, match="before reset"):
        StreamingObserver(robot, GANTRY_GAINS).update(0.0, np.zeros(3), np.zeros(3), np.zeros(3))
    with pytest.raises(flexobs.ArgumentError, match="method must be one of"):
        StreamingObserver(robot, GANTRY_GAINS, method="euler")
    with pytest.raises(flexobs.ArgumentError, match="torque_hold must be one of"):
        StreamingObserver(robot, GANTRY_GAINS, torque_hold="cubic")
    with pytest.raises(flexobs.ArgumentTypeError, match="robot must be an ElasticRobot"):
        StreamingObserver("puma560", GANTRY_GAINS)
