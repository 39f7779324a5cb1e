"""Tests of the model-free baselines: finite differences with a low-pass, the high-gain observer."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

import flexobs
from flexobs.errors import (
    ArgumentError,
    ArgumentTypeError,
    EstimationError,
    SampleError,
    ShapeError,
)
from flexobs.estimators.baselines import FiniteDifference, HighGainObserver


def _times(rng, count, period=1e-3, spread=0.5, t0=0.3):
    """Sample times with periods drawn uniformly in period * [1 - spread, 1 + spread] [s]."""
    periods = period * rng.uniform(1.0 - spread, 1.0 + spread, count - 1)
    return t0 + np.concatenate([[0.0], np.cumsum(periods)])


def _ramp(t, offset, slope):
    """Positions offset + slope (t - t0), shape (N, n)."""
    return offset + np.outer(t - t[0], slope)


# ---------------------------------------------------------------------- finite differences
def test_fd_step_response_at_varying_period_is_the_analytic_first_order_response():
    rng = np.random.default_rng(0)
    t = _times(rng, 400, spread=0.8)
    slope1, slope2 = np.array([0.7, -1.3, 2.1]), np.array([-0.4, 0.9, 3.0])
    cutoff, motor_cutoff = np.array([5.0, 20.0, 60.0]), np.array([2.0, 15.0, 40.0])
    y1 = _ramp(t, np.array([0.1, -0.2, 0.3]), slope1)
    y2 = _ramp(t, np.array([0.2, 0.1, -0.3]), slope2)
    estimator = FiniteDifference(3, cutoff=cutoff, motor_cutoff=motor_cutoff)
    x = estimator.run(t, y1, y2, np.zeros_like(y1))
    # On a ramp the raw difference is the slope from the first difference on: a step at t0,
    # whose filtered response is the continuous one at any sequence of periods.
    elapsed = (t - t[0])[:, None]
    expected1 = slope1 * -np.expm1(-2 * math.pi * cutoff * elapsed)
    expected2 = slope2 * -np.expm1(-2 * math.pi * motor_cutoff * elapsed)
    # 1e-10: the positions' rounding (1e-16) over periods of 2e-4 s, summed over 400 samples
    np.testing.assert_allclose(x[:, 1], expected1, rtol=0, atol=1e-10)
    np.testing.assert_allclose(x[:, 3], expected2, rtol=0, atol=1e-10)
    np.testing.assert_array_equal(x[:, 0], y1)  # positions are the measurements
    np.testing.assert_array_equal(x[:, 2], y2)


def test_fd_is_exact_on_a_ramp_once_the_filter_has_settled():
    rng = np.random.default_rng(1)
    t = _times(rng, 1200)
    slope = np.array([1.5, -0.25])
    y1 = _ramp(t, np.array([0.5, 1.0]), slope)
    x = FiniteDifference(2, cutoff=[10.0, 30.0]).run(t, y1, 2 * y1, np.zeros_like(y1))
    settled = t - t[0] > 0.8  # exp(-2π 10 Hz 0.8 s) = 1e-22: the transient is gone
    # 1e-11: differences of positions near 1 rounded at 1e-16, over periods >= 5e-4 s
    np.testing.assert_allclose(
        x[settled, 1], np.broadcast_to(slope, x[settled, 1].shape), atol=1e-11
    )
    np.testing.assert_allclose(
        x[settled, 3], np.broadcast_to(2 * slope, x[settled, 3].shape), atol=1e-11
    )


def test_fd_without_cutoff_gives_the_raw_differences():
    rng = np.random.default_rng(2)
    t = _times(rng, 50, spread=0.9)
    y1, y2 = rng.standard_normal((50, 4)), rng.standard_normal((50, 4))
    x = FiniteDifference(4, cutoff=None).run(t, y1, y2, np.zeros_like(y1))
    raw1 = np.diff(y1, axis=0) / np.diff(t)[:, None]
    raw2 = np.diff(y2, axis=0) / np.diff(t)[:, None]
    # v + 1 · (raw - v) rounds at the size of the previous v (up to 4e3 rad/s here)
    np.testing.assert_allclose(x[1:, 1], raw1, rtol=0, atol=1e-15 * np.abs(raw1).max())
    np.testing.assert_allclose(x[1:, 3], raw2, rtol=0, atol=1e-15 * np.abs(raw2).max())
    np.testing.assert_array_equal(x[0, [1, 3]], 0.0)


def test_fd_motor_cutoff_inf_leaves_the_motor_unfiltered_and_defaults_to_cutoff():
    rng = np.random.default_rng(3)
    t = _times(rng, 30)
    y1, y2 = rng.standard_normal((30, 2)), rng.standard_normal((30, 2))
    mixed = FiniteDifference(2, cutoff=20.0, motor_cutoff=math.inf).run(t, y1, y2, 0 * y1)
    raw = FiniteDifference(2, cutoff=None).run(t, y1, y2, 0 * y1)
    filtered = FiniteDifference(2, cutoff=20.0).run(t, y1, y2, 0 * y1)
    np.testing.assert_array_equal(mixed[:, 3], raw[:, 3])
    np.testing.assert_array_equal(mixed[:, 1], filtered[:, 1])
    swapped = FiniteDifference(2, cutoff=20.0).run(t, y2, y1, 0 * y1)
    np.testing.assert_array_equal(filtered[:, 3], swapped[:, 1])  # motor_cutoff = cutoff
    assert FiniteDifference(2, 20.0, math.inf).describe() == {
        "estimator": "finite-difference",
        "cutoff": [20.0, 20.0],
        "motor_cutoff": [None, None],
    }


def test_fd_starts_from_x_hat0_velocities_and_the_measured_positions():
    estimator = FiniteDifference(2, cutoff=None)
    x_hat0 = np.array([[9.0, 9.0], [1.0, 2.0], [9.0, 9.0], [3.0, 4.0]])
    first = estimator.reset(0.0, [0.1, 0.2], [0.3, 0.4], x_hat0=x_hat0)
    np.testing.assert_array_equal(first.x, [[0.1, 0.2], [1.0, 2.0], [0.3, 0.4], [3.0, 4.0]])
    filtered = FiniteDifference(2, cutoff=10.0)
    filtered.reset(0.0, [0.0, 0.0], [0.0, 0.0], x_hat0=x_hat0)
    second = filtered.update(1e-3, np.zeros(2), np.zeros(2), np.zeros(2))
    decay = math.exp(-2 * math.pi * 10.0 * 1e-3)  # raw = 0: the start decays by one period
    np.testing.assert_allclose(second.dq1, [decay, 2 * decay], rtol=1e-14)


# ---------------------------------------------------------------------- high-gain observer
def _reference_foh(omega, t, y, x0, v0):
    """High-gain observer discretised by expm of the augmented (x̂, v̂, w, r) system, w' = r.

    Independent of the estimator's error coordinates; one observer, y of shape (N,).
    """
    A = np.zeros((4, 4))
    A[0, :3] = [-2 * omega, 1.0, 2 * omega]
    A[1, [0, 2]] = [-(omega**2), omega**2]
    A[2, 3] = 1.0
    x, v = x0, v0
    out = [(x, v)]
    for k in range(1, len(t)):
        h = t[k] - t[k - 1]
        E = scipy.linalg.expm(A * h)
        state = E @ np.array([x, v, y[k - 1], (y[k] - y[k - 1]) / h])
        x, v = state[0], state[1]
        out.append((x, v))
    return np.array(out)


def _zoh(omega, t, y, x0, v0):
    """The same observer with y held at y_{k-1} over each period (zero-order hold)."""
    A = np.array([[-2 * omega, 1.0, 2 * omega], [-(omega**2), 0.0, omega**2], [0.0, 0.0, 0.0]])
    x, v = x0, v0
    out = [(x, v)]
    for k in range(1, len(t)):
        state = scipy.linalg.expm(A * (t[k] - t[k - 1])) @ np.array([x, v, y[k - 1]])
        x, v = state[0], state[1]
        out.append((x, v))
    return np.array(out)


def test_high_gain_is_exact_on_a_ramp_where_a_zero_order_hold_lags():
    rng = np.random.default_rng(4)
    t = _times(rng, 1000, spread=0.6)
    slope1, slope2 = np.array([1.2, -0.7, 0.3]), np.array([-2.0, 0.5, 1.1])
    y1 = _ramp(t, np.array([0.4, -0.1, 0.2]), slope1)
    y2 = _ramp(t, np.array([-0.3, 0.6, 0.0]), slope2)
    bandwidth, motor_bandwidth = np.array([60.0, 100.0, 150.0]), np.array([80.0, 120.0, 200.0])
    estimator = HighGainObserver(3, bandwidth=bandwidth, motor_bandwidth=motor_bandwidth)
    x = estimator.run(t, y1, y2, np.zeros_like(y1))
    settled = t - t[0] > 0.7  # exp(-60 rad/s · 0.7 s) (1 + 42) = 3e-17: transient gone
    # 1e-11: the slope (y_k - y_{k-1}) / h of positions rounded at 1e-16, h >= 4e-4 s
    np.testing.assert_allclose(
        x[settled, 1], np.broadcast_to(slope1, (settled.sum(), 3)), atol=1e-11
    )
    np.testing.assert_allclose(
        x[settled, 3], np.broadcast_to(slope2, (settled.sum(), 3)), atol=1e-11
    )
    np.testing.assert_allclose(x[settled, 0], y1[settled], atol=1e-12)  # no position lag
    np.testing.assert_allclose(x[settled, 2], y2[settled], atol=1e-12)
    # The same tolerances would fail for a zero-order hold: it lags by about r h / 2.
    held = _zoh(bandwidth[0], t, y1[:, 0], y1[0, 0], 0.0)
    assert np.max(np.abs(held[settled, 0] - y1[settled, 0])) > 1e-4
    assert np.max(np.abs(held[settled, 1] - slope1[0])) > 1e-3


def test_high_gain_at_varying_periods_equals_an_independent_first_order_hold_discretisation():
    rng = np.random.default_rng(5)
    t = _times(rng, 300, spread=0.9)
    t[100:140] = t[99] + 2e-3 * np.arange(1, 41)  # a run of equal periods (the cached case)
    t[140:] = t[139] + np.cumsum(rng.uniform(1e-4, 3e-3, 160))
    y1 = np.sin(np.outer(t, [3.0, 7.0])) + 0.01 * rng.standard_normal((300, 2))
    y2 = np.cos(np.outer(t, [5.0, 2.0]))
    x_hat0 = np.array([[0.1, -0.2], [1.0, -1.0], [0.9, 1.1], [0.5, 0.0]])
    estimator = HighGainObserver(2, bandwidth=[40.0, 90.0], motor_bandwidth=[70.0, 25.0])
    x = estimator.run(t, y1, y2, np.zeros_like(y1), x_hat0=x_hat0)
    for j, (omega1, omega2) in enumerate([(40.0, 70.0), (90.0, 25.0)]):
        link = _reference_foh(omega1, t, y1[:, j], x_hat0[0, j], x_hat0[1, j])
        motor = _reference_foh(omega2, t, y2[:, j], x_hat0[2, j], x_hat0[3, j])
        # 1e-11 relative to the velocities' size: two exact discretisations in rounding
        np.testing.assert_allclose(x[:, 0, j], link[:, 0], atol=1e-11)
        np.testing.assert_allclose(x[:, 1, j], link[:, 1], atol=1e-11 * omega1)
        np.testing.assert_allclose(x[:, 2, j], motor[:, 0], atol=1e-11)
        np.testing.assert_allclose(x[:, 3, j], motor[:, 1], atol=1e-11 * omega2)


def test_high_gain_agrees_with_the_continuous_observer_on_a_sine_error_falling_as_h_squared():
    omega = np.array([50.0, 120.0])
    frequency = np.array([1.5, 4.0])  # [Hz]
    t_final = 0.6

    def signal(t):
        return np.sin(2 * math.pi * frequency * t)

    def rhs(t, z):
        x, v = z[:2], z[2:]
        error = signal(t) - x
        return np.concatenate([v + 2 * omega * error, omega**2 * error])

    continuous = solve_ivp(
        rhs, (0.0, t_final), np.zeros(4), method="DOP853", rtol=1e-12, atol=1e-13
    )
    errors = []
    for period in (2e-3, 1e-3, 5e-4):
        t = np.linspace(0.0, t_final, round(t_final / period) + 1)
        y = signal(t[:, None])
        x = HighGainObserver(2, bandwidth=omega).run(t, y, y, np.zeros_like(y))
        final = np.concatenate([x[-1, 0], x[-1, 1]])
        errors.append(np.max(np.abs(final - continuous.y[:, -1])))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    # Linear interpolation of the sine errs by O(h²): halving h divides the error by about 4
    assert np.all((ratios > 3.5) & (ratios < 4.5)), (errors, ratios)
    # The interpolant errs by -h² y''/12 on average over a period, which the observer passes
    # to the velocity as its derivative: at most h² |y'''| / 12 (1.3e-3 rad/s at 1 kHz, 4 Hz)
    assert errors[1] < 1e-3**2 * np.max(2 * math.pi * frequency) ** 3 / 12


# ---------------------------------------------------------------------- both: the interface
@pytest.mark.parametrize(
    "make",
    [
        lambda robot: FiniteDifference(robot, cutoff=[10.0, 20.0, 30.0, 40.0, 50.0, 60.0]),
        lambda robot: HighGainObserver(robot, bandwidth=80.0, motor_bandwidth=150.0),
    ],
    ids=["finite-difference", "high-gain"],
)
def test_a_rejected_sample_leaves_the_state_exactly_as_it_was(make):
    robot = flexobs.models.load("puma560")
    rng = np.random.default_rng(6)
    estimator, twin = make(robot), make(robot)
    assert estimator.joint_names == robot.joint_names
    y = rng.standard_normal((4, 6))
    for e in (estimator, twin):
        e.reset(0.0, y[0], y[1])
        e.update(1e-3, y[1], y[2], y[3])
    bad = y[2].copy()
    bad[3] = math.nan
    rejected = [
        (2e-3, bad, y[3], y[0], "y1 is not finite for joint\\(s\\) joint4"),
        (2e-3, y[2], y[3][:5], y[0], "y2 has shape \\(5,\\), expected \\(6,\\)"),
        (1e-3, y[2], y[3], y[0], "is not after the previous"),
        (0.5e-3, y[2], y[3], y[0], "is not after the previous"),
        (math.nan, y[2], y[3], y[0], "t must be finite"),
        (2e-3, y[2], y[3], bad, "u is not finite"),
    ]
    for t, y1, y2, u, message in rejected:
        with pytest.raises(SampleError, match=message):
            estimator.update(t, y1, y2, u)
    assert estimator.t == 1e-3 and estimator.samples == 2
    for k in range(3):
        t = 2.5e-3 + k * 1.3e-3  # a new period too, not the cached one
        np.testing.assert_array_equal(
            estimator.update(t, y[k], y[k + 1], y[0]).x, twin.update(t, y[k], y[k + 1], y[0]).x
        )


@pytest.mark.parametrize("cls", [FiniteDifference, HighGainObserver])
def test_constructor_checks_its_arguments(cls):
    assert cls(3).n == 3 and cls(3).joint_names == ("joint1", "joint2", "joint3")
    with pytest.raises(
        ArgumentError, match="robot_or_n must be a positive number of joints, got 0"
    ):
        cls(0)
    for bad in (True, 2.0, "3", None):
        with pytest.raises(
            ArgumentTypeError, match="robot_or_n must be an ElasticRobot or a positive int"
        ):
            cls(bad)
    setting = "cutoff" if cls is FiniteDifference else "bandwidth"
    with pytest.raises(ArgumentError, match=f"{setting} must be positive .*got -1.0"):
        cls(2, -1.0)
    with pytest.raises(ArgumentError, match=f"{setting} must be positive .*got \\[1.0, 0.0\\]"):
        cls(2, [1.0, 0.0])
    with pytest.raises(
        ShapeError, match=f"{setting} has shape \\(3,\\), expected \\(\\) or \\(2,\\)"
    ):
        cls(2, [1.0, 2.0, 3.0])
    with pytest.raises(ArgumentTypeError, match=f"{setting} must be a number or 2 numbers"):
        cls(2, "fast")
    with pytest.raises(ArgumentError, match=f"motor_{setting} must be positive"):
        cls(2, 1.0, math.nan)
    if cls is HighGainObserver:
        with pytest.raises(ArgumentError, match="bandwidth must be positive and finite"):
            cls(2, math.inf)


def test_high_gain_describe_and_x_hat0_start():
    estimator = HighGainObserver(2, bandwidth=[10.0, 20.0])
    assert estimator.name == "high-gain"
    assert estimator.describe() == {
        "estimator": "high-gain",
        "bandwidth": [10.0, 20.0],
        "motor_bandwidth": [10.0, 20.0],
    }
    x_hat0 = np.arange(8.0).reshape(4, 2)
    np.testing.assert_array_equal(estimator.reset(0.0, [5.0, 5.0], [6.0, 6.0], x_hat0).x, x_hat0)
    np.testing.assert_array_equal(
        estimator.reset(0.0, [5.0, 5.0], [6.0, 6.0]).x, [[5, 5], [0, 0], [6, 6], [0, 0]]
    )


@pytest.mark.filterwarnings("ignore:overflow:RuntimeWarning", "ignore:invalid:RuntimeWarning")
@pytest.mark.parametrize("cls", [FiniteDifference, HighGainObserver])
def test_an_estimate_that_overflows_raises_and_keeps_the_state(cls):
    estimator, twin = cls(2), cls(2)
    for e in (estimator, twin):
        e.reset(0.0, [0.1, 0.2], [0.3, 0.4])
        e.update(1e-3, [0.2, 0.1], [0.3, 0.5], [0.0, 0.0])
    huge = np.array([1e307, 0.0])  # finite, but its difference over 1 ms is not
    with pytest.raises(EstimationError, match=f"{cls.name}: the estimate at t = 0.002 s"):
        estimator.update(2e-3, huge, huge, np.zeros(2))
    for t in (2e-3, 3.5e-3):
        np.testing.assert_array_equal(
            estimator.update(t, [0.3, 0.1], [0.2, 0.6], np.zeros(2)).x,
            twin.update(t, [0.3, 0.1], [0.2, 0.6], np.zeros(2)).x,
        )
