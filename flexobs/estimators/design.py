"""Gain design for real sensors: the free gains of (17) chosen to keep the noise response small.

:func:`design_gains` picks k1, k2 (shared by all joints) and diagonal P1, P3, P4, H11, H31, H32
(one entry per joint) that minimise the predicted steady-state velocity error of the sampled
observer (:mod:`.noise`), subject to

- conditions (17), which :class:`.gains.ObserverGains` applies, and (22): positive diagonal
  P1, P3, P4 with positive H11 and H32 make Q1 = 2 P1 H11 and Q2 = 2 P3 H32 positive definite
  (H31 may take either sign), checked again by the gains' own validation;
- a slowest decay rate of the discretised error dynamics of at least ``rate`` [1/s];
- stability of the AB2-sampled observer at the sample period with a margin: every eigenvalue of
  the error map inside the unit circle at ``period_margin`` times the period, and
  :func:`.discrete.max_sample_period` of the result at least the period.

For the exponential step (``method="exponential"``, :class:`.discrete.StreamingObserver`)
the sampled error dynamics are e^{hA}: stable whenever the continuous ones are, at any period,
with the continuous rate. The period constraint is replaced by one against aliasing: no error
mode may oscillate faster than the Nyquist rate (|Im λ| h < π, per joint in the search and on
the coupled robot at the end). Real, overdamped modes may be as fast as the sampled noise
response allows, far beyond 1 / h: the link pair may be matched to the spring (P1 ≈ K) even on
the PUMA's wrist, whose locked-motor frequency sqrt(K (B1⁻¹)_66) ≈ 5000 rad/s is 5 / h, which
cancels (P1 - K) B1⁻¹ d, the path by which a link-encoder error d drives (10.2). The noise
response is that of the step's exact discrete map with the readings linear between samples
(:mod:`.noise`): a fast mode follows each new noisy sample, and the map says how much that
costs. The per-joint search uses that map (4 states per joint, φ-functions by vectorised
scaling and squaring).

The objective is the sum over joints of (link RMS / paper link RMS)² + (motor RMS / paper motor
RMS)², each joint's RMS normalised by what the robot's default gains
(:func:`.catalogue.default_gains`) give on that joint, so that every joint and both velocities
weigh alike whatever their scale.

How it searches (what is approximate). At rest the Jacobian of (10) couples the joints only
through the link inverse mass matrix B1⁻¹(q). The inner search replaces it by its diagonal: each
joint j becomes a 1-DOF elastic joint with inverse link inertia (B1⁻¹)_jj (the other links free),
stiffness K_jj, rotor inertia B3_jj and the gravity stiffness ∂FD_j/∂q_j, taken at the two
configurations with the smallest and largest (B1⁻¹)_jj. For that model the error recursion of
the AB2 step is written out (4 states and 4 history states per joint) and its steady-state
covariance is summed by doubling (Σ ← Σ + Φ Σ Φᵀ, Φ ← Φ², up to a span of 20 / rate), for
hundreds of candidates at once. Per joint the free gains are searched in the coordinates of the
error poles: the link pair s² + (k1 + H11) s + (P1 (B1⁻¹)_jj + k1 H11) and the motor pair
s² + (k2 + H32) s + (P3 / P4 + k2 H32), each as a natural frequency and a damping ratio (log
scale), with H31 = -η K_jj / (B3_jj k2) coupling the two (η = 1 cancels the spring term of a
link-encoder error in (10.4)), and ln P4 (P3 / P4 is set by the motor pair; P3 / P1 scales the
coupling H12 = -H31 P3 / P1 of (17)). A seeded random search, then three rounds of shrinking
random perturbations around the best, per joint; k1 and k2 on a 4 x 4 log grid from 1 to
1000 1/s, then halved and doubled around the best pair, so k1, k2 >= 0.5 1/s (the floor is a
choice: k1 sets Theorem 1's region of attraction (21), and the noise alone would drive it
down). The result is then checked on the full robot: its prediction
(:func:`.noise.predict_error`, all joints coupled, the default configurations), its slowest
rate and :func:`.discrete.max_sample_period`; if the coupled robot misses the rate or the
period, the search is repeated with a larger margin. Quantization is modelled as white noise
(:mod:`.noise`); on slow motions the prediction is pessimistic.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from numbers import Integral, Real

import numpy as np
import pinocchio as pin

from ..errors import ArgumentError, ArgumentTypeError, GainError
from ..model.reference import ConstantReference
from ..model.robot import ElasticRobot
from ..sensors import Sensors
from .catalogue import default_gains
from .discrete import max_sample_period, sampled_configurations
from .gains import ObserverGains
from .noise import NoisePrediction, predict_error
from .observer import Observer

__all__ = ["GainDesign", "design_gains", "DESIGN_METHODS"]

#: Steps of :class:`.discrete.StreamingObserver` that gains can be designed for.
DESIGN_METHODS = ("ab2", "exponential")

#: The covariance sum runs to 2^d samples with 2^d h rate >= this (d doublings): the modes'
#: remainder is then below e^(-2 x this) of the sum.
_SUM_SPAN = 20.0
#: Rates below this [1/s] are summed as if this (the paper's gains decay at about 1 1/s).
_SLOWEST_SUMMED = 0.05
#: The half-width [in ln] of the first random search around the centre of each parameter.
#: h x the locked-motor frequency below which the spring-matched link poles are in reach.
_MATCHED_FREQUENCY = 0.3
_SPREAD = np.array([3.0, 2.0, 3.0, 2.0, 1.5, 3.0])


@dataclass(frozen=True)
class GainDesign:
    """Gains designed for given sensors, with predictions before and after.

    Attributes
    ----------
    gains : ObserverGains
        The designed gains (k1, k2 scalars; P1, P3, P4, H11, H31, H32 vectors of shape (n,)).
    paper : NoisePrediction or None
        The prediction with the robot's default gains (:func:`.catalogue.default_gains`);
        None if those are unstable at the sample period (then no steady state exists).
    designed : NoisePrediction
        The prediction with the designed gains.
    rate : float
        Slowest decay rate of the designed gains' discretised error dynamics [1/s].
    max_sample_period : float
        The largest sample period at which the designed gains' sampled observer is stable, for
        ``method`` [s]: inf for the exponential step.
    sample_period : float
        The period designed for [s].
    required_rate : float
        The rate asked for [1/s].
    joint_names : tuple of str
    seconds : float
        Wall time of the design [s].
    method : str
        The step of :class:`.discrete.StreamingObserver` the gains are designed for (and
        ``paper`` and ``designed`` predicted for): an estimator built from the design uses it.
    """

    gains: ObserverGains
    paper: NoisePrediction | None
    designed: NoisePrediction
    rate: float
    max_sample_period: float
    sample_period: float
    required_rate: float
    joint_names: tuple
    seconds: float
    method: str = "ab2"

    def report(self) -> str:
        """A short text table: per joint the predicted RMS before and after, rate and period."""
        width = max(12, *(len(name) for name in self.joint_names))
        lines = [
            f"Gains designed for h = {self.sample_period:g} s (predicted steady-state RMS of the "
            "velocity estimates, [rad/s])",
            f"{'joint':<{width}} {'link paper':>11} {'link design':>12} {'motor paper':>12} "
            f"{'motor design':>13}",
        ]
        for j, name in enumerate(self.joint_names):
            before = (
                (f"{self.paper.link_rms[j]:11.3g}", f"{self.paper.motor_rms[j]:12.3g}")
                if self.paper is not None
                else (f"{'unstable':>11}", f"{'unstable':>12}")
            )
            lines.append(
                f"{name:<{width}} {before[0]} {self.designed.link_rms[j]:12.3g} {before[1]} "
                f"{self.designed.motor_rms[j]:13.3g}"
            )
        g = self.gains
        paper_rate = f"{self.paper.slowest_rate:.3g}" if self.paper is not None else "-"
        lines += [
            f"k1 = {g.k1:.4g} 1/s, k2 = {g.k2:.4g} 1/s",
            f"slowest rate {self.rate:.3g} 1/s (asked {self.required_rate:g}; paper gains "
            f"{paper_rate})",
            f"stable for sample periods up to {self.max_sample_period:.4g} s (AB2 step)"
            if self.method == "ab2"
            else "exponential step: stable at any sample period (the linear part is exact)",
            "approximate: quantization taken as white noise (pessimistic on slow motions); error "
            "dynamics linearised at rest; the search decouples the joints through diag(B1^-1)",
        ]
        return "\n".join(lines)


# ---------------------------------------------------------------------- per-joint model
@dataclass(frozen=True)
class _Joint:
    """A joint as a 1-DOF elastic joint at two configurations (module docstring)."""

    inv_b: np.ndarray  # (c,) (B1⁻¹)_jj [1/(kg·m²)]
    gravity: np.ndarray  # (c,) ∂FD_j/∂q_j at rest [1/s²]
    K: float  # [N·m/rad]
    B3: float  # [kg·m²]
    noise: np.ndarray  # (3,) link, motor, torque standard deviations [rad, rad, N·m]
    cross: np.ndarray  # (c,) std of the other joints' spring noise in ξ2_j' [rad/s²]


def _joints(robot: ElasticRobot, sensors: Sensors, configurations: np.ndarray,
            h_design: float = math.inf) -> list[_Joint]:  # fmt: skip
    n = robot.nv
    link_noise, motor_noise = sensors.equivalent_noise(robot.joint_names, robot.joint_types)
    torque_noise = sensors.for_joints(robot.joint_names, robot.joint_types).torque_noise
    model = robot.model
    data = model.createData()
    zero = np.zeros(n)
    inv_b = np.empty((len(configurations), n))
    gravity = np.empty((len(configurations), n))
    cross = np.empty((len(configurations), n))
    for index, q in enumerate(configurations):
        # At rest (ElasticRobot.rest_state, the linearisation of noise.predict_error): the
        # springs hold the links, τ̂ = h(q), so FD = 0 and ∂FD/∂q = -B1⁻¹ ∂h/∂q below.
        pin.computeABADerivatives(model, data, q, zero, robot.rest_state(q)[1])
        minv = np.array(data.Minv)
        minv = np.triu(minv) + np.triu(minv, 1).T  # Pinocchio fills the upper triangle
        inv_b[index] = np.diag(minv)
        # Coupling the decoupled model would miss: a link-encoder error d_i of another joint
        # enters ξ2_j' as (B1⁻¹)_ji (P1_i - K_i) d_i (10.2), white noise of this standard
        # deviation. Joints whose locked-motor frequency sqrt(K_i (B1⁻¹)_ii) is within reach of
        # the sampled observer get P1_i ≈ K_i (_search_joint) and add nothing; the others (the
        # wrist) keep P1_i ≪ K_i and add (B1⁻¹)_ji K_i d_i.
        # (h_design = 0: the exponential step, which follows any frequency: every joint matched.)
        unmatched = np.sqrt(np.diag(robot.K) * np.diag(minv)) * h_design > _MATCHED_FREQUENCY
        spring = minv * (np.diag(robot.K) * link_noise * unmatched)[None, :]
        np.fill_diagonal(spring, 0.0)
        cross[index] = np.sqrt(np.sum(spring**2, axis=1))
        gravity[index] = np.diag(np.array(data.ddq_dq))
    joints = []
    for j in range(n):
        pick = [int(np.argmin(inv_b[:, j])), int(np.argmax(inv_b[:, j]))]
        joints.append(
            _Joint(
                inv_b=inv_b[pick, j],
                gravity=gravity[pick, j],
                K=float(robot.K[j, j]),
                B3=float(robot.B3[j, j]),
                noise=np.array([link_noise[j], motor_noise[j], torque_noise[j]], dtype=float),
                cross=cross[pick, j],
            )
        )
    return joints


def _gains_from_poles(theta: np.ndarray, k1: float, k2: float, joint: _Joint) -> np.ndarray:
    """(H11, P1, H32, P3, H31, P4) of shape (N, 6) from the search coordinates θ (N, 6).

    θ = (ln ω_link, ln ζ_link, ln ω_motor, ln ζ_motor, η, ln P4); NaN where (22) or P > 0
    fails.
    """
    inv_b = float(np.mean(joint.inv_b))
    w_link, z_link = np.exp(theta[:, 0]), np.exp(theta[:, 1])
    w_motor, z_motor = np.exp(theta[:, 2]), np.exp(theta[:, 3])
    H11 = 2.0 * z_link * w_link - k1
    P1 = (w_link**2 - k1 * H11) / inv_b
    H32 = 2.0 * z_motor * w_motor - k2
    P4 = np.exp(theta[:, 5])
    P3 = (w_motor**2 - k2 * H32) * P4
    H31 = -theta[:, 4] * joint.K / (joint.B3 * k2)
    out = np.stack([H11, P1, H32, P3, H31, P4], axis=1)
    bad = (H11 <= 0) | (P1 <= 0) | (H32 <= 0) | (P3 <= 0)
    out[bad] = np.nan
    return out


def _joint_matrices(gains: np.ndarray, k1: float, k2: float, joint: _Joint, c: int):
    """Batched A (N, 4, 4), B (N, 4, 4) of one joint's (10) at configuration ``c``."""
    H11, P1, H32, P3, H31, P4 = gains.T
    inv_b, gravity, K, B3 = joint.inv_b[c], joint.gravity[c], joint.K, joint.B3
    H12 = -H31 * P3 / P1  # (17)
    H42t = P3 / P4 - K / B3 + k2 * H32  # H̃42 = H42 + k2 H32, H42 = P4⁻¹ P3 - B3⁻¹ K (17)
    N = gains.shape[0]
    A = np.zeros((N, 4, 4))
    A[:, 0, 0] = -(k1 + H11)  # (10.1): ξ2 + k1 e1 + H11 e1 + H12 e3
    A[:, 0, 1] = 1.0
    A[:, 0, 2] = -H12
    A[:, 1, 0] = -(P1 * inv_b + k1 * H11)  # (10.2), H21 = P1, H22 = K cancels the ξ3 terms
    A[:, 1, 2] = -k1 * H12
    A[:, 2, 0] = -H31  # (10.3)
    A[:, 2, 2] = -(k2 + H32)
    A[:, 2, 3] = 1.0
    A[:, 3, 0] = -k2 * H31  # (10.4), H̃41 = k2 H31
    A[:, 3, 2] = -(K / B3 + H42t)
    B = np.zeros((N, 4, 4))  # columns: link reading, motor reading, other joints, torque
    B[:, 0, 0] = k1 + H11
    B[:, 0, 1] = H12
    B[:, 1, 0] = (P1 - K) * inv_b + k1 * H11 + gravity
    B[:, 1, 1] = K * inv_b + k1 * H12
    B[:, 2, 0] = H31
    B[:, 2, 1] = k2 + H32
    B[:, 3, 0] = K / B3 + k2 * H31
    B[:, 3, 1] = H42t
    B[:, 1, 2] = 1.0  # the other joints' spring noise (_joints)
    B[:, 3, 3] = 1.0 / B3
    return A, B


