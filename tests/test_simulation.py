"""simulate and ClosedLoop: the integrator choice, its counts and accuracy, the fused right-hand
side, the feedforward's derivatives and the convention for initial states."""

from __future__ import annotations

import numpy as np
import pytest

import flexobs
from flexobs import (
    ArgumentError,
    FeedforwardController,
    Observer,
    ObserverGains,
    SigmoidReference,
    TrackingController,
    simulate,
)
from flexobs.paper.examples import example1_setup, example2_setup
from flexobs.simulation.closed_loop import ClosedLoop
from flexobs.simulation.integrator import (
    DAMPED_RATIO,
    EXPLICIT_BUDGET,
    METHODS,
    STABILITY_STEP,
    choose_method,
    spectrum_summary,
)


def _ur5_setup(ur5, t_final=5.0):
    """The bench's UR5 run: paper gains (25), sigmoid on joints 2 and 3, tracking controller."""
    reference = SigmoidReference([0.0, 0.5, 0.5, 0.0, 0.0, 0.0])
    observer = Observer(ur5, ObserverGains.paper(), reference)
    controller = TrackingController(ur5, reference)
    return observer, controller, np.zeros(4 * ur5.nv), t_final


def _initial_ode_state(observer, x0, x_hat0=None):
    n = observer.n
    return np.concatenate([x0, observer.initial_state(0.0, x_hat0, x0[:n], x0[2 * n : 3 * n])])


class _OpaqueTracking(TrackingController):
    """The same law, hidden behind torque(): forces ClosedLoop's general (unfused) path."""

    def affine_gain(self):
        return None

    def torque_jacobian(self, t):
        return -self._gain


# ---------------------------------------------------------------------------------- method choice
def test_auto_picks_an_explicit_method_for_the_ur5(ur5):
    observer, controller, x0, t_final = _ur5_setup(ur5)
    loop = ClosedLoop(ur5, observer, controller)
    method, reason, _ = choose_method("auto", loop, _initial_ode_state(observer, x0), t_final)
    assert method == "DOP853", reason
    assert "rho" in reason


def test_auto_stays_explicit_where_the_fast_modes_are_oscillations():
    """PUMA wrist modes near 800 Hz, excited by the tracking transient: every method must follow
    them, so rho t_final beyond the explicit budget alone does not make Radau worth it."""
    robot, observer, controller, x0, x_hat0 = example2_setup(1)
    loop = ClosedLoop(robot, observer, controller)
    s0 = _initial_ode_state(observer, x0, x_hat0)
    spectral_radius, oscillation = spectrum_summary(loop, s0)
    assert spectral_radius * 10.0 > EXPLICIT_BUDGET  # stiff by the span...
    assert spectral_radius < DAMPED_RATIO * oscillation  # ...but through an oscillation
    assert choose_method("auto", loop, s0, 10.0)[0] == "DOP853"
    # the elastic modes are the plant's: square roots of the generalised eigenvalues of the
    # two-mass stiffness and inertia at q = 0; the controller moves the fastest a little
    n = robot.nv
    inertia = np.block([[robot.B1(np.zeros(n)), np.zeros((n, n))], [np.zeros((n, n)), robot.B3]])
    stiffness = np.block([[robot.K, -robot.K], [-robot.K, robot.K]])
    fastest = np.sqrt(np.max(np.linalg.eigvals(np.linalg.solve(inertia, stiffness)).real))
    assert abs(oscillation - fastest) < 0.05 * fastest


def test_auto_picks_an_implicit_method_for_a_stiff_damped_loop(pendulum):
    """k1 = 1e5: the link-velocity error decays at about 1e5 1/s, far faster than the 12 Hz
    spring; Radau steps over it (0.7 s against 13 s for DOP853 when this was written)."""
    reference = SigmoidReference([1.0])
    observer = Observer(pendulum, ObserverGains(k1=1e5, k2=10.0), reference)
    loop = ClosedLoop(pendulum, observer, TrackingController(pendulum, reference))
    s0 = _initial_ode_state(observer, np.zeros(4))
    method, reason, cap = choose_method("auto", loop, s0, 2.0)
    assert method == "Radau", reason
    assert "stiff" in reason
    # over a span short enough for the explicit budget, explicit again
    spectral_radius, _ = spectrum_summary(loop, s0)
    assert choose_method("auto", loop, s0, 0.5 * EXPLICIT_BUDGET / spectral_radius)[0] == "DOP853"


