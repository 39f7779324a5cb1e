"""Tests of the ``flexobs`` command line: --version, simulate, info, robots, the option types,
output paths, and results that replay with no robot options.

Most tests call :func:`flexobs.cli.main` in this process (argparse's refusals raise SystemExit);
the replay pages and the entry point are run as ``python -m flexobs`` in a subprocess.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import flexobs
from flexobs import ObserverGains, SimulationResult
from flexobs.cli import main
from flexobs.cli.simulate import read_gains_file

REPO = Path(__file__).resolve().parent.parent
UR5_K = ["1e4", "2e4", "1.5e4", "3e3", "2.5e3", "2e3"]  # [N·m/rad], one per joint


def run_module(*args, cwd: Path, timeout=300) -> subprocess.CompletedProcess:
    """``python -m flexobs ARGS`` in a subprocess, in ``cwd``."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run(
        [sys.executable, "-m", "flexobs", *args],
        cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout,
    )  # fmt: skip


def one_line_error(capsys, command: str) -> str:
    """The single stderr line of a failed command, which must start 'flexobs COMMAND: error: '."""
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith(f"flexobs {command}: error: "), lines[0]
    assert "Traceback" not in captured.err
    return lines[0]


def refused_by_argparse(capsys, argv) -> str:
    """Run ``argv``, which argparse must refuse (exit 2); return its error line."""
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err and captured.out == ""
    (line,) = captured.err.strip().splitlines()  # one line, like every other error
    return line


# ------------------------------------------------------------------------------ --version
def test_version(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out.strip() == f"flexobs {flexobs.__version__}"


def test_the_entry_point_runs(tmp_path):
    completed = run_module("--version", cwd=tmp_path)
    assert completed.returncode == 0 and completed.stdout.strip().startswith("flexobs 0.")


# ------------------------------------------------------------------------------ option types
NUMERIC_OPTIONS = [
    (["info", "ur5", "--rotor-inertia", "1", "--stiffness"], "positive"),
    (["info", "ur5", "--stiffness", "1", "--rotor-inertia"], "positive"),
    (["simulate", "ur5", "--stiffness", "1", "--rotor-inertia", "1", "--t-final"], "positive"),
    (["simulate", "ur5", "--stiffness", "1", "--rotor-inertia", "1", "--sample-time"],
     "positive"),
    (["simulate", "ur5", "--stiffness", "1", "--rotor-inertia", "1", "--amplitude"], "finite"),
    (["simulate", "ur5", "--stiffness", "1", "--rotor-inertia", "1", "--q0"], "finite"),
    (["simulate", "ur5", "--stiffness", "1", "--rotor-inertia", "1", "--velocity-error"],
     "finite"),
    (["example1", "--out", "new", "--t-final"], "positive"),
    (["example1", "--out", "new", "--p1"], "positive"),
    (["example2", "--out", "new", "--speed"], "positive"),
    (["reproduce", "--out", "new", "--t-final"], "positive"),
    (["replay", "result.npz", "--fps"], "positive"),
    (["replay", "result.npz", "--error-gain"], "positive"),
    (["replay", "result.npz", "--stiffness"], "positive"),
]  # fmt: skip


@pytest.mark.parametrize(("argv", "kind"), NUMERIC_OPTIONS)
@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "abc", "-1", "0"])
def test_bad_numbers_are_refused_before_anything_is_made(
    capsys, tmp_path, monkeypatch, argv, kind, value
):
    if kind == "finite" and value in ("-1", "0"):
        return  # a finite option takes negative numbers and zero
    monkeypatch.chdir(tmp_path)
    *argv_head, option = argv
    line = refused_by_argparse(capsys, [*argv_head, f"{option}={value}"])  # '=': '-inf' is no flag
    expected = "a positive number" if kind == "positive" else "a finite number"
    assert line == f"flexobs {argv[0]}: error: argument {option}: expected {expected}, got " \
                   f"{value!r} (see 'flexobs {argv[0]} --help')"  # fmt: skip
    assert list(tmp_path.iterdir()) == []  # no output folder, no file


