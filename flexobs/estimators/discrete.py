"""Observer (10) on sampled measurements: a streaming estimator and its largest stable period.

The continuous-time observer reads y1(t), y2(t) at every instant. On a real robot they arrive
as samples y1(t_k), y2(t_k), with the torque u_k applied over [t_k, t_{k+1}). The estimator
:class:`StreamingObserver` advances the observer state ξ from t_k to t_{k+1} by a second-order
Adams-Bashforth step (the default, ``method="ab2"``),

    ξ_{k+1} = ξ_k + h_k [(1 + r/2) g_k - (r/2) g_{k-1}] + h_k B_u ū_k,   r = h_k / h_{k-1},

where g_k is the right-hand side of (10) at (t_k, ξ_k, y1(t_k), y2(t_k)) without the torque,
B_u ū is the torque's term B3⁻¹ ū of (10.4) (ū = u_k, held; or (u_k + u_{k+1}) / 2 with
``torque_hold="first-order"``), and h_k = t_{k+1} - t_k may vary. One evaluation of (10) per
sample: one matrix product and one ABA call. The first step after ``reset`` is an Euler
step. The estimate at t_{k+1} is then (9) with the new samples:
x̂2 = ξ2 + k1 (y1(t_{k+1}) - qd - ξ1), x̂4 = ξ4 + k2 (y2(t_{k+1}) - ξ3).

Why no feedthrough bias: (9) feeds k1 e1 straight into x̂2, so integrating (10) with y1 held
constant over each period (what a zero-order hold of the measurements does) makes ξ lag the
moving measurement and biases x̂2 by about k1 h q1' / 2 (5 % of the velocity at k1 = 100 and
1 kHz). The Adams-Bashforth step never holds y1: it extrapolates the right-hand side linearly
from t_{k-1}, t_k, which is exact when the measurements move at constant velocity, and the
estimate uses the newest sample. On a ramp the steady-state estimate is exact (a test checks it
to rounding, and that a held-measurement scheme fails it).

Accuracy against the continuous-time observer: second order in the sample period (local error
O(h³)), measured by ``tests/test_streaming_observer.py`` on both examples (the error of the
link- and motor-velocity estimates falls about 4 times when h halves). ``method="rk4"``
(classical Runge-Kutta, four evaluations per sample, measurements interpolated linearly
between samples) is fourth order and stable to larger periods, at four times the cost.

``method="exponential"``: an exponential Rosenbrock-Euler step, stable for error modes of any
speed. Over [t_k, t_{k+1}] (10) is replaced by its linearisation in ξ at ξ_k,

    ξ' ≈ g_k + J_k (ξ - ξ_k) + (s / h) Δg_k,    s = t - t_k in [0, h],

with g_k the right-hand side of (10) at (t_k, ξ_k, y_k, u_k), J_k = ∂g/∂ξ there
(:meth:`.observer.Observer.derivative_jacobian`) and Δg_k = g(t_{k+1}, ξ_k, y_{k+1}, u_{k+1})
- g_k the change of the right-hand side from the new samples: the measurements follow the same
first-order hold between y_k and y_{k+1} that the AB2 step assumes (so, again, no feedthrough
bias: exact on a ramp), and the torque is held (u_{k+1} -> u_k in Δg) or linear
(``torque_hold="first-order"``). That linear ODE is solved exactly,

    ξ_{k+1} = ξ_k + h φ1(h J_k) g_k + h φ2(h J_k) Δg_k,

and both φ-function products come from one matrix exponential of the (4 n + 2)-square matrix
[[h J_k, h Δg_k, h g_k], [0, 0, 1], [0, 0, 0]] (its last column, first 4 n rows). Cost per
sample: one Jacobian of (10) (Pinocchio's ABA derivatives), two evaluations of (10) and one
``scipy.linalg.expm``. For a linear observer (constant B1, no Coriolis: the gantry of the tests)
the step is exact for measurements linear between samples; in general it is second order.
Its stability does not depend on h: the linear part is integrated exactly, so
:func:`max_sample_period` returns inf for it. What limits the period is only the linearisation:
(10) depends on ξ nonlinearly only through the Coriolis terms of the ABA in (10.2) (quadratic in
the estimated link velocity), and through y1 (the measured configuration) which moves between
samples; both change J by O(h ‖C1‖ / B1) over a step, the error of a second-order method.

Largest stable period: the error dynamics, linearised, are those of the ξ-Jacobian J of (10)
at the measured configuration (the Jacobian does not depend on the measurements' values
otherwise, and at rest not on velocities). A linear multistep or Runge-Kutta step is stable
when every h λ (λ an eigenvalue of J) lies in the method's region of absolute stability.
:func:`max_sample_period` samples configurations over the joint range and returns the largest
h for which that holds at every one; the observer warns once when a sample period exceeds it.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy.linalg import expm

from ..errors import ArgumentError, ArgumentTypeError, GainError
from ..model.reference import ConstantReference
from ..model.robot import ElasticRobot
from .gains import ObserverGains
from .observer import Observer
from .streaming import StreamingEstimator

__all__ = [
    "StreamingObserver",
    "max_sample_period",
    "DISCRETISATIONS",
    "TORQUE_HOLDS",
    "SamplePeriodWarning",
    "sampled_configurations",
]

#: Discretisations of (10): Adams-Bashforth 2 (one evaluation per sample), RK4 (four), and the
#: exponential Rosenbrock-Euler step (one Jacobian, two evaluations, one matrix exponential).
DISCRETISATIONS = ("ab2", "rk4", "exponential")
#: How the torque varies between samples: held (zero-order) or linear (first-order).
TORQUE_HOLDS = ("zero-order", "first-order")


class SamplePeriodWarning(RuntimeWarning):
    """A sample period exceeds the largest one at which the discretised observer is stable."""


class StreamingObserver(StreamingEstimator):
    """Observer (10) of the paper as a streaming estimator on sampled measurements.

    Parameters
    ----------
    robot : ElasticRobot
        The robot model the observer uses.
    gains : ObserverGains
        The free gains; conditions (17) give the rest.
    reference : Reference or callable, optional
        The link reference qd(t); by default qd = 0, so the observer works in absolute
        coordinates. The estimates returned are absolute in either case.
    method : {"ab2", "rk4", "exponential"}
        Discretisation (module docstring).
    torque_hold : {"zero-order", "first-order"}
        The torque between samples: u_k held until t_{k+1} (a digital controller; the default)
        or linear from u_k to u_{k+1} (a sampled continuous torque signal).
    max_period : float or None, optional
        Largest stable sample period [s] to warn against; by default computed with
        :func:`max_sample_period`.

    Attributes
    ----------
    observer : Observer
        The continuous-time observer whose right-hand side is integrated.
    max_period : float
        Largest stable sample period [s] for these gains and method.
    """

    name = "observer"

    def __init__(
        self,
        robot: ElasticRobot,
        gains: ObserverGains,
        reference=None,
        *,
        method: str = "ab2",
        torque_hold: str = "zero-order",
        max_period: float | None = None,
    ) -> None:
        if not isinstance(robot, ElasticRobot):
            raise ArgumentTypeError(f"robot must be an ElasticRobot, got {type(robot).__name__}")
        if reference is None:
            reference = ConstantReference(np.zeros(robot.nv))
        self._init_from(Observer(robot, gains, reference), method, torque_hold, max_period)

    @classmethod
    def from_observer(
        cls,
        observer: Observer,
        *,
        method: str = "ab2",
        torque_hold: str = "zero-order",
        max_period: float | None = None,
    ) -> StreamingObserver:
        """The streaming form of an existing :class:`flexobs.Observer` (its robot, gains, qd).

        Parameters
        ----------
        observer : Observer
            The continuous-time observer to sample.
        method : {"ab2", "rk4", "exponential"}
            Discretisation (module docstring).
        torque_hold : {"zero-order", "first-order"}
            The torque between samples.
        max_period : float or None, optional
            Largest stable sample period [s] to warn against; by default computed.

        Returns
        -------
        StreamingObserver
        """
        if not isinstance(observer, Observer):
            raise ArgumentTypeError(f"observer must be an Observer, got {type(observer).__name__}")
        self = cls.__new__(cls)
        self._init_from(observer, method, torque_hold, max_period)
        return self

    def _init_from(self, observer: Observer, method, torque_hold, max_period) -> None:
        if method not in DISCRETISATIONS:
            raise ArgumentError(f"method must be one of {DISCRETISATIONS}, got {method!r}")
        if torque_hold not in TORQUE_HOLDS:
            raise ArgumentError(f"torque_hold must be one of {TORQUE_HOLDS}, got {torque_hold!r}")
        super().__init__(observer.n, observer.robot.joint_names)
        self.observer = observer
        self.method = method
        self.torque_hold = torque_hold
        n = self.n
        affine = observer.affine_matrix
        # The torque enters (10) only through B3⁻¹ u in (10.4): its columns of W, taken from the
        # observer itself so that nothing of (10) is written twice.
        self._torque_matrix = np.ascontiguousarray(affine[: 4 * n, 6 * n : 7 * n])
        if np.any(affine[4 * n :, 6 * n : 7 * n]):  # pragma: no cover - structure of (10)
            raise GainError("the observer's velocity or torque of (10.2) depends on u")
        if max_period is None:
            max_period = max_sample_period(observer, method=method)
        self.max_period = float(max_period)
        self._warned = False
        self._zero_torque = np.zeros(n)
        self._reference_absolute = not (
            isinstance(observer.reference, ConstantReference)
            and not np.any(observer.reference.evaluate(0.0))
        )
        # State and candidate buffers, swapped on accept (no allocation per sample).
        self._xi, self._xi_new = np.zeros(4 * n), np.zeros(4 * n)
        self._history = np.zeros((3, 4 * n))  # g_k, g_{k-1} and the torque's B_u ū
        self._g = self._history[0]
        self._g_new = np.zeros(4 * n)
        self._weights = np.zeros(3)
        self._u, self._u_new = np.zeros(n), np.zeros(n)
        self._y1, self._y2 = np.zeros(n), np.zeros(n)
        self._y1_new, self._y2_new = np.zeros(n), np.zeros(n)
        self._scratch = np.zeros(4 * n)
        self._stages = np.zeros((4, 4 * n))
        self._y1_mid, self._y2_mid, self._u_stage = np.zeros(n), np.zeros(n), np.zeros(n)
        # The exponential step: (4n + 2)-square augmented matrix, g_k and g at the new samples.
        self._augmented = np.zeros((4 * n + 2, 4 * n + 2))
        self._augmented[4 * n, 4 * n + 1] = 1.0
        self._g_end = np.zeros(4 * n)
        self._period: float | None = None
        self._period_new = 0.0
        self._flat_out = self._out.reshape(-1)

    # ------------------------------------------------------------------ StreamingEstimator
    def _start(self, t0, y1, y2, x_hat0, u, out) -> None:
        observer = self.observer
        self._xi[:] = observer.initial_state(t0, x_hat0, y1, y2)
        observer.derivative_unchecked(t0, self._xi, y1, y2, self._zero_torque, self._g)
        self._period = None
        self._u[:] = u
        self._y1[:] = y1
        self._y2[:] = y2
        self._write_estimate(t0, self._xi, y1, y2, out)

    def _advance(self, t, period, y1, y2, u, out) -> None:
        if period > self.max_period and not self._warned:
            self._warned = True
            warnings.warn(
                f"sample period {period:.6g} s exceeds {self.max_period:.6g} s, the largest at "
                f"which the {self.method} observer is stable for these gains "
                "(see flexobs.max_sample_period); its estimates may diverge",
                SamplePeriodWarning,
                stacklevel=3,
            )
        if self.method == "ab2":
            self._advance_ab2(t, period, y1, y2, u)
        elif self.method == "rk4":
            self._advance_rk4(t, period, y1, y2, u)
        else:
            self._advance_exponential(t, period, y1, y2, u)
        self._period_new = period
        self._u_new[:] = u
        if self.method != "ab2":  # interpolate from the last samples; AB2 needs only g
            self._y1_new[:] = y1
            self._y2_new[:] = y2
        self._write_estimate(t, self._xi_new, y1, y2, out)

    def _accept(self) -> None:
        self._xi, self._xi_new = self._xi_new, self._xi
        if self.method == "ab2":
            history = self._history
            history[1] = history[0]  # g_{k-1} <- g_k
            history[0] = self._g_new  # g_k <- g_{k+1}
        else:  # RK4 and the exponential step read the last samples
            self._y1, self._y1_new = self._y1_new, self._y1
            self._y2, self._y2_new = self._y2_new, self._y2
        self._u, self._u_new = self._u_new, self._u
        self._period = self._period_new

    # ------------------------------------------------------------------ the two steps
    def _held_torque(self, u) -> np.ndarray:
        """ū over the period: u_k held, or the mean of u_k and u_{k+1} (exact for a ramp)."""
        if self.torque_hold == "zero-order":
            return self._u
        np.add(self._u, u, out=self._u_stage)
        self._u_stage *= 0.5
        return self._u_stage

    def _advance_ab2(self, t, h, y1, y2, u) -> None:
        history = self._history  # rows g_k, g_{k-1}, B_u ū
        np.dot(self._torque_matrix, self._held_torque(u), out=history[2])
        weights = self._weights
        if self._period is None:  # first step: Euler
            weights[0], weights[1] = h, 0.0
        else:
            half_ratio = 0.5 * h / self._period
            weights[0], weights[1] = h * (1.0 + half_ratio), -h * half_ratio
        weights[2] = h
        xi_new = self._xi_new
        np.dot(weights, history, out=xi_new)
        xi_new += self._xi
        self.observer.derivative_unchecked(t, xi_new, y1, y2, self._zero_torque, self._g_new)

    def _advance_rk4(self, t, h, y1, y2, u) -> None:
        # Measurements linear between samples; the torque held (or linear, first-order hold).
        observer = self.observer
        t0 = self.t
        k = self._stages
        mid_t = t0 + 0.5 * h
        np.add(self._y1, y1, out=self._y1_mid)
        self._y1_mid *= 0.5
        np.add(self._y2, y2, out=self._y2_mid)
        self._y2_mid *= 0.5
        first_order = self.torque_hold == "first-order"
        u0 = self._u
        u_mid = self._held_torque(u)  # the mean: u at mid-period for a first-order hold
        u1 = u if first_order else self._u
        stage = self._scratch
        observer.derivative_unchecked(
            t0, self._xi, self._y1, self._y2, u0 if first_order else u_mid, k[0]
        )
        np.multiply(k[0], 0.5 * h, out=stage)
        stage += self._xi
        observer.derivative_unchecked(mid_t, stage, self._y1_mid, self._y2_mid, u_mid, k[1])
        np.multiply(k[1], 0.5 * h, out=stage)
        stage += self._xi
        observer.derivative_unchecked(mid_t, stage, self._y1_mid, self._y2_mid, u_mid, k[2])
        np.multiply(k[2], h, out=stage)
        stage += self._xi
        observer.derivative_unchecked(t, stage, y1, y2, u1 if first_order else u_mid, k[3])
        xi_new = self._xi_new
        np.add(k[1], k[2], out=xi_new)
        xi_new *= 2.0
        xi_new += k[0]
        xi_new += k[3]
        xi_new *= h / 6.0
        xi_new += self._xi

    def _advance_exponential(self, t, h, y1, y2, u) -> None:
        # Exponential Rosenbrock-Euler (module docstring): ξ_{k+1} = ξ_k + h φ1(h J) g_k
        # + h φ2(h J) Δg_k, from one matrix exponential of the augmented matrix.
        observer = self.observer
        n4 = 4 * self.n
        t0 = self.t
        u_end = u if self.torque_hold == "first-order" else self._u
        g = self._scratch
        # g_k and J_k from one call of ABA's derivatives (which give ABA's result too)
        jacobian = observer.derivative_and_jacobian(t0, self._xi, self._y1, self._y2, self._u, g)
        g_end = self._g_end
        observer.derivative_unchecked(t, self._xi, y1, y2, u_end, g_end)
        g_end -= g  # Δg_k: the right-hand side's change over the period, linear in s
        augmented = self._augmented
        np.multiply(jacobian[:, :n4], h, out=augmented[:n4, :n4])
        np.multiply(g_end, h, out=augmented[:n4, n4])
        np.multiply(g, h, out=augmented[:n4, n4 + 1])
        xi_new = self._xi_new
        np.add(self._xi, expm(augmented)[:n4, n4 + 1], out=xi_new)

    def _write_estimate(self, t, xi, y1, y2, out) -> None:
        """The absolute estimate (q̂1, q̂1', q̂2, q̂2') of (9) into ``out`` (4, n)."""
        self.observer.estimate_unchecked(t, xi, y1, y2, self._flat_out)
        if self._reference_absolute:
            reference = self.observer.reference.evaluate(t)
            out[0] += reference[0]  # q̂1 = x̂1 + qd  (6)
            out[1] += reference[1]  # q̂1' = x̂2 + qd'

    def describe(self) -> dict:
        """Settings: discretisation, torque hold, stable period, and the observer's gains and qd."""
        return {
            "estimator": self.name,
            "method": self.method,
            "torque_hold": self.torque_hold,
            "max_period": self.max_period,
            **self.observer.describe(),
        }


