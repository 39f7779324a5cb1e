"""The Lyapunov monitor, and Theorem 1 along real runs.

V0' of (18) is checked against the time derivative of the monitor's own V0 (13) by central
differences along finely sampled simulations; the region mask against a direct computation;
the plot is drawn. Then, on both bundled robots, observer runs started on the boundary of each
certified radius (random seeded directions, the controller fed the true state) stay in region
(20), converge, keep ‖w̃(t)‖ under the envelope sqrt(γ2/γ1) ‖w̃(0)‖ e^{-rate t} of Theorem 1,
and V0 never increases along them.
"""

from __future__ import annotations

import math
import sys
from dataclasses import replace

import numpy as np
import pytest

import flexobs
from flexobs.errors import ArgumentError, ArgumentTypeError
from flexobs.estimators.observer import Observer
from flexobs.paper.examples import example1_setup, example2_setup
from flexobs.theory import certify, lyapunov_trace
from flexobs.theory.figures import plot_lyapunov
from flexobs.theory.lyapunov import gains_of


def _runs_from_the_boundary(setup, gains, bound, t_final, directions, seed, finite_radius=None):
    """Plant run, certificate along it, and observer runs with ‖w̃(0)‖ on its radius.

    ``finite_radius`` [mixed units] replaces an infinite radius.
    """
    robot, observer, controller, x0, _ = setup
    observer = Observer(robot, gains, observer.reference)
    plant_run = flexobs.simulate(observer, controller, t_final, x0, None, plant=robot)
    # α1: 1.2 × the plant's measured peak ‖q1'‖; with the true state fed back, the plant's
    # motion is the same in every observer run.
    certificate = certify(robot, gains, bound=bound, trajectory=plant_run)
    assert certificate.holds, certificate.explanation
    radius = certificate.radius if math.isfinite(certificate.radius) else finite_radius
    rng = np.random.default_rng(seed)
    n = robot.nv
    runs = []
    for _ in range(directions):
        direction = rng.normal(size=(4, n))
        w0 = radius * direction / np.linalg.norm(direction)
        x_hat0 = np.asarray(x0, dtype=float).reshape(4, n) - w0  # x̃ = x - x̂; x̂ absolute
        run = flexobs.simulate(observer, controller, t_final, x0, x_hat0, plant=robot)
        np.testing.assert_allclose(run.error[0], w0, rtol=0, atol=1e-12)  # started as asked
        runs.append(run)
    return certificate, runs


def _check_theorem_1(certificate, runs, decay: float) -> None:
    for run in runs:
        trace = lyapunov_trace(run, certificate=certificate)
        assert trace.inside_region.all()  # never leaves region (20)
        assert not trace.bound_violations.any()  # (24) at every sample
        # V0 never increases: between samples it may rise only by the integration error of
        # x̃, at most 1e-8 of V0(0) (the runs use rtol 1e-8, atol 1e-10; measured: V0 falls
        # by at least 2e-5 of V0(0) between any two samples in every run).
        assert np.max(np.diff(trace.V0)) <= 1e-8 * trace.V0[0]
        envelope = math.sqrt(certificate.gamma2 / certificate.gamma1) * trace.w_norm[0]
        envelope = envelope * np.exp(-certificate.rate * trace.t)
        assert np.all(trace.w_norm <= envelope * (1 + 1e-9))  # Theorem 1's exponential bound
        assert trace.w_norm[-1] <= decay * trace.w_norm[0]  # converging (measured below)


# ---------------------------------------------------------------------------------- (18)
@pytest.mark.parametrize("example", [1, 2])
def test_v0_dot_is_the_time_derivative_of_v0(example: int) -> None:
    """From a random error with every component of order 0.1 (x̃2 0.5, x̃4 0.3; seeded), so
    that each term of (18) counts. Central differences of V0 at h = 1e-4 s: truncation
    (h ω)²/6 for the fastest error mode, the PUMA wrist's ω = sqrt(P1 / B1) ≈ 160 rad/s
    (k1 = 100 on the pendulum), ~5e-5 of V0', plus the integration error of V0 (rtol 1e-8)
    divided by h, ~1e-6 of V0'; 5e-4 of max |V0'| covers both (measured: 6e-5 and 7e-5). The
    smallest term, k2 x̃4ᵀ P4 x̃4, reaches 0.017 (PUMA) and 0.08 (pendulum) of max |V0'|."""
    setup = example1_setup(1.0) if example == 1 else example2_setup(1)
    robot, observer, controller, x0, _ = setup
    n = robot.nv
    w0 = np.random.default_rng(example).uniform(-0.2, 0.2, (4, n))
    w0[1] *= 5.0  # x̃2 of order 0.5, as in the paper's literal start: the C1 term counts
    w0[3] *= 3.0  # x̃4 of order 0.3: the k2 term counts
    run = flexobs.simulate(observer, controller, 0.05, x0, np.reshape(x0, (4, n)) - w0,
                           plant=robot, sample_time=1e-4)  # fmt: skip
    trace = lyapunov_trace(run)
    differences = np.gradient(trace.V0, trace.t)
    inner = slice(1, -1)  # one-sided at the ends
    scale = np.max(np.abs(trace.V0_dot))
    np.testing.assert_allclose(differences[inner], trace.V0_dot[inner], rtol=0, atol=5e-4 * scale)
    k2_term = observer.gains.k2 * np.sum(run.error[:, 3] ** 2, axis=1)  # P4 = I
    assert np.max(k2_term) >= 5e-3 * scale  # ten times the tolerance


