"""Tests of :class:`flexobs.literal.LiteralObserver` against :class:`flexobs.Observer`.

The two compute ξ' of (10) by different routes: the observer with one affine product and one ABA
call, the literal form with B1 (CRBA), C1, h and a Cholesky solve of (10.2). They must agree to
rounding on random inputs, on the PUMA 560 with the diagonal gains of Example 2 and on the UR5
with full, non-symmetric, non-commuting gain matrices (which expose a transposed or swapped
block that diagonal gains would hide). Both take H11, H12, H21, H22, H31 and H32 from
ObserverGains.matrices, so those are not checked here; the gains H̃41 and H̃42 of (10.4) the
literal form computes itself from the free gains (with the H42 of (17)).

Tolerance: relative 1e-10 per block of ξ' in the 2-norm. Both sides evaluate the same expression
in floating point. The blocks (10.1), (10.3), (10.4) differ only by the order of the sums and
products (1e-16 to 1e-14 relative). In (10.2) the ABA recursion and the Cholesky solve of B1
differ by rounding amplified by the condition number of B1, which reaches about 1e5 on the PUMA
(wrist inertias 4e-5 kg·m² against 2.5 kg·m² for the waist), so the bound eps·cond(B1) is
about 2e-11. The observed differences are at most 2e-14; a wrong or missing term shows as an
O(1) difference.
"""

from __future__ import annotations

import numpy as np
import pytest

import flexobs
from flexobs import Observer, ObserverGains, SigmoidReference
from flexobs.estimators.literal import LiteralObserver

RTOL = 1e-10  # see the module docstring
DRAWS = 25


def _general_gains(n: int, rng: np.random.Generator) -> ObserverGains:
    """Full, non-symmetric, non-commuting gains that satisfy (22).

    With H11 = P1⁻¹ M1, Q1 = M1 + M1ᵀ, so M1 = (SPD) + (skew) makes Q1 positive definite; the
    same for H32 with P3.
    """

    def spd() -> np.ndarray:
        a = rng.normal(size=(n, n))
        return a @ a.T + n * np.eye(n)

    def skew() -> np.ndarray:
        a = rng.normal(size=(n, n))
        return a - a.T

    P1, P3, P4 = spd(), spd(), spd()
    H11 = np.linalg.solve(P1, spd() + skew())
    H32 = np.linalg.solve(P3, spd() + skew())
    return ObserverGains(
        k1=50.0, k2=5.0, P1=P1, P3=P3, P4=P4, H11=H11, H31=rng.normal(size=(n, n)), H32=H32
    )


@pytest.fixture(scope="module")
def puma_pair():
    robot = flexobs.models.puma560()
    gains = ObserverGains.example2(1)
    amplitude = [0.0, 1.0, 1.0, 0.0, 0.0, 0.0]
    # separate reference objects, so that not even the reference cache is shared
    return (
        robot,
        Observer(robot, gains, SigmoidReference(amplitude)),
        LiteralObserver(robot, gains, SigmoidReference(amplitude)),
    )


@pytest.fixture(scope="module")
def ur5_pair():
    robot = flexobs.models.example_robot("ur5", 1000.0, 0.5)
    rng = np.random.default_rng(5)
    gains = _general_gains(robot.nv, rng)
    amplitude = rng.uniform(-1.0, 1.0, robot.nv)
    offset = rng.uniform(-1.0, 1.0, robot.nv)
    return (
        robot,
        Observer(robot, gains, SigmoidReference(amplitude, offset)),
        LiteralObserver(robot, gains, SigmoidReference(amplitude, offset)),
    )


def _random_inputs(n: int, rng: np.random.Generator):
    t = rng.uniform(0.0, 8.0)
    y1 = rng.uniform(-np.pi, np.pi, n)
    y2 = y1 + rng.normal(scale=0.05, size=n)
    xi = np.concatenate(
        [
            y1 + rng.normal(scale=0.1, size=n),  # ξ1 near q1 - qd, up to the reference
            rng.normal(scale=2.0, size=n),
            y2 + rng.normal(scale=0.1, size=n),
            rng.normal(scale=2.0, size=n),
        ]
    )
    u = rng.normal(scale=20.0, size=n)
    return t, xi, y1, y2, u


def _assert_blocks_close(n: int, expected: np.ndarray, actual: np.ndarray) -> None:
    for block, label in enumerate(("(10.1)", "(10.2)", "(10.3)", "(10.4)")):
        a = actual[block * n : (block + 1) * n]
        b = expected[block * n : (block + 1) * n]
        error = np.linalg.norm(a - b)
        assert error <= RTOL * np.linalg.norm(b), (
            f"{label}: |literal - observer| = {error:.3g}, |observer| = {np.linalg.norm(b):.3g}"
        )


@pytest.mark.parametrize("pair_name", ["puma_pair", "ur5_pair"])
def test_literal_matches_observer(pair_name, request):
    robot, observer, literal = request.getfixturevalue(pair_name)
    n = robot.nv
    rng = np.random.default_rng(2024)
    for _ in range(DRAWS):
        t, xi, y1, y2, u = _random_inputs(n, rng)
        expected = observer.derivative(t, xi, y1, y2, u)
        actual = literal.derivative_unchecked(t, xi, y1, y2, u, np.empty(4 * n))
        _assert_blocks_close(n, expected, actual)


def test_ur5_gains_are_general(ur5_pair):
    """The UR5 case really exercises the general (17): H12 ≠ 0, non-commuting P1 and H31ᵀ P3."""
    _, observer, _ = ur5_pair
    m = observer.matrices
    assert np.linalg.norm(m.H12) > 0.1
    assert np.linalg.norm(m.P1 @ m.H11 - m.H11 @ m.P1) > 0.1
    assert np.linalg.norm(m.H42 - m.H42.T) > 1e-3


def test_repeated_calls_reuse_buffers_and_agree(puma_pair):
    """Calling twice with other inputs in between gives the same answer (no stale buffers)."""
    robot, _, literal = puma_pair
    n = robot.nv
    rng = np.random.default_rng(7)
    first = _random_inputs(n, rng)
    second = _random_inputs(n, rng)
    a = literal.derivative_unchecked(*first, np.empty(4 * n)).copy()
    literal.derivative_unchecked(*second, np.empty(4 * n))
    b = literal.derivative_unchecked(*first, np.empty(4 * n))
    np.testing.assert_array_equal(a, b)  # same operations on the same inputs: bit-identical


def test_literal_rejects_wrong_types(puma):
    with pytest.raises(flexobs.ArgumentTypeError, match="robot must be an ElasticRobot"):
        LiteralObserver("puma", ObserverGains.paper(), SigmoidReference(np.ones(6)))
    with pytest.raises(flexobs.ShapeError, match="reference has 5 coordinates"):
        LiteralObserver(puma, ObserverGains.paper(), SigmoidReference(np.ones(5)))