def _ab2_moduli(eigenvalues: np.ndarray, h: float) -> np.ndarray:
    """Largest root modulus of ζ² - (1 + 3z/2) ζ + z/2 = 0 for z = h λ, per λ (any shape)."""
    z = h * eigenvalues
    b = 1.0 + 1.5 * z
    root = np.sqrt(b * b - 2.0 * z + 0j)
    return np.maximum(np.abs(0.5 * (b + root)), np.abs(0.5 * (b - root)))


#: Exponential step: the largest |Im λ| h of an error mode, as a fraction of π (the Nyquist
#: rate π / h): an oscillating mode faster than that aliases.
_ALIAS_FRACTION = 1.0

#: Taylor terms of the φ-functions once the matrix is scaled to norm <= 1/2 (remainder of
#: the order of 0.5^13 / 14! < 1e-14).
_TAYLOR_TERMS = 12


def _batched_phi(X: np.ndarray):
    """e^X, φ1(X), φ2(X) for a batch of small matrices X (N, m, m), by scaling and squaring.

    Each X is scaled by 2^-s to a 1-norm of at most 1/2, the three series are summed there
    (Horner, :data:`_TAYLOR_TERMS` terms), and undone by the doubling identities
    e^{2X} = (e^X)², φ1(2X) = φ1(X) (e^X + I) / 2, φ2(2X) = (φ1(X)² + 2 φ2(X)) / 4, with s per
    matrix. (scipy.linalg.expm loops over a batch in Python; this is vectorised.)
    """
    N, m, _ = X.shape
    norm = np.abs(X).sum(axis=1).max(axis=1)
    with np.errstate(divide="ignore"):
        squarings = np.where(norm > 0.5, np.ceil(np.log2(np.maximum(norm, 1e-300) / 0.5)), 0)
    squarings = squarings.astype(int)
    Y = X * np.exp2(-squarings)[:, None, None]
    eye = np.broadcast_to(np.eye(m), (N, m, m))
    # φ2(Y) = Σ_k Y^k / (k + 2)!, Horner from the highest term; then φ1 = I + Y φ2, e = I + Y φ1
    phi2 = eye / math.factorial(_TAYLOR_TERMS + 2)
    for k in range(_TAYLOR_TERMS - 1, -1, -1):
        phi2 = eye / math.factorial(k + 2) + Y @ phi2
    phi1 = eye + Y @ phi2
    exp = eye + Y @ phi1
    for step in range(int(squarings.max(initial=0))):
        active = (squarings > step)[:, None, None]
        new_phi2 = 0.25 * (phi1 @ phi1 + 2.0 * phi2)
        new_phi1 = 0.5 * (phi1 @ exp + phi1)
        new_exp = exp @ exp
        phi2 = np.where(active, new_phi2, phi2)
        phi1 = np.where(active, new_phi1, phi1)
        exp = np.where(active, new_exp, exp)
    return exp, phi1, phi2


