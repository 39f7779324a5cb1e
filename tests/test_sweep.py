"""Tests of flexobs.sweep: plan, observer-only runs, classification, records, resume, executors."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from flexobs.errors import ArgumentError, ResultFileError
from flexobs.paper.examples import example1_setup, example2_setup
from flexobs.simulation.closed_loop import simulate
from flexobs.sweep import SweepPlan, format_table, read_sweep, run_sweep, summarise, write_summary
from flexobs.sweep import executors as executors_module
from flexobs.sweep.engine import classify, context_for
from flexobs.sweep.executors import connect

# A small pendulum sweep: 2 k1 x 3 radii x 2 directions = 12 runs of 1 s, about 0.05 s each.
SMALL = SweepPlan("pendulum", k1=[30.0, 100.0], radii=[0.1, 1.0, 10.0], directions=2,
                  t_final=1.0, samples=51)  # fmt: skip


def _strip(records: dict) -> dict:
    return {i: records[i] for i in sorted(records)}


# ---------------------------------------------------------------------------------------- plan
def test_plan_indexing_and_validation():
    plan = SweepPlan("pendulum", k1=[100.0, 10.0], radii=[1.0, 0.1], directions=3)
    assert plan.k1 == (10.0, 100.0) and plan.radii == (0.1, 1.0)  # sorted
    assert plan.size == 12
    assert plan.run(0) == (10.0, 0.1, 0)
    assert plan.run(4) == (10.0, 1.0, 1)
    assert plan.run(11) == (100.0, 1.0, 2)
    chunks = plan.chunks(range(12), 4)
    assert all(len({plan.run(i)[0] for i in chunk}) == 1 for chunk in chunks)  # one k1 each
    assert sorted(i for c in chunks for i in c) == list(range(12))
    directions = plan.direction_vectors(4)
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0, rtol=1e-14)
    assert SweepPlan.from_description(plan.describe()) == plan
    with pytest.raises(ArgumentError, match=r"k1 must be positive and finite \[1/s\], got 0.0"):
        SweepPlan("pendulum", k1=[0.0], radii=[1.0])
    with pytest.raises(ArgumentError, match="radius must be positive and finite, got -1.0"):
        SweepPlan("pendulum", k1=[1.0], radii=[-1.0])
    with pytest.raises(ArgumentError, match="robot must be one of"):
        SweepPlan("ur5", k1=[1.0], radii=[1.0])


def test_plan_differences_name_the_field():
    other = SweepPlan("pendulum", k1=[30.0, 300.0], radii=SMALL.radii, directions=2,
                      t_final=1.0, samples=51)  # fmt: skip
    (difference,) = other.differences(SMALL.describe())
    assert difference == "k1 list differs: file has [30.0, 100.0], asked [30.0, 300.0]"


def test_sweep_setups_are_the_paper_examples():
    from flexobs.sweep.engine import example_setup

    for robot_name, setup in (("pendulum", example1_setup(1.0)), ("puma560", example2_setup(1))):
        robot, observer, controller, x0, _ = setup
        mine = example_setup(robot_name)
        assert mine[0].fingerprint() == robot.fingerprint()
        assert mine[1].describe() == observer.gains.describe()
        assert mine[2].describe() == observer.reference.describe()
        assert mine[3].describe() == controller.describe()
        np.testing.assert_array_equal(mine[4], np.ravel(x0))


# ------------------------------------------------------------------ observer-only integration
@pytest.mark.parametrize("robot", ["pendulum", "puma560"])
def test_observer_only_run_matches_simulate(robot):
    """The error of a sweep run against simulate()'s observer on the same start."""
    plan = SweepPlan(robot, k1=[100.0], radii=[0.5], directions=1, t_final=1.0, samples=11)
    context = context_for(plan)
    observer, errors, v0, status, _, _ = context.trajectory(0)
    assert status == 0
    if robot == "pendulum":
        _, _, controller, x0, _ = example1_setup(1.0)
    else:
        _, _, controller, x0, _ = example2_setup(1)
    n = context.n
    w0 = 0.5 * context.directions[0]
    reference0 = observer.reference.evaluate(0.0)
    x_error0 = np.asarray(x0, float).reshape(4, n).copy()
    x_error0[0] -= reference0[0]
    x_error0[1] -= reference0[1]
    x_hat0 = x_error0 - w0.reshape(4, n)  # (6): x̂ = x - w̃
    x_hat0[0] += reference0[0]
    x_hat0[1] += reference0[1]
    result = simulate(observer, controller, 1.0, x0, x_hat0, feedback="state", rtol=1e-11,
                      atol=1e-13, sample_time=0.1)  # fmt: skip
    expected = (result.x - result.x_hat).reshape(len(result.t), -1)
    np.testing.assert_allclose(errors[0], w0, atol=1e-12)  # the start is exact
    # The sweep runs at rtol 1e-8, atol 1e-10, simulate at 1e-11: agreement to 1e-6 of the
    # initial error size (observed: a few 1e-9).
    np.testing.assert_allclose(errors, expected, rtol=0, atol=1e-6 * 0.5)
    assert np.all(np.diff(v0) <= 1e-9 * v0[0])  # V0 (13) never increases here (Theorem 1)
    # V0 (13) recomputed from simulate()'s result, B1 at its q1(t)
    m = observer.matrices
    w = expected.reshape(-1, 4, n)
    v0_expected = [
        0.5 * (e[0] @ m.P1 @ e[0] + e[1] @ context.robot.B1(q) @ e[1] + e[2] @ m.P3 @ e[2]
               + e[3] @ m.P4 @ e[3])
        for e, q in zip(w, result.q1, strict=True)
    ]  # fmt: skip
    np.testing.assert_allclose(v0, v0_expected, rtol=1e-5)  # as the errors above, squared


