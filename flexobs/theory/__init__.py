"""Theorem 1 in numbers: robot bounds, certificates and the Lyapunov monitor.

- :func:`robot_bounds`: B1m, B1M of (3) and C1M of (4) over the joint range
  (:mod:`.bounds`);
- :func:`certify`: what Theorem 1 guarantees for a robot and gains, by the paper's bound (21)
  or by a sharper condition from the same V0 (:mod:`.certificate`);
- :func:`lyapunov_trace`: V0 of (13), V0' of (18) and the bound (24) along a simulation
  (:mod:`.lyapunov`); :func:`flexobs.theory.figures.plot_lyapunov` draws it.
"""

from .bounds import BoundEstimate, RobotBounds, robot_bounds
from .certificate import BOUNDS, Certificate, certify
from .lyapunov import LyapunovTrace, lyapunov_trace

__all__ = [
    "BOUNDS",
    "BoundEstimate",
    "Certificate",
    "LyapunovTrace",
    "RobotBounds",
    "certify",
    "lyapunov_trace",
    "robot_bounds",
]
