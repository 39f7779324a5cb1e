"""Tests of a sweep of any ElasticRobot: plan, start at rest, records, resume, Dask, CLI."""

from __future__ import annotations

import dataclasses
import json
import pickle

import numpy as np
import pytest

from flexobs.cli import main
from flexobs.errors import ArgumentError, ArgumentTypeError
from flexobs.estimators.catalogue import default_gains, gains_preset
from flexobs.estimators.observer import Observer
from flexobs.model.reference import CallableReference, SigmoidReference
from flexobs.model.registry import load
from flexobs.model.robot import ElasticRobot
from flexobs.simulation.closed_loop import simulate
from flexobs.simulation.controller import TrackingController
from flexobs.sweep import SweepPlan, read_sweep, run_sweep
from flexobs.sweep import plan as plan_module
from flexobs.sweep.engine import context_for, plan_setup, run_chunk

STIFFNESS, ROTOR_INERTIA = 2000.0, 0.5  # [N·m/rad], [kg·m²]: a stiff UR5, as in the README


def _ur5(stiffness=STIFFNESS) -> ElasticRobot:
    return load("ur5", stiffness, ROTOR_INERTIA)


def _tiny(robot, **options) -> SweepPlan:
    """2 k1 x 2 radii x 2 directions = 8 runs of 0.5 s."""
    values = {"k1": [10.0, 100.0], "radii": [0.1, 10.0], "directions": 2, "t_final": 0.5,
              "samples": 26}  # fmt: skip
    values.update(options)
    return SweepPlan(robot, **values)


def _strip(records: dict) -> dict:
    return {i: records[i] for i in sorted(records)}


def _forget_plans(monkeypatch) -> list:
    """Empty the process's plan and robot caches, as on a fresh worker; count the rebuilds."""
    monkeypatch.setattr(plan_module, "_PLANS", type(plan_module._PLANS)())
    monkeypatch.setattr(plan_module, "_ROBOTS", {})
    from flexobs.model import registry

    calls = []
    real = registry.robot_from_description

    def counted(description, **options):
        calls.append(description["name"])
        return real(description, **options)

    monkeypatch.setattr(registry, "robot_from_description", counted)
    return calls


# ---------------------------------------------------------------------------------------- plan
def test_robot_plan_defaults_and_validation():
    robot = _ur5()
    plan = _tiny(robot)
    paper = gains_preset("paper").describe()
    assert plan.gains.describe() == default_gains(robot).describe() == paper
    # flexobs simulate's reference: 0.5 rad on every revolute joint (the UR5 has only those)
    assert plan.reference.describe() == SigmoidReference([0.5] * 6).describe()
    assert plan.label == "ur5" and not plan.is_example
    description = plan.describe()
    assert description["robot"] == robot.describe()
    assert description["gains"] == plan.gains.describe()
    assert description["reference"] == plan.reference.describe()
    json.dumps(description)  # JSON as it stands
    with pytest.raises(ArgumentError, match="reference has 1 coordinates, robot 'ur5' has 6"):
        _tiny(robot, reference=SigmoidReference([1.0]))
    with pytest.raises(ArgumentTypeError, match="reference must be one of SigmoidReference"):
        _tiny(robot, reference=CallableReference(lambda t: np.zeros((3, 6)), 6))
    with pytest.raises(ArgumentTypeError, match="gains must be ObserverGains, got str"):
        _tiny(robot, gains="paper")
    with pytest.raises(ArgumentError, match="gains belongs to a plan of an ElasticRobot"):
        SweepPlan("pendulum", k1=[1.0], radii=[1.0], gains=gains_preset("paper"))
    with pytest.raises(ArgumentTypeError, match="robot must be one of .* or an ElasticRobot"):
        SweepPlan(3, k1=[1.0], radii=[1.0])


def test_robot_plan_pickles_as_its_description_and_rebuilds_the_robot(monkeypatch):
    robot = _ur5()
    plan = _tiny(robot)
    payload = pickle.dumps(plan)
    # The plan travels without the pinocchio model (the robot alone pickles to ~200 kB).
    assert len(payload) < len(pickle.dumps(robot)) / 20
    calls = _forget_plans(monkeypatch)
    rebuilt = pickle.loads(payload)
    assert calls == ["ur5"]  # rebuilt from its source, once
    assert rebuilt == plan and rebuilt is not plan
    assert rebuilt.robot.fingerprint() == robot.fingerprint()
    assert pickle.loads(payload) is rebuilt  # the second task of a worker finds it
    assert calls == ["ur5"]
    assert SweepPlan.from_description(plan.describe()) is rebuilt


