"""Model-free velocity estimators, the common practice the paper's observer is compared with.

Both estimators treat each joint and each encoder (link y1, motor y2) on its own and know
nothing of the robot's dynamics; they need only the number of joints.

- :class:`FiniteDifference`: backward differences of the measured positions through a
  first-order low-pass filter, discretised exactly for every (varying) sample period.
- :class:`HighGainObserver`: a linear second-order observer per encoder with a double pole at
  -ω (a high-gain observer in the sense of Khalil, ε = 1/ω), discretised exactly for the
  measurement linearly interpolated between samples.

Neither uses the torque u: it is accepted, as by every estimator, and ignored.
"""

from __future__ import annotations

import math
from numbers import Integral, Real

import numpy as np

from ..errors import ArgumentError, ArgumentTypeError, ShapeError
from ..model.robot import ElasticRobot
from .streaming import StreamingEstimator

__all__ = ["FiniteDifference", "HighGainObserver"]


def _robot_or_n(robot_or_n) -> tuple[int, tuple[str, ...] | None]:
    """Number of joints and joint names from an ElasticRobot or a positive int."""
    if isinstance(robot_or_n, ElasticRobot):
        return robot_or_n.nv, robot_or_n.joint_names
    if isinstance(robot_or_n, Integral) and not isinstance(robot_or_n, bool):
        if robot_or_n < 1:
            raise ArgumentError(f"robot_or_n must be a positive number of joints, got {robot_or_n}")
        return int(robot_or_n), None
    raise ArgumentTypeError(
        f"robot_or_n must be an ElasticRobot or a positive int, got {type(robot_or_n).__name__}"
    )


def _per_joint(
    value, n: int, name: str, unit: str, *, positive: bool = True, infinite: bool = False
) -> np.ndarray:
    """A setting given as one number or one per joint, as a float array (n,).

    ``positive`` asks for every entry > 0, else >= 0; ``infinite`` also admits +inf.
    """
    if isinstance(value, bool) or not (
        isinstance(value, Real) or isinstance(value, (list, tuple, np.ndarray))
    ):
        raise ArgumentTypeError(f"{name} must be a number or {n} numbers {unit}, got {value!r}")
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ArgumentTypeError(
            f"{name} must be a number or {n} numbers {unit}, got {value!r}"
        ) from exc
    if array.ndim == 0:
        array = np.full(n, float(array))
    if array.shape != (n,):
        raise ShapeError(f"{name} has shape {array.shape}, expected () or ({n},) {unit}")
    finite = np.isfinite(array) | (infinite & (array == math.inf))
    bad = ~finite | ((array <= 0) if positive else (array < 0))
    if bad.any():
        what = "positive" if positive else "non-negative"
        what += " (inf allowed)" if infinite else " and finite"
        raise ArgumentError(f"{name} must be {what} {unit}, got {value!r}")
    return array


def _listed(array: np.ndarray | None):
    """A per-joint setting for describe(): a list, None for inf (no filter) entries."""
    if array is None:
        return None
    return [None if value == math.inf else value for value in array.tolist()]