def _exponential_maps(A: np.ndarray, B: np.ndarray, h: float, k1: float, k2: float):
    """Batched Φ (N, 4, 4), Γ (N, 4, 4) and D (N, 2, 4) of the exponential step (noise.py).

    ξ_{k+1} = Φ ξ_k + Γ0 w_k + Γ1 w_{k+1} + Γ_u m_k with Φ = e^{hA}, Γ1 = h φ2 B_w,
    Γ0 = h (φ1 - φ2) B_w, Γ_u = h φ1 B_u (the readings and the other joints' spring noise w
    linear between samples, the torque held); in s_k = ξ_k - Γ1 w_k the inputs are
    Γ = (Φ Γ1 + Γ0, Γ_u) and the velocity errors C s_k + D w_k with D = C Γ1 + E_w.
    """
    N = A.shape[0]
    Phi, phi1, phi2 = _batched_phi(h * A)
    Gamma1 = h * phi2 @ B[:, :, :3]
    Gamma = np.concatenate([Phi @ Gamma1 + (h * phi1 - h * phi2) @ B[:, :, :3],
                            h * phi1 @ B[:, :, 3:]], axis=2)  # fmt: skip
    # x̂2 = ξ2 + k1 (y1 - ξ1), x̂4 = ξ4 + k2 (y2 - ξ3)  (9): rows of C and E_w
    C = np.array([[-k1, 1.0, 0.0, 0.0], [0.0, 0.0, -k2, 1.0]])
    E_w = np.array([[k1, 0.0, 0.0, 0.0], [0.0, k2, 0.0, 0.0]])
    D = np.einsum("ai,nij->naj", C, np.concatenate([Gamma1, np.zeros((N, 4, 1))], axis=2)) + E_w
    return Phi, Gamma, D


