"""The model layer: the elastic-joint robot of model (1), where robots come from, and qd(t).

- :mod:`.robot`: :class:`ElasticRobot`, Pinocchio rigid links plus joint stiffness K and rotor
  inertia B3;
- :mod:`.urdf_loading` and :mod:`.elastic_params`: URDF files and elastic-parameter files;
- :mod:`.registry`: robots by name (bundled models, example-robot-data) or by URDF path
  (also reachable as ``flexobs.models``);
- :mod:`.reference`: reference trajectories qd(t), which observers and controllers both use.
"""

from . import registry
from .reference import (
    CallableReference,
    ConstantReference,
    Reference,
    SampledReference,
    SigmoidReference,
)
from .robot import ElasticRobot

__all__ = [
    "CallableReference",
    "ConstantReference",
    "ElasticRobot",
    "Reference",
    "SampledReference",
    "SigmoidReference",
    "registry",
]