class FiniteDifference(StreamingEstimator):
    """Backward differences of the measured positions through a first-order low-pass filter.

    Per joint and encoder, at each sample k with period h = t_k - t_{k-1} [s]:

        raw = (y_k - y_{k-1}) / h
        v  <- v + (1 - exp(-2π f_c h)) (raw - v)

    the exact discretisation of the filter v' = 2π f_c (raw - v) for ``raw`` held over the
    period, so the filter's time constant 1 / (2π f_c) holds at any period. Positions are the
    measurements themselves: q̂1 = y1, q̂2 = y2.

    Parameters
    ----------
    robot_or_n : ElasticRobot or int
        The robot (its number of joints and joint names are used) or the number of joints n
        [count].
    cutoff : float, array_like of shape (n,), or None
        Cut-off frequency f_c of the link-velocity filter [Hz], one for all joints or one per
        joint; None (or inf for a joint) differences without filtering. Default 20 Hz.
    motor_cutoff : float, array_like of shape (n,), or None
        The same for the motor velocity [Hz]; None (the default) takes ``cutoff``. For an
        unfiltered motor velocity beside a filtered link velocity, pass ``math.inf``.

    Notes
    -----
    At the first sample the velocities are zero, or those of ``x_hat0`` (its positions are
    ignored: positions are always the measurements). On a ramp of slope r the raw difference is
    r exactly, and the filtered velocity approaches it as (1 - α)^k, α = 1 - exp(-2π f_c h).
    The torque u is ignored.
    """

    name = "finite-difference"

    def __init__(self, robot_or_n, cutoff=20.0, motor_cutoff=None) -> None:
        n, joint_names = _robot_or_n(robot_or_n)
        super().__init__(n, joint_names)
        self.cutoff = (
            None if cutoff is None else _per_joint(cutoff, n, "cutoff", "[Hz]", infinite=True)
        )
        if motor_cutoff is None:
            self.motor_cutoff = self.cutoff
        else:
            self.motor_cutoff = _per_joint(motor_cutoff, n, "motor_cutoff", "[Hz]", infinite=True)
        # Filter rates 2π f_c [rad/s], rows link and motor; inf (no filter) gives α = 1.
        self._rate = np.full((2, n), math.inf)
        if self.cutoff is not None:
            self._rate[0] = 2.0 * math.pi * self.cutoff
        if self.motor_cutoff is not None:
            self._rate[1] = 2.0 * math.pi * self.motor_cutoff
        self._y = np.zeros((2, n))  # last accepted positions (y1, y2)
        self._v = np.zeros((2, n))  # last accepted velocities
        self._y_new = np.zeros((2, n))
        self._v_new = np.zeros((2, n))
        self._raw = np.zeros((2, n))
        self._alpha = np.ones((2, n))
        self._period = math.nan  # the period _alpha was computed for

    def describe(self) -> dict:
        """Settings: ``cutoff`` and ``motor_cutoff`` per joint [Hz] (None: no filter)."""
        return {
            "estimator": self.name,
            "cutoff": _listed(self.cutoff),
            "motor_cutoff": _listed(self.motor_cutoff),
        }

    def _start(self, t0, y1, y2, x_hat0, u, out) -> None:
        self._y[0] = y1
        self._y[1] = y2
        if x_hat0 is None:
            self._v[:] = 0.0
        else:
            self._v[0] = x_hat0[1]
            self._v[1] = x_hat0[3]
        out[0] = y1
        out[1] = self._v[0]
        out[2] = y2
        out[3] = self._v[1]

    def _advance(self, t, period, y1, y2, u, out) -> None:
        if period != self._period:  # a cache of the period's gains, not estimator state
            alpha = self._alpha
            np.multiply(self._rate, -period, out=alpha)
            np.expm1(alpha, out=alpha)
            np.negative(alpha, out=alpha)  # 1 - exp(-2π f_c h)
            self._period = period
        y_new, v_new, raw = self._y_new, self._v_new, self._raw
        y_new[0] = y1
        y_new[1] = y2
        np.subtract(y_new, self._y, out=raw)
        raw *= 1.0 / period
        np.subtract(raw, self._v, out=v_new)
        v_new *= self._alpha
        v_new += self._v
        out[0] = y1
        out[1] = v_new[0]
        out[2] = y2
        out[3] = v_new[1]

    def _accept(self) -> None:
        self._y, self._y_new = self._y_new, self._y
        self._v, self._v_new = self._v_new, self._v


