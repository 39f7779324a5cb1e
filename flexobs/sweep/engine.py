"""One observer run of a sweep: observer (10) alone, against the shared plant run.

What is integrated
------------------
The observer state ξ of (10), written as ξ = x(t) + δ where x(t) is the plant's state in the
error coordinates (6) (x1 = q1 - qd, x2 = q1' - qd', x3 = q2, x4 = q2'). With no estimation
error the estimates (9) equal x, e1 = e3 = 0, and (10) gives ξ = x exactly; so the solver
integrates

    δ' = ξ'(t, x(t) + δ) - x'(t)

with ξ' from :meth:`flexobs.Observer.derivative_unchecked` (the observer's own code) and x' from the
plant (1). Mathematically this is the observer (10) itself; numerically the plant's elastic
oscillations, which ξ has to follow, cancel between the two terms, and the solver's steps are
set by the estimation error alone. On the PUMA 560 (case 1 gains, 2 s, rtol 1e-8) this took
1.9k evaluations per run against 22k for ξ itself, with the same ‖w̃‖ to 8 digits.

The error is w̃ = x - x̂ with x̂ from (9) (:meth:`flexobs.Observer.estimate_many`), and the start is
x̂(0) = x(0) - w̃(0), passed to :meth:`flexobs.Observer.initial_state` as an absolute estimate.

Method
------
LSODA (Adams while non-stiff, BDF with the analytical Jacobian
:meth:`flexobs.Observer.derivative_jacobian` once stiff), rtol 1e-8, atol 1e-10 by default. Measured
on two shared cores (before the time-only terms were tabulated, which halved every time
below), evaluations and time per run of 2 s, LSODA against DOP853 with its step capped at
5 / ρ (the closed loop's rule): pendulum, k1 = 100, 1e3, 1e4: 0.5k, 0.3k, 0.3k evaluations
(0.02-0.03 s) against 0.7k, 5.5k, 49k (0.08, 0.4, 2.5 s); PUMA 560, k1 = 100, 1e3, 1e4:
1.5k, 1.1k, 0.8k (0.05-0.11 s), against 1.9k (0.16 s) at k1 = 100. The x̃2 modes decay like
k1, which makes the observer stiff for large k1, and LSODA switches to BDF by itself. Small
k1 costs more on the PUMA (7-9k evaluations at k1 = 3 or 10): the wrist's x̃1-x̃2 modes,
λ² + (k1 + 1) λ + P1 / B1 ≈ 0 with B1 ≈ 4e-5 kg·m², are then lightly damped oscillations.

Classification
--------------
On ``plan.samples`` evenly spaced samples, with V0 of (13) (the Lyapunov function of
Theorem 1, non-increasing while the trajectory stays in the region it certifies):

* ``converged``: the run reached t_final, every sample is finite, and from some time
  ``t_converge`` on, V0(t) <= max(converge_fraction · V0(0), v0_floor);
* ``diverged``: max|δ| exceeded ``divergence_limit`` × max(1, max|δ(0)|), or a value became
  non-finite. The limit is relative to the start once max|δ(0)| > 1, so that it means the same
  for any radius: δ2(0) ≈ -x̃2(0) - k1 x̃1(0) is about k1 times the radius, and an absolute
  limit below it would never be crossed from below;
* ``failed``: the integrator gave up, or the run needed more than ``max_evaluations``
  right-hand-side evaluations (counted as not converged);
* ``unconverged``: finite to the end, but V0 has not fallen enough.

"converged" asks V0 to fall below ``converge_fraction`` × V0(0) within t_final. Near the
solution V0 falls like e^{-2 λ t}, λ the slowest decay rate of the observer's linear error
dynamics, so a short t_final cannot show it: on the pendulum λ ≈ 1 1/s, V0 falls like
e^{-2 t}, and with t_final = 1 s (e^{-2} ≈ 0.14 > 0.1) some runs are "unconverged" at every
radius. :func:`check_convergence_time` warns (:class:`SweepWarning`) when
e^{-2 λ t_final} > converge_fraction / 3 for some k1, λ from the eigenvalues of the error
system's Jacobian at the start.

The rate is -½ the least-squares slope of ln V0 over the second half of the run, the
asymptotic exponential rate of √V0 and so of ‖w̃‖ [1/s].
"""

