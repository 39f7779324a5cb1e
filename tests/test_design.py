"""Gain design for real sensors: constraints, predicted and simulated gains, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

import flexobs
from flexobs.compare import comparison_case, sensor_settings, through_sensors
from flexobs.compare.metrics import _estimate, velocity_errors
from flexobs.errors import ArgumentError, GainError, SensorError
from flexobs.estimators import design as design_module
from flexobs.estimators.catalogue import default_gains, make_estimator
from flexobs.estimators.design import GainDesign, design_gains
from flexobs.estimators.discrete import max_sample_period, sampled_configurations
from flexobs.estimators.noise import predict_error
from flexobs.model.reference import ConstantReference
from flexobs.simulation.sampled import record

H = 1e-3  # [s], the comparison's 1 kHz


@pytest.fixture(scope="module")
def pendulum_case():
    case = comparison_case("pendulum")
    run = record(case.robot, case.controller(case.reference), flexobs.Sensors.ideal(1000.0),
                 2.0, case.x0, reference=case.reference, seed=0)  # fmt: skip
    sensors = sensor_settings(case)["quantized"]
    return case, through_sensors(run, sensors, 0), sensors


@pytest.fixture(scope="module")
def puma_case():
    case = comparison_case("puma560")
    run = record(case.robot, case.controller(case.reference), flexobs.Sensors.ideal(1000.0),
                 1.5, case.x0, reference=case.reference, seed=0)  # fmt: skip
    sensors = sensor_settings(case)["quantized"]
    return case, through_sensors(run, sensors, 0), sensors


@pytest.fixture(scope="module")
def pendulum_design(pendulum_case):
    case, _, sensors = pendulum_case
    return design_gains(case.robot, sensors)


@pytest.fixture(scope="module")
def puma_design(puma_case):
    case, _, sensors = puma_case
    return design_gains(case.robot, sensors)


def check_conditions_17_22(robot, gains) -> None:
    """(17) in its general form and (22), recomputed independently of the gains' own checks."""
    m = gains.matrices(robot.K, robot.B3)
    P1, P3, P4 = (gains.matrix(name, robot.nv) for name in ("P1", "P3", "P4"))
    H11, H31, H32 = (gains.matrix(name, robot.nv) for name in ("H11", "H31", "H32"))
    # (17), against the general forms; exact up to rounding of one solve
    np.testing.assert_allclose(m.H21, P1, rtol=1e-12)
    np.testing.assert_allclose(m.H22, robot.K, rtol=1e-12)
    np.testing.assert_allclose(m.H12, -np.linalg.inv(P1) @ H31.T @ P3, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(
        m.H42, np.linalg.inv(P4) @ P3 - np.linalg.inv(robot.B3) @ robot.K, rtol=1e-9, atol=1e-9
    )
    assert not np.any(m.H41)
    # (22): Q1, Q2 positive definite; P's symmetric positive definite
    for matrix in (P1, P3, P4, H11.T @ P1 + P1 @ H11, H32.T @ P3 + P3 @ H32):
        assert np.min(np.linalg.eigvalsh(0.5 * (matrix + matrix.T))) > 0
    assert gains.k1 > 0 and gains.k2 > 0


def _check_constraints(robot, design: GainDesign, rate: float, h: float, margin: float) -> None:
    """(17), (22), the rate and the stable period, each recomputed independently."""
    gains = design.gains
    check_conditions_17_22(robot, gains)
    # the rate and the stability, from the noise prediction's recursion and the period bound
    again = predict_error(robot, gains, flexobs.Sensors.ideal(1.0 / h), sample_period=h)
    assert again.spectral_radius < 1.0
    assert again.slowest_rate >= rate
    assert design.rate >= rate
    observer = flexobs.Observer(robot, gains, ConstantReference(np.zeros(robot.nv)))
    assert max_sample_period(observer) >= h
    # the search asks stability at 1.25 h per joint; coupling may take a little of it
    assert design.max_sample_period >= margin * h


def _simulated(case, run, gains) -> tuple[np.ndarray, np.ndarray]:
    estimator = make_estimator("observer", case.robot, gains=gains, reference=case.reference)
    x_hat, _ = _estimate(estimator, run)
    errors = velocity_errors(run.t, x_hat, run.x, 0.5)
    return np.array(errors["link_rms_per_joint"]), np.array(errors["motor_rms_per_joint"])


# ---------------------------------------------------------------------- the per-joint model
def test_joint_model_equals_the_full_prediction_for_one_joint(pendulum_case):
    """For 1 DOF the search's own error recursion is the full one: same RMS as predict_error."""
    case, _, quantized = pendulum_case
    robot = case.robot
    rng = np.random.default_rng(3)
    noisy = flexobs.Sensors(1000.0, {"link_counts": 2**12, "motor_counts": 2**15,
                                     "link_noise": 1e-4, "torque_noise": 0.05}, {})  # fmt: skip
    for sensors in (quantized, noisy, quantized):
        gains = flexobs.ObserverGains(
            k1=float(rng.uniform(1, 50)), k2=float(rng.uniform(1, 50)),
            P1=float(rng.uniform(1, 200)), P3=float(rng.uniform(1, 200)),
            P4=float(rng.uniform(0.5, 2)), H11=float(rng.uniform(1, 100)),
            H31=float(rng.uniform(-5, 5)), H32=float(rng.uniform(1, 100)),
        )  # fmt: skip
        q = np.array([[rng.uniform(-1, 1)]])
        joint = design_module._joints(robot, sensors, np.vstack([q, q]))[0]
        mine = np.sqrt(design_module._paper_variances(gains, joint, 0, 1, H) / 2)
        full = predict_error(robot, gains, sensors, sample_period=H, configurations=q)
        # the doubling sums Φ^k over 400 s; the modes (rates > 0.5 1/s here) leave < 1e-100
        np.testing.assert_allclose(mine, [full.link_rms[0], full.motor_rms[0]], rtol=1e-8)


def test_joint_model_follows_the_coupled_puma_on_the_main_axes(puma_case):
    """diag(B1⁻¹) decouples the joints: within 20 % of the coupled prediction on joints 1-3
    (measured up to 13 % on joint 3; the wrist couples more, 30-40 % on joint 4)."""
    case, _, sensors = puma_case
    robot = case.robot
    gains = default_gains(robot)
    q = sampled_configurations(robot, 1, 5)[1:]
    joints = design_module._joints(robot, sensors, np.vstack([q, q]))
    full = predict_error(robot, gains, sensors, sample_period=H, configurations=q)
    for j in range(3):
        mine = np.sqrt(design_module._paper_variances(gains, joints[j], j, 6, H) / 2)
        np.testing.assert_allclose(mine, [full.link_rms[j], full.motor_rms[j]], rtol=0.2)


def test_joint_model_with_the_wrist_coupling_follows_the_designed_puma(puma_case, puma_design):
    """With designed gains the wrist's spring noise reaches the other links through B1⁻¹; with
    the per-joint model's cross term, joints 1-4 stay within a factor 0.75-2.5 of the coupled
    prediction (measured 0.84-2.0 at three configurations: the term errs on the high side on
    joint 2), the motor side within 1 %. Without the term joint 4 falls to ~0.5."""
    case, _, sensors = puma_case
    robot = case.robot
    gains = puma_design.gains
    q = sampled_configurations(robot, 1, 5)[1:]
    joints = design_module._joints(robot, sensors, np.vstack([q, q]), H)
    full = predict_error(robot, gains, sensors, sample_period=H, configurations=q)
    for j in range(4):
        mine = np.sqrt(design_module._paper_variances(gains, joints[j], j, 6, H) / 2)
        assert 0.75 < mine[0] / full.link_rms[j] < 2.5, j
        assert mine[1] == pytest.approx(full.motor_rms[j], rel=0.01)


# ---------------------------------------------------------------------- constraints
def test_pendulum_design_meets_every_constraint(pendulum_case, pendulum_design):
    _check_constraints(pendulum_case[0].robot, pendulum_design, 2.0, H, 1.24)  # 1 DOF: exact


def test_puma_design_meets_every_constraint(puma_case, puma_design):
    _check_constraints(puma_case[0].robot, puma_design, 2.0, H, 1.15)  # measured 1.248


def test_a_faster_rate_and_a_longer_period_are_met(pendulum_case):
    case, _, sensors = pendulum_case
    design = design_gains(case.robot, sensors, 2e-3, rate=15.0)
    _check_constraints(case.robot, design, 15.0, 2e-3, 1.24)
    assert design.sample_period == 2e-3


def test_designed_gains_are_per_joint_diagonal(puma_design):
    gains = puma_design.gains
    for name in ("P1", "P3", "P4", "H11", "H31", "H32"):
        assert np.shape(getattr(gains, name)) == (6,)
    assert np.all(np.asarray(gains.H11) > 0) and np.all(np.asarray(gains.H32) > 0)


# ---------------------------------------------------------------------- predicted and simulated
def test_pendulum_designed_gains_beat_the_paper(pendulum_case, pendulum_design):
    case, run, _ = pendulum_case
    design = pendulum_design
    # predicted: at least 10x on the link velocity, lower on the motor
    assert design.designed.link_rms[0] < 0.1 * design.paper.link_rms[0]
    assert design.designed.motor_rms[0] < design.paper.motor_rms[0]
    paper_link, paper_motor = _simulated(case, run, default_gains(case.robot))
    link, motor = _simulated(case, run, design.gains)
    # simulated on the quantized run: 10x too on the link (measured ~25x), lower on the motor
    assert link[0] < 0.1 * paper_link[0]
    assert motor[0] < paper_motor[0]


def test_puma_designed_gains_beat_the_paper(puma_case, puma_design):
    case, run, _ = puma_case
    design = puma_design
    # predicted: lower on every joint and velocity; 3x on links 1-3 (measured 5-10x)
    assert np.all(design.designed.link_rms < design.paper.link_rms)
    assert np.all(design.designed.motor_rms < design.paper.motor_rms)
    assert np.all(design.designed.link_rms[:3] < design.paper.link_rms[:3] / 3)
    paper_link, paper_motor = _simulated(case, run, default_gains(case.robot))
    link, motor = _simulated(case, run, design.gains)
    # simulated: the moving joints 2 and 3 at least 3x better on the link (measured 4-10x);
    # the RMS over all joints lower on both velocities
    assert np.all(link[1:3] < paper_link[1:3] / 3)
    assert np.sqrt(np.mean(link**2)) < np.sqrt(np.mean(paper_link**2))
    assert np.sqrt(np.mean(motor**2)) < np.sqrt(np.mean(paper_motor**2))


def test_report_names_joints_rates_and_period(puma_design):
    text = puma_design.report()
    for name in puma_design.joint_names:
        assert name in text
    assert f"{puma_design.rate:.3g}" in text
    assert f"{puma_design.max_sample_period:.4g}" in text
    assert "approximate" in text


# ---------------------------------------------------------------------- determinism and input
def test_same_seed_same_gains(pendulum_case, pendulum_design):
    case, _, sensors = pendulum_case
    again = design_gains(case.robot, sensors)
    assert again.gains.describe() == pendulum_design.gains.describe()


def test_unknown_joints_in_the_sensors(pendulum_case):
    robot = pendulum_case[0].robot
    sensors = flexobs.Sensors(1000.0, {"link_counts": 4096}, {"elbow": {"gear_ratio": 2.0}})
    with pytest.raises(SensorError, match="elbow"):
        design_gains(robot, sensors)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"rate": 0.0}, "rate must be a positive finite number"),
        ({"rate": -1.0}, "rate must be a positive finite number"),
        ({"rate": math.nan}, "rate must be a positive finite number"),
        ({"sample_period": 0.0}, "sample_period must be a positive finite number"),
        ({"sample_period": -1e-3}, "sample_period must be a positive finite number"),
        ({"budget": 2}, "budget must be a whole number of at least 8"),
        ({"period_margin": 0.5}, "period_margin must be at least 1"),
        ({"seed": 1.5}, "seed must be a whole number"),
    ],
)
def test_bad_arguments(pendulum_case, options, match):
    case, _, sensors = pendulum_case
    with pytest.raises(ArgumentError, match=match):
        design_gains(case.robot, sensors, **options)