# ------------------------------------------------------------------------------ classification
def test_classification_converged_diverged_unconverged():
    converged = context_for(SMALL).run(SMALL.size - 1)  # k1 = 100, radius 10: linear error
    assert converged["status"] == "converged" and converged["converged"]
    assert 0 < converged["t_converge"] <= 1.0
    # The slowest error mode of Example 1's gains is about -1.03 1/s (λ² + 101 λ + 102.5 = 0
    # for x̃1, x̃2; -1.11 for x̃3, x̃4): the fitted rate of √V0 lies near them.
    assert 0.9 < converged["rate"] < 1.3

    # PUMA 560, k1 = 10, a large error: the Coriolis term of x̃2 wins and the run escapes.
    plan = SweepPlan("puma560", k1=[10.0], radii=[100.0], directions=1, t_final=2.0)
    diverged = context_for(plan).run(0)
    assert diverged["status"] == "diverged" and not diverged["converged"]
    assert diverged["t_stop"] < 2.0

    # 0.2 s is too short for V0 to fall tenfold at rates near 1 1/s.
    short = SweepPlan("pendulum", k1=[100.0], radii=[1.0], directions=1, t_final=0.2)
    assert context_for(short).run(0)["status"] == "unconverged"


def test_classify_rules():
    plan = SweepPlan("pendulum", k1=[1.0], radii=[1.0], converge_fraction=0.1)
    times = np.linspace(0.0, 1.0, 5)
    errors = np.ones((5, 4))
    dips_then_rises = np.array([1.0, 0.05, 0.05, 0.2, 0.05])  # must *stay* below 0.1
    out = classify(plan, times, errors, dips_then_rises, 0, "")
    assert out["status"] == "converged" and out["t_converge"] == 1.0
    out = classify(plan, times, errors, np.array([1.0, 0.5, 0.3, 0.2, 0.15]), 0, "")
    assert out["status"] == "unconverged"
    bad = errors.copy()
    bad[2] = np.nan
    assert classify(plan, times, bad, np.ones(5), 0, "")["status"] == "diverged"
    assert classify(plan, times[:3], errors[:3], np.ones(3), -1, "x")["status"] == "failed"


