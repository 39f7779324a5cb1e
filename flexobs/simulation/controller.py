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
of the observer or the integrator.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.linalg import solve_continuous_are

from .._validate import as_vector
from ..errors import ParameterError
from ..model.reference import Reference, as_reference
from ..model.robot import ElasticRobot

__all__ = ["Controller", "ZeroController", "FeedforwardController", "TrackingController"]


class Controller:
    """Base class of the controllers: ``torque(t, q1, q1_dot, q2, q2_dot, out) -> u`` [N·m]."""

    n: int

    def torque(self, t, q1, q1_dot, q2, q2_dot, out: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def torque_jacobian(self, t: float) -> np.ndarray:
        """∂u/∂(q1, q1', q2, q2'), shape (n, 4 n); zero unless the controller feeds back."""
        return np.zeros((self.n, 4 * self.n))

    def describe(self) -> dict:
        """A JSON-serialisable description."""
        return {"type": type(self).__name__}


class ZeroController(Controller):
    """No input: u = 0 (the robot falls under gravity)."""

    def __init__(self, n: int) -> None:
        self.n = int(n)

    def torque(self, t, q1, q1_dot, q2, q2_dot, out: np.ndarray) -> np.ndarray:
        out[:] = 0.0
        return out


class FeedforwardController(Controller):
    """The exact open-loop input ud(t) = B3 q2d''(t) + τd(t) along the reference.

    Parameters
    ----------
    robot : ElasticRobot
        The robot.
    reference : Reference or callable
        The link reference qd(t).
    time_step : float
        Step [s] of the central differences that give τd' and τd''; the error is
        O(time_step²) of τd's fourth derivative, the rounding error O(eps |τd| / time_step²).
    """

    def __init__(self, robot: ElasticRobot, reference, time_step: float = 1e-3) -> None:
        if not (np.isfinite(time_step) and time_step > 0):
            raise ParameterError(f"time_step must be positive [s], got {time_step!r}")
        self.robot = robot
        self.n = robot.nv
        self.reference: Reference = as_reference(reference, self.n)
        self.time_step = float(time_step)
        self._data = robot.model.createData()
        self._K_inv = np.linalg.inv(robot.K)
        self._tau = np.zeros((3, self.n))
        self._scratch = np.zeros((3, self.n))
        self._desired = np.zeros((3, self.n))
        self._desired_t = np.nan

    def _tau_d(self, t: float, out: np.ndarray) -> None:
        values = self.reference.evaluate_into(t, self._scratch)  # t ± h: keep the shared cache
        out[:] = pin.rnea(self.robot.model, self._data, values[0], values[1], values[2])

    def desired(self, t: float) -> np.ndarray:
        """The desired motor trajectory (q2d, q2d', q2d''), shape (3, n), and caches τd(t).

        q2d = qd + K⁻¹ τd; its derivatives use central differences of τd. The last time is
        cached: an implicit integrator asks for the same instant many times.
        """
        if t == self._desired_t:
            return self._desired
        step = self.time_step
        tau = self._tau
        self._tau_d(t - step, tau[0])
        self._tau_d(t + step, tau[2])
        self._tau_d(t, tau[1])  # last, so that _scratch holds qd(t)
        reference = self._scratch
        desired = self._desired
        tau_dot = (tau[2] - tau[0]) / (2.0 * step)
        tau_ddot = (tau[2] - 2.0 * tau[1] + tau[0]) / (step * step)
        desired[0] = reference[0] + self._K_inv @ tau[1]
        desired[1] = reference[1] + self._K_inv @ tau_dot
        desired[2] = reference[2] + self._K_inv @ tau_ddot
        self._desired_t = t
        return desired

    def feedforward(self, t: float, out: np.ndarray) -> np.ndarray:
        """ud(t) = B3 q2d'' + τd, shape (n,) [N·m]."""
        desired = self.desired(t)
        np.multiply(self.robot.rotor_inertia, desired[2], out=out)
        out += self._tau[1]
        return out

    def torque(self, t, q1, q1_dot, q2, q2_dot, out: np.ndarray) -> np.ndarray:
        return self.feedforward(t, out)

    def describe(self) -> dict:
        return {"type": "FeedforwardController", "time_step": self.time_step}


class TrackingController(FeedforwardController):
    """Feedforward plus per-joint LQR feedback on (q1 - qd, q1' - qd', q2 - q2d, q2' - q2d').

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
        if not (np.isfinite(bandwidth) and bandwidth > 0):
            raise ParameterError(f"bandwidth must be positive [rad/s], got {bandwidth!r}")
        self.bandwidth = float(bandwidth)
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
        self._error = np.zeros((4, self.n))

    def torque(self, t, q1, q1_dot, q2, q2_dot, out: np.ndarray) -> np.ndarray:
        self.feedforward(t, out)
        reference = self._scratch
        desired = self._desired
        error = self._error
        np.subtract(q1, reference[0], out=error[0])
        np.subtract(q1_dot, reference[1], out=error[1])
        np.subtract(q2, desired[0], out=error[2])
        np.subtract(q2_dot, desired[1], out=error[3])
        out -= np.einsum("ij,ji->i", self.gains, error)
        return out

    def torque_jacobian(self, t: float) -> np.ndarray:
        return np.hstack([-np.diag(self.gains[:, k]) for k in range(4)])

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
