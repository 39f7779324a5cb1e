"""An extended Kalman filter on the full elastic-joint model (1).

State x = (q1, q1', q2, q2'), shape (4 n,); measurements z = (y1, y2), shape (2 n,), with
covariance R = diag(link_noise², motor_noise²). Between samples the state follows model (1),

    x' = f(x, u) + G w,   f = (q1', FD(q1, q1', -K (q1 - q2)), q2', B3⁻¹ (u + K (q1 - q2)))

with the torque u_k held over [t_k, t_{k+1}) and w white noise on the accelerations (model
error): q1'' gets w1 of spectral density ``acceleration_noise``, and q2'' gets B3⁻¹ w3, w3 a
torque error of spectral density ``torque_noise``. FD is Pinocchio's ABA; J = ∂f/∂x comes
from Pinocchio's analytical ABA derivatives (:meth:`flexobs.ElasticRobot.plant_jacobian`).

Prediction over a period h: exponential Rosenbrock-Euler,

    x_{k+1}⁻ = x_k + h φ1(J h) f(x_k),   φ1(Z) = Z⁻¹ (e^Z - I),
    P_{k+1}⁻ = F P_k Fᵀ + Q_d,           F = e^{J h},
    Q_d = ∫_0^h e^{J s} G Qc Gᵀ e^{Jᵀ s} ds   (Van Loan).

All three come from one matrix exponential (scipy.linalg.expm) of the (8 n + 1) square

    [[J, G Qc Gᵀ, f], [0, -Jᵀ, 0], [0, 0, 0]] h  ->  [[F, X, h φ1(J h) f], [0, F⁻ᵀ, 0], [0, 0, 1]]

with Q_d = X Fᵀ. The method is exact for linear dynamics, second order in h otherwise (one
step matches the model to O(h³) once ω h < 1 for the fastest mode ω), and stable at any
period: the elastic modes of the PUMA 560 reach about 5e3 rad/s, where explicit Euler at 1 kHz
(|1 + λh| ≈ 5) would diverge. ``noise_discretisation="trapezoid"`` replaces Van Loan by
Q_d ≈ (F Qc Fᵀ + Qc) h / 2 and needs only the (4 n + 1)-square exponential
[[J, f], [0, 0]] h.

Cost per sample, dominated by the exponential: about 100 µs (pendulum) and 250 µs (Van Loan)
or 150 µs (trapezoid) on the PUMA 560, measured with a single-threaded BLAS
(``OPENBLAS_NUM_THREADS=1``). A threaded BLAS on a busy machine can be ten times slower on
these small matrices.

Measurement update at each sample, Joseph form, then symmetrised:

    S = H P⁻ Hᵀ + R,  L = P⁻ Hᵀ S⁻¹,  x = x⁻ + L (z - H x⁻),
    P = (I - L H) P⁻ (I - L H)ᵀ + L R Lᵀ,

H selecting q1 and q2. The estimate at t_k is this filtered state.

Why not filterpy: its ``ExtendedKalmanFilter.predict`` propagates the state linearly
(x = F x + B u; a subclass would have to replace ``predict_x``), which for model (1) is wrong
(gravity, Coriolis and the held torque are not a linear map of x), and it leaves F and Q to
the caller, that is, everything this module computes; its objects keep and mutate their
state on every call, which does not fit the all-or-nothing samples of
:class:`flexobs.estimators.streaming.StreamingEstimator`; and it would add a dependency for
the thirty lines of the update. This module is self-contained.

Tuning
------
- ``link_noise`` and ``motor_noise`` [rad or m]: standard deviations of the encoder readings;
  for a quantized encoder include the quantization, step / √12 (2π / 2^14 / √12 ≈ 1.1e-4 rad
  for a 14-bit link encoder). Too small makes the filter chase the noise.
- ``acceleration_noise`` [(rad/s²)²·s]: how far the links' true accelerations may stray from
  the model (unmodelled friction, wrong inertias, wrong K). Over a period h it lets the link
  velocity drift by about √(q h) per sample. Larger follows model error faster but passes
  more measurement noise into the velocities; smaller smooths more and lags under model error.
- ``torque_noise`` [(N·m)²·s or N²·s]: the same for the motor side, as a torque error (noise
  of the applied torque, motor friction, torque ripple), scaled by B3⁻¹.
- ``initial_velocity_std`` [rad/s or m/s]: the prior on the velocities when the filter starts
  (positions start at the measurements with the encoder variances).
Tune on a recorded run with a ground truth (or a simulation with the sensors' noise): raise
the process noise until the normalised innovations νᵀ S⁻¹ ν (ν = z - H x⁻) average about 2 n
(the number of measurements), then trade smoothness against lag by the velocity error.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from ..errors import ArgumentError, ArgumentTypeError, EstimationError
from ..model.robot import ElasticRobot
from .baselines import _per_joint
from .streaming import StreamingEstimator

__all__ = ["NOISE_DISCRETISATIONS", "ExtendedKalmanFilter"]

#: How Q_d is computed: "van-loan" (exact for the linearised model, one (8 n + 1)-square
#: exponential) or "trapezoid" ((F Qc Fᵀ + Qc) h / 2, one (4 n + 1)-square exponential, about
#: half the cost on a 6-joint arm; accurate while h is short against the slowest mode of
#: interest, and still positive semi-definite at any period).
NOISE_DISCRETISATIONS = ("van-loan", "trapezoid")


class ExtendedKalmanFilter(StreamingEstimator):
    """Extended Kalman filter on model (1) with encoder measurements of q1 and q2.

    Parameters
    ----------
    robot : ElasticRobot
        The filter's model of the robot (K, B3, link inertias).
    link_noise : float or array_like of shape (n,)
        Standard deviation of the link-encoder readings y1 [rad or m]. Default 1e-4, about
        the quantization of a 14-bit encoder (2π / 2^14 / √12 = 1.1e-4 rad).
    motor_noise : float or array_like of shape (n,)
        Standard deviation of the motor-encoder readings y2, link side [rad or m]. Default
        1e-5, about a 17-bit motor encoder (1.4e-5 rad on its shaft, less after the gear).
    acceleration_noise : float or array_like of shape (n,)
        Spectral density of the white model error on q1'' [(rad/s²)²·s]. Default 1.0: a
        velocity drift of about 0.03 rad/s per 1 ms sample, for a model known roughly.
    torque_noise : float or array_like of shape (n,)
        Spectral density of the white torque error on the rotors, entering q2'' through B3⁻¹
        [(N·m)²·s or N²·s]. Default 1e-2.
    initial_velocity_std : float or array_like of shape (n,)
        Prior standard deviation of q1' and q2' at the first sample [rad/s or m/s]. Default 1.0.
    noise_discretisation : {"van-loan", "trapezoid"}
        How the process noise is discretised, see :data:`NOISE_DISCRETISATIONS`. Default
        "van-loan".

    Attributes
    ----------
    robot : ElasticRobot
    covariance : numpy.ndarray, shape (4 n, 4 n)
        A copy of the covariance of the last accepted estimate.

    Notes
    -----
    The first sample starts the filter: without ``x_hat0``, x = (y1, 0, y2, 0) with covariance
    diag(link_noise², initial_velocity_std², motor_noise², initial_velocity_std²) (the
    measurement is the position estimate, no update is applied); with ``x_hat0``, that prior
    mean is ``x_hat0`` and the first measurement updates it. Each later sample costs one ABA,
    one set of ABA derivatives, one matrix exponential ((8 n + 1)-square with Van Loan,
    (4 n + 1)-square with the trapezoid) and an update.
    """

    name = "ekf"

    def __init__(
        self,
        robot: ElasticRobot,
        *,
        link_noise=1e-4,
        motor_noise=1e-5,
        acceleration_noise=1.0,
        torque_noise=1e-2,
        initial_velocity_std=1.0,
        noise_discretisation="van-loan",
    ) -> None:
        if not isinstance(robot, ElasticRobot):
            raise ArgumentTypeError(f"robot must be an ElasticRobot, got {type(robot).__name__}")
        n = robot.nv
        super().__init__(n, robot.joint_names)
        self.robot = robot
        self.link_noise = _per_joint(link_noise, n, "link_noise", "[rad or m]")
        self.motor_noise = _per_joint(motor_noise, n, "motor_noise", "[rad or m]")
        self.acceleration_noise = _per_joint(
            acceleration_noise, n, "acceleration_noise", "[(rad/s²)²·s]", positive=False
        )
        self.torque_noise = _per_joint(
            torque_noise, n, "torque_noise", "[(N·m)²·s]", positive=False
        )
        self.initial_velocity_std = _per_joint(
            initial_velocity_std, n, "initial_velocity_std", "[rad/s or m/s]"
        )
        if noise_discretisation not in NOISE_DISCRETISATIONS:
            raise ArgumentError(
                f"noise_discretisation must be one of {', '.join(NOISE_DISCRETISATIONS)}, got "
                f"{noise_discretisation!r}"
            )
        self.noise_discretisation = noise_discretisation
        N = 4 * n
        self._measured = np.concatenate([np.arange(n), np.arange(2 * n, 3 * n)])  # H's columns
        self._R = np.diag(np.concatenate([self.link_noise, self.motor_noise]) ** 2)
        # G Qc Gᵀ: diagonal, on the q1'' and q2'' rows
        self._Qc = np.zeros((N, N))
        self._Qc[range(n, 2 * n), range(n, 2 * n)] = self.acceleration_noise
        self._Qc[range(3 * n, N), range(3 * n, N)] = self.torque_noise / robot.rotor_inertia**2
        self._x = np.zeros(N)
        self._P = np.zeros((N, N))
        self._u = np.zeros(n)
        self._x_new = np.zeros(N)
        self._P_new = np.zeros((N, N))
        self._u_new = np.zeros(n)
        self._f = np.zeros(N)
        size = 2 * N + 1 if noise_discretisation == "van-loan" else N + 1
        self._augmented = np.zeros((size, size))
        self._innovation = np.zeros(2 * n)
        self._identity = np.eye(N)
        self._work = np.zeros((N, N))

    @property
    def covariance(self) -> np.ndarray:
        """Covariance of the last accepted estimate, shape (4 n, 4 n), state order of x."""
        return self._P.copy()

    def describe(self) -> dict:
        """Every noise setting per joint, with its unit in the key's documentation."""
        return {
            "estimator": self.name,
            "link_noise": self.link_noise.tolist(),
            "motor_noise": self.motor_noise.tolist(),
            "acceleration_noise": self.acceleration_noise.tolist(),
            "torque_noise": self.torque_noise.tolist(),
            "initial_velocity_std": self.initial_velocity_std.tolist(),
            "prediction": "exponential Rosenbrock-Euler",
            "noise_discretisation": self.noise_discretisation,
        }

    # ------------------------------------------------------------------ streaming
    def _start(self, t0, y1, y2, x_hat0, u, out) -> None:
        n = self.n
        variances = np.concatenate(
            [
                self.link_noise,
                self.initial_velocity_std,
                self.motor_noise,
                self.initial_velocity_std,
            ]
        )
        self._u[:] = u
        if x_hat0 is None:
            self._x[:n] = y1
            self._x[n : 2 * n] = 0.0
            self._x[2 * n : 3 * n] = y2
            self._x[3 * n :] = 0.0
            self._P[:] = np.diag(variances**2)
        else:
            self._x_new[:] = x_hat0.reshape(-1)
            self._P_new[:] = np.diag(variances**2)
            self._correct(y1, y2)
            if not (np.all(np.isfinite(self._x_new)) and np.all(np.isfinite(self._P_new))):
                raise EstimationError(
                    f"{self.name}: the first update at t = {t0!r} s is not finite"
                )
            self._x, self._x_new = self._x_new, self._x
            self._P, self._P_new = self._P_new, self._P
        out[...] = self._x.reshape(4, n)

    def _advance(self, t, period, y1, y2, u, out) -> None:
        self._u_new[:] = u
        if self._predict(period):
            self._correct(y1, y2)
            out[...] = self._x_new.reshape(4, self.n)
        else:
            out[...] = math.nan  # the base class reports the divergence, state untouched
        if not np.all(np.isfinite(self._P_new)):
            out[...] = math.nan

    def _accept(self) -> None:
        self._x, self._x_new = self._x_new, self._x
        self._P, self._P_new = self._P_new, self._P
        self._u, self._u_new = self._u_new, self._u

    # ------------------------------------------------------------------ the filter
    def _predict(self, period: float) -> bool:
        """Prediction over ``period`` into _x_new, _P_new; False if the model is not finite."""
        robot, N = self.robot, 4 * self.n
        x, f = self._x, self._f
        robot.plant_derivative_unchecked(x, self._u, f)
        J = robot.plant_jacobian(x, self._u)[:, :N]
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(J))):
            return False
        E = self._exponential(J, f, period)
        F = E[:N, :N]
        np.add(x, E[:N, -1], out=self._x_new)  # x + h φ1(J h) f
        P = self._P_new
        np.matmul(F, self._P, out=self._work)
        np.matmul(self._work, F.T, out=P)
        if self.noise_discretisation == "van-loan":
            P += E[:N, N : 2 * N] @ F.T  # Q_d = X Fᵀ
        else:  # trapezoid: Q_d ≈ (F Qc Fᵀ + Qc) h / 2
            np.matmul(F, self._Qc, out=self._work)
            work = self._work @ F.T
            work += self._Qc
            work *= 0.5 * period
            P += work
        self._symmetrise(P)
        return True

    def _exponential(self, J: np.ndarray, f: np.ndarray, period: float) -> np.ndarray:
        """expm of the augmented matrix: [[J, G Qc Gᵀ, f], [0, -Jᵀ, 0], [0, 0, 0]] h (Van Loan)
        or [[J, f], [0, 0]] h (trapezoid)."""
        N = 4 * self.n
        M = self._augmented
        np.multiply(J, period, out=M[:N, :N])
        np.multiply(f, period, out=M[:N, -1])
        if self.noise_discretisation == "van-loan":
            np.multiply(self._Qc, period, out=M[:N, N : 2 * N])
            np.multiply(J.T, -period, out=M[N : 2 * N, N : 2 * N])
        return scipy.linalg.expm(M)

    def _correct(self, y1, y2) -> None:
        """Measurement update of _x_new, _P_new in place (Joseph form)."""
        n, measured = self.n, self._measured
        x, P = self._x_new, self._P_new
        innovation = self._innovation
        np.subtract(y1, x[:n], out=innovation[:n])
        np.subtract(y2, x[2 * n : 3 * n], out=innovation[n:])
        PHt = P[:, measured]  # P Hᵀ, (4 n, 2 n)
        S = PHt[measured] + self._R
        try:
            gain = np.linalg.solve(S, PHt.T).T  # L = P Hᵀ S⁻¹, S symmetric positive definite
        except np.linalg.LinAlgError:
            P[...] = math.nan
            return
        x += gain @ innovation
        A = self._work
        A[:] = self._identity
        A[:, measured] -= gain  # I - L H
        P[...] = A @ P @ A.T + gain @ self._R @ gain.T
        self._symmetrise(P)

    @staticmethod
    def _symmetrise(P: np.ndarray) -> None:
        P += P.T
        P *= 0.5