# ---------------------------------------------------------------------- records and resume
def test_sweep_file_resume_gives_the_same_records(tmp_path, monkeypatch):
    whole = run_sweep(SMALL, tmp_path / "whole.jsonl", workers=1, certificates=False)
    assert len(whole.records) == SMALL.size
    header, records = read_sweep(tmp_path / "whole.jsonl")
    assert header["plan"] == SMALL.describe() and _strip(records) == _strip(whole.records)

    # Interrupt after the first chunk: what was finished is on disk.
    real = executors_module.run_in_process

    def interrupted(plan, chunks):
        for i, batch in enumerate(real(plan, chunks)):
            if i == 1:
                raise KeyboardInterrupt
            yield batch

    monkeypatch.setattr("flexobs.sweep.executors.run_in_process", interrupted)
    path = tmp_path / "cut.jsonl"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(SMALL, path, workers=1, certificates=False)
    _, partial = read_sweep(path)
    assert 0 < len(partial) < SMALL.size
    with path.open("a") as handle:  # and a line cut by the interrupt
        handle.write('{"run": 99, "k1"')
    monkeypatch.setattr("flexobs.sweep.executors.run_in_process", real)
    resumed = run_sweep(SMALL, path, resume=True, workers=1, certificates=False)
    assert resumed.new_runs == SMALL.size - len(partial)
    _, on_disk = read_sweep(path)
    assert _strip(on_disk) == _strip(whole.records)


def test_resume_refuses_another_sweep_and_a_non_sweep_file(tmp_path):
    path = tmp_path / "s.jsonl"
    run_sweep(SweepPlan("pendulum", k1=[100.0], radii=[1.0], directions=1, t_final=0.5),
              path, workers=1, certificates=False)  # fmt: skip
    other = SweepPlan("pendulum", k1=[100.0, 300.0], radii=[1.0], directions=1, t_final=0.5)
    with pytest.raises(ArgumentError, match=r"k1 list differs: file has \[100.0\], asked"):
        run_sweep(other, path, resume=True, workers=1)
    foreign = tmp_path / "foreign.jsonl"
    foreign.write_text('{"t": [0, 1]}\n')
    with pytest.raises(ResultFileError, match="not a flexobs sweep file"):
        run_sweep(other, foreign, resume=True, workers=1)


# ------------------------------------------------------------------------------ executors
def test_local_processes_give_the_records_of_one_process(tmp_path):
    one = run_sweep(SMALL, tmp_path / "one.jsonl", workers=1, certificates=False)
    two = run_sweep(SMALL, tmp_path / "two.jsonl", workers=2, certificates=False)
    assert _strip(two.records) == _strip(one.records)


def test_dask_local_cluster_gives_the_same_records(tmp_path, dask_distributed):
    from dask.distributed import LocalCluster

    local = run_sweep(SMALL, tmp_path / "local.jsonl", workers=1, certificates=False)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=":0") as cluster:  # fmt: skip
        remote = run_sweep(SMALL, tmp_path / "dask.jsonl", scheduler=cluster.scheduler_address,
                           certificates=False)  # fmt: skip
    assert _strip(remote.records) == _strip(local.records)


def test_unreachable_scheduler_is_one_clear_error(tmp_path, dask_distributed):
    with pytest.raises(ArgumentError, match="no Dask scheduler answered at 'tcp://127.0.0.1:9'"):
        connect("tcp://127.0.0.1:9", timeout=2.0)
    assert not (tmp_path / "never.jsonl").exists()


# ------------------------------------------------------------------------------ summary
def test_summary_measured_radius_and_first_failure(tmp_path):
    plan = SweepPlan("pendulum", k1=[10.0], radii=[1.0, 2.0, 4.0], directions=2)
    ok = [True, True, True, False, True, True]  # a failure at radius 2, success beyond
    records = {
        i: {"run": i, "radius": plan.run(i)[1], "converged": c, "rate": 1.0 + i}
        for i, c in enumerate(ok)
    }
    certificates = {10.0: {"paper": (0.0, False, ""), "sharp": (float("inf"), True, "")}}
    (summary,) = summarise(plan, records, certificates)
    assert summary.measured_radius == 1.0 and summary.first_failure == 2.0
    assert summary.converged == 5 and summary.complete
    assert summary.median_rate == 3.0  # rates 1, 2, 3, 5, 6 of the converged runs
    table = format_table([summary])
    assert "| 10 | 6 | 5 | 1 | 2 |" in table and "0 (fails)" in table and "inf" in table
    csv_path = write_summary(tmp_path / "s.csv", [summary], plan)
    assert csv_path.read_text().splitlines()[1].startswith("10.0,6,5,1.0,2.0")
    data = json.loads(write_summary(tmp_path / "s.json", [summary], plan).read_text())
    assert data["summary"][0]["sharp_radius"] == "inf"