def test_a_rate_no_gains_reach(pendulum_case):
    case, _, sensors = pendulum_case
    # At 1 kHz an AB2 mode decays by at most a factor of ~2 per sample: 1e5 1/s is out of reach.
    with pytest.raises(GainError, match=r"best rate found is [0-9.e+]+ 1/s"):
        design_gains(case.robot, sensors, rate=1e5, budget=16)


def test_discrete_moduli_are_those_of_the_ab2_error_map(pendulum_case):
    """The AB2 root moduli from the ξ-Jacobian's eigenvalues equal |eig Φ| of noise.py."""
    from flexobs.estimators.noise import error_dynamics

    robot = pendulum_case[0].robot
    gains = flexobs.ObserverGains(k1=30.0, k2=20.0, P1=400.0, P3=900.0, P4=2.0, H11=300.0,
                                  H31=-3.0, H32=150.0)  # fmt: skip
    observer = flexobs.Observer(robot, gains, ConstantReference(np.zeros(1)))
    for h in (1e-3, 4e-3):
        Phi, _, _, _, J = error_dynamics(observer, np.array([0.3]), h)
        mine = np.sort(design_module._ab2_moduli(np.linalg.eigvals(J), h))
        # the larger root of each pair: every other modulus of Φ's 8, sorted (rounding only)
        assert mine[-1] == pytest.approx(np.max(np.abs(np.linalg.eigvals(Phi))), rel=1e-9)