@pytest.mark.parametrize("method", METHODS)
def test_a_requested_method_is_used(pendulum, method):
    robot, observer, controller, x0, x_hat0 = example1_setup(1.0)
    result = simulate(observer, controller, 0.05, x0, x_hat0, method=method)
    assert result.stats["method"] == result.settings["method"] == method
    assert result.stats["method_reason"] == "requested"


def test_an_unknown_method_lists_the_valid_ones():
    robot, observer, controller, x0, x_hat0 = example1_setup(1.0)
    with pytest.raises(
        ArgumentError, match=r"method must be 'auto' or one of \('RK23'.*'LSODA'\), got 'Euler'"
    ):
        simulate(observer, controller, 0.05, x0, x_hat0, method="Euler")


# ---------------------------------------------------------------------------------- counts
def test_stats_count_evaluations_jacobians_and_factorisations():
    robot, observer, controller, x0, x_hat0 = example1_setup(10.0)
    explicit = simulate(observer, controller, 0.5, x0, x_hat0, method="DOP853")
    implicit = simulate(observer, controller, 0.5, x0, x_hat0, method="Radau")
    for result in (explicit, implicit):
        for key in ("rhs_evaluations", "jacobian_evaluations", "lu_decompositions"):
            assert isinstance(result.stats[key], int) and result.stats[key] >= 0, key
        assert result.stats["rhs_evaluations"] > 0
        assert result.stats["wall_time"] > 0
    # DOP853: 12 evaluations per step, no Jacobian, no factorisation
    assert explicit.stats["jacobian_evaluations"] == explicit.stats["lu_decompositions"] == 0
    assert explicit.stats["rhs_evaluations"] >= 12
    # Radau: at least one Jacobian and at least one LU factorisation per Jacobian
    assert implicit.stats["jacobian_evaluations"] >= 1
    assert implicit.stats["lu_decompositions"] >= implicit.stats["jacobian_evaluations"]


def test_rhs_evaluations_are_the_loops_calls(monkeypatch):
    """stats['rhs_evaluations'] (solve_ivp's nfev) equals the calls the closed loop received."""
    robot, observer, controller, x0, x_hat0 = example1_setup(10.0)
    calls = []
    original = ClosedLoop.__call__

    def counting(self, t, s, out=None):
        calls.append(t)
        return original(self, t, s, out)

    monkeypatch.setattr(ClosedLoop, "__call__", counting)
    result = simulate(observer, controller, 0.3, x0, x_hat0, method="DOP853")
    assert result.stats["rhs_evaluations"] == len(calls)


# ---------------------------------------------------------------------------------- accuracy
@pytest.mark.parametrize("case", ["ur5", "example1"])
def test_the_chosen_method_matches_a_tight_reference_run(case, ur5):
    if case == "ur5":
        observer, controller, x0, _ = _ur5_setup(ur5)
        x_hat0, t_final = None, 2.0
    else:
        _, observer, controller, x0, x_hat0 = example1_setup(10.0)
        t_final = 3.0
    default = simulate(observer, controller, t_final, x0, x_hat0)
    # the reference run shares neither the method choice nor the tabulated time terms
    tight = simulate(
        observer, controller, t_final, x0, x_hat0,
        method="Radau", rtol=1e-11, atol=1e-13, tabulate=False,
    )  # fmt: skip
    scale = max(1.0, float(np.max(np.abs(tight.x[-1]))), float(np.max(np.abs(tight.x_hat[-1]))))
    # rtol 1e-8 per step, accumulated over some 1e3-1e4 steps of a stable loop: 1e-6 relative
    # (100 rtol) bounds the global error; a wrong right-hand side or table errs by far more.
    np.testing.assert_allclose(default.x[-1], tight.x[-1], rtol=0, atol=1e-6 * scale)
    np.testing.assert_allclose(default.x_hat[-1], tight.x_hat[-1], rtol=0, atol=1e-6 * scale)


