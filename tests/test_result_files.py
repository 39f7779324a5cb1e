"""Tests of result files that stand on their own: the robot's description is saved with the
result, a robot is rebuilt from it, and the files of flexobs 0.1 (format 1) still load.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

import flexobs
from flexobs import ArgumentError, ResultFileError, SimulationResult
from flexobs.model.registry import robot_from_description

TESTS_DIR = Path(__file__).resolve().parent
if str(TESTS_DIR) not in sys.path:  # the shared helpers live beside this file
    sys.path.insert(0, str(TESTS_DIR))

ARRAYS = ("t", "x", "x_hat", "u", "reference", "xi")


def small_result(robot: flexobs.ElasticRobot, describe: bool = True) -> SimulationResult:
    """A result of 5 samples with seeded random arrays (only the metadata matters here)."""
    rng = np.random.default_rng(3)
    n, samples = robot.nv, 5
    return SimulationResult(
        t=np.linspace(0.0, 0.04, samples),
        x=rng.normal(size=(samples, 4, n)),
        x_hat=rng.normal(size=(samples, 4, n)),
        u=rng.normal(size=(samples, n)),
        reference=rng.normal(size=(samples, 3, n)),
        xi=rng.normal(size=(samples, 4, n)),
        robot_name=robot.name,
        robot_fingerprint=robot.fingerprint(),
        joint_names=robot.joint_names,
        settings={"note": "test"},
        robot=robot.describe() if describe else {},
    )


def rewrite(source: Path, target: Path, change) -> Path:
    """Copy a result file, passing its metadata through ``change``."""
    with np.load(source) as archive:
        meta = json.loads(str(archive["meta"]))
        arrays = {name: archive[name] for name in ARRAYS}
    change(meta)
    np.savez(target, meta=np.array(json.dumps(meta)), **arrays)
    return target


@pytest.fixture(scope="module")
def coupled_panda() -> flexobs.ElasticRobot:
    """The Panda with a coupled K and a rotor inertia per joint."""
    n = flexobs.models.load("panda", 1.0, 1.0).nv
    rng = np.random.default_rng(8)
    root = rng.normal(size=(n, n))
    K = root @ root.T * 30.0 + 1500.0 * np.eye(n)  # symmetric positive definite, coupled
    return flexobs.models.example_robot("panda", K, rng.uniform(0.05, 0.5, n))


def test_the_description_survives_save_and_load(coupled_panda, tmp_path):
    result = small_result(coupled_panda)
    loaded = SimulationResult.load(result.save(tmp_path / "panda.npz"))
    assert loaded.robot == coupled_panda.describe()
    rebuilt = robot_from_description(loaded.robot)
    assert rebuilt.fingerprint() == coupled_panda.fingerprint()
    np.testing.assert_array_equal(rebuilt.K, coupled_panda.K)  # exactly: JSON keeps every bit
    assert rebuilt.differences(loaded.robot) == []
    with np.load(tmp_path / "panda.npz") as archive:
        assert json.loads(str(archive["meta"]))["format_version"] == 2


def test_a_result_without_a_description_holds_what_it_knows(ur5):
    result = small_result(ur5, describe=False)
    assert result.robot == {
        "name": ur5.name,
        "fingerprint": ur5.fingerprint(),
        "joint_names": list(ur5.joint_names),
    }


def test_a_description_that_contradicts_the_result_is_refused(ur5, pendulum):
    with pytest.raises(ArgumentError, match="robot\\['name'\\] = 'elastic_pendulum' disagrees "
                       "with the result's robot_name = 'ur5'"):  # fmt: skip
        SimulationResult(**{**vars(small_result(ur5)), "robot": pendulum.describe()})
    stiffer = flexobs.models.example_robot("ur5", 2000.0, 0.5)  # same name, other K
    with pytest.raises(ArgumentError, match="robot\\['fingerprint'\\] = .* disagrees with the "
                       "result's robot_fingerprint"):  # fmt: skip
        SimulationResult(**{**vars(small_result(ur5)), "robot": stiffer.describe()})
    with pytest.raises(flexobs.ArgumentTypeError, match="robot must be a dict"):
        SimulationResult(**{**vars(small_result(ur5)), "robot": "ur5"})


def test_a_format_1_file_still_loads(puma, tmp_path):
    def as_version_1(meta):
        del meta["robot"]
        meta["format_version"] = 1

    path = rewrite(small_result(puma).save(tmp_path / "new.npz"), tmp_path / "old.npz",
                   as_version_1)  # fmt: skip
    old = SimulationResult.load(path)
    assert old.robot == {
        "name": "puma560",
        "fingerprint": puma.fingerprint(),
        "joint_names": list(puma.joint_names),
    }
    assert robot_from_description(old.robot).fingerprint() == puma.fingerprint()  # by name
    assert puma.differences(old.robot) == []


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda meta: meta.pop("robot"), "metadata lacks \\['robot'\\]"),
        (lambda meta: meta.update(robot=[1, 2]), "the robot description is not a table"),
        (lambda meta: meta["robot"].update(name="other"), "corrupt: robot\\['name'\\] = 'other'"),
        (lambda meta: meta.update(format_version=3), "has format version 3, this flexobs reads "
         "versions 1, 2"),
        (lambda meta: meta.update(format_version=True), "has format version True"),
    ],
)  # fmt: skip
def test_a_bad_description_in_a_file_is_a_result_file_error(ur5, tmp_path, change, match):
    path = rewrite(small_result(ur5).save(tmp_path / "run.npz"), tmp_path / "bad.npz", change)
    with pytest.raises(ResultFileError, match=match):
        SimulationResult.load(path)


def test_simulate_stores_the_description(pendulum):
    observer = flexobs.Observer(
        pendulum, flexobs.ObserverGains.paper(), flexobs.SigmoidReference([0.5])
    )
    controller = flexobs.TrackingController(pendulum, observer.reference)
    result = flexobs.simulate(observer, controller, 0.05, np.zeros(4), np.zeros(4))
    assert result.robot == pendulum.describe()