# ---------------------------------------------------------------------- stability bound
def _amplification(method: str, z: np.ndarray) -> np.ndarray:
    """Largest root modulus of the method's characteristic equation for h λ = z (any shape)."""
    if method == "rk4":
        return np.abs(1.0 + z * (1.0 + z * (0.5 + z * (1.0 / 6.0 + z / 24.0))))
    # AB2: ζ² - (1 + 3z/2) ζ + z/2 = 0
    b = 1.0 + 1.5 * z
    root = np.sqrt(b * b - 2.0 * z + 0j)
    return np.maximum(np.abs(0.5 * (b + root)), np.abs(0.5 * (b - root)))


def _stable_period(method: str, eigenvalues: np.ndarray) -> float:
    """Largest h with amplification <= 1 for every h λ on [0, h], λ in ``eigenvalues``."""
    scale = float(np.max(np.abs(eigenvalues)))
    if method == "exponential":  # |e^(h λ)| < 1 for every h exactly when Re λ < 0
        return math.inf if np.all(eigenvalues.real < 0.0) else 0.0
    if scale == 0.0:
        return math.inf
    grid = np.geomspace(1e-6, 10.0, 800) / scale  # h |λ|max from 1e-6 to 10
    rho = _amplification(method, np.multiply.outer(grid, eigenvalues)).max(axis=1)
    unstable = np.flatnonzero(rho > 1.0 + 1e-12)
    if unstable.size == 0:
        return float(grid[-1])
    if unstable[0] == 0:
        return 0.0
    low, high = grid[unstable[0] - 1], grid[unstable[0]]
    for _ in range(60):
        middle = 0.5 * (low + high)
        if _amplification(method, middle * eigenvalues).max() > 1.0 + 1e-12:
            high = middle
        else:
            low = middle
    return float(low)