def test_search_coordinates_are_the_poles(pendulum_case):
    """θ = (ln ω, ln ζ) of each pair gives those poles (H31 = 0: the pairs decouple)."""
    case, _, sensors = pendulum_case
    joint = design_module._joints(case.robot, sensors, np.zeros((2, 1)))[0]
    theta = np.array([[math.log(300.0), math.log(0.7), math.log(80.0), math.log(1.5), 0.0, 0.4]])
    row = design_module._gains_from_poles(theta, 5.0, 7.0, joint)
    A, _ = design_module._joint_matrices(row, 5.0, 7.0, joint, 0)
    link = np.linalg.eigvals(A[0, :2, :2])
    motor = np.linalg.eigvals(A[0, 2:, 2:])
    # products and sums of the roots: ω² and 2 ζ ω (rounding only)
    assert np.prod(link).real == pytest.approx(300.0**2, rel=1e-12)
    assert -np.sum(link).real == pytest.approx(2 * 0.7 * 300.0, rel=1e-12)
    assert np.prod(motor).real == pytest.approx(80.0**2, rel=1e-12)
    assert -np.sum(motor).real == pytest.approx(2 * 1.5 * 80.0, rel=1e-12)


def test_a_coupled_robot_that_misses_is_refused(pendulum_case, monkeypatch):
    """The full-robot check is not skipped: a stable period below h raises GainError."""
    case, _, sensors = pendulum_case
    monkeypatch.setattr(design_module, "max_sample_period", lambda *args, **kwargs: 1e-4)
    with pytest.raises(GainError, match="miss on the coupled robot"):
        design_gains(case.robot, sensors, budget=16)


