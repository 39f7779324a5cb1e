"""The walk-through of the README on robots of example-robot-data: elastic parameters given in
Python, a run recorded through sensors and written as a log, ``flexobs estimate`` on it."""

from __future__ import annotations

import numpy as np
import pytest

import flexobs
from flexobs.cli import main
from flexobs.io.logs import read_estimates
from flexobs.sensors import Sensors
from flexobs.simulation.sampled import record

SKIP = 0.5  # [s]

# Elastic parameters in Python, per joint: stiff main axes, softer wrists [N·m/rad, kg·m²].
ROBOTS = {
    "ur5": ([2e4, 2e4, 1e4, 3e3, 3e3, 3e3], [0.8, 0.8, 0.5, 0.1, 0.1, 0.1]),
    # The Panda's finger joint is prismatic [N/m, kg] (the second finger mimics it and is
    # frozen).
    "panda": ([1e4, 1e4, 1e4, 1e4, 3e3, 3e3, 3e3, 2e3], [0.5, 0.5, 0.5, 0.5, 0.1, 0.1, 0.1, 0.05]),
}


def _recorded(name, tmp_path, sensors):
    stiffness, rotor_inertia = ROBOTS[name]
    robot = flexobs.models.example_robot(name, stiffness, rotor_inertia)
    n = robot.nv
    amplitude = np.where(np.array(robot.joint_types) == "revolute", 0.4, 0.0)
    reference = flexobs.SigmoidReference(amplitude)
    controller = flexobs.TrackingController(robot, reference)
    # Started on the reference, qd(0) = 0 and qd'(0) = amplitude / 2, so that the tracking
    # controller does not kick it; the motors where the springs hold the links against
    # gravity: q2 = q1 + K⁻¹ g(q1).
    q1, velocity = np.zeros(n), reference.evaluate(0.0)[1]
    q2 = q1 + np.linalg.solve(robot.K, robot.h(q1))
    x0 = np.concatenate([q1, velocity, q2, velocity])
    run = record(robot, controller, sensors, 1.5, x0, reference=reference, seed=7)
    log, truth = tmp_path / f"{name}.csv", tmp_path / f"{name}-truth.csv"
    run.write_log(log)
    run.write_truth(truth)
    return robot, log, truth, stiffness, rotor_inertia


def _estimate(name, robot, log, stiffness, rotor_inertia, out, *extra):
    argv = [
        "estimate",
        "--robot",
        name,
        "--stiffness",
        *map(str, stiffness),
        "--rotor-inertia",
        *map(str, rotor_inertia),
        str(log),
        "--out",
        str(out),
        *extra,
    ]
    assert main(argv) == 0
    return read_estimates(out, robot.joint_names)


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_estimate_converges_on_a_log_of_an_example_robot_data_arm(name, tmp_path):
    robot, log, truth, stiffness, rotor_inertia = _recorded(name, tmp_path, Sensors.ideal(1000.0))
    t, x = _estimate(name, robot, log, stiffness, rotor_inertia, tmp_path / "est.csv")
    true_t, true_x = read_estimates(truth, robot.joint_names)
    late = t >= SKIP
    error = x[late] - true_x[late]
    rms = np.sqrt(np.mean(error**2, axis=0))
    speed = np.abs(true_x[:, 1]).max()
    # Exact samples at 1 kHz: the estimate converges from rest to within the discretisation
    # error (the held torque steps excite elastic modes between samples): measured RMS up to
    # 0.4 % and peaks up to 0.55 % of the peak link speed (0.2 rad/s); allowed 1 % and 2 %.
    assert rms[[1, 3]].max() < 0.01 * speed, (rms, speed)
    assert np.abs(error[:, [1, 3]]).max() < 0.02 * speed


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_quantized_encoders_on_an_example_robot_data_arm(name, tmp_path):
    # 14-bit link and 17-bit motor encoders behind a 100:1 gear. The paper's gains (25)
    # amplify the quantization of the measured deflection y1 - y2 through K (10.2, 10.4),
    # most on the light wrists: measured RMS link-velocity errors 0.012-0.04 rad/s on the main
    # axes and up to 0.12 rad/s (Panda joint 7), against 0.014 rad/s for the finite
    # differences. Allowed: three times those; the estimate stays bounded and converges.
    sensors = Sensors.quantized(1000.0, gear_ratios=100.0)
    robot, log, truth, stiffness, rotor_inertia = _recorded(name, tmp_path, sensors)
    true_t, true_x = read_estimates(truth, robot.joint_names)
    late = true_t >= SKIP
    for estimator, bound in (("observer", 0.4), ("finite-difference", 0.045)):
        t, x = _estimate(
            name, robot, log, stiffness, rotor_inertia, tmp_path / "e.csv", "--estimator", estimator
        )
        rms = np.sqrt(np.mean((x[late, 1] - true_x[late, 1]) ** 2, axis=0))
        assert rms.max() < bound, (estimator, rms)