class HighGainObserver(StreamingEstimator):
    """A linear high-gain observer per joint and encoder, with no model of the robot.

    For each measured position y (link y1 and motor y2 of every joint), a second-order
    observer of position x̂ and velocity v̂:

        x̂' = v̂ + 2ω (y - x̂)
        v̂' = ω² (y - x̂)

    Its error dynamics have the characteristic polynomial s² + 2ω s + ω², a double pole at
    s = -ω: critically damped, bandwidth ω [rad/s]. It is Khalil's high-gain observer with
    ε = 1/ω and gains α1 = 2, α2 = 1. It follows a ramp without lag; a constant acceleration a
    leaves a velocity error 2a/ω and a position error a/ω².

    Discretisation: between samples the measurement is taken as the straight line through
    y_{k-1} and y_k (first-order hold). With r = (y_k - y_{k-1}) / h, the errors
    e = (x̂ - y(t), v̂ - r) then obey e' = A e exactly, A = [[-2ω, 1], [-ω², 0]], so

        e_k = exp(A h) e_{k-1},   exp(A h) = exp(-ωh) [[1 - ωh, h], [-ω² h, 1 + ωh]]

    is exact for any period h (stable at any period, exact on a ramp: no lag bias at all,
    where holding y over the period would lag by about r h / 2). The four entries are cached
    and recomputed only when the period changes.

    Parameters
    ----------
    robot_or_n : ElasticRobot or int
        The robot (its number of joints and joint names are used) or the number of joints n
        [count].
    bandwidth : float or array_like of shape (n,)
        ω of the link-side observers [rad/s], one for all joints or one per joint. Default 100.
    motor_bandwidth : float or array_like of shape (n,), optional
        ω of the motor-side observers [rad/s]; defaults to ``bandwidth``.

    Notes
    -----
    At the first sample x̂ = y and v̂ = 0, or the positions and velocities of ``x_hat0``. The
    torque u is ignored.
    """

    name = "high-gain"

    def __init__(self, robot_or_n, bandwidth=100.0, motor_bandwidth=None) -> None:
        n, joint_names = _robot_or_n(robot_or_n)
        super().__init__(n, joint_names)
        self.bandwidth = _per_joint(bandwidth, n, "bandwidth", "[rad/s]")
        self.motor_bandwidth = (
            self.bandwidth
            if motor_bandwidth is None
            else _per_joint(motor_bandwidth, n, "motor_bandwidth", "[rad/s]")
        )
        self._omega = np.stack([self.bandwidth, self.motor_bandwidth])  # (2, n) [rad/s]
        shape = (2, n)  # rows: link, motor
        self._y = np.zeros(shape)  # measurement at the last accepted sample
        self._x = np.zeros(shape)  # x̂
        self._v = np.zeros(shape)  # v̂
        self._y_new = np.zeros(shape)
        self._x_new = np.zeros(shape)
        self._v_new = np.zeros(shape)
        self._ex = np.zeros(shape)
        self._ev = np.zeros(shape)
        self._rate = np.zeros(shape)
        self._work = np.zeros(shape)
        self._phi = np.zeros((4,) + shape)  # exp(A h): entries 11, 12, 21, 22
        self._period = math.nan

    def describe(self) -> dict:
        """Settings: ``bandwidth`` and ``motor_bandwidth`` per joint [rad/s], double poles."""
        return {
            "estimator": self.name,
            "bandwidth": self.bandwidth.tolist(),
            "motor_bandwidth": self.motor_bandwidth.tolist(),
        }

    def _start(self, t0, y1, y2, x_hat0, u, out) -> None:
        self._y[0] = y1
        self._y[1] = y2
        if x_hat0 is None:
            self._x[:] = self._y
            self._v[:] = 0.0
        else:
            self._x[0], self._v[0] = x_hat0[0], x_hat0[1]
            self._x[1], self._v[1] = x_hat0[2], x_hat0[3]
        self._write(self._x, self._v, out)

    def _transition(self, period: float) -> None:
        """exp(A h) for every observer: exp(-ωh) [[1 - ωh, h], [-ω² h, 1 + ωh]]."""
        omega, phi, work = self._omega, self._phi, self._work
        np.multiply(omega, period, out=work)  # ωh
        np.negative(work, out=phi[3])
        np.exp(phi[3], out=phi[3])  # exp(-ωh)
        np.subtract(1.0, work, out=phi[0])
        phi[0] *= phi[3]
        np.multiply(phi[3], period, out=phi[1])
        np.multiply(omega, omega, out=phi[2])
        phi[2] *= phi[1]
        np.negative(phi[2], out=phi[2])
        work += 1.0
        phi[3] *= work
        self._period = period

    def _advance(self, t, period, y1, y2, u, out) -> None:
        if period != self._period:  # a cache of the period's transition, not estimator state
            self._transition(period)
        phi, ex, ev, work = self._phi, self._ex, self._ev, self._work
        y_new, x_new, v_new, rate = self._y_new, self._x_new, self._v_new, self._rate
        y_new[0] = y1
        y_new[1] = y2
        np.subtract(y_new, self._y, out=rate)
        rate *= 1.0 / period  # slope r of the interpolated measurement
        np.subtract(self._x, self._y, out=ex)  # errors against the line at t_{k-1}
        np.subtract(self._v, rate, out=ev)
        np.multiply(phi[0], ex, out=x_new)
        np.multiply(phi[1], ev, out=work)
        x_new += work
        x_new += y_new
        np.multiply(phi[2], ex, out=v_new)
        np.multiply(phi[3], ev, out=work)
        v_new += work
        v_new += rate
        self._write(x_new, v_new, out)

    def _accept(self) -> None:
        self._y, self._y_new = self._y_new, self._y
        self._x, self._x_new = self._x_new, self._x
        self._v, self._v_new = self._v_new, self._v

    @staticmethod
    def _write(x: np.ndarray, v: np.ndarray, out: np.ndarray) -> None:
        out[0] = x[0]
        out[1] = v[0]
        out[2] = x[1]
        out[3] = v[1]