from __future__ import annotations

import dataclasses
import math
import threading

import numpy as np
from scipy.integrate import solve_ivp

from ..estimators.gains import ObserverGains
from ..estimators.observer import Observer
from .plan import SweepPlan
from .plant import PlantRun

__all__ = [
    "SweepContext",
    "SweepWarning",
    "context_for",
    "run_chunk",
    "plan_setup",
    "check_convergence_time",
    "RUN_STATUSES",
]

#: The solve_ivp method of the observer runs (module docstring).
METHOD = "LSODA"
#: The outcomes of a run.
RUN_STATUSES = ("converged", "unconverged", "diverged", "failed")


class SweepWarning(RuntimeWarning):
    """A sweep whose settings cannot show what it measures (t_final too short to converge)."""


class _EvaluationLimitError(Exception):
    """Raised inside the right-hand side when a run exceeds ``plan.max_evaluations``."""


def example_setup(robot_name: str):
    """Robot, gains, reference, controller and initial plant state of a sweep's example.

    The setups of :mod:`flexobs.paper.examples` (a later layer, so rebuilt here from the same
    parts; a test checks that they agree): Example 1 with P1 = H21 = 1, Example 2 case 1, the
    TrackingController, the robot at rest at q = 0.
    """
    from ..estimators.gains import ObserverGains
    from ..model.reference import SigmoidReference
    from ..model.registry import elastic_pendulum, puma560
    from ..simulation.controller import TrackingController

    if robot_name == "pendulum":
        robot, gains = elastic_pendulum(), ObserverGains.example1(1.0)
        reference = SigmoidReference([1.0])
    else:
        robot, gains = puma560(), ObserverGains.example2(1)
        reference = SigmoidReference([0.0, 1.0, 1.0, 0.0, 0.0, 0.0])
    controller = TrackingController(robot, reference)
    return robot, gains, reference, controller, np.zeros(4 * robot.nv)


def plan_setup(plan: SweepPlan):
    """Robot, gains, reference, controller and initial plant state of a plan.

    An example's from ``example_setup``; a robot plan's are its own robot (a copy: the
    caller may use it in its own thread), gains and reference, the TrackingController, and the
    robot at rest at q1 = qd(0), its motors where the springs hold the links against gravity
    (:meth:`flexobs.ElasticRobot.rest_state`: q2 = q1 + K⁻¹ h(q1)), as ``flexobs simulate`` starts.

    Parameters
    ----------
    plan : SweepPlan

    Returns
    -------
    tuple
        (ElasticRobot, ObserverGains, Reference, Controller, x0 of shape (4 n,) [rad, rad/s]).
    """
    if plan.is_example:
        return example_setup(plan.robot)
    from ..simulation.controller import TrackingController

    robot, gains, reference = plan.parts()
    controller = TrackingController(robot, reference)
    q0 = reference.evaluate(0.0)[0].copy()
    x0 = robot.rest_state(q0)[0].reshape(-1)  # K (q1 - q2) + h(q1) = 0, at rest
    return robot, gains, reference, controller, x0


