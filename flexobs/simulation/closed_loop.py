"""Closed-loop simulation: the robot of model (1), a controller, and observer (10) alongside.

The joint ODE state is s = (q1, q1', q2, q2', ξ1, ξ2, ξ3, ξ4), shape (8 n,). Plant and observer
see the same input u; the observer sees only y1 = q1 and y2 = q2 of the plant.

States are absolute on input: ``x0`` = (q1, q1', q2, q2') of the plant and ``x_hat0`` =
(q̂1, q̂1', q̂2, q̂2') of the estimate. The :class:`flexobs.SimulationResult` stores x and x̂
in the error coordinates (6) of the paper (x1 = q1 - qd, x2 = q1' - qd', x3 = q2, x4 = q2'),
the coordinates of Figs. 1-3.
"""

from __future__ import annotations

import inspect
import sys
import time
import warnings
from collections.abc import Callable

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

from .._validate import as_number, as_vector
from ..errors import ArgumentError, ArgumentTypeError, ShapeError, SimulationError
from ..estimators.observer import Observer
from ..io.results import SimulationResult
from ..model.robot import ElasticRobot
from .controller import Controller, ZeroController
from .integrator import EXPLICIT_TOLERANCE_FACTOR, IMPLICIT_METHODS, choose_method
from .time_terms import TimeTable

__all__ = ["simulate", "ClosedLoop", "FEEDBACK_SOURCES"]

#: What the controller is fed: the true state, or the observer's estimates with the measured
#: positions (output feedback).
FEEDBACK_SOURCES = ("state", "estimate")