def test_auto_is_as_accurate_as_radau_at_the_same_tolerances(ur5):
    """Where the steps are set by accuracy (the UR5, 3 s), an automatically chosen DOP853 runs
    at tightened tolerances: its global error must be no larger than Radau's at the requested
    ones. Measured: 1.2e-8 against Radau's 2.0e-8; DOP853 at the requested tolerances errs by
    8.7e-7, at a tenth of them by 1.1e-7, both of which this test catches."""
    observer, controller, x0, _ = _ur5_setup(ur5)
    x_hat0 = np.zeros((4, ur5.nv))
    x_hat0[1] = 0.2  # a link-velocity estimation error [rad/s], so that the observer works
    t_final = 3.0

    def final(result):
        return np.concatenate([result.x[-1].ravel(), result.x_hat[-1].ravel()])

    auto = simulate(observer, controller, t_final, x0, x_hat0)
    assert auto.settings["method"] == "DOP853"
    radau = simulate(observer, controller, t_final, x0, x_hat0, method="Radau")
    # the reference: 1e4 times tighter than both, exact time terms
    tight = simulate(
        observer, controller, t_final, x0, x_hat0,
        method="DOP853", rtol=1e-12, atol=1e-14, tabulate=False,
    )  # fmt: skip
    error_auto = np.max(np.abs(final(auto) - final(tight)))
    error_radau = np.max(np.abs(final(radau) - final(tight)))
    # 1.5: margin for rounding differences between machines (measured ratio 0.6)
    assert error_auto <= 1.5 * error_radau, (error_auto, error_radau)


# ---------------------------------------------------------------------------------- fused loop
@pytest.mark.parametrize("feedback", ["state", "estimate"])
def test_fused_right_hand_side_equals_the_general_one(puma, feedback):
    """The one-matrix right-hand side against the same law called through torque()."""
    rng = np.random.default_rng(11)
    reference = SigmoidReference([0.0, 1.0, 1.0, 0.0, 0.0, 0.0])
    observer = Observer(puma, ObserverGains.example2(2), reference)
    fused = ClosedLoop(puma, observer, TrackingController(puma, reference), feedback)
    general = ClosedLoop(puma, observer, _OpaqueTracking(puma, reference), feedback)
    assert fused.affine and not general.affine
    for t in rng.uniform(0.0, 5.0, 4):
        s = 0.3 * rng.normal(size=8 * puma.nv)
        a, b = fused(float(t), s).copy(), general(float(t), s).copy()
        # the same sums in another order: rounding of the largest term (B3⁻¹K ~ 1e7 times 0.3)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * np.max(np.abs(b)) + 1e-9)
        np.testing.assert_allclose(
            fused.input(float(t), s), general.input(float(t), s), rtol=0, atol=1e-9
        )
        ja, jb = fused.jacobian(float(t), s), general.jacobian(float(t), s)
        np.testing.assert_allclose(ja, jb, rtol=0, atol=1e-12 * np.max(np.abs(jb)))


# ---------------------------------------------------------------------------------- feedforward
def _rnea_along(robot, reference, t):
    """τd(t) = RNEA(qd, qd', qd'') straight from the robot, an independent path."""
    values = np.empty((3, robot.nv))
    reference.evaluate_into(t, values)
    return robot.rnea(values[0], values[1], values[2])


@pytest.mark.parametrize("t", [0.0, 0.4, 1.3, 3.0])
def test_feedforward_torque_derivatives_against_finite_differences(puma, t):
    reference = SigmoidReference([0.3, 1.0, -0.8, 0.5, 0.2, -0.4], offset=[0, 0.2, 0.1, 0, 0, 0])
    controller = FeedforwardController(puma, reference)
    tau, tau_dot, tau_ddot = controller.torque_derivatives(t).copy()
    np.testing.assert_allclose(tau, _rnea_along(puma, reference, t), rtol=0, atol=1e-12)
    # 5-point stencils: truncation h⁴/30 τ⁽⁵⁾ and h⁴/90 τ⁽⁶⁾, rounding eps |τ| / h and / h².
    h = 1e-2
    f = {k: _rnea_along(puma, reference, t + k * h) for k in (-2, -1, 0, 1, 2)}
    first = (f[-2] - 8 * f[-1] + 8 * f[1] - f[2]) / (12 * h)
    second = (-f[-2] + 16 * f[-1] - 30 * f[0] + 16 * f[1] - f[2]) / (12 * h * h)
    scale = max(1.0, float(np.max(np.abs(tau))))
    # τd' is exact (RNEA derivatives); the stencil errs by ~1e-9 |τ| at h = 1e-2
    np.testing.assert_allclose(tau_dot, first, rtol=0, atol=1e-7 * scale)
    # τd'' is a second difference with h = 1e-3: error h²/12 τ'''' ~ 1e-7 |τ|
    np.testing.assert_allclose(tau_ddot, second, rtol=0, atol=1e-5 * scale)
    # and the motor trajectory is the flatness formula q2d = qd + K⁻¹ τd
    desired = controller.desired(t)
    np.testing.assert_allclose(
        desired[1], reference.evaluate(t)[1] + np.linalg.solve(puma.K, first),
        rtol=0, atol=1e-7 * scale,
    )  # fmt: skip


