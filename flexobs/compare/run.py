"""The comparison's run: every estimator on every case and sensor setting."""

from __future__ import annotations

import math
import os
import platform
import statistics
import sys
import time
from numbers import Integral, Real
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import ArgumentError, ArgumentTypeError, EstimationError
from ..estimators.catalogue import ESTIMATORS, default_gains_name, make_estimator
from ..sensors import Sensors
from ..simulation.sampled import record
from ._json import _jsonable
from .cases import (
    CASES,
    MODEL_ERROR,
    SAMPLE_RATE,
    SETTINGS,
    TUNING_AMPLITUDE,
    _setting_description,
    comparison_case,
    perturbed_robot,
    sensor_settings,
    through_sensors,
)
from .metrics import _aba_microseconds, _estimate, velocity_errors
from .results import Comparison, ComparisonRow
from .tuning import (
    DEFAULT_GRIDS,
    _check_grid,
    _default_parameter,
    estimator_options,
    tune_estimator,
)

__all__ = ["run_comparison", "COMPARED", "DESIGNED"]

#: The observer with gains designed for each setting's sensors (:func:`flexobs.design_gains`).
DESIGNED = "observer-designed"
#: What the comparison can run: every estimator, and the observer with designed gains.
COMPARED = (ESTIMATORS[0], DESIGNED, *ESTIMATORS[1:])


def _check_names(values, valid: tuple, label: str) -> tuple:
    if isinstance(values, str):
        values = (values,)
    try:
        values = tuple(values)
    except TypeError:
        raise ArgumentTypeError(f"{label} must be a sequence of names, got {values!r}") from None
    unknown = [v for v in values if v not in valid]
    if unknown or not values:
        what = f"unknown {label} {', '.join(map(repr, unknown))}" if unknown else f"no {label}"
        raise ArgumentError(f"{what}; choose from {', '.join(valid)}")
    return tuple(dict.fromkeys(values))


def _positive(value, label: str, unit: str) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, Real)
        or not (math.isfinite(value) and value > 0)
    ):
        raise ArgumentError(f"{label} must be a positive finite number {unit}, got {value!r}")
    return float(value)


def _environment() -> dict:
    import scipy

    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "pinocchio": pin.__version__,
        "machine": platform.machine(),
        "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"),
    }


