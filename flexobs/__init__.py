"""flexobs: nonlinear velocity observers for robots with elastic joints.

The package implements the semiglobal observer of "A nonlinear observer for flexible joint
robots" on Pinocchio models of the rigid links. Data flows one way:

    models (ElasticRobot) -> Observer, controllers -> simulate -> SimulationResult -> plots,
    replay (flexobs.viewer), CLI
"""

import sys

from . import estimators, io, model, paper, simulation
from .errors import (
    ArgumentError,
    ArgumentTypeError,
    FlexobsError,
    GainError,
    MeshNotFoundError,
    ModelError,
    ParameterError,
    ReplayError,
    ReplayOutputError,
    ResultFileError,
    ShapeError,
    SimulationError,
    URDFError,
)
from .estimators.gains import ObserverGains, ObserverMatrices
from .estimators.observer import Observer
from .io.results import SimulationResult, load_result
from .model import registry as models
from .model.reference import (
    CallableReference,
    ConstantReference,
    Reference,
    SampledReference,
    SigmoidReference,
)
from .model.robot import ElasticRobot
from .paper import examples
from .simulation.closed_loop import ClosedLoop, simulate
from .simulation.controller import (
    Controller,
    FeedforwardController,
    TrackingController,
    ZeroController,
)
from .viewer import ReplayScene, build_scene, replay

# The 0.1 module paths of the public API keep working: ``import flexobs.models`` and
# ``from flexobs.examples import example1`` find these modules at their new places.
sys.modules[__name__ + ".models"] = models
sys.modules[__name__ + ".examples"] = examples

__version__ = "0.2.0.dev0"

__all__ = [
    "ArgumentError",
    "ArgumentTypeError",
    "CallableReference",
    "ClosedLoop",
    "ConstantReference",
    "Controller",
    "ElasticRobot",
    "FeedforwardController",
    "FlexobsError",
    "GainError",
    "MeshNotFoundError",
    "ModelError",
    "Observer",
    "ObserverGains",
    "ObserverMatrices",
    "ParameterError",
    "Reference",
    "ReplayError",
    "ReplayOutputError",
    "ReplayScene",
    "ResultFileError",
    "SampledReference",
    "ShapeError",
    "SigmoidReference",
    "SimulationError",
    "SimulationResult",
    "TrackingController",
    "URDFError",
    "ZeroController",
    "build_scene",
    "estimators",
    "examples",
    "io",
    "load_result",
    "model",
    "models",
    "paper",
    "replay",
    "simulate",
    "simulation",
]