def test_plot_marks_zero_and_infinite_certificates(tmp_path):
    plan = SweepPlan("pendulum", k1=[10.0, 100.0], radii=[1.0, 2.0], directions=1)
    records = {i: {"run": i, "radius": plan.run(i)[1], "converged": i != 1, "rate": 1.0}
               for i in range(plan.size)}  # fmt: skip
    certificates = {
        10.0: {"paper": (0.0, False, ""), "sharp": (0.5, True, "")},
        100.0: {"paper": (float("inf"), True, ""), "sharp": (float("inf"), True, "")},
    }
    import matplotlib

    from flexobs.sweep import plot_sweep

    backend = matplotlib.get_backend()
    path = tmp_path / "sweep.png"
    figure = plot_sweep(summarise(plan, records, certificates), path)
    assert path.stat().st_size > 10_000
    plot_sweep(summarise(plan, records, certificates))  # no file: the figure is only returned
    assert len(figure.axes[0].lines) > 0
    # Drawn without pyplot: the process's backend (a notebook's inline one) is left alone.
    assert matplotlib.get_backend() == backend
    pyplot = sys.modules.get("matplotlib.pyplot")
    assert pyplot is None or not pyplot.get_fignums()


def test_no_run_inside_a_certified_radius_fails():
    """Theorem 1 in numbers: every run started inside a certified radius converges."""
    from flexobs.sweep.summary import certified_radii

    for robot, k1 in (("pendulum", [30.0, 300.0]), ("puma560", [100.0, 1000.0])):
        plan = SweepPlan(robot, k1=k1, radii=[1e-3, 1e-2, 0.1, 1.0], directions=2, t_final=2.0)
        context = context_for(plan)
        envelope = context.plant.envelope()
        radii = {k: certified_radii(context.robot, context.gains_for(k), envelope) for k in plan.k1}
        inside = 0
        for index in range(plan.size):
            k, radius, _ = plan.run(index)
            if any(
                r is not None and h and radius < r
                for r, h, _ in (radii[k][bound] for bound in ("paper", "sharp"))
            ):
                inside += 1
                _, errors, v0, status, message, _ = context.trajectory(index)
                record = classify(plan, context.times, errors, v0, status, message)
                assert record["converged"], (robot, k, radius)
                # V0 (13) never increases (Theorem 1), up to the integrator's error: rtol 1e-8
                # on errors of size radius, so V0 to about 1e-7 of V0(0).
                assert np.all(np.diff(v0) <= 1e-7 * v0[0]), (robot, k, radius)
        assert inside > 0  # the certificates cover some of the grid on both robots


# ------------------------------------------------------------------ limits of a run's work
def test_a_start_beyond_the_absolute_limit_still_stops_as_diverged():
    """divergence_limit is relative to the start: δ2(0) ≈ -x̃2 - k1 x̃1 is ~k1 × radius, far
    above 10 here, and the run that escapes (PUMA, k1 = 10, radius 100) is stopped at once."""
    plan = SweepPlan("puma560", k1=[10.0], radii=[100.0], directions=1, divergence_limit=10.0)
    context = context_for(plan)
    offset0 = context.initial_offset(context.observer(10.0), 100.0 * context.directions[0])
    assert np.max(np.abs(offset0)) > 10.0  # the start is beyond the absolute value
    record = context.run(0)
    assert record["status"] == "diverged" and record["t_stop"] < 2.0
    limit = 10.0 * np.max(np.abs(offset0))
    assert f"left {limit:g} = divergence_limit 10 x max(1, max|xi(0) - x(0)|)" in record["message"]
    with pytest.raises(ArgumentError, match="divergence_limit must be > 1"):
        SweepPlan("pendulum", k1=[1.0], radii=[1.0], divergence_limit=1.0)


