"""Files: simulation results (``.npz`` and CSV); later, logs of sampled measurements.

This layer sits below the estimators and the simulation, so that everything that reads a
result (plots, the viewer, a Lyapunov monitor) needs nothing above it.
"""

from .results import SimulationResult, load_result

__all__ = ["SimulationResult", "load_result"]
