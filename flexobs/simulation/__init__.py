"""Closed-loop simulation: the robot of model (1), a controller, and an observer alongside.

- :mod:`.controller`: the controllers that drive the robot along qd(t);
- :mod:`.closed_loop`: :class:`ClosedLoop`, the joint right-hand side, and :func:`simulate`;
- :mod:`.integrator`: the ``method="auto"`` rule, with the measurements behind it;
- :mod:`.time_terms`: checked Chebyshev tables of the loop's time-only inputs;
- :mod:`.sampled`: a sampled-data run (torque held between samples) recorded through a sensor
  model, written as a log.
"""

from .closed_loop import FEEDBACK_SOURCES, ClosedLoop, simulate
from .controller import Controller, FeedforwardController, TrackingController, ZeroController
from .integrator import METHODS, choose_method
from .sampled import SensorRun, record
from .time_terms import TimeTable

__all__ = [
    "FEEDBACK_SOURCES",
    "METHODS",
    "ClosedLoop",
    "Controller",
    "FeedforwardController",
    "SensorRun",
    "TimeTable",
    "TrackingController",
    "ZeroController",
    "choose_method",
    "record",
    "simulate",
]