def test_a_rebuilt_robot_must_match_the_recorded_fingerprint(monkeypatch):
    description = _tiny(_ur5()).describe()
    _forget_plans(monkeypatch)
    description["robot"]["fingerprint"] = "0000000000000000"
    with pytest.raises(ArgumentError, match="has fingerprint .* the plan recorded '0000"):
        SweepPlan.from_description(description)


def test_a_robot_made_in_memory_travels_pickled(monkeypatch):
    ur5 = _ur5()
    robot = ElasticRobot(ur5.model, STIFFNESS, ROTOR_INERTIA, name="mine")  # source: model
    plan = _tiny(robot, k1=[100.0], radii=[1.0], directions=1)
    payload = pickle.dumps(plan)
    calls = _forget_plans(monkeypatch)
    rebuilt = pickle.loads(payload)
    assert calls == [] and rebuilt == plan
    assert run_chunk(rebuilt, [0]) == run_chunk(plan.describe(), [0])


# ------------------------------------------------------------------------- start and physics
def test_the_plant_starts_at_rest_with_the_springs_holding_the_links():
    robot = _ur5()
    plan = _tiny(robot, reference=SigmoidReference([0.5] * 6, [0.0, -1.0, 1.0, 0.0, 0.5, 0.0]))
    _, _, reference, controller, x0 = plan_setup(plan)
    n = robot.nv
    q1 = x0[:n]
    np.testing.assert_array_equal(q1, reference.evaluate(0.0)[0])  # at qd(0)
    np.testing.assert_array_equal(x0[n : 2 * n], 0.0)
    np.testing.assert_array_equal(x0[3 * n :], 0.0)
    # Springs hold the links: K (q2 - q1) = h(q1) by an independent computation of gravity
    # (RNEA at rest), to rounding of the linear solve (1e-9 of the gravity torques).
    h = robot.rnea(q1, np.zeros(n), np.zeros(n))
    assert np.linalg.norm(h) > 10.0  # the UR5's gravity load is not zero there
    np.testing.assert_allclose(robot.K @ (x0[2 * n : 3 * n] - q1), h, rtol=1e-9, atol=1e-9)
    # So the links do not accelerate at t = 0 whatever the motor torque: q1'' = 0.
    u = np.zeros(n)
    controller.torque(0.0, x0[:n], x0[n : 2 * n], x0[2 * n : 3 * n], x0[3 * n :], u)
    derivative = robot.plant_derivative(x0, u)
    np.testing.assert_allclose(derivative[n : 2 * n], 0.0, atol=1e-8)  # rounding of B1⁻¹ h


def test_robot_run_matches_simulate():
    """The error of a sweep run on the UR5 against simulate()'s closed loop from the same start."""
    robot = _ur5()
    plan = _tiny(robot, k1=[100.0], radii=[0.5], directions=1, samples=11)
    context = context_for(plan)
    observer, errors, v0, status, _, _ = context.trajectory(0)
    assert status == 0
    n = robot.nv
    # Built here from their definitions, not from the sweep's code.
    reference = SigmoidReference([0.5] * n)
    gains = dataclasses.replace(gains_preset("paper"), k1=100.0)
    mine = Observer(robot, gains, reference)
    controller = TrackingController(robot, reference)
    x0, _ = robot.rest_state(np.zeros(n))
    w0 = 0.5 * plan.direction_vectors(4 * n)[0]
    x_hat0 = x0 - w0.reshape(4, n)  # qd(0) = 0, qd'(0) = 0.25: x̂ = x - w̃ in (6) coordinates
    result = simulate(mine, controller, 0.5, x0, x_hat0, feedback="state", rtol=1e-11,
                      atol=1e-13, sample_time=0.05)  # fmt: skip
    expected = (result.x - result.x_hat).reshape(len(result.t), -1)
    np.testing.assert_allclose(errors[0], w0, atol=1e-12)  # the start is exact
    # The sweep runs at rtol 1e-8, atol 1e-10, simulate at 1e-11: agreement to 1e-6 of the
    # initial error size, as for the paper's examples.
    np.testing.assert_allclose(errors, expected, rtol=0, atol=1e-6 * 0.5)
    assert observer.gains.k1 == 100.0 and v0[-1] < v0[0]