def run_comparison(
    cases=CASES,
    settings=None,
    duration: float = 3.0,
    skip: float = 0.5,
    out_dir=None,
    seed: int = 0,
    tune: bool = True,
    progress: bool = True,
    *,
    estimators=COMPARED,
    grids=None,
    timing_passes: int = 3,
    observer_gains=None,
) -> Comparison:
    """Run every estimator on every case and sensor setting (module docstring).

    Parameters
    ----------
    cases : sequence of str
        From :data:`flexobs.compare.CASES`.
    settings : sequence of str, optional
        From :data:`flexobs.compare.SETTINGS`; all by default.
    duration : float
        Span of each run [s].
    skip : float
        Errors count after this time [s], 0 <= skip < duration.
    out_dir : str or path-like, optional
        Folder for the logs, estimates and tables (module docstring); nothing is written
        without it.
    seed : int
        Noise seed of the evaluation runs; the tuning runs take ``seed + 1``.
    tune : bool
        Tune the baselines by grid search on the tuning runs; otherwise their defaults.
    progress : bool
        A line on stderr per case and setting.
    estimators : sequence of str
        From :data:`flexobs.estimators.catalogue.ESTIMATORS`.
    grids : dict, optional
        Tuning grids per estimator, replacing those of :data:`flexobs.compare.DEFAULT_GRIDS` it
        names.
    observer_gains : str or ObserverGains, optional
        Gains of the ``observer`` rows: a preset of :data:`flexobs.estimators.GAIN_PRESETS`
        (``"auto"``: designed for each setting's sensors, like ``observer-designed``) or
        gains; by default the robot's (:func:`flexobs.estimators.default_gains`).
    timing_passes : int
        Timed passes per estimator (>= 1) [count]: the evaluation pass and
        ``timing_passes - 1`` more over the run's first 1000 samples; the cost is their median.

    Returns
    -------
    Comparison

    Raises
    ------
    ArgumentError
        Unknown case, setting or estimator names, a duration, skip, seed, grid or number of
        passes out of range.
    """
    cases = _check_names(cases, CASES, "cases")
    settings = _check_names(SETTINGS if settings is None else settings, SETTINGS, "settings")
    estimators = _check_names(estimators, COMPARED, "estimators")
    duration = _positive(duration, "duration", "[s]")
    if isinstance(skip, bool) or not isinstance(skip, Real) or not 0 <= skip < duration:
        raise ArgumentError(f"skip must be a number of seconds in [0, duration = {duration:g}), "
                            f"got {skip!r}")  # fmt: skip
    if isinstance(seed, bool) or not isinstance(seed, Integral) or seed < 0:
        raise ArgumentError(f"seed must be a whole number >= 0, got {seed!r}")
    if not isinstance(tune, bool):
        raise ArgumentTypeError(f"tune must be True or False, got {tune!r}")
    if (
        isinstance(timing_passes, bool)
        or not isinstance(timing_passes, Integral)
        or (timing_passes < 1)
    ):
        raise ArgumentError(f"timing_passes must be a whole number >= 1, got {timing_passes!r}")
    chosen_grids = dict(DEFAULT_GRIDS)
    if grids is not None:
        if not isinstance(grids, dict):
            raise ArgumentTypeError(f"grids must be a dict estimator -> grid, got {grids!r}")
        unknown = sorted(set(grids) - set(DEFAULT_GRIDS))
        if unknown:
            raise ArgumentError(
                f"grids for {', '.join(map(repr, unknown))}: only "
                f"{', '.join(DEFAULT_GRIDS)} are tuned"
            )
        chosen_grids.update(grids)
    chosen_grids = {name: _check_grid(name, grid) for name, grid in chosen_grids.items()}
    skip = float(skip)
    seed = int(seed)
    out = None if out_dir is None else Path(out_dir)
    if out is not None:
        if out.exists() and not out.is_dir():
            raise ArgumentError(f"out_dir {str(out)!r} is a file, not a folder")
        out.mkdir(parents=True, exist_ok=True)

    comparison = Comparison(
        options={
            "duration": duration, "skip": skip, "seed": seed, "tuning_seed": seed + 1,
            "tune": tune, "tuning_amplitude": TUNING_AMPLITUDE, "sample_rate": SAMPLE_RATE,
            "estimators": list(estimators),
            "grids": {k: v for k, v in chosen_grids.items() if k in estimators} if tune else {},
            "timing_passes": timing_passes,
        },
        environment=_environment(),
    )  # fmt: skip
    for setting in settings:
        comparison.settings[setting] = {"description": _setting_description(setting),
                                        "sensors": {}}  # fmt: skip
        if setting == "model-error":
            comparison.settings[setting]["plant_error"] = MODEL_ERROR.describe()

    def say(text: str) -> None:
        if progress:
            print(f"flexobs compare: {text}", file=sys.stderr, flush=True)

    for case_name in cases:
        case = comparison_case(case_name)
        robot = case.robot
        started = time.perf_counter()
        plants = {"nominal": robot}
        if "model-error" in settings:
            plants["perturbed"] = perturbed_robot(robot, MODEL_ERROR)
        runs = {}
        ideal = Sensors.ideal(SAMPLE_RATE)
        for plant_name, plant in plants.items():
            for role, reference in (("evaluation", case.reference),
                                    ("tuning", case.tuning_reference)):  # fmt: skip
                runs[plant_name, role] = record(
                    plant, case.controller(reference), ideal, duration, case.x0,
                    reference=reference, seed=seed,
                )  # fmt: skip
        record_seconds = time.perf_counter() - started
        peak_torque = np.max(np.abs(runs["nominal", "evaluation"].u), axis=0)
        sensors_by_setting = sensor_settings(case, peak_torque)
        comparison.cases[case_name] = {
            "title": case.title,
            "robot": robot.name,
            "joints": list(robot.joint_names),
            "gains": default_gains_name(robot),
            "gear_ratios": case.gear_ratios,
            "reference_amplitude": case.reference.amplitude.tolist(),
            "tuning_reference_amplitude": case.tuning_reference.amplitude.tolist(),
            "peak_torque": peak_torque.tolist(),
            "record_seconds": record_seconds,
        }
        say(f"{case_name}: recorded {len(runs)} runs of {duration:g} s in {record_seconds:.1f} s")
        for setting in settings:
            setting_started = time.perf_counter()
            sensors = sensors_by_setting[setting]
            comparison.settings[setting]["sensors"][case_name] = sensors.describe()
            plant = "perturbed" if setting == "model-error" else "nominal"
            evaluation = through_sensors(runs[plant, "evaluation"], sensors, seed)
            tuning_run = through_sensors(runs[plant, "tuning"], sensors, seed + 1)
            folder = None
            if out is not None:
                folder = out / case_name / setting
                folder.mkdir(parents=True, exist_ok=True)
                evaluation.write_log(folder / "log.csv")
                evaluation.write_truth(folder / "truth.csv")
                tuning_run.write_log(folder / "tuning-log.csv")
                tuning_run.write_truth(folder / "tuning-truth.csv")
            ran = 0
            for name in estimators:
                if name == DESIGNED and not _has_noise(case.robot, sensors):
                    continue  # exact readings: nothing to design the gains against
                ran += 1
                row = _evaluate(name, case, sensors, evaluation, tuning_run, skip, tune,
                                chosen_grids, timing_passes, folder, out,
                                observer_gains)  # fmt: skip
                row.setting = setting
                comparison.rows.append(row)
            costs = [row.aba_us for row in comparison.rows if row.case == case_name]
            comparison.cases[case_name]["aba_us"] = float(statistics.median(costs))
            if out is not None:
                comparison.save(out)
            say(f"{case_name} / {setting}: {ran} estimators in "
                f"{time.perf_counter() - setting_started:.1f} s")  # fmt: skip
    if out is not None:
        comparison.save(out)
    return comparison