class ClosedLoop:
    """The right-hand side of plant + controller + observer, with all buffers preallocated.

    When the controller is affine in what it is fed (:meth:`flexobs.Controller.affine_gain`, true of
    the three flexobs controllers), every affine term of the plant, the controller, the
    estimates (9) and the observer (10) is folded into one matrix A acting on
    z = (s, w(t), qd, qd', qd''), shape (12 n,), where w(t) is the controller's time-only part:
    a call costs the time-only terms, one product A z and two ABA calls (the plant's links and
    (10.2)). Any other controller is called as ``torque(t, q1, q1', q2, q2')``.

    Parameters
    ----------
    robot : ElasticRobot
        The plant.
    observer : Observer
        The observer, for a robot with as many joints (its own model may differ).
    controller : Controller
    feedback : {"state", "estimate"}
        What the controller sees.
    tabulate_until : float, optional
        With an affine controller, tabulate the time-only inputs (w(t), qd, qd', qd'') over
        [0, ``tabulate_until``] [s] in checked piecewise Chebyshev interpolants
        (:class:`flexobs.simulation.time_terms.TimeTable`) instead of evaluating them exactly
        at every call. None (the default) evaluates exactly.
    """

    def __init__(
        self, robot, observer, controller, feedback: str = "state", tabulate_until=None
    ) -> None:
        if feedback not in FEEDBACK_SOURCES:
            raise ArgumentError(f"feedback must be one of {FEEDBACK_SOURCES}, got {feedback!r}")
        self.robot = robot
        self.observer = observer
        self.controller = controller
        self.feedback = feedback
        n = self.n = robot.nv
        self.u = np.zeros(n)
        self._x_hat = np.zeros(4 * n)
        self._inputs = np.zeros(4 * n)
        self._model = robot.model
        self._plant_data = robot.model.createData()
        self._observer_model = observer.robot.model
        self._observer_data = observer.robot.model.createData()
        gain = controller.affine_gain()
        self.affine = gain is not None
        if self.affine:
            self._A = self._affine_matrix(np.asarray(gain, dtype=float))
            self._U = self._input_matrix(np.asarray(gain, dtype=float))
            self._z = np.zeros(12 * n)
            self._result = np.zeros(11 * n)
            self._z_state = self._z[: 8 * n]
            self._z_offset = self._z[8 * n : 9 * n]
            self._z_reference = self._z[9 * n :].reshape(3, n)
            self._z_time = self._z[8 * n :]
            self._shared_reference = getattr(controller, "reference", None) is (
                observer.reference
            ) and hasattr(controller, "reference_derivatives")
        self.table = None
        if self.affine and tabulate_until is not None:
            self.table = TimeTable(self._time_terms, 4 * n, tabulate_until, block=n)

    # ------------------------------------------------------------------ affine structure
    def _controller_inputs(self) -> np.ndarray:
        """(4 n, 12 n): what the controller is fed, as a matrix on z = (s, w, qd, qd', qd'')."""
        n = self.n
        E = np.eye(12 * n)
        q1, q1_dot, q2, q2_dot = (E[i * n : (i + 1) * n] for i in range(4))
        if self.feedback == "state":
            return np.vstack([q1, q1_dot, q2, q2_dot])
        # the estimates (9) from the observer's own matrix, on (ξ, y1 = q1, y2 = q2, u, qd, ...)
        # with u's columns zero: q̂1' = x̂2 + qd', q̂2' = x̂4
        observer_inputs = np.vstack([E[4 * n : 8 * n], q1, q2, np.zeros((n, 12 * n)), E[9 * n :]])
        x_hat = self.observer.estimate_matrix @ observer_inputs
        qd_dot = E[10 * n : 11 * n]
        return np.vstack([q1, x_hat[n : 2 * n] + qd_dot, q2, x_hat[3 * n :]])

    def _input_matrix(self, gain: np.ndarray) -> np.ndarray:
        """(n, 12 n): u = w - G (controller inputs)."""
        n = self.n
        offset = np.eye(12 * n)[8 * n : 9 * n]
        return offset - gain @ self._controller_inputs()

    def _affine_matrix(self, gain: np.ndarray) -> np.ndarray:
        """A of (s' affine part (8 n), plant ABA torque, observer ABA velocity and torque) = A z."""
        n = self.n
        E = np.eye(12 * n)
        q1, q1_dot, q2, q2_dot = (E[i * n : (i + 1) * n] for i in range(4))
        xi = E[4 * n : 8 * n]
        reference = E[9 * n :]
        U = self._input_matrix(gain)
        K = self.robot.K
        B3_inv = np.diag(1.0 / self.robot.rotor_inertia)
        spring = K @ (q1 - q2)
        plant = np.vstack(
            [
                q1_dot,
                np.zeros((n, 12 * n)),  # q1'' is ABA alone
                q2_dot,
                B3_inv @ (U + spring),  # (1), rotors: q2'' = B3⁻¹ (u + K (q1 - q2))
            ]
        )
        plant_torque = -spring  # (1), links: q1'' = FD(q1, q1', -K (q1 - q2))
        # the observer's z = (ξ, y1, y2, u, qd, qd', qd'') in terms of the loop's z
        observer_inputs = np.vstack([xi, q1, q2, U, reference])
        observer = self.observer.affine_matrix @ observer_inputs
        return np.ascontiguousarray(
            np.vstack([plant, observer[: 4 * n], plant_torque, observer[4 * n :]])
        )

    def _views(self, s: np.ndarray, result: np.ndarray):
        """q1, q1', the ξ2' rows, and the three ABA arguments: views into ``s`` and ``result``."""
        n = self.n
        return (
            s[:n],
            s[n : 2 * n],
            result[5 * n : 6 * n],
            result[8 * n : 9 * n],
            result[9 * n : 10 * n],
            result[10 * n :],
        )

    def _time_terms(self, t: float, out: np.ndarray) -> None:
        """The exact time-only inputs (w(t), qd, qd', qd'') at ``t`` into ``out`` (4 n,)."""
        n = self.n
        out[:n] = self.controller.torque_offset(t)
        if self._shared_reference:  # the controller has just evaluated the same reference
            out[n:] = self.controller.reference_derivatives(t)[:3].reshape(-1)
        else:
            out[n:] = self.observer.reference.evaluate(t).reshape(-1)

    def _load(self, t: float, s: np.ndarray) -> None:
        self._z_state[:] = s
        if self.table is None:
            self._time_terms(t, self._z_time)
        else:
            self.table.evaluate(t, self._z_time)

    # ------------------------------------------------------------------ evaluations
    def input(self, t: float, s: np.ndarray) -> np.ndarray:
        """Motor torque u at state ``s`` [N·m]; an internal buffer.

        Parameters
        ----------
        t : float
            Time [s].
        s : numpy.ndarray, shape (8 n,)
            Closed-loop state: the plant's (q1, q1', q2, q2') then the observer's ξ
            [rad, rad/s, rad, rad/s, rad, rad/s, rad, rad/s].
        """
        n = self.n
        if self.affine:
            self._load(t, s)
            return np.dot(self._U, self._z, out=self.u)
        q1 = s[:n]
        q2 = s[2 * n : 3 * n]
        if self.feedback == "state":
            return self.controller.torque(t, q1, s[n : 2 * n], q2, s[3 * n : 4 * n], self.u)
        x_hat = self.observer.estimate_unchecked(t, s[4 * n :], q1, q2, self._x_hat)
        link_velocity = self._inputs[:n]
        np.add(x_hat[n : 2 * n], self.observer.reference.evaluate(t)[1], out=link_velocity)
        return self.controller.torque(t, q1, link_velocity, q2, x_hat[3 * n :], self.u)

    def __call__(self, t: float, s: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """s' at time ``t`` [s], shape (8 n,); written into ``out`` when given."""
        n = self.n
        if not self.affine:
            if out is None:
                out = np.empty(8 * n)
            u = self.input(t, s)
            self.robot.plant_derivative_unchecked(s[: 4 * n], u, out[: 4 * n])
            self.observer.derivative_unchecked(
                t, s[4 * n :], s[:n], s[2 * n : 3 * n], u, out[4 * n :]
            )
            return out
        z = self._z
        z[: 8 * n] = s  # _load inlined: this is the ODE's hot path
        if self.table is None:
            self._time_terms(t, self._z_time)
        else:
            self.table.evaluate(t, self._z_time)
        result = self._A.dot(z)  # a new array: solve_ivp keeps what it is given
        q1, q1_dot, xi2_dot, plant_torque, velocity, torque = self._views(s, result)
        # (1), links, and (10.2): the two nonlinear terms, one ABA call each
        result[n : 2 * n] += pin.aba(self._model, self._plant_data, q1, q1_dot, plant_torque)
        xi2_dot += pin.aba(self._observer_model, self._observer_data, q1, velocity, torque)
        if out is None:
            return result[: 8 * n]
        out[:] = result[: 8 * n]
        return out

    def jacobian(self, t: float, s: np.ndarray) -> np.ndarray:
        """∂s'/∂s, shape (8 n, 8 n), from the analytical ABA derivatives; for Radau and BDF.

        The controller's part is exact: G of an affine controller, or its
        :meth:`flexobs.Controller.torque_jacobian`.

        Parameters
        ----------
        t : float
            Time [s].
        s : numpy.ndarray, shape (8 n,)
            Closed-loop state: the plant's (q1, q1', q2, q2') then the observer's ξ
            [rad, rad/s, rad, rad/s, rad, rad/s, rad, rad/s].
        """
        n = self.n
        if not self.affine:
            return self._general_jacobian(t, s)
        self._load(t, s)
        result = self._A @ self._z
        A = self._A[:, : 8 * n]
        jacobian = A[: 8 * n].copy()
        q1 = s[:n]
        ddq_dq, ddq_dv, ddq_dtau = pin.computeABADerivatives(
            self._model, self._plant_data, q1, s[n : 2 * n], result[8 * n : 9 * n]
        )
        plant_rows = jacobian[n : 2 * n]
        plant_rows[:, :n] += ddq_dq
        plant_rows[:, n : 2 * n] += ddq_dv
        plant_rows += ddq_dtau @ A[8 * n : 9 * n]
        ddq_dq, ddq_dv, ddq_dtau = pin.computeABADerivatives(
            self._observer_model, self._observer_data, q1, result[9 * n : 10 * n], result[10 * n :]
        )
        observer_rows = jacobian[5 * n : 6 * n]
        observer_rows[:, :n] += ddq_dq  # y1 = q1
        observer_rows += ddq_dv @ A[9 * n : 10 * n] + ddq_dtau @ A[10 * n :]
        return jacobian

    def _general_jacobian(self, t: float, s: np.ndarray) -> np.ndarray:
        n = self.n
        u = self.input(t, s).copy()
        du_dinputs = self.controller.torque_jacobian(t)
        if self.feedback == "state":
            du_ds = np.hstack([du_dinputs, np.zeros((n, 4 * n))])
        else:
            du_ds = du_dinputs @ self._controller_inputs()[:, : 8 * n]
        jacobian = np.zeros((8 * n, 8 * n))
        plant = self.robot.plant_jacobian(s[: 4 * n], u)
        jacobian[: 4 * n, : 4 * n] = plant[:, : 4 * n]
        jacobian[: 4 * n] += plant[:, 4 * n :] @ du_ds
        observer = self.observer.derivative_jacobian(t, s[4 * n :], s[:n], s[2 * n : 3 * n], u)
        jacobian[4 * n :, 4 * n :] = observer[:, : 4 * n]
        jacobian[4 * n :, :n] += observer[:, 4 * n : 5 * n]  # y1 = q1
        jacobian[4 * n :, 2 * n : 3 * n] += observer[:, 5 * n : 6 * n]  # y2 = q2
        jacobian[4 * n :] += observer[:, 6 * n :] @ du_ds
        return jacobian


def simulate(*args, **kwargs) -> SimulationResult:
    """Integrate plant, controller and observer from t = 0 to ``t_final``.

    Called as ``simulate(observer, controller, t_final, x0, x_hat0=None, *, plant=None, ...)``;
    the plant is ``observer.robot`` unless ``plant`` is given. The 0.1 form
    ``simulate(robot, observer, controller, t_final, x0, x_hat0, ...)`` keeps working (the
    robot must then be the observer's), but ``x_hat0`` is now absolute in both forms.

    Parameters
    ----------
    observer : Observer
        Observer (10).
    controller : Controller or None
        Gives u; None means u = 0.
    t_final : float
        End time [s].
    x0 : array_like, shape (4, n) or (4 n,)
        Initial plant state (q1, q1', q2, q2') [rad, rad/s, rad, rad/s].
    x_hat0 : array_like, shape (4, n) or (4 n,), or None
        Initial estimate (q̂1, q̂1', q̂2, q̂2') [rad, rad/s, rad, rad/s], absolute like ``x0``.
        None (the default) starts from the measurements: q̂1 = q1(0), q̂2 = q2(0), zero
        velocities (see :meth:`flexobs.Observer.initial_state`).
    plant : ElasticRobot, optional
        A plant other than the observer's model (same number of joints), e.g. to study a model
        error.
    feedback : {"state", "estimate"}
        Whether the controller sees the true state or the observer's estimates.
    method : str
        "auto" (default) chooses from the closed loop's eigenvalues at t = 0 (see
        :func:`flexobs.simulation.integrator.choose_method`, whose docstring gives the rule and
        the measurements behind it); or any of
        :data:`flexobs.simulation.integrator.METHODS` to force one.
    rtol, atol : float
        Integrator tolerances: relative [-] and absolute, in the units of each state component
        [rad, rad/s].
    sample_time : float
        Spacing of the stored samples [s].
    max_step : float
        Largest integrator step [s].
    divergence_limit : float
        The run stops when any state component exceeds this magnitude [rad, rad/s].
    progress : callable(t, t_final), bool or None
        Called as the integration advances (about every 5 % of the span); True prints to stderr.
    settings : dict, optional
        Extra entries recorded in the result's settings.
    tabulate : bool
        Tabulate the time-only inputs of an affine controller (its w(t) and the reference) in
        checked Chebyshev interpolants over the span (default True; see
        :mod:`flexobs.simulation.time_terms`), False to evaluate them exactly at every call.

    Returns
    -------
    SimulationResult
        x and x̂ in error coordinates (6); ``stats`` holds the counts ``rhs_evaluations``
        (solve_ivp's nfev), ``jacobian_evaluations`` (njev), ``lu_decompositions`` (nlu),
        ``method`` and ``method_reason``, and ``wall_time`` [s].

    Raises
    ------
    SimulationError
        If the run diverges or the integrator fails; ``exc.result`` holds what was computed.
    """
    if args and isinstance(args[0], ElasticRobot):  # the 0.1 form, robot first
        robot, *args = args
        if "plant" in kwargs:
            raise ArgumentError("give the plant either first or as plant=, not both")
        observer = args[0] if args else kwargs.get("observer")
        if isinstance(observer, Observer) and (
            observer.robot is not robot and observer.robot.fingerprint() != robot.fingerprint()
        ):
            raise ArgumentError(
                f"observer must be an Observer built for the same robot: it is for "
                f"{observer.robot.name!r}, the plant is {robot.name!r}"
            )
        kwargs["plant"] = robot
        if (len(args) > 4 and args[4] is not None) or kwargs.get("x_hat0") is not None:
            warnings.warn(
                "simulate(robot, observer, ...): x_hat0 is read as the absolute estimate "
                "(q1, q1', q2, q2') since flexobs 0.2, no longer in the error coordinates (6); "
                "call simulate(observer, controller, t_final, x0, x_hat0) to silence this",
                FutureWarning,
                stacklevel=2,
            )
    return _simulate(*args, **kwargs)


def _simulate(
    observer: Observer,
    controller: Controller | None,
    t_final: float,
    x0,
    x_hat0=None,
    *,
    plant: ElasticRobot | None = None,
    feedback: str = "state",
    method: str = "auto",
    rtol: float = 1e-8,
    atol: float = 1e-10,
    sample_time: float = 0.01,
    max_step: float = np.inf,
    divergence_limit: float = 1e6,
    progress: Callable[[float, float], None] | bool | None = None,
    settings: dict | None = None,
    tabulate: bool = True,
) -> SimulationResult:
    if not isinstance(observer, Observer):
        raise ArgumentTypeError(f"observer must be an Observer, got {type(observer).__name__}")
    robot = observer.robot if plant is None else plant
    if not isinstance(robot, ElasticRobot):
        raise ArgumentTypeError(f"plant must be an ElasticRobot, got {type(robot).__name__}")
    n = robot.nv
    if observer.n != n:
        raise ShapeError(f"observer is for {observer.n} joints, the plant has {n}")
    if controller is None:
        controller = ZeroController(n)
    if not isinstance(controller, Controller):
        raise ArgumentTypeError(f"controller must be a Controller, got {type(controller).__name__}")
    if getattr(controller, "n", n) != n:
        raise ShapeError(f"controller is for {controller.n} joints, the robot has {n}")
    t_final = as_number(t_final, "t_final", " [s]", positive=True)
    divergence_limit = as_number(divergence_limit, "divergence_limit", positive=True)
    rtol = as_number(rtol, "rtol", positive=True)
    atol = as_number(atol, "atol", positive=True)
    if not 0 < as_number(sample_time, "sample_time", " [s]") <= t_final:
        raise ArgumentError(f"sample_time must be in (0, t_final] [s], got {sample_time!r}")
    x0 = as_vector(np.asarray(x0, dtype=float).reshape(-1), 4 * n, "x0")
    if x_hat0 is not None:
        x_hat0 = np.asarray(x_hat0, dtype=float)
        x_hat0 = as_vector(x_hat0.reshape(-1), 4 * n, "x_hat0").reshape(4, n)
    loop = ClosedLoop(
        robot, observer, controller, feedback, tabulate_until=t_final if tabulate else None
    )
    xi0 = observer.initial_state(0.0, x_hat0, x0[:n], x0[2 * n : 3 * n])
    s0 = np.concatenate([x0, xi0])
    if not np.max(np.abs(s0)) < divergence_limit:
        raise ArgumentError(
            f"the initial state already reaches |s| = {np.max(np.abs(s0)):.6g}, beyond "
            f"divergence_limit = {divergence_limit:g}"
        )
    chosen, reason, step_cap = choose_method(method, loop, s0, t_final)
    rtol_used, atol_used = rtol, atol
    if step_cap is not None:  # DOP853 chosen by "auto"
        max_step = min(max_step, step_cap)
        rtol_used *= EXPLICIT_TOLERANCE_FACTOR
        atol_used *= EXPLICIT_TOLERANCE_FACTOR

    reporter = _progress_printer if progress is True else (progress or None)
    next_report = [0.0]
    buffer = np.empty(8 * n)

    if reporter is None and loop.affine:
        rhs = loop  # returns a new array per call
    elif reporter is None:

        def rhs(t, s):
            return loop(t, s, buffer).copy()

    else:

        def rhs(t, s):
            if t >= next_report[0]:
                reporter(t, t_final)
                next_report[0] = t + 0.05 * t_final
            return loop(t, s, buffer).copy()

    def diverged(t, s):
        return divergence_limit - np.max(np.abs(s))

    diverged.terminal = True
    diverged.direction = -1

    n_samples = int(np.floor(t_final / sample_time + 1e-9)) + 1
    t_eval = np.linspace(0.0, sample_time * (n_samples - 1), n_samples)
    if t_eval[-1] < t_final - 1e-12:
        t_eval = np.append(t_eval, t_final)
    started = time.perf_counter()
    solution = solve_ivp(
        rhs,
        (0.0, t_final),
        s0,
        method=chosen,
        t_eval=t_eval,
        rtol=rtol_used,
        atol=atol_used,
        max_step=max_step,
        events=diverged,
        **({"jac": loop.jacobian} if chosen in IMPLICIT_METHODS else {}),
    )
    wall_time = time.perf_counter() - started
    if reporter is not None:
        reporter(float(solution.t[-1]) if solution.t.size else 0.0, t_final)

    status = "completed"
    message = str(solution.message)
    if solution.status == 1:
        status = "diverged"
        message = (
            f"the state left |s| < {divergence_limit:g} at t = {solution.t_events[0][0]:.6g} s"
        )
    elif solution.status != 0:
        status = "failed"
    elif not np.all(np.isfinite(solution.y)):
        status = "diverged"
        message = "the state became non-finite"

    result = _build_result(robot, observer, loop, solution.t, solution.y.T, status, message)
    result.settings.update(
        {
            "t_final": float(t_final),
            "feedback": feedback,
            "method": chosen,
            "method_requested": method,
            "rtol": rtol,  # as requested
            "atol": atol,
            "rtol_used": rtol_used,
            "atol_used": atol_used,
            "sample_time": sample_time,
            "max_step": float(max_step) if np.isfinite(max_step) else None,  # as used
            "x0": x0.reshape(4, n).tolist(),
            "x_hat0": None if x_hat0 is None else x_hat0.tolist(),
            "x_hat0_convention": "absolute (q1, q1', q2, q2'); None: from the measurements",
            "observer": observer.describe(),
            "controller": controller.describe(),
            "tabulate": bool(loop.table is not None),
        }
    )
    if plant is not None and plant is not observer.robot:
        result.settings["observer_robot"] = observer.robot.name
    result.settings.update(settings or {})
    result.stats = {
        "rhs_evaluations": int(solution.nfev),
        "jacobian_evaluations": int(solution.njev),
        "lu_decompositions": int(solution.nlu),
        "method": chosen,
        "method_reason": reason,
        "wall_time": wall_time,
    }
    if loop.table is not None:
        result.stats["table_windows"] = loop.table.windows
        result.stats["table_exact_windows"] = loop.table.exact_windows
    if status != "completed":
        stopped = float(solution.t[-1]) if solution.t.size else 0.0
        raise SimulationError(
            f"simulation of {robot.name!r} stopped at t = {stopped:.6g} s of {t_final:g} s: "
            f"{message}",
            result,
        )
    return result


# help() and IDEs show the new call form; the 0.1 form is described in the docstring
simulate.__signature__ = inspect.signature(_simulate)


def _build_result(robot, observer, loop, t, states, status, message) -> SimulationResult:
    n = robot.nv
    samples = t.size
    plant = states[:, : 4 * n].reshape(samples, 4, n)
    xi = states[:, 4 * n :].reshape(samples, 4, n)
    reference = observer.reference.evaluate_many(t)
    x = plant.copy()
    x[:, 0] -= reference[:, 0]  # (6)
    x[:, 1] -= reference[:, 1]
    x_hat = observer.estimate_many(reference, xi, plant[:, 0], plant[:, 2])
    u = np.empty((samples, n))
    for i in range(samples):
        u[i] = loop.input(float(t[i]), np.ascontiguousarray(states[i]))
    return SimulationResult(
        t=np.asarray(t, dtype=float),
        x=x,
        x_hat=x_hat,
        u=u,
        reference=reference,
        xi=xi,
        robot_name=robot.name,
        robot=robot.describe(),
        robot_fingerprint=robot.fingerprint(),
        joint_names=robot.joint_names,
        settings={},
        status=status,
        message=message,
    )


def _progress_printer(t: float, t_final: float) -> None:
    print(f"\r  t = {t:7.3f} / {t_final:g} s", end="" if t < t_final else "\n", file=sys.stderr)
