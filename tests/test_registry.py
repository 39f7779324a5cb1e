"""Tests of the robot registry (flexobs.models): names, descriptions, rebuilding, differences.

The example-robot-data table is checked against the installed package: every URDF it ships is
tried, and the table must name exactly those that load as model (1).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import flexobs
from flexobs import ElasticRobot, FlexobsError, ModelError, ParameterError
from flexobs.model import registry
from flexobs.model.registry import robot_from_description

UR5_STIFFNESS = [1.0e4, 2.0e4, 1.5e4, 3.0e3, 2.5e3, 2.0e3]  # [N·m/rad], one per joint
UR5_ROTOR = [0.8, 0.9, 0.5, 0.1, 0.12, 0.08]  # [kg·m²]


def robots_folder() -> Path:
    return registry.example_robot_data_share() / "example-robot-data" / "robots"


# ------------------------------------------------------------------------ the name table
def test_example_robot_table_names_exactly_the_urdfs_that_load():
    loadable = set()
    for path in sorted(robots_folder().rglob("*.urdf")):
        try:
            ElasticRobot.from_urdf(path, 1.0, 1.0)
        except FlexobsError:
            continue
        loadable.add(path.relative_to(robots_folder()).as_posix())
    table = list(registry.EXAMPLE_ROBOTS.values())
    assert len(set(table)) == len(table), "two names for one file"
    assert set(table) - loadable == set(), "names in the table that do not load"
    assert loadable - set(table) == set(), "loadable URDFs missing from the table"
    assert len(table) > 50  # the package ships about 70 URDFs, not three


def test_robot_names_lists_bundled_then_example_robots():
    names = registry.robot_names()
    assert names[:2] == ["elastic_pendulum", "puma560"]
    assert names[2:] == list(registry.EXAMPLE_ROBOTS)
    assert len(set(names)) == len(names)


@pytest.mark.parametrize(
    ("name", "nv", "types"),
    [
        ("ur5", 6, {"revolute"}),
        ("panda", 8, {"revolute", "prismatic"}),  # 7 arm joints, a finger (the other mimics it)
        ("double_pendulum_continuous", 2, {"revolute"}),  # continuous joints become revolute
        ("solo12", 12, {"revolute"}),
    ],
)
def test_load_by_name_records_its_source(name, nv, types):
    robot = flexobs.models.load(name, 1000.0, 0.5)
    assert robot.name == name and robot.nv == nv and set(robot.joint_types) == types
    assert robot.source == {"kind": "example-robot-data", "name": name}
    assert robot.urdf_path == registry.robot_urdf(name)
    assert robot.urdf_path.is_file()


@pytest.mark.parametrize("name", ["elastic_pendulum", "puma560"])
def test_bundled_models_record_their_source(name):
    robot = flexobs.models.load(name)
    assert robot.source == {"kind": "bundled", "name": name}
    same = getattr(flexobs.models, name)()
    assert same.fingerprint() == robot.fingerprint() and same.source == robot.source


def test_load_by_path_records_the_absolute_path(tmp_path, monkeypatch):
    for suffix in (".urdf", ".elastic.toml"):
        shutil.copy(registry.bundled_urdf("elastic_pendulum").with_suffix(suffix), tmp_path)
    shutil.copy(
        registry.bundled_urdf("elastic_pendulum").with_name("elastic_pendulum.elastic.toml"),
        tmp_path,
    )
    monkeypatch.chdir(tmp_path)
    robot = flexobs.models.load("elastic_pendulum.urdf")  # relative to the working folder
    assert robot.source == {"kind": "urdf", "path": str(tmp_path / "elastic_pendulum.urdf")}
    assert Path(robot.source["path"]).is_absolute()


def test_a_robot_built_from_a_model_has_source_model(ur5):
    robot = ElasticRobot(pin.Model(ur5.model), 1000.0, 0.5)
    assert robot.source == {"kind": "model"}
    robot.source["kind"] = "urdf"  # a copy: the robot's own is unchanged
    assert robot.source == {"kind": "model"}


@pytest.mark.parametrize(
    ("source", "match"),
    [
        ({"kind": "pip", "name": "ur5"}, "source kind must be one of"),
        ({"kind": "bundled"}, "a 'bundled' source has the string keys \\['kind', 'name'\\]"),
        ({"kind": "urdf", "path": 3}, "a 'urdf' source has the string keys"),
    ],
)
def test_a_malformed_source_is_refused(ur5, source, match):
    with pytest.raises(flexobs.ArgumentError, match=match):
        ElasticRobot(ur5.model, 1000.0, 0.5, source=source)


@pytest.mark.parametrize(
    ("name", "close"),
    [("ur6", "did you mean ur5, ur3"), ("pandas", "did you mean panda"), ("xyz", "")],
)
def test_an_unknown_name_lists_the_valid_ones(name, close):
    with pytest.raises(ModelError, match=f"{name!r} is neither a robot name nor a URDF file") as e:
        flexobs.models.load(name, 1000.0, 0.5)
    message = str(e.value)
    assert close in message
    for valid in registry.robot_names():
        assert valid in message


def test_an_example_robot_without_elastic_parameters_says_what_to_give():
    with pytest.raises(ParameterError, match="'ur5' comes without elastic parameters: give "
                       "rotor_inertia \\(stiffness \\[N·m/rad\\] or \\[N/m\\]"):  # fmt: skip
        flexobs.models.example_robot("ur5", 1000.0, None)


def test_per_joint_values_from_an_elastic_parameters_file(tmp_path):
    names = flexobs.models.load("ur5", 1.0, 1.0).joint_names
    lines = []
    for joint, k, b in zip(names, UR5_STIFFNESS, UR5_ROTOR, strict=True):
        lines += [f"[joints.{joint}]", f"stiffness = {k!r}", f"rotor_inertia = {b!r}", ""]
    file = tmp_path / "ur5.elastic.toml"
    file.write_text("\n".join(lines))
    robot = flexobs.models.load("ur5", parameters_file=file)
    np.testing.assert_array_equal(robot.K, np.diag(UR5_STIFFNESS))
    np.testing.assert_array_equal(robot.rotor_inertia, UR5_ROTOR)
    assert robot.source == {"kind": "example-robot-data", "name": "ur5"}
    overridden = flexobs.models.load("ur5", 500.0, parameters_file=file)  # explicit wins
    np.testing.assert_array_equal(overridden.K, 500.0 * np.eye(6))
    np.testing.assert_array_equal(overridden.rotor_inertia, UR5_ROTOR)


# ------------------------------------------------------------------------ descriptions
def test_describe_is_json_and_holds_the_full_elastic_layer(panda):
    K = np.diag(np.linspace(1e3, 8e3, 8))
    K[0, 1] = K[1, 0] = 120.0  # a coupling between the first two joints
    rotor = np.linspace(0.1, 0.8, 8)
    robot = flexobs.models.example_robot("panda", K, rotor)
    description = json.loads(json.dumps(robot.describe()))
    assert description["name"] == "panda"
    assert description["source"] == {"kind": "example-robot-data", "name": "panda"}
    assert description["joint_names"] == list(panda.joint_names)
    assert description["joint_types"] == ["revolute"] * 7 + ["prismatic"]
    assert np.array_equal(description["stiffness"], K)  # JSON floats round-trip exactly
    assert np.array_equal(description["rotor_inertia"], rotor)
    assert description["fingerprint"] == robot.fingerprint()
    assert description["rigid_fingerprint"] == panda.rigid_fingerprint()  # same links
    assert description["fingerprint"] != panda.fingerprint()  # other K, B3


def test_the_rigid_fingerprint_ignores_only_the_elastic_layer(ur5):
    other_elastic = ElasticRobot(ur5.model, 2000.0, 0.7)
    assert other_elastic.rigid_fingerprint() == ur5.rigid_fingerprint()
    assert other_elastic.fingerprint() != ur5.fingerprint()
    heavier = pin.Model(ur5.model)
    inertia = heavier.inertias[3]
    heavier.inertias[3] = pin.Inertia(inertia.mass * 1.01, inertia.lever, inertia.inertia)
    assert ElasticRobot(heavier, 1000.0, 0.5).rigid_fingerprint() != ur5.rigid_fingerprint()


def coupled(robot_name: str, n: int, seed: int):
    rng = np.random.default_rng(seed)
    root = rng.normal(size=(n, n))
    K = root @ root.T * 50.0 + 2000.0 * np.eye(n)  # symmetric positive definite, coupled
    return K, rng.uniform(0.1, 1.0, n)


@pytest.mark.parametrize("name", ["ur5", "panda", "double_pendulum"])
def test_robot_from_description_rebuilds_an_example_robot_exactly(name):
    n = flexobs.models.load(name, 1.0, 1.0).nv
    K, rotor = coupled(name, n, seed=n)
    robot = flexobs.models.load(name, K, rotor)
    rebuilt = robot_from_description(json.loads(json.dumps(robot.describe())))
    assert rebuilt.fingerprint() == robot.fingerprint()
    np.testing.assert_array_equal(rebuilt.K, robot.K)
    np.testing.assert_array_equal(rebuilt.rotor_inertia, robot.rotor_inertia)
    assert rebuilt.source == robot.source and rebuilt.name == name
    assert rebuilt.differences(robot.describe()) == []


@pytest.mark.parametrize("name", ["elastic_pendulum", "puma560"])
def test_robot_from_description_rebuilds_a_bundled_model(name):
    robot = flexobs.models.load(name)
    assert robot_from_description(robot.describe()).fingerprint() == robot.fingerprint()


def test_robot_from_description_rebuilds_a_urdf_robot_and_notices_it_gone(tmp_path):
    urdf = tmp_path / "arm.urdf"
    shutil.copy(registry.bundled_urdf("puma560"), urdf)
    robot = ElasticRobot.from_urdf(urdf, 3000.0, np.arange(1.0, 7.0), name="my arm")
    description = robot.describe()
    rebuilt = robot_from_description(description)
    assert rebuilt.fingerprint() == robot.fingerprint() and rebuilt.name == "my arm"
    urdf.unlink()
    with pytest.raises(ModelError, match="was loaded from the URDF file .*arm.urdf', which no "
                       "longer exists; pass the robot"):  # fmt: skip
        robot_from_description(description)


def test_robot_from_description_overrides_the_stored_values(ur5):
    description = flexobs.models.load("ur5", UR5_STIFFNESS, UR5_ROTOR).describe()
    rebuilt = robot_from_description(description, stiffness=7000.0)
    np.testing.assert_array_equal(rebuilt.K, 7000.0 * np.eye(6))
    np.testing.assert_array_equal(rebuilt.rotor_inertia, UR5_ROTOR)  # still the stored ones
    rebuilt = robot_from_description(description, rotor_inertia=0.3)
    np.testing.assert_array_equal(rebuilt.K, np.diag(UR5_STIFFNESS))
    np.testing.assert_array_equal(rebuilt.rotor_inertia, 0.3 * np.ones(6))


def test_robot_from_description_of_an_in_memory_model_says_what_to_pass(ur5):
    description = ElasticRobot(ur5.model, 1000.0, 0.5, name="mine").describe()
    with pytest.raises(ModelError, match="'mine' was built from a pinocchio.Model in memory and "
                       "cannot be rebuilt .*pass the robot"):  # fmt: skip
        robot_from_description(description)


def test_robot_from_an_old_description_uses_the_name(puma):
    old = {
        "name": "puma560",
        "fingerprint": puma.fingerprint(),
        "joint_names": list(puma.joint_names),
    }
    assert robot_from_description(old).fingerprint() == puma.fingerprint()
    old_ur5 = {"name": "ur5", "fingerprint": "0" * 16, "joint_names": []}
    with pytest.raises(ModelError, match="'ur5' from example-robot-data is described without its "
                       "stiffness and rotor inertia; pass them"):  # fmt: skip
        robot_from_description(old_ur5)
    rebuilt = robot_from_description(old_ur5, stiffness=1000.0, rotor_inertia=0.5)
    assert rebuilt.source == {"kind": "example-robot-data", "name": "ur5"}
    with pytest.raises(ModelError, match="'my arm' is described without a source and is not a "
                       "registry name"):  # fmt: skip
        robot_from_description({"name": "my arm"})


# ------------------------------------------------------------------------ differences
def test_differences_name_each_joint_value_with_units(panda):
    K = np.diag(np.full(8, 1000.0))
    rotor = np.full(8, 0.5)
    robot = ElasticRobot(panda.model, K, rotor, name="panda")
    description = robot.describe()
    assert robot.differences(description) == []
    K_changed = K.copy()
    K_changed[2, 2] = 1500.0  # a revolute joint
    K_changed[7, 7] = 250.0  # the prismatic finger
    K_changed[0, 1] = K_changed[1, 0] = 40.0  # a coupling
    K_changed[6, 7] = K_changed[7, 6] = 3.0  # revolute joint 7 to the prismatic finger
    rotor_changed = rotor.copy()
    rotor_changed[4] = 0.25
    rotor_changed[7] = 0.125  # the finger: [kg]
    description["stiffness"] = K_changed.tolist()
    description["rotor_inertia"] = rotor_changed.tolist()
    names = panda.joint_names
    assert robot.differences(description, label="the result") == [
        f"stiffness coupling K[{names[0]!r}, {names[1]!r}]: 0 N·m/rad for this robot, "
        "40 N·m/rad in the result",
        f"joint {names[2]!r} stiffness: 1000 N·m/rad for this robot, 1500 N·m/rad in the result",
        f"stiffness coupling K[{names[6]!r}, {names[7]!r}]: 0 N·m/m for this robot, "
        "3 N·m/m in the result",
        f"joint {names[7]!r} stiffness: 1000 N/m for this robot, 250 N/m in the result",
        f"joint {names[4]!r} rotor inertia: 0.5 kg·m² for this robot, 0.25 kg·m² in the result",
        f"joint {names[7]!r} rotor inertia: 0.5 kg for this robot, 0.125 kg in the result",
    ]


def test_differences_show_digits_enough_to_tell_values_apart(ur5):
    description = ur5.describe()
    description["stiffness"][1][1] = 1000.0 * (1 + 1e-9)
    (line,) = ur5.differences(description)
    assert "1000 N·m/rad for this robot, 1000.000001 N·m/rad in the description" in line


def test_differences_of_joints_and_links(ur5, pendulum):
    (line,) = pendulum.differences(ur5.describe())
    assert line.startswith("number of joints: 1 for this robot ['joint1'], 6 in the description")
    renamed = ur5.describe()
    renamed["joint_names"][2] = "elbow"
    assert ur5.differences(renamed) == [
        "joint 3: named 'elbow_joint' for this robot, 'elbow' in the description"
    ]
    retyped = ur5.describe()
    retyped["joint_types"][0] = "prismatic"
    assert ur5.differences(retyped) == [
        "joint 'shoulder_pan_joint': revolute for this robot, prismatic in the description"
    ]
    heavier = pin.Model(ur5.model)
    inertia = heavier.inertias[2]
    heavier.inertias[2] = pin.Inertia(inertia.mass + 0.1, inertia.lever, inertia.inertia)
    other_links = ElasticRobot(heavier, ur5.K, ur5.rotor_inertia)
    (line,) = other_links.differences(ur5.describe())
    assert line.startswith("the links' kinematics or inertias (or gravity) differ: rigid-body "
                           f"fingerprint {other_links.rigid_fingerprint()} for this robot, "
                           f"{ur5.rigid_fingerprint()} in the description")  # fmt: skip


def test_differences_from_an_old_description_fall_back_on_the_fingerprint(ur5):
    old = {"name": "ur5", "fingerprint": ur5.fingerprint(), "joint_names": list(ur5.joint_names)}
    assert ur5.differences(old) == []
    other = ElasticRobot(ur5.model, 1001.0, 0.5)
    (line,) = other.differences(old)
    assert "stiffness or rotor inertia differ (the description holds no elastic parameters" in line
    assert f"fingerprint {other.fingerprint()} for this robot, {ur5.fingerprint()} in" in line


def test_differences_refuses_what_is_not_a_description(ur5):
    with pytest.raises(flexobs.ArgumentTypeError, match="description must be a dict made by "):
        ur5.differences("ur5")


def test_a_bundled_model_rebuilds_with_its_stored_values_not_its_file():
    stiffer = flexobs.models.load("puma560", stiffness=np.arange(1.0, 7.0) * 1e4)
    rebuilt = robot_from_description(stiffer.describe())
    np.testing.assert_array_equal(rebuilt.K, np.diag(np.arange(1.0, 7.0) * 1e4))
    assert rebuilt.fingerprint() == stiffer.fingerprint() != flexobs.models.puma560().fingerprint()
