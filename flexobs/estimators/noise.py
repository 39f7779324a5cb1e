"""The estimation error that given sensors cause: observer (10) sampled, linearised, steady.

Measurement errors enter the sampled observer (:class:`.discrete.StreamingObserver`, AB2 step)
linearly once it has converged: around a configuration q at rest (the springs holding the links
against gravity), with J = ∂g/∂ξ, B_y = ∂g/∂y
and B_u = ∂ξ'/∂u the Jacobians of (10) (the ABA derivatives are Pinocchio's), the step

    ξ_{k+1} = ξ_k + h [(1 + r/2) g_k - (r/2) g_{k-1}] + h B_u ū_k,   g_k = J ξ_k + B_y y_k

at a constant period h (r = 1) is the linear recursion s_{k+1} = Φ s_k + Γ w_k of the state
s_k = (ξ_k, g_{k-1}), with

    Φ = [[I + 3h/2 J, -h/2 I], [J, 0]],   Γ = [[3h/2 B_y, h B_u], [B_y, 0]],

driven by the reading errors w_k = (n1_k, n2_k, m_k) of the link and motor encoders and the
torque. The velocity estimates are x̂ = E_ξ ξ + E_y y (9), so their errors are
C s_k + D w_k, with C = (E_ξ, 0) and D = (E_y, 0) restricted to the rows of x̂2 and x̂4.

Each reading error is modelled as white noise: the encoder's quantization as a uniform error of
one count (variance step²/12) plus its Gaussian noise, and the torque's noise
(:meth:`flexobs.Sensors.equivalent_noise`). The steady-state covariance solves the discrete
Lyapunov equation P = Φ P Φᵀ + Γ W Γᵀ (summed by doubling), and the predicted covariance of
the velocity errors is C P Cᵀ + D W Dᵀ (w_k is independent of s_k). Over several
configurations, the RMS is taken over them (the mean of the variances).

With the exponential step (``method="exponential"``) the linear error system is integrated
exactly between samples, for readings linear between them (the step's first-order hold):

    ξ_{k+1} = Φ ξ_k + Γ0 y_k + Γ1 y_{k+1} + Γ_u u_k,   Φ = e^{hJ},
    Γ1 = h φ2(hJ) B_y,   Γ0 = h (φ1(hJ) - φ2(hJ)) B_y,   Γ_u = h φ1(hJ) B_u,

with φ1, φ2 from one matrix exponential of [[hJ, I, 0], [0, 0, I], [0, 0, 0]]. The new reading
y_{k+1} enters at once (the fast modes "chase" it); in the state s_k = ξ_k - Γ1 y_k this is the
standard recursion s_{k+1} = Φ s_k + (Φ Γ1 + Γ0) y_k + Γ_u u_k, with velocity errors
C s_k + (C Γ1 + E_y) y_k: the same Lyapunov sum applies. Its stability is that of J.

What is approximate: quantization is white only while the motion crosses many counts per
sample; on a slow motion the quantization error is correlated from sample to sample (and zero
at rest), so the prediction errs on the high side there. The linearisation at rest leaves out
the Coriolis terms (small at moderate speeds) and the observer's own error (small once it has
converged). The discrete-time error dynamics are those of the AB2 step.

The static gains from a constant offset d on an encoder to the velocity estimates are
E_ξ (-J⁻¹ B_y d) + E_y d: the steady state of the error dynamics, the same in discrete and in
continuous time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from ..errors import ArgumentError, ArgumentTypeError
from ..model.reference import ConstantReference
from ..model.robot import ElasticRobot
from ..sensors import Sensors
from .discrete import DISCRETISATIONS, StreamingObserver, sampled_configurations
from .gains import ObserverGains
from .observer import Observer

__all__ = [
    "NoisePrediction",
    "predict_error",
    "error_dynamics",
    "phi_functions",
    "PREDICTED_METHODS",
]


@dataclass(frozen=True)
class NoisePrediction:
    """Predicted steady-state errors of the sampled observer's velocity estimates.

    Attributes
    ----------
    link_rms : numpy.ndarray, shape (n,)
        RMS of the link-velocity estimate error per joint [rad/s or m/s].
    motor_rms : numpy.ndarray, shape (n,)
        RMS of the motor-velocity estimate error per joint [rad/s or m/s].
    per_configuration : numpy.ndarray, shape (m, 2, n)
        The same at each configuration: rows link, motor [rad/s or m/s].
    offset_gains : numpy.ndarray, shape (2, 2, n, n)
        ``offset_gains[a, b]`` maps a constant offset on the encoders of kind b (0: link,
        1: motor) [rad] to the steady error of the velocity estimates of kind a (0: link,
        1: motor) [rad/s]; the mean over the configurations.
    slowest_rate : float
        Slowest decay rate of the discrete error dynamics over the configurations,
        -ln(spectral radius) / h [1/s].
    spectral_radius : float
        Largest modulus of an eigenvalue of Φ over the configurations (< 1: stable) [-].
    sample_period : float
        h [s].
    configurations : numpy.ndarray, shape (m, n)
        Where the observer was linearised [rad or m].
    method : str
        The discretisation predicted for ("ab2" or "exponential").
    offset_link_rms, offset_motor_rms : numpy.ndarray, shape (n,)
        The RMS velocity errors if each encoder's quantization error were a constant, uniform
        in ± step / 2 (a joint at rest reads a fixed error): the offset gains applied to
        step / sqrt(12) [rad/s]. Between the two models: a joint that crawls.
    link_noise, motor_noise, torque_noise : numpy.ndarray, shape (n,)
        The equivalent white-noise standard deviations used [rad, rad, N·m].
    """

    link_rms: np.ndarray
    motor_rms: np.ndarray
    per_configuration: np.ndarray
    offset_gains: np.ndarray
    slowest_rate: float
    spectral_radius: float
    sample_period: float
    configurations: np.ndarray
    offset_link_rms: np.ndarray
    offset_motor_rms: np.ndarray
    link_noise: np.ndarray
    motor_noise: np.ndarray
    torque_noise: np.ndarray
    method: str = "ab2"


#: Discretisations whose error recursion :func:`error_dynamics` writes out.
PREDICTED_METHODS = ("ab2", "exponential")


def _linearisation(observer: Observer, q):
    """J, B_y (4n, 2n), B_u (4n, n) of (10) at rest at ``q`` (the springs holding the links)."""
    n = observer.n
    rest, hold = observer.robot.rest_state(q)
    q, q2 = rest[0], rest[2]
    xi = observer.initial_state(0.0, rest, q, q2)
    jacobian = observer.derivative_jacobian(0.0, xi, q, q2, hold)  # (4n, 7n)
    return jacobian[:, : 4 * n], jacobian[:, 4 * n : 6 * n], jacobian[:, 6 * n : 7 * n]


def phi_functions(matrix: np.ndarray):
    """e^A, φ1(A) = A⁻¹ (e^A - I) and φ2(A) = A⁻² (e^A - I - A) of a square matrix A.

    From one exponential of [[A, I, 0], [0, 0, I], [0, 0, 0]], whose first block row is
    (e^A, φ1(A), φ2(A)): no inverse of A is formed.

    Parameters
    ----------
    matrix : numpy.ndarray, shape (m, m)
        A, dimensionless (h J for a period h and a Jacobian J) [-].

    Returns
    -------
    tuple of numpy.ndarray, each shape (m, m)
        e^A, φ1(A), φ2(A) [-].
    """
    m = matrix.shape[0]
    augmented = np.zeros((3 * m, 3 * m))
    augmented[:m, :m] = matrix
    augmented[:m, m : 2 * m] = np.eye(m)
    augmented[m : 2 * m, 2 * m :] = np.eye(m)
    top = expm(augmented)[:m]
    return top[:, :m], top[:, m : 2 * m], top[:, 2 * m :]


def error_dynamics(observer: Observer, q, sample_period: float, method: str = "ab2"):
    """The linear error recursion of the sampled observer at rest at ``q`` (module docstring).

    Parameters
    ----------
    observer : Observer
    q : array_like, shape (n,)
        Link configuration [rad or m]; the robot rests there, its springs holding the links
        against gravity (y1 = q, y2 = q + K⁻¹ h(q), u = h(q)).
    sample_period : float
        h [s].
    method : {"ab2", "exponential"}
        The step of :class:`.discrete.StreamingObserver` whose errors are written out.

    Returns
    -------
    Phi : numpy.ndarray, shape (s, s)
        s = 8 n for AB2 (ξ_k and g_{k-1}), 4 n for the exponential step (ξ_k - Γ1 y_k).
    Gamma : numpy.ndarray, shape (s, 3 n)
        Inputs (link reading error, motor reading error, torque error).
    C : numpy.ndarray, shape (2 n, s)
        Rows: link-velocity and motor-velocity estimates.
    D : numpy.ndarray, shape (2 n, 3 n)
    J : numpy.ndarray, shape (4 n, 4 n)
        The continuous-time ξ-Jacobian of (10).
    """
    if method not in PREDICTED_METHODS:
        raise ArgumentError(f"method must be one of {PREDICTED_METHODS}, got {method!r}")
    n = observer.n
    h = float(sample_period)
    # Rest at q: the springs hold the links against gravity, q2 = q + K⁻¹ h(q), u = h(q).
    J, B_y, B_u = _linearisation(observer, q)
    estimate = observer.estimate_matrix  # (4n, 10n) on (ξ, y1, y2, u, qd, qd', qd'')
    rows = np.r_[n : 2 * n, 3 * n : 4 * n]  # x̂2, x̂4
    E_xi, E_y = estimate[rows, : 4 * n], estimate[rows, 4 * n : 6 * n]
    if method == "exponential":
        # ξ_{k+1} = Φ ξ_k + Γ0 y_k + Γ1 y_{k+1} + Γ_u u_k; s_k = ξ_k - Γ1 y_k (module docstring)
        Phi, phi1, phi2 = phi_functions(h * J)
        Gamma1 = h * phi2 @ B_y
        Gamma0 = h * (phi1 - phi2) @ B_y
        Gamma = np.hstack([Phi @ Gamma1 + Gamma0, h * phi1 @ B_u])
        C = E_xi
        D = np.hstack([E_xi @ Gamma1 + E_y, np.zeros((2 * n, n))])
        return Phi, Gamma, C, D, J
    identity = np.eye(4 * n)
    Phi = np.block([[identity + 1.5 * h * J, -0.5 * h * identity], [J, np.zeros((4 * n, 4 * n))]])
    Gamma = np.block([[1.5 * h * B_y, h * B_u], [B_y, np.zeros((4 * n, n))]])
    C = np.hstack([E_xi, np.zeros((2 * n, 4 * n))])
    D = np.hstack([E_y, np.zeros((2 * n, n))])
    return Phi, Gamma, C, D, J


def predict_error(
    robot: ElasticRobot,
    gains: ObserverGains,
    sensors: Sensors,
    *,
    sample_period: float | None = None,
    configurations=None,
    samples: int = 16,
    seed: int = 0,
    method: str = "ab2",
) -> NoisePrediction:
    """Predict the steady-state RMS velocity errors that ``sensors`` cause (module docstring).

    Parameters
    ----------
    robot : ElasticRobot
    gains : ObserverGains
    sensors : Sensors
        Quantization, noise and (for the default period) the sample rate.
    sample_period : float, optional
        h [s]; by default 1 / ``sensors.sample_rate``.
    configurations : array_like, shape (m, n), optional
        Configurations to linearise at [rad or m], e.g. samples of a reference; by default the
        zero configuration and ``samples`` drawn over the joint range (seeded by ``seed``).
    samples : int
        Number of configurations drawn for the default [count].
    seed : int
        Their seed.
    method : {"ab2", "exponential"}
        The step of :class:`.discrete.StreamingObserver` to predict for.

    Returns
    -------
    NoisePrediction

    Raises
    ------
    SensorError
        If the sensors name joints the robot does not have.
    ArgumentError
        For a non-positive sample period, or gains whose sampled observer is unstable at some
        configuration (then there is no steady state; the message gives the spectral radius).
    """
    if not isinstance(robot, ElasticRobot):
        raise ArgumentTypeError(f"robot must be an ElasticRobot, got {type(robot).__name__}")
    if not isinstance(sensors, Sensors):
        raise ArgumentTypeError(f"sensors must be a Sensors, got {type(sensors).__name__}")
    h = sensors.sample_period if sample_period is None else sample_period
    if not (isinstance(h, (int, float)) and math.isfinite(h) and h > 0):
        raise ArgumentError(f"sample_period must be positive and finite [s], got {h!r}")
    h = float(h)
    if method not in PREDICTED_METHODS:
        detail = " (RK4 is not predicted)" if method in DISCRETISATIONS else ""
        raise ArgumentError(f"method must be one of {PREDICTED_METHODS}{detail}, got {method!r}")
    n = robot.nv
    link_noise, motor_noise = sensors.equivalent_noise(robot.joint_names, robot.joint_types)
    arrays = sensors.for_joints(robot.joint_names, robot.joint_types)
    torque_noise = arrays.torque_noise
    quantization = np.concatenate([arrays.link_step, arrays.motor_step]) / math.sqrt(12.0)
    W = np.diag(np.concatenate([link_noise, motor_noise, torque_noise]) ** 2)
    observer = Observer(robot, gains, ConstantReference(np.zeros(n)))
    if configurations is None:
        configurations = sampled_configurations(robot, samples, seed)
    configurations = np.asarray(configurations, dtype=float).reshape(-1, n)
    per_configuration = np.empty((len(configurations), 2, n))
    offsets = np.zeros((2, 2, n, n))
    velocity_rows = observer.estimate_matrix[np.r_[n : 2 * n, 3 * n : 4 * n]]  # x̂2, x̂4 (9)
    E_xi, E_y = velocity_rows[:, : 4 * n], velocity_rows[:, 4 * n : 6 * n]
    radius = 0.0
    for index, q in enumerate(configurations):
        Phi, Gamma, C, D, J = error_dynamics(observer, q, h, method)
        rho = float(np.max(np.abs(np.linalg.eigvals(Phi))))
        radius = max(radius, rho)
        if rho >= 1.0:
            raise ArgumentError(
                f"the sampled observer is unstable at q = {np.round(q, 4).tolist()} with these "
                f"gains and h = {h:g} s (spectral radius {rho:.6g}); no steady-state error exists"
            )
        P = _stationary_covariance(Phi, Gamma @ W @ Gamma.T, rho)
        covariance = C @ P @ C.T + D @ W @ D.T
        variances = np.clip(np.diag(covariance), 0.0, None)
        per_configuration[index] = np.sqrt(variances).reshape(2, n)
        # Static gains: ξ_ss = -J⁻¹ B_y d, then x̂ = E_ξ ξ_ss + E_y d (the readings' columns);
        # the same for either step (both are exact for constant readings at steady state).
        _, B_y, _ = _linearisation(observer, q)
        static = E_xi @ np.linalg.solve(J, -B_y) + E_y
        offsets += static.reshape(2, n, 2, n).transpose(0, 2, 1, 3)
    offsets /= len(configurations)
    rms = np.sqrt(np.mean(per_configuration**2, axis=0))
    # Independent constant offsets of RMS step/√12 on every encoder, through the static gains.
    static = offsets.transpose(0, 2, 1, 3).reshape(2 * n, 2 * n)
    offset_rms = np.sqrt((static**2) @ quantization**2).reshape(2, n)
    return NoisePrediction(
        link_rms=rms[0],
        motor_rms=rms[1],
        per_configuration=per_configuration,
        offset_gains=offsets,
        slowest_rate=-math.log(radius) / h if radius > 0 else math.inf,
        spectral_radius=radius,
        sample_period=h,
        configurations=configurations,
        offset_link_rms=offset_rms[0],
        offset_motor_rms=offset_rms[1],
        link_noise=np.asarray(link_noise, dtype=float),
        motor_noise=np.asarray(motor_noise, dtype=float),
        torque_noise=np.asarray(torque_noise, dtype=float),
        method=method,
    )


def _stationary_covariance(Phi: np.ndarray, Q: np.ndarray, radius: float) -> np.ndarray:
    """P = Σ_k Φ^k Q Φ^kᵀ, the solution of P = Φ P Φᵀ + Q, by doubling.

    P ← P + A P Aᵀ, A ← A² sums 2^m terms after m steps. Unlike a direct solver, which
    meets an ill-conditioned system when an eigenvalue of Φ is close to 1 (slow error modes at
    a short period), the doubling only multiplies; it stops once the neglected tail, of the
    order of radius^(2^m), is below 1e-15.
    """
    P = Q.copy()
    A = Phi.copy()
    terms = 1
    for _ in range(64):
        P = P + A @ P @ A.T
        A = A @ A
        terms *= 2
        if terms * math.log(max(radius, 1e-300)) < math.log(1e-15) or not np.any(A):
            break
    return 0.5 * (P + P.T)


# StreamingObserver is imported for the documentation's cross-reference only.
_ = StreamingObserver