def _evaluate(gains, k1, k2, joint: _Joint, h: float, rate: float, margin: float,
              method: str = "ab2"):  # fmt: skip
    """Per candidate: link and motor variances (N, 2), summed over the configurations, and the
    slowest discrete rate (N,); variances are inf where a constraint fails."""
    if method == "exponential":
        return _evaluate_exponential(gains, k1, k2, joint, h, rate, margin)
    N = gains.shape[0]
    valid = np.all(np.isfinite(gains), axis=1)
    safe = np.where(valid[:, None], gains, 1.0)
    variances = np.zeros((N, 2))
    slowest = np.full(N, np.inf)
    eye = np.eye(4)
    for c in range(joint.inv_b.size):
        A, B = _joint_matrices(safe, k1, k2, joint, c)
        lam = np.linalg.eigvals(A)
        radius = _ab2_moduli(lam, h).max(axis=1)
        with np.errstate(divide="ignore"):
            slowest = np.minimum(slowest, -np.log(radius) / h)
        stable_margin = _ab2_moduli(lam, margin * h).max(axis=1) < 1.0
        valid &= stable_margin & (np.max(lam.real, axis=1) < 0.0)
        # Φ = [[I + 3h/2 A, -h/2 I], [A, 0]], Γ = [[3h/2 B_y, h B_u], [B_y, 0]] (noise.py)
        Phi = np.zeros((N, 8, 8))
        Phi[:, :4, :4] = eye + 1.5 * h * A
        Phi[:, :4, 4:] = -0.5 * h * eye
        Phi[:, 4:, :4] = A
        W = np.array([joint.noise[0], joint.noise[1], joint.cross[c], joint.noise[2]]) ** 2
        Gamma = np.zeros((N, 8, 4))
        Gamma[:, :4, :3] = 1.5 * h * B[:, :, :3]
        Gamma[:, :4, 3] = h * B[:, :, 3]
        Gamma[:, 4:, :3] = B[:, :, :3]
        sigma = np.einsum("nik,k,njk->nij", Gamma, W, Gamma)
        power = np.where(valid[:, None, None], Phi, 0.0)
        span = _SUM_SPAN / (h * max(rate, _SLOWEST_SUMMED))
        for _ in range(max(8, math.ceil(math.log2(span)))):
            sigma = sigma + power @ sigma @ power.transpose(0, 2, 1)
            power = power @ power
        # x̂2 = ξ2 + k1 (y1 - ξ1), x̂4 = ξ4 + k2 (y2 - ξ3)  (9)
        link = sigma[:, 1, 1] - 2 * k1 * sigma[:, 0, 1] + k1**2 * sigma[:, 0, 0] + k1**2 * W[0]
        motor = sigma[:, 3, 3] - 2 * k2 * sigma[:, 2, 3] + k2**2 * sigma[:, 2, 2] + k2**2 * W[1]
        variances[:, 0] += link
        variances[:, 1] += motor
    valid &= slowest >= rate
    variances[~valid] = np.inf
    return variances, slowest


