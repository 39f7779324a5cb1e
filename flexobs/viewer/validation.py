"""Checks of a replay's inputs: the options, and that the result belongs to the robot."""

from __future__ import annotations

import math

from ..errors import ReplayError, ResultFileError
from ..io.results import SimulationResult
from ..model.robot import ElasticRobot


def _check_options(
    *, speed, fps, opacity, geometry, velocity_scale, deflection_gain, error_gain, colors
) -> None:
    """Raise ReplayError naming the first option of :func:`build_scene` out of range."""
    for name, value in (("speed", speed), ("fps", fps)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ReplayError(f"{name} must be a positive number, got {value!r}")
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
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ReplayError(f"{name} must be a positive number, got {value!r}")
    true_color, ghost_color = colors
    if true_color == ghost_color:
        raise ReplayError(f"ghost_color must differ from true_color, both are {true_color:#08x}")


def _check_result(result: SimulationResult, robot: ElasticRobot) -> None:
    """Raise ResultFileError unless ``result`` was computed for ``robot``, with its shapes.

    A ``robot`` that is not an ElasticRobot is a ReplayError.
    """
    if not isinstance(result, SimulationResult):
        raise ResultFileError(f"expected a SimulationResult, got {type(result).__name__}")
    if not isinstance(robot, ElasticRobot):
        raise ReplayError(f"robot must be an ElasticRobot, got {type(robot).__name__}")
    if result.robot_fingerprint != robot.fingerprint():
        raise ResultFileError(
            f"the result was computed for robot {result.robot_name!r} (fingerprint "
            f"{result.robot_fingerprint}), not for robot {robot.name!r} (fingerprint "
            f"{robot.fingerprint()}); give the robot it was computed for"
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
