"""Theorem 1 in numbers: what the paper's proof guarantees for a robot and gains, and a sharper
guarantee from the same Lyapunov function V0 of (13).

Both certificates
-----------------
With (17) (true by construction of :class:`flexobs.ObserverGains`) and (22) (Q1 = H11ᵀP1 +
P1H11, Q2 = H32ᵀP3 + P3H32 positive definite, checked here), V0 obeys (23),
γ1 ‖w̃‖² <= V0 <= γ2 ‖w̃‖², with

    γ1 = ½ min(λm(P1), B1m, λm(P3), λm(P4)),   γ2 = ½ max(λM(P1), B1M, λM(P3), λM(P4)),

and, wherever x̃2ᵀ (k1 B1(q1) + C1(q1, v)) x̃2 >= β0 ‖x̃2‖² for v = x̂2 + qd' = q1' - x̃2, (24):
V0' <= -γ3 ‖w̃‖², γ3 = min(½ λm(Q1), β0, ½ λm(Q2), k2 λm(P4)). So ‖w̃‖ decays at least at the
``rate`` γ3 / (2 γ2) [1/s] while the trajectory stays in region (20): ‖q1'‖ <= α1,
‖x̃2‖ <= α2.

**Radius.** V0 >= ½ x̃2ᵀ B1 x̃2 >= ½ B1m ‖x̃2‖², so the level set V0 <= ½ B1m α2² lies inside
‖x̃2‖ <= α2 at every time, and it is the largest that does (x̃2 along the eigenvector of
λm(B1) at the worst configuration reaches α2). Since V0 decreases inside the region, a run
that starts with V0(0) <= ½ B1m α2², in particular with γ2 ‖w̃(0)‖² <= ½ B1m α2², never
leaves it (as long as ‖q1'‖ <= α1, an assumption on the plant run, checked when a trajectory is
given). Hence ``radius`` = α2 sqrt(B1m / (2 γ2)) in the mixed units of ‖w̃‖; infinite when
α2 is.

**β0.** Unless given: β0 = min(½ k1 B1m, ½ λm(Q1), ½ λm(Q2), k2 λm(P4)), the same number for
both certificates: half of k1 B1m stays for the Coriolis term, and β0 never lowers γ3 below
what the other terms allow (then γ3 = β0).

**α1.** Unless given: the peak link speed ‖qd'(t)‖ of the ``reference`` over [0, t_final]
(4001 evenly spaced times) times 1 + ``ALPHA1_MARGIN`` (20 %), room for the tracking error of
the plant; without a reference, the peak of the ``trajectory``'s measured ‖q1'(t)‖ times the
same factor. A ``trajectory`` checks α1: if ‖q1'(t)‖ exceeds it, or q1(t) leaves the joint
range the bounds hold over, the certificate does not hold. (The PUMA 560 of Example 2, fed the
true state, reaches ‖q1'‖ = 0.892 rad/s against a reference peak of 0.707 rad/s: 26 % more, so
the reference-based default of 0.849 rad/s fails along that run, and says so.)

The paper's certificate (``bound="paper"``)
-------------------------------------------
(19)-(21): x̃2ᵀ(k1 B1 + C1)x̃2 >= (k1 B1m - C1M (α1 + α2)) ‖x̃2‖², so the largest region is

    α2 = (k1 B1m - β0) / C1M - α1           (infinite when C1M = 0 and k1 B1m >= β0)

and none exists (α2 <= 0) when k1 <= ``k1_any_region`` = (β0 + C1M α1) / B1m.
``k1_min`` is bound (21), (β0 + C1M (α1 + α2)) / B1m, for the certified α2: it equals k1 when
α2 is the largest (the default), and is the k1 a given ``alpha2`` needs otherwise.

The sharp certificate (``bound="sharp"``), derivation
-----------------------------------------------------
Only the symmetric part of C1 enters the quadratic form, and the skew symmetry of B1' - 2 C1
(both at the same velocity v, linear in it) gives sym C1(q, v) = ½ (C1 + C1ᵀ) = ½ B1'(q, v),
with B1'(q, v) = Σ_j v_j ∂B1/∂q_j. The decrease needs, at each configuration q,

    k1 B1(q) + ½ B1'(q, v) - β0 I  ⪰ 0     for every ‖v‖ <= α1 + α2        (*)

since ‖v‖ <= ‖q1'‖ + ‖x̃2‖. Let A(q) = k1 B1(q) - β0 I (positive definite when k1 λm(B1) > β0)
and N(q, v) = A^{-1/2} ½ B1'(q, v) A^{-1/2}, linear in v. Then (*) is I + N(q, v) ⪰ 0, which
holds for every ‖v‖ <= ρ*(q) = 1 / max_{‖u‖=1} ‖N(q, u)‖ (and, since ±u both occur, for no
larger ball): ρ*(q) is the exact speed limit of this V0 at q. It is computed with the rigorous
bound in u of :func:`flexobs.theory.bounds.coriolis_gain` applied to N_j = N(q, e_j),
s(q) >= max_u ‖N(q, u)‖, so ρ(q) = 1 / s(q) <= ρ*(q), and

    α2 = min_q ρ(q) / (1 + margin) - α1,

the minimum over the bounds' configurations and bounded local searches from the worst two,
widened to the safe side by the bounds' safety margin. This is never smaller than the form in
the metric of B1, (k1 - β0/λm(B1)) / max_u ‖B1^{-1/2} ½B1'(u) B1^{-1/2}‖ (because A ⪰
(k1 - β0/λm(B1)) B1), nor than the paper's α2 at the same configurations (because
‖N(u)‖ <= ‖C1(q, u)‖ / (k1 λm(B1) - β0)). ``k1_any_region`` and ``k1_min`` are found by
bisection in k1 on the sampled configurations (β0 held).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .._validate import as_number
from ..errors import ArgumentError, ArgumentTypeError, GainError
from ..estimators.gains import ObserverGains
from ..io.results import SimulationResult
from ..model.reference import as_reference
from ..model.robot import ElasticRobot
from .bounds import RobotBounds, SampleSet, coriolis_slices, local_minimum, robot_bounds

__all__ = ["Certificate", "certify", "BOUNDS", "ALPHA1_MARGIN", "speed_limits"]

#: The two certificates.
BOUNDS = ("paper", "sharp")
#: Relative margin added to the reference's peak link speed for the default α1.
ALPHA1_MARGIN = 0.2
#: Times at which the reference's speed is evaluated for the default α1.
_ALPHA1_TIMES = 4001
#: Number of worst configurations the sharp certificate's local searches start from.
_SHARP_STARTS = 2
#: Rounding allowance when a trajectory is compared with α1 and the joint range [-].
_TRAJECTORY_SLACK = 1e-9


@dataclass(frozen=True)
class Certificate:
    """What Theorem 1 guarantees for a robot and observer gains (module docstring).

    Attributes
    ----------
    bound : str
        ``"paper"`` (bound (21)) or ``"sharp"`` (condition (*) in the metric of A = k1 B1 - β0 I).
    robot_name : str
        The robot's name.
    B1m, B1M : float
        Bounds (3) [kg·m²].
    C1M : float
        Bound (4) [kg·m²].
    bounds_exact : bool
        Whether B1m, B1M, C1M are exact (structure) or estimated (sampling).
    k1, k2 : float
        The observer gains of (9) [1/s].
    alpha1 : float
        Region (20): bound on the link speed ‖q1'‖ [rad/s].
    alpha1_source : str
        Where α1 came from.
    alpha2 : float
        Region (20): bound on ‖x̃2‖ [rad/s]; math.inf when unbounded, 0 when no region exists.
    beta0 : float
        Decrease margin of (21) [kg·m²/s].
    beta0_source : str
        Where β0 came from.
    k1_min : float
        Bound (21) (paper) or the smallest k1 meeting (*) (sharp) for the certified α1, α2,
        with β0 held [1/s].
    k1_any_region : float
        The smallest k1 for which some region (α2 > 0) exists at these α1, β0 [1/s].
    lambda_Q1, lambda_Q2 : float
        λm(Q1), λm(Q2) of (22) [1/s].
    gamma1, gamma2 : float
        Constants of (23) [kg·m² or 1, mixed like V0].
    gamma3 : float
        Constant of (24) [per s, mixed like V0].
    rate : float
        Guaranteed exponential rate of ‖w̃‖, γ3 / (2 γ2) [1/s].
    radius : float
        Largest ‖w̃(0)‖ guaranteed to converge [rad, rad/s] (the mixed units of ‖w̃‖);
        math.inf when unbounded, 0 when no region exists.
    holds : bool
        Whether the conditions of Theorem 1 are met (a region exists, (22) holds, and a given
        trajectory stays within α1 and the joint range).
    explanation : str
        Why not, when ``holds`` is False; "" otherwise.
    """

    bound: str
    robot_name: str
    B1m: float
    B1M: float
    C1M: float
    bounds_exact: bool
    k1: float
    k2: float
    alpha1: float
    alpha1_source: str
    alpha2: float
    beta0: float
    beta0_source: str
    k1_min: float
    k1_any_region: float
    lambda_Q1: float
    lambda_Q2: float
    gamma1: float
    gamma2: float
    gamma3: float
    rate: float
    radius: float
    holds: bool
    explanation: str

    def describe(self) -> dict:
        """The fields as a JSON-serialisable dict; None stands for an infinite value (JSON has
        no infinity)."""
        out = {}
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if isinstance(value, float) and math.isinf(value):
                value = None
            out[name] = value
        return out


# ---------------------------------------------------------------------------------- sharp (*)
def speed_limits(samples: SampleSet, k1: float, beta0: float) -> np.ndarray:
    """ρ(q) = 1 / s(q) of the sharp certificate at each sampled configuration (module docstring).

    A = k1 B1 - β0 I shares B1's eigenvectors U, so with a = (k1 λ(B1) - β0)^{-1/2} the
    matrices N_j = A^{-1/2} D_j A^{-1/2} are, in that basis, a_i a_k (Uᵀ D_j U)_ik; norms and
    Frobenius products do not change with the basis.

    Parameters
    ----------
    samples : SampleSet
        Configurations with B1 and D_j = sym C1(q, e_j) = ½ ∂B1/∂q_j there.
    k1 : float
        Observer gain [1/s].
    beta0 : float
        Decrease margin [kg·m²/s].

    Returns
    -------
    numpy.ndarray, shape (S,)
        Speed ‖v‖ up to which (*) holds [rad/s]; 0 where k1 B1(q) - β0 I is not positive
        definite, inf where B1 does not vary.
    """
    shifted = k1 * samples.eigenvalues - beta0  # eigenvalues of A, (S, n)
    limits = np.zeros(len(samples))
    good = shifted[:, 0] > 0
    if not good.any():
        return limits
    scale = shifted[good] ** -0.5
    N = samples.D_eigenbasis[good] * (scale[:, None, :, None] * scale[:, None, None, :])
    spectral = np.max(np.abs(np.linalg.eigvalsh(N)), axis=-1)  # N_j symmetric
    by_slices = np.sqrt(np.sum(spectral**2, axis=-1))
    flat = N.reshape(N.shape[0], N.shape[1], -1)
    gram = flat @ np.swapaxes(flat, 1, 2)
    by_gram = np.sqrt(np.maximum(np.linalg.eigvalsh(gram)[:, -1], 0.0))
    s = np.minimum(by_slices, by_gram)  # rigorous: ‖N(u)‖ <= s ‖u‖ (bounds.coriolis_gain)
    with np.errstate(divide="ignore"):
        limits[good] = np.where(s > 0, 1.0 / np.where(s > 0, s, 1.0), math.inf)
    return limits


def _point_samples(robot: ElasticRobot, q: np.ndarray) -> SampleSet:
    slices = coriolis_slices(robot, q)
    D = 0.5 * (slices + slices.transpose(0, 2, 1))
    return SampleSet(q[None].copy(), robot.B1(q)[None], D[None])


def _sharp_min_speed(robot, bounds: RobotBounds, k1: float, beta0: float):
    """min_q ρ(q) over the bounds' configurations and local searches from the worst two;
    also the sample set with the configuration the searches found added."""
    samples = bounds.sample_set
    limits = speed_limits(samples, k1, beta0)
    smallest = float(np.min(limits))
    if bounds.exact or smallest == 0.0 or math.isinf(smallest):
        return smallest, samples
    lower, upper, sampled = bounds.lower, bounds.upper, np.array(bounds.sampled)
    starts = samples.q[np.argsort(limits)[:_SHARP_STARTS]]

    def limit_at(q):
        return float(speed_limits(_point_samples(robot, q), k1, beta0)[0])

    # ρ to 1e-6 is ample beside the 5 % margin; each evaluation costs n + 1 dynamics calls.
    refined, at = local_minimum(limit_at, starts, lower, upper, sampled, tolerance=1e-6,
                          evaluations=400)  # fmt: skip
    if refined >= smallest:
        return smallest, samples
    point = _point_samples(robot, at)
    extended = SampleSet(
        np.vstack([samples.q, point.q]),
        np.concatenate([samples.B1, point.B1]),
        np.concatenate([samples.D, point.D]),
    )
    return refined, extended


def _bisect_k1(samples: SampleSet, beta0: float, speed: float, lowest: float) -> float:
    """Smallest k1 (to 1e-6 relative) with min_q ρ(q) >= ``speed`` over ``samples``.

    Configurations that cannot decide a trial k' < k are skipped: from A(k') = (k'/k) A(k) -
    β0 (1 - k'/k) I and I ⪯ A(k) / λm(A(k)), A(k') ⪰ c A(k) with
    c = k'/k - β0 (1 - k'/k) / λm(A(k)), so every norm of N shrinks by c at most and
    ρ(q; k') >= c ρ(q; k): a configuration with c ρ(q; k) >= ``speed`` meets it at k'.
    """
    low, high = lowest, 2.0 * lowest
    for _ in range(200):  # bracket
        limits = speed_limits(samples, high, beta0)
        if np.min(limits) >= speed:
            break
        low, high = high, 2.0 * high
    else:
        return math.inf
    reference_k1 = np.full(len(samples), high)
    reference_limit = limits
    smallest = samples.eigenvalues[:, 0]
    while high - low > 1e-6 * high:
        middle = math.sqrt(low * high)
        ratio = middle / reference_k1
        c = ratio - beta0 * (1.0 - ratio) / (reference_k1 * smallest - beta0)
        with np.errstate(invalid="ignore"):
            unsure = ~((c > 0) & (c * reference_limit >= speed))
        limits = speed_limits(samples.subset(unsure), middle, beta0)
        if limits.size == 0 or np.min(limits) >= speed:
            high = middle
            reference_k1[unsure] = middle
            reference_limit[unsure] = limits
        else:
            low = middle
    return high


# ---------------------------------------------------------------------------------- α1, β0
def _alpha1(alpha1, reference, t_final, trajectory, n) -> tuple[float, str]:
    if alpha1 is not None:
        return as_number(alpha1, "alpha1", " [rad/s]", positive=True), "given"
    if reference is None and trajectory is None:
        raise ArgumentError(
            "alpha1 (the bound on the link speed ‖q1'‖ [rad/s]) is needed: give alpha1, or a "
            "reference (with t_final) or a trajectory to take the peak link speed from"
        )
    if reference is not None:
        reference = as_reference(reference, n)
        if t_final is None:
            if trajectory is None:
                raise ArgumentError(
                    "t_final [s] is needed to take alpha1 from the reference's peak speed over "
                    "[0, t_final]"
                )
            t_final = float(trajectory.t[-1])
        t_final = as_number(t_final, "t_final", " [s]", positive=True)
        times = np.linspace(0.0, t_final, _ALPHA1_TIMES)
        speeds = np.linalg.norm(reference.evaluate_many(times)[:, 1], axis=1)
        where = f"the reference's link speed ‖qd'‖ over [0, {t_final:g}] s"
    else:
        speeds = np.linalg.norm(trajectory.q1_dot, axis=1)  # measured on the plant run
        where = f"the trajectory's link speed ‖q1'‖ over [0, {float(trajectory.t[-1]):g}] s"
    peak = float(np.max(speeds))
    if not peak > 0:
        raise ArgumentError(f"the peak of {where} is 0, which gives no alpha1: give alpha1 [rad/s]")
    value = peak * (1.0 + ALPHA1_MARGIN)
    return value, f"peak {peak:.6g} rad/s of {where}, plus {ALPHA1_MARGIN:.0%}"


def _trajectory_problems(trajectory: SimulationResult, alpha1, bounds: RobotBounds) -> list:
    problems = []
    speed = np.linalg.norm(trajectory.q1_dot, axis=1)
    worst = int(np.argmax(speed))
    if speed[worst] > alpha1 * (1.0 + _TRAJECTORY_SLACK):
        problems.append(
            f"the trajectory's link speed ‖q1'‖ reaches {speed[worst]:.6g} rad/s at t = "
            f"{trajectory.t[worst]:.6g} s, above alpha1 = {alpha1:.6g} rad/s"
        )
    q1 = trajectory.q1
    for j, name in enumerate(bounds.joint_names):
        full_turn = bounds.upper[j] - bounds.lower[j] >= 2 * math.pi - 1e-12
        if not bounds.sampled[j] or full_turn:
            continue  # B1, C1 do not depend on it, or are periodic over the range
        slack = _TRAJECTORY_SLACK * max(1.0, abs(bounds.upper[j] - bounds.lower[j]))
        low, high = float(np.min(q1[:, j])), float(np.max(q1[:, j]))
        if low < bounds.lower[j] - slack or high > bounds.upper[j] + slack:
            problems.append(
                f"joint {name!r} leaves the range [{bounds.lower[j]:.6g}, "
                f"{bounds.upper[j]:.6g}] the bounds hold over (q1 from {low:.6g} to {high:.6g})"
            )
    return problems


# ---------------------------------------------------------------------------------- certify
def certify(
    robot: ElasticRobot,
    gains: ObserverGains,
    alpha1: float | None = None,
    beta0: float | None = None,
    *,
    bound: str = "paper",
    reference=None,
    t_final: float | None = None,
    trajectory: SimulationResult | None = None,
    bounds: RobotBounds | None = None,
    k1: float | None = None,
    alpha2: float | None = None,
) -> Certificate:
    """The guarantee of Theorem 1 for ``robot`` and ``gains`` (module docstring).

    Parameters
    ----------
    robot : ElasticRobot
        The robot.
    gains : ObserverGains
        The observer's free gains; (17) holds by construction, (22) is checked.
    alpha1 : float, optional
        Bound on the link speed ‖q1'‖ in region (20) [rad/s]; by default the peak ‖qd'‖ of
        ``reference``, or else the peak ‖q1'‖ of ``trajectory``, plus 20 %.
    beta0 : float, optional
        Decrease margin of (21) [kg·m²/s]; default in the module docstring.
    bound : {"paper", "sharp"}
        Which certificate.
    reference : Reference or callable, optional
        The link reference qd(t), for the default α1.
    t_final : float, optional
        End of the span [s] over which the reference's peak speed is taken.
    trajectory : SimulationResult, optional
        A plant run: the certificate holds only if ‖q1'(t)‖ <= α1 and q1(t) stays in the
        joint range of the bounds along it.
    bounds : RobotBounds, optional
        Bounds (3), (4); by default :func:`flexobs.theory.robot_bounds` (cached).
    k1 : float, optional
        Replaces ``gains.k1`` [1/s].
    alpha2 : float, optional
        Fixes α2 [rad/s] instead of taking the largest; ``k1_min`` is then the k1 it needs.

    Returns
    -------
    Certificate

    Raises
    ------
    ArgumentError
        For a non-positive alpha1, beta0 or alpha2, an unknown ``bound``, no way to find α1,
        or bounds of another robot.
    GainError
        For a non-positive k1.
    ArgumentTypeError
        If ``robot``, ``gains`` or ``trajectory`` is of the wrong type.
    """
    if not isinstance(robot, ElasticRobot):
        raise ArgumentTypeError(f"robot must be an ElasticRobot, got {type(robot).__name__}")
    if not isinstance(gains, ObserverGains):
        raise ArgumentTypeError(f"gains must be ObserverGains, got {type(gains).__name__}")
    if bound not in BOUNDS:
        raise ArgumentError(f"bound must be one of {BOUNDS}, got {bound!r}")
    if trajectory is not None and not isinstance(trajectory, SimulationResult):
        raise ArgumentTypeError(
            f"trajectory must be a SimulationResult, got {type(trajectory).__name__}"
        )
    if k1 is not None:
        k1 = as_number(k1, "k1", " [1/s]", positive=True, error=GainError)
        gains = replace(gains, k1=k1)
    n = robot.nv
    alpha1, alpha1_source = _alpha1(alpha1, reference, t_final, trajectory, n)
    if alpha2 is not None:
        alpha2 = as_number(alpha2, "alpha2", " [rad/s]", positive=True)
    if bounds is None:
        bounds = robot_bounds(robot)
    elif not isinstance(bounds, RobotBounds):
        raise ArgumentTypeError(f"bounds must be RobotBounds, got {type(bounds).__name__}")
    elif bounds.rigid_fingerprint != robot.rigid_fingerprint():
        raise ArgumentError(
            f"bounds are for robot {bounds.robot_name!r} (rigid fingerprint "
            f"{bounds.rigid_fingerprint}), not for {robot.name!r} ({robot.rigid_fingerprint()})"
        )
    P1, P3, P4, H11, H32 = (gains.matrix(name, n) for name in ("P1", "P3", "P4", "H11", "H32"))
    Q1 = H11.T @ P1 + P1 @ H11  # (22)
    Q2 = H32.T @ P3 + P3 @ H32  # (22)
    lambda_Q1 = float(np.linalg.eigvalsh(0.5 * (Q1 + Q1.T))[0])
    lambda_Q2 = float(np.linalg.eigvalsh(0.5 * (Q2 + Q2.T))[0])
    eig = {name: np.linalg.eigvalsh(M) for name, M in (("P1", P1), ("P3", P3), ("P4", P4))}
    k1, k2 = float(gains.k1), float(gains.k2)
    B1m, B1M, C1M = bounds.B1m, bounds.B1M, bounds.C1M
    if beta0 is None:
        beta0 = min(0.5 * k1 * B1m, 0.5 * lambda_Q1, 0.5 * lambda_Q2, k2 * eig["P4"][0])
        beta0_source = "min(½ k1 B1m, ½ λm(Q1), ½ λm(Q2), k2 λm(P4))"
        if not beta0 > 0:  # only when (22) fails; reported below
            beta0 = 0.5 * k1 * B1m
            beta0_source = "½ k1 B1m ((22) fails)"
    else:
        beta0 = as_number(beta0, "beta0", " [kg·m²/s]", positive=True)
        beta0_source = "given"
    gamma1 = 0.5 * min(eig["P1"][0], B1m, eig["P3"][0], eig["P4"][0])  # (23)
    gamma2 = 0.5 * max(eig["P1"][-1], B1M, eig["P3"][-1], eig["P4"][-1])  # (23)
    gamma3 = min(0.5 * lambda_Q1, beta0, 0.5 * lambda_Q2, k2 * eig["P4"][0])  # (24)
    rate = gamma3 / (2.0 * gamma2)

    if bound == "paper":
        largest, k1_any, needs = _paper_region(k1, alpha1, beta0, B1m, C1M)
    else:
        largest, k1_any, needs = _sharp_region(robot, bounds, k1, alpha1, beta0)
    alpha2, k1_min, problems = _certified_region(bound, k1, alpha1, alpha2, beta0, largest,
                                                 k1_any, needs)  # fmt: skip
    for name, value in (("Q1 = H11ᵀ P1 + P1 H11", lambda_Q1), ("Q2 = H32ᵀ P3 + P3 H32", lambda_Q2)):
        if not value > 0:
            problems.append(
                f"condition (22) fails: {name} is not positive definite (smallest eigenvalue "
                f"{value:.6g})"
            )
    if trajectory is not None:
        problems += _trajectory_problems(trajectory, alpha1, bounds)
    radius = alpha2 * math.sqrt(B1m / (2.0 * gamma2)) if alpha2 > 0 else 0.0
    if lambda_Q1 <= 0 or lambda_Q2 <= 0:
        radius, rate = 0.0, 0.0
    return Certificate(
        bound=bound,
        robot_name=robot.name,
        B1m=B1m,
        B1M=B1M,
        C1M=C1M,
        bounds_exact=bounds.exact,
        k1=k1,
        k2=k2,
        alpha1=alpha1,
        alpha1_source=alpha1_source,
        alpha2=float(alpha2),
        beta0=float(beta0),
        beta0_source=beta0_source,
        k1_min=float(k1_min),
        k1_any_region=float(k1_any),
        lambda_Q1=lambda_Q1,
        lambda_Q2=lambda_Q2,
        gamma1=float(gamma1),
        gamma2=float(gamma2),
        gamma3=float(gamma3),
        rate=float(rate),
        radius=float(radius),
        holds=not problems,
        explanation="; ".join(problems),
    )


def _certified_region(bound, k1, alpha1, alpha2, beta0, largest, k1_any, needs):
    """(α2 certified, k1_min, problems) from the largest α2 allowed and a requested one."""
    problems = []
    if alpha2 is None:  # the largest region
        alpha2 = max(largest, 0.0)
        if not alpha2 > 0:
            k1_min = k1_any
            problems.append(
                f"k1 = {k1:.6g} 1/s is too small for any region: the {bound} certificate needs "
                f"k1 > {k1_any:.6g} 1/s at alpha1 = {alpha1:.6g} rad/s, beta0 = {beta0:.6g}"
                + (" ((β0 + C1M α1) / B1m, bound (21) at α2 = 0)" if bound == "paper" else "")
            )
        elif bound == "sharp" and not math.isinf(alpha2):
            k1_min = k1  # α2 is the largest (*) allows at this k1
        else:
            k1_min = needs(alpha2)
        return alpha2, k1_min, problems
    k1_min = needs(alpha2)
    if not alpha2 <= largest:
        problems.append(
            f"k1 = {k1:.6g} 1/s is below k1_min = {k1_min:.6g} 1/s, what the {bound} "
            f"certificate needs for alpha2 = {alpha2:.6g} rad/s"
        )
        alpha2 = 0.0  # nothing is certified
    return alpha2, k1_min, problems


def _paper_region(k1, alpha1, beta0, B1m, C1M):
    """Largest α2 of (21), k1_any_region, and α2 -> bound (21)."""
    k1_any = (beta0 + C1M * alpha1) / B1m  # (21) at α2 = 0

    def needs(alpha2: float) -> float:
        return (beta0 + C1M * (alpha1 + alpha2)) / B1m if C1M > 0 else beta0 / B1m  # (21)

    if C1M == 0.0:
        return (math.inf if k1 * B1m >= beta0 else 0.0), k1_any, needs
    return (k1 * B1m - beta0) / C1M - alpha1, k1_any, needs  # (21) solved for α2


def _sharp_region(robot, bounds: RobotBounds, k1, alpha1, beta0):
    """Largest α2 of (*), k1_any_region, and α2 -> the smallest k1 meeting (*)."""
    widen = 1.0 + bounds.safety_margin
    smallest, samples = _sharp_min_speed(robot, bounds, k1, beta0)
    largest = smallest / widen - alpha1
    lowest = beta0 / float(np.min(samples.eigenvalues[:, 0]))  # A singular below

    if bounds.C1M == 0.0:  # exact: C1 = 0, (*) holds at every speed once k1 B1 - β0 I ⪰ 0
        return largest, lowest, lambda alpha2: lowest

    def smallest_k1(speed: float) -> float:
        """The smallest k1 whose sampled min ρ / widen exceeds ``speed`` (bisection)."""
        return _bisect_k1(samples, beta0, widen * speed, lowest)

    def needs(alpha2: float) -> float:
        return math.inf if math.isinf(alpha2) else smallest_k1(alpha1 + alpha2)

    return largest, smallest_k1(alpha1), needs