def _evaluate(name, case, sensors, evaluation, tuning_run, skip, tune, grids, passes, folder,
              out, observer_gains=None) -> ComparisonRow:  # fmt: skip
    """Tune (baselines), run, time and score one estimator on one setting."""
    robot = case.robot
    tuning = None
    if name == DESIGNED:
        return _evaluate_designed(case, sensors, evaluation, skip, passes, folder, out)
    base = estimator_options(name, robot, sensors)
    if name == "observer" and observer_gains is not None:
        if observer_gains == "auto":
            return _evaluate_designed(case, sensors, evaluation, skip, passes, folder, out,
                                      label="observer")  # fmt: skip
        options = {"gains": observer_gains}
        parameter = f"gains {observer_gains if isinstance(observer_gains, str) else 'given'}"
    elif name == "observer":
        options = {}
        parameter = _default_parameter(name, options, robot)
    elif tune:
        tuning = tune_estimator(name, robot, tuning_run, grids[name], skip=skip,
                                base_options=base)  # fmt: skip
        options, parameter = tuning.options, tuning.parameter
    else:
        options = base
        parameter = _default_parameter(name, options, robot)
    extra = {"reference": case.reference} if name == "observer" else {}
    estimator = make_estimator(name, robot, **extra, **options)
    if "gains" in options and not isinstance(options["gains"], str):
        options = {**options, "gains": options["gains"].describe()}
    return _score(name, case, estimator, evaluation, skip, passes, folder, out, parameter,
                  options, tuning)  # fmt: skip


def _has_noise(robot, sensors) -> bool:
    """Whether the sensors' readings have any error (quantization or noise)."""
    link, motor = sensors.equivalent_noise(robot.joint_names, robot.joint_types)
    return bool(np.any(link > 0) or np.any(motor > 0))


def _evaluate_designed(case, sensors, evaluation, skip, passes, folder, out,
                       label=DESIGNED) -> ComparisonRow:  # fmt: skip
    """The observer with gains designed for the setting's sensors and the nominal model.

    The design sees only the model and the sensor description (no run), so it needs no
    separate tuning run.
    """
    from ..estimators.catalogue import AUTO_METHOD
    from ..estimators.design import design_gains

    robot = case.robot
    design = design_gains(robot, sensors, method=AUTO_METHOD)
    gains = design.gains
    estimator = make_estimator("observer", robot, gains=design, reference=case.reference)
    parameter = (f"designed for the sensors: k1 {gains.k1:.3g}, k2 {gains.k2:.3g}, "
                 f"rate {design.rate:.3g} 1/s, {design.method} step")  # fmt: skip
    options = {"gains": gains.describe(), "method": design.method}
    return _score(label, case, estimator, evaluation, skip, passes, folder, out, parameter,
                  options, None)  # fmt: skip


def _score(name, case, estimator, evaluation, skip, passes, folder, out, parameter, options,
           tuning) -> ComparisonRow:  # fmt: skip
    """Run, time and score one built estimator on one evaluation run."""
    robot = case.robot
    # One bare ABA call timed right before the estimator: on a shared machine the ratio of
    # the two is steadier than either.
    aba_us = _aba_microseconds(robot, evaluation.x[evaluation.t.size // 2])
    diverged = None
    try:
        x_hat, seconds = _estimate(estimator, evaluation)
        costs = [seconds]
        for _ in range(passes - 1):
            costs.append(_estimate(estimator, evaluation, 1000)[1])
        cost = statistics.median(costs) * 1e6
    except EstimationError as exc:
        diverged = str(exc)
        x_hat, cost = None, math.nan
    if x_hat is not None:
        errors = velocity_errors(evaluation.t, x_hat, evaluation.x, skip)
    else:
        nan = [math.nan] * robot.nv
        errors = {"link_rms": math.nan, "link_peak": math.nan, "motor_rms": math.nan,
                  "motor_peak": math.nan, "link_rms_per_joint": nan,
                  "motor_rms_per_joint": nan}  # fmt: skip
    estimate_file = None
    if folder is not None and x_hat is not None:
        from ..io.logs import EstimateWriter

        path = folder / f"{name}.csv"
        with EstimateWriter(path, robot.joint_names) as writer:
            writer.write(evaluation.t, x_hat)
        estimate_file = path.relative_to(out).as_posix()
    return ComparisonRow(
        case=case.name, setting="", estimator=name, parameter=parameter,
        options=_jsonable(options), link_rms=errors["link_rms"], link_peak=errors["link_peak"],
        motor_rms=errors["motor_rms"], motor_peak=errors["motor_peak"],
        link_rms_per_joint=errors["link_rms_per_joint"],
        motor_rms_per_joint=errors["motor_rms_per_joint"], us_per_sample=cost, aba_us=aba_us,
        diverged=diverged, tuning=None if tuning is None else tuning.describe(),
        estimate_file=estimate_file,
    )  # fmt: skip
