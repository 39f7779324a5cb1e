"""The inputs of a replay: its options and its result checked, and the result resampled at the
animation's frame times, the estimate's errors magnified."""

from __future__ import annotations

import math

import numpy as np

from .._validate import as_number
from ..errors import ReplayError, ResultFileError
from ..io.results import SimulationResult
from ..model.robot import ElasticRobot

__all__ = ["check_options", "check_result", "finite_samples", "frame_numbers", "Trajectory"]


# ------------------------------------------------------------------------ checks of the inputs
def check_options(
    *,
    speed,
    fps,
    opacity,
    geometry,
    velocity_scale,
    deflection_gain,
    error_gain,
    colors,
    max_triangles,
) -> None:
    """Raise ReplayError naming the first option of :func:`flexobs.build_scene` out of range.

    Parameters
    ----------
    speed : float
        Playback speed [-], > 0.
    fps : float
        Animation frames per second [1/s], in (0, 240].
    opacity : float
        Opacity of the ghost [-], in (0, 1).
    geometry : str
        "visual" or "collision".
    velocity_scale : float or None
        Bar length per unit velocity [m per rad/s], > 0.
    deflection_gain, error_gain : float or None
        Magnifications [-], > 0.
    colors : tuple of int
        Colours of the true robot and of the ghost, which must differ [0xRRGGBB].
    max_triangles : int or None
        Triangle budget per mesh [count], at least 4.
    """
    for name, value in (("speed", speed), ("fps", fps)):
        as_number(value, name, positive=True, error=ReplayError)
    if fps > 240:
        raise ReplayError(f"fps must be at most 240, got {fps!r}")
    if not 0.0 < opacity < 1.0:
        raise ReplayError(f"ghost_opacity must be in (0, 1), got {opacity!r}")
    if geometry not in ("visual", "collision"):
        raise ReplayError(f"geometry must be 'visual' or 'collision', got {geometry!r}")
    for name, value in (
        ("velocity_scale", velocity_scale),
        ("deflection_gain", deflection_gain),
        ("error_gain", error_gain),
    ):
        if value is not None:
            as_number(value, name, positive=True, error=ReplayError)
    if max_triangles is not None and not (
        isinstance(max_triangles, (int, np.integer))
        and not isinstance(max_triangles, bool)
        and max_triangles >= 4
    ):
        raise ReplayError(
            f"max_triangles must be an integer of at least 4 or None, got {max_triangles!r}"
        )
    true_color, ghost_color = colors
    if true_color == ghost_color:
        raise ReplayError(f"ghost_color must differ from true_color, both are {true_color:#08x}")


def check_result(result: SimulationResult, robot: ElasticRobot) -> None:
    """Raise ResultFileError unless ``result`` was computed for ``robot``, with its shapes.

    A ``robot`` that is not an ElasticRobot is a ReplayError.

    Parameters
    ----------
    result : SimulationResult
        The simulation.
    robot : ElasticRobot
        The robot to draw it on.
    """
    if not isinstance(result, SimulationResult):
        raise ResultFileError(f"expected a SimulationResult, got {type(result).__name__}")
    if not isinstance(robot, ElasticRobot):
        raise ReplayError(f"robot must be an ElasticRobot, got {type(robot).__name__}")
    if result.robot_fingerprint != robot.fingerprint():
        differences = robot.differences(result.robot, label="the result") or [
            f"fingerprint {robot.fingerprint()} for this robot, {result.robot_fingerprint} in "
            "the result"
        ]
        raise ResultFileError(
            f"the result was computed for robot {result.robot_name!r}, not for robot "
            f"{robot.name!r}: {'; '.join(differences)}; give the robot it was computed for "
            "(or none, to rebuild it from the result)"
        )
    shape = (4, robot.nv)
    if result.x.shape[1:] != shape or result.x_hat.shape[1:] != shape:
        raise ResultFileError(
            f"result arrays have shapes x {result.x.shape}, x_hat {result.x_hat.shape}; "
            f"expected (N, 4, {robot.nv}) for robot {robot.name!r}"
        )
    if result.reference.shape[1:] != (3, robot.nv):
        raise ResultFileError(
            f"result reference has shape {result.reference.shape}, expected (N, 3, {robot.nv})"
        )


# --------------------------------------------------------------- the result at the frame times
def finite_samples(result: SimulationResult) -> int:
    """Number of leading samples without NaN or inf (a diverged run ends early).

    Parameters
    ----------
    result : SimulationResult
        The simulation.
    """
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


def frame_numbers(duration: float, speed: float, fps: float) -> np.ndarray:
    """Frame numbers covering ``duration`` [s] of simulated time, the last exactly at its end.

    Parameters
    ----------
    duration : float
        Simulated time to cover [s].
    speed : float
        Playback speed [-].
    fps : float
        Animation frames per second of playback [1/s].
    """
    last = duration / speed * fps
    frames = np.arange(math.floor(last + 1e-9) + 1, dtype=float)
    if last - frames[-1] > 1e-6:
        frames = np.append(frames, last)
    return frames


class Trajectory:
    """True and estimated joint quantities interpolated at given times, each shape (F, n).

    The estimate is drawn with its errors magnified by ``error_gain``: q1 + error_gain (x̂1 + qd
    - q1), and likewise for the link velocity and the motor angle.

    Parameters
    ----------
    result : SimulationResult
        The simulation.
    samples : int
        Leading samples of ``result`` used (those that are finite) [count].
    times : numpy.ndarray, shape (F,)
        Times to interpolate at [s].
    error_gain : float
        Magnification of the estimation errors [-].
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
        """Link angles, link velocities and motor angles, true or estimated.

        Parameters
        ----------
        estimate : bool
            The estimate (magnified by ``error_gain``) rather than the true values.
        """
        if estimate:
            return self.q1_hat, self.q1_dot_hat, self.q2_hat
        return self.q1, self.q1_dot, self.q2
