"""Tests of the sensor model: quantization, noise, delay, the TOML file and every refusal."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

import flexobs.sensors as sensors_module
from flexobs.errors import ArgumentTypeError, SensorError, ShapeError
from flexobs.sensors import JointSensors, Sensors

REPO = Path(__file__).resolve().parent.parent
NAMES = ("shoulder", "elbow", "wrist")
#: Per-joint encoders of a three-joint robot whose last joint is prismatic.
TYPES = ("revolute", "revolute", "prismatic")
GEARS = {"shoulder": 62.61, "elbow": 107.8}  # wrist keeps the default ratio 3.0


def three_joint_sensors(**top) -> Sensors:
    return Sensors(
        1000.0,
        JointSensors(link_counts=4096, motor_counts=8192, gear_ratio=3.0),
        {
            "shoulder": {"gear_ratio": GEARS["shoulder"], "link_counts": 16384},
            "elbow": {"gear_ratio": GEARS["elbow"]},
        },
        **top,
    )


def expected_steps():
    """Steps written out by hand from the module docstring's definitions."""
    link = np.array([2 * math.pi / 16384, 2 * math.pi / 4096, 1.0 / 4096])  # prismatic: per metre
    motor = np.array(
        [2 * math.pi / (8192 * 62.61), 2 * math.pi / (8192 * 107.8), 1.0 / (8192 * 3.0)]
    )
    return link, motor


def test_steps_follow_counts_gear_ratios_and_joint_types():
    arrays = three_joint_sensors().for_joints(NAMES, TYPES)
    link, motor = expected_steps()
    np.testing.assert_allclose(arrays.link_step, link, rtol=1e-15)  # same formula, rounding only
    np.testing.assert_allclose(arrays.motor_step, motor, rtol=1e-15)
    exact = Sensors.ideal(500.0).for_joints(NAMES)
    assert np.all(exact.link_step == 0) and np.all(exact.motor_step == 0)


def test_values_on_a_count_read_exactly():
    rng = np.random.default_rng(1)
    link, motor = expected_steps()
    counts = rng.integers(-200000, 200000, size=(500, 3))
    q1 = counts * link
    q2 = counts * motor
    y1, y2, _ = three_joint_sensors().measure(
        q1, q2, np.zeros_like(q1), joint_names=NAMES, joint_types=TYPES, seed=0
    )
    np.testing.assert_array_equal(y1, q1)
    np.testing.assert_array_equal(y2, q2)


def test_quantization_error_is_uniform_within_half_a_step():
    rng = np.random.default_rng(2)
    samples = 40000
    q1 = rng.uniform(-4.0, 4.0, size=(samples, 3))
    q2 = q1 + rng.uniform(-0.01, 0.01, size=(samples, 3))
    y1, y2, _ = three_joint_sensors().measure(
        q1, q2, np.zeros_like(q1), joint_names=NAMES, joint_types=TYPES, seed=0
    )
    for reading, truth, step in zip((y1, y2), (q1, q2), expected_steps(), strict=True):
        error = reading - truth
        # Within half a step, plus the rounding of q / step and back (|q| <= 4.01, eps 2.2e-16).
        assert np.all(np.abs(error) <= step / 2 + 4.01 * 4e-16)
        # On the count grid: reading / step is a whole number up to that rounding.
        ratio = reading / step
        np.testing.assert_allclose(ratio, np.rint(ratio), rtol=0, atol=1e-6)
        # Uniform: standard deviation step / sqrt(12); the sample estimate of N = 4e4 uniform
        # draws has a relative spread of about 0.45 %, so 3 % is over 6 standard deviations.
        np.testing.assert_allclose(error.std(axis=0), step / math.sqrt(12), rtol=0.03)
        # Zero mean: the mean's standard deviation is step / sqrt(12 N) = 0.0014 step.
        assert np.all(np.abs(error.mean(axis=0)) < 0.01 * step)