def _evaluate_exponential(gains, k1, k2, joint: _Joint, h: float, rate: float, margin: float):
    """:func:`_evaluate` for the exponential step: stable whenever A is; rate min(-Re λ); no
    oscillating mode above 1 / ``margin`` of the Nyquist rate."""
    N = gains.shape[0]
    valid = np.all(np.isfinite(gains), axis=1)
    safe = np.where(valid[:, None], gains, 1.0)
    variances = np.zeros((N, 2))
    slowest = np.full(N, np.inf)
    for c in range(joint.inv_b.size):
        A, B = _joint_matrices(safe, k1, k2, joint, c)
        lam = np.linalg.eigvals(A)
        # |e^{hλ}| = e^{h Re λ}: the discrete rate is the continuous one.
        slowest = np.minimum(slowest, -np.max(lam.real, axis=1))
        valid &= np.max(lam.real, axis=1) < 0.0
        # No oscillating error mode beyond the Nyquist rate (_ALIAS_FRACTION): the discrete map
        # would alias it (a mode near 2π / h looks slow and calm at the samples while it rings
        # between them, driven by the readings' curvature between samples, which the noise
        # model does not see). Real (overdamped) modes may be as fast as the noise allows.
        valid &= np.max(np.abs(lam.imag), axis=1) * h * margin < _ALIAS_FRACTION * math.pi
        A = np.where(valid[:, None, None], A, 0.0)  # no exponential of an unstable candidate
        Phi, Gamma, D = _exponential_maps(A, B, h, k1, k2)
        W = np.array([joint.noise[0], joint.noise[1], joint.cross[c], joint.noise[2]]) ** 2
        sigma = np.einsum("nik,k,njk->nij", Gamma, W, Gamma)
        power = np.where(valid[:, None, None], Phi, 0.0)
        span = _SUM_SPAN / (h * max(rate, _SLOWEST_SUMMED))
        for _ in range(max(8, math.ceil(math.log2(span)))):
            sigma = sigma + power @ sigma @ power.transpose(0, 2, 1)
            power = power @ power
        direct = np.einsum("nak,k,nak->na", D, W, D)
        variances[:, 0] += (sigma[:, 1, 1] - 2 * k1 * sigma[:, 0, 1] + k1**2 * sigma[:, 0, 0]
                            + direct[:, 0])  # fmt: skip
        variances[:, 1] += (sigma[:, 3, 3] - 2 * k2 * sigma[:, 2, 3] + k2**2 * sigma[:, 2, 2]
                            + direct[:, 1])  # fmt: skip
    valid &= slowest >= rate
    variances[~valid] = np.inf
    return variances, slowest