# ------------------------------------------------------------------- records, resume, certify
def test_example_records_and_header_are_those_of_before():
    """The paper's examples give the records and header of the sweep before any robot."""
    plan = SweepPlan("pendulum", k1=[30.0, 100.0], radii=[0.1, 1.0, 10.0], directions=2,
                     t_final=1.0, samples=51)  # fmt: skip
    (record,) = run_chunk(plan, [1])
    # Recorded by the sweep of the examples alone (k1 = 30, radius 0.1, direction 1). Exact
    # where discrete; the final error to 1e-6 relative: another floating-point order may move
    # LSODA's steps within its rtol 1e-8.
    assert (record["status"], record["converged"], record["t_converge"]) == (
        "converged", True, pytest.approx(0.94, abs=1e-12),
    )  # fmt: skip
    assert record["final_error"] == pytest.approx(0.02907743084750109, rel=1e-6)
    assert record["rate"] == pytest.approx(1.106389812986048, rel=1e-6)
    assert sorted(record) == sorted(
        ["run", "k1", "radius", "direction", "method", "evaluations", "status", "converged",
         "t_converge", "rate", "t_stop", "final_error", "max_error", "v0_ratio", "v0_growth",
         "message"]
    )  # fmt: skip
    assert plan.describe() == {
        "robot": "pendulum", "k1": [30.0, 100.0], "radii": [0.1, 1.0, 10.0], "directions": 2,
        "seed": 0, "t_final": 1.0, "samples": 51, "converge_fraction": 0.1, "v0_floor": 1e-16,
        "divergence_limit": 1e6, "rtol": 1e-8, "atol": 1e-10, "max_evaluations": 200_000,
    }  # fmt: skip
    from flexobs.sweep.run import sweep_header

    robot, gains, reference, _, _ = plan_setup(plan)
    header = sweep_header(plan, robot, gains, reference)
    assert sorted(header) == ["directions", "flexobs_version", "format", "format_version",
                              "gains", "plan", "robot", "robot_fingerprint"]  # fmt: skip
    assert header["robot_fingerprint"] == "d0ff64ab05077a06"


def test_robot_sweep_file_certificates_and_resume(tmp_path):
    robot = _ur5()
    plan = _tiny(robot)
    path = tmp_path / "ur5.jsonl"
    result = run_sweep(plan, path, workers=1)
    header, records = read_sweep(path)
    assert _strip(records) == _strip(result.records) and len(records) == plan.size
    assert header["plan"] == plan.describe() and header["robot"] == "ur5"
    assert header["robot_fingerprint"] == robot.fingerprint()
    assert header["gains"] == plan.gains.describe()
    assert header["reference"] == plan.reference.describe()
    assert all(r["status"] in ("converged", "unconverged") for r in records.values())
    # The certified radii of the plan's gains (k1 replaced), for its plant run: α1 its peak
    # link speed, the bounds over the joint box that holds the URDF range and the run's q1(t).
    from flexobs.sweep.engine import context_for
    from flexobs.theory import certify, robot_bounds

    envelope = context_for(plan).plant.envelope()
    inputs = result.certificate_inputs
    assert inputs["alpha1"] == envelope.alpha1
    bounds = robot_bounds(robot, lower=inputs["lower"], upper=inputs["upper"])
    assert bounds.lower.tolist() == inputs["lower"] and bounds.upper.tolist() == inputs["upper"]
    # The UR5's joints without limits or with limits a full turn apart keep one turn (B1 and
    # C1 are 2π-periodic in them): no range is wider than that.
    widths = np.array(inputs["upper"]) - np.array(inputs["lower"])
    assert np.all(widths <= 2 * np.pi + 1e-12)
    for k1 in plan.k1:
        gains = dataclasses.replace(plan.gains, k1=k1)
        for bound in ("paper", "sharp"):
            expected = certify(robot, gains, envelope.alpha1, bound=bound, bounds=bounds)
            assert result.certificates[k1][bound][:2] == (expected.radius, expected.holds)
    # Resuming the same plan adds nothing; with an equal robot loaded anew it is the same plan.
    again = run_sweep(_tiny(_ur5()), path, resume=True, workers=1, certificates=False)
    assert again.new_runs == 0


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            {"robot": "stiffness"},
            r"robot: joint 'elbow_joint' stiffness: 3000 N·m/rad for this robot, 2000 N·m/rad in "
            r"the file",
        ),
        ({"gains": "P1"}, r"gains P1 differs: file has 1.0, asked 2.0"),
        ({"reference": "amplitude"}, r"reference amplitude differs: file has \[0.5, 0.5"),
        ({"robot": "other"}, r"robot: number of joints: 2 for this robot"),
        ({"robot": "example"}, r"robot differs: file has 'ur5', asked 'pendulum'"),
    ],
)
def test_resume_refuses_another_robot_gains_or_reference(tmp_path, change, message):
    path = tmp_path / "ur5.jsonl"
    small = {"k1": [100.0], "radii": [1.0], "directions": 1, "t_final": 0.2, "samples": 11}
    run_sweep(_tiny(_ur5(), **small), path, workers=1, certificates=False)
    what, value = next(iter(change.items()))
    if value == "stiffness":
        other = _tiny(_ur5([2000.0, 2000.0, 3000.0, 2000.0, 2000.0, 2000.0]), **small)
    elif value == "P1":
        other = _tiny(_ur5(), gains=dataclasses.replace(gains_preset("paper"), P1=2.0), **small)
    elif value == "amplitude":
        other = _tiny(_ur5(), reference=SigmoidReference([0.3] * 6), **small)
    elif value == "other":
        other = _tiny(load("double_pendulum", 100.0, 0.01), **small)
    else:
        other = SweepPlan("pendulum", **small)
    with pytest.raises(ArgumentError, match=r"--resume: .* holds another sweep: .*" + message):
        run_sweep(other, path, resume=True, workers=1, certificates=False)
    _, records = read_sweep(path)
    assert len(records) == 1  # nothing appended