class SweepContext:
    """Everything the runs of one plan share: robot, plant run, directions, samples.

    Parameters
    ----------
    plan : SweepPlan

    Attributes
    ----------
    robot : ElasticRobot
    gains : ObserverGains
        The example's (or the plan's) gains; run gains replace k1.
    reference : Reference
    plant : PlantRun
    times : numpy.ndarray, shape (samples,)
        Sample times [s].
    x_error : numpy.ndarray, shape (samples, 4 n)
        Plant state in error coordinates (6) at the samples.
    """

    def __init__(self, plan: SweepPlan) -> None:
        self.plan = plan
        robot, gains, reference, controller, x0 = plan_setup(plan)
        self.robot, self.gains, self.reference = robot, gains, reference
        self.controller = controller
        self.n = n = robot.nv
        self.x0 = x0
        key = plan.plant_key
        self.plant = PlantRun(robot, controller, reference, x0, plan.t_final, _SOLUTIONS.get(key))
        with _LOCK:
            if key not in _SOLUTIONS:
                _SOLUTIONS.clear()  # one plant run kept: the last robot and span asked for
            _SOLUTIONS[key] = self.plant.solution
        self.directions = plan.direction_vectors(4 * n)
        self.times = np.linspace(0.0, plan.t_final, plan.samples)
        self.sample_reference = reference.evaluate_many(self.times)
        states = self.plant.states(self.times)
        self.sample_states = states
        self.x_error = states.copy()
        self.x_error[:, :n] -= self.sample_reference[:, 0]  # (6)
        self.x_error[:, n : 2 * n] -= self.sample_reference[:, 1]
        self.sample_B1 = np.array([robot.B1(q) for q in states[:, :n]])  # for V0 (13)
        self._observers: dict[float, Observer] = {}
        # buffers of the right-hand side
        self._state = np.empty(4 * n)
        self._state_dot = np.empty(4 * n)
        self._u = np.empty(n)
        self._xi = np.empty(4 * n)
        self._xi_dot = np.empty(4 * n)

    # ------------------------------------------------------------------ per k1
    def gains_for(self, k1: float) -> ObserverGains:
        """The example's gains with ``k1`` [1/s].

        Parameters
        ----------
        k1 : float
            Link velocity gain of (9) [1/s].
        """
        return dataclasses.replace(self.gains, k1=float(k1))

    def observer(self, k1: float) -> Observer:
        """The observer for ``k1``, made once.

        Parameters
        ----------
        k1 : float
            Link velocity gain of (9) [1/s].
        """
        if k1 not in self._observers:
            self._observers[k1] = Observer(self.robot, self.gains_for(k1), self.reference)
        return self._observers[k1]

    def _error_coordinates(self, t: float, state: np.ndarray, out: np.ndarray, terms=None):
        """x of (6) from the absolute plant state, into ``out`` (4 n,)."""
        n = self.n
        if terms is None:
            terms = self.plant.time_terms(t)  # (w, qd, qd', qd'')
        out[:] = state
        out[:n] -= terms[n : 2 * n]
        out[n : 2 * n] -= terms[2 * n : 3 * n]
        return out

    # ------------------------------------------------------------------ one run
    def initial_offset(self, observer: Observer, w0: np.ndarray) -> np.ndarray:
        """δ(0) = ξ(0) - x(0) for the initial error w̃(0) = ``w0`` (4 n,).

        Parameters
        ----------
        observer : Observer
            The observer of the run's k1.
        w0 : numpy.ndarray, shape (4 n,)
            Initial estimation error w̃(0) [rad, rad/s, rad, rad/s].
        """
        n = self.n
        x = self.x_error[0]
        x_hat = (x - w0).reshape(4, n)
        absolute = x_hat.copy()
        absolute[0] += self.sample_reference[0, 0]  # q̂1 = x̂1 + qd
        absolute[1] += self.sample_reference[0, 1]  # q̂1' = x̂2 + qd'
        state0 = self.sample_states[0]
        xi0 = observer.initial_state(0.0, absolute, state0[:n], state0[2 * n : 3 * n])
        return xi0 - x

    def errors(self, observer: Observer, offsets: np.ndarray, count: int) -> np.ndarray:
        """w̃ = x - x̂ at the first ``count`` samples from δ there, shape (count, 4 n).

        Parameters
        ----------
        observer : Observer
            The observer of the run's k1.
        offsets : numpy.ndarray, shape (count, 4 n)
            δ = ξ - x at those samples [rad, rad/s, rad, rad/s].
        count : int
            Number of samples [count].
        """
        n = self.n
        x = self.x_error[:count]
        xi = x + offsets
        states = self.sample_states[:count]
        x_hat = observer.estimate_many(
            self.sample_reference[:count], xi.reshape(count, 4, n), states[:, :n],
            states[:, 2 * n : 3 * n],
        )  # fmt: skip
        return x - x_hat.reshape(count, 4 * n)

    def lyapunov(self, observer: Observer, errors: np.ndarray) -> np.ndarray:
        """V0 of (13) at the first len(errors) samples, shape (count,) [J].

        Parameters
        ----------
        observer : Observer
            The observer of the run's k1.
        errors : numpy.ndarray, shape (count, 4 n)
            w̃ at those samples [rad, rad/s, rad, rad/s].
        """
        n = self.n
        m = observer.matrices
        w = errors.reshape(len(errors), 4, n)
        B1 = self.sample_B1[: len(errors)]
        return 0.5 * (
            np.einsum("si,ij,sj->s", w[:, 0], m.P1, w[:, 0])
            + np.einsum("si,sij,sj->s", w[:, 1], B1, w[:, 1])
            + np.einsum("si,ij,sj->s", w[:, 2], m.P3, w[:, 2])
            + np.einsum("si,ij,sj->s", w[:, 3], m.P4, w[:, 3])
        )

    def trajectory(self, index: int) -> tuple:
        """Integrate run ``index``: (observer, w̃ at the samples reached (count, 4 n), V0 there
        (count,), solve_ivp status, message, evaluations).

        Parameters
        ----------
        index : int
            Run index in the plan [index].
        """
        plan = self.plan
        n = self.n
        k1, radius, direction = plan.run(index)
        observer = self.observer(k1)
        w0 = radius * self.directions[direction]
        offset0 = self.initial_offset(observer, w0)
        state, state_dot, u, xi, xi_dot = (
            self._state, self._state_dot, self._u, self._xi, self._xi_dot
        )  # fmt: skip
        state_into = self.plant.state_into
        derivative = observer.derivative_unchecked
        to_error = self._error_coordinates
        time_terms = self.plant.time_terms

        budget = plan.max_evaluations
        evaluations = [0]
        limit = plan.divergence_limit * max(1.0, float(np.max(np.abs(offset0))))

        def rhs(t, offset):
            evaluations[0] += 1
            if evaluations[0] > budget:
                raise _EvaluationLimitError
            terms = time_terms(t)  # (w, qd, qd', qd'')
            state_into(t, state, u, state_dot, terms)
            x = to_error(t, state, xi, terms)
            np.add(x, offset, out=xi)  # ξ = x + δ
            derivative(t, xi, state[:n], state[2 * n : 3 * n], u, xi_dot)
            result = xi_dot - state_dot  # δ' = ξ' - x', x' of (6):
            result[:n] += terms[2 * n : 3 * n]  # x1' = q1' - qd'
            result[n : 2 * n] += terms[3 * n :]  # x2' = q1'' - qd''
            return result

        def jacobian(t, offset):
            state_into(t, state, u, state_dot)
            x = to_error(t, state, xi)
            np.add(x, offset, out=xi)
            return observer.derivative_jacobian(t, xi, state[:n], state[2 * n : 3 * n], u)[
                :, : 4 * n
            ]

        def diverged(t, offset):
            return limit - np.max(np.abs(offset))  # > 0 at the start: limit > max|δ(0)|

        diverged.terminal = True
        diverged.direction = -1
        try:
            solution = solve_ivp(
                rhs, (0.0, plan.t_final), offset0, method=METHOD, t_eval=self.times,
                rtol=plan.rtol, atol=plan.atol, events=diverged, jac=jacobian,
            )  # fmt: skip
            status_code, message, nfev = solution.status, str(solution.message), solution.nfev
            offsets = solution.y.T
            if status_code == 1:
                message = (
                    f"a component of xi - x left {limit:g} = divergence_limit "
                    f"{plan.divergence_limit:g} x max(1, max|xi(0) - x(0)|)"
                )
        except _EvaluationLimitError:
            status_code, nfev = -1, evaluations[0] - 1  # the one over the budget is not done
            message = (
                f"stopped after max_evaluations = {budget} right-hand-side evaluations "
                "before t_final"
            )
            offsets = np.empty((0, 4 * n))
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
            status_code, message, nfev = -1, f"integrator error: {exc}", evaluations[0]
            offsets = np.empty((0, 4 * n))
        count = len(offsets)
        errors = self.errors(observer, offsets, count) if count else np.empty((0, 4 * n))
        v0 = self.lyapunov(observer, errors) if count else np.empty(0)
        return observer, errors, v0, status_code, message, nfev

    def run(self, index: int) -> dict:
        """Integrate run ``index`` of the plan and classify it; a JSON-serialisable record.

        Parameters
        ----------
        index : int
            Run index in the plan [index].
        """
        k1, radius, direction = self.plan.run(index)
        _, errors, v0, status_code, message, nfev = self.trajectory(index)
        record = {"run": int(index), "k1": float(k1), "radius": float(radius)}
        record["direction"] = int(direction)
        record["method"] = METHOD
        record["evaluations"] = int(nfev)
        record.update(classify(self.plan, self.times, errors, v0, status_code, message))
        return record


