"""The tracking controller: exact feedforward, stabilising feedback, its Jacobian."""

from __future__ import annotations

import numpy as np
import pytest

from flexobs import (
    FeedforwardController,
    Observer,
    ObserverGains,
    ParameterError,
    SigmoidReference,
    TrackingController,
    ZeroController,
    simulate,
)
from flexobs.simulation.controller import _two_mass_lqr


def _desired_state(controller, t=0.0):
    """(q1, q1', q2, q2') on the reference at time t: link on qd, motor on q2d."""
    reference = controller.reference.evaluate(t)
    desired = controller.desired(t)
    return np.concatenate([reference[0], reference[1], desired[0], desired[1]])


@pytest.mark.parametrize("robot_name", ["pendulum", "puma"])
def test_feedforward_alone_tracks_exactly_from_the_reference_state(robot_name, request):
    """Model (1) is flat in q1: started on the reference, the open-loop input keeps it there."""
    robot = request.getfixturevalue(robot_name)
    amplitude = np.zeros(robot.nv)
    amplitude[: min(3, robot.nv)] = 0.8
    reference = SigmoidReference(amplitude)
    controller = FeedforwardController(robot, reference)
    observer = Observer(robot, ObserverGains.paper(), reference)
    x0 = _desired_state(controller)
    result = simulate(observer, controller, 2.0, x0, np.zeros((4, robot.nv)))
    # Left alone the open loop is undamped, so errors do not decay: what remains is the
    # central-difference error of τd'' (O(h²), h = 1e-3 s) and the integrator's (rtol 1e-8).
    # 1e-5 rad is far below the 0.8 rad the links travel and the 1e-2 rad a wrong law gives.
    assert np.max(np.abs(result.x[:, 0])) < 1e-5


def test_zero_controller_does_not_track(pendulum):
    """Negative control for the test above: with u = 0 the pendulum stays near 0, not on qd."""
    reference = SigmoidReference([0.8])
    observer = Observer(pendulum, ObserverGains.paper(), reference)
    result = simulate(observer, ZeroController(1), 2.0, np.zeros(4), np.zeros((4, 1)))
    assert np.max(np.abs(result.x[:, 0])) > 0.3


def test_lqr_gains_stabilise_the_two_mass_model():
    link, stiffness, rotor = 0.4, 100.0, 0.02
    gains = _two_mass_lqr(link, stiffness, rotor, bandwidth=10.0)
    A = np.array(
        [
            [0, 1, 0, 0],
            [-stiffness / link, 0, stiffness / link, 0],
            [0, 0, 0, 1],
            [stiffness / rotor, 0, -stiffness / rotor, 0],
        ]
    )
    B = np.array([0, 0, 0, 1 / rotor])
    closed_loop = A - np.outer(B, gains)
    assert np.max(np.linalg.eigvals(closed_loop).real) < -0.1
    assert np.max(np.linalg.eigvals(A).real) > -1e-12  # open loop: undamped


def test_tracking_controller_recovers_from_rest(puma):
    reference = SigmoidReference([0, 1, 1, 0, 0, 0.0])
    controller = TrackingController(puma, reference)
    observer = Observer(puma, ObserverGains.example2(1), reference)
    result = simulate(observer, controller, 4.0, np.zeros(24), np.zeros((4, 6)))
    # starts at rest while qd'(0) = ½ on links 2, 3; the feedback removes that mismatch
    assert np.max(np.abs(result.x[-1, :2])) < 1e-4
    assert np.max(np.abs(result.x[:, 0])) < 0.05


def test_torque_jacobian_matches_finite_differences(puma):
    reference = SigmoidReference([0, 1, 1, 0, 0, 0.0])
    controller = TrackingController(puma, reference)
    rng = np.random.default_rng(7)
    state = rng.normal(size=24)
    t = 0.7
    jacobian = controller.torque_jacobian(t)

    def torque(s):
        return controller.torque(t, s[:6], s[6:12], s[12:18], s[18:], np.empty(6)).copy()

    numeric = np.empty_like(jacobian)
    for j in range(24):
        step = np.zeros(24)
        step[j] = 1e-6
        numeric[:, j] = (torque(state + step) - torque(state - step)) / 2e-6
    # u is affine in the state: central differences are exact up to rounding of |u| / 1e-6
    np.testing.assert_allclose(jacobian, numeric, atol=1e-6 * np.max(np.abs(jacobian)))


def test_controller_parameters_are_checked(pendulum):
    reference = SigmoidReference([1.0])
    with pytest.raises(ParameterError, match="bandwidth must be positive"):
        TrackingController(pendulum, reference, bandwidth=0.0)
    with pytest.raises(ParameterError, match="time_step must be positive"):
        FeedforwardController(pendulum, reference, time_step=-1.0)