def _paper_variances(gains: ObserverGains, joint: _Joint, j: int, n: int, h: float,
                     method: str = "ab2"):  # fmt: skip
    """The per-joint model's variances (2,) with the default gains (for the normalisation)."""

    def entry(name):
        return gains.matrix(name, n)[j, j]

    row = np.array([[entry(name) for name in ("H11", "P1", "H32", "P3", "H31", "P4")]])
    variances, _ = _evaluate(row, gains.k1, gains.k2, joint, h, -math.inf, 1.0, method)
    return variances[0]


def _search_joint(k1, k2, joint, h, rate, margin, scale, rng, candidates, centre=None,
                  rounds=4, method="ab2"):  # fmt: skip
    """Best θ (6,), its objective and the best slowest rate seen (stable candidates)."""
    if centre is None:
        # Two starts. Generic: link poles near sqrt(K (B1⁻¹)_jj) / 4, motor near sqrt(K / B3) / 4,
        # bounded by a fraction of the Nyquist rate, at least k1, k2. Spring-matched: the link
        # pair at the locked-motor frequency sqrt(K (B1⁻¹)_jj), lightly damped (decay 1.5 x
        # rate), where P1 ≈ K cancels the spring term (P1 - K) B1⁻¹ of a link-encoder error in
        # (10.2); stable only when that frequency is well below 1 / h.
        # With the exponential step no stability bound caps the poles (the noise response does).
        nyquist = math.pi / h if method == "ab2" else math.inf
        locked = math.sqrt(joint.K * float(np.mean(joint.inv_b)))
        w_link = min(locked, 0.3 * nyquist)
        w_motor = math.log(max(min(math.sqrt(joint.K / joint.B3), 0.3 * nyquist) / 4, k2))
        damping = math.log(min(max(1.5 * rate, k1) / locked, 1.0))
        starts = [
            np.array([math.log(max(w_link / 4, k1)), -0.5, w_motor, -0.5, 0.5, 0.0]),
            np.array([math.log(locked), damping, w_motor, -0.5, 0.5, 0.0]),
        ]
        spread = _SPREAD
    else:
        starts = [centre]
        spread = _SPREAD * 0.3
    best_theta, best_value, best_rate = starts[0], math.inf, -math.inf
    for round_ in range(rounds):
        centres = starts if round_ == 0 else [best_theta]
        theta = np.vstack([c + spread * rng.uniform(-1.0, 1.0, size=(candidates, 6))
                           for c in centres])  # fmt: skip
        theta[::candidates] = centres
        gains = _gains_from_poles(theta, k1, k2, joint)
        variances, slowest = _evaluate(gains, k1, k2, joint, h, rate, margin, method)
        value = variances[:, 0] / scale[0] + variances[:, 1] / scale[1]
        finite_rate = slowest[np.isfinite(slowest) & np.all(np.isfinite(gains), axis=1)]
        if finite_rate.size:
            best_rate = max(best_rate, float(finite_rate.max()))
        index = int(np.argmin(value))
        if value[index] < best_value:
            best_value, best_theta = float(value[index]), theta[index].copy()
        spread = spread * 0.4
    return best_theta, best_value, best_rate


