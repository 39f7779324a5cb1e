"""The error measures plotted in Figs. 1-3: ``SimulationResult.error``, ``w_squared``,
``error_norm`` and ``error_at``, on results built here with known numbers.

With x̃ = x - x̂ of shape (N, 4, n) (sample, coordinate j = 1..4 of (6), joint k):

    ‖w_k‖² = Σ_j x̃_jk²        (Figs. 2 and 3, for links k = 2 and 3)
    ‖x̃‖   = sqrt(Σ_j Σ_k x̃_jk²)   (Fig. 1)

The hand-made errors are small integers, and x and x̂ are multiples of 1/4 below 2^10, so every
difference, square and sum is exact in binary floating point and the comparisons are exact
(square roots are correctly rounded, so numpy's and math's agree bit for bit). The values are
chosen so that summing over the wrong axis, or taking a coordinate for a joint, gives other
numbers.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexobs import SimulationResult

# x̃[sample, coordinate, joint]; per joint the sums of squares are 25 | 49, 0 | 1, 25 | 1.
ERROR = np.array(
    [
        [[1.0, 2.0], [2.0, 3.0], [2.0, 6.0], [4.0, 0.0]],
        [[0.0, 1.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]],
        [[-3.0, 0.0], [0.0, -1.0], [4.0, 0.0], [0.0, 0.0]],
    ]
)
W_SQUARED = {0: [25.0, 0.0, 25.0], 1: [49.0, 1.0, 1.0]}  # Σ_j x̃_jk², by hand
ERROR_NORM = [math.sqrt(74.0), 1.0, math.sqrt(26.0)]  # sqrt of 25 + 49, 0 + 1, 25 + 1


def make_result(error: np.ndarray, t: np.ndarray | None = None) -> SimulationResult:
    """A result whose x - x̂ is exactly ``error``: x̂ is an offset of quarters, x = x̂ + error."""
    samples, _, n = error.shape
    x_hat = 0.25 * np.arange(error.size, dtype=float).reshape(error.shape) - 1.0
    return SimulationResult(
        t=np.arange(samples, dtype=float) * 0.5 if t is None else t,
        x=x_hat + error,
        x_hat=x_hat,
        u=np.zeros((samples, n)),
        reference=np.zeros((samples, 3, n)),
        xi=np.zeros((samples, 4, n)),
        robot_name="constructed",
        robot_fingerprint="0" * 16,
        joint_names=tuple(f"joint{k + 1}" for k in range(n)),
    )


def test_error_is_true_state_minus_estimate() -> None:
    result = make_result(ERROR)
    np.testing.assert_array_equal(result.error, ERROR)  # exact: quarters below 2^10
    np.testing.assert_array_equal(result.error, result.x - result.x_hat)


@pytest.mark.parametrize("joint", [0, 1])
def test_w_squared_against_hand_computed_values(joint: int) -> None:
    w_squared = make_result(ERROR).w_squared(joint)
    assert w_squared.shape == (3,)
    np.testing.assert_array_equal(w_squared, W_SQUARED[joint])  # integers: exact


def test_error_norm_against_hand_computed_values() -> None:
    result = make_result(ERROR)
    assert result.error_norm.shape == (3,)
    np.testing.assert_array_equal(result.error_norm, ERROR_NORM)  # correctly rounded sqrt
    # ‖x̃‖² is the sum of ‖w_k‖² over the joints (integers: exact).
    np.testing.assert_array_equal(result.w_squared(0) + result.w_squared(1), [74.0, 1.0, 26.0])


def test_measures_against_explicit_sums_on_random_errors() -> None:
    """Six joints, fifty samples: the measures equal sums written out as loops."""
    rng = np.random.default_rng(23)
    error = rng.normal(size=(50, 4, 6))
    result = make_result(error)
    x_tilde = result.x - result.x_hat
    for k in range(6):
        expected = [sum(x_tilde[i, j, k] ** 2 for j in range(4)) for i in range(50)]
        # The same four squares summed in another order: a few eps of the sum.
        np.testing.assert_allclose(result.w_squared(k), expected, rtol=4 * np.finfo(float).eps)
    expected_norm = [
        math.sqrt(sum(x_tilde[i, j, k] ** 2 for j in range(4) for k in range(6))) for i in range(50)
    ]
    # 24 squares in another order: <= 24 eps of the sum, halved by the square root.
    np.testing.assert_allclose(result.error_norm, expected_norm, rtol=24 * np.finfo(float).eps)


def test_error_at_takes_the_nearest_sample() -> None:
    result = make_result(ERROR, t=np.array([0.0, 0.5, 1.0]))
    assert result.error_at(0.0) == ERROR_NORM[0]
    assert result.error_at(0.3) == ERROR_NORM[1]  # nearer 0.5 than 0
    assert result.error_at(0.9) == ERROR_NORM[2]
    assert result.error_at(7.0) == ERROR_NORM[2]  # beyond the end: the last sample


@pytest.mark.parametrize("joint", [-1, 2])
def test_w_squared_refuses_a_joint_out_of_range(joint: int) -> None:
    with pytest.raises(IndexError, match=rf"joint index {joint} out of range for 2 joints"):
        make_result(ERROR).w_squared(joint)