def test_feedforward_of_a_callable_reference_matches_the_sigmoid_one(puma):
    """The callable path (differences of qd'' for qd''') agrees with the exact one."""
    sigmoid = SigmoidReference([0.0, 1.0, 1.0, 0.0, 0.0, 0.0])
    callable_reference = flexobs.CallableReference(
        lambda t: sigmoid.evaluate_into(t, np.empty((3, 6))), 6
    )
    exact = FeedforwardController(puma, sigmoid).torque_derivatives(0.8).copy()
    approximate = FeedforwardController(puma, callable_reference).torque_derivatives(0.8)
    # qd''' from a central difference of qd'' at h = 1e-3: relative error ~h²/6 |qd⁽⁵⁾| ~ 1e-7
    np.testing.assert_allclose(approximate, exact, rtol=0, atol=1e-5 * np.max(np.abs(exact)))


def test_open_loop_started_on_the_reference_stays_on_it(puma):
    """Flatness: the feedforward alone keeps the PUMA on qd (0.1 reached 4.2e-9 rad here)."""
    amplitude = np.array([0.8, 0.8, 0.8, 0.0, 0.0, 0.0])
    reference = SigmoidReference(amplitude)
    controller = FeedforwardController(puma, reference)
    observer = Observer(puma, ObserverGains.paper(), reference)
    r0, d0 = reference.evaluate(0.0), controller.desired(0.0)
    x0 = np.concatenate([r0[0], r0[1], d0[0], d0[1]])
    result = simulate(observer, controller, 2.0, x0)
    # what remains is the O(h²) error of τd'' and the integrator's (rtol 1e-8); must not be
    # worse than the 0.1 code's 4.2e-9 rad
    assert np.max(np.abs(result.x[:, 0])) < 4.2e-9


# ---------------------------------------------------------------------------------- states
def test_default_estimate_starts_at_the_measurements(pendulum):
    reference = SigmoidReference([1.0], offset=[0.3])
    observer = Observer(pendulum, ObserverGains.example1(1.0), reference)
    controller = TrackingController(pendulum, reference)
    x0 = np.array([0.1, 0.2, 0.15, -0.3])  # (q1, q1', q2, q2')
    result = simulate(observer, controller, 0.05, x0, sample_time=0.01)
    qd, qd_dot = reference.evaluate(0.0)[:2]
    # x̂1 = y1 - qd, x̂2 = 0 - qd', x̂3 = y2, x̂4 = 0 (error coordinates). (9) as a matrix
    # product sums k1 y1 - k1 qd - k1 ξ1 term by term: rounding ~k1 eps |y1| ≈ 1e-14, so 1e-13.
    np.testing.assert_allclose(
        result.x_hat[0, :, 0], [0.1 - qd[0], -qd_dot[0], 0.15, 0.0], rtol=0, atol=1e-13
    )
    np.testing.assert_allclose(result.x[0, :, 0], [0.1 - qd[0], 0.2 - qd_dot[0], 0.15, -0.3])
    assert result.settings["x_hat0"] is None


def test_panda_with_an_offset_reference_starts_without_position_error(panda):
    n = panda.nv
    middle = 0.5 * (panda.lower_limits + panda.upper_limits)
    amplitude = np.zeros(n)
    amplitude[:3] = 0.2
    reference = SigmoidReference(amplitude, offset=middle)
    observer = Observer(panda, ObserverGains.paper(), reference)
    controller = TrackingController(panda, reference)
    r0, d0 = reference.evaluate(0.0), controller.desired(0.0)
    x0 = np.concatenate([r0[0], np.zeros(n), d0[0], np.zeros(n)])
    result = simulate(observer, controller, 0.02, x0, sample_time=0.01)
    position_error = result.x_hat[0, [0, 2]] - result.x[0, [0, 2]]
    np.testing.assert_allclose(position_error, 0.0, rtol=0, atol=1e-15)
    # zeros are absolute now: they estimate q = 0, as far from the arm as the offset
    zeros = simulate(observer, controller, 0.02, x0, np.zeros((4, n)), sample_time=0.01)
    np.testing.assert_allclose(zeros.x_hat[0, 0] - zeros.x[0, 0], -r0[0], rtol=0, atol=1e-15)
    assert np.linalg.norm(r0[0]) > 1.0  # the offset is large enough for the check to matter