def _search(joints, h, rate, margin, scales, rng, budget, method="ab2"):
    """Outer grid over (k1, k2), inner per-joint searches; returns k1, k2, θ per joint.

    A coarse pass ranks a 4 x 4 log grid of (k1, k2) with half the budget, the neighbours of
    the best pair (x 0.5, x 2) are searched from its gains, and the chosen pair gets a fresh
    search with twice the budget and a polish of the best gains, joint by joint.
    """
    best_rates = np.full(len(joints), -math.inf)
    grid = np.geomspace(1.0, 1000.0, 4)
    results = {}
    small = max(budget // 2, 4)

    def total(k1, k2, centres=None, candidates=small, rounds=3):
        thetas, values = [], []
        for j, joint in enumerate(joints):
            centre = None if centres is None else centres[j]
            theta, v, r = _search_joint(k1, k2, joint, h, rate, margin, scales[j], rng,
                                        candidates, centre, rounds, method)  # fmt: skip
            best_rates[j] = max(best_rates[j], r)
            thetas.append(theta)
            values.append(v)
        return thetas, np.array(values)

    def keep(k1, k2, thetas, values):
        old = results.get((k1, k2))
        if old is not None:  # joint by joint, the better of the two
            better = values < old[1]
            thetas = [new if b else was for new, was, b in zip(thetas, old[0], better,
                                                                strict=True)]  # fmt: skip
            values = np.where(better, values, old[1])
        results[(k1, k2)] = (thetas, values)

    def chosen():
        return min(results.items(), key=lambda item: float(np.sum(item[1][1])))

    for k1 in grid:
        for k2 in grid:
            keep(k1, k2, *total(k1, k2))
    (k1, k2), (thetas, values) = chosen()
    if not math.isfinite(float(np.sum(values))):
        return None, math.inf, best_rates
    for factor1 in (0.5, 1.0, 2.0):
        for factor2 in (0.5, 1.0, 2.0):
            if factor1 != 1.0 or factor2 != 1.0:
                keep(k1 * factor1, k2 * factor2, *total(k1 * factor1, k2 * factor2, thetas))
    (k1, k2), (thetas, values) = chosen()
    keep(k1, k2, *total(k1, k2, None, 2 * budget, 5))
    keep(k1, k2, *total(k1, k2, results[(k1, k2)][0], budget, 4))
    thetas, values = results[(k1, k2)]
    return (k1, k2, thetas), float(np.sum(values)), best_rates


def _positive(value, name: str, unit: str) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, Real)
        or not (math.isfinite(value) and value > 0)
    ):
        raise ArgumentError(f"{name} must be a positive finite number {unit}, got {value!r}")
    return float(value)


