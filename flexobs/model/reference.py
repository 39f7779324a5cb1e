"""Reference trajectories qd(t) for the links, with the derivatives the observer needs.

The observer (10) needs qd, qd' and qd'' at every instant. A :class:`Reference` returns them as
one array of shape (3, n) from :meth:`Reference.evaluate`; the last evaluation is cached, since
the plant, the controller and the observer all ask for the same instant within one ODE step.

The tracking controller's feedforward also needs the third and fourth derivatives of qd.
:meth:`Reference.evaluate_derivatives` returns qd and its first four derivatives as shape
(5, n): exactly for :class:`SigmoidReference` (closed form), :class:`SampledReference` (its
quintic spline) and :class:`ConstantReference` (zero). A :class:`CallableReference` gives only
qd, qd', qd'', so its third and fourth derivatives are central differences of qd''
(``exact_derivatives`` is False).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from scipy.interpolate import make_interp_spline

from .._validate import as_vector
from ..errors import ArgumentError, ArgumentTypeError, ShapeError

__all__ = [
    "Reference",
    "SigmoidReference",
    "ConstantReference",
    "CallableReference",
    "SampledReference",
    "as_reference",
]


class Reference:
    """Base class: a reference trajectory for ``n`` link coordinates.

    Subclasses implement ``_fill``, writing qd, qd', qd'' at time ``t`` into a (3, n) array,
    and, when they can, ``_fill_derivatives``, writing qd and four derivatives into (5, n).

    Parameters
    ----------
    n : int
        Number of link coordinates [count].

    Attributes
    ----------
    exact_derivatives : bool
        Whether the third and fourth derivatives of :meth:`evaluate_derivatives` are exact
        (otherwise central differences of qd'' with step :attr:`difference_step`).
    """

    exact_derivatives = False
    #: Step [s] of the central differences of qd'' when no closed form exists.
    difference_step = 1e-3

    def __init__(self, n: int) -> None:
        if int(n) < 1:
            raise ArgumentError(f"reference size n must be at least 1, got {n}")
        self.n = int(n)
        self._cache_t = np.nan
        self._cache = np.zeros((3, self.n))

    def evaluate(self, t: float, out: np.ndarray | None = None) -> np.ndarray:
        """qd, qd', qd'' at time ``t`` [s], shape (3, n) [rad, rad/s, rad/s²].

        Without ``out`` the returned array is an internal buffer, valid until the next call.

        Parameters
        ----------
        t : float
            Time [s].
        out : numpy.ndarray, shape (3, n), optional
            Where to write the result [rad, rad/s, rad/s²].
        """
        if t != self._cache_t:
            self._fill(float(t), self._cache)
            self._cache_t = t
        if out is None:
            return self._cache
        out[...] = self._cache
        return out

    def evaluate_into(self, t: float, out: np.ndarray) -> np.ndarray:
        """qd, qd', qd'' at time ``t`` [s] written into ``out`` (3, n), bypassing the cache.

        For callers that ask at instants of their own (a controller differentiating at t ± h)
        and must not evict the shared instant from the cache.

        Parameters
        ----------
        t : float
            Time [s].
        out : numpy.ndarray, shape (3, n)
            Where to write the result [rad, rad/s, rad/s²].
        """
        self._fill(float(t), out)
        return out

    def evaluate_many(self, t: np.ndarray) -> np.ndarray:
        """qd, qd', qd'' at each of the times ``t``, shape (N, 3, n) [rad, rad/s, rad/s²].

        Parameters
        ----------
        t : array_like, shape (N,)
            Times [s].
        """
        t = np.asarray(t, dtype=float).reshape(-1)
        values = np.empty((t.size, 3, self.n))
        for i, time in enumerate(t):
            self._fill(float(time), values[i])
        return values

    def evaluate_derivatives(self, t: float, out: np.ndarray) -> np.ndarray:
        """qd and its first four time derivatives at ``t`` [s], written into ``out`` (5, n).

        Units [rad, rad/s, rad/s², rad/s³, rad/s⁴]. Bypasses the cache, like
        :meth:`evaluate_into`. The last two rows are exact when :attr:`exact_derivatives` is
        True; otherwise central differences of qd'' (error O(h²) of qd's fifth and sixth
        derivatives, h = :attr:`difference_step`).

        Parameters
        ----------
        t : float
            Time [s].
        out : numpy.ndarray, shape (5, n)
            Where to write the result [rad, rad/s, rad/s², rad/s³, rad/s⁴].
        """
        self._fill_derivatives(float(t), out)
        return out

    def _fill_derivatives(self, t: float, out: np.ndarray) -> None:
        """Fallback: the third and fourth derivatives from central differences of qd''."""
        step = self.difference_step
        self._fill(t, out[:3])
        scratch = np.empty((2, 3, self.n))
        self._fill(t - step, scratch[0])
        self._fill(t + step, scratch[1])
        out[3] = (scratch[1, 2] - scratch[0, 2]) / (2.0 * step)
        out[4] = (scratch[1, 2] - 2.0 * out[2] + scratch[0, 2]) / (step * step)

    def _fill(self, t: float, out: np.ndarray) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def describe(self) -> dict:
        """A JSON-serialisable description, for result files."""
        return {"type": type(self).__name__, "n": self.n}


class SigmoidReference(Reference):
    """The paper's reference qd(t) = offset + amplitude (1 - 2 / (1 + e^t)) per joint.

    1 - 2/(1 + e^t) = tanh(t/2): it starts at 0 with velocity ½ and settles at 1.

    Parameters
    ----------
    amplitude : array_like, shape (n,)
        Final value minus the start value per joint [rad]; 0 holds a joint still.
    offset : array_like, shape (n,), optional
        Value at t = 0 [rad].
    """

    def __init__(self, amplitude, offset=None) -> None:
        amplitude = np.atleast_1d(np.asarray(amplitude, dtype=float))
        super().__init__(amplitude.size)
        self.amplitude = as_vector(amplitude, self.n, "amplitude").copy()
        self.offset = (
            np.zeros(self.n) if offset is None else as_vector(offset, self.n, "offset").copy()
        )
        # Read-only, so that the offset flag below cannot go stale.
        self.amplitude.flags.writeable = False
        self.offset.flags.writeable = False
        self._has_offset = bool(np.any(self.offset))
        self._coefficients = np.zeros((5, 1))
        self._coefficients_flat = self._coefficients.reshape(-1)
        self._coefficients3 = self._coefficients[:3]  # views made once: slicing costs time

    exact_derivatives = True

    def _fill(self, t: float, out: np.ndarray) -> None:
        s = math.tanh(0.5 * t)
        ds = 0.5 * (1.0 - s * s)  # d/dt tanh(t/2)
        c = self._coefficients_flat
        c[0] = s
        c[1] = ds
        c[2] = -s * ds  # d/dt ds = -s ds
        np.multiply(self._coefficients3, self.amplitude, out=out)
        if self._has_offset:
            out[0] += self.offset

    def _fill_derivatives(self, t: float, out: np.ndarray) -> None:
        s = math.tanh(0.5 * t)
        ds = 0.5 * (1.0 - s * s)
        # From s' = ds and ds' = -s ds: third derivative ds (s² - ds), fourth s ds (4 ds - s²).
        self._coefficients_flat[:] = (s, ds, -s * ds, ds * (s * s - ds), s * ds * (4 * ds - s * s))
        np.multiply(self._coefficients, self.amplitude, out=out)
        if self._has_offset:
            out[0] += self.offset

    def describe(self) -> dict:
        return {
            "type": "SigmoidReference",
            "n": self.n,
            "amplitude": self.amplitude.tolist(),
            "offset": self.offset.tolist(),
        }


class ConstantReference(Reference):
    """A constant set point qd [rad] with zero velocity and acceleration.

    Parameters
    ----------
    qd : array_like, shape (n,)
        The set point [rad].
    """

    def __init__(self, qd) -> None:
        qd = np.atleast_1d(np.asarray(qd, dtype=float))
        super().__init__(qd.size)
        self.qd = as_vector(qd, self.n, "qd")

    exact_derivatives = True

    def _fill(self, t: float, out: np.ndarray) -> None:
        out[0] = self.qd
        out[1:] = 0.0

    _fill_derivatives = _fill

    def describe(self) -> dict:
        return {"type": "ConstantReference", "n": self.n, "qd": self.qd.tolist()}


class CallableReference(Reference):
    """A user trajectory given as a function ``t -> (qd, qd', qd'')``.

    Parameters
    ----------
    function : callable
        Takes a time [s] and returns three arrays of shape (n,) (or one of shape (3, n)).
    n : int
        Number of link coordinates [count].
    """

    def __init__(self, function: Callable, n: int) -> None:
        if not callable(function):
            raise ArgumentTypeError(f"function must be callable, got {type(function).__name__}")
        super().__init__(n)
        self.function = function
        self._fill(0.0, np.empty((3, self.n)))  # fail early on a wrong shape

    def _fill(self, t: float, out: np.ndarray) -> None:
        value = np.asarray(self.function(t), dtype=float)
        if value.shape != (3, self.n):
            raise ShapeError(
                f"reference function returned shape {value.shape} at t={t}, expected "
                f"(3, {self.n}): qd, qd', qd''"
            )
        if not np.all(np.isfinite(value)):
            raise ArgumentError(f"reference function returned non-finite values at t={t}: {value}")
        out[...] = value


class SampledReference(Reference):
    """A trajectory from samples, through a smooth (quintic) interpolating spline.

    Before the first and after the last sample the trajectory holds the end position with zero
    velocity and acceleration.

    Parameters
    ----------
    t : array_like, shape (N,)
        Strictly increasing sample times [s], N >= 6.
    qd : array_like, shape (N, n)
        Link positions at those times [rad].
    """

    def __init__(self, t, qd) -> None:
        t = np.asarray(t, dtype=float)
        qd = np.asarray(qd, dtype=float)
        if qd.ndim == 1:
            qd = qd[:, None]
        if t.ndim != 1 or qd.shape[0] != t.size:
            raise ShapeError(f"t has shape {t.shape} and qd {qd.shape}; expected (N,) and (N, n)")
        if t.size < 6:
            raise ShapeError(f"a quintic spline needs at least 6 samples, got {t.size}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(qd))):
            bad = int(np.flatnonzero(~(np.isfinite(t) & np.all(np.isfinite(qd), axis=1)))[0])
            raise ArgumentError(
                f"samples hold non-finite values: sample {bad} has t = {float(t[bad])!r}, "
                f"qd = {qd[bad].tolist()}"
            )
        if not np.all(np.diff(t) > 0):
            bad = int(np.flatnonzero(np.diff(t) <= 0)[0])
            raise ArgumentError(
                f"sample times t must be strictly increasing [s]: t[{bad}] = {float(t[bad])!r}, "
                f"t[{bad + 1}] = {float(t[bad + 1])!r}"
            )
        super().__init__(qd.shape[1])
        self.t_start, self.t_end = float(t[0]), float(t[-1])
        self._spline = make_interp_spline(t, qd, k=5)
        self._derivatives = (self._spline,) + tuple(self._spline.derivative(k) for k in range(1, 5))

    exact_derivatives = True

    def _fill(self, t: float, out: np.ndarray) -> None:
        if t < self.t_start or t > self.t_end:
            out[0] = self._spline(min(max(t, self.t_start), self.t_end))
            out[1:] = 0.0
            return
        for order in range(out.shape[0]):  # 3 rows for _fill, 5 for _fill_derivatives
            out[order] = self._derivatives[order](t)

    _fill_derivatives = _fill

    def describe(self) -> dict:
        return {
            "type": "SampledReference",
            "n": self.n,
            "t_start": self.t_start,
            "t_end": self.t_end,
        }


def as_reference(reference, n: int) -> Reference:
    """Accept a :class:`Reference` or a callable and check its size against ``n`` joints.

    Parameters
    ----------
    reference : Reference or callable
        A reference, or a function ``t -> (qd, qd', qd'')`` (see :class:`CallableReference`).
    n : int
        Number of link coordinates of the robot [count].
    """
    if isinstance(reference, Reference):
        if reference.n != n:
            raise ShapeError(f"reference has {reference.n} coordinates, the robot has {n} joints")
        return reference
    if callable(reference):
        return CallableReference(reference, n)
    raise ArgumentTypeError(
        f"reference must be a flexobs Reference or a callable t -> (qd, qd', qd''), got "
        f"{type(reference).__name__}"
    )