@pytest.mark.parametrize("value", ["0", "-2", "1.5", "two"])
def test_jobs_must_be_a_positive_integer(capsys, tmp_path, value):
    line = refused_by_argparse(capsys, ["example1", "--out", str(tmp_path / "x"), "--jobs", value])
    assert line.endswith(f"argument --jobs: expected a positive integer, got {value!r} "
                         "(see 'flexobs example1 --help')")  # fmt: skip


def test_one_number_parser_for_the_whole_cli():
    """Only flexobs/cli/options.py makes argparse types; no option is a bare float."""
    makers = [
        path.relative_to(REPO).as_posix()
        for path in sorted((REPO / "flexobs").rglob("*.py"))
        if "ArgumentTypeError(" in path.read_text(encoding="utf-8").replace("errors.Argument", "")
        and "argparse" in path.read_text(encoding="utf-8")
    ]
    assert makers == ["flexobs/cli/options.py"]
    cli = "\n".join(p.read_text(encoding="utf-8") for p in (REPO / "flexobs/cli").glob("*.py"))
    assert re.search(r"\btype=(float|int)\b", cli) is None


# ------------------------------------------------------------------------------ output paths
def _simulate_argv(out: str) -> list[str]:
    return ["simulate", "double_pendulum", "--stiffness", "100", "--rotor-inertia", "0.01",
            "--t-final", "0.05", "--out", out]  # fmt: skip


@pytest.fixture
def no_work(monkeypatch):
    """Make the simulations fail loudly, to show that a refused command never starts one."""

    def forbidden(*args, **kwargs):
        raise AssertionError("a simulation started")

    monkeypatch.setattr("flexobs.simulation.closed_loop.simulate", forbidden)
    monkeypatch.setattr("flexobs.paper.reproduce.reproduce", forbidden)


@pytest.mark.parametrize(
    ("argv", "command", "message"),
    [
        (_simulate_argv("FILE/run.npz"), "simulate", "--out 'FILE/run.npz' cannot be written: "
         "'FILE' is a file, not a folder"),
        (_simulate_argv("FILE/deeper/run.npz"), "simulate", "'FILE' is a file, not a folder"),
        (_simulate_argv("FOLDER.npz"), "simulate", "--out 'FOLDER.npz' is a folder; give a "
         "file name"),
        (["example1", "--out", "FILE"], "example1", "--out 'FILE' is a file, not a folder"),
        (["example2", "--out", "FILE/sub"], "example2", "--out 'FILE/sub' cannot be written"),
        (["reproduce", "--out", "FILE/sub"], "reproduce", "'FILE' is a file, not a folder"),
        (["example1", "--out", "new", "--html", "FILE/page.html"], "example1",
         "--html 'FILE/page.html' cannot be written"),
        (["replay", "RESULT", "--html", "FILE/page.html"], "replay",
         "--html 'FILE/page.html' cannot be written: 'FILE' is a file, not a folder"),
        (["replay", "RESULT", "--html", "FOLDER.npz"], "replay", "is a folder; give a file name"),
    ],
)  # fmt: skip
def test_an_impossible_output_is_one_line_before_any_work(
    capsys, tmp_path, monkeypatch, no_work, pendulum, argv, command, message
):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "FILE").write_text("a file where a folder must go")
    (tmp_path / "FOLDER.npz").mkdir()
    result_file = _pendulum_result(pendulum).save(tmp_path / "result.npz")
    argv = [str(result_file) if a == "RESULT" else a for a in argv]
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(argv) == 2
    assert message in one_line_error(capsys, command)
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_a_folder_that_is_not_writable_is_refused(capsys, tmp_path, monkeypatch, no_work):
    locked = tmp_path / "locked"
    locked.mkdir()
    real_access = os.access

    def access(path, mode):  # as if ``locked`` were read-only, even for root
        return False if Path(path) == locked else real_access(path, mode)

    monkeypatch.setattr("flexobs.cli.options.os.access", access)
    assert main(_simulate_argv(str(locked / "run.npz"))) == 2
    line = one_line_error(capsys, "simulate")
    assert f"the folder {str(locked)!r} is not writable" in line
    assert main(["example1", "--out", str(locked / "sub")]) == 2
    assert "is not writable" in one_line_error(capsys, "example1")


def test_a_write_that_fails_late_is_one_line(capsys, tmp_path, monkeypatch):
    def refuse(self, path):
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(SimulationResult, "save", refuse)
    assert main(_simulate_argv(str(tmp_path / "run.npz"))) == 2
    line = one_line_error(capsys, "simulate")
    assert "Permission denied" in line and "run.npz" in line


