"""Tests of flexobs.compare and ``flexobs compare``: files, recomputed errors, plant error, tuning.

One short comparison (both cases, two settings, 1 s, coarse grids) runs once for the module;
the tests read back what it wrote and recompute its numbers independently.
"""

from __future__ import annotations

import csv
import json
import math

import flexobs.models
import numpy as np
import pinocchio as pin
import pytest

from flexobs.cli import main
from flexobs.compare import (
    CASES,
    MODEL_ERROR,
    PlantPerturbation,
    comparison_case,
    perturbed_robot,
    run_comparison,
    sensor_settings,
    through_sensors,
    tune_estimator,
    velocity_errors,
)
from flexobs.errors import ArgumentError, ArgumentTypeError, ParameterError
from flexobs.estimators.baselines import FiniteDifference
from flexobs.estimators.ekf import ExtendedKalmanFilter
from flexobs.io.logs import read_estimates, read_log
from flexobs.model.reference import SigmoidReference
from flexobs.sensors import Sensors
from flexobs.simulation.controller import TrackingController
from flexobs.simulation.sampled import record

SETTINGS = ("noisy", "delayed")
ESTIMATORS = ("observer", "observer-designed", "finite-difference", "high-gain", "ekf")
GRIDS = {
    "finite-difference": (3.0, 30.0, None),
    "high-gain": (50.0, 500.0),
    "ekf": {"acceleration_noise": (10.0,), "motor_acceleration_noise": (10.0,)},
}
SEED = 3
DURATION, SKIP = 1.0, 0.5
PUMA_RATIOS = (62.6111, 107.815, 53.7063, 76.0364, 71.923, 76.686)  # puma560.sensors.toml


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    out = tmp_path_factory.mktemp("comparison")
    comparison = run_comparison(
        CASES,
        SETTINGS,
        duration=DURATION,
        skip=SKIP,
        out_dir=out,
        seed=SEED,
        progress=False,
        grids=GRIDS,
        timing_passes=1,
    )
    return comparison, out


def _names(case):
    return comparison_case(case).robot.joint_names