def classify(plan: SweepPlan, times, errors, v0, status_code: int, message: str) -> dict:
    """Status, convergence time, rate and error sizes of one run (module docstring)."""
    count = len(v0)
    finite = bool(count and np.all(np.isfinite(errors)) and np.all(np.isfinite(v0)))
    norms = np.linalg.norm(errors, axis=1) if count else np.empty(0)
    out = {
        "status": "",
        "converged": False,
        "t_converge": None,
        "rate": None,
        "t_stop": float(times[count - 1]) if count else 0.0,
        "final_error": _finite_or_none(norms[-1]) if count else None,
        "max_error": _finite_or_none(np.max(norms)) if finite else None,
        "v0_ratio": None,
        "v0_growth": None,
        "message": message,
    }
    if status_code == 1 or (count and not finite):
        out["status"] = "diverged"
        if status_code != 1:
            out["message"] = "the error became non-finite"
        elif not message:
            out["message"] = "a component of xi - x left the divergence limit"
        return out
    if status_code != 0 or count < len(times):
        out["status"] = "failed"
        return out
    v0_start = v0[0]
    out["v0_ratio"] = _finite_or_none(v0[-1] / v0_start) if v0_start > 0 else None
    out["v0_growth"] = _finite_or_none(np.max(v0) / v0_start) if v0_start > 0 else None
    threshold = max(plan.converge_fraction * v0_start, plan.v0_floor)
    above = np.nonzero(v0 > threshold)[0]
    if above.size and above[-1] == count - 1:
        out["status"] = "unconverged"
    else:
        out["status"] = "converged"
        out["converged"] = True
        out["t_converge"] = float(times[above[-1] + 1]) if above.size else 0.0
    half = times >= 0.5 * times[-1]
    positive = half & (v0 > 0)
    if np.count_nonzero(positive) >= 3:
        slope = np.polyfit(times[positive], np.log(v0[positive]), 1)[0]
        out["rate"] = _finite_or_none(-0.5 * slope)
    return out