def test_noise_has_the_stated_standard_deviation_and_is_seeded():
    sigma_link = np.array([1e-3, 2e-3, 5e-4])
    sigma_motor = np.array([3e-4, 1e-5, 7e-4])
    sigma_torque = np.array([0.5, 0.05, 2.0])
    sensors = Sensors(
        1000.0,
        joints={
            name: {"link_noise": a, "motor_noise": b, "torque_noise": c}
            for name, a, b, c in zip(NAMES, sigma_link, sigma_motor, sigma_torque, strict=True)
        },
    )
    samples = 30000
    rng = np.random.default_rng(3)
    q1, q2, u = rng.uniform(-1, 1, size=(3, samples, 3))
    y1, y2, u_measured = sensors.measure(q1, q2, u, joint_names=NAMES, seed=11)
    for reading, truth, sigma in ((y1, q1, sigma_link), (y2, q2, sigma_motor),
                                  (u_measured, u, sigma_torque)):  # fmt: skip
        error = reading - truth
        # Sample std of N = 3e4 normal draws: relative spread 1/sqrt(2N) = 0.41 %; 3 % is 7 of it.
        np.testing.assert_allclose(error.std(axis=0), sigma, rtol=0.03)
        assert np.all(np.abs(error.mean(axis=0)) < 5 * sigma / math.sqrt(samples))  # 5 sigma
    # Independent of each other: correlations of 3e4 draws spread by 1/sqrt(N) = 0.006.
    errors = [(y1 - q1)[:, 0], (y2 - q2)[:, 0], (u_measured - u)[:, 0]]
    correlation = np.corrcoef(errors)
    assert np.all(np.abs(correlation[np.triu_indices(3, 1)]) < 0.04)
    again = sensors.measure(q1, q2, u, joint_names=NAMES, seed=11)
    for first, second in zip((y1, y2, u_measured), again, strict=True):
        np.testing.assert_array_equal(first, second)
    other = sensors.measure(q1, q2, u, joint_names=NAMES, seed=12)
    assert not np.array_equal(other[0], y1)
    generator = sensors.measure(q1, q2, u, joint_names=NAMES, rng=np.random.default_rng(11))
    np.testing.assert_array_equal(generator[0], y1)  # a generator of the same seed: same draws


def test_the_description_seed_is_used_and_each_noise_keeps_its_draws():
    q = np.zeros((50, 3))
    seeded = Sensors(100.0, {"link_noise": 1e-3, "motor_noise": 1e-3}, seed=5)
    first = seeded.measure(q, q, q, joint_names=NAMES)
    np.testing.assert_array_equal(first[0], seeded.measure(q, q, q, joint_names=NAMES)[0])
    np.testing.assert_array_equal(first[0], seeded.measure(q, q, q, joint_names=NAMES, seed=5)[0])
    # Changing the link noise changes neither the motor draws nor the torque draws.
    louder = Sensors(100.0, {"link_noise": 5e-3, "motor_noise": 1e-3}, seed=5)
    second = louder.measure(q, q, q, joint_names=NAMES)
    np.testing.assert_array_equal(second[1], first[1])
    np.testing.assert_allclose(second[0], 5 * first[0], rtol=1e-15)


def test_quantization_comes_before_the_noise():
    # With noise, the reading is the quantized value plus the noise draw (module docstring).
    link, motor = expected_steps()
    q1 = np.full((20, 3), 0.3 * link)  # 0.3 step: quantizes to 0
    noisy = three_joint_sensors().default.replace({"link_noise": 1e-7})
    sensors = Sensors(1000.0, noisy, three_joint_sensors().joints)
    y1, _, _ = sensors.measure(q1, q1, q1, joint_names=NAMES, joint_types=TYPES, seed=4)
    draws = np.random.default_rng(4).standard_normal((3, 20, 3))[0] * 1e-7
    np.testing.assert_allclose(y1, draws, rtol=0, atol=1e-22)  # 0 + noise, rounding only


