"""Tests of sampled-data recording through sensors (flexobs.simulation.sampled) and its CLI."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import flexobs
from flexobs.cli import main
from flexobs.errors import ArgumentError, ArgumentTypeError, SensorError, ShapeError
from flexobs.io.logs import read_estimates, read_log
from flexobs.paper.examples import example1_setup, example2_setup
from flexobs.sensors import JointSensors, Sensors
from flexobs.simulation.controller import ZeroController
from flexobs.simulation.sampled import record

REPO = Path(__file__).resolve().parent.parent
PUMA_SENSORS = REPO / "urdf" / "puma560.sensors.toml"


@pytest.fixture(scope="module")
def example2():
    return example2_setup(1)


@pytest.fixture(scope="module")
def puma_run(example2):
    """40 ms of Example 2 (tracking the sigmoid, elastic modes excited) at 1 kHz, exact sensors."""
    robot, _, controller, x0, _ = example2
    ideal = Sensors.ideal(1000.0)
    return record(robot, controller, ideal, 0.04, x0, reference=controller.reference)


def rk4_held(robot, t, u, x0, substeps):
    """Classical RK4 over each sample interval with the held torque u_k: an independent plant."""
    n = robot.nv
    state = np.array(x0, dtype=float)
    states = [state.copy()]
    for k in range(t.size - 1):
        h = (t[k + 1] - t[k]) / substeps
        for _ in range(substeps):
            a = robot.plant_derivative(state, u[k])
            b = robot.plant_derivative(state + h / 2 * a, u[k])
            c = robot.plant_derivative(state + h / 2 * b, u[k])
            d = robot.plant_derivative(state + h * c, u[k])
            state = state + h / 6 * (a + 2 * b + 2 * c + d)
        states.append(state.copy())
    return np.array(states).reshape(-1, 4, n)


def test_sampled_plant_matches_an_independent_integration_of_the_held_torques(example2, puma_run):
    robot, _, _, x0, _ = example2
    run = puma_run
    np.testing.assert_array_equal(run.t, np.arange(41) / 1000.0)
    coarse = rk4_held(robot, run.t, run.u, x0, 20)
    fine = rk4_held(robot, run.t, run.u, x0, 40)
    # RK4's error falls 16-fold when its step halves: the fine run errs by about
    # |coarse - fine| / 15 (measured 5.7e-9 / 15 = 4e-10); DOP853 at rtol 1e-10 adds about 1e-9.
    assert np.max(np.abs(coarse - fine)) < 1e-8
    np.testing.assert_allclose(run.x, fine, rtol=0, atol=3e-9)
    assert np.max(np.abs(run.x[:, 1])) > 0.1  # the links moved: the comparison is not trivial


def test_the_torque_is_the_controllers_at_the_true_sampled_state(example2, puma_run):
    _, _, controller, _, _ = example2
    run = puma_run
    out = np.empty(run.robot.nv)
    for k in range(run.t.size):
        q1, dq1, q2, dq2 = run.x[k]
        np.testing.assert_array_equal(controller.torque(run.t[k], q1, dq1, q2, dq2, out), run.u[k])
    np.testing.assert_array_equal(run.u_measured, run.u)  # no torque noise
    np.testing.assert_array_equal(run.y1, run.x[:, 0])  # exact sensors
    np.testing.assert_array_equal(run.y2, run.x[:, 2])
    qd = np.array([controller.reference.evaluate(t)[0].copy() for t in run.t])
    np.testing.assert_array_equal(run.qd, qd)
    np.testing.assert_allclose(run.qd[:, 1], np.tanh(run.t / 2), rtol=0, atol=1e-15)  # (0, tanh)
    assert run.x[0].tolist() == np.zeros((4, 6)).tolist()


def total_energy(robot, x):
    """Kinetic + potential energy of model (1): links (Pinocchio), rotors and springs [J]."""
    data = robot.model.createData()
    q1, dq1, q2, dq2 = x
    links = pin.computeKineticEnergy(robot.model, data, q1, dq1)
    links += pin.computePotentialEnergy(robot.model, data, q1)
    deflection = q1 - q2
    return links + 0.5 * dq2 @ robot.B3 @ dq2 + 0.5 * deflection @ robot.K @ deflection


@pytest.mark.parametrize("name", ["elastic_pendulum", "puma560"])
def test_unforced_runs_keep_their_energy(name):
    robot = flexobs.models.load(name)
    n = robot.nv
    rng = np.random.default_rng(7)
    x0 = np.concatenate([rng.uniform(-0.5, 0.5, n), rng.uniform(-1, 1, n),
                         rng.uniform(-0.5, 0.5, n), rng.uniform(-1, 1, n)])  # fmt: skip
    t_final = 1.0 if n == 1 else 0.05
    run = record(robot, ZeroController(n), Sensors.ideal(1000.0), t_final, x0, seed=0)
    energy = np.array([total_energy(robot, x) for x in run.x])
    swing = np.ptp([np.sum(np.abs(x[1])) for x in run.x])
    assert swing > 0.1  # the state moves a lot
    # Nothing dissipates or supplies energy; the integrator (rtol 1e-10) keeps it to ~1e-9.
    np.testing.assert_allclose(energy, energy[0], rtol=1e-8)


def test_sensors_are_applied_and_seeded(tmp_path, example2):
    robot, _, controller, x0, _ = example2
    noisy = Sensors.from_toml(PUMA_SENSORS)
    noisy = Sensors(noisy.sample_rate, noisy.default.replace({"link_noise": 1e-4,
                    "torque_noise": 0.1}), noisy.joints, delay=1)  # fmt: skip
    first = record(robot, controller, noisy, 0.01, x0, seed=3)
    again = record(robot, controller, noisy, 0.01, x0, seed=3)
    other = record(robot, controller, noisy, 0.01, x0, seed=4)
    expected = noisy.measure(first.x[:, 0], first.x[:, 2], first.u,
                             joint_names=robot.joint_names, seed=3)  # fmt: skip
    for array, want in zip((first.y1, first.y2, first.u_measured), expected, strict=True):
        np.testing.assert_array_equal(array, want)
    np.testing.assert_array_equal(again.y1, first.y1)
    assert first.seed == 3 and not np.array_equal(other.y1, first.y1)
    np.testing.assert_array_equal(other.x, first.x)  # the noise does not reach the plant
    assert not np.array_equal(first.u_measured, first.u)
    chunk = read_log(first.write_log(tmp_path / "noisy.csv"), robot.joint_names)
    np.testing.assert_array_equal(chunk.u, first.u_measured)  # the log holds the logged torque
    np.testing.assert_array_equal(chunk.y1, first.y1)
    fresh = record(robot, controller, Sensors(1000.0, {"link_noise": 1e-3}), 0.002, x0)
    assert isinstance(fresh.seed, int)  # a fresh seed is kept, so the run can be repeated
    repeat = record(robot, controller, Sensors(1000.0, {"link_noise": 1e-3}), 0.002, x0,
                    seed=fresh.seed)  # fmt: skip
    np.testing.assert_array_equal(repeat.y1, fresh.y1)


def test_the_sample_grid_includes_t_final_and_follows_the_rate():
    robot = flexobs.models.load("elastic_pendulum")
    run = record(robot, ZeroController(1), Sensors.ideal(300.0), 0.1, seed=0)
    assert run.t.size == 31 and run.t[-1] == 30 / 300.0
    run = record(robot, ZeroController(1), Sensors.ideal(300.0), 0.105, seed=0)
    assert run.t.size == 32  # 0.105 s is past 31 / 300 = 0.1033 s


def test_the_log_and_the_truth_read_back(tmp_path, puma_run):
    run = puma_run
    names = run.robot.joint_names
    log = run.write_log(tmp_path / "run.csv")
    chunk = read_log(log, names)
    np.testing.assert_array_equal(chunk.t, run.t)
    for got, want in ((chunk.y1, run.y1), (chunk.y2, run.y2), (chunk.u, run.u_measured),
                      (chunk.qd, run.qd)):  # fmt: skip
        np.testing.assert_array_equal(got, want)  # repr-exact floats
    t, x = read_estimates(run.write_truth(tmp_path / "truth.csv"), names)
    np.testing.assert_array_equal(t, run.t)
    np.testing.assert_array_equal(x, run.x)
    with pytest.raises(ArgumentError, match="format must be one of csv, rosbag2, got 'hdf5'"):
        run.write_log(tmp_path / "run.h5", format="hdf5")


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_the_log_as_a_ros2_bag(tmp_path, puma_run, storage):
    run = puma_run
    bag = run.write_log(tmp_path / "bag", format="rosbag2", storage=storage)
    chunk = read_log(bag, run.robot.joint_names)
    # Stamps are whole nanoseconds: k ms is exact there, and back in seconds within rounding.
    np.testing.assert_allclose(chunk.t, run.t, rtol=0, atol=1e-15)
    for got, want in ((chunk.y1, run.y1), (chunk.y2, run.y2), (chunk.u, run.u_measured)):
        np.testing.assert_array_equal(got, want)  # float64 fields, as written
    with pytest.raises(ArgumentError, match=r"options \['storage'\] belong to rosbag2 logs"):
        run.write_log(tmp_path / "run.csv", storage="mcap")


def test_progress_bar(capsys):
    robot = flexobs.models.load("elastic_pendulum")
    record(robot, ZeroController(1), Sensors.ideal(100.0), 0.05, progress=True, seed=0)
    assert "6/6" in capsys.readouterr().err


def test_bad_arguments_are_refused(example2):
    robot, _, controller, x0, _ = example2
    ideal = Sensors.ideal(1000.0)
    with pytest.raises(ArgumentTypeError, match="robot must be an ElasticRobot, got str"):
        record("puma560", controller, ideal, 0.01)
    with pytest.raises(ArgumentTypeError, match="sensors must be a Sensors, got dict"):
        record(robot, controller, {"sample_rate": 1000.0}, 0.01)
    with pytest.raises(ArgumentTypeError, match=r"controller must have a torque\(t, q1"):
        record(robot, object(), ideal, 0.01)
    with pytest.raises(ArgumentError, match="controller is for 2 joints, the robot has 6"):
        record(robot, ZeroController(2), ideal, 0.01)
    with pytest.raises(ArgumentError, match=r"t_final must be positive and finite \[s\], got"):
        record(robot, controller, ideal, 0.0)
    with pytest.raises(ShapeError, match=r"x0 has shape \(12,\), expected \(24,\)"):
        record(robot, controller, ideal, 0.01, np.zeros(12))
    with pytest.raises(ArgumentError, match="seed must be a whole number >= 0, got -1"):
        record(robot, controller, ideal, 0.01, seed=-1)
    with pytest.raises(SensorError, match=r"'knee' that the robot does not have; its joints are "
                       r"joint1, joint2"):  # fmt: skip
        record(robot, controller, Sensors(1000.0, joints={"knee": {}}), 0.01)

    class Broken(ZeroController):
        def torque(self, t, q1, q1_dot, q2, q2_dot, out):
            out[:] = np.nan if t > 0.0015 else 0.0
            return out

    with pytest.raises(flexobs.SimulationError, match=r"torque at t = 0.002 s \(sample 2\)"):
        record(robot, Broken(6), ideal, 0.01, x0)


def test_a_one_second_puma_record_with_its_sensor_file(tmp_path, capsys):
    # The CLI path of Example 2: 1 s at 1 kHz through the PUMA's 14/17-bit encoders.
    log, truth = tmp_path / "e2.csv", tmp_path / "e2_truth.csv"
    code = main(["example2", "--case", "2", "--sensors", str(PUMA_SENSORS), "--log", str(log),
                 "--truth", str(truth), "--t-final", "1"])  # fmt: skip
    assert code == 0
    assert "1001 samples at 1000 Hz over 1 s" in capsys.readouterr().out
    robot = flexobs.models.load("puma560")
    sensors = Sensors.from_toml(PUMA_SENSORS)
    chunk = read_log(log, robot.joint_names)
    t, x = read_estimates(truth, robot.joint_names)
    np.testing.assert_array_equal(chunk.t, t)
    y1, y2, _ = sensors.measure(x[:, 0], x[:, 2], chunk.u, joint_names=robot.joint_names)
    np.testing.assert_array_equal(chunk.y1, y1)  # the log is the truth through the sensors
    np.testing.assert_array_equal(chunk.y2, y2)
    link, motor = sensors.equivalent_noise(robot.joint_names)
    assert np.all(np.abs(chunk.y1 - x[:, 0]) <= math.sqrt(12) / 2 * link + 1e-15)
    np.testing.assert_allclose(chunk.qd[:, 1], np.tanh(t / 2), rtol=0, atol=1e-15)  # Example 2
    assert np.max(np.abs(x[:, 0, 1] - chunk.qd[:, 1])) < 0.1  # the tracking loop tracks


def test_cli_simulate_records_a_log(tmp_path, capsys):
    sensors = tmp_path / "s.toml"
    Sensors(500.0, JointSensors(link_counts=4096), seed=1).to_toml(sensors)
    log, truth = tmp_path / "pend.csv", tmp_path / "truth.csv"
    code = main(["simulate", "elastic_pendulum", "--t-final", "0.2", "--amplitude", "0.3",
                 "--q0", "0.2", "--sensors", str(sensors), "--log", str(log), "--truth",
                 str(truth)])  # fmt: skip
    assert code == 0
    assert "101 samples at 500 Hz over 0.2 s, noise seed 1" in capsys.readouterr().out
    chunk = read_log(log, ("joint1",))
    t, x = read_estimates(truth, ("joint1",))
    np.testing.assert_array_equal(chunk.t, np.arange(101) / 500.0)
    step = 2 * math.pi / 4096
    np.testing.assert_array_equal(chunk.y1, np.rint(x[:, 0] / step) * step)
    np.testing.assert_allclose(chunk.qd[:, 0], 0.3 * np.tanh(t / 2), rtol=0, atol=1e-15)
    # Started at rest at q1 = 0.2 rad, the motor where the spring holds the link: K (q1 - q2) = h.
    robot = flexobs.models.load("elastic_pendulum")
    q2 = 0.2 + robot.h([0.2])[0] / robot.K[0, 0]
    np.testing.assert_allclose(x[0, :, 0], [0.2, 0.0, q2, 0.0], rtol=0, atol=1e-15)
    assert not list(tmp_path.glob("*.npz"))  # no observer run, no result file


def test_cli_writes_a_bag_for_a_log_not_named_csv(tmp_path, capsys):
    sensors = tmp_path / "s.toml"
    Sensors.ideal(1000.0).to_toml(sensors)
    bag = tmp_path / "pend_bag"
    assert main(["simulate", "elastic_pendulum", "--t-final", "0.05", "--sensors", str(sensors),
                 "--log", str(bag)]) == 0  # fmt: skip
    assert (bag / "metadata.yaml").is_file()
    assert read_log(bag, ("joint1",)).t.size == 51
    csv_anyway = tmp_path / "pend.log"
    assert main(["simulate", "elastic_pendulum", "--t-final", "0.05", "--sensors", str(sensors),
                 "--log", str(csv_anyway), "--log-format", "csv"]) == 0  # fmt: skip
    assert csv_anyway.read_text(encoding="utf-8").startswith("# flexobs sampled-data run")


def test_cli_example1_records_a_log(tmp_path, capsys):
    log = tmp_path / "e1.csv"
    ideal = tmp_path / "ideal.toml"
    Sensors.ideal(1000.0).to_toml(ideal)
    assert main(["example1", "--sensors", str(ideal), "--log", str(log), "--t-final", "0.3"]) == 0
    chunk = read_log(log, ("joint1",))
    robot, _, controller, x0, _ = example1_setup(1.0)
    run = record(robot, controller, Sensors.ideal(1000.0), 0.3, x0, reference=controller.reference)
    np.testing.assert_array_equal(chunk.y1, run.y1)
    np.testing.assert_array_equal(chunk.u, run.u)
    np.testing.assert_array_equal(chunk.qd, run.qd)


@pytest.mark.parametrize(
    ("arguments", "match"),
    [
        (["simulate", "elastic_pendulum", "--log", "{tmp}/l.csv"], "--log needs --sensors"),
        (["simulate", "elastic_pendulum", "--truth", "{tmp}/t.csv"], "--truth needs --sensors"),
        (["simulate", "elastic_pendulum", "--sensors", "{good}"], "--sensors needs --log LOG"),
        (["simulate", "elastic_pendulum", "--sensors", "{good}", "--log", "{tmp}/l.csv",
          "--method", "RK45"], "--method belongs to the observer's run"),
        (["simulate", "elastic_pendulum", "--sensors", "{good}", "--log", "{tmp}/l.csv",
          "--feedback", "estimate"], "--feedback belongs to the observer's run"),
        (["simulate", "elastic_pendulum", "--sensors", "{tmp}/none.toml", "--log",
          "{tmp}/l.csv"], "sensor file .*none.toml' does not exist"),
        (["simulate", "elastic_pendulum", "--sensors", "{puma}", "--log", "{tmp}/l.csv"],
         r"name joint\(s\) 'joint2', .* that the robot does not have; its joints are joint1"),
        (["example1", "--sensors", "{good}", "--log", "{tmp}/l.csv", "--html", "{tmp}/r.html"],
         "--html belongs to the observer's run"),
        (["example2", "--sensors", "{good}", "--log", "{tmp}"], "--log .* exists; a ROS 2 bag"),
    ],
)  # fmt: skip
def test_cli_refusals(tmp_path, capsys, arguments, match):
    good = tmp_path / "good.toml"
    Sensors.ideal(1000.0).to_toml(good)
    values = {"tmp": tmp_path, "good": good, "puma": PUMA_SENSORS}
    before = sorted(tmp_path.iterdir())
    assert main([argument.format(**values) for argument in arguments]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and error.startswith(f"flexobs {arguments[0]}: error: ")
    assert re.search(match, error), error
    assert sorted(tmp_path.iterdir()) == before  # nothing written