# ------------------------------------------------------------------------------ info, robots
def test_info_takes_one_stiffness_per_joint(capsys):
    assert main(["info", "ur5", "--stiffness", *UR5_K, "--rotor-inertia", "0.5"]) == 0
    rows = {line.split()[0]: line.split() for line in capsys.readouterr().out.splitlines()[3:]}
    robot = flexobs.models.load("ur5", 1.0, 1.0)
    for joint, value in zip(robot.joint_names, UR5_K, strict=True):
        assert float(rows[joint][4]) == float(value)  # the stiffness column
        assert float(rows[joint][5]) == 0.5


def test_info_gives_units_per_joint_type(capsys):
    assert main(["info", "panda", "--stiffness", "1000", "--rotor-inertia", "0.2"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1] == "source: example-robot-data model 'panda'"
    arm = [line for line in lines if line.startswith("panda_joint")]
    finger = [line for line in lines if line.startswith("panda_finger_joint1")]
    assert len(arm) == 7 and all(line.endswith("[rad, N·m/rad, kg·m²]") for line in arm)
    assert len(finger) == 1 and finger[0].endswith("[m, N/m, kg]")
    assert " prismatic " in finger[0]


def test_info_without_elastic_parameters_lists_the_joints_to_give_them_for(capsys, tmp_path):
    assert main(["info", "panda"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("robot 'panda': 8 joints, no elastic parameters given (add ")
    panda = flexobs.models.load("panda", 1.0, 1.0)
    assert [line.split()[0] for line in lines[2:]] == list(panda.joint_names)
    assert [line.split()[1] for line in lines[2:]] == list(panda.joint_types)
    assert lines[-1].endswith("[m, N/m, kg]") and lines[2].endswith("[rad, N·m/rad, kg·m²]")
    urdf = tmp_path / "arm.urdf"  # a URDF file without its .elastic.toml: the same
    urdf.write_text(flexobs.models.bundled_urdf("puma560").read_text())
    assert main(["info", str(urdf)]) == 0
    assert capsys.readouterr().out.startswith(f"robot {str(urdf)!r}: 6 joints, no elastic")
    assert main(["info", "puma560"]) == 0  # a bundled model has its parameters
    assert "no elastic parameters" not in capsys.readouterr().out


def test_info_reads_an_elastic_parameters_file(capsys, tmp_path):
    robot = flexobs.models.load("ur5", 1.0, 1.0)
    file = tmp_path / "ur5.elastic.toml"
    file.write_text("\n".join(
        f"[joints.{joint}]\nstiffness = {k}\nrotor_inertia = {0.1 * (i + 1)!r}\n"
        for i, (joint, k) in enumerate(zip(robot.joint_names, UR5_K, strict=True))
    ))  # fmt: skip
    assert main(["info", "ur5", "--elastic-params", str(file), "--rotor-inertia", "0.5"]) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines()[3:]]
    assert [float(row[4]) for row in rows] == [float(k) for k in UR5_K]  # from the file
    assert [float(row[5]) for row in rows] == [0.5] * 6  # the option overrides the file


def test_info_help_gives_units_per_joint_type(capsys):
    with pytest.raises(SystemExit):
        main(["info", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "one per joint in joint order [N·m/rad for a revolute joint, N/m for a prismatic" in text
    assert "[kg·m² for a revolute joint, kg for a prismatic one]" in text


def test_an_unknown_robot_lists_the_names(capsys):
    assert main(["info", "ur6"]) == 2
    line = one_line_error(capsys, "info")
    assert "'ur6' is neither a robot name nor a URDF file; did you mean ur5" in line
    assert "puma560" in line and "panda" in line and "solo12" in line


def test_robots_lists_every_name(capsys):
    assert main(["robots"]) == 0
    rows = [line.split(maxsplit=1) for line in capsys.readouterr().out.splitlines()
            if line.startswith("  ")]  # fmt: skip
    assert [name for name, _ in rows] == flexobs.models.robot_names()
    counts = dict(rows)
    assert counts["elastic_pendulum"] == "1 joint: 1 revolute"
    assert counts["panda"] == "8 joints: 7 revolute, 1 prismatic"


# ------------------------------------------------------------------------------ gains files
def test_a_gains_file_takes_scalars_diagonals_and_matrices(tmp_path):
    file = tmp_path / "gains.toml"
    file.write_text("k1 = 50.0\nP1 = [1.0, 30.0]\nH32 = [[2.0, 0.5], [0.5, 1.0]]\nP4 = 3\n")
    gains = read_gains_file(file)
    expected = ObserverGains(k1=50.0, k2=10.0, P1=[1.0, 30.0], P4=3.0,
                             H32=[[2.0, 0.5], [0.5, 1.0]])  # fmt: skip
    assert gains.describe() == expected.describe()  # k2, P3, H11, H31 as in (25)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("k3 = 1\n", "has unknown keys \\['k3'\\]; expected any of k1, k2, P1, P3, P4, H11"),
        ("k1 = -1\n", "k1 must be positive and finite"),
        ("P1 = [[1, 2], [0, 1]]\n", "P1 must be symmetric"),
        ("k1 = \n", "is not a readable TOML file"),
    ],
)
def test_a_bad_gains_file_says_why(tmp_path, text, match):
    file = tmp_path / "gains.toml"
    file.write_text(text)
    with pytest.raises(flexobs.GainError, match=match):
        read_gains_file(file)
    with pytest.raises(flexobs.GainError, match="gains file .* does not exist"):
        read_gains_file(tmp_path / "missing.toml")


# ------------------------------------------------------------------------------ simulate
def _pendulum_result(pendulum) -> SimulationResult:
    """A few samples of Example 1's pendulum, with its description."""
    observer = flexobs.Observer(pendulum, ObserverGains.paper(), flexobs.SigmoidReference([0.5]))
    controller = flexobs.TrackingController(pendulum, observer.reference)
    return flexobs.simulate(pendulum, observer, controller, 0.05, np.zeros(4))


def test_simulate_starts_at_rest_in_equilibrium_on_the_reference(capsys, tmp_path):
    out = tmp_path / "runs" / "panda"  # a missing folder is made, .npz added
    argv = ["simulate", "panda", "--stiffness", "3000", "--rotor-inertia", "0.4",
            "--t-final", "0.2", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    assert capsys.readouterr().out.startswith(f"wrote {out}.npz: robot 'panda' (8 joints)")
    result = SimulationResult.load(out.with_suffix(".npz"))
    robot = flexobs.models.load("panda", 3000.0, 0.4)
    assert result.robot == robot.describe()
    q1, q2 = result.q1[0], result.q2[0]
    np.testing.assert_array_equal(q1, np.zeros(8))  # qd(0) = 0
    # the springs hold the links: K (q1 - q2) + h(q1) = 0 (1), to rounding of the solve
    np.testing.assert_allclose(robot.K @ (q1 - q2) + robot.h(q1), 0.0, atol=1e-9)
    np.testing.assert_array_equal(result.q1_dot[0], 0.0)
    np.testing.assert_array_equal(result.q2_dot[0], 0.0)
    # default reference: 0.5 tanh(t/2) on the seven revolute joints, the finger held still
    t = result.t[-1]
    expected = np.r_[np.full(7, 0.5 * np.tanh(t / 2)), 0.0]
    np.testing.assert_allclose(result.reference[-1, 0], expected, rtol=1e-12, atol=0.0)


def test_simulate_with_a_gains_file_and_per_joint_values(capsys, tmp_path):
    gains = tmp_path / "gains.toml"
    gains.write_text("k1 = 80.0\nP1 = [1.0, 20.0]\nH32 = [[2.0, 0.5], [0.5, 1.0]]\n")
    out = tmp_path / "dp.npz"
    argv = ["simulate", "double_pendulum", "--stiffness", "150", "250", "--rotor-inertia",
            "0.01", "0.02", "--gains", str(gains), "--reference", "constant", "--set-point",
            "0.2", "-0.1", "--q0", "0", "--velocity-error", "0.3", "--t-final", "0.1",
            "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    result = SimulationResult.load(out)
    assert result.settings["observer"]["gains"] == read_gains_file(gains).describe()
    assert result.robot["stiffness"] == [[150.0, 0.0], [0.0, 250.0]]
    assert result.robot["rotor_inertia"] == [0.01, 0.02]
    np.testing.assert_array_equal(result.reference[:, 0], np.tile([0.2, -0.1], (result.t.size, 1)))
    np.testing.assert_array_equal(result.q1[0], [0.0, 0.0])
    # the estimate starts with both velocity estimates off by 0.3, positions exact:
    # x̃ = x - x̂, so x̃2(0) = x̃4(0) = -0.3 (to rounding of the observer's initial state)
    np.testing.assert_allclose(result.error[0], [[0, 0], [-0.3, -0.3], [0, 0], [-0.3, -0.3]],
                               atol=1e-12)  # fmt: skip


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--reference", "constant"], "--reference constant needs --set-point"),
        (["--set-point", "0.1"], "--set-point belongs to --reference constant, not sigmoid"),
        (["--reference", "constant", "--set-point", "0", "--amplitude", "1"],
         "--amplitude belongs to --reference sigmoid"),
        (["--amplitude", "1", "2", "3"], "--amplitude has 3 values; give one, or one per joint "
         "of robot 'double_pendulum' (2: "),
        (["--gains", "nowhere.toml"], "gains file 'nowhere.toml' does not exist"),
        (["--method", "RK99"], "got 'RK99'"),
    ],
)  # fmt: skip
def test_simulate_refuses_inconsistent_options(capsys, tmp_path, monkeypatch, extra, message):
    monkeypatch.chdir(tmp_path)
    assert main([*_simulate_argv("run.npz"), *extra]) == 2
    assert message in one_line_error(capsys, "simulate")
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------------------ replay
@pytest.fixture(scope="module")
def saved_runs(tmp_path_factory) -> dict:
    """UR5 and Panda results written by 'flexobs simulate', per-joint stiffness on the UR5."""
    folder = tmp_path_factory.mktemp("runs")
    runs = {
        "ur5": ["--stiffness", *UR5_K, "--rotor-inertia", "0.5"],
        "panda": ["--stiffness", "2000", "--rotor-inertia", "0.3"],
    }
    for name, options in runs.items():
        argv = ["simulate", name, *options, "--t-final", "0.5", "--velocity-error", "0.2",
                "--out", str(folder / f"{name}.npz")]  # fmt: skip
        assert main(argv) == 0
    return {name: folder / f"{name}.npz" for name in runs}


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_a_simulated_result_replays_with_no_robot_options(saved_runs, tmp_path, name):
    completed = run_module("replay", str(saved_runs[name]), "--html", "page.html", cwd=tmp_path)
    assert completed.returncode == 0, completed.stderr
    assert completed.stdout.startswith("wrote page.html (")
    page = (tmp_path / "page.html").read_text(encoding="utf-8")
    assert page.lstrip().lower().startswith("<!doctype html") or "<html" in page[:2000]


def test_a_replay_with_other_stiffness_says_which_joint_differs(capsys, saved_runs, tmp_path):
    argv = ["replay", str(saved_runs["ur5"]), "--stiffness", *UR5_K[:2], "9e3", *UR5_K[3:],
            "--html", str(tmp_path / "page.html")]  # fmt: skip
    assert main(argv) == 2
    line = one_line_error(capsys, "replay")
    assert "joint 'elbow_joint' stiffness: 9000 N·m/rad for this robot, 15000 N·m/rad in the " \
           "result" in line  # fmt: skip
    assert "shoulder_pan_joint" not in line  # only what differs
    assert list(tmp_path.iterdir()) == []


def test_a_replay_with_another_robot_says_what_differs(capsys, saved_runs, tmp_path):
    argv = ["replay", str(saved_runs["ur5"]), "--robot", "ur10", "--stiffness", *UR5_K,
            "--rotor-inertia", "0.5", "--html", str(tmp_path / "page.html")]  # fmt: skip
    assert main(argv) == 2
    line = one_line_error(capsys, "replay")
    assert re.search("computed for robot 'ur5'.*rigid-body fingerprint", line), line


def test_a_result_of_an_in_memory_robot_needs_the_robot(capsys, tmp_path, pendulum):
    robot = flexobs.ElasticRobot(pendulum.model, pendulum.K, pendulum.rotor_inertia, name="mine")
    result_file = _pendulum_result(robot).save(tmp_path / "mine.npz")
    page = tmp_path / "page.html"
    assert main(["replay", str(result_file), "--html", str(page)]) == 2
    line = one_line_error(capsys, "replay")
    assert "'mine' was built from a pinocchio.Model in memory and cannot be rebuilt" in line
    assert "--robot" in line and not page.exists()


def test_a_named_robot_takes_the_values_the_result_stores(capsys, tmp_path, pendulum):
    """--robot alone: K and B3 come from the result (before the URDF's own file)."""
    robot = flexobs.ElasticRobot(pendulum.model, 150.0, 0.03, name="mine")  # file: 100, 0.02
    result_file = _pendulum_result(robot).save(tmp_path / "mine.npz")
    page = tmp_path / "page.html"
    argv = ["replay", str(result_file), "--html", str(page), "--robot"]
    assert main([*argv, "elastic_pendulum"]) == 0 and page.is_file()
    capsys.readouterr()
    page.unlink()
    assert main([*argv, "elastic_pendulum", "--stiffness", "100"]) == 2  # given values win
    assert "stiffness: 100 N·m/rad for this robot, 150 N·m/rad in" in one_line_error(
        capsys, "replay"
    )
    assert main([*argv, "ur5"]) == 2  # six joints: the stored 1x1 K does not apply
    assert "'ur5' comes without elastic parameters" in one_line_error(capsys, "replay")
    assert not page.exists()


def test_an_old_result_replays_with_the_values_given(capsys, tmp_path, pendulum):
    """A format-1 file of a bundled model rebuilds by name; its stiffness can be overridden."""
    path = _pendulum_result(pendulum).save(tmp_path / "new.npz")
    with np.load(path) as archive:
        meta = json.loads(str(archive["meta"]))
        arrays = {key: archive[key] for key in archive.files if key != "meta"}
    del meta["robot"]
    meta["format_version"] = 1
    old = tmp_path / "old.npz"
    np.savez(old, meta=np.array(json.dumps(meta)), **arrays)
    assert main(["replay", str(old), "--html", str(tmp_path / "a.html")]) == 0
    assert (tmp_path / "a.html").is_file()
    capsys.readouterr()
    assert main(["replay", str(old), "--stiffness", "101", "--html", str(tmp_path / "b.html")]) == 2
    line = one_line_error(capsys, "replay")
    assert "the result holds no elastic parameters to compare" in line


def test_a_failed_simulation_keeps_what_was_computed(capsys, tmp_path, monkeypatch, pendulum):
    partial = _pendulum_result(pendulum)

    def diverge(*args, **kwargs):
        raise flexobs.SimulationError("simulation of 'x' stopped at t = 0.05 s", partial)

    monkeypatch.setattr("flexobs.simulation.closed_loop.simulate", diverge)
    out = tmp_path / "run.npz"
    assert main(_simulate_argv(str(out))) == 2
    line = one_line_error(capsys, "simulate")
    assert line.endswith(f"stopped at t = 0.05 s; what was computed is in {out}")
    np.testing.assert_array_equal(SimulationResult.load(out).x, partial.x)


def test_replay_takes_the_elastic_parameters_of_a_file(capsys, tmp_path):
    result_file = tmp_path / "dp.npz"
    argv = ["simulate", "double_pendulum", "--stiffness", "150", "250", "--rotor-inertia",
            "0.01", "--t-final", "0.05", "--out", str(result_file)]  # fmt: skip
    assert main(argv) == 0
    joints = SimulationResult.load(result_file).joint_names
    same, other = tmp_path / "same.toml", tmp_path / "other.toml"
    for file, second in ((same, 250), (other, 260)):
        file.write_text(f"[joints.{joints[0]}]\nstiffness = 150\n"
                        f"[joints.{joints[1]}]\nstiffness = {second}\n")  # fmt: skip
    capsys.readouterr()
    page = tmp_path / "page.html"
    replay = ["replay", str(result_file), "--html", str(page), "--elastic-params"]
    assert main([*replay, str(other)]) == 2
    line = one_line_error(capsys, "replay")
    assert f"joint {joints[1]!r} stiffness: 260 N·m/rad for this robot, 250 N·m/rad in" in line
    assert f"{joints[0]!r}" not in line and not page.exists()
    assert main([*replay, str(same)]) == 0
    assert page.is_file()