def test_delay_shifts_the_positions_not_the_torque():
    rng = np.random.default_rng(5)
    q1, q2, u = rng.normal(size=(3, 12, 3))
    plain = Sensors(1000.0).measure(q1, q2, u, joint_names=NAMES)
    late = Sensors(1000.0, delay=3).measure(q1, q2, u, joint_names=NAMES)
    for now, delayed in zip(plain[:2], late[:2], strict=True):
        np.testing.assert_array_equal(delayed[3:], now[:-3])  # row k shows row k - 3
        np.testing.assert_array_equal(delayed[:3], np.repeat(now[:1], 3, axis=0))
    np.testing.assert_array_equal(late[2], u)
    longer = Sensors(1000.0, delay=40).measure(q1, q2, u, joint_names=NAMES)
    np.testing.assert_array_equal(longer[0], np.repeat(q1[:1], 12, axis=0))


def test_delay_applies_to_the_noisy_readings():
    q = np.zeros((10, 3))
    sensors = Sensors(100.0, {"link_noise": 1.0}, delay=2, seed=9)
    y1 = sensors.measure(q, q, q, joint_names=NAMES)[0]
    fresh = Sensors(100.0, {"link_noise": 1.0}, seed=9).measure(q, q, q, joint_names=NAMES)[0]
    np.testing.assert_array_equal(y1[2:], fresh[:-2])


def test_equivalent_noise_matches_the_measured_error():
    noisy = Sensors(
        1000.0,
        JointSensors(link_counts=1024, motor_counts=512, gear_ratio=2.0, link_noise=2e-3),
        {"elbow": {"motor_noise": 5e-3}},
    )
    link_step = 2 * math.pi / 1024
    motor_step = 2 * math.pi / (512 * 2.0)
    link, motor = noisy.equivalent_noise(NAMES)
    np.testing.assert_allclose(link, math.sqrt(link_step**2 / 12 + 2e-3**2), rtol=1e-14)
    np.testing.assert_allclose(
        motor,
        [motor_step / math.sqrt(12), math.hypot(motor_step / math.sqrt(12), 5e-3),
         motor_step / math.sqrt(12)],
        rtol=1e-14,
    )  # fmt: skip
    rng = np.random.default_rng(6)
    q = rng.uniform(-3, 3, size=(40000, 3))
    y1, y2, _ = noisy.measure(q, q, q, joint_names=NAMES, seed=1)
    # RMS of 4e4 draws: relative spread below 0.5 %; 3 % is over 6 of it.
    np.testing.assert_allclose(np.sqrt(np.mean((y1 - q) ** 2, axis=0)), link, rtol=0.03)
    np.testing.assert_allclose(np.sqrt(np.mean((y2 - q) ** 2, axis=0)), motor, rtol=0.03)


def test_joint_tables_override_only_their_keys():
    sensors = three_joint_sensors()
    shoulder = sensors.joint("shoulder")
    assert shoulder.link_counts == 16384 and shoulder.gear_ratio == GEARS["shoulder"]
    assert shoulder.motor_counts == 8192  # from [default]
    assert sensors.joint("wrist") == sensors.default


def test_quantized_constructor():
    sensors = Sensors.quantized(1000.0, gear_ratios={"elbow": 50.0})
    arrays = sensors.for_joints(NAMES)
    np.testing.assert_allclose(arrays.link_step, 2 * math.pi / 2**14, rtol=1e-15)
    np.testing.assert_allclose(
        arrays.motor_step, 2 * math.pi / (2**17 * np.array([1.0, 50.0, 1.0])), rtol=1e-15
    )
    one_ratio = Sensors.quantized(2000.0, 10, 12, gear_ratios=4.0).for_joints(NAMES)
    np.testing.assert_allclose(one_ratio.motor_step, 2 * math.pi / (2**12 * 4.0), rtol=1e-15)
    np.testing.assert_allclose(one_ratio.link_step, 2 * math.pi / 2**10, rtol=1e-15)
    assert Sensors.quantized(2000.0).sample_period == 1 / 2000.0