# ---------------------------------------------------------------------------------- executors
def test_workers_and_a_dask_cluster_of_processes_give_the_records_of_one_process(
    tmp_path, dask_distributed
):
    from dask.distributed import LocalCluster

    plan = _tiny(load("double_pendulum", 100.0, 0.01))
    local = run_sweep(plan, tmp_path / "one.jsonl", workers=1, certificates=False)
    two = run_sweep(plan, tmp_path / "two.jsonl", workers=2, certificates=False)
    assert _strip(two.records) == _strip(local.records)
    # Worker processes of their own: the plan reaches them pickled, as its description, and
    # they rebuild the robot from its source.
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=True,
                      dashboard_address=":0") as cluster:  # fmt: skip
        remote = run_sweep(plan, tmp_path / "dask.jsonl", scheduler=cluster.scheduler_address,
                           certificates=False)  # fmt: skip
    assert _strip(remote.records) == _strip(local.records)


# ------------------------------------------------------------------------------------- CLI
UR5 = ["--robot", "ur5", "--stiffness", "2000", "--rotor-inertia", "0.5", "--k1", "10", "100",
       "--radii", "0.1", "10", "--directions", "2", "--t-final", "0.5", "--workers", "1",
       "--quiet"]  # fmt: skip


def test_cli_sweeps_a_registry_robot_and_refuses_a_changed_one(tmp_path, capsys):
    out = tmp_path / "ur5.jsonl"
    assert main(["sweep", *UR5, "--out", str(out), "--summary", str(tmp_path / "s.json")]) == 0
    printed = capsys.readouterr().out
    assert "ur5: 8 runs (8 new" in printed and "| k1 [1/s] |" in printed
    header, records = read_sweep(out)
    assert len(records) == 8 and header["reference"] == SigmoidReference([0.5] * 6).describe()
    assert header["gains"] == gains_preset("paper").describe()
    # The same sweep through Python gives the same records.
    plan = SweepPlan(_ur5(), k1=[10.0, 100.0], radii=[0.1, 10.0], directions=2, t_final=0.5)
    assert SweepPlan.from_description(header["plan"]) == plan
    assert _strip(records) == _strip(run_sweep(plan, tmp_path / "py.jsonl", workers=1,
                                               certificates=False).records)  # fmt: skip
    summary = json.loads((tmp_path / "s.json").read_text())["summary"]
    assert [row["k1"] for row in summary] == [10.0, 100.0]
    assert all(row["sharp_radius"] is not None for row in summary)  # certified for the UR5
    capsys.readouterr()  # run_sweep's SweepWarning (t_final 0.5 s), if no filter caught it
    changed = [a if a != "2000" else "2500" for a in UR5]
    assert main(["sweep", *changed, "--out", str(out), "--resume"]) == 2
    error = capsys.readouterr().err
    assert "robot: joint 'shoulder_pan_joint' stiffness: 2500 N·m/rad for this robot" in error
    assert error.count("\n") == 1
    assert main(["sweep", *UR5, "--gains", "example2", "--out", str(out), "--resume"]) == 2
    assert "gains P1 differs: file has 1.0, asked [1.0, 170.0, 50.0, 1.0" in capsys.readouterr().err
    assert main(["sweep", *UR5, "--amplitude", "0.2", "--out", str(out), "--resume"]) == 2
    assert "reference amplitude differs" in capsys.readouterr().err