def test_max_evaluations_ends_a_run_as_failed():
    plan = SweepPlan("pendulum", k1=[100.0], radii=[1.0], directions=1, max_evaluations=20)
    record = context_for(plan).run(0)
    assert (record["status"], record["converged"], record["evaluations"]) == ("failed", False, 20)
    assert "max_evaluations = 20 right-hand-side evaluations" in record["message"]
    assert SweepPlan("pendulum", k1=[100.0], radii=[1.0], directions=1).max_evaluations == 200_000
    with pytest.raises(ArgumentError, match="max_evaluations must be an integer >= 1"):
        SweepPlan("pendulum", k1=[1.0], radii=[1.0], max_evaluations=0)


def _edit_header(path, **changes):
    lines = path.read_text().splitlines(keepends=True)
    header = json.loads(lines[0])
    header.update(changes)
    path.write_text(json.dumps(header) + "\n" + "".join(lines[1:]))
    return header


@pytest.mark.parametrize(
    ("change", "error", "message"),
    [
        ({"format_version": 1}, ResultFileError,
         r"format version 1, this flexobs reads and writes format version 2"),
        ({"flexobs_version": "0.0.1"}, ArgumentError,
         r"flexobs version differs: file written by '0\.0\.1', this is '"),
        ({"directions": [[1.0, 0.0, 0.0, 0.0]]}, ArgumentError,
         r"direction vectors of seed 0 differ .*vector 0: the file has \[1, 0, 0, 0\], this "
         r"numpy draws \[-?0\.\d+"),
    ],
)  # fmt: skip
def test_resume_refuses_another_format_version_flexobs_or_directions(
    tmp_path, change, error, message
):
    plan = SweepPlan("pendulum", k1=[100.0], radii=[1.0], directions=1, t_final=0.5)
    path = tmp_path / "s.jsonl"
    run_sweep(plan, path, workers=1, certificates=False)
    _edit_header(path, **change)
    with pytest.raises(error, match=message):
        run_sweep(plan, path, resume=True, workers=1, certificates=False)


# ------------------------------------------------------------- convergence within t_final
def test_slowest_rate_and_the_short_t_final_warning(tmp_path):
    from flexobs.sweep.engine import SweepWarning, check_convergence_time, slowest_rates

    plan = SweepPlan("pendulum", k1=[100.0], radii=[1.0], directions=1, t_final=1.0)
    context = context_for(plan)
    # Example 1's x̃1-x̃2 modes at k1 = 100: λ² + 101 λ + 102.5 = 0 (the test above), slowest
    # root (101 - sqrt(101² - 410)) / 2; 1e-6 for the eigenvalue solver's rounding.
    expected = (101.0 - np.sqrt(101.0**2 - 4 * 102.5)) / 2.0
    assert slowest_rates(context)[100.0] == pytest.approx(expected, rel=1e-6)
    # exp(-2 λ 1 s) = 0.129 > 0.1 / 3: warned; exp(-2 λ 2 s) = 0.017 < 0.1 / 3: not.
    with pytest.warns(SweepWarning, match=r"t_final = 1 s is short .*k1 = 100 \(slowest rate"):
        check_convergence_time(context)
    with pytest.warns(SweepWarning, match="t_final = 1 s is short"):
        run_sweep(plan, tmp_path / "s.jsonl", workers=1, certificates=False)
    longer = SweepPlan("pendulum", k1=[100.0], radii=[1.0], directions=1, t_final=2.0)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", SweepWarning)
        assert check_convergence_time(context_for(longer))[100.0] == pytest.approx(expected)


def _plant_result(context, count: int):
    """The plant run at ``count`` evenly spaced times as a SimulationResult (observer = truth)."""
    from flexobs.io.results import SimulationResult

    n = context.n
    t = np.linspace(0.0, context.plan.t_final, count)
    states = context.plant.states(t).reshape(count, 4, n)
    reference = context.reference.evaluate_many(t)
    x = states.copy()
    x[:, 0] -= reference[:, 0]  # (6)
    x[:, 1] -= reference[:, 1]
    robot = context.robot
    return SimulationResult(
        t=t, x=x, x_hat=x.copy(), u=np.zeros((count, n)), reference=reference, xi=x.copy(),
        robot_name=robot.name, robot_fingerprint=robot.fingerprint(),
        joint_names=robot.joint_names,
    )  # fmt: skip


