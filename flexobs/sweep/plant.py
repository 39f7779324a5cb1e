"""One plant run shared by every observer run of a sweep.

With the controller fed the true state, the plant (1) and its controller do not depend on the
observer: they are integrated once, with a dense output, and every observer run reads the
plant's state x(t), its derivative and the input u(t) from it. :meth:`PlantRun.envelope` gives
what Theorem 1's certificate needs of this very run: its peak link speed (α1) and the box its
q1(t) stays in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import SimulationError
from ..simulation.time_terms import TimeTable

__all__ = ["PlantRun", "PlantEnvelope", "PLANT_RTOL", "PLANT_ATOL", "ENVELOPE_SAMPLES"]

#: Tolerances of the shared plant run: well below the observer runs' (1e-8, 1e-10), so the
#: plant's integration error is not what an observer run measures.
PLANT_RTOL = 1e-11
PLANT_ATOL = 1e-13
#: Evenly spaced times of :meth:`PlantRun.envelope` (the solver's own steps come on top).
ENVELOPE_SAMPLES = 4001


@dataclass(frozen=True)
class PlantEnvelope:
    """Peak link speed and joint range of the plant run, with the allowance between samples.

    Between two samples h apart, every time is within h / 2 of one, so ‖q1'(t)‖ exceeds the
    sampled values by at most max‖q1''‖ h / 2, and q1_j(t) leaves the sampled range by at most
    max|q1_j'| h / 2. The maxima between samples are not known; the allowances take twice the
    sampled maxima: ``speed_allowance`` = max‖q1''‖ h, ``q1_allowance`` = max|q1_j'| h.

    Attributes
    ----------
    peak_speed : float
        Largest ‖q1'‖ at the samples [rad/s].
    speed_allowance : float
        Added for the values between samples [rad/s].
    alpha1 : float
        ``peak_speed + speed_allowance`` [rad/s]: the α1 of region (20) this run needs.
    q1_min, q1_max : numpy.ndarray, shape (n,)
        Range of q1(t), the allowance included [rad or m].
    q1_allowance : numpy.ndarray, shape (n,)
        The allowance [rad or m].
    samples : int
        Times sampled [count].
    spacing : float
        Largest gap h between them [s].
    t_final : float
        End of the run [s].
    """

    peak_speed: float
    speed_allowance: float
    alpha1: float
    q1_min: np.ndarray
    q1_max: np.ndarray
    q1_allowance: np.ndarray
    samples: int
    spacing: float
    t_final: float

    def describe(self) -> dict:
        """A JSON-serialisable description."""
        return {
            "alpha1": self.alpha1,
            "peak_speed": self.peak_speed,
            "speed_allowance": self.speed_allowance,
            "q1_min": self.q1_min.tolist(),
            "q1_max": self.q1_max.tolist(),
            "q1_allowance": self.q1_allowance.tolist(),
            "samples": self.samples,
            "spacing": self.spacing,
            "t_final": self.t_final,
        }


class PlantRun:
    """The plant and its true-state controller from ``x0``, integrated once over [0, t_final].

    Parameters
    ----------
    robot : ElasticRobot
        The plant of model (1).
    controller : Controller
        Fed the true state (q1, q1', q2, q2').
    reference : Reference
        The reference qd(t) of the observer (tabulated with the controller's w(t)).
    x0 : array_like, shape (4 n,)
        Initial plant state (q1, q1', q2, q2') [rad, rad/s, rad, rad/s].
    t_final : float
        End time [s].
    solution : scipy.integrate.OdeSolution, optional
        The dense output of an earlier run of the same plant, controller, x0 and t_final, to
        reuse (it is only read); None integrates.

    Attributes
    ----------
    evaluations : int
        Right-hand-side evaluations of the plant run.
    """

    def __init__(self, robot, controller, reference, x0, t_final: float, solution=None) -> None:
        self.robot = robot
        self.controller = controller
        self.n = n = robot.nv
        self.t_final = float(t_final)
        self._u = np.zeros(n)

        def plant(t, s):
            controller.torque(t, s[:n], s[n : 2 * n], s[2 * n : 3 * n], s[3 * n :], self._u)
            return robot.plant_derivative_unchecked(s, self._u, np.empty(4 * n))

        if solution is None:
            run = solve_ivp(
                plant,
                (0.0, self.t_final),
                np.asarray(x0, dtype=float).reshape(-1),
                method="DOP853",
                rtol=PLANT_RTOL,
                atol=PLANT_ATOL,
                dense_output=True,
            )
            if run.status != 0 or not np.all(np.isfinite(run.y)):
                raise SimulationError(f"the plant run of {robot.name!r} failed: {run.message}")
            solution = run.sol
            self.evaluations = int(run.nfev)
        else:
            self.evaluations = 0
        #: The dense output of the plant run (read-only, shareable).
        self.solution = solution
        self._dense = solution
        self.reference = reference
        gain = controller.affine_gain()
        self._gain = None if gain is None else np.asarray(gain, dtype=float)
        self._time_values = np.zeros(4 * n)
        self._table = TimeTable(self._exact_time_terms, 4 * n, self.t_final, block=n)

    def _exact_time_terms(self, t: float, out: np.ndarray) -> None:
        n = self.n
        out[:n] = self.controller.torque_offset(t) if self._gain is not None else 0.0
        out[n:] = self.reference.evaluate(t).reshape(-1)

    def time_terms(self, t: float) -> np.ndarray:
        """(w(t), qd, qd', qd'') at ``t`` [s], shape (4 n,): an internal buffer.

        Parameters
        ----------
        t : float
            Time [s].
        """
        return self._table.evaluate(t, self._time_values)

    def state_into(
        self, t: float, state: np.ndarray, u: np.ndarray, state_dot: np.ndarray, terms=None
    ):
        """x(t) = (q1, q1', q2, q2'), u(t) and x'(t) from the plant (1), into the given arrays.

        Parameters
        ----------
        t : float
            Time in [0, t_final] [s].
        state, state_dot : numpy.ndarray, shape (4 n,)
            Plant state [rad, rad/s, rad, rad/s] and its derivative [rad/s, rad/s², ...].
        u : numpy.ndarray, shape (n,)
            Motor torque [N·m].
        terms : numpy.ndarray, shape (4 n,), optional
            :meth:`time_terms` at ``t`` when the caller has them already
            [N·m, rad, rad/s, rad/s²].
        """
        n = self.n
        state[:] = self._dense(t)
        if self._gain is not None:  # u = w(t) - G x
            np.dot(self._gain, state, out=u)
            np.subtract((self.time_terms(t) if terms is None else terms)[:n], u, out=u)
        else:
            self.controller.torque(
                t, state[:n], state[n : 2 * n], state[2 * n : 3 * n], state[3 * n :], u
            )
        self.robot.plant_derivative_unchecked(state, u, state_dot)

    def envelope(self, samples: int = ENVELOPE_SAMPLES) -> PlantEnvelope:
        """Peak ‖q1'(t)‖ and range of q1(t) over the run, allowances included (PlantEnvelope).

        Parameters
        ----------
        samples : int
            Evenly spaced times over [0, t_final], >= 2 [count]; the solver's steps are added.

        Returns
        -------
        PlantEnvelope
        """
        n = self.n
        grid = np.linspace(0.0, self.t_final, int(samples))
        steps = np.asarray(getattr(self._dense, "ts", ()), dtype=float)
        times = np.unique(np.concatenate([grid, steps[(steps >= 0) & (steps <= self.t_final)]]))
        spacing = float(np.max(np.diff(times)))
        states = self.states(times)
        speed = states[:, n : 2 * n]
        state, u, state_dot = np.empty(4 * n), np.empty(n), np.empty(4 * n)
        acceleration = 0.0
        for t in times:
            self.state_into(float(t), state, u, state_dot)  # q1'' of the plant (1)
            acceleration = max(acceleration, float(np.linalg.norm(state_dot[n : 2 * n])))
        peak = float(np.max(np.linalg.norm(speed, axis=1)))
        speed_allowance = acceleration * spacing  # twice max‖q1''‖ h / 2
        q1_allowance = np.max(np.abs(speed), axis=0) * spacing  # twice max|q1'| h / 2
        q1 = states[:, :n]
        return PlantEnvelope(
            peak_speed=peak,
            speed_allowance=speed_allowance,
            alpha1=peak + speed_allowance,
            q1_min=np.min(q1, axis=0) - q1_allowance,
            q1_max=np.max(q1, axis=0) + q1_allowance,
            q1_allowance=q1_allowance,
            samples=int(times.size),
            spacing=spacing,
            t_final=self.t_final,
        )

    def states(self, t: np.ndarray) -> np.ndarray:
        """Plant states at the times ``t`` (N,), shape (N, 4 n) [rad, rad/s, rad, rad/s].

        Parameters
        ----------
        t : numpy.ndarray, shape (N,)
            Times [s].
        """
        return np.ascontiguousarray(self._dense(np.asarray(t, dtype=float)).T)
