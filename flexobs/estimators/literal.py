"""Observer (10) written as the paper writes it: the benchmark baseline and an independent check.

:class:`flexobs.Observer` never forms B1: it folds everything affine into one matrix product and
gets (10.2) from one ABA call. :class:`LiteralObserver` computes the same ξ' the way (10) reads,

    B1(y1) ξ2' = -C1(y1, v̂) v̂ - K (y1 - ξ3) - h(y1) - B1(y1) qd'' + H̃21 e1 + H̃22 e3    (10.2)

with B1 from CRBA, C1 from ``computeCoriolisMatrix``, h from ``computeGeneralizedGravity`` and a
Cholesky solve, and (10.1), (10.3), (10.4) term by term.

What it shares with :class:`flexobs.Observer`: the argument checks and the reference object
(``observer_parts``), and the matrices H11, H12, H21, H22, H31, H32 of
:class:`flexobs.ObserverMatrices` (conditions (17) for H12, H21, H22). The gains of (10.4) it forms
itself from the free gains and the robot, without :class:`flexobs.ObserverMatrices`: (17) gives
H41 = 0 and H42 = P4⁻¹ P3 - B3⁻¹ K, hence H̃41 = H41 + k2 H31 = k2 H31 and
H̃42 = H42 + k2 H32, with P4⁻¹ P3 by a Cholesky solve. H̃21 e1 + H̃22 e3 is applied as written
below. So agreement of the two checks the affine assembly, the ABA shortcut, the H̃ relations
of the reading notes and the H42 of (17); it does not check H12 (see the tests of (17)).

It is written with the same care as the real observer, so that a benchmark compares
formulations and not sloppiness: every buffer is preallocated, the model is never rebuilt, it
owns its ``pinocchio.Data``, and H̃21 e1 + H̃22 e3 is applied as H21 e1 + H22 e3 + k1 B1 (H11 e1 +
H12 e3) (two matrix-vector products instead of forming H̃21 = H21 + k1 B1 H11 and H̃22, two
matrix-matrix products per call). The solve is LAPACK's ``dposv`` (Cholesky factorisation and
solve in one call, reading one triangle), in place; it does exactly what
``scipy.linalg.cho_factor`` + ``cho_solve`` do, without their Python overhead (measured on the
PUMA 560: ``dposv`` about 1 µs, ``numpy.linalg.solve`` 4 µs, ``cho_factor`` + ``cho_solve``
14 µs). The only allocations per call are the arrays Pinocchio's Python bindings return (B1, C1,
h) and whatever the reference's own evaluation allocates.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.linalg import cho_factor, cho_solve, lapack

from ..errors import ModelError
from ..model.robot import ElasticRobot
from .gains import ObserverGains
from .observer import observer_parts

__all__ = ["LiteralObserver"]

_POSV = lapack.get_lapack_funcs("posv", (np.zeros((1, 1)),))


class LiteralObserver:
    """Observer (10) with B1, C1 and h formed explicitly and (10.2) solved by Cholesky.

    Parameters
    ----------
    robot : ElasticRobot
        The robot whose link and motor velocities are estimated.
    gains : ObserverGains
        The free design choices; the rest follows from (17) (H̃41 and H̃42 formed here).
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
        self._data = robot.model.createData()  # its own, never shared
        self._K = np.ascontiguousarray(robot.K)
        self._B3_inv = 1.0 / np.diag(robot.B3)  # B3 is diagonal (ElasticRobot)
        self._B3_inv_K = self._B3_inv[:, None] * robot.K  # B3⁻¹ K, B3 diagonal
        # (10.4)'s gains from the free ones, not from ObserverMatrices (see the module notes)
        P3, P4, H31, H32 = (gains.matrix(name, n) for name in ("P3", "P4", "H31", "H32"))
        k2 = float(gains.k2)
        H42 = cho_solve(cho_factor(P4), P3) - self._B3_inv_K  # (17): P4⁻¹ P3 - B3⁻¹ K
        self._H41t = k2 * H31  # H̃41 = H41 + k2 H31 with H41 = 0 (17)
        self._H42t = H42 + k2 * H32  # H̃42 = H42 + k2 H32
        self._e1 = np.zeros(n)
        self._e3 = np.zeros(n)
        self._spring = np.zeros(n)  # y1 - ξ3
        self._x2_hat = np.zeros(n)
        self._v_hat = np.zeros(n)
        self._injection = np.zeros(n)  # H11 e1 + H12 e3
        self._rhs = np.zeros(n)
        self._scratch = np.zeros(n)
        self._product = np.zeros(n)
        # pin 4.1's Python crba returns the full symmetric B1; a binding that fills only the
        # upper triangle (as the C++ crba does) is detected once here, not on every call.
        probe = pin.crba(self._model, self._data, pin.neutral(self._model) + 0.3)
        self._symmetrise = not np.array_equal(probe, probe.T)

    def derivative_unchecked(self, t, xi, y1, y2, u, out: np.ndarray) -> np.ndarray:
        """ξ' of (10) at time ``t``, written into ``out``.

        Parameters
        ----------
        t : float
            Time [s].
        xi : numpy.ndarray, shape (4 n,)
            Observer state (ξ1, ξ2, ξ3, ξ4) [rad, rad/s, rad, rad/s].
        y1, y2 : numpy.ndarray, shape (n,)
            Measured link and motor positions [rad].
        u : numpy.ndarray, shape (n,)
            Motor torques [N·m].
        out : numpy.ndarray, shape (4 n,)
            Where ξ' is written [rad/s, rad/s², rad/s, rad/s²].

        Inputs are not checked: flat float64 arrays of the right sizes only, as for
        :meth:`flexobs.Observer.derivative_unchecked`.
        """
        n = self.n
        m = self.matrices
        xi1, xi2, xi3, xi4 = xi[:n], xi[n : 2 * n], xi[2 * n : 3 * n], xi[3 * n :]
        qd, qd_dot, qd_ddot = self.reference.evaluate(t)
        e1, e3, spring = self._e1, self._e3, self._spring
        scratch, product = self._scratch, self._product
        np.subtract(y1, qd, out=e1)
        e1 -= xi1
        np.subtract(y2, xi3, out=e3)
        np.subtract(y1, xi3, out=spring)
        x2_hat = self._x2_hat
        np.multiply(e1, m.k1, out=x2_hat)
        x2_hat += xi2  # (9)
        v_hat = self._v_hat
        np.add(x2_hat, qd_dot, out=v_hat)
        injection = self._injection
        np.dot(m.H11, e1, out=injection)
        np.dot(m.H12, e3, out=scratch)
        injection += scratch

        # (10.1)
        np.add(x2_hat, injection, out=out[:n])

        # (10.3)
        xi3_dot = out[2 * n : 3 * n]
        np.dot(m.H31, e1, out=xi3_dot)
        np.dot(m.H32, e3, out=scratch)
        xi3_dot += scratch
        np.multiply(e3, m.k2, out=scratch)
        xi3_dot += scratch
        xi3_dot += xi4

        # (10.4)
        xi4_dot = out[3 * n :]
        np.dot(self._B3_inv_K, spring, out=xi4_dot)
        np.multiply(self._B3_inv, u, out=scratch)
        xi4_dot += scratch
        np.dot(self._H41t, e1, out=scratch)
        xi4_dot += scratch
        np.dot(self._H42t, e3, out=scratch)
        xi4_dot += scratch

        # (10.2): B1 ξ2' = -C1 v̂ v̂ - K (y1 - ξ3) - h - B1 qd'' + H̃21 e1 + H̃22 e3
        B1 = pin.crba(self._model, self._data, y1)  # a fresh array from the binding
        if self._symmetrise:
            B1 = np.triu(B1) + np.triu(B1, 1).T
        C1 = pin.computeCoriolisMatrix(self._model, self._data, y1, v_hat)
        h = pin.computeGeneralizedGravity(self._model, self._data, y1)
        rhs = self._rhs
        np.dot(C1, v_hat, out=rhs)
        np.negative(rhs, out=rhs)
        np.dot(self._K, spring, out=scratch)
        rhs -= scratch
        rhs -= h
        # -B1 qd'' + k1 B1 (H11 e1 + H12 e3): the y1-dependent halves of H̃21 e1 + H̃22 e3
        np.multiply(injection, m.k1, out=scratch)
        scratch -= qd_ddot
        np.dot(B1, scratch, out=product)
        rhs += product
        np.dot(m.H21, e1, out=scratch)
        rhs += scratch
        np.dot(m.H22, e3, out=scratch)
        rhs += scratch
        # Cholesky of B1, reading its upper triangle (B1.T is Fortran-ordered: lower=1), and
        # solve, both in place
        _, solution, info = _POSV(B1.T, rhs, lower=1, overwrite_a=1, overwrite_b=1)
        if info != 0:
            raise ModelError(
                f"B1(y1) is not positive definite at y1 = {np.asarray(y1).tolist()} "
                f"(LAPACK posv info={info})"
            )
        out[n : 2 * n] = solution
        return out
