"""Files: simulation results (``.npz``), logs of sampled measurements (CSV, ROS 2 bags), and
estimate CSVs.

This layer sits below the estimators and the simulation, so that everything that reads a
result or a log (plots, the viewer, the estimators run over a log) needs nothing above it.
"""

from .logs import (
    DEFAULT_LINK_TOPIC,
    DEFAULT_MOTOR_TOPIC,
    DegreesWarning,
    EstimateWriter,
    LogChunk,
    open_log,
    read_estimates,
    read_log,
    write_log,
)
from .results import SimulationResult, load_result

__all__ = [
    "DEFAULT_LINK_TOPIC",
    "DEFAULT_MOTOR_TOPIC",
    "DegreesWarning",
    "EstimateWriter",
    "LogChunk",
    "SimulationResult",
    "load_result",
    "open_log",
    "read_estimates",
    "read_log",
    "write_bag",
    "write_log",
]


def __getattr__(name: str):
    """``write_bag`` on first use: the ``rosbags`` library loads only when bags are used."""
    if name == "write_bag":
        from .rosbag import write_bag

        return write_bag
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
