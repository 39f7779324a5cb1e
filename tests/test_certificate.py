"""The certificates of Theorem 1: the pendulum's by hand, the PUMA's against an independent
recomputation of (21)-(24), the sharp certificate against the brute-force matrix condition
(safe at the certified speed, tight to its stated margin at its worst configuration), the sharp
never below the paper's, the default α1 and β0, trajectory checks and refusals.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import flexobs
from flexobs.errors import ArgumentError, ArgumentTypeError, GainError
from flexobs.model.reference import SigmoidReference
from flexobs.theory import certify, robot_bounds
from flexobs.theory.bounds import coriolis_slices, joint_box
from flexobs.theory.certificate import speed_limits

EXAMPLE1_REFERENCE = SigmoidReference([1.0])  # qd = tanh(t/2): qd' peaks at ½ rad/s at t = 0


# ---------------------------------------------------------------------------------- by hand
def test_pendulum_certificate_by_hand(pendulum) -> None:
    """Example 1 gains: k1 = 100, k2 = 10, P1 = H21 = 1, P3 = P4 = H11 = H32 = 1, H31 = 0.

    B1m = B1M = J_L = 0.4, C1M = 0.
    Q1 = H11 P1 + P1 H11 = 2, Q2 = H32 P3 + P3 H32 = 2.
    α1 = 1.2 × max ‖qd'‖ = 1.2 × 0.5 = 0.6.
    β0 = min(½ k1 B1m, ½ λm(Q1), ½ λm(Q2), k2 λm(P4)) = min(20, 1, 1, 10) = 1.
    γ1 = ½ min(1, 0.4, 1, 1) = 0.2,  γ2 = ½ max(1, 0.4, 1, 1) = 0.5,
    γ3 = min(½·2, β0, ½·2, 10·1) = 1,  rate = γ3 / (2 γ2) = 1 1/s.
    (21) with C1M = 0: k1 >= β0 / B1m = 2.5, and α2 unbounded: radius = inf.
    """
    for bound in ("paper", "sharp"):
        c = certify(pendulum, flexobs.ObserverGains.example1(1.0), bound=bound,
                    reference=EXAMPLE1_REFERENCE, t_final=10.0)  # fmt: skip
        assert (c.B1m, c.B1M, c.C1M) == pytest.approx((0.4, 0.4, 0.0), rel=1e-12)
        assert c.bounds_exact
        assert c.alpha1 == pytest.approx(0.6, rel=1e-12)
        assert c.beta0 == pytest.approx(1.0, rel=1e-12)
        assert (c.lambda_Q1, c.lambda_Q2) == pytest.approx((2.0, 2.0), rel=1e-12)
        assert (c.gamma1, c.gamma2, c.gamma3) == pytest.approx((0.2, 0.5, 1.0), rel=1e-12)
        assert c.rate == pytest.approx(1.0, rel=1e-12)
        assert c.k1_any_region == pytest.approx(2.5, rel=1e-12)
        assert c.k1_min == pytest.approx(2.5, rel=1e-6)  # the sharp's by bisection, to 1e-6
        assert math.isinf(c.alpha2) and math.isinf(c.radius)
        assert c.holds and c.explanation == ""


def test_pendulum_certificate_by_hand_p1_30_and_given_values(pendulum) -> None:
    """P1 = 30: Q1 = 60, β0 = min(20, 30, 1, 10) = 1, γ2 = ½ max(30, 0.4, 1, 1) = 15,
    rate = 1 / 30. With α2 = 3 given: (21) gives k1_min = β0 / B1m = 2.5 and the radius is
    α2 sqrt(B1m / (2 γ2)) = 3 sqrt(0.4 / 30) = 0.34641. With β0 = 50 given: k1 B1m = 40 < 50,
    no region; γ3 = min(30, 50, 1, 10) = 1; k1 needs β0 / B1m = 125."""
    gains = flexobs.ObserverGains.example1(30.0)
    c = certify(pendulum, gains, reference=EXAMPLE1_REFERENCE, t_final=10.0)
    assert (c.beta0, c.gamma2, c.rate) == pytest.approx((1.0, 15.0, 1 / 30), rel=1e-12)
    assert c.lambda_Q1 == pytest.approx(60.0, rel=1e-12)
    c = certify(pendulum, gains, 0.6, alpha2=3.0)
    assert c.k1_min == pytest.approx(2.5, rel=1e-12)
    assert c.radius == pytest.approx(3.0 * math.sqrt(0.4 / 30.0), rel=1e-12)
    assert c.holds
    c = certify(pendulum, gains, 0.6, 50.0)
    assert not c.holds and c.alpha2 == 0.0 and c.radius == 0.0
    assert c.gamma3 == pytest.approx(1.0, rel=1e-12)
    assert c.k1_any_region == pytest.approx(125.0, rel=1e-12)
    assert "too small for any region" in c.explanation and "125" in c.explanation


@pytest.mark.parametrize(
    "free, expected",
    [
        # Q1 = 2·0.2·1 = 0.4, Q2 = 2·3·2 = 12, k2 λm(P4) = 10·0.5 = 5:
        # β0 = min(½·100·0.4, 0.2, 6, 5) = 0.2 = γ3; γ1 = ½ min(1, 0.4, 2, 0.5) = 0.2,
        # γ2 = ½ max(1, 0.4, 2, 0.5) = 1, rate = 0.2 / 2 = 0.1.
        ({"P1": 1.0, "H11": 0.2, "P3": 2.0, "H32": 3.0, "P4": 0.5}, (0.2, 0.2, 1.0, 0.2, 0.1)),
        # Q1 = 2·1·4 = 8, Q2 = 2·0.1·1 = 0.2, k2 λm(P4) = 10·0.03 = 0.3:
        # β0 = min(20, 4, 0.1, 0.3) = 0.1 = γ3; γ1 = ½ min(4, 0.4, 1, 0.03) = 0.015,
        # γ2 = ½ max(4, 0.4, 1, 0.03) = 2, rate = 0.1 / 4 = 0.025.
        ({"P1": 4.0, "H11": 1.0, "P3": 1.0, "H32": 0.1, "P4": 0.03}, (0.1, 0.015, 2.0, 0.1, 0.025)),
        # Q1 = 2, Q2 = 2, k2 λm(P4) = 10·0.02 = 0.2: β0 = min(20, 1, 1, 0.2) = 0.2 = γ3;
        # γ1 = ½ min(1, 0.4, 1, 0.02) = 0.01, γ2 = ½ max(1, 0.4, 1, 0.02) = 0.5, rate 0.2.
        ({"P4": 0.02}, (0.2, 0.01, 0.5, 0.2, 0.2)),
    ],
)
def test_gammas_by_hand_when_each_term_decides(pendulum, free, expected) -> None:
    """The pendulum (B1m = B1M = 0.4, C1M = 0) with k1 = 100, k2 = 10 and gains chosen so that
    a different term of γ1, γ2, γ3 is the extreme each time. β0 = 3 given leaves γ3 to the
    other terms (the expected γ3 and rate hold for both β0)."""
    gains = flexobs.ObserverGains(k1=100.0, k2=10.0, **free)
    c = certify(pendulum, gains, 0.6)
    assert (c.beta0, c.gamma1, c.gamma2, c.gamma3, c.rate) == pytest.approx(expected, rel=1e-12)
    c = certify(pendulum, gains, 0.6, 3.0)
    assert (c.gamma3, c.rate) == pytest.approx(expected[3:], rel=1e-12)


def test_q1_and_q2_of_22_for_full_matrices(ur5) -> None:
    """λm(Q1), λm(Q2) with Q1 = H11ᵀ P1 + P1 H11 and Q2 = H32ᵀ P3 + P3 H32 (22), for
    non-symmetric, non-commuting H11 and H32."""
    n = ur5.nv
    rng = np.random.default_rng(22)
    P1, P3 = np.diag(rng.uniform(1, 3, n)), np.diag(rng.uniform(1, 3, n))
    H11 = np.eye(n) + np.triu(rng.uniform(0, 0.3, (n, n)), 1)
    H32 = 2 * np.eye(n) + np.tril(rng.uniform(0, 0.3, (n, n)), -1)
    gains = flexobs.ObserverGains(k1=100.0, k2=10.0, P1=P1, P3=P3, H11=H11, H32=H32)
    c = certify(ur5, gains, 1.0)
    assert c.lambda_Q1 == pytest.approx(np.linalg.eigvalsh(H11.T @ P1 + P1 @ H11)[0], rel=1e-12)
    assert c.lambda_Q2 == pytest.approx(np.linalg.eigvalsh(H32.T @ P3 + P3 @ H32)[0], rel=1e-12)


def test_puma_paper_certificate_against_an_independent_recomputation(puma) -> None:
    """Example 2 case 1: P1 = diag(1, 170, 50, 1, 1, 1), H32 = diag(1, 30, 25, 1, 1, 1),
    P3 = P4 = H11 = I: λm(P1) = 1, λM(P1) = 170, Q1 = 2 P1, Q2 = 2 H32, λm(Q1) = λm(Q2) = 2."""
    bounds = robot_bounds(puma)
    B1m, B1M, C1M = bounds.B1m, bounds.B1M, bounds.C1M
    alpha1 = 1.0
    for k1 in (1e2, 1e5, 3e5):
        c = certify(puma, flexobs.ObserverGains.example2(1), alpha1, k1=k1)
        beta0 = min(0.5 * k1 * B1m, 1.0, 1.0, 10.0)
        gamma1, gamma2, gamma3 = 0.5 * min(1.0, B1m), 0.5 * max(170.0, B1M), beta0
        alpha2 = (k1 * B1m - beta0) / C1M - alpha1  # (21) solved for α2
        assert c.beta0 == pytest.approx(beta0, rel=1e-12)
        assert (c.gamma1, c.gamma2, c.gamma3) == pytest.approx((gamma1, gamma2, gamma3),
                                                                 rel=1e-12)  # fmt: skip
        assert c.rate == pytest.approx(gamma3 / (2 * gamma2), rel=1e-12)
        assert c.k1_any_region == pytest.approx((beta0 + C1M * alpha1) / B1m, rel=1e-12)
        if alpha2 > 0:
            assert c.holds
            assert c.alpha2 == pytest.approx(alpha2, rel=1e-12)
            assert c.radius == pytest.approx(alpha2 * math.sqrt(B1m / (2 * gamma2)), rel=1e-12)
            assert c.k1_min == pytest.approx(k1, rel=1e-12)  # (21) at the largest α2
        else:
            assert not c.holds and c.radius == 0.0
            assert f"k1 > {c.k1_any_region:.6g}" in c.explanation
    # k1 = 1e2 has no region, 1e5 and 3e5 have one
    assert not certify(puma, flexobs.ObserverGains.example2(1), alpha1, k1=1e2).holds


# ---------------------------------------------------------------------------------- sharp
def _sym_coriolis(robot, q):
    slices = coriolis_slices(robot, q)
    return 0.5 * (slices + slices.transpose(0, 2, 1))


def _worst_direction(N: np.ndarray, rng: np.random.Generator) -> tuple[float, np.ndarray]:
    """max_u ‖Σ u_j N_j‖ over unit u by alternating power iterations from 50 starts.

    For symmetric N_j, ‖N(u)‖ = max_a |aᵀ N(u) a| and, for fixed a, the best u is g/‖g‖ with
    g_j = aᵀ N_j a; each step cannot decrease |aᵀ N(u) a|. Independent of the code under test.
    """
    best, best_u = 0.0, None
    for _ in range(50):
        a = rng.normal(size=N.shape[1])
        a /= np.linalg.norm(a)
        for _ in range(200):
            g = np.einsum("a,jab,b->j", a, N, a)
            u = g / np.linalg.norm(g)
            values, vectors = np.linalg.eigh(np.tensordot(u, N, 1))
            k = int(np.argmax(np.abs(values)))
            a = vectors[:, k]
        if abs(values[k]) > best:
            best, best_u = abs(values[k]), u * np.sign(values[k])
    return best, best_u


@pytest.mark.parametrize(("name", "beta0_share"), [("puma", None), ("ur5", 0.9)])
def test_sharp_certificate_meets_the_brute_force_condition(
    request: pytest.FixtureRequest, name: str, beta0_share
) -> None:
    """λm(k1 B1(q) + sym C1(q, v)) >= β0 for random q in range and random ‖v‖ <= α1 + α2.

    At the sampled configuration that decides the certified speed, the exact speed limit
    ρ*(q) = 1 / max_u ‖N(q, u)‖ is found independently (power iterations): the certified
    speed times the margin 1.05 is at most ρ*(q), and at least ρ*(q) / 1.1 (the rigorous bound
    in u is within 0.15 % of the maximum there); and (*) fails just beyond ρ*(q) in the worst
    direction. The PUMA with Example 2 gains and the default β0; the UR5 with the paper's
    gains and β0 = 0.9 k1 B1m, where A = k1 B1 - β0 I is near singular and its ρ depends on
    β0 (18 % lower than with β0 = 0; on the PUMA the wrist's direction hardly enters N)."""
    robot = request.getfixturevalue(name)
    bounds = robot_bounds(robot)
    beta0 = None if beta0_share is None else beta0_share * 100.0 * bounds.B1m
    gains = flexobs.ObserverGains.example2(1) if name == "puma" else flexobs.ObserverGains.paper()
    c = certify(robot, gains, 1.0, beta0, bound="sharp")
    assert c.holds
    speed = c.alpha1 + c.alpha2
    rng = np.random.default_rng(31)
    lower, upper, _ = joint_box(robot)
    for q in rng.uniform(lower, upper, (1000, robot.nv)):
        u = rng.normal(size=robot.nv)
        v = u / np.linalg.norm(u) * speed * rng.choice([1.0, rng.uniform()])
        matrix = c.k1 * robot.B1(q) + np.tensordot(v, _sym_coriolis(robot, q), 1)
        # rounding of eigvalsh: 1e-15 of ‖k1 B1‖ <= 5e-13, far below β0 >= 1.9e-3
        assert np.linalg.eigvalsh(matrix)[0] >= c.beta0 - 1e-12
    samples = bounds.sample_set
    q_worst = samples.q[int(np.argmin(speed_limits(samples, c.k1, c.beta0)))]
    D = _sym_coriolis(robot, q_worst)
    B1 = robot.B1(q_worst)
    eigenvalues, vectors = np.linalg.eigh(c.k1 * B1 - c.beta0 * np.eye(robot.nv))
    root = vectors @ np.diag(eigenvalues**-0.5) @ vectors.T
    norm, u = _worst_direction(np.array([root @ d @ root for d in D]), rng)
    exact = 1.0 / norm  # ρ*(q_worst), from above (power iterations find ‖N‖ from below)
    widened = speed * (1.0 + bounds.safety_margin)
    # Upper side: safety. Lower side: the local searches may find a configuration below every
    # sample (measured: 2.7 % below on the UR5, 0.3 % on the PUMA), so 10 % is allowed.
    assert exact / 1.1 <= widened <= exact * (1 + 1e-9)
    for factor, holds in ((1.0, True), (1.01, False)):
        v = -u * exact * factor  # -u: N(v) has its large eigenvalue negative
        smallest = np.linalg.eigvalsh(c.k1 * B1 + np.tensordot(v, D, 1))[0]
        assert (smallest >= c.beta0 * (1 - 1e-9)) == holds, (factor, smallest, c.beta0)


def test_sharp_k1_any_region_by_plain_bisection(puma) -> None:
    """The certificate's bisection skips configurations it can prove do not decide; a plain
    bisection over every sampled configuration must find the same k1 (to its 1e-6)."""
    c = certify(puma, flexobs.ObserverGains.example2(1), 1.0, bound="sharp")
    samples = robot_bounds(puma).sample_set
    widen = 1.0 + robot_bounds(puma).safety_margin
    low = c.beta0 / np.min(np.linalg.eigvalsh(samples.B1)[:, 0])
    high = 2.0 * low
    while np.min(speed_limits(samples, high, c.beta0)) / widen < c.alpha1:
        low, high = high, 2.0 * high
    while high - low > 1e-9 * high:
        middle = 0.5 * (low + high)
        if np.min(speed_limits(samples, middle, c.beta0)) / widen >= c.alpha1:
            high = middle
        else:
            low = middle
    assert c.k1_any_region == pytest.approx(high, rel=2e-6)


@pytest.mark.parametrize("name", ["pendulum", "puma", "ur5"])
@pytest.mark.parametrize("k1", [1e2, 1e4, 1e6])
def test_sharp_certificate_is_never_smaller_than_the_papers(
    request: pytest.FixtureRequest, name: str, k1: float
) -> None:
    robot = request.getfixturevalue(name)
    gains = flexobs.ObserverGains.paper()
    paper = certify(robot, gains, 1.0, k1=k1)
    sharp = certify(robot, gains, 1.0, k1=k1, bound="sharp")
    assert sharp.radius >= paper.radius and sharp.alpha2 >= paper.alpha2
    assert sharp.k1_any_region <= paper.k1_any_region * (1 + 1e-6)  # bisection to 1e-6
    assert sharp.beta0 == paper.beta0 and sharp.gamma3 == paper.gamma3
    assert sharp.holds or not paper.holds


def test_puma_numbers(puma) -> None:
    """Remark 1 in numbers: the paper's region needs k1 near 5e4 on the PUMA (its B1m is
    3.7e-5 kg·m²); the sharp one exists from k1 ≈ 48 and its radius grows in proportion to k1."""
    radii = []
    for k1 in (1e2, 1e3, 1e4, 1e5):
        paper = certify(puma, flexobs.ObserverGains.example2(1), 1.0, k1=k1)
        sharp = certify(puma, flexobs.ObserverGains.example2(1), 1.0, k1=k1, bound="sharp")
        assert paper.holds == (k1 >= 1e5)
        assert sharp.holds
        radii.append(sharp.radius)
    ratios = np.array(radii[1:]) / np.array(radii[:-1])
    # α2 = ρ_min(k1) / 1.05 - α1 with ρ_min nearly proportional to k1 while β0 = ½ k1 B1m:
    # ten times k1 gives ten times the radius, less the fixed α1 (within 2 % of 10).
    np.testing.assert_allclose(ratios, 10.0, rtol=0.02)


# ---------------------------------------------------------------------------------- α1, trajectory
def test_alpha1_from_reference_and_trajectory(pendulum) -> None:
    run = flexobs.examples.example1(1.0, t_final=1.0)
    gains = flexobs.ObserverGains.example1(1.0)
    c = certify(pendulum, gains, reference=EXAMPLE1_REFERENCE, t_final=4.0)
    assert c.alpha1 == pytest.approx(0.6, rel=1e-12) and "reference" in c.alpha1_source
    c = certify(pendulum, gains, trajectory=run)
    peak = float(np.max(np.abs(run.q1_dot)))
    assert c.alpha1 == pytest.approx(1.2 * peak, rel=1e-12) and "trajectory" in c.alpha1_source
    assert c.holds
    c = certify(pendulum, gains, 0.1, trajectory=run)
    assert not c.holds
    assert "link speed ‖q1'‖ reaches" in c.explanation and "above alpha1 = 0.1" in c.explanation


def test_trajectory_leaving_the_joint_range(puma) -> None:
    samples = 3
    x = np.zeros((samples, 4, puma.nv))
    x[1, 0, 1] = 1.2  # joint 2 to 1.2 rad, beyond its upper limit 0.785 rad
    run = flexobs.SimulationResult(
        t=np.arange(samples, dtype=float), x=x, x_hat=x.copy(), u=np.zeros((samples, puma.nv)),
        reference=np.zeros((samples, 3, puma.nv)), xi=np.zeros((samples, 4, puma.nv)),
        robot_name=puma.name, robot_fingerprint=puma.fingerprint(), joint_names=puma.joint_names,
    )  # fmt: skip
    c = certify(puma, flexobs.ObserverGains.example2(1), 1.0, trajectory=run)
    assert not c.holds
    assert f"joint {puma.joint_names[1]!r} leaves the range" in c.explanation


def test_describe_is_strict_json(pendulum) -> None:
    c = certify(pendulum, flexobs.ObserverGains.example1(1.0), 0.6)
    document = json.loads(json.dumps(c.describe(), allow_nan=False))
    assert document["radius"] is None and document["alpha2"] is None  # infinite
    assert document["rate"] == pytest.approx(1.0)


# ---------------------------------------------------------------------------------- refusals
def test_bad_input(pendulum, puma) -> None:
    gains = flexobs.ObserverGains.example1(1.0)
    for value in (0.0, -1.0, math.nan):
        with pytest.raises(ArgumentError, match=r"alpha1 must be positive and finite \[rad/s\]"):
            certify(pendulum, gains, value)
        with pytest.raises(ArgumentError, match=r"beta0 must be positive and finite"):
            certify(pendulum, gains, 0.6, value)
        with pytest.raises(GainError, match=r"k1 must be positive and finite"):
            certify(pendulum, gains, 0.6, k1=value)
        with pytest.raises(ArgumentError, match=r"alpha2 must be positive and finite"):
            certify(pendulum, gains, 0.6, alpha2=value)
    with pytest.raises(GainError, match="k1 must be positive and finite, got 0.0"):
        flexobs.ObserverGains(k1=0.0, k2=10.0)
    with pytest.raises(ArgumentError, match="alpha1 .* is needed"):
        certify(pendulum, gains)
    with pytest.raises(ArgumentError, match="t_final .* is needed"):
        certify(pendulum, gains, reference=EXAMPLE1_REFERENCE)
    with pytest.raises(ArgumentError, match="bound must be one of"):
        certify(pendulum, gains, 0.6, bound="tight")
    with pytest.raises(ArgumentError, match="bounds are for robot 'puma560'"):
        certify(pendulum, gains, 0.6, bounds=robot_bounds(puma))
    with pytest.raises(ArgumentTypeError, match="gains must be ObserverGains"):
        certify(pendulum, {"k1": 100.0}, 0.6)
    with pytest.raises(ArgumentError, match="peak of the reference's link speed .* is 0"):
        certify(pendulum, gains, reference=flexobs.ConstantReference([0.3]), t_final=1.0)
