"""The result resampled at the animation's frame times, the estimate's errors magnified."""

from __future__ import annotations

import math

import numpy as np

from ..errors import ResultFileError
from ..io.results import SimulationResult


def _finite_samples(result: SimulationResult) -> int:
    """Number of leading samples without NaN or inf (a diverged run ends early)."""
    count = len(result.t)
    columns = [
        result.t.reshape(count, 1),
        result.x.reshape(count, -1),
        result.x_hat.reshape(count, -1),
        result.reference[:, :2].reshape(count, -1),
    ]
    bad = np.flatnonzero(~np.isfinite(np.hstack(columns)).all(axis=1))
    if bad.size:
        count = int(bad[0])
    if count == 0:
        raise ResultFileError(f"the result for robot {result.robot_name!r} has no finite samples")
    if np.any(np.diff(result.t[:count]) <= 0):
        raise ResultFileError("the result's sample times are not strictly increasing")
    return count


def _frame_numbers(duration: float, speed: float, fps: float) -> np.ndarray:
    """Frame numbers covering ``duration`` [s] of simulated time, the last exactly at its end."""
    last = duration / speed * fps
    frames = np.arange(math.floor(last + 1e-9) + 1, dtype=float)
    if last - frames[-1] > 1e-6:
        frames = np.append(frames, last)
    return frames


class _Trajectory:
    """True and estimated joint quantities interpolated at given times, each shape (F, n).

    The estimate is drawn with its errors magnified by ``error_gain``: q1 + error_gain (x̂1 + qd
    - q1), and likewise for the link velocity and the motor angle.
    """

    def __init__(
        self, result: SimulationResult, samples: int, times: np.ndarray, error_gain: float
    ) -> None:
        t = result.t[:samples]

        def at(array: np.ndarray) -> np.ndarray:
            array = array[:samples]
            return np.column_stack(
                [np.interp(times, t, array[:, k]) for k in range(array.shape[1])]
            )

        self.q1 = at(result.q1)
        self.q1_dot = at(result.q1_dot)
        self.q2 = at(result.q2)
        self.q1_hat = self.q1 + error_gain * (at(result.q1_hat) - self.q1)
        self.q1_dot_hat = self.q1_dot + error_gain * (at(result.q1_dot_hat) - self.q1_dot)
        self.q2_hat = self.q2 + error_gain * (at(result.q2_hat) - self.q2)

    def of(self, estimate: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Link angles, link velocities and motor angles, true or estimated."""
        if estimate:
            return self.q1_hat, self.q1_dot_hat, self.q2_hat
        return self.q1, self.q1_dot, self.q2