def design_gains(
    robot: ElasticRobot,
    sensors: Sensors,
    sample_period: float | None = None,
    *,
    rate: float = 2.0,
    configurations=None,
    seed: int = 0,
    budget: int = 256,
    period_margin: float = 1.25,
    progress: bool = False,
    method: str = "ab2",
) -> GainDesign:
    """Design observer gains that keep the sensors' predicted velocity error small.

    Parameters
    ----------
    robot : ElasticRobot
        The robot, n joints.
    sensors : Sensors
        Quantization and noise of the encoders and the torque
        (:meth:`flexobs.Sensors.equivalent_noise`).
    sample_period : float, optional
        h [s]; by default 1 / ``sensors.sample_rate``.
    rate : float
        Required slowest decay rate of the discretised error dynamics [1/s].
    configurations : array_like, shape (m, n), optional
        Configurations [rad or m] to linearise at; default the zero configuration and 16 drawn
        over the joint range (seeded by ``seed``), as :func:`.noise.predict_error`.
    seed : int
        Seed of the random search and the default configurations.
    budget : int
        Candidates per joint per round of the random search (4 rounds per (k1, k2) pair)
        [count].
    period_margin : float
        The per-joint search asks stability at ``period_margin`` × h (>= 1); AB2 only [-].
    progress : bool
        Print one line per stage.
    method : {"ab2", "exponential"}
        The step of :class:`.discrete.StreamingObserver` the gains are designed for. With
        ``"exponential"`` the sampled error dynamics are stable whenever the continuous ones
        are, so there is no period constraint and ``period_margin`` is unused: the poles may
        lie far beyond 1 / h (P1 up to K and beyond), limited by the sampled noise response
        (in which modes that fast follow each new, noisy, sample) and by one constraint: no
        error mode oscillates faster than the Nyquist rate π / h (|Im λ| h < π, on the
        coupled robot too), since the discrete map aliases such a mode (one near 2π / h looks
        calm at the samples and rings between them).

    Returns
    -------
    GainDesign

    Raises
    ------
    SensorError
        If ``sensors`` names joints ``robot`` does not have.
    ArgumentError
        For a non-positive rate, sample period, budget or a margin below 1.
    GainError
        If no gains found reach ``rate`` with a stable sampled observer (the message gives the
        best rate found).
    """
    start = time.perf_counter()
    if not isinstance(robot, ElasticRobot):
        raise ArgumentTypeError(f"robot must be an ElasticRobot, got {type(robot).__name__}")
    if not isinstance(sensors, Sensors):
        raise ArgumentTypeError(f"sensors must be a Sensors, got {type(sensors).__name__}")
    sensors.for_joints(robot.joint_names, robot.joint_types)  # SensorError for unknown joints
    h = _positive(sensors.sample_period if sample_period is None else sample_period,
                  "sample_period", "[s]")  # fmt: skip
    rate = _positive(rate, "rate", "[1/s]")
    margin = _positive(period_margin, "period_margin", "(a factor on the sample period)")
    if margin < 1.0:
        raise ArgumentError(f"period_margin must be at least 1, got {period_margin!r}")
    if isinstance(budget, bool) or not isinstance(budget, Integral) or budget < 8:
        raise ArgumentError(f"budget must be a whole number of at least 8, got {budget!r}")
    if isinstance(seed, bool) or not isinstance(seed, Integral):
        raise ArgumentError(f"seed must be a whole number, got {seed!r}")
    if method not in DESIGN_METHODS:
        raise ArgumentError(f"method must be one of {DESIGN_METHODS}, got {method!r}")
    n = robot.nv
    if configurations is None:
        configurations = sampled_configurations(robot, 16, seed)
    configurations = np.asarray(configurations, dtype=float).reshape(-1, n)
    if method == "exponential":  # no period constraint; the margin guards the Nyquist rate
        margin = 1.0

    paper_gains = default_gains(robot)
    joints = _joints(robot, sensors, configurations, h if method == "ab2" else 0.0)
    scales = []
    for j, joint in enumerate(joints):
        variances = _paper_variances(paper_gains, joint, j, n, h, method)
        scale = np.where(np.isfinite(variances) & (variances > 0), variances, 1.0)
        scales.append(scale)
    try:
        paper = predict_error(robot, paper_gains, sensors, sample_period=h,
                              configurations=configurations, method=method)  # fmt: skip
    except ArgumentError:  # the default gains are unstable at this period
        paper = None

    rng = np.random.default_rng(seed)
    for attempt in range(4):
        best, value, best_rates = _search(joints, h, rate, margin, scales, rng, int(budget),
                                          method)  # fmt: skip
        if best is None:
            raise GainError(
                f"no gains found with a slowest rate of at least {rate:g} 1/s and a stable "
                f"observer at h = {h:g} s; the best rate found is {float(np.min(best_rates)):.4g} "
                f"1/s (joint {robot.joint_names[int(np.argmin(best_rates))]})"
            )
        k1, k2, thetas = best
        gains = _assemble(k1, k2, thetas, joints)
        try:
            designed = predict_error(robot, gains, sensors, sample_period=h,
                                     configurations=configurations, method=method)  # fmt: skip
            observer = Observer(robot, gains, ConstantReference(np.zeros(n)))
            period = max_sample_period(observer, method=method, configurations=configurations)
            if method == "exponential" and _fastest_oscillation(observer, configurations) * h >= (
                _ALIAS_FRACTION * math.pi
            ):
                period = 0.0  # an error mode rings above the Nyquist rate on the coupled robot
        except (ArgumentError, GainError):
            designed, period = None, 0.0
        if progress:
            print(f"design attempt {attempt + 1}: k1 = {k1:.4g}, k2 = {k2:.4g}, objective "
                  f"{value:.4g}, {time.perf_counter() - start:.2f} s")  # fmt: skip
        if designed is not None and designed.slowest_rate >= rate and period >= h:
            return GainDesign(
                gains=gains,
                paper=paper,
                designed=designed,
                rate=float(designed.slowest_rate),
                max_sample_period=float(period),
                sample_period=h,
                required_rate=rate,
                joint_names=tuple(robot.joint_names),
                seconds=time.perf_counter() - start,
                method=method,
            )
        margin *= 1.5  # the coupled robot missed: ask more of each joint
        rate_found = designed.slowest_rate if designed is not None else float("nan")
    raise GainError(
        f"the designed gains miss on the coupled robot: slowest rate {rate_found:.4g} 1/s (asked "
        f"{rate:g}) or stable period {period:.4g} s (needed {h:g} s; 0 for the exponential step: "
        "an error mode oscillating above the Nyquist rate) after 4 attempts"
    )


def _fastest_oscillation(observer: Observer, configurations: np.ndarray) -> float:
    """Largest |Im λ| [rad/s] of the ξ-Jacobian of (10) at rest over the configurations."""
    n = observer.n
    fastest = 0.0
    for q in configurations:
        rest, hold = observer.robot.rest_state(q)
        xi = observer.initial_state(0.0, rest, rest[0], rest[2])
        J = observer.derivative_jacobian(0.0, xi, rest[0], rest[2], hold)[:, : 4 * n]
        fastest = max(fastest, float(np.max(np.abs(np.linalg.eigvals(J).imag))))
    return fastest


def _assemble(k1, k2, thetas, joints) -> ObserverGains:
    pairs = zip(thetas, joints, strict=True)
    rows = np.vstack(
        [_gains_from_poles(theta[None, :], k1, k2, joint)[0] for theta, joint in pairs]
    )
    H11, P1, H32, P3, H31, P4 = rows.T
    return ObserverGains(
        k1=float(k1),
        k2=float(k2),
        P1=P1,
        P3=P3,
        P4=P4,
        H11=H11,
        H31=H31,
        H32=H32,
    )
