"""Every estimator on the same logs of the paper's two examples: errors, tuning and cost.

:func:`run_comparison` answers the question a reviewer asks first: is the paper's observer
better than differentiating the encoders, or than a Kalman filter, on the readings a real
controller gets? It records each case as a sampled-data run at 1 kHz, reads it through several
sensor settings, runs every estimator on the same readings and reports the link- and
motor-velocity errors and the cost per sample.

Cases
-----
``"pendulum"``
    Example 1 (:func:`flexobs.paper.examples.example1_setup` with P1 = 1): the elastic
    pendulum tracking qd = tanh(t/2) under its :class:`flexobs.TrackingController`. It has no
    gearbox data; its motor encoder is given a gear ratio of ``PENDULUM_GEAR_RATIO`` = 50.
``"puma560"``
    Example 2, case 1 (:func:`flexobs.paper.examples.example2_setup`): the PUMA 560 tracking
    qd = (0, tanh(t/2), tanh(t/2), 0, 0, 0), with the gear ratios of the bundled
    ``puma560.sensors.toml`` (Armstrong, Khatib & Burdick 1986).

Each case starts at rest at q = 0 and is recorded with :func:`flexobs.simulation.sampled.record`
(the controller sees the true state at each sample, its torque is held until the next). The
controller never sees the sensors, so the trajectory does not depend on them: each plant is
integrated once and its true states are read through every sensor setting with
:meth:`flexobs.sensors.Sensors.measure`, exactly what ``record`` does with those sensors.

Sensor settings (:data:`SETTINGS`, :func:`sensor_settings`), all at 1 kHz
-------------------------------------------------------------------------
``"ideal"``
    Exact readings of q1 and q2, no delay.
``"quantized"``
    2^14 counts per link revolution; 2^17 counts per motor-shaft revolution, the motor turning
    the case's gear ratio times per revolution of q2 (one count is 2π / (2^17 G) rad of q2).
``"noisy"``
    Quantized, plus Gaussian noise of ``LINK_NOISE`` = 1e-4 rad on y1,
    ``MOTOR_NOISE`` = 1e-5 rad on y2 (link side), and on the logged torque
    ``TORQUE_NOISE_FRACTION`` = 0.1 % of each joint's peak |u| in the evaluation run.
``"delayed"``
    Quantized, positions one sample late (the torque is not delayed).
``"model-error"``
    Quantized sensors on a plant that is not the estimators' model: the plant's K and B3 are
    :data:`MODEL_ERROR` ``stiffness`` = +10 % and ``rotor_inertia`` = +10 % larger, and the
    mass, first moment and rotational inertia of every link body ``link_inertia`` = -10 %
    (:func:`perturbed_robot`). The estimators and the controller keep the nominal model.

Estimators (:data:`flexobs.estimators.catalogue.ESTIMATORS`)
-------------------------------------------------------------
``observer``: observer (10) with the robot's default gains (Example 1 with P1 = 1, Example 2
case 1; :func:`flexobs.estimators.catalogue.default_gains`), never tuned here, given the
case's reference qd(t). ``observer-designed``: the same observer with gains designed for the
setting's sensors by :func:`flexobs.estimators.design.design_gains` (from the model and the
sensor description only, no run; not run on exact readings, where there is nothing to design
against), for the exponential step (:data:`flexobs.estimators.catalogue.AUTO_METHOD`) and run
with it. ``finite-difference``, ``high-gain``, ``ekf``: the baselines of
:mod:`flexobs.estimators.baselines` and :mod:`flexobs.estimators.ekf`. Every estimator starts
from the first measurement (positions measured, velocities zero); the errors are measured after
the first ``skip`` = 0.5 s.

Honest tuning
-------------
Each baseline's parameters are chosen by a grid search (:data:`DEFAULT_GRIDS`,
:func:`tune_estimator`) minimising the link- plus motor-velocity RMS error on a TUNING run: the
same case with the reference amplitude scaled by ``TUNING_AMPLITUDE`` = 0.8 and the sensor
noise drawn with seed ``seed + 1``; the chosen values are then evaluated on the evaluation run
(amplitude 1, seed ``seed``), which the search never sees. Finite differences: the cutoff of the
link and of the motor low-pass [Hz] (no filter is a grid point). High-gain observer: the link
and motor bandwidths [rad/s]. The link and motor channels of these two are independent, so the
best cutoff (bandwidth) of each channel, found on one 1-D grid, is the minimum of the sum over
the whole 2-D grid. EKF: the measurement noise is the sensors' equivalent noise,
sqrt(step² / 12 + noise²) per encoder (floored at ``EKF_NOISE_FLOOR`` for exact readings);
the process noise is searched on a 2-D grid of spectral densities [(rad/s²)²·s] on the link
accelerations (``acceleration_noise``) and on the motor accelerations (``torque_noise`` =
that density times B3²). A chosen value at the edge of its grid is marked "(grid edge)" in
the table: the best may lie beyond. ``tune=False`` keeps each estimator's defaults (the EKF's
noise still from the sensors).

Metrics
-------
Per (case, setting, estimator), after ``skip``: RMS over joints and samples and peak (max |·|)
of the link-velocity error q̂1' - q1' and of the motor-velocity error q̂2' - q2' [rad/s], and
each joint's RMS. Cost: µs per ``update`` call (median of ``timing_passes`` timed passes over
the evaluation run's samples, the first being the pass whose estimates are reported), beside
the µs of one bare ``pin.aba`` call on the same robot timed just before (median of five loops
of 2000 calls), so that ratios carry from machine to machine. Small matrices run fastest with
a single BLAS thread (``OPENBLAS_NUM_THREADS=1``); on a loaded machine a threaded BLAS can make
the EKF's matrix exponential many times slower.

Outputs (``out_dir``), each written as soon as it is produced
--------------------------------------------------------------
``<case>/<setting>/log.csv`` and ``truth.csv`` (the evaluation run's log and true states),
``tuning-log.csv`` and ``tuning-truth.csv`` (the tuning run's), ``<estimator>.csv`` (its
estimates); and, rewritten after every setting, ``comparison.md`` (the table),
``comparison.csv``, ``comparison.json`` (everything, with the tuning scores and per-joint
errors) and ``comparison.png`` (grouped bars, one panel per case, log scale).
"""

