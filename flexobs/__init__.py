"""flexobs: nonlinear velocity observers for robots with elastic joints.

The package implements the semiglobal observer of "A nonlinear observer for flexible joint
robots" on Pinocchio models of the rigid links. It is grouped by concept, and data flows one way
(each subpackage imports only those before it):

    flexobs.model        ElasticRobot, URDF and elastic-parameter files, the robot registry
                         (also flexobs.models), references qd(t)
    flexobs.io           SimulationResult files, logs (CSV, ROS 2 bags), estimate CSVs
    flexobs.sensors      encoder quantization, noise, delay; the sensor TOML
    flexobs.estimators   observer (10), its gains (17), its sampled form, the baselines
                         (finite differences, high-gain observer, EKF), estimation of logs
    flexobs.simulation   controllers, the closed loop, simulate, the integrator choice, and
                         sampled-data runs recorded through sensors
    flexobs.theory       Theorem 1 in numbers: robot bounds B1m, B1M, C1M, the paper's and a
                         sharp certificate, the Lyapunov monitor V0(t)
    flexobs.sweep        the measured region of attraction: many observer runs against one
                         plant run, on local processes or a Dask cluster
    flexobs.viewer       meshcat replay
    flexobs.paper        the paper's examples (also flexobs.examples), reproduction, figures
    flexobs.compare      every estimator on the same sampled logs of both examples
    flexobs.cli          the flexobs command

The public API is at the top level (``flexobs.Observer``, ``flexobs.simulate``, ...).
"""

import sys

from . import estimators, io, model, paper, sensors, simulation, sweep, theory
from ._version import __version__ as __version__
from .compare import Comparison, run_comparison
from .errors import (
    ArgumentError,
    ArgumentTypeError,
    EstimationError,
    FlexobsError,
    GainError,
    LogError,
    MeshNotFoundError,
    ModelError,
    ParameterError,
    ReplayError,
    ReplayOutputError,
    ResultFileError,
    SampleError,
    SensorError,
    ShapeError,
    SimulationError,
    URDFError,
)
from .estimate_figures import plot_estimates
from .estimators import (
    ESTIMATORS,
    Estimate,
    ExtendedKalmanFilter,
    FiniteDifference,
    HighGainObserver,
    StreamingEstimator,
    StreamingObserver,
    design_gains,
    estimate_log,
    make_estimator,
    max_sample_period,
    predict_error,
)
from .estimators.gains import ObserverGains, ObserverMatrices
from .estimators.observer import Observer
from .io.logs import read_estimates, read_log, write_log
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
from .sensors import JointSensors, Sensors
from .simulation.closed_loop import ClosedLoop, simulate
from .simulation.controller import (
    Controller,
    FeedforwardController,
    TrackingController,
    ZeroController,
)
from .simulation.sampled import SensorRun, record
from .sweep import (
    K1Summary,
    SweepPlan,
    SweepResult,
    SweepWarning,
    plot_sweep,
    read_sweep,
    run_sweep,
)
from .theory import Certificate, LyapunovTrace, RobotBounds, certify, lyapunov_trace, robot_bounds
from .theory.figures import plot_lyapunov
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


def __getattr__(name: str):
    """``flexobs.write_bag`` on first use, so that ``rosbags`` loads only when bags are used."""
    if name == "write_bag":
        from .io.rosbag import write_bag

        return write_bag
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


from . import cli  # noqa: E402 - the command line, last: it uses everything above

__all__ = [
    "ArgumentError",
    "ArgumentTypeError",
    "CallableReference",
    "Certificate",
    "ClosedLoop",
    "Comparison",
    "ConstantReference",
    "Controller",
    "ESTIMATORS",
    "ElasticRobot",
    "Estimate",
    "EstimationError",
    "ExtendedKalmanFilter",
    "FeedforwardController",
    "FiniteDifference",
    "FlexobsError",
    "GainError",
    "HighGainObserver",
    "JointSensors",
    "K1Summary",
    "LogError",
    "LyapunovTrace",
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
    "RobotBounds",
    "SampleError",
    "SampledReference",
    "SensorError",
    "SensorRun",
    "Sensors",
    "ShapeError",
    "SigmoidReference",
    "SimulationError",
    "SimulationResult",
    "StreamingEstimator",
    "StreamingObserver",
    "SweepPlan",
    "SweepResult",
    "SweepWarning",
    "TrackingController",
    "URDFError",
    "ZeroController",
    "build_scene",
    "certify",
    "cli",
    "design_gains",
    "estimate_log",
    "estimators",
    "examples",
    "io",
    "load_result",
    "lyapunov_trace",
    "make_estimator",
    "max_sample_period",
    "model",
    "models",
    "paper",
    "plot_estimates",
    "plot_lyapunov",
    "plot_sweep",
    "predict_error",
    "read_estimates",
    "read_log",
    "read_sweep",
    "record",
    "replay",
    "robot_bounds",
    "run_comparison",
    "run_sweep",
    "sensors",
    "simulate",
    "simulation",
    "sweep",
    "theory",
    "write_bag",
    "write_log",
]
