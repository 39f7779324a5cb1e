"""``flexobs estimate``: logs written by the sensor model in, true velocities out; bad logs
refused."""

from __future__ import annotations

import numpy as np
import pytest

import flexobs
from flexobs.cli import main
from flexobs.estimators.offline import estimate_log
from flexobs.io.logs import read_estimates, read_log, write_log
from flexobs.io.rosbag import write_bag
from flexobs.paper.examples import example1_setup, example2_setup
from flexobs.sensors import Sensors
from flexobs.simulation.sampled import record

SKIP = 0.5  # [s] the metrics leave out the start, as the comparison does


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Sampled-data runs of both examples at 1 kHz, ideal and quantized, written as logs."""
    folder = tmp_path_factory.mktemp("runs")
    runs = {}
    puma_sensors = Sensors.from_toml(
        flexobs.models.robot_urdf("puma560").with_name("puma560.sensors.toml")
    )
    for name, setup, quantized in (
        ("pendulum", lambda: example1_setup(1.0), Sensors.quantized(1000.0, gear_ratios=50.0)),
        ("puma560", lambda: example2_setup(1), puma_sensors),
    ):
        robot, observer, controller, x0, _ = setup()
        for kind, sensors in (("ideal", Sensors.ideal(1000.0)), ("quantized", quantized)):
            run = record(robot, controller, sensors, 1.5, x0, reference=observer.reference, seed=4)
            log, truth = folder / f"{name}-{kind}.csv", folder / f"{name}-{kind}-truth.csv"
            run.write_log(log)
            run.write_truth(truth)
            runs[name, kind] = (robot, log, truth)
    return runs


def _rms_errors(estimate_file, truth_file, joint_names):
    t, x = read_estimates(estimate_file, joint_names)
    true_t, true_x = read_estimates(truth_file, joint_names)
    np.testing.assert_array_equal(t, true_t)
    late = t >= SKIP
    error = x[late] - true_x[late]
    return np.sqrt(np.mean(error[:, 1] ** 2, axis=0)), np.sqrt(np.mean(error[:, 3] ** 2, axis=0))


def _robot_name(robot):
    return robot.source["name"]


# Ideal sensors at 1 kHz leave only the discretisation error: measured 1.5e-4 rad/s RMS at
# most (PUMA joint 3, the elastic modes the held torque excites); the pendulum's 1e-5. The
# bounds allow three times that.
IDEAL_TOLERANCE = {"pendulum": 3e-5, "puma560": 5e-4}


@pytest.mark.parametrize("name", ["pendulum", "puma560"])
def test_estimate_recovers_the_true_velocities_from_an_ideal_log(runs, tmp_path, name, capsys):
    robot, log, truth = runs[name, "ideal"]
    out = tmp_path / "estimates.csv"
    code = main(["estimate", "--robot", _robot_name(robot), str(log), "--out", str(out),
                 "--truth", str(truth)])  # fmt: skip
    assert code == 0
    printed = capsys.readouterr().out
    assert "samples" in printed and "RMS error after the first 0.5 s" in printed
    link, motor = _rms_errors(out, truth, robot.joint_names)
    assert link.max() < IDEAL_TOLERANCE[name], link
    assert motor.max() < IDEAL_TOLERANCE[name], motor


@pytest.mark.parametrize("name", ["pendulum", "puma560"])
def test_estimate_on_quantized_logs_stays_within_the_noise_the_encoders_cause(runs, tmp_path, name):
    # 14-bit link and 17-bit motor encoders: the paper's gains amplify the quantization (the
    # comparison of the README quantifies it; --gains auto designs against it). Measured RMS
    # link-velocity errors: 0.012 rad/s (pendulum), 0.085 rad/s on the PUMA's wrist joint 5;
    # the bound (twice that) checks the estimate stays bounded and close to the truth.
    robot, log, truth = runs[name, "quantized"]
    out = tmp_path / "estimates.csv"
    assert main(["estimate", "--robot", _robot_name(robot), str(log), "--out", str(out)]) == 0
    link, motor = _rms_errors(out, truth, robot.joint_names)
    assert link.max() < 0.2 and motor.max() < 0.1, (link, motor)


@pytest.mark.parametrize("estimator", ["finite-difference", "high-gain", "ekf"])
def test_every_estimator_runs_from_the_command_line(runs, tmp_path, estimator):
    robot, log, truth = runs["pendulum", "ideal"]
    out = tmp_path / "estimates.csv"
    plot = tmp_path / "estimates.png"
    code = main(["estimate", "--robot", "elastic_pendulum", str(log), "--out", str(out),
                 "--estimator", estimator, "--plot", str(plot), "--truth", str(truth)])  # fmt: skip
    assert code == 0 and plot.stat().st_size > 10_000
    link, motor = _rms_errors(out, truth, robot.joint_names)
    # Exact samples: every estimator follows the pendulum within 0.05 rad/s (its speed peaks
    # at 0.65 rad/s); the finite differences lag by their filter.
    assert link.max() < 0.05 and motor.max() < 0.05


def test_estimate_log_in_python_matches_the_command_line(runs, tmp_path):
    robot, log, truth = runs["puma560", "quantized"]
    out = tmp_path / "cli.csv"
    assert main(["estimate", "--robot", "puma560", str(log), "--out", str(out)]) == 0
    estimator = flexobs.estimators.make_estimator("observer", robot)
    run = estimate_log(estimator, log, keep=True, chunk_size=97)  # blocks of another size
    t, x = read_estimates(out, robot.joint_names)
    np.testing.assert_array_equal(run.t, t)
    np.testing.assert_array_equal(run.x, x)  # the CSV is repr-exact
    assert run.samples == t.size and run.out is None


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_a_ros2_bag_estimates_like_the_equivalent_csv(runs, tmp_path, storage):
    robot, log, _ = runs["puma560", "quantized"]
    samples = read_log(log, robot.joint_names)
    bag = tmp_path / "run_bag"
    write_bag(bag, robot.joint_names, samples.t, samples.y1, samples.y2, samples.u,
              storage=storage)  # fmt: skip
    from_csv, from_bag = tmp_path / "csv.csv", tmp_path / "bag.csv"
    assert main(["estimate", "--robot", "puma560", str(log), "--out", str(from_csv)]) == 0
    assert main(["estimate", "--robot", "puma560", str(bag), "--out", str(from_bag)]) == 0
    t_csv, x_csv = read_estimates(from_csv, robot.joint_names)
    t_bag, x_bag = read_estimates(from_bag, robot.joint_names)
    # Stamps are whole nanoseconds: times agree to 1e-9 s, and the estimates to what a 1e-9 s
    # shift of a 1 ms period makes (relative 1e-6 of the period in the AB2 weights).
    np.testing.assert_allclose(t_bag, t_csv, rtol=0, atol=1e-9)
    np.testing.assert_allclose(x_bag, x_csv, rtol=0, atol=1e-6)


# ---------------------------------------------------------------------- bad logs
def _good_rows(n_rows=6):
    t = 0.001 * np.arange(n_rows)
    y = np.outer(t, [0.1])
    return t, y


def _write_bad(path, text):
    path.write_text(text, encoding="utf-8")
    return path


GOOD_HEADER = "t,q1_joint1,q2_joint1,u_joint1\n"
BAD_LOGS = {
    "cut in the middle": (GOOD_HEADER + "0.0,0,0,0\n0.001,0.1,0.1,0\n0.002,0.2,", "line 4"),
    "non-numeric": (GOOD_HEADER + "0.0,0,0,0\n0.001,abc,0.1,0\n", "line 3"),
    "missing value": (GOOD_HEADER + "0.0,0,0,0\n0.001,,0.1,0\n", "line 3"),
    "unknown joint": ("t,q1_joint1,q2_joint1,u_joint1,q1_elbow\n0,0,0,0,0\n", "elbow"),
    "missing joint column": ("t,q1_joint1,u_joint1\n0,0,0\n", "q2_joint1"),
    "unsorted times": (GOOD_HEADER + "0.0,0,0,0\n0.002,0,0,0\n0.001,0,0,0\n", "line 4"),
    "repeated time": (GOOD_HEADER + "0.0,0,0,0\n0.001,0,0,0\n0.001,0,0,0\n", "line 4"),
    "NaN reading": (GOOD_HEADER + "0.0,0,0,0\n0.001,nan,0,0\n", "line 3"),
    "no header": ("", "empty"),
}


@pytest.mark.parametrize("case", sorted(BAD_LOGS))
def test_a_bad_log_gives_one_line_a_non_zero_exit_and_nothing_at_out(tmp_path, capsys, case):
    text, fragment = BAD_LOGS[case]
    log = _write_bad(tmp_path / "bad.csv", text)
    out = tmp_path / "out" / "estimates.csv"
    code = main(["estimate", "--robot", "elastic_pendulum", str(log), "--out", str(out)])
    error = capsys.readouterr().err
    assert code != 0
    assert error.count("\n") == 1 and error.startswith("flexobs estimate: error:"), error
    assert fragment in error and "bad.csv" in error, error
    assert not out.exists()
    leftovers = [p for p in tmp_path.rglob("*") if p.name != "bad.csv"]
    assert leftovers == [], leftovers  # no temporary file, not even the folder made for --out


def test_a_log_for_another_robot_lists_the_expected_columns(runs, tmp_path, capsys):
    _, log, _ = runs["pendulum", "ideal"]
    code = main(["estimate", "--robot", "puma560", str(log), "--out", str(tmp_path / "o.csv")])
    error = capsys.readouterr().err
    assert code != 0 and "joint6" in error and error.count("\n") == 1


def test_degrees_where_radians_are_expected_warn(tmp_path):
    t = 0.001 * np.arange(50)
    degrees = np.degrees(np.outer(np.sin(20 * t), [2.0]))  # up to 115 "rad": degrees
    log = write_log(tmp_path / "deg.csv", ["joint1"], t, degrees, degrees, np.zeros_like(degrees))
    estimator = flexobs.estimators.make_estimator("finite-difference", flexobs.models.load(
        "elastic_pendulum"))  # fmt: skip
    with pytest.warns(UserWarning, match="degrees"):
        estimate_log(estimator, log)


def test_options_of_another_estimator_are_refused(runs, tmp_path, capsys):
    _, log, _ = runs["pendulum", "ideal"]
    out = tmp_path / "o.csv"
    code = main(["estimate", "--robot", "elastic_pendulum", str(log), "--out", str(out),
                 "--cutoff", "30"])  # fmt: skip
    assert code != 0
    assert "--cutoff belongs to --estimator finite-difference" in capsys.readouterr().err
    assert not out.exists()


def test_gains_presets_and_files(runs, tmp_path, capsys):
    robot, log, truth = runs["pendulum", "ideal"]
    gains_file = tmp_path / "gains.toml"
    gains_file.write_text("k1 = 100.0\nk2 = 10.0\nP1 = 1.0\n", encoding="utf-8")
    outputs = []
    for gains in ("example1", str(gains_file)):
        out = tmp_path / f"{len(outputs)}.csv"
        assert main(["estimate", "--robot", "elastic_pendulum", str(log), "--out", str(out),
                     "--gains", gains]) == 0  # fmt: skip
        outputs.append(read_estimates(out, robot.joint_names)[1])
    np.testing.assert_array_equal(outputs[0], outputs[1])  # the file spells out example1
    code = main(["estimate", "--robot", "elastic_pendulum", str(log), "--out",
                 str(tmp_path / "x.csv"), "--gains", "example3"])  # fmt: skip
    assert code != 0 and "does not exist" in capsys.readouterr().err


def test_the_command_line_gives_the_degrees_warning_in_one_line(tmp_path, capsys):
    t = 0.001 * np.arange(50)
    degrees = np.degrees(np.outer(np.sin(20 * t), [2.0]))
    log = write_log(tmp_path / "deg.csv", ["joint1"], t, degrees, degrees, np.zeros_like(degrees))
    out = tmp_path / "o.csv"
    assert main(["estimate", "--robot", "elastic_pendulum", str(log), "--out", str(out)]) == 0
    lines = capsys.readouterr().err.splitlines()
    assert lines and all(line.startswith("flexobs estimate: warning: ") for line in lines), lines
    assert any("q1_joint1" in line and "degrees" in line for line in lines)


def test_gains_auto_needs_the_sensors_and_designs_for_them(runs, tmp_path, capsys):
    robot, log, truth = runs["pendulum", "quantized"]
    out = tmp_path / "auto.csv"
    code = main(["estimate", "--robot", "elastic_pendulum", str(log), "--out", str(out),
                 "--gains", "auto"])  # fmt: skip
    assert code != 0 and "--gains auto needs --sensors" in capsys.readouterr().err
    sensors_file = tmp_path / "sensors.toml"
    Sensors.quantized(1000.0, gear_ratios=50.0).to_toml(sensors_file)
    code = main(["estimate", "--robot", "elastic_pendulum", str(log), "--out", str(out),
                 "--gains", "auto", "--sensors", str(sensors_file)])  # fmt: skip
    assert code == 0
    printed = capsys.readouterr().out
    assert f"gains designed for {sensors_file}" in printed
    assert "exponential step" in printed  # auto designs for, and runs, the exponential step
    designed, _ = _rms_errors(out, truth, robot.joint_names)
    paper_out = tmp_path / "paper.csv"
    assert main(["estimate", "--robot", "elastic_pendulum", str(log), "--out", str(paper_out)]) == 0
    paper, _ = _rms_errors(paper_out, truth, robot.joint_names)
    assert designed[0] < 0.1 * paper[0], (designed, paper)  # measured 100 times smaller
    # --method ab2 designs for the AB2 step instead, and still beats the paper's gains
    ab2_out = tmp_path / "ab2.csv"
    code = main(["estimate", "--robot", "elastic_pendulum", str(log), "--out", str(ab2_out),
                 "--gains", "auto", "--sensors", str(sensors_file), "--method", "ab2"])  # fmt: skip
    assert code == 0 and "ab2 step" in capsys.readouterr().out
    ab2, _ = _rms_errors(ab2_out, truth, robot.joint_names)
    assert ab2[0] < 0.1 * paper[0], (ab2, paper)