def test_both_call_forms_give_the_same_run():
    robot, observer, controller, x0, x_hat0 = example1_setup(10.0)
    new = simulate(observer, controller, 0.5, x0, x_hat0)
    # the 0.1 form warns that x_hat0 is absolute now (it was in error coordinates)
    with pytest.warns(FutureWarning, match="x_hat0 is read as the absolute estimate"):
        old = simulate(robot, observer, controller, 0.5, x0, x_hat0)
    with pytest.warns(FutureWarning, match="x_hat0 is read as the absolute estimate"):
        keyword = simulate(
            robot, observer, controller=controller, t_final=0.5, x0=x0, x_hat0=x_hat0
        )
    for other in (old, keyword):
        np.testing.assert_array_equal(other.x, new.x)
        np.testing.assert_array_equal(other.x_hat, new.x_hat)
    with pytest.raises(ArgumentError, match="either first or as plant="):
        simulate(robot, observer, controller, 0.5, x0, x_hat0, plant=robot)


def test_auto_records_the_step_cap_it_chose():
    robot, observer, controller, x0, x_hat0 = example1_setup(10.0)
    result = simulate(observer, controller, 0.2, x0, x_hat0)
    assert result.stats["method"] == "DOP853"
    loop = ClosedLoop(robot, observer, controller)
    spectral_radius, _ = spectrum_summary(loop, _initial_ode_state(observer, x0, x_hat0))
    assert result.settings["max_step"] == pytest.approx(STABILITY_STEP / spectral_radius)
    assert "capped" in result.stats["method_reason"]


def test_a_plant_other_than_the_observers_model(pendulum):
    robot, observer, controller, x0, x_hat0 = example1_setup(10.0)
    softer = flexobs.ElasticRobot(robot.model, stiffness=80.0, rotor_inertia=0.02)
    same = simulate(observer, controller, 0.5, x0, x_hat0)
    other = simulate(observer, controller, 0.5, x0, x_hat0, plant=softer)
    assert other.robot_fingerprint == softer.fingerprint() != same.robot_fingerprint
    # a 20 % softer spring moves the arm differently within half a second
    assert np.max(np.abs(other.x[-1] - same.x[-1])) > 1e-4


def test_tracking_torque_is_feedforward_minus_gains_times_errors(puma):
    """u = ud - G (q1 - qd, q1' - qd', q2 - q2d, q2' - q2d'), from desired() and feedforward()."""
    rng = np.random.default_rng(5)
    reference = SigmoidReference([0.0, 1.0, 1.0, 0.5, 0.0, 0.0])
    controller = TrackingController(puma, reference)
    n = puma.nv
    for t in (0.0, 0.6, 2.5):
        x = rng.normal(size=4 * n)
        u = controller.torque(t, x[:n], x[n : 2 * n], x[2 * n : 3 * n], x[3 * n :], np.empty(n))
        desired = controller.desired(t).copy()
        qd = reference.evaluate(t)
        feedforward = controller.feedforward(t, np.empty(n))
        errors = np.stack(
            [x[:n] - qd[0], x[n : 2 * n] - qd[1], x[2 * n : 3 * n] - desired[0],
             x[3 * n :] - desired[1]]
        )  # fmt: skip
        expected = feedforward - np.sum(controller.gains.T * errors, axis=0)
        # |G| ~ 1e3 times O(1) errors: rounding ~1e-12 relative
        np.testing.assert_allclose(u, expected, rtol=0, atol=1e-10 * np.max(np.abs(expected)))
        # ud = B3 q2d'' + τd, the flatness input
        tau = controller.torque_derivatives(t)
        np.testing.assert_allclose(
            feedforward, puma.rotor_inertia * desired[2] + tau[0], rtol=0, atol=1e-9
        )


@pytest.mark.parametrize("feedback", ["state", "estimate"])
def test_tabulated_time_terms_match_the_exact_ones(puma, feedback):
    rng = np.random.default_rng(3)
    reference = SigmoidReference([0.0, 1.0, 1.0, 0.0, 0.0, 0.0])
    observer = Observer(puma, ObserverGains.example2(1), reference)
    controller = TrackingController(puma, reference)
    exact = ClosedLoop(puma, observer, controller, feedback)
    tabulated = ClosedLoop(puma, observer, controller, feedback, tabulate_until=4.0)
    s = 0.3 * rng.normal(size=8 * puma.nv)
    for t in rng.uniform(0.0, 4.0, 25):
        a, b = tabulated(float(t), s).copy(), exact(float(t), s).copy()
        # the table keeps windows whose Chebyshev tail is below 1e-12 of the block's scale
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * np.max(np.abs(b)))
    assert tabulated.table.exact_windows == 0  # the smooth sigmoid is tabulated everywhere
    # outside the span the exact terms are used
    np.testing.assert_array_equal(tabulated(4.5, s), exact(4.5, s))
