"""Reference trajectories: values and derivatives against independent computations."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from flexobs import (
    ArgumentError,
    ArgumentTypeError,
    CallableReference,
    ConstantReference,
    SampledReference,
    ShapeError,
    SigmoidReference,
)

times = st.floats(min_value=-20.0, max_value=20.0, allow_nan=False)


@given(times)
def test_sigmoid_is_the_papers_function_with_exact_derivatives(t):
    reference = SigmoidReference([0.0, 1.0, -2.0], offset=[0.5, 0.0, 1.0])
    values = reference.evaluate(t).copy()
    e = np.exp(-abs(t))
    # 1 - 2/(1 + e^t), written in a form that does not overflow for large |t|
    paper = np.sign(t) * (1.0 - e) / (1.0 + e) if t != 0 else 0.0
    expected = np.array([0.5, 0.0, 1.0]) + np.array([0.0, 1.0, -2.0]) * paper
    # tanh(t/2) and the paper's expression agree to rounding (a few ulp of values ≤ 3)
    np.testing.assert_allclose(values[0], expected, rtol=0, atol=1e-15)
    # derivatives against central differences of the value; h = 1e-5 gives a truncation
    # error h²/6 |qd'''| ≲ 4e-11 and a rounding error eps/h ≈ 2e-11
    step = 1e-5
    plus = reference.evaluate_into(t + step, np.empty((3, 3)))
    minus = reference.evaluate_into(t - step, np.empty((3, 3)))
    np.testing.assert_allclose(values[1], (plus[0] - minus[0]) / (2 * step), atol=1e-9)
    np.testing.assert_allclose(values[2], (plus[1] - minus[1]) / (2 * step), atol=1e-9)


def test_sigmoid_starts_at_rest_value_with_half_velocity():
    values = SigmoidReference([1.0]).evaluate(0.0)
    np.testing.assert_array_equal(values[:, 0], [0.0, 0.5, 0.0])


def test_cache_and_uncached_evaluation_agree():
    reference = SigmoidReference([1.0, 2.0])
    first = reference.evaluate(0.3).copy()
    reference.evaluate_into(1.7, np.empty((3, 2)))  # must not disturb the cached instant
    np.testing.assert_array_equal(reference.evaluate(0.3), first)
    many = reference.evaluate_many(np.array([0.3, 1.7]))
    np.testing.assert_array_equal(many[0], first)
    np.testing.assert_array_equal(many[1], reference.evaluate(1.7))


def test_sampled_reference_interpolates_smooth_samples():
    t = np.linspace(0.0, 4.0, 401)
    q = np.column_stack([np.sin(t), np.cos(2 * t)])
    reference = SampledReference(t, q)
    probe = np.linspace(0.5, 3.5, 37)  # interior, away from the end conditions of the spline
    values = reference.evaluate_many(probe)
    exact = np.stack(
        [
            np.column_stack([np.sin(probe), np.cos(2 * probe)]),
            np.column_stack([np.cos(probe), -2 * np.sin(2 * probe)]),
            np.column_stack([-np.sin(probe), -4 * np.cos(2 * probe)]),
        ],
        axis=1,
    )
    # quintic spline with spacing h = 0.01: error O(h^6 f^(6)) for values, one power of h
    # less per derivative; 1e-9, 1e-7, 1e-5 leave margin over the measured 1e-12 .. 1e-8
    np.testing.assert_allclose(values[:, 0], exact[:, 0], atol=1e-9)
    np.testing.assert_allclose(values[:, 1], exact[:, 1], atol=1e-7)
    np.testing.assert_allclose(values[:, 2], exact[:, 2], atol=1e-5)


def test_sampled_reference_holds_its_ends():
    t = np.linspace(0.0, 1.0, 11)
    reference = SampledReference(t, t**2)
    after = reference.evaluate(2.0)
    np.testing.assert_allclose(after[:, 0], [1.0, 0.0, 0.0], atol=1e-12)
    before = reference.evaluate(-1.0)
    np.testing.assert_allclose(before[:, 0], [0.0, 0.0, 0.0], atol=1e-12)


def test_callable_and_constant_references():
    def circle(t):
        return np.array([[np.cos(t)], [-np.sin(t)], [-np.cos(t)]])

    reference = CallableReference(circle, 1)
    np.testing.assert_array_equal(reference.evaluate(0.4), circle(0.4))
    constant = ConstantReference([0.1, -0.2])
    np.testing.assert_array_equal(constant.evaluate(5.0), [[0.1, -0.2], [0, 0], [0, 0]])


@pytest.mark.parametrize(
    ("build", "error", "message"),
    [
        (lambda: SampledReference(np.arange(3.0), np.zeros(3)), ShapeError, "at least 6 samples"),
        (lambda: SampledReference(np.array([0, 1, 1, 2, 3, 4.0]), np.zeros(6)), ArgumentError,
         "increasing"),
        (lambda: SampledReference(np.arange(6.0), np.zeros((5, 2))), ShapeError,
         r"expected \(N,\)"),
        (lambda: SampledReference(np.arange(6.0), np.full(6, np.nan)), ArgumentError,
         "non-finite"),
        (lambda: CallableReference(lambda t: np.zeros(3), 2), ShapeError, r"expected \(3, 2\)"),
        (lambda: CallableReference(3.0, 2), ArgumentTypeError, "callable"),
        (lambda: SigmoidReference([1.0, np.inf]), ArgumentError, "non-finite"),
        (lambda: SigmoidReference([1.0, 2.0], offset=[0.0]), ShapeError, r"expected \(2,\)"),
    ],
)  # fmt: skip
def test_bad_references_are_refused(build, error, message):
    with pytest.raises(error, match=message):
        build()


# ---------------------------------------------------------------------------------- qd''', qd''''
def _difference_derivatives(reference, t, step):
    """Third and fourth derivatives from central differences of qd'' (the first three rows)."""
    n = reference.n
    values = {k: reference.evaluate_into(t + k * step, np.empty((3, n)))[2] for k in (-1, 0, 1)}
    third = (values[1] - values[-1]) / (2 * step)
    fourth = (values[1] - 2 * values[0] + values[-1]) / step**2
    return third, fourth


@given(st.floats(min_value=-8.0, max_value=8.0, allow_nan=False))
def test_sigmoid_third_and_fourth_derivatives(t):
    reference = SigmoidReference([0.0, 1.0, -2.0], offset=[0.5, 0.0, 1.0])
    derivatives = reference.evaluate_derivatives(t, np.empty((5, 3)))
    assert reference.exact_derivatives
    np.testing.assert_array_equal(derivatives[:3], reference.evaluate_into(t, np.empty((3, 3))))
    third, fourth = _difference_derivatives(reference, t, 1e-3)
    # h = 1e-3: truncation h²/6 |qd⁽⁵⁾| and h²/12 |qd⁽⁶⁾| below 1e-6 for amplitudes ≤ 2,
    # rounding eps |qd''| / h² ≈ 1e-10; a wrong sign or factor errs by O(0.1)
    np.testing.assert_allclose(derivatives[3], third, rtol=0, atol=2e-6)
    np.testing.assert_allclose(derivatives[4], fourth, rtol=0, atol=2e-6)


def test_sampled_reference_derivatives_are_the_splines():
    t = np.linspace(0.0, 4.0, 401)
    reference = SampledReference(t, np.column_stack([np.sin(t), np.cos(2 * t)]))
    assert reference.exact_derivatives
    for time in (0.77, 2.31):
        derivatives = reference.evaluate_derivatives(time, np.empty((5, 2)))
        # the quintic spline of smooth samples every 10 ms follows sin and cos closely up to
        # the fourth derivative (error ~ h^(6-k) of the sixth derivative)
        expected3 = [-np.cos(time), 8 * np.sin(2 * time)]
        expected4 = [np.sin(time), 16 * np.cos(2 * time)]
        np.testing.assert_allclose(derivatives[3], expected3, rtol=0, atol=1e-3)
        np.testing.assert_allclose(derivatives[4], expected4, rtol=0, atol=5e-2)
    outside = reference.evaluate_derivatives(5.0, np.empty((5, 2)))
    np.testing.assert_array_equal(outside[1:], 0.0)  # held at the end, at rest


def test_constant_and_callable_reference_derivatives():
    constant = ConstantReference([0.2, -0.1]).evaluate_derivatives(3.0, np.empty((5, 2)))
    np.testing.assert_array_equal(constant, [[0.2, -0.1]] + [[0.0, 0.0]] * 4)
    sigmoid = SigmoidReference([1.0, -0.5])
    callable_reference = CallableReference(lambda t: sigmoid.evaluate_into(t, np.empty((3, 2))), 2)
    assert not callable_reference.exact_derivatives
    approximate = callable_reference.evaluate_derivatives(0.9, np.empty((5, 2)))
    exact = sigmoid.evaluate_derivatives(0.9, np.empty((5, 2)))
    np.testing.assert_array_equal(approximate[:3], exact[:3])
    # central differences of qd'' with h = 1e-3: error ~h²/6 |qd⁽⁵⁾| < 1e-6
    np.testing.assert_allclose(approximate[3:], exact[3:], rtol=0, atol=1e-6)