def test_cli_gains_file_and_amplitude_per_joint(tmp_path, capsys):
    gains = tmp_path / "gains.toml"
    gains.write_text("k1 = 5.0\nk2 = 20.0\nP1 = [1.0, 2.0]\n")
    out = tmp_path / "d.jsonl"
    arguments = ["sweep", "--robot", "double_pendulum", "--stiffness", "100",
                 "--rotor-inertia", "0.01", "--gains", str(gains), "--amplitude", "0.3", "0",
                 "--k1", "50", "--radii", "1", "--directions", "1", "--t-final", "0.3",
                 "--workers", "1", "--quiet", "--out", str(out)]  # fmt: skip
    assert main(arguments) == 0
    header, _ = read_sweep(out)
    assert header["gains"]["k2"] == 20.0 and header["gains"]["P1"] == [1.0, 2.0]
    assert header["reference"]["amplitude"] == [0.3, 0.0]


OWN = ["--robot", "ur5", "--stiffness", "2000", "--rotor-inertia", "0.5"]


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (
            ["--robot", "pendulum", "--stiffness", "10"],
            "--stiffness belongs to a robot of one's own; --robot pendulum is the paper's",
        ),
        (["--robot", "puma560", "--gains", "paper"], "--gains belongs to a robot of one's own"),
        ([*OWN, "--gains", "auto"], "--gains auto designs gains for sensors"),
        (
            [*OWN, "--amplitude", "1", "2"],
            "--amplitude has 2 values; give one, or one per joint of robot 'ur5' (6",
        ),
        (["--robot", "ur5"], "robot 'ur5' comes without elastic parameters"),
        (["--robot", "no_such_robot"], "no_such_robot"),
        ([*OWN, "--gains", "missing.toml"], "gains file 'missing.toml' does not exist"),
    ],
)
def test_cli_robot_errors_are_one_line(tmp_path, capsys, arguments, message, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code = main(["sweep", *arguments, "--out", str(tmp_path / "s.jsonl"), "--quiet"])
    assert code == 2
    error = capsys.readouterr().err
    assert message in error and error.count("\n") == 1, error
    assert not (tmp_path / "s.jsonl").exists()


def test_cli_sweeps_a_urdf_file_and_refuses_it_once_its_elastic_file_changed(tmp_path, capsys):
    import shutil

    from flexobs.model.registry import bundled_urdf

    urdf = tmp_path / "mine.urdf"
    shutil.copy(bundled_urdf("elastic_pendulum"), urdf)
    elastic = tmp_path / "mine.elastic.toml"
    elastic.write_text("[joints.joint1]\nstiffness = 100.0\nrotor_inertia = 0.02\n")
    base = ["sweep", "--robot", str(urdf), "--k1", "100", "--radii", "1", "--directions", "4",
            "--t-final", "0.3", "--quiet"]  # fmt: skip
    out = tmp_path / "mine.jsonl"
    assert main([*base, "--workers", "2", "--out", str(out)]) == 0
    assert "elastic_pendulum: 4 runs (4 new" in capsys.readouterr().out  # the URDF's name
    header, records = read_sweep(out)
    assert header["plan"]["robot"]["source"] == {"kind": "urdf", "path": str(urdf.resolve())}
    assert header["gains"] == gains_preset("paper").describe()  # not the bundled model's
    assert main([*base, "--workers", "1", "--out", str(tmp_path / "one.jsonl")]) == 0
    assert _strip(read_sweep(tmp_path / "one.jsonl")[1]) == _strip(records)
    elastic.write_text("[joints.joint1]\nstiffness = 120.0\nrotor_inertia = 0.02\n")
    capsys.readouterr()
    assert main([*base, "--workers", "1", "--out", str(out), "--resume"]) == 2
    error = capsys.readouterr().err
    assert "robot: joint 'joint1' stiffness: 120 N·m/rad for this robot, 100 N·m/rad" in error
