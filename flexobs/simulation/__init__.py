"""Closed-loop simulation: the robot of model (1), a controller, and an observer alongside.

- :mod:`.controller`: the controllers that drive the robot along qd(t);
- :mod:`.closed_loop`: :class:`ClosedLoop`, the joint right-hand side, and :func:`simulate`.
"""

from .closed_loop import FEEDBACK_SOURCES, ClosedLoop, simulate
from .controller import Controller, FeedforwardController, TrackingController, ZeroController

__all__ = [
    "FEEDBACK_SOURCES",
    "ClosedLoop",
    "Controller",
    "FeedforwardController",
    "TrackingController",
    "ZeroController",
    "simulate",
]
