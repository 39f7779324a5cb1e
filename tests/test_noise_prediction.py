"""The predicted steady-state error of the sampled observer against simulated sensor runs."""

from __future__ import annotations

import numpy as np
import pytest

import flexobs
from flexobs.estimators import StreamingObserver
from flexobs.estimators.noise import predict_error
from flexobs.paper.examples import example1_setup, example2_setup
from flexobs.sensors import Sensors
from flexobs.simulation.sampled import record

SKIP = 0.5  # [s] after the start transient


@pytest.fixture(scope="module", params=["pendulum", "puma560"])
def run(request):
    """An ideal 1 kHz sampled-data run of an example: the truth the sensors read."""
    setup = (lambda: example1_setup(1.0)) if request.param == "pendulum" else (
        lambda: example2_setup(1))  # fmt: skip
    robot, observer, controller, x0, _ = setup()
    sensor_run = record(robot, controller, Sensors.ideal(1000.0), 2.5, x0, seed=0)
    return request.param, robot, observer, sensor_run


def _noise_response(robot, observer, sensor_run, sensors, seed, method="ab2"):
    """RMS per joint of (estimate from the sensors' readings) - (estimate from exact ones)."""
    streaming = StreamingObserver.from_observer(observer, method=method)
    t, q1, q2, u = sensor_run.t, sensor_run.x[:, 0], sensor_run.x[:, 2], sensor_run.u
    exact = streaming.run(t, q1, q2, u)
    y1, y2, u_read = sensors.measure(q1, q2, u, joint_names=robot.joint_names, seed=seed)
    noisy = StreamingObserver.from_observer(observer, method=method).run(t, y1, y2, u_read)
    late = t >= SKIP
    difference = noisy[late] - exact[late]
    return np.sqrt(np.mean(difference[:, 1] ** 2, axis=0)), np.sqrt(
        np.mean(difference[:, 3] ** 2, axis=0))  # fmt: skip


@pytest.mark.parametrize("method", ["ab2", "exponential"])
def test_white_noise_is_predicted_within_a_third(run, method):
    # Gaussian reading noise is exactly the white noise the prediction assumes; small enough
    # (1e-6 rad link, 1e-7 rad motor) that the observer stays linear. What is left: the
    # linearisation at the configurations of the run (every 100th sample) instead of along it,
    # and the finite run (2000 samples per joint): measured ratios 0.8-1.2 for either step;
    # allowed 0.67-1.5.
    name, robot, observer, sensor_run = run
    sensors = Sensors(1000.0, default={"link_noise": 1e-6, "motor_noise": 1e-7})
    link, motor = _noise_response(robot, observer, sensor_run, sensors, 5, method)
    prediction = predict_error(robot, observer.gains, sensors, method=method,
                               configurations=sensor_run.x[::100, 0])  # fmt: skip
    for simulated, predicted in ((link, prediction.link_rms), (motor, prediction.motor_rms)):
        ratio = simulated / predicted
        print(name, ratio)
        assert np.all((ratio > 0.67) & (ratio < 1.5)), ratio


@pytest.mark.parametrize("method", ["ab2", "exponential"])
def test_quantization_is_predicted_on_joints_that_move_and_bounded_on_those_that_rest(run, method):
    # Quantization is white only while a joint crosses counts quickly. Measured ratios
    # (simulated / white prediction) on the moving joints (the pendulum; PUMA joints 2, 3):
    # 0.53-1.1 (the pendulum slows to a crawl as it settles, when its reading error freezes);
    # allowed 0.4-1.5. A joint at rest reads a nearly constant error: its error is then that
    # of an offset, which the offset prediction (static gains times step/√12) bounds: measured
    # up to 0.7 of the larger of the two predictions on the PUMA's resting joints; allowed 1.5.
    name, robot, observer, sensor_run = run
    if name == "pendulum":
        sensors, moving = Sensors.quantized(1000.0, gear_ratios=50.0), [0]
    else:  # 14-bit link, 17-bit motor encoders and the AKB gear ratios
        sensors = Sensors.from_toml(
            flexobs.models.robot_urdf("puma560").with_name("puma560.sensors.toml"))  # fmt: skip
        moving = [1, 2]
    link, motor = _noise_response(robot, observer, sensor_run, sensors, 5, method)
    prediction = predict_error(robot, observer.gains, sensors, method=method,
                               configurations=sensor_run.x[::100, 0])  # fmt: skip
    for simulated, white, offset in (
        (link, prediction.link_rms, prediction.offset_link_rms),
        (motor, prediction.motor_rms, prediction.offset_motor_rms),
    ):
        ratio = simulated[moving] / white[moving]
        print(name, ratio, simulated / np.maximum(white, offset))
        assert np.all((ratio > 0.4) & (ratio < 1.5)), ratio
        assert np.all(simulated < 1.5 * np.maximum(white, offset)), (simulated, white, offset)


@pytest.mark.parametrize("method", ["ab2", "exponential"])
def test_offset_gains_are_the_steady_response_to_a_constant_encoder_offset(method):
    # A PUMA at rest at q, its link encoder of joint 2 reading 1e-6 rad high: the sampled
    # observer settles (slowest mode 1 s⁻¹: 20 s) at velocity errors equal to the offset gains'
    # column times 1e-6, to 1e-4 (what is left of the transient after 20 s is e^-20 of it, and
    # the offset's second-order effect 1e-6 relative; the gains are a mean over
    # configurations, so one configuration is given).
    robot, observer, *_ = example2_setup(1)
    q = np.array([0.1, -0.4, 0.6, 0.2, -0.3, 0.5])
    sensors = Sensors(1000.0)
    prediction = predict_error(robot, observer.gains, sensors, configurations=q[None],
                               method=method)  # fmt: skip
    streaming = StreamingObserver(robot, observer.gains, method=method)
    h, samples, offset = 1e-3, 20_000, 1e-6
    # The torque that holds the arm at rest at q: the springs carry gravity.
    q2 = q + np.linalg.solve(robot.K, robot.h(q))
    u = robot.K @ (q2 - q)
    y1 = np.tile(q, (samples, 1))
    y1[:, 1] += offset
    estimate = streaming.run(h * np.arange(samples), y1, np.tile(q2, (samples, 1)),
                             np.tile(u, (samples, 1)),
                             x_hat0=np.vstack([q, np.zeros(6), q2, np.zeros(6)]))  # fmt: skip
    np.testing.assert_allclose(estimate[-1, 1], prediction.offset_gains[0, 0][:, 1] * offset,
                               rtol=1e-4, atol=1e-6 * offset)  # fmt: skip
    np.testing.assert_allclose(estimate[-1, 3], prediction.offset_gains[1, 0][:, 1] * offset,
                               rtol=1e-4, atol=1e-6 * offset)  # fmt: skip


def test_bad_inputs_are_refused():
    robot, observer, *_ = example1_setup(1.0)
    with pytest.raises(flexobs.SensorError, match="elbow"):
        predict_error(robot, observer.gains, Sensors(1000.0, joints={"elbow": {"link_noise": 1.0}}))
    with pytest.raises(flexobs.ArgumentError, match="sample_period must be positive"):
        predict_error(robot, observer.gains, Sensors(1000.0), sample_period=0.0)
    with pytest.raises(flexobs.ArgumentError, match="unstable"):
        predict_error(robot, observer.gains, Sensors(10.0))  # 100 ms, beyond the 10 ms bound