def test_gains_come_from_the_result(pendulum) -> None:
    run = flexobs.examples.example1(10.0, t_final=0.5)
    assert gains_of(run) == flexobs.ObserverGains.example1(10.0)
    by_settings = lyapunov_trace(run)
    given = lyapunov_trace(run, flexobs.ObserverGains.example1(10.0), robot=pendulum)
    np.testing.assert_array_equal(by_settings.V0, given.V0)
    np.testing.assert_array_equal(by_settings.V0_dot, given.V0_dot)
    # γ3 from certify along the run: β0 = min(½ k1 B1m, ½ λm(Q1), ½ λm(Q2), k2) = 1, γ3 = 1
    np.testing.assert_allclose(by_settings.bound, -1.0 * by_settings.w_norm**2, rtol=1e-12)


def test_region_mask_and_plot(tmp_path, pendulum) -> None:
    run = flexobs.examples.example1(1.0, t_final=1.0)
    certificate = certify(pendulum, gains_of(run), 0.6, alpha2=0.1)  # Example 1: x̃2(0) = -0.51
    trace = lyapunov_trace(run, certificate=certificate)
    expected = (np.linalg.norm(run.q1_dot, axis=1) <= 0.6) & (
        np.linalg.norm(run.error[:, 1], axis=1) <= 0.1
    )
    np.testing.assert_array_equal(trace.inside_region, expected)
    assert not trace.inside_region[0] and trace.inside_region[-1]  # leaves, comes back
    import matplotlib

    backend = matplotlib.get_backend()
    figure = plot_lyapunov(trace, tmp_path / "v0.png")
    assert (tmp_path / "v0.png").stat().st_size > 10_000
    # Drawn without pyplot: the process's backend (a notebook's inline one) is left alone.
    assert matplotlib.get_backend() == backend
    assert (
        "matplotlib.pyplot" not in sys.modules or not sys.modules["matplotlib.pyplot"].get_fignums()
    )
    shaded = [patch for patch in figure.axes[0].patches]
    assert len(shaded) >= 1  # the span outside region (20)


def test_bad_input(pendulum) -> None:
    run = flexobs.examples.example1(1.0, t_final=0.2)
    with pytest.raises(ArgumentTypeError, match="result must be a SimulationResult"):
        lyapunov_trace("run.npz")
    with pytest.raises(ArgumentTypeError, match="certificate must be a Certificate"):
        lyapunov_trace(run, certificate={"gamma3": 1.0})
    bare = replace(run, settings={})
    with pytest.raises(ArgumentError, match="records no observer gains"):
        lyapunov_trace(bare)
    with pytest.raises(ArgumentTypeError, match="trace must be a LyapunovTrace"):
        plot_lyapunov(run)


# ---------------------------------------------------------------------------------- Theorem 1
@pytest.mark.parametrize("bound", ["paper", "sharp"])
def test_pendulum_runs_from_a_large_error_converge(bound: str) -> None:
    """C1 = 0: both radii are infinite; runs start at ‖w̃(0)‖ = 10. Measured over 2 s:
    ‖w̃‖ falls to 0.03-0.10 of its start; 0.2 is asked."""
    certificate, runs = _runs_from_the_boundary(
        example1_setup(1.0), flexobs.ObserverGains.example1(1.0), bound, 2.0, 3, seed=1,
        finite_radius=10.0,
    )  # fmt: skip
    assert math.isinf(certificate.radius)
    _check_theorem_1(certificate, runs, decay=0.2)


def test_puma_runs_from_the_sharp_radius_converge() -> None:
    """Example 2 case 1 gains (k1 = 100): sharp radius 0.067. Measured over 1 s: ‖w̃‖ falls to
    0.08-0.17 of its start (the slowest mode, x̃1 with H11 = I, decays as e^{-t}); 0.3 is asked."""
    certificate, runs = _runs_from_the_boundary(
        example2_setup(1), flexobs.ObserverGains.example2(1), "sharp", 1.0, 2, seed=2
    )
    assert 0.05 < certificate.radius < 0.1
    _check_theorem_1(certificate, runs, decay=0.3)


def test_puma_run_from_the_paper_radius_converges() -> None:
    """k1 raised to 1e5, where bound (21) first gives a region: paper radius 9.5e-5. Measured
    over 0.3 s: ‖w̃‖ falls to 0.44 of its start; 0.6 is asked."""
    gains = replace(flexobs.ObserverGains.example2(1), k1=1e5)
    certificate, runs = _runs_from_the_boundary(example2_setup(1), gains, "paper", 0.3, 1, seed=3)
    assert 0.0 < certificate.radius < 1e-3
    _check_theorem_1(certificate, runs, decay=0.6)