def sampled_configurations(robot: ElasticRobot, samples: int = 64, seed: int = 0) -> np.ndarray:
    """The zero configuration and ``samples`` drawn uniformly over the joint range, shape (m, n).

    The range is the URDF limits; continuous or unlimited joints (Pinocchio's ±1e308) take a
    full turn, or ±1 m for a prismatic joint. Seeded by ``seed`` [rad or m].

    Parameters
    ----------
    robot : ElasticRobot
    samples : int
        Number of configurations drawn besides the zero one [count].
    seed : int
        Seed of the draw.

    Returns
    -------
    numpy.ndarray, shape (samples + 1, n)
        The configurations [rad or m].
    """
    half_range = np.array([1.0 if kind == "prismatic" else math.pi for kind in robot.joint_types])
    limited = (np.abs(robot.lower_limits) < 1e6) & (np.abs(robot.upper_limits) < 1e6)
    lower = np.where(limited, robot.lower_limits, -half_range)
    upper = np.where(limited, robot.upper_limits, half_range)
    rng = np.random.default_rng(seed)
    drawn = rng.uniform(lower, upper, size=(samples, robot.nv))
    return np.clip(np.vstack([np.zeros(robot.nv), drawn]), lower, upper)


def max_sample_period(
    observer, *, method: str = "ab2", configurations=None, samples: int = 64, seed: int = 0
) -> float:
    """Largest sample period [s] at which the discretised observer's error dynamics are stable.

    The ξ-Jacobian J of (10) is evaluated at rest at each configuration (the measured y1 = y2 =
    q); the period returned is the largest h such that h λ lies in the stability region of
    ``method`` for every eigenvalue λ of every J. At rest the Coriolis terms vanish; at speed
    they add terms of order ‖C1(q, q1')‖ / B1, which for moderate speeds change the bound by a
    few per cent (the value is a linearised bound, not a guarantee for large errors).

    Parameters
    ----------
    observer : Observer or StreamingObserver
    method : {"ab2", "rk4", "exponential"}
        The discretisation (:class:`StreamingObserver`).
    configurations : array_like, shape (m, n), optional
        Link configurations [rad or m] to check. By default the zero configuration and
        ``samples`` configurations drawn uniformly over the URDF joint limits (a full turn for
        continuous joints, ±1 m for unlimited prismatic ones), seeded by ``seed``.
    samples : int
        Number of random configurations when ``configurations`` is None [count].
    seed : int
        Seed of those configurations.

    Returns
    -------
    float
        The period [s]; inf for ``method="exponential"``.

    Raises
    ------
    GainError
        If the continuous-time error dynamics are unstable at some configuration (then no
        sample period makes the discretised observer stable).
    """
    if isinstance(observer, StreamingObserver):
        observer = observer.observer
    if not isinstance(observer, Observer):
        raise ArgumentTypeError(
            f"observer must be an Observer or StreamingObserver, got {type(observer).__name__}"
        )
    if method not in DISCRETISATIONS:
        raise ArgumentError(f"method must be one of {DISCRETISATIONS}, got {method!r}")
    robot = observer.robot
    n = robot.nv
    if configurations is None:
        configurations = sampled_configurations(robot, samples, seed)
    else:
        configurations = np.asarray(configurations, dtype=float).reshape(-1, n)
    zero = np.zeros(n)
    period = math.inf
    for q in configurations:
        rest = np.vstack([q, zero, q, zero])
        xi = observer.initial_state(0.0, rest, q, q)
        jacobian = observer.derivative_jacobian(0.0, xi, q, q, zero)[:, : 4 * n]
        eigenvalues = np.linalg.eigvals(jacobian)
        if np.max(eigenvalues.real) >= 0.0:
            raise GainError(
                f"the observer's error dynamics are unstable at q = {np.round(q, 4).tolist()} "
                f"(eigenvalue {eigenvalues[np.argmax(eigenvalues.real)]:.4g}); no sample "
                "period makes the sampled observer stable"
            )
        period = min(period, _stable_period(method, eigenvalues))
    return period
