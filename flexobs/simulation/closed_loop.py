"""Closed-loop simulation: the robot of model (1), a controller, and observer (10) alongside.

The joint ODE state is s = (q1, q1', q2, q2', ξ1, ξ2, ξ3, ξ4), shape (8 n,). Plant and observer
see the same input u; the observer sees only y1 = q1 and y2 = q2 of the plant.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

import numpy as np
from scipy.integrate import solve_ivp

from .._validate import as_number, as_vector
from ..errors import ArgumentError, ArgumentTypeError, ShapeError, SimulationError
from ..estimators.observer import Observer
from ..io.results import SimulationResult
from ..model.robot import ElasticRobot
from .controller import Controller, ZeroController

__all__ = ["simulate", "ClosedLoop", "FEEDBACK_SOURCES"]

#: What the controller is fed: the true state, or the observer's estimates with the measured
#: positions (output feedback).
FEEDBACK_SOURCES = ("state", "estimate")


class ClosedLoop:
    """The right-hand side of plant + controller + observer, with all buffers preallocated.

    Parameters
    ----------
    robot : ElasticRobot
    observer : Observer
    controller : Controller
    feedback : {"state", "estimate"}
        What the controller sees.
    """

    def __init__(self, robot, observer, controller, feedback: str = "state") -> None:
        if feedback not in FEEDBACK_SOURCES:
            raise ArgumentError(f"feedback must be one of {FEEDBACK_SOURCES}, got {feedback!r}")
        self.robot = robot
        self.observer = observer
        self.controller = controller
        self.feedback = feedback
        n = self.n = robot.nv
        self.u = np.zeros(n)
        self._q1_dot_hat = np.zeros(n)
        self._q2_dot_hat = np.zeros(n)
        self._k1 = observer.matrices.k1
        self._k2 = observer.matrices.k2
        self.evaluations = 0

    def input(self, t: float, s: np.ndarray) -> np.ndarray:
        """Motor torque u at state ``s`` [N·m]; an internal buffer."""
        n = self.n
        q1 = s[:n]
        q2 = s[2 * n : 3 * n]
        if self.feedback == "state":
            return self.controller.torque(t, q1, s[n : 2 * n], q2, s[3 * n : 4 * n], self.u)
        xi = s[4 * n :]
        reference = self.observer.reference.evaluate(t)
        # (9): x̂2 + qd' and x̂4, from the observer state and the measured positions
        np.subtract(q1, reference[0], out=self._q1_dot_hat)
        self._q1_dot_hat -= xi[:n]
        self._q1_dot_hat *= self._k1
        self._q1_dot_hat += xi[n : 2 * n]
        self._q1_dot_hat += reference[1]
        np.subtract(q2, xi[2 * n : 3 * n], out=self._q2_dot_hat)
        self._q2_dot_hat *= self._k2
        self._q2_dot_hat += xi[3 * n :]
        return self.controller.torque(t, q1, self._q1_dot_hat, q2, self._q2_dot_hat, self.u)

    def jacobian(self, t: float, s: np.ndarray) -> np.ndarray:
        """∂s'/∂s, shape (8 n, 8 n), from the analytical ABA derivatives; for Radau and BDF."""
        n = self.n
        u = self.input(t, s).copy()
        # ∂u/∂s through what the controller is fed
        du_dinputs = self.controller.torque_jacobian(t)
        if self.feedback == "state":
            du_ds = np.hstack([du_dinputs, np.zeros((n, 4 * n))])
        else:
            identity = np.eye(n)
            inputs_ds = np.zeros((4 * n, 8 * n))
            inputs_ds[:n, :n] = identity  # q1
            inputs_ds[2 * n : 3 * n, 2 * n : 3 * n] = identity  # q2
            # x̂2 + qd' = ξ2 + k1 (q1 - qd - ξ1) + qd'   (9)
            inputs_ds[n : 2 * n, :n] = self._k1 * identity
            inputs_ds[n : 2 * n, 4 * n : 5 * n] = -self._k1 * identity
            inputs_ds[n : 2 * n, 5 * n : 6 * n] = identity
            # x̂4 = ξ4 + k2 (q2 - ξ3)   (9)
            inputs_ds[3 * n :, 2 * n : 3 * n] = self._k2 * identity
            inputs_ds[3 * n :, 6 * n : 7 * n] = -self._k2 * identity
            inputs_ds[3 * n :, 7 * n :] = identity
            du_ds = du_dinputs @ inputs_ds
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

    def __call__(self, t: float, s: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        n = self.n
        if out is None:
            out = np.empty(8 * n)
        self.evaluations += 1
        u = self.input(t, s)
        self.robot.plant_derivative_unchecked(s[: 4 * n], u, out[: 4 * n])
        self.observer.derivative_unchecked(t, s[4 * n :], s[:n], s[2 * n : 3 * n], u, out[4 * n :])
        return out


def simulate(
    robot: ElasticRobot,
    observer: Observer,
    controller: Controller | None,
    t_final: float,
    x0,
    x_hat0,
    *,
    feedback: str = "state",
    method: str = "Radau",
    rtol: float = 1e-8,
    atol: float = 1e-10,
    sample_time: float = 0.01,
    max_step: float = np.inf,
    divergence_limit: float = 1e6,
    progress: Callable[[float, float], None] | bool | None = None,
    settings: dict | None = None,
) -> SimulationResult:
    """Integrate robot, controller and observer from t = 0 to ``t_final``.

    Parameters
    ----------
    robot : ElasticRobot
        The plant.
    observer : Observer
        Observer (10) for the same robot.
    controller : Controller or None
        Gives u; None means u = 0.
    t_final : float
        End time [s].
    x0 : array_like, shape (4, n) or (4 n,)
        Initial plant state (q1, q1', q2, q2') [rad, rad/s, rad, rad/s].
    x_hat0 : array_like, shape (4, n) or (4 n,)
        Initial estimates in error coordinates (x̂1, x̂2, x̂3, x̂4) of (9).
    feedback : {"state", "estimate"}
        Whether the controller sees the true state or the observer's estimates.
    method : str
        A :func:`scipy.integrate.solve_ivp` method; the default Radau suits the stiff
        spring-and-gain dynamics.
    rtol, atol : float
        Integrator tolerances.
    sample_time : float
        Spacing of the stored samples [s].
    max_step : float
        Largest integrator step [s].
    divergence_limit : float
        The run stops when any state component exceeds this magnitude.
    progress : callable(t, t_final), bool or None
        Called as the integration advances (about every 5 % of the span); True prints to stderr.
    settings : dict, optional
        Extra entries recorded in the result's settings.

    Returns
    -------
    SimulationResult

    Raises
    ------
    SimulationError
        If the run diverges or the integrator fails; ``exc.result`` holds what was computed.
    """
    if not isinstance(observer, Observer):
        raise ArgumentTypeError(f"observer must be an Observer, got {type(observer).__name__}")
    if observer.robot is not robot and observer.robot.fingerprint() != robot.fingerprint():
        raise ArgumentError(
            f"observer must be an Observer built for the same robot: it is for "
            f"{observer.robot.name!r}, the plant is {robot.name!r}"
        )
    n = robot.nv
    if controller is None:
        controller = ZeroController(n)
    if getattr(controller, "n", n) != n:
        raise ShapeError(f"controller is for {controller.n} joints, the robot has {n}")
    t_final = as_number(t_final, "t_final", " [s]", positive=True)
    divergence_limit = as_number(divergence_limit, "divergence_limit", positive=True)
    rtol = as_number(rtol, "rtol", positive=True)
    atol = as_number(atol, "atol", positive=True)
    if not 0 < as_number(sample_time, "sample_time", " [s]") <= t_final:
        raise ArgumentError(f"sample_time must be in (0, t_final] [s], got {sample_time!r}")
    x0 = as_vector(np.asarray(x0, dtype=float).reshape(-1), 4 * n, "x0")
    x_hat0 = np.asarray(x_hat0, dtype=float)
    x_hat0 = as_vector(x_hat0.reshape(-1), 4 * n, "x_hat0").reshape(4, n)
    loop = ClosedLoop(robot, observer, controller, feedback)
    xi0 = observer.initial_state(0.0, x_hat0, x0[:n], x0[2 * n : 3 * n])
    s0 = np.concatenate([x0, xi0])
    if not np.max(np.abs(s0)) < divergence_limit:
        raise ArgumentError(
            f"the initial state already reaches |s| = {np.max(np.abs(s0)):.6g}, beyond "
            f"divergence_limit = {divergence_limit:g}"
        )

    reporter = _progress_printer if progress is True else (progress or None)
    next_report = [0.0]
    buffer = np.empty(8 * n)

    def rhs(t, s):
        if reporter is not None and t >= next_report[0]:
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
        method=method,
        t_eval=t_eval,
        rtol=rtol,
        atol=atol,
        max_step=max_step,
        events=diverged,
        **({"jac": loop.jacobian} if method in ("Radau", "BDF", "LSODA") else {}),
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
            "method": method,
            "rtol": rtol,
            "atol": atol,
            "sample_time": sample_time,
            "max_step": float(max_step) if np.isfinite(max_step) else None,
            "x0": x0.reshape(4, n).tolist(),
            "x_hat0": x_hat0.tolist(),
            "observer": observer.describe(),
            "controller": controller.describe(),
        }
    )
    result.settings.update(settings or {})
    result.stats = {"rhs_evaluations": loop.evaluations, "wall_time": wall_time}
    if status != "completed":
        stopped = float(solution.t[-1]) if solution.t.size else 0.0
        raise SimulationError(
            f"simulation of {robot.name!r} stopped at t = {stopped:.6g} s of {t_final:g} s: "
            f"{message}",
            result,
        )
    return result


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
        u[i] = loop.input(float(t[i]), states[i])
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