def test_toml_round_trip(tmp_path):
    sensors = three_joint_sensors(delay=2, seed=17)
    written = sensors.to_toml(tmp_path / "s.toml")
    assert Sensors.from_toml(written) == sensors
    assert Sensors.from_dict(sensors.describe()) == sensors
    odd = Sensors(250.0, {"link_noise": 1e-4}, {"arm.joint 1": {"gear_ratio": 2.5}})
    assert Sensors.from_toml(odd.to_toml(tmp_path / "odd.toml")) == odd


def test_the_documented_example_reads():
    block = re.search(r":\n\n((?:    .*\n)+)", sensors_module.__doc__).group(1)  # the TOML
    document = "\n".join(line[4:] for line in block.splitlines())
    sensors = Sensors.from_dict(sensors_module.tomllib.loads(document))  # tomli on 3.10
    assert sensors.sample_rate == 1000.0 and sensors.delay == 0 and sensors.seed == 0
    assert sensors.default == JointSensors(16384, 131072, 1.0, 0.0, 0.0, 0.0)
    assert sensors.joint("joint1").gear_ratio == 62.61


def test_puma560_sensor_file():
    import flexobs

    robot = flexobs.models.load("puma560")
    sensors = Sensors.from_toml(REPO / "urdf" / "puma560.sensors.toml")
    assert sensors.sample_rate == 1000.0
    assert set(sensors.joints) == set(robot.joint_names)
    akb = [62.6111, 107.815, 53.7063, 76.0364, 71.923, 76.686]  # |G| of the AKB table
    arrays = sensors.for_joints(robot.joint_names, robot.joint_types)
    np.testing.assert_allclose(arrays.link_step, 2 * math.pi / 2**14, rtol=1e-15)
    np.testing.assert_allclose(arrays.motor_step, 2 * math.pi / (2**17 * np.array(akb)),
                               rtol=1e-15)  # fmt: skip


# ------------------------------------------------------------------ refusals
@pytest.mark.parametrize(
    ("document", "match"),
    [
        ({"sample_rate": 1000.0, "rate": 1}, r"unknown key\(s\) 'rate'; valid keys are "
         r"sample_rate, delay, seed, default, joints"),
        ({}, "has no sample_rate"),
        ({"sample_rate": 0.0}, r"sample_rate must be positive \[Hz\], got 0.0"),
        ({"sample_rate": -5}, "sample_rate must be positive"),
        ({"sample_rate": "fast"}, "sample_rate must be a positive finite number"),
        ({"sample_rate": math.inf}, "sample_rate must be a positive finite number"),
        ({"sample_rate": True}, "sample_rate must be a positive finite number"),
        ({"sample_rate": 1e3, "delay": 1.5}, r"delay must be a whole number .*got 1.5"),
        ({"sample_rate": 1e3, "delay": 2.0}, r"delay must be a whole number .*got 2.0"),
        ({"sample_rate": 1e3, "delay": -1}, r"delay must be zero or positive .*got -1"),
        ({"sample_rate": 1e3, "seed": -3}, r"seed must be zero or positive"),
        ({"sample_rate": 1e3, "default": {"link_count": 5}}, r"\[default\] has unknown key\(s\) "
         r"'link_count'; valid keys are link_counts, motor_counts, gear_ratio, link_noise"),
        ({"sample_rate": 1e3, "default": {"link_counts": 0}}, r"\[default\]: link_counts must "
         r"be positive \(counts per revolution\), got 0"),
        ({"sample_rate": 1e3, "default": {"motor_counts": -8}}, "motor_counts must be positive"),
        ({"sample_rate": 1e3, "default": {"gear_ratio": -62.6}}, r"gear_ratio must be positive "
         r"\(motor-shaft revolutions per revolution of q2\), got -62.6"),
        ({"sample_rate": 1e3, "default": {"link_noise": -1e-3}}, r"link_noise must be zero or "
         r"positive \[rad or m\] \(a standard deviation\), got -0.001"),
        ({"sample_rate": 1e3, "default": {"torque_noise": "x"}}, "torque_noise must be a finite"),
        ({"sample_rate": 1e3, "joints": {"j1": {"motor_noise": -2.0}}}, r"\[joints.j1\]: "
         r"motor_noise must be zero or positive"),
        ({"sample_rate": 1e3, "joints": {"j1": {"ratio": 2.0}}}, r"\[joints.j1\] has unknown "
         r"key\(s\) 'ratio'"),
        ({"sample_rate": 1e3, "joints": {"j1": 3.0}}, "one table per joint"),
        ({"sample_rate": 1e3, "default": 3.0}, r"\[default\] must be a table"),
    ],
)  # fmt: skip
def test_bad_descriptions_are_refused(document, match):
    with pytest.raises(SensorError, match=match):
        Sensors.from_dict(document)