def _finite_or_none(value) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


_LOCK = threading.Lock()
#: The plant run's dense output per :attr:`SweepPlan.plant_key` (robot, reference, t_final):
#: plans that differ in their observer runs only (k1, radii, directions, gains) share it.
_SOLUTIONS: dict = {}
#: Contexts of the current plan not in use; a worker process keeps them between tasks.
_IDLE: dict[SweepPlan, list[SweepContext]] = {}


def _checkout(plan: SweepPlan) -> SweepContext:
    with _LOCK:
        if plan not in _IDLE:
            _IDLE.clear()  # one plan at a time: a context holds a plant run
            _IDLE[plan] = []
        if _IDLE[plan]:
            return _IDLE[plan].pop()
    return SweepContext(plan)  # built outside the lock: it takes seconds on the PUMA


def _checkin(context: SweepContext) -> None:
    with _LOCK:
        _IDLE.setdefault(context.plan, []).append(context)


def context_for(plan: SweepPlan) -> SweepContext:
    """A context of ``plan``, built once per process and kept.

    Not for concurrent use: tasks take their own with :func:`run_chunk`.

    Parameters
    ----------
    plan : SweepPlan
        The sweep.
    """
    context = _checkout(plan)
    _checkin(context)
    return context


def slowest_rates(context: SweepContext) -> dict[float, float]:
    """Slowest decay rate λ of the observer's linear error dynamics at the start, per k1.

    λ = -max Re(eig J), J = ∂δ'/∂δ = ∂ξ'/∂ξ of (10) at t = 0 with no estimation error
    (ξ = x(0)), the plant's state and input there (:meth:`flexobs.Observer.derivative_jacobian`).

    Parameters
    ----------
    context : SweepContext

    Returns
    -------
    dict of float to float
        k1 [1/s] -> λ [1/s] (<= 0 when the linearisation does not decay).
    """
    n = context.n
    state, u, state_dot = np.empty(4 * n), np.empty(n), np.empty(4 * n)
    context.plant.state_into(0.0, state, u, state_dot)
    xi = context._error_coordinates(0.0, state, np.empty(4 * n))
    out = {}
    for k1 in context.plan.k1:
        J = context.observer(k1).derivative_jacobian(0.0, xi, state[:n], state[2 * n : 3 * n], u)
        out[float(k1)] = float(-np.max(np.linalg.eigvals(J[:, : 4 * n]).real))
    return out