from __future__ import annotations

from ..estimators.catalogue import EKF_NOISE_FLOOR as EKF_NOISE_FLOOR
from .cases import (
    CASES,
    MODEL_ERROR,
    SETTINGS,
    ComparisonCase,
    PlantPerturbation,
    comparison_case,
    perturbed_robot,
    sensor_settings,
    through_sensors,
)

# The documented constants, importable from here as before; as before, not in __all__.
from .cases import LINK_BITS as LINK_BITS
from .cases import LINK_NOISE as LINK_NOISE
from .cases import MOTOR_BITS as MOTOR_BITS
from .cases import MOTOR_NOISE as MOTOR_NOISE
from .cases import PENDULUM_GEAR_RATIO as PENDULUM_GEAR_RATIO
from .cases import SAMPLE_RATE as SAMPLE_RATE
from .cases import TORQUE_NOISE_FRACTION as TORQUE_NOISE_FRACTION
from .cases import TUNING_AMPLITUDE as TUNING_AMPLITUDE
from .metrics import velocity_errors
from .results import Comparison, ComparisonRow
from .run import COMPARED, DESIGNED, run_comparison
from .tuning import DEFAULT_GRIDS, Tuning, estimator_options, tune_estimator

__all__ = [
    "COMPARED",
    "DESIGNED",
    "CASES",
    "SETTINGS",
    "DEFAULT_GRIDS",
    "MODEL_ERROR",
    "PlantPerturbation",
    "ComparisonCase",
    "Tuning",
    "ComparisonRow",
    "Comparison",
    "comparison_case",
    "sensor_settings",
    "perturbed_robot",
    "through_sensors",
    "velocity_errors",
    "tune_estimator",
    "estimator_options",
    "run_comparison",
]