def test_writes_every_file(short):
    comparison, out = short
    assert len(comparison.rows) == len(CASES) * len(SETTINGS) * len(ESTIMATORS)
    for case in CASES:
        for setting in SETTINGS:
            folder = out / case / setting
            rows = [r for r in comparison.rows if (r.case, r.setting) == (case, setting)]
            assert [r.diverged for r in rows] == [None] * len(ESTIMATORS)
            for name in ("log", "truth", "tuning-log", "tuning-truth", *ESTIMATORS):
                assert (folder / f"{name}.csv").stat().st_size > 0, (case, setting, name)
    for suffix in ("md", "csv", "json", "png"):
        assert (out / f"comparison.{suffix}").stat().st_size > 0
    assert (out / "comparison.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob(".*.tmp"))  # every file moved into place
    document = json.loads((out / "comparison.json").read_text())
    assert len(document["rows"]) == len(comparison.rows)
    assert document["options"]["tuning_seed"] == SEED + 1
    with open(out / "comparison.csv", newline="") as file:
        table = list(csv.DictReader(file))
    assert [(r["case"], r["setting"], r["estimator"]) for r in table] == [
        (r.case, r.setting, r.estimator) for r in comparison.rows
    ]
    for line, row in zip(table, comparison.rows, strict=True):
        for key in ("link_rms", "link_peak", "motor_rms", "motor_peak", "us_per_sample"):
            assert float(line[key]) == getattr(row, key)  # repr: exact
        assert float(line["aba_ratio"]) == row.us_per_sample / row.aba_us
        assert line["parameter"] == row.parameter and line["diverged"] == ""


def test_table_values_recomputed_from_the_written_csvs(short):
    comparison, out = short
    markdown = (out / "comparison.md").read_text()
    for row in comparison.rows:
        names = _names(row.case)
        t_true, x_true = read_estimates(out / row.case / row.setting / "truth.csv", names)
        t_hat, x_hat = read_estimates(out / row.estimate_file, names)
        np.testing.assert_array_equal(t_hat, t_true)
        kept = t_true >= SKIP - 1e-12  # samples at 0.5 s and after, 1 ms apart
        assert kept.sum() == 501
        for row_index, label in ((1, "link"), (3, "motor")):
            error = (x_hat[kept, row_index] - x_true[kept, row_index]).ravel()
            rms = np.linalg.norm(error) / math.sqrt(error.size)
            peak = np.abs(error).max()
            # rtol 1e-12: the CSVs hold repr-exact floats; only the summation order differs
            assert getattr(row, f"{label}_rms") == pytest.approx(rms, rel=1e-12)
            assert getattr(row, f"{label}_peak") == pytest.approx(peak, rel=1e-12)
            per_joint = np.linalg.norm(x_hat[kept, row_index] - x_true[kept, row_index], axis=0)
            np.testing.assert_allclose(
                getattr(row, f"{label}_rms_per_joint"), per_joint / math.sqrt(501), rtol=1e-12
            )
        line = next(
            text
            for text in markdown.splitlines()
            if text.startswith(f"| {row.case} | {row.setting} | {row.estimator} |")
        )
        cells = [cell.strip().strip("*") for cell in line.strip("|").split("|")]
        assert cells[4:8] == [
            f"{value:.2e}" for value in (row.link_rms, row.link_peak, row.motor_rms, row.motor_peak)
        ]
        assert cells[8:] == [f"{row.us_per_sample:.1f}", f"{row.us_per_sample / row.aba_us:.1f}"]
        assert math.isfinite(row.us_per_sample) and row.aba_us > 0


def test_best_rms_of_each_group_is_bold(short):
    comparison, out = short
    lines = (out / "comparison.md").read_text().splitlines()
    for row in comparison.rows:
        line = next(
            t for t in lines if t.startswith(f"| {row.case} | {row.setting} | {row.estimator} |")
        )
        group = [r for r in comparison.rows if (r.case, r.setting) == (row.case, row.setting)]
        for key in ("link_rms", "motor_rms"):
            best = min(getattr(r, key) for r in group)
            bold = f"**{getattr(row, key):.2e}**" in line
            assert bold == (getattr(row, key) == best), (row.estimator, key)


def test_logs_are_the_settings_readings_of_the_truth(short):
    comparison, out = short
    for case in CASES:
        names = _names(case)
        ratios = PUMA_RATIOS if case == "puma560" else (50.0,)
        link_step = 2 * math.pi / 2**14
        motor_step = 2 * math.pi / (2**17 * np.array(ratios))
        folder = out / case / "delayed"
        log = read_log(folder / "log.csv", names)
        _, x = read_estimates(folder / "truth.csv", names)
        # delayed: row k reads sample k - 1, quantized to the nearest count; row 0 repeats row 0
        np.testing.assert_array_equal(log.y1[1:], np.rint(x[:-1, 0] / link_step) * link_step)
        np.testing.assert_array_equal(log.y2[1:], np.rint(x[:-1, 2] / motor_step) * motor_step)
        np.testing.assert_array_equal(log.y1[0], log.y1[1])
        np.testing.assert_array_equal(
            log.qd, comparison_case(case).reference.evaluate_many(log.t)[:, 0]
        )
        # noisy: the same counts plus Gaussian noise of 1e-4 rad (link) and 1e-5 rad (motor)
        noisy = read_log(out / case / "noisy" / "log.csv", names)
        _, x = read_estimates(out / case / "noisy" / "truth.csv", names)
        link_noise = noisy.y1 - np.rint(x[:, 0] / link_step) * link_step
        motor_noise = noisy.y2 - np.rint(x[:, 2] / motor_step) * motor_step
        # 10 %: the standard deviation of 1001 n samples is within ±2.3 % at 1 sigma (n >= 1)
        assert np.std(link_noise) == pytest.approx(1e-4, rel=0.1)
        assert np.std(motor_noise) == pytest.approx(1e-5, rel=0.1)
        assert abs(np.mean(link_noise)) < 1e-5  # 4.4 sigma of the mean of >= 1001 draws
        torque_noise = comparison.settings["noisy"]["sensors"][case]["joints"]
        peak = comparison.cases[case]["peak_torque"]
        for joint, value in zip(names, peak, strict=True):
            assert torque_noise[joint]["torque_noise"] == pytest.approx(1e-3 * value, rel=1e-15)


def test_sensor_settings_steps():
    case = comparison_case("puma560")
    settings = sensor_settings(case, peak_torque=np.arange(1.0, 7.0))
    names, types = case.robot.joint_names, case.robot.joint_types
    quantized = settings["quantized"].for_joints(names, types)
    np.testing.assert_allclose(quantized.link_step, 2 * math.pi / 16384, rtol=1e-15)
    np.testing.assert_allclose(
        quantized.motor_step, 2 * math.pi / (131072 * np.array(PUMA_RATIOS)), rtol=1e-15
    )
    noisy = settings["noisy"].for_joints(names, types)
    np.testing.assert_allclose(noisy.torque_noise, 1e-3 * np.arange(1.0, 7.0), rtol=1e-15)
    np.testing.assert_allclose(noisy.link_noise, 1e-4)
    np.testing.assert_allclose(noisy.motor_noise, 1e-5)
    np.testing.assert_array_equal(noisy.motor_step, quantized.motor_step)
    assert settings["delayed"].delay == 1 and settings["quantized"].delay == 0
    ideal = settings["ideal"].for_joints(names, types)
    assert not ideal.link_step.any() and not ideal.motor_step.any()
    pendulum = sensor_settings(comparison_case("pendulum"))["quantized"]
    step = pendulum.for_joints(("joint1",)).motor_step
    np.testing.assert_allclose(step, 2 * math.pi / (131072 * 50.0), rtol=1e-15)
    with pytest.raises(ArgumentError, match="peak_torque must be 6 finite numbers"):
        sensor_settings(case, peak_torque=[1.0, 2.0])


def test_through_sensors_equals_record_with_those_sensors():
    case = comparison_case("pendulum")
    sensors = sensor_settings(case, peak_torque=[2.0])["noisy"]
    controller = TrackingController(case.robot, case.reference)
    direct = record(case.robot, controller, sensors, 0.2, case.x0, seed=11)
    ideal = record(
        case.robot,
        TrackingController(case.robot, case.reference),
        Sensors.ideal(1000.0),
        0.2,
        case.x0,
        seed=0,
    )
    derived = through_sensors(ideal, sensors, 11)
    for name in ("y1", "y2", "u_measured", "x"):
        np.testing.assert_array_equal(getattr(derived, name), getattr(direct, name))


@pytest.mark.parametrize("perturbation", [MODEL_ERROR, PlantPerturbation(0.25, -0.05, 0.3)])
def test_perturbed_plant_differs_by_the_stated_percentages(perturbation):
    robot = flexobs.models.load("puma560")
    K0, B30 = robot.K.copy(), robot.B3.copy()
    masses = [robot.model.inertias[i].mass for i in range(1, robot.model.njoints)]
    plant = perturbed_robot(robot, perturbation)
    scale = 1 + perturbation.link_inertia
    # rtol 1e-15: one multiplication each
    np.testing.assert_allclose(plant.K, K0 * (1 + perturbation.stiffness), rtol=1e-15)
    np.testing.assert_allclose(plant.B3, B30 * (1 + perturbation.rotor_inertia), rtol=1e-15)
    assert not np.allclose(plant.K, K0) and not np.allclose(plant.B3, B30)
    for i in range(1, robot.model.njoints):
        body, nominal = plant.model.inertias[i], robot.model.inertias[i]
        assert body.mass == pytest.approx(nominal.mass * scale, rel=1e-15)
        np.testing.assert_allclose(body.inertia, nominal.inertia * scale, rtol=1e-15, atol=0)
        np.testing.assert_array_equal(body.lever, nominal.lever)
        np.testing.assert_allclose(
            body.toDynamicParameters(),
            nominal.toDynamicParameters() * scale,
            rtol=1e-14,
            atol=1e-15,
        )
    # the nominal robot is untouched
    np.testing.assert_array_equal(robot.K, K0)
    assert [robot.model.inertias[i].mass for i in range(1, robot.model.njoints)] == masses
    # every body scaled: B1 and gravity scale with it (rtol 1e-12: Pinocchio's rounding)
    q = np.random.default_rng(5).uniform(-1.0, 1.0, robot.nv)
    np.testing.assert_allclose(plant.B1(q), robot.B1(q) * scale, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(plant.h(q), robot.h(q) * scale, rtol=1e-12, atol=1e-12)


def test_perturbation_checks():
    with pytest.raises(ParameterError, match=r"link_inertia must be > -1 .* got -1.0"):
        PlantPerturbation(link_inertia=-1.0)
    with pytest.raises(ParameterError, match="stiffness must be a finite relative change"):
        PlantPerturbation(stiffness=math.nan)
    with pytest.raises(ArgumentTypeError, match="robot must be an ElasticRobot"):
        perturbed_robot("puma560")


def _direct_rms(estimator, run, skip):
    x = estimator.run(run.t, run.y1, run.y2, run.u_measured)
    kept = run.t >= skip - 1e-12
    link = x[kept, 1] - run.x[kept, 1]
    motor = x[kept, 3] - run.x[kept, 3]
    return math.sqrt(np.mean(link**2)), math.sqrt(np.mean(motor**2))


def _pendulum_tuning_run(comparison, setting, duration=DURATION, amplitude=0.8, seed=SEED + 1):
    """The tuning run rebuilt from scratch: amplitude 0.8, seed + 1, the setting's sensors
    (amplitude 1 and the seed: the evaluation run)."""
    peak = comparison.cases["pendulum"]["peak_torque"][0]
    default = {"link_counts": 16384, "motor_counts": 131072}
    joint = {"gear_ratio": 50.0}
    if setting == "noisy":
        default.update(link_noise=1e-4, motor_noise=1e-5)
        joint["torque_noise"] = 1e-3 * peak
    sensors = Sensors(1000.0, default, {"joint1": joint}, delay=1 if setting == "delayed" else 0)
    robot = flexobs.models.load("elastic_pendulum")
    reference = SigmoidReference([amplitude])
    return (
        robot,
        sensors,
        record(robot, TrackingController(robot, reference), sensors, duration, seed=seed),
    )


@pytest.mark.parametrize("setting", SETTINGS)
def test_tuning_picks_the_grid_best_on_the_tuning_run(short, setting):
    comparison, _ = short
    row = next(
        r
        for r in comparison.rows
        if (r.case, r.setting, r.estimator) == ("pendulum", setting, "finite-difference")
    )
    robot, _, run = _pendulum_tuning_run(comparison, setting)
    grid = GRIDS["finite-difference"]
    sums = {}
    for link in grid:
        for motor in grid:
            unfiltered = math.inf if motor is None else motor  # None would take the cutoff
            estimator = FiniteDifference(robot, cutoff=link, motor_cutoff=unfiltered)
            sums[link, motor] = sum(_direct_rms(estimator, run, SKIP))
    best = min(sums, key=sums.get)
    assert (row.options["cutoff"], row.options["motor_cutoff"]) == best  # None: no filter
    assert len(set(sums.values())) > 2  # the grid points really differ
    # ... and the evaluation run is estimated with exactly that pair
    _, _, evaluation = _pendulum_tuning_run(comparison, setting, amplitude=1.0, seed=SEED)
    link, motor = best
    chosen = FiniteDifference(robot, cutoff=link, motor_cutoff=math.inf if motor is None else motor)
    link_rms, motor_rms = _direct_rms(chosen, evaluation, SKIP)
    assert row.link_rms == pytest.approx(link_rms, rel=1e-12)  # same arithmetic
    assert row.motor_rms == pytest.approx(motor_rms, rel=1e-12)
    for score in row.tuning["scores"]:
        c = score["cutoff"]
        link, motor = _direct_rms(FiniteDifference(robot, cutoff=c, motor_cutoff=c), run, SKIP)
        # rtol 1e-12: the same arithmetic, a different loop
        assert score["link_rms"] == pytest.approx(link, rel=1e-12)
        assert score["motor_rms"] == pytest.approx(motor, rel=1e-12)


def test_ekf_tuning_picks_the_best_pair_with_the_sensors_noise(short):
    comparison, _ = short
    # 0.4 s, errors after 0.2 s: the choice of the best grid point is tested, not the EKF
    robot, sensors, run = _pendulum_tuning_run(comparison, "noisy", duration=0.4)
    grid = {"acceleration_noise": (1.0, 100.0), "motor_acceleration_noise": (0.1, 10.0)}
    link_noise = math.sqrt((2 * math.pi / 16384) ** 2 / 12 + 1e-4**2)
    motor_noise = math.sqrt((2 * math.pi / (131072 * 50)) ** 2 / 12 + 1e-5**2)
    base = {"link_noise": link_noise, "motor_noise": motor_noise}
    tuning = tune_estimator("ekf", robot, run, grid, skip=0.2, base_options=base)
    sums = {}
    for a in grid["acceleration_noise"]:
        for m in grid["motor_acceleration_noise"]:
            ekf = ExtendedKalmanFilter(
                robot,
                link_noise=link_noise,
                motor_noise=motor_noise,
                acceleration_noise=a,
                torque_noise=m * 0.02**2,
            )
            sums[a, m] = sum(_direct_rms(ekf, run, 0.2))
    best = min(sums, key=sums.get)
    assert tuning.options["acceleration_noise"] == best[0]
    np.testing.assert_allclose(tuning.options["torque_noise"], best[1] * 0.02**2, rtol=1e-15)
    assert len(tuning.scores) == 4 and len(set(sums.values())) == 4
    # the comparison's EKF rows take R from the sensors: equivalent noise per encoder
    row = next(
        r
        for r in comparison.rows
        if (r.case, r.setting, r.estimator) == ("pendulum", "noisy", "ekf")
    )
    assert row.options["link_noise"] == pytest.approx([link_noise], rel=1e-12)
    assert row.options["motor_noise"] == pytest.approx([motor_noise], rel=1e-12)


def test_velocity_errors_by_hand():
    t = np.arange(5) * 0.25
    x_true = np.zeros((5, 4, 2))
    x_hat = np.zeros((5, 4, 2))
    x_hat[:, 1, 0] = [9.0, 9.0, 3.0, -4.0, 0.0]  # the first two samples are skipped
    x_hat[:, 3, 1] = [0.0, 0.0, 1.0, 1.0, -1.0]
    x_hat[:, 0] = 100.0  # positions do not count
    errors = velocity_errors(t, x_hat, x_true, 0.5)
    assert errors["samples"] == 3
    assert errors["link_rms"] == pytest.approx(math.sqrt((9 + 16) / 6), rel=1e-15)
    assert errors["link_peak"] == 4.0
    assert errors["link_rms_per_joint"] == pytest.approx([math.sqrt(25 / 3), 0.0], rel=1e-15)
    assert errors["motor_rms"] == pytest.approx(math.sqrt(3 / 6), rel=1e-15)
    assert errors["motor_peak"] == 1.0
    with pytest.raises(ArgumentError, match="leaves no samples"):
        velocity_errors(t, x_hat, x_true, 2.0)
    with pytest.raises(ArgumentError, match=r"must both be \(5, 4, n\)"):
        velocity_errors(t, x_hat[:, :2], x_true[:, :2], 0.5)


@pytest.mark.parametrize(
    ("options", "error", "message"),
    [
        (
            {"cases": ("pendulum", "ur5")},
            ArgumentError,
            "unknown cases 'ur5'; choose from pendulum, puma560",
        ),
        (
            {"settings": ("foggy",)},
            ArgumentError,
            "unknown settings 'foggy'; choose from ideal, quantized, noisy, delayed, model-error",
        ),
        ({"settings": ()}, ArgumentError, "no settings; choose from"),
        ({"estimators": ("kalman",)}, ArgumentError, "unknown estimators 'kalman'"),
        (
            {"duration": 0.0},
            ArgumentError,
            r"duration must be a positive finite number \[s\], got 0.0",
        ),
        ({"duration": math.inf}, ArgumentError, "duration must be a positive finite number"),
        ({"skip": 3.0}, ArgumentError, r"skip must be a number of seconds in \[0, duration = 3\)"),
        ({"skip": -0.1}, ArgumentError, "skip must be a number of seconds"),
        ({"seed": -1}, ArgumentError, "seed must be a whole number >= 0, got -1"),
        ({"seed": 1.5}, ArgumentError, "seed must be a whole number >= 0, got 1.5"),
        ({"tune": "yes"}, ArgumentTypeError, "tune must be True or False, got 'yes'"),
        ({"timing_passes": 0}, ArgumentError, "timing_passes must be a whole number >= 1"),
        (
            {"grids": {"observer": (1.0,)}},
            ArgumentError,
            "grids for 'observer': only finite-difference, high-gain, ekf are tuned",
        ),
        ({"grids": {"high-gain": ()}}, ArgumentError, "the high-gain bandwidth grid is empty"),
        (
            {"grids": {"high-gain": (10.0, None)}},
            ArgumentError,
            "the high-gain bandwidth grid must hold positive finite numbers, got None",
        ),
        (
            {"grids": {"finite-difference": (-1.0,)}},
            ArgumentError,
            r"finite-difference cutoff grid must hold positive finite numbers or None \(no "
            r"filter\), got -1.0",
        ),
        (
            {"grids": {"ekf": {"acceleration_noise": (1.0,)}}},
            ArgumentError,
            "the ekf grid must be a dict with keys acceleration_noise, motor_acceleration_noise",
        ),
        (
            {"grids": {"ekf": {"acceleration_noise": (1.0,), "motor_acceleration_noise": (0,)}}},
            ArgumentError,
            "ekf motor_acceleration_noise grid must hold positive finite numbers",
        ),
        ({"grids": [1.0]}, ArgumentTypeError, "grids must be a dict estimator -> grid"),
    ],
)
def test_bad_options_are_refused_before_any_work(options, error, message, tmp_path):
    with pytest.raises(error, match=message):
        run_comparison(out_dir=tmp_path / "out", progress=False, **options)
    assert not (tmp_path / "out").exists()


def test_bad_output_folder_and_tuning_name(tmp_path):
    file = tmp_path / "file"
    file.write_text("x")
    with pytest.raises(ArgumentError, match="out_dir .* is a file, not a folder"):
        run_comparison(
            ("pendulum",), ("ideal",), duration=0.2, skip=0.1, out_dir=file, progress=False
        )
    with pytest.raises(ArgumentError, match="only finite-difference, high-gain and ekf are tuned"):
        tune_estimator("observer", None, None)
    with pytest.raises(ArgumentError, match="case must be one of pendulum, puma560, got 'ur5'"):
        comparison_case("ur5")


def test_cli_writes_and_prints_the_table(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(
        [
            "compare",
            "--cases",
            "pendulum",
            "--settings",
            "ideal",
            "model-error",
            "--duration",
            "0.3",
            "--skip",
            "0.1",
            "--no-tune",
            "--out-dir",
            str(out),
        ]
    )
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "| pendulum | ideal | observer | gains example1 (not tuned) |" in captured.out
    assert (
        "| pendulum | model-error | finite-difference | cutoff 20 Hz, motor 20 Hz (default)"
        in captured.out
    )
    assert "flexobs compare: pendulum / model-error: 5 estimators" in captured.err
    assert "flexobs compare: pendulum / ideal: 4 estimators" in captured.err  # none designed
    assert "| pendulum | ideal | observer-designed |" not in captured.out
    assert "| pendulum | model-error | observer-designed | designed for the sensors" in captured.out
    assert captured.out == (out / "comparison.md").read_text()
    assert (out / "pendulum" / "model-error" / "ekf.csv").exists()
    document = json.loads((out / "comparison.json").read_text())
    assert document["options"]["tune"] is False
    # model-error: the plant is the perturbed robot, the controller keeps the nominal model
    nominal = flexobs.models.load("elastic_pendulum")
    reference = SigmoidReference([1.0])
    plant = perturbed_robot(nominal)
    expected = record(plant, TrackingController(nominal, reference), Sensors.ideal(1000.0), 0.3)
    _, truth = read_estimates(out / "pendulum" / "model-error" / "truth.csv", ("joint1",))
    _, ideal = read_estimates(out / "pendulum" / "ideal" / "truth.csv", ("joint1",))
    np.testing.assert_array_equal(truth, expected.x)
    assert np.abs(truth - ideal).max() > 1e-3  # another plant: another trajectory
    assert document["settings"]["model-error"]["plant_error"] == {
        "stiffness": 0.1,
        "rotor_inertia": 0.1,
        "link_inertia": -0.1,
    }


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--duration", "0"], "argument --duration: expected a positive number, got '0'"),
        (["--seed", "-2"], "argument --seed: expected a whole number >= 0, got '-2'"),
        (["--seed", "1.5"], "argument --seed: expected a whole number >= 0, got '1.5'"),
        (["--skip", "2", "--duration", "1"], "--skip 2 s must be shorter than --duration 1 s"),
        (["--cases", "ur5"], "argument --cases: invalid choice: 'ur5'"),
    ],
)
def test_cli_refuses_bad_options_in_one_line(argv, message, tmp_path, capsys):
    out = tmp_path / "out"
    try:
        code = main(["compare", "--out-dir", str(out), *argv])
    except SystemExit as exc:  # argparse refuses while parsing
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not out.exists()


def test_pin_is_the_one_used_for_the_aba_figure(short):
    comparison, _ = short
    # the µs of one ABA call is measured per case in the same process, the PUMA's costs more
    assert comparison.cases["puma560"]["aba_us"] > comparison.cases["pendulum"]["aba_us"] > 0
    assert comparison.environment["pinocchio"] == pin.__version__


def test_cli_gains_auto_designs_the_observer_rows_for_the_sensors(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["compare", "--cases", "pendulum", "--settings", "quantized", "--duration", "0.6",
            "--skip", "0.3", "--no-tune", "--estimators", "observer", "--out-dir", str(out),
            "--gains", "auto", "--quiet"]  # fmt: skip
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "| pendulum | quantized | observer | designed for the sensors: k1 " in printed
    document = json.loads((out / "comparison.json").read_text())
    (row,) = document["rows"]
    case = comparison_case("pendulum")
    # designed for, and run with, the exponential step (gains "auto"'s default method)
    design = flexobs.design_gains(case.robot, sensor_settings(case)["quantized"],
                                  method="exponential")  # fmt: skip
    assert row["options"]["gains"] == design.gains.describe()
    assert row["options"]["method"] == "exponential"
    assert "exponential step" in row["parameter"]