def check_convergence_time(context: SweepContext) -> dict[float, float]:
    """Warn (:class:`SweepWarning`) when t_final is too short for "converged" (module docstring).

    Near the solution V0 falls like e^{-2 λ t}; the warning names the k1 values with
    e^{-2 λ t_final} > converge_fraction / 3, λ from ``slowest_rates``.

    Parameters
    ----------
    context : SweepContext

    Returns
    -------
    dict of float to float
        ``slowest_rates`` of the context.
    """
    plan = context.plan
    rates = slowest_rates(context)
    slow = {
        k1: rate
        for k1, rate in rates.items()
        if math.exp(-2.0 * rate * plan.t_final) > plan.converge_fraction / 3.0
    }
    if slow:
        import warnings

        listed = ", ".join(
            f"k1 = {k1:g} (slowest rate {rate:.3g} 1/s)" for k1, rate in slow.items()
        )
        warnings.warn(
            f"t_final = {plan.t_final:g} s is short for the convergence test: near the solution "
            f"V0 falls like exp(-2 rate t), above {plan.converge_fraction:g}/3 of V0(0) at "
            f"t_final for {listed}; runs may end 'unconverged' at every radius (a longer "
            "t_final shows them)",
            SweepWarning,
            stacklevel=2,
        )
    return rates


def _as_plan(plan) -> SweepPlan:
    return plan if isinstance(plan, SweepPlan) else SweepPlan.from_description(plan)


def warm(plan) -> None:
    """Build (and keep) a context of the plan in this process, e.g. on every Dask worker.

    Parameters
    ----------
    plan : SweepPlan or dict
        The plan or its description (:meth:`SweepPlan.describe`).
    """
    context_for(_as_plan(plan))


def run_chunk(plan, indices: list[int]) -> list[dict]:
    """Run the listed runs of a plan; their records, in order.

    The task a worker (local process or Dask) executes; thread-safe (each concurrent task
    takes its own context).

    Parameters
    ----------
    plan : SweepPlan or dict
        The plan (it pickles as its description) or its description.
    indices : list of int
        Run indices of the plan [index].
    """
    context = _checkout(_as_plan(plan))
    try:
        return [context.run(int(index)) for index in indices]
    finally:
        _checkin(context)
