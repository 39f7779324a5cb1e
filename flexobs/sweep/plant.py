"""One plant run shared by every observer run of a sweep.

With the controller fed the true state, the plant (1) and its controller do not depend on the
observer: they are integrated once, with a dense output, and every observer run reads the
plant's state x(t), its derivative and the input u(t) from it.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import SimulationError

__all__ = ["PlantRun", "PLANT_RTOL", "PLANT_ATOL"]

#: Tolerances of the shared plant run: well below the observer runs' (1e-8, 1e-10), so the
#: plant's integration error is not what an observer run measures.
PLANT_RTOL = 1e-11
PLANT_ATOL = 1e-13


class PlantRun:
    """The plant and its true-state controller from ``x0``, integrated once over [0, t_final].

    Parameters
    ----------
    robot : ElasticRobot
        The plant of model (1).
    controller : Controller
        Fed the true state (q1, q1', q2, q2').
    x0 : array_like, shape (4 n,)
        Initial plant state (q1, q1', q2, q2') [rad, rad/s, rad, rad/s].
    t_final : float
        End time [s].

    Attributes
    ----------
    evaluations : int
        Right-hand-side evaluations of the plant run.
    """

    def __init__(self, robot, controller, x0, t_final: float) -> None:
        self.robot = robot
        self.controller = controller
        self.n = n = robot.nv
        self.t_final = float(t_final)
        self._u = np.zeros(n)

        def plant(t, s):
            controller.torque(t, s[:n], s[n : 2 * n], s[2 * n : 3 * n], s[3 * n :], self._u)
            return robot.plant_derivative_unchecked(s, self._u, np.empty(4 * n))

        solution = solve_ivp(
            plant,
            (0.0, self.t_final),
            np.asarray(x0, dtype=float).reshape(-1),
            method="DOP853",
            rtol=PLANT_RTOL,
            atol=PLANT_ATOL,
            dense_output=True,
        )
        if solution.status != 0 or not np.all(np.isfinite(solution.y)):
            raise SimulationError(f"the plant run of {robot.name!r} failed: {solution.message}")
        self._dense = solution.sol
        self.evaluations = int(solution.nfev)

    def state_into(self, t: float, state: np.ndarray, u: np.ndarray, state_dot: np.ndarray):
        """x(t) = (q1, q1', q2, q2'), u(t) and x'(t) from the plant (1), into the given arrays.

        Parameters
        ----------
        t : float
            Time in [0, t_final] [s].
        state, state_dot : numpy.ndarray, shape (4 n,)
            Plant state [rad, rad/s, rad, rad/s] and its derivative [rad/s, rad/s², ...].
        u : numpy.ndarray, shape (n,)
            Motor torque [N·m].
        """
        n = self.n
        state[:] = self._dense(t)
        self.controller.torque(
            t, state[:n], state[n : 2 * n], state[2 * n : 3 * n], state[3 * n :], u
        )
        self.robot.plant_derivative_unchecked(state, u, state_dot)

    def states(self, t: np.ndarray) -> np.ndarray:
        """Plant states at the times ``t`` (N,), shape (N, 4 n)."""
        return np.ascontiguousarray(self._dense(np.asarray(t, dtype=float)).T)
