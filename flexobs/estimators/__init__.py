"""State estimators for elastic-joint robots.

- :mod:`.gains`: the free design choices of observer (10) and the matrices conditions (17)
  derive from them;
- :mod:`.observer`: observer (10) of the paper, as a right-hand side that any integrator (an ODE
  solver, a sampled-data update, a pass over a log) can use;
- :mod:`.literal`: the same observer written term by term, the benchmark baseline and an
  independent check;
- :mod:`.streaming`: the interface every estimator shares (``reset`` once, ``update`` per
  sample);
- :mod:`.discrete`: observer (10) on sampled measurements, and its largest stable period;
- :mod:`.baselines`: finite differences with a low-pass filter, a linear high-gain observer;
- :mod:`.ekf`: an extended Kalman filter on the elastic-joint model;
- :mod:`.catalogue`: every estimator by name, gain presets and defaults per robot;
- :mod:`.offline`: an estimator over a recorded log, in bounded memory;
- :mod:`.noise`: the steady-state error that given sensors cause in the sampled observer;
- :mod:`.design`: observer gains designed for given sensors.
"""

from .baselines import FiniteDifference, HighGainObserver
from .catalogue import ESTIMATORS, GAIN_PRESETS, default_gains, make_estimator
from .design import GainDesign, design_gains
from .discrete import SamplePeriodWarning, StreamingObserver, max_sample_period
from .ekf import ExtendedKalmanFilter
from .gains import EXAMPLE2_CASES, ObserverGains, ObserverMatrices
from .literal import LiteralObserver
from .noise import NoisePrediction, predict_error
from .observer import Observer
from .offline import EstimationRun, estimate_log
from .streaming import Estimate, StreamingEstimator

__all__ = [
    "ESTIMATORS",
    "EXAMPLE2_CASES",
    "GAIN_PRESETS",
    "Estimate",
    "GainDesign",
    "ExtendedKalmanFilter",
    "EstimationRun",
    "FiniteDifference",
    "HighGainObserver",
    "LiteralObserver",
    "NoisePrediction",
    "Observer",
    "ObserverGains",
    "ObserverMatrices",
    "SamplePeriodWarning",
    "StreamingEstimator",
    "StreamingObserver",
    "default_gains",
    "design_gains",
    "estimate_log",
    "make_estimator",
    "max_sample_period",
    "predict_error",
]
