"""The exceptions of flexobs.

Every error the toolkit raises on bad input derives from :class:`FlexobsError`, and also from the
builtin exception it resembles, so ``except ValueError`` keeps working for callers that do not know
flexobs.
"""

from __future__ import annotations

__all__ = [
    "FlexobsError",
    "ModelError",
    "URDFError",
    "ArgumentError",
    "ArgumentTypeError",
    "ParameterError",
    "ShapeError",
    "GainError",
    "SimulationError",
    "ResultFileError",
    "ReplayError",
    "MeshNotFoundError",
    "ReplayOutputError",
    "SampleError",
    "EstimationError",
    "SensorError",
    "LogError",
]


class FlexobsError(Exception):
    """Root of all flexobs errors."""


class ArgumentError(FlexobsError, ValueError):
    """An argument's value is out of range, not finite, unknown or inconsistent with the rest.

    The message names the argument, the value given and what was expected.
    """


class ArgumentTypeError(FlexobsError, TypeError):
    """An argument is of the wrong type (a string where a number is needed, not a robot...)."""


class ShapeError(ArgumentError):
    """An array argument has the wrong shape, or a size that does not match the robot's."""


class URDFError(FlexobsError, ValueError):
    """A URDF file is missing, unreadable or describes something flexobs cannot model."""


class ModelError(FlexobsError, ValueError):
    """A robot model has joints flexobs does not support (floating base, multi-DOF joints)."""


class ParameterError(ArgumentError):
    """An elastic parameter (stiffness, rotor inertia) is missing, unknown or out of range."""


class GainError(ArgumentError):
    """Observer gains violate the design conditions of the paper."""


class SimulationError(FlexobsError, RuntimeError):
    """A simulation failed (diverged, or the integrator gave up).

    Parameters
    ----------
    message : str
        What went wrong.
    result : SimulationResult or None
        What was computed until the run stopped.

    Attributes
    ----------
    result : SimulationResult or None
        What was computed until the run stopped.
    """

    def __init__(self, message: str, result=None) -> None:
        super().__init__(message)
        self.result = result


class ResultFileError(FlexobsError, OSError):
    """A saved result file is missing, corrupt, or belongs to another robot."""


class ReplayError(ArgumentError):
    """A replay option is out of range or of the wrong type.

    For instance the speed, frame rate, opacity, colours, geometry kind, time shown, number of
    frames, or a robot that is not an :class:`flexobs.ElasticRobot`.
    """


class MeshNotFoundError(URDFError, FileNotFoundError):
    """A mesh file named by a URDF's geometry cannot be found in its package folders."""


class ReplayOutputError(FlexobsError, OSError):
    """The replay page cannot be written, or meshcat's server cannot be started."""


class SampleError(ArgumentError):
    """A streamed sample is rejected: wrong shape, a non-finite value, or a time not after the
    previous sample's. The estimator's state is left exactly as it was."""


class EstimationError(FlexobsError, RuntimeError):
    """An estimator's state became non-finite (it diverged); the offending sample is not kept."""


class SensorError(ArgumentError):
    """A sensor description (counts, gear ratio, noise, sample rate, delay) is invalid."""


class LogError(FlexobsError, ValueError):
    """A log (CSV or ROS 2 bag) cannot be read: missing, cut short, malformed, or for other joints.

    The message names the file, the line or message, and the column at fault.
    """