def test_certificates_are_for_the_plant_run_the_sweep_integrates(tmp_path):
    """α1 and the joint box come from the plant run; the certificate holds along that run."""
    from flexobs.sweep.summary import certificate_box
    from flexobs.theory import certify, robot_bounds
    from flexobs.theory.bounds import joint_box

    # PUMA 560, Example 2 over 4 s: qd2 = tanh(2) = 0.96 rad, beyond joint 2's upper limit
    # 0.785 rad, and the plant fed the true state is faster than the reference.
    plan = SweepPlan("puma560", k1=[1e5], radii=[1e-3], directions=1, t_final=4.0)
    context = context_for(plan)
    envelope = context.plant.envelope()
    fine = _plant_result(context, 40_003)  # another grid, ten times as dense
    speed = np.linalg.norm(fine.q1_dot, axis=1)
    assert np.max(speed) <= envelope.alpha1
    # Both grids resolve the peak: near it ‖q1'‖ is flat, so the two grids' (one holds the
    # solver's steps) differ by the curvature times the gap squared, measured 1.3e-6 relative.
    assert envelope.peak_speed == pytest.approx(np.max(speed), rel=1e-5)
    assert envelope.speed_allowance < 0.05 * envelope.peak_speed  # a small addition
    # allowance = twice max‖q1''‖ × h / 2; q1'' by central differences of the dense grid
    # (steps of 1e-4 s, 1 % well above their error on the elastic oscillations)
    acceleration = np.gradient(fine.q1_dot, fine.t, axis=0)
    expected = np.max(np.linalg.norm(acceleration, axis=1)) * envelope.spacing
    assert envelope.speed_allowance == pytest.approx(expected, rel=1e-2)
    assert envelope.alpha1 > 1.2 * np.max(np.linalg.norm(fine.reference[:, 1], axis=1))
    # q1's allowance: twice max|q1_j'| × h / 2, per joint
    np.testing.assert_allclose(
        envelope.q1_allowance, np.max(np.abs(fine.q1_dot), axis=0) * envelope.spacing, rtol=1e-2
    )  # the two grids' peaks of |q1_j'|: up to 0.3 % apart on the wrist's fast small speeds
    urdf_lower, urdf_upper, _ = joint_box(context.robot)
    lower, upper = certificate_box(context.robot, envelope)
    assert np.all(lower <= urdf_lower) and np.all(upper >= urdf_upper)
    assert np.all(fine.q1 >= lower) and np.all(fine.q1 <= upper)
    assert upper[1] >= np.max(fine.q1[:, 1]) > urdf_upper[1] + 0.1
    # The sweep's certificates, and certify() with the run itself as trajectory: it holds.
    result = run_sweep(plan, tmp_path / "s.jsonl", workers=1)
    inputs = result.certificate_inputs
    assert inputs["alpha1"] == envelope.alpha1 and inputs["upper"] == upper.tolist()
    assert "peak ‖q1'‖" in inputs["alpha1_source"]
    assert result.summaries[0].alpha1 == envelope.alpha1
    bounds = robot_bounds(context.robot, lower=lower, upper=upper)
    for bound in ("paper", "sharp"):
        radius, holds, note = result.certificates[1e5][bound]  # paper's: k1 > ~1e5 1/s
        assert holds, note
        c = certify(context.robot, context.gains_for(1e5), envelope.alpha1, bound=bound,
                    bounds=bounds, trajectory=fine)  # fmt: skip
        assert c.holds, c.explanation
        assert c.radius == radius
    # The reference's α1 (peak ‖qd'‖ + 20 %) and the URDF range do not cover this run.
    old = certify(context.robot, context.gains_for(1e5), reference=context.reference,
                  t_final=4.0, trajectory=fine)  # fmt: skip
    assert not old.holds and "above alpha1" in old.explanation
    assert "leaves the range" in old.explanation
    written = write_summary(tmp_path / "s.json", result.summaries, plan, inputs)
    assert json.loads(written.read_text())["certificate_inputs"]["alpha1"] == envelope.alpha1
