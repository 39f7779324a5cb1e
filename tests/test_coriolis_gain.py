"""The rigorous Coriolis gain of the robot bounds: the sharper of its two bounds, and a bound.

``flexobs.theory.bounds.coriolis_gain`` bounds ‖C1(q, v)‖ ≤ c ‖v‖ at one configuration with
the smaller of two rigorous bounds on the linear map v ↦ Σj vj Cj: by the triangle and
Cauchy-Schwarz inequalities, c1 = (Σj ‖Cj‖²)^½, and through the Gram matrix of the slices,
c2 = λM(G)^½ with Gjk = ⟨Cj, Ck⟩_F (‖Σ vj Cj‖ ≤ ‖Σ vj Cj‖_F = (vᵀ G v)^½). Here both are
computed independently (singular values, Frobenius products written out), the gain must equal
the smaller one (on the PUMA 560 the two differ by a few per cent, so the larger would fail),
and it must bound ‖C1(q, v)‖ for random v.
"""

from __future__ import annotations

import numpy as np
import pytest

import flexobs
from flexobs.theory.bounds import coriolis_gain, coriolis_slices


@pytest.fixture(scope="module")
def puma():
    return flexobs.models.puma560()


def _independent_bounds(slices: np.ndarray) -> tuple[float, float]:
    n = slices.shape[0]
    by_slices = np.sqrt(sum(np.linalg.svd(slices[j], compute_uv=False)[0] ** 2 for j in range(n)))
    gram = np.array([[np.sum(slices[j] * slices[k]) for k in range(n)] for j in range(n)])
    by_gram = np.sqrt(np.linalg.eigvalsh(gram).max())
    return float(by_slices), float(by_gram)


def test_the_gain_is_the_smaller_rigorous_bound(puma):
    rng = np.random.default_rng(5)
    differ = 0
    for _ in range(40):
        q = rng.uniform(puma.lower_limits, puma.upper_limits)
        slices = coriolis_slices(puma, q)
        by_slices, by_gram = _independent_bounds(slices)
        # Tolerance: rounding of the two eigen/singular-value routines (1e-12 relative).
        assert coriolis_gain(slices) == pytest.approx(min(by_slices, by_gram), rel=1e-12)
        differ += abs(by_gram - by_slices) > 1e-6 * max(by_gram, by_slices)
        for v in rng.normal(size=(20, puma.nv)):
            # A bound: ‖C1(q, v)‖ <= c ‖v‖, up to rounding.
            assert np.linalg.norm(puma.C1(q, v), 2) <= coriolis_gain(slices) * np.linalg.norm(v) * (
                1 + 1e-12
            )
    # The two bounds differ (by far more than the tolerance), so taking the larger would fail.
    assert differ == 40


def test_the_gain_batches_over_leading_axes(puma):
    rng = np.random.default_rng(6)
    stack = np.stack([coriolis_slices(puma, rng.uniform(-1, 1, puma.nv)) for _ in range(3)])
    gains = coriolis_gain(stack)
    assert gains.shape == (3,)
    for slices, gain in zip(stack, gains, strict=True):
        assert gain == pytest.approx(min(_independent_bounds(slices)), rel=1e-12)