def test_a_larger_period_margin_is_kept(pendulum_case):
    """period_margin = 2: the 1-DOF design is stable up to twice the period (exact for 1 DOF)."""
    case, _, sensors = pendulum_case
    design = design_gains(case.robot, sensors, period_margin=2.0, budget=64)
    assert design.max_sample_period >= 1.99 * H  # the period bound's bisection: 1e-12 relative


def test_the_per_joint_gravity_stiffness_is_that_of_the_arm_at_rest():
    # At rest the springs hold the links (ElasticRobot.rest_state): the torque on the links is
    # h(q0), and the per-joint model's gravity stiffness is ∂FD_j/∂q_j at that torque, checked
    # by central differences of ABA (step 1e-6 rad: truncation ~1e-12 relative, rounding
    # ~1e-10 of accelerations up to 1e4 rad/s² per rad).
    robot = flexobs.models.load("puma560")
    q0 = np.array([0.2, -0.6, 0.9, 0.3, -0.5, 0.4])
    sensors = flexobs.Sensors.from_toml(flexobs.models.robot_urdf("puma560").with_name(
        "puma560.sensors.toml"))  # fmt: skip
    joints = design_module._joints(robot, sensors, np.vstack([q0, q0]))
    hold = robot.rest_state(q0)[1]
    step = 1e-6
    for j, joint in enumerate(joints):
        dq = np.zeros(6)
        dq[j] = step
        expected = (robot.fd(q0 + dq, np.zeros(6), hold)[j]
                    - robot.fd(q0 - dq, np.zeros(6), hold)[j]) / (2 * step)  # fmt: skip
        np.testing.assert_allclose(joint.gravity, expected, rtol=1e-5, atol=1e-6)