def test_unknown_joint_names_are_refused_when_resolved():
    sensors = Sensors(1000.0, joints={"elbow": {}, "knee": {"gear_ratio": 2.0}})
    with pytest.raises(SensorError, match=r"name joint\(s\) 'knee' that the robot does not have; "
                       r"its joints are shoulder, elbow, wrist"):  # fmt: skip
        sensors.for_joints(NAMES)
    q = np.zeros((3, 3))
    with pytest.raises(SensorError, match="'knee'"):
        sensors.measure(q, q, q, joint_names=NAMES)


def test_bad_files_are_refused(tmp_path):
    with pytest.raises(SensorError, match="sensor file .*missing.toml' does not exist"):
        Sensors.from_toml(tmp_path / "missing.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("sample_rate = = 3\n", encoding="utf-8")
    with pytest.raises(SensorError, match="broken.toml' is not a readable TOML file"):
        Sensors.from_toml(broken)
    bad = tmp_path / "bad.toml"
    bad.write_text("sample_rate = 1000.0\n[default]\ngear_ratio = 0\n", encoding="utf-8")
    with pytest.raises(SensorError, match=r"sensor file .*bad.toml': \[default\]: gear_ratio"):
        Sensors.from_toml(bad)


def test_bad_measure_arguments_are_refused():
    q = np.zeros((4, 3))
    sensors = Sensors(100.0)
    with pytest.raises(ShapeError, match=r"q2 has shape \(4, 2\), expected \(4, 3\)"):
        sensors.measure(q, q[:, :2], q)
    with pytest.raises(ShapeError, match=r"q1 has shape \(3,\), expected \(N, n\)"):
        sensors.measure(q[0], q[0], q[0])
    with pytest.raises(SensorError, match="u holds non-finite values"):
        sensors.measure(q, q, np.full((4, 3), np.nan))
    with pytest.raises(ShapeError, match="joint_names has 2 names, expected 3"):
        sensors.measure(q, q, q, joint_names=["a", "b"])
    with pytest.raises(SensorError, match="joint_types must be 3 of 'revolute' or 'prismatic'"):
        sensors.measure(q, q, q, joint_types=["revolute", "helical", "revolute"])
    with pytest.raises(ArgumentTypeError, match="rng must be a numpy.random.Generator"):
        sensors.measure(q, q, q, rng=3)
    with pytest.raises(ArgumentTypeError, match="default must be a JointSensors"):
        Sensors(100.0, default=5)
    with pytest.raises(SensorError, match="link_bits must be a whole number from 1 to 62"):
        Sensors.quantized(100.0, link_bits=0)
    with pytest.raises(SensorError, match="JointSensors: gear_ratio must be positive"):
        JointSensors(gear_ratio=0.0)
