"""Controllers that drive the elastic robot along the link reference qd(t).

The paper does not say which input u moves the robot along qd. flexobs offers:

* :class:`TrackingController` - flatness-based feedforward plus per-joint LQR state feedback.
  Model (1) is differentially flat with flat output q1: along q1 = qd the links need the torque
  τd = B1(qd) qd'' + C1(qd, qd') qd' + h(qd) (RNEA), which the springs supply when the motors sit
  at q2d = qd + K⁻¹ τd; the motors get there with ud = B3 q2d'' + τd. The feedforward is exact,
  so with a perfect model and matching initial state the arm follows qd exactly; the feedback
  corrects the initial mismatch (the robot starts at rest while qd'(0) ≠ 0). The feedback gains
  come from an LQR design on the per-joint two-mass model (link inertia B1_ii(q0), spring K_ii,
  rotor B3_ii), a standard decentralised design for elastic joints. It needs the full state
  (q1, q1', q2, q2'): the simulator feeds it either the true state or the observer's estimate
  (output feedback, as Section 2 of the paper suggests).
* :class:`FeedforwardController` - the feedforward alone, open loop.
* :class:`ZeroController` - u = 0.

A controller is called as ``controller.torque(t, q1, q1_dot, q2, q2_dot, out)`` and knows nothing
of the observer or the integrator. All three are affine in what they are fed,
u = w(t) - G (q1, q1', q2, q2'); :meth:`Controller.affine_gain` and
:meth:`Controller.torque_offset` expose G and w(t) so that the closed loop needs only w(t) from
them per call.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.linalg import solve_continuous_are

from .._validate import as_number, as_vector
from ..errors import ParameterError
from ..model.reference import Reference, as_reference
from ..model.robot import ElasticRobot

__all__ = ["Controller", "ZeroController", "FeedforwardController", "TrackingController"]


class Controller:
    """Base class of the controllers: ``torque(t, q1, q1_dot, q2, q2_dot, out) -> u`` [N·m].

    A controller that is affine in what it is fed, u = w(t) - G (q1, q1', q2, q2'), says so
    through :meth:`affine_gain` (G) and :meth:`torque_offset` (w(t)); the closed loop then folds
    G into one matrix with the plant and the observer and asks the controller only for w(t).
    """

    n: int

    def torque(self, t, q1, q1_dot, q2, q2_dot, out: np.ndarray) -> np.ndarray:  # pragma: no cover
        """Motor torque u on the link side, written into ``out`` and returned, shape (n,) [N·m].

        Parameters
        ----------
        t : float
            Time [s].
        q1, q1_dot : numpy.ndarray, shape (n,)
            Link positions [rad] and velocities [rad/s] (true or estimated, as the loop feeds).
        q2, q2_dot : numpy.ndarray, shape (n,)
            Motor positions [rad] and velocities [rad/s], reflected to the link side.
        out : numpy.ndarray, shape (n,)
            Where to write u [N·m].
        """
        raise NotImplementedError

    def torque_jacobian(self, t: float) -> np.ndarray:
        """∂u/∂(q1, q1', q2, q2'), shape (n, 4 n); zero unless the controller feeds back.

        Parameters
        ----------
        t : float
            Time [s].
        """
        gain = self.affine_gain()
        return np.zeros((self.n, 4 * self.n)) if gain is None else -gain

    def affine_gain(self) -> np.ndarray | None:
        """G of u = w(t) - G (q1, q1', q2, q2'), shape (n, 4 n), or None if u is not affine."""
        return None

    def torque_offset(self, t: float) -> np.ndarray:  # pragma: no cover - affine ones only
        """w(t) of u = w(t) - G (q1, q1', q2, q2'), shape (n,) [N·m]; an internal buffer.

        Parameters
        ----------
        t : float
            Time [s].
        """
        raise NotImplementedError

    def describe(self) -> dict:
        """A JSON-serialisable description."""
        return {"type": type(self).__name__}


class ZeroController(Controller):
    """No input: u = 0 (the robot falls under gravity).

    Parameters
    ----------
    n : int
        Number of joints [count].
    """

    def __init__(self, n: int) -> None:
        self.n = int(n)
        self._zero = np.zeros(self.n)

    def torque(self, t, q1, q1_dot, q2, q2_dot, out: np.ndarray) -> np.ndarray:
        out[:] = 0.0
        return out

    def affine_gain(self) -> np.ndarray:
        return np.zeros((self.n, 4 * self.n))

    def torque_offset(self, t: float) -> np.ndarray:
        return self._zero


class FeedforwardController(Controller):
    """The exact open-loop input ud(t) = B3 q2d''(t) + τd(t) along the reference.

    τd = RNEA(qd, qd', qd'') and its first derivative

        τd' = ∂τ/∂q qd' + ∂τ/∂v qd'' + B1(qd) qd'''

    come from one call of Pinocchio's analytical RNEA derivatives at t, with the reference's
    third derivative (exact for the sigmoid, sampled and constant references; a central
    difference of qd'' for a callable one, see :mod:`flexobs.model.reference`). The second
    derivative would need second-order RNEA derivatives, which Pinocchio's Python bindings do
    not offer, so τd'' is the central second difference of τd at t ± h (two RNEA calls on the
    exact reference): error O(h²) of τd's fourth derivative, rounding O(eps |τd| / h²).

    Every time-only input of u is linear in ζ = (qd, qd', qd'', τd, τd', τd(t - h),
    τd(t + h)), so w(t) = C ζ is one product with a matrix C built once.

    Parameters
    ----------
    robot : ElasticRobot
        The robot.
    reference : Reference or callable
        The link reference qd(t).
    time_step : float
        Step h [s] of the second difference that gives τd''.
    """

    def __init__(self, robot: ElasticRobot, reference, time_step: float = 1e-3) -> None:
        time_step = as_number(time_step, "time_step", " [s]", positive=True, error=ParameterError)
        self.robot = robot
        n = self.n = robot.nv
        self.reference: Reference = as_reference(reference, n)
        self.time_step = float(time_step)
        self._model = robot.model
        self._data = robot.model.createData()
        self._K_inv = np.linalg.inv(robot.K)
        self._jets = np.zeros((5, n))  # qd and four derivatives at t
        self._side = np.zeros((2, 3, n))  # qd, qd', qd'' at t - h and t + h
        self._zeta = np.zeros(7 * n)
        zeta = self._zeta.reshape(7, n)
        self._zeta_reference = zeta[:3]
        self._zeta_tau, self._zeta_tau_dot, self._zeta_minus, self._zeta_plus = zeta[3:]
        self._derivative_matrix = np.zeros((n, 3 * n))  # (∂τ/∂q, ∂τ/∂v, B1)
        self._offset = np.zeros(n)
        self._time = np.nan
        self._set_gain(np.zeros((n, 4 * n)))

    def _set_gain(self, gain: np.ndarray) -> None:
        """Fold G into the matrix C of w(t) = ud(t) + G (qd, qd', q2d, q2d') = C ζ."""
        n, h = self.n, self.time_step
        G0, G1, G2, G3 = (gain[:, k * n : (k + 1) * n] for k in range(4))
        B3_K_inv = self.robot.B3 @ self._K_inv
        # q2d = qd + K⁻¹ τd, q2d' = qd' + K⁻¹ τd', q2d'' = qd'' + K⁻¹ τd'',
        # τd'' = (τd(t - h) - 2 τd + τd(t + h)) / h², ud = B3 q2d'' + τd
        blocks = [
            G0 + G2,  # qd
            G1 + G3,  # qd'
            self.robot.B3.copy(),  # qd''
            np.eye(n) + G2 @ self._K_inv - 2.0 * B3_K_inv / h**2,  # τd
            G3 @ self._K_inv,  # τd'
            B3_K_inv / h**2,  # τd(t - h)
            B3_K_inv / h**2,  # τd(t + h)
        ]
        self._offset_matrix = np.ascontiguousarray(np.hstack(blocks))
        self._time = np.nan

    def _update(self, t: float) -> None:
        """Every time-only quantity at ``t``; the last time is cached (Radau's stages repeat)."""
        if t == self._time:
            return
        model, data, step = self._model, self._data, self.time_step
        jets = self.reference.evaluate_derivatives(t, self._jets)
        self._zeta_reference[...] = jets[:3]
        pin.computeRNEADerivatives(model, data, jets[0], jets[1], jets[2])
        self._zeta_tau[:] = data.tau
        # τd' = ∂τ/∂q qd' + ∂τ/∂v qd'' + B1 qd'''
        np.concatenate((data.dtau_dq, data.dtau_dv, data.M), axis=1, out=self._derivative_matrix)
        np.dot(self._derivative_matrix, jets[1:4].reshape(-1), out=self._zeta_tau_dot)
        # t ± h through the uncached evaluation, which keeps the instant shared with the observer
        side = self.reference.evaluate_into(t - step, self._side[0])
        self._zeta_minus[:] = pin.rnea(model, data, side[0], side[1], side[2])
        side = self.reference.evaluate_into(t + step, self._side[1])
        self._zeta_plus[:] = pin.rnea(model, data, side[0], side[1], side[2])
        np.dot(self._offset_matrix, self._zeta, out=self._offset)
        self._time = t

    def reference_derivatives(self, t: float) -> np.ndarray:
        """qd and four derivatives at ``t`` as the feedforward uses them, shape (5, n); a buffer.

        Units [rad, rad/s, rad/s², rad/s³, rad/s⁴].

        Parameters
        ----------
        t : float
            Time [s].
        """
        self._update(t)
        return self._jets

    def torque_derivatives(self, t: float) -> np.ndarray:
        """(τd, τd', τd'') along the reference, shape (3, n) [N·m, N·m/s, N·m/s²].

        Parameters
        ----------
        t : float
            Time [s].
        """
        self._update(t)
        tau_ddot = (self._zeta_minus - 2.0 * self._zeta_tau + self._zeta_plus) / self.time_step**2
        return np.stack([self._zeta_tau, self._zeta_tau_dot, tau_ddot])

    def desired(self, t: float) -> np.ndarray:
        """The desired motor trajectory (q2d, q2d', q2d''), shape (3, n) [rad, rad/s, rad/s²].

        q2d = qd + K⁻¹ τd, the motor angles at which the springs carry the link torque τd.

        Parameters
        ----------
        t : float
            Time [s].
        """
        tau = self.torque_derivatives(t)
        return self._jets[:3] + tau @ self._K_inv.T

    def feedforward(self, t: float, out: np.ndarray) -> np.ndarray:
        """ud(t) = B3 q2d'' + τd, shape (n,) [N·m].

        Parameters
        ----------
        t : float
            Time [s].
        out : numpy.ndarray, shape (n,)
            Where to write ud [N·m].
        """
        desired = self.desired(t)
        np.multiply(self.robot.rotor_inertia, desired[2], out=out)
        out += self._zeta_tau
        return out

    def torque(self, t, q1, q1_dot, q2, q2_dot, out: np.ndarray) -> np.ndarray:
        self._update(t)
        out[:] = self._offset
        return out

    def affine_gain(self) -> np.ndarray:
        return np.zeros((self.n, 4 * self.n))

    def torque_offset(self, t: float) -> np.ndarray:
        self._update(t)
        return self._offset

    def describe(self) -> dict:
        return {"type": "FeedforwardController", "time_step": self.time_step}


class TrackingController(FeedforwardController):
    """Feedforward plus per-joint LQR feedback on (q1 - qd, q1' - qd', q2 - q2d, q2' - q2d').

    u = ud(t) - G (e_q1, e_q1', e_q2, e_q2') = w(t) - G (q1, q1', q2, q2') with
    w(t) = ud(t) + G (qd, qd', q2d, q2d'), which depends on time only.

    Parameters
    ----------
    robot : ElasticRobot
        The robot.
    reference : Reference or callable
        The link reference qd(t).
    bandwidth : float
        Sets the LQR weights: position errors weighted by bandwidth⁴, velocity errors by
        bandwidth², the torque by 1 / B3_ii²; larger is stiffer [rad/s].
    q_nominal : array_like, shape (n,), optional
        Configuration whose B1 diagonal gives the per-joint link inertia of the design model
        [rad]; default the reference at t = 0.
    time_step : float
        As for :class:`FeedforwardController` [s].

    Attributes
    ----------
    gains : numpy.ndarray, shape (n, 4)
        Feedback gains per joint on (e_q1, e_q1', e_q2, e_q2') [N·m/rad, N·m·s/rad, ...].
    """

    def __init__(
        self,
        robot: ElasticRobot,
        reference,
        bandwidth: float = 10.0,
        q_nominal=None,
        time_step: float = 1e-3,
    ) -> None:
        super().__init__(robot, reference, time_step)
        self.bandwidth = as_number(
            bandwidth, "bandwidth", " [rad/s]", positive=True, error=ParameterError
        )
        if q_nominal is None:
            q_nominal = self.reference.evaluate_many(np.array([0.0]))[0, 0]
        q_nominal = as_vector(q_nominal, self.n, "q_nominal")
        link_inertia = np.diag(robot.B1(q_nominal))
        self.gains = np.array(
            [
                _two_mass_lqr(link_inertia[i], robot.K[i, i], robot.rotor_inertia[i], bandwidth)
                for i in range(self.n)
            ]
        )
        self._gain = np.hstack([np.diag(self.gains[:, k]) for k in range(4)])
        self._set_gain(self._gain)
        self._inputs = np.zeros(4 * self.n)

    def torque(self, t, q1, q1_dot, q2, q2_dot, out: np.ndarray) -> np.ndarray:
        self._update(t)
        n, inputs = self.n, self._inputs
        inputs[:n] = q1
        inputs[n : 2 * n] = q1_dot
        inputs[2 * n : 3 * n] = q2
        inputs[3 * n :] = q2_dot
        np.dot(self._gain, inputs, out=out)
        np.subtract(self._offset, out, out=out)
        return out

    def affine_gain(self) -> np.ndarray:
        return self._gain.copy()

    def describe(self) -> dict:
        return {
            "type": "TrackingController",
            "bandwidth": self.bandwidth,
            "time_step": self.time_step,
            "gains": self.gains.tolist(),
        }


def _two_mass_lqr(link_inertia: float, stiffness: float, rotor_inertia: float, bandwidth: float):
    """LQR gains (4,) of J_L e1'' = -k (e1 - e2), J_R e2'' = k (e1 - e2) + v."""
    A = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-stiffness / link_inertia, 0.0, stiffness / link_inertia, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [stiffness / rotor_inertia, 0.0, -stiffness / rotor_inertia, 0.0],
        ]
    )
    B = np.array([[0.0], [0.0], [0.0], [1.0 / rotor_inertia]])
    Q = np.diag([bandwidth**4, bandwidth**2, bandwidth**4, bandwidth**2]) * rotor_inertia**2
    R = np.array([[1.0]])
    P = solve_continuous_are(A, B, Q, R)
    return (B.T @ P / R[0, 0]).ravel()
