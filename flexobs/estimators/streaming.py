"""The streaming interface every flexobs estimator shares: ``reset`` once, then ``update``.

An estimator sees, per sample k, the time t_k [s], the measured link and motor positions
y1 = q1(t_k) and y2 = q2(t_k) (motor positions reflected to the link side) and the motor torque
u_k [N·m or N]; it returns the estimated link and motor positions and velocities
(q̂1, q̂1', q̂2, q̂2') at t_k in joint space, absolute (not the paper's error coordinates).

Conventions shared by every estimator:

- The sample period is t_k - t_{k-1}; it may vary from sample to sample.
- The torque u_k is held over [t_k, t_{k+1}) (zero-order hold, what a digital controller
  applies); an estimator may offer ``torque_hold="first-order"`` for a torque that is a sampled
  continuous signal.
- ``reset(t0, y1, y2, x_hat0=None, u=None)`` starts the estimate; without ``x_hat0`` it starts
  from the measurements: q̂1 = y1, q̂2 = y2, zero velocities.
- A sample that is rejected (wrong shape, a non-finite value, t not after the previous t)
  raises :class:`flexobs.SampleError` and leaves the estimator's state exactly as it was; an
  estimate that becomes non-finite raises :class:`flexobs.EstimationError`, and the state stays
  at the last good sample.

The same object serves a control loop (one ``update`` per tick), a simulation and a log
(:meth:`StreamingEstimator.run` over arrays, :func:`flexobs.estimate_log` over a file).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np

from .._validate import as_vector
from ..errors import ArgumentTypeError, EstimationError, SampleError, ShapeError

__all__ = ["Estimate", "StreamingEstimator", "single_threaded_blas"]

_FLOAT = np.dtype(float)


def single_threaded_blas():
    """A context in which BLAS uses one thread: what per-sample work on small matrices wants.

    A multi-threaded BLAS hands each product of small matrices (the EKF's 4n-square
    covariance, a matrix exponential) to its threads and waits for them; on a busy machine that
    wait costs far more than the product (measured: an EKF update on the pendulum took 4.3 ms
    with OpenBLAS's threads on two loaded cores, 0.23 ms with one). :meth:`StreamingEstimator.run`
    and :func:`flexobs.estimate_log` run inside it; a control loop calling ``update`` directly
    can do the same (``with single_threaded_blas(): ...``), or set ``OPENBLAS_NUM_THREADS=1``.
    """
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


class Estimate:
    """One sample's estimate, absolute and in joint space.

    Parameters
    ----------
    t : float
        Time of the sample [s].
    x : numpy.ndarray, shape (4, n)
        (q̂1, q̂1', q̂2, q̂2') [rad, rad/s, rad, rad/s] ([m, m/s] for prismatic joints).

    Attributes
    ----------
    t : float
        Time of the sample [s].
    x : numpy.ndarray, shape (4, n)
        Rows q̂1 [rad or m], q̂1' [rad/s or m/s], q̂2 [rad or m, link side], q̂2' [rad/s or m/s].
    q1, dq1, q2, dq2 : numpy.ndarray, shape (n,)
        The rows of ``x`` (views).
    """

    __slots__ = ("t", "x")

    def __init__(self, t: float, x: np.ndarray) -> None:
        self.t = t
        self.x = x

    @property
    def q1(self) -> np.ndarray:
        """Estimated link positions, shape (n,) [rad or m]."""
        return self.x[0]

    @property
    def dq1(self) -> np.ndarray:
        """Estimated link velocities, shape (n,) [rad/s or m/s]."""
        return self.x[1]

    @property
    def q2(self) -> np.ndarray:
        """Estimated motor positions (link side), shape (n,) [rad or m]."""
        return self.x[2]

    @property
    def dq2(self) -> np.ndarray:
        """Estimated motor velocities (link side), shape (n,) [rad/s or m/s]."""
        return self.x[3]

    def __repr__(self) -> str:
        return f"Estimate(t={self.t!r}, q1={self.q1}, dq1={self.dq1}, q2={self.q2}, dq2={self.dq2})"


class StreamingEstimator(ABC):
    """Base of every estimator: input checks, the sample clock, and all-or-nothing updates.

    Subclasses implement ``_start`` (the state at the first sample) and ``_advance``
    (a candidate state at the next sample, written into their own scratch buffers, and its
    estimate), then ``_accept`` (make the candidate the state). The base class checks every
    sample before ``_advance`` runs and checks the estimate before ``_accept``, so a
    rejected sample changes nothing.

    Parameters
    ----------
    n : int
        Number of joints [count].
    joint_names : sequence of str, optional
        Joint names, for messages and logs.

    Attributes
    ----------
    n : int
    joint_names : tuple of str
    t : float or None
        Time of the last accepted sample [s], None before :meth:`reset`.
    samples : int
        Samples accepted since the last :meth:`reset` (the first counts).
    """

    #: Short name, as used by ``flexobs estimate --estimator``.
    name = "estimator"

    def __init__(self, n: int, joint_names=None) -> None:
        self.n = int(n)
        self.joint_names = (
            tuple(joint_names)
            if joint_names is not None
            else tuple(f"joint{i + 1}" for i in range(self.n))
        )
        self.t: float | None = None
        self.samples = 0
        self._signature = ((self.n,),) * 3 + (_FLOAT,) * 3
        self._out = np.zeros((4, self.n))
        self._flat = self._out.reshape(-1)

    # ------------------------------------------------------------------ public interface
    def reset(self, t0: float, y1, y2, x_hat0=None, u=None) -> Estimate:
        """Start estimating at the first sample.

        Parameters
        ----------
        t0 : float
            Time of the first sample [s].
        y1, y2 : array_like, shape (n,)
            Measured link and motor positions (link side) [rad or m].
        x_hat0 : array_like, shape (4, n) or (4 n,), optional
            Initial estimate (q̂1, q̂1', q̂2, q̂2') [rad, rad/s, rad, rad/s]; by default the
            measured positions and zero velocities.
        u : array_like, shape (n,), optional
            Motor torque held from t0 on [N·m or N]; zero by default.

        Returns
        -------
        Estimate
            The estimate at t0.
        """
        t0 = self._time(t0)
        y1, y2, u = self._measurements(y1, y2, np.zeros(self.n) if u is None else u)
        if x_hat0 is None:
            start = None
        else:
            try:
                start = np.asarray(x_hat0, dtype=float)
            except (TypeError, ValueError) as exc:
                raise ArgumentTypeError(
                    f"x_hat0 must be an array of shape (4, {self.n}), got {x_hat0!r}"
                ) from exc
            start = as_vector(start.reshape(-1), 4 * self.n, "x_hat0").reshape(4, self.n)
        self._start(t0, y1, y2, start, u, self._out)
        if not math.isfinite(self._flat @ self._flat):
            raise EstimationError(
                f"{self.name}: the initial estimate at t0 = {t0!r} s is not finite"
            )
        self.t = t0
        self.samples = 1
        return Estimate(t0, self._out.copy())

    def update(self, t: float, y1, y2, u) -> Estimate:
        """Take the sample at ``t`` and return the estimate there.

        Parameters
        ----------
        t : float
            Sample time [s], after the previous sample's.
        y1, y2 : array_like, shape (n,)
            Measured link and motor positions (link side) [rad or m].
        u : array_like, shape (n,)
            Motor torque at t [N·m or N], held until the next sample.

        Returns
        -------
        Estimate

        Raises
        ------
        SampleError
            If the sample is rejected; the state is unchanged.
        EstimationError
            If the estimate became non-finite; the state is unchanged.
        """
        if self.t is None:
            raise SampleError(
                "update() before reset(): call reset(t0, y1, y2) with the first sample"
            )
        if type(t) is not float:
            t = self._time(t)
        period = t - self.t
        if not period > 0.0:  # also catches NaN
            self._time(t)  # a non-finite t names itself
            raise SampleError(f"t = {t!r} s is not after the previous sample's t = {self.t!r} s")
        try:
            fast = (y1.shape, y2.shape, u.shape, y1.dtype, y2.dtype, u.dtype) == self._signature
        except AttributeError:
            fast = False
        # a·a is finite exactly when every entry of a is, unless it overflows: then the full
        # check decides (and names the value at fault).
        if not fast or not math.isfinite(y1 @ y1 + y2 @ y2 + u @ u):
            y1, y2, u = self._measurements(y1, y2, u)
        out = self._out
        self._advance(t, period, y1, y2, u, out)
        if not math.isfinite(self._flat @ self._flat):
            raise EstimationError(
                f"{self.name}: the estimate at t = {t!r} s is not finite (the estimator "
                f"diverged); the state stays at t = {self.t!r} s"
            )
        self._accept()
        self.t = t
        self.samples += 1
        return Estimate(t, out.copy())

    def run(self, t, y1, y2, u, x_hat0=None) -> np.ndarray:
        """Estimate along whole arrays of samples: :meth:`reset` at the first, then :meth:`update`.

        Parameters
        ----------
        t : array_like, shape (N,)
            Sample times [s], increasing.
        y1, y2, u : array_like, shape (N, n)
            Measured link and motor positions [rad or m] and torques [N·m or N].
        x_hat0 : array_like, shape (4, n), optional
            Initial estimate (q̂1, q̂1', q̂2, q̂2') [rad, rad/s, rad, rad/s], as for
            :meth:`reset`.

        Returns
        -------
        numpy.ndarray, shape (N, 4, n)
            (q̂1, q̂1', q̂2, q̂2') at each sample.
        """
        t = np.asarray(t, dtype=float)
        arrays = []
        for name, value in (("y1", y1), ("y2", y2), ("u", u)):
            array = np.ascontiguousarray(value, dtype=float)
            if array.shape != (t.shape[0], self.n):
                raise ShapeError(
                    f"{name} has shape {array.shape}, expected ({t.shape[0]}, {self.n})"
                )
            arrays.append(array)
        y1, y2, u = arrays
        if t.ndim != 1 or t.shape[0] == 0:
            raise ShapeError(f"t has shape {t.shape}, expected (N,) with N >= 1")
        estimates = np.empty((t.shape[0], 4, self.n))
        with single_threaded_blas():
            estimates[0] = self.reset(float(t[0]), y1[0], y2[0], x_hat0, u[0]).x
            for k in range(1, t.shape[0]):
                try:
                    estimates[k] = self.update(float(t[k]), y1[k], y2[k], u[k]).x
                except SampleError as exc:
                    raise SampleError(f"sample {k}: {exc}") from exc
        return estimates

    def describe(self) -> dict:
        """A JSON-serialisable description of the estimator and its settings."""
        return {"estimator": self.name}

    # ------------------------------------------------------------------ for subclasses
    @abstractmethod
    def _start(self, t0: float, y1, y2, x_hat0, u, out: np.ndarray) -> None:
        """Set the state at the first sample and write its estimate into ``out`` (4, n).

        ``x_hat0`` is None or a checked (4, n) array; ``y1``, ``y2``, ``u`` are checked.
        """

    @abstractmethod
    def _advance(self, t: float, period: float, y1, y2, u, out: np.ndarray) -> None:
        """Compute the candidate state at ``t`` (``period`` after the last) without keeping it.

        Write the estimate into ``out`` (4, n). Inputs are checked float arrays of shape (n,),
        which the caller may reuse: copy what must outlive the call.
        """

    @abstractmethod
    def _accept(self) -> None:
        """Make the candidate state of the last ``_advance`` the state."""

    # ------------------------------------------------------------------ checks
    def _time(self, t) -> float:
        if isinstance(t, bool) or not isinstance(t, (int, float, np.floating, np.integer)):
            raise SampleError(f"t must be a number [s], got {t!r}")
        t = float(t)
        if not math.isfinite(t):
            raise SampleError(f"t must be finite [s], got {t!r}")
        return t

    def _measurements(self, y1, y2, u):
        checked = []
        for name, value in (("y1", y1), ("y2", y2), ("u", u)):
            try:
                array = np.asarray(value, dtype=float)
            except (TypeError, ValueError) as exc:
                raise SampleError(f"{name} must be {self.n} numbers, got {value!r}") from exc
            if array.shape != (self.n,):
                raise SampleError(f"{name} has shape {array.shape}, expected ({self.n},)")
            bad = ~np.isfinite(array)
            if bad.any():
                joints = [self.joint_names[i] for i in np.flatnonzero(bad)]
                raise SampleError(f"{name} is not finite for joint(s) {', '.join(joints)}: {array}")
            checked.append(array)
        return tuple(checked)
