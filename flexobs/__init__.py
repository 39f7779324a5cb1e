"""flexobs: nonlinear velocity observers for robots with elastic joints.

The package implements the semiglobal observer of "A nonlinear observer for flexible joint
robots" on Pinocchio models of the rigid links. It is grouped by concept, and data flows one way
(each subpackage imports only those before it):

    flexobs.model        ElasticRobot, URDF and elastic-parameter files, the robot registry
                         (also flexobs.models), references qd(t)
    flexobs.io           SimulationResult files
    flexobs.estimators   observer (10), its gains (17), a literal baseline
    flexobs.simulation   controllers, the closed loop, simulate, the integrator choice
    flexobs.viewer       meshcat replay
    flexobs.paper        the paper's examples (also flexobs.examples), reproduction, figures
    flexobs.cli          the ``flexobs`` command

The public API is at the top level (``flexobs.Observer``, ``flexobs.simulate``, ...).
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

# The 0.1 module paths keep working: ``import flexobs.models``, ``from flexobs.observer import
# Observer`` or ``from flexobs.plots import plot_w_squared`` find the modules at their new places.
# (``flexobs.simulation`` is now the subpackage, which exports what the 0.1 module did.)
_MOVED_MODULES = {
    "models": models,
    "examples": examples,
    "robot": model.robot,
    "urdf_loading": model.urdf_loading,
    "elastic_params": model.elastic_params,
    "reference": model.reference,
    "results": io.results,
    "gains": estimators.gains,
    "observer": estimators.observer,
    "literal": estimators.literal,
    "controller": simulation.controller,
    "reproduce": paper.reproduce,
    "summary": paper.summary,
    "plots": paper.figures,
}
for _name, _module in _MOVED_MODULES.items():
    sys.modules[f"{__name__}.{_name}"] = _module
    globals().setdefault(_name, _module)  # so that ``import flexobs.plots`` binds flexobs.plots
del _name, _module

from . import cli  # noqa: E402 - the command line, last: it uses everything above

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
    "cli",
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
