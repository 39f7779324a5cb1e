"""The semiglobal nonlinear observer (10) for an elastic-joint robot.

With e1 = y1 - qd - ξ1 and e3 = y2 - ξ3, the estimates (9) are

    x̂1 = ξ1,   x̂2 = ξ2 + k1 e1,   x̂3 = ξ3,   x̂4 = ξ4 + k2 e3

and the observer state obeys (10), with (10.2) divided through by B1(y1):

    ξ1' = x̂2 + H11 e1 + H12 e3                                          (10.1)
    ξ2' = FD(y1, x̂2 + qd', -K (y1 - ξ3) + H21 e1 + H22 e3)
          - qd'' + k1 (H11 e1 + H12 e3)                                  (10.2)
    ξ3' = ξ4 + k2 e3 + H31 e1 + H32 e3                                  (10.3)
    ξ4' = B3⁻¹ K (y1 - ξ3) + B3⁻¹ u + H̃41 e1 + H̃42 e3                   (10.4)

FD is the rigid forward dynamics, computed by Pinocchio's ABA. Everything else is affine in
z = (ξ, y1, y2, u, qd, qd', qd''), so one matrix product gives both the affine part of ξ' and
the velocity and torque that ABA needs; a call costs one product and one ABA.

This module holds the mathematics only; how it is integrated (an ODE solver, a sampled-data
update, a pass over logged data) is up to the caller.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .._validate import as_number, as_vector
from ..errors import ArgumentTypeError, ShapeError
from ..model.reference import Reference, as_reference
from ..model.robot import ElasticRobot
from .gains import ObserverGains, ObserverMatrices

__all__ = ["Observer", "observer_parts"]

_FLOAT = np.dtype(float)


def observer_parts(
    robot: ElasticRobot, gains: ObserverGains, reference
) -> tuple[Reference, ObserverMatrices]:
    """Check an observer's arguments; return its reference and the matrices of (10).

    Parameters
    ----------
    robot : ElasticRobot
        The robot, n joints.
    gains : ObserverGains
        The free gains.
    reference : Reference or callable
        The link reference qd (see :func:`flexobs.model.reference.as_reference`).
    """
    if not isinstance(robot, ElasticRobot):
        raise ArgumentTypeError(f"robot must be an ElasticRobot, got {type(robot).__name__}")
    if not isinstance(gains, ObserverGains):
        raise ArgumentTypeError(f"gains must be ObserverGains, got {type(gains).__name__}")
    return as_reference(reference, robot.nv), gains.matrices(robot.K, robot.B3)


class Observer:
    """Observer (10) of the paper for one robot, gains and reference.

    Parameters
    ----------
    robot : ElasticRobot
        The robot whose link and motor velocities are estimated.
    gains : ObserverGains
        The free design choices; the rest follows from (17).
    reference : Reference or callable
        The link reference qd(t) with qd', qd''; a callable returns them as shape (3, n).

    Attributes
    ----------
    matrices : ObserverMatrices
        Every gain matrix of (10).
    n : int
        Number of joints.
    """

    def __init__(self, robot: ElasticRobot, gains: ObserverGains, reference) -> None:
        self.reference, self.matrices = observer_parts(robot, gains, reference)
        self.robot = robot
        self.gains = gains
        self.n = n = robot.nv
        self._model = robot.model
        self._data = robot.model.createData()  # the observer's own, never shared
        self._affine, self._estimate = self._affine_matrices()
        self._z = np.zeros(10 * n)
        self._z_estimate = np.zeros(10 * n)  # (ξ, y1, y2, 0, qd, qd', qd'') for (9)
        self._estimate_reference = self._z_estimate[7 * n :].reshape(3, n)
        self._w = np.zeros(6 * n)
        self._jacobian_scratch = np.zeros(4 * n)  # ξ' that derivative_jacobian does not return
        # Views made once: slicing costs time on the hot path.
        z = self._z
        self._z_xi, self._z_y1, self._z_y2, self._z_u = (
            z[: 4 * n],
            z[4 * n : 5 * n],
            z[5 * n : 6 * n],
            z[6 * n : 7 * n],
        )
        self._z_inputs = z[: 7 * n]
        self._flat_shape = (4 * n,)
        self._xi2 = slice(n, 2 * n)
        self._reference_into = self.reference.evaluate_into
        self._signature = ((4 * n,), (n,), (n,), (n,)) + (_FLOAT,) * 4
        self._reference_slot = z[7 * n :].reshape(3, n)
        w = self._w
        self._w_xi_dot, self._w_velocity, self._w_torque = w[: 4 * n], w[4 * n : 5 * n], w[5 * n :]

    # ------------------------------------------------------------------ affine structure
    def _affine_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """W (6n, 10n) with W z = (affine part of ξ', v̂, τ̂), and E (4n, 10n) with E z = x̂ (9).

        z = (ξ1, ξ2, ξ3, ξ4, y1, y2, u, qd, qd', qd'').
        """
        n = self.n
        m = self.matrices
        identity = np.eye(n)

        def block(index: int) -> np.ndarray:
            selector = np.zeros((n, 10 * n))
            selector[:, index * n : (index + 1) * n] = identity
            return selector

        xi1, xi2, xi3, xi4, y1, y2, u, qd, qd_dot, qd_ddot = (block(i) for i in range(10))
        e1 = y1 - qd - xi1
        e3 = y2 - xi3
        x2_hat = xi2 + m.k1 * e1  # (9)
        x4_hat = xi4 + m.k2 * e3  # (9)
        B3_inv = np.linalg.inv(self.robot.B3)  # constant and diagonal: inverted once
        rows = [
            x2_hat + m.H11 @ e1 + m.H12 @ e3,  # (10.1)
            -qd_ddot + m.k1 * (m.H11 @ e1 + m.H12 @ e3),  # (10.2) without FD
            xi4 + m.k2 * e3 + m.H31 @ e1 + m.H32 @ e3,  # (10.3)
            B3_inv @ self.robot.K @ (y1 - xi3) + B3_inv @ u + m.H41t @ e1 + m.H42t @ e3,  # (10.4)
            x2_hat + qd_dot,  # v̂, the velocity in (10.2)
            -self.robot.K @ (y1 - xi3) + m.H21 @ e1 + m.H22 @ e3,  # τ̂, the torque in (10.2)
        ]
        estimate = np.vstack([xi1, x2_hat, xi3, x4_hat])
        return np.ascontiguousarray(np.vstack(rows)), np.ascontiguousarray(estimate)

    # ------------------------------------------------------------------ the hot path
    @property
    def affine_matrix(self) -> np.ndarray:
        """W of ``W z = (affine part of ξ', v̂, τ̂)``, shape (6 n, 10 n), read-only.

        z = (ξ1, ξ2, ξ3, ξ4, y1, y2, u, qd, qd', qd''); ξ' is the first 4 n rows plus ABA of
        the last 2 n rows (velocity v̂ and torque τ̂ of (10.2)) added to the ξ2' rows.
        """
        view = self._affine.view()
        view.flags.writeable = False
        return view

    @property
    def estimate_matrix(self) -> np.ndarray:
        """E of ``x̂ = E z``, the estimates (9) in error coordinates, shape (4 n, 10 n), read-only.

        z is that of :attr:`affine_matrix`; the columns of u are zero.
        """
        view = self._estimate.view()
        view.flags.writeable = False
        return view

    def derivative(self, t: float, xi, y1, y2, u, out: np.ndarray | None = None) -> np.ndarray:
        """ξ' of (10) at time ``t``.

        Parameters
        ----------
        t : float
            Time [s], at which the reference is evaluated.
        xi : array_like, shape (4 n,) or (4, n)
            Observer state (ξ1, ξ2, ξ3, ξ4) [rad, rad/s, rad, rad/s].
        y1 : array_like, shape (n,)
            Measured link positions [rad].
        y2 : array_like, shape (n,)
            Measured motor positions [rad].
        u : array_like, shape (n,)
            Motor torques [N·m].
        out : numpy.ndarray, shape (4 n,), optional
            Where to write ξ' [rad/s, rad/s², rad/s, rad/s²].

        Returns
        -------
        numpy.ndarray, shape (4 n,)
            ξ' [rad/s, rad/s², rad/s, rad/s²].
        """
        n = self.n
        if not (type(t) is float and math.isfinite(t)):
            t = as_number(t, "t", " [s]")
        # Fast path: float64 ndarrays of the right shapes, recognised by one tuple comparison
        # (float64 is a singleton dtype); anything else takes the per-argument checks.
        try:
            fast = (
                xi.shape,
                y1.shape,
                y2.shape,
                u.shape,
                xi.dtype,
                y1.dtype,
                y2.dtype,
                u.dtype,
            ) == self._signature and type(xi) is type(y1) is type(y2) is type(u) is np.ndarray
        except AttributeError:  # not arrays
            fast = False
        if not fast:
            xi, y1, y2, u = self._checked_inputs(xi, y1, y2, u)
        if out is None:
            out = np.empty(4 * n)
        elif not (
            type(out) is np.ndarray and out.shape == self._flat_shape and out.dtype is _FLOAT
        ):
            raise ShapeError(f"out has shape {np.shape(out)}, expected ({4 * n},) of float64")
        self._z_xi[:] = xi
        self._z_y1[:] = y1
        self._z_y2[:] = y2
        self._z_u[:] = u
        inputs = self._z_inputs
        # z·z is finite exactly when every entry is, unless it overflows: then decide per entry.
        if not math.isfinite(inputs.dot(inputs)):
            self._checked_inputs(xi, y1, y2, u)
        return self._finish(t, y1, out)

    def _checked_inputs(self, xi, y1, y2, u):
        """The full checks, naming the argument at fault."""
        n = self.n
        xi = np.asarray(xi, dtype=float) if not isinstance(xi, np.ndarray) else xi
        if xi.shape == (4, n):
            xi = xi.reshape(-1)
        return (
            as_vector(xi, 4 * n, "xi"),
            as_vector(y1, n, "y1"),
            as_vector(y2, n, "y2"),
            as_vector(u, n, "u"),
        )

    def _finish(self, t, y1, out: np.ndarray) -> np.ndarray:
        self._reference_into(t, self._reference_slot)  # straight into z, no copy
        np.dot(self._affine, self._z, out=self._w)
        out[:] = self._w_xi_dot
        # (10.2): the only nonlinear term, one ABA call
        out[self._xi2] += pin.aba(self._model, self._data, y1, self._w_velocity, self._w_torque)
        return out

    def derivative_unchecked(self, t, xi, y1, y2, u, out: np.ndarray) -> np.ndarray:
        """:meth:`derivative` without input checks: flat float arrays of the right sizes only.

        Parameters
        ----------
        t : float
            Time [s], at which the reference is evaluated.
        xi : numpy.ndarray, shape (4 n,)
            Observer state (ξ1, ξ2, ξ3, ξ4) [rad, rad/s, rad, rad/s].
        y1, y2 : numpy.ndarray, shape (n,)
            Measured link and motor positions [rad].
        u : numpy.ndarray, shape (n,)
            Motor torques [N·m].
        out : numpy.ndarray, shape (4 n,)
            Where to write ξ' [rad/s, rad/s², rad/s, rad/s²].
        """
        self._z_xi[:] = xi
        self._z_y1[:] = y1
        self._z_y2[:] = y2
        self._z_u[:] = u
        return self._finish(t, y1, out)

    def derivative_jacobian(self, t: float, xi, y1, y2, u) -> np.ndarray:
        """Jacobian of ξ' with respect to (ξ, y1, y2, u), shape (4 n, 7 n).

        Unchecked inputs, as for :meth:`derivative_unchecked`; ABA derivatives are Pinocchio's
        analytical ones.

        Parameters
        ----------
        t : float
            Time [s], at which the reference is evaluated.
        xi : numpy.ndarray, shape (4 n,)
            Observer state (ξ1, ξ2, ξ3, ξ4) [rad, rad/s, rad, rad/s].
        y1, y2 : numpy.ndarray, shape (n,)
            Measured link and motor positions [rad].
        u : numpy.ndarray, shape (n,)
            Motor torques [N·m].
        """
        return self.derivative_and_jacobian(t, xi, y1, y2, u, self._jacobian_scratch)

    def derivative_and_jacobian(self, t: float, xi, y1, y2, u, out: np.ndarray) -> np.ndarray:
        """ξ' into ``out`` and its Jacobian (as :meth:`derivative_jacobian`), from one call of
        Pinocchio's ABA derivatives, which also give the ABA result (10.2) needs.

        Unchecked inputs, as for :meth:`derivative_unchecked`.

        Parameters
        ----------
        t : float
            Time [s], at which the reference is evaluated.
        xi : numpy.ndarray, shape (4 n,)
            Observer state (ξ1, ξ2, ξ3, ξ4) [rad, rad/s, rad, rad/s].
        y1, y2 : numpy.ndarray, shape (n,)
            Measured link and motor positions [rad].
        u : numpy.ndarray, shape (n,)
            Motor torques [N·m].
        out : numpy.ndarray, shape (4 n,)
            Where to write ξ' [rad/s, rad/s², rad/s, rad/s²].

        Returns
        -------
        numpy.ndarray, shape (4 n, 7 n)
            The Jacobian of ξ' with respect to (ξ, y1, y2, u) (a new array).
        """
        n = self.n
        self._z_xi[:] = xi
        self._z_y1[:] = y1
        self._z_y2[:] = y2
        self._z_u[:] = u
        self._reference_into(t, self._reference_slot)
        np.dot(self._affine, self._z, out=self._w)
        ddq_dq, ddq_dv, ddq_dtau = pin.computeABADerivatives(
            self._model, self._data, y1, self._w_velocity, self._w_torque
        )
        out[:] = self._w_xi_dot
        out[self._xi2] += self._data.ddq  # (10.2): the ABA result, computed with its derivatives
        affine = self._affine[:, : 7 * n]
        jacobian = affine[: 4 * n].copy()
        jacobian[n : 2 * n] += ddq_dv @ affine[4 * n : 5 * n] + ddq_dtau @ affine[5 * n :]
        jacobian[n : 2 * n, 4 * n : 5 * n] += ddq_dq
        return jacobian

    # ------------------------------------------------------------------ estimates (9)
    def estimate(self, t: float, xi, y1, y2) -> np.ndarray:
        """The estimates x̂ of (9), shape (4, n), in error coordinates [rad, rad/s, rad, rad/s].

        Parameters
        ----------
        t : float
            Time [s], at which the reference is evaluated.
        xi : array_like, shape (4 n,) or (4, n)
            Observer state (ξ1, ξ2, ξ3, ξ4) [rad, rad/s, rad, rad/s].
        y1, y2 : array_like, shape (n,)
            Measured link and motor positions [rad].
        """
        n = self.n
        xi = as_vector(np.asarray(xi, dtype=float).reshape(-1), 4 * n, "xi")
        y1 = as_vector(y1, n, "y1")
        y2 = as_vector(y2, n, "y2")
        return self.estimate_unchecked(t, xi, y1, y2, np.empty(4 * n)).reshape(4, n)

    def estimate_unchecked(self, t: float, xi, y1, y2, out: np.ndarray) -> np.ndarray:
        """The estimates (9), x̂ = (x̂1, x̂2, x̂3, x̂4), written into ``out`` of shape (4 n,).

        Error coordinates [rad, rad/s, rad, rad/s]; the estimated link velocity is
        x̂2 + qd'. Unchecked flat float arrays, no allocation: for per-sample use. The one
        implementation of (9): :attr:`estimate_matrix` times (ξ, y1, y2, 0, qd, qd', qd'').

        Parameters
        ----------
        t : float
            Time [s], at which the reference is evaluated.
        xi : numpy.ndarray, shape (4 n,)
            Observer state (ξ1, ξ2, ξ3, ξ4) [rad, rad/s, rad, rad/s].
        y1, y2 : numpy.ndarray, shape (n,)
            Measured link and motor positions [rad].
        out : numpy.ndarray, shape (4 n,)
            Where to write x̂ [rad, rad/s, rad, rad/s].
        """
        n = self.n
        z = self._z_estimate
        z[: 4 * n] = xi
        z[4 * n : 5 * n] = y1
        z[5 * n : 6 * n] = y2
        self._estimate_reference[...] = self.reference.evaluate(t)
        return np.dot(self._estimate, z, out=out)

    def estimate_many(self, reference, xi, y1, y2) -> np.ndarray:
        """Estimates (9) along a trajectory, with :attr:`estimate_matrix`.

        Parameters
        ----------
        reference : numpy.ndarray, shape (N, 3, n)
            qd, qd', qd'' at each sample [rad, rad/s, rad/s²].
        xi : numpy.ndarray, shape (N, 4, n)
            Observer states (ξ1, ξ2, ξ3, ξ4) [rad, rad/s, rad, rad/s].
        y1, y2 : numpy.ndarray, shape (N, n)
            Measured link and motor positions [rad].

        Returns
        -------
        numpy.ndarray, shape (N, 4, n)
            x̂ in error coordinates [rad, rad/s, rad, rad/s].
        """
        n = self.n
        samples = np.shape(xi)[0]
        z = np.zeros((samples, 10 * n))
        z[:, : 4 * n] = np.reshape(xi, (samples, 4 * n))
        z[:, 4 * n : 5 * n] = y1
        z[:, 5 * n : 6 * n] = y2
        z[:, 7 * n :] = np.reshape(reference, (samples, 3 * n))
        return (z @ self._estimate.T).reshape(samples, 4, n)

    def link_velocity(self, t: float, xi, y1, y2) -> np.ndarray:
        """Estimated link velocities x̂2 + qd', shape (n,) [rad/s].

        Parameters
        ----------
        t : float
            Time [s], at which the reference is evaluated.
        xi : array_like, shape (4 n,) or (4, n)
            Observer state (ξ1, ξ2, ξ3, ξ4) [rad, rad/s, rad, rad/s].
        y1, y2 : array_like, shape (n,)
            Measured link and motor positions [rad].
        """
        return self.estimate(t, xi, y1, y2)[1] + self.reference.evaluate(t)[1]

    def motor_velocity(self, t: float, xi, y1, y2) -> np.ndarray:
        """Estimated motor velocities x̂4, shape (n,) [rad/s].

        Parameters
        ----------
        t : float
            Time [s], at which the reference is evaluated.
        xi : array_like, shape (4 n,) or (4, n)
            Observer state (ξ1, ξ2, ξ3, ξ4) [rad, rad/s, rad, rad/s].
        y1, y2 : array_like, shape (n,)
            Measured link and motor positions [rad].
        """
        return self.estimate(t, xi, y1, y2)[3]

    def initial_state(self, t0: float, x_hat0, y1, y2) -> np.ndarray:
        """The observer state ξ(t0) that gives the initial estimate ``x_hat0``.

        ``x_hat0`` is absolute, (q̂1, q̂1', q̂2, q̂2'), like the plant's initial state; None
        starts the estimate from the measurements: q̂1 = y1 (so x̂1 = y1 - qd), q̂2 = y2 and
        zero velocities. In the error coordinates (6) the estimate is x̂1 = q̂1 - qd,
        x̂2 = q̂1' - qd', x̂3 = q̂2, x̂4 = q̂2', and (9) solved for ξ gives ξ1 = x̂1, ξ3 = x̂3,
        ξ2 = x̂2 - k1 (y1 - qd - x̂1), ξ4 = x̂4 - k2 (y2 - x̂3).

        Parameters
        ----------
        t0 : float
            Initial time [s].
        x_hat0 : array_like, shape (4, n) or (4 n,), or None
            Initial estimate (q̂1, q̂1', q̂2, q̂2') [rad, rad/s, rad, rad/s].
        y1, y2 : array_like, shape (n,)
            Link and motor positions measured at t0 [rad].

        Returns
        -------
        numpy.ndarray, shape (4 n,)
        """
        n = self.n
        y1 = as_vector(y1, n, "y1")
        y2 = as_vector(y2, n, "y2")
        if x_hat0 is None:
            absolute = np.zeros((4, n))
            absolute[0] = y1
            absolute[2] = y2
        else:
            absolute = np.asarray(x_hat0, dtype=float)
            absolute = as_vector(absolute.reshape(-1), 4 * n, "x_hat0").reshape(4, n)
        reference = self.reference.evaluate(t0)
        x_hat = absolute.copy()
        x_hat[0] -= reference[0]  # (6): x̂1 = q̂1 - qd
        x_hat[1] -= reference[1]  # x̂2 = q̂1' - qd'
        xi = x_hat.copy()
        xi[1] -= self.matrices.k1 * (y1 - reference[0] - x_hat[0])
        xi[3] -= self.matrices.k2 * (y2 - x_hat[2])
        return xi.reshape(-1)

    def describe(self) -> dict:
        """A JSON-serialisable description: gains and reference."""
        return {"gains": self.gains.describe(), "reference": self.reference.describe()}
