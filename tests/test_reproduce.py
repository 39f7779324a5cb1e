"""The paper's reproduction: every run of ``flexobs reproduce`` converges, and as Remark 1 and
Fig. 1 say, a larger P1 makes the link error of Example 1 converge faster.

The whole reproduction (Example 1 for P1 = 1, 10, 30 and Example 2 cases 1-3, 10 s each) runs
once per session, through the same function the CLI calls.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from flexobs.io.results import SimulationResult
from flexobs.paper.examples import EXAMPLE1_P1
from flexobs.paper.reproduce import example1_runs, example2_runs, reproduce
from flexobs.paper.summary import summarise

J_L = 0.4  # link inertia of Example 1 [kg·m²]
K1 = 100.0  # k1 of both examples [1/s]


@pytest.fixture(scope="module")
def reproduction(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    specs = example1_runs() + example2_runs()
    results = reproduce(out, specs, jobs=2)
    return out, specs, results


def test_every_run_is_saved_with_figures_and_summary(reproduction):
    out, specs, results = reproduction
    for spec in specs:
        assert (out / f"{spec.name}.npz").is_file()
        assert (out / f"{spec.name}.csv").is_file()
        loaded = SimulationResult.load(out / f"{spec.name}.npz")
        np.testing.assert_array_equal(loaded.error, results[spec.name].error)
    for figure in ("fig1_example1_errors", "fig1_example1_norm", "fig2_example2_link2",
                   "fig3_example2_link3"):  # fmt: skip
        assert (out / f"{figure}.png").stat().st_size > 10_000  # a drawn figure, not a stub
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary) == len(specs)


def test_every_run_converges(reproduction):
    _, specs, results = reproduction
    for spec in specs:
        result = results[spec.name]
        assert result.status == "completed"
        assert result.t[-1] == pytest.approx(spec.t_final)
        # "Far below": the paper's figures show several decades of decay; 1e-4 of the initial
        # error is well above the integrator's floor (atol 1e-10) and far below the start.
        assert result.error_norm[-1] < 1e-4 * result.error_norm[0], spec.name
        # and the decay is steady: no late growth beyond the integrator's noise
        assert np.max(result.error_norm[result.t >= 5.0]) < 1e-3 * result.error_norm[0]


def test_larger_p1_converges_faster_in_example1(reproduction):
    """Remark 1 / Fig. 1: the link error decays faster for P1 = 1 < 10 < 30."""
    _, _, results = reproduction
    summaries = [summarise(results[f"example1_p1-{p1:g}"], str(p1)) for p1 in EXAMPLE1_P1]
    rates = [s.rate_link for s in summaries]
    assert rates[0] < rates[1] < rates[2]
    errors_at_5s = [results[f"example1_p1-{p1:g}"].error_at(5.0) for p1 in EXAMPLE1_P1]
    assert errors_at_5s[0] > errors_at_5s[1] > errors_at_5s[2]


def test_example1_link_rate_matches_the_linear_error_dynamics(reproduction):
    """For the pendulum (C1 = 0, B1 = J_L, H12 = 0, H22 = k) the link error obeys
    x̃1' = x̃2 - x̃1, x̃2' = -k1 x̃2 - (P1 / J_L) x̃1: its slowest eigenvalue is the rate."""
    _, _, results = reproduction
    for p1 in EXAMPLE1_P1:
        A = np.array([[-1.0, 1.0], [-p1 / J_L, -K1]])
        expected = -np.max(np.linalg.eigvals(A).real)
        fitted = summarise(results[f"example1_p1-{p1:g}"], "").rate_link
        # A least-squares fit of log ‖x̃‖ over t >= 0.5 s, where the fast mode (rate ~100)
        # has died out: it should give the slow eigenvalue to within 1 %.
        assert fitted == pytest.approx(expected, rel=1e-2), p1


def test_larger_gains_converge_faster_in_example2(reproduction):
    """Figs. 2 and 3: ‖w_2‖² and ‖w_3‖² fall faster from case 1 to case 3."""
    _, _, results = reproduction
    for joint in (1, 2):
        rates = [
            summarise(results[f"example2_case{case}"], "", joints=(joint,)).rate_joints[joint]
            for case in (1, 2, 3)
        ]
        assert rates[0] < rates[1] < rates[2], (joint, rates)


def test_cli_example1_runs_and_bad_input_is_one_line(tmp_path):
    completed = subprocess.run(
        [sys.executable, "-m", "flexobs", "example1", "--p1", "10", "--t-final", "1",
         "--jobs", "1", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert completed.returncode == 0, completed.stderr
    assert (tmp_path / "example1_p1-10.npz").is_file()
    assert (tmp_path / "fig1_example1_errors.png").is_file()
    bad = subprocess.run(
        [sys.executable, "-m", "flexobs", "example1", "--t-final", "-1", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert bad.returncode != 0
    assert "Traceback" not in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1
    assert "--t-final" in bad.stderr


def test_the_two_readings_of_the_initial_estimate():
    """NOTES.md: literally x̃2(0) = x2(0) - 0.01 = -0.5 - 0.01; read as a velocity, -0.01."""
    from flexobs.paper.examples import example1

    literal = example1(1.0, t_final=0.5)
    velocity = example1(1.0, t_final=0.5, x_hat0_reading="velocity")
    # qd'(0) = ½ exactly, x̂ is set from x̂(0) by inverting (9): equal to rounding.
    assert literal.error[0, :, 0] == pytest.approx([0.0, -0.51, 0.0, -0.01], abs=1e-14)
    assert velocity.error[0, :, 0] == pytest.approx([0.0, -0.01, 0.0, -0.01], abs=1e-14)
    assert literal.settings["x_hat0_reading"] == "literal"


def test_output_feedback_tracks_and_converges():
    """The tracking controller fed with the observer's estimates (Section 2 of the paper)."""
    from flexobs.paper.examples import example2

    result = example2(1, t_final=4.0, feedback="estimate")
    assert result.error_norm[-1] < 1e-3 * result.error_norm[0]
    # The arm follows qd (tanh(t/2) on links 2 and 3) to a few hundredths of a radian: the
    # feedforward is exact and only the initial mismatch (qd'(0) = ½ while at rest) is left.
    assert np.max(np.abs(result.x[:, 0])) < 0.05
    assert np.max(np.abs(result.x[-1, 0])) < 1e-3
