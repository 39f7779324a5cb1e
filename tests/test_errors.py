"""Bad input gets a specific :class:`flexobs.FlexobsError` whose message names the problem.

The first part calls the library; the second runs ``python -m flexobs info`` on the same kinds of
bad input and checks that the command line reports each as one line on stderr, never a traceback.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from urdf_support import write_urdf  # beside this file

import flexobs
from flexobs import (
    ArgumentError,
    ElasticRobot,
    FlexobsError,
    ModelError,
    ParameterError,
    ShapeError,
    URDFError,
)

REPO_ROOT = Path(__file__).resolve().parent.parent

UR5_NAMES = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)

ONE_LINK = """
  <link name="base_link"/>
  <joint name="j1" type="revolute">
    <parent link="base_link"/><child link="l1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="{axis}"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <link name="l1">
    <inertial><origin xyz="0 0 -0.5"/><mass value="{mass}"/>
      <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{ixx}" iyz="0" izz="{ixx}"/></inertial>
  </link>"""

FLOATING_BASE = """
  <link name="world"/>
  <joint name="base" type="{kind}"><parent link="world"/><child link="body"/></joint>
  <link name="body">
    <inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
  </link>"""


# ---------------------------------------------------------------------------------- helpers
def pendulum_copy(folder: Path, parameters: str | None, stem: str = "pendulum") -> Path:
    """Copy the bundled pendulum URDF into ``folder``, with an elastic-parameters file beside it.

    Parameters
    ----------
    folder : pathlib.Path
        Where to put the files.
    parameters : str or None
        Text of ``<stem>.elastic.toml``; None writes no parameters file.
    stem : str
        File name stem.

    Returns
    -------
    pathlib.Path
        The copied URDF.
    """
    urdf = folder / f"{stem}.urdf"
    shutil.copy(flexobs.models.bundled_urdf("elastic_pendulum"), urdf)
    if parameters is not None:
        (folder / f"{stem}.elastic.toml").write_text(parameters)
    return urdf


def toml_joint(name: str, stiffness=100.0, rotor_inertia=0.02) -> str:
    """One ``[joints.<name>]`` table; a value of None leaves its key out.

    Parameters
    ----------
    name : str
        Joint name.
    stiffness, rotor_inertia : float or str or None
        Values, written verbatim.

    Returns
    -------
    str
    """
    lines = [f"[joints.{name}]"]
    if stiffness is not None:
        lines.append(f"stiffness = {stiffness}")
    if rotor_inertia is not None:
        lines.append(f"rotor_inertia = {rotor_inertia}")
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def ur5_model(ur5: ElasticRobot) -> pin.Model:
    """The UR5's rigid-link model."""
    return ur5.model


def test_every_error_is_a_flexobs_error_and_a_builtin() -> None:
    for error in (URDFError, ModelError, ParameterError, ShapeError):
        assert issubclass(error, FlexobsError)
        assert issubclass(error, ValueError)


# ---------------------------------------------------------------------------------- URDF files
def test_missing_urdf_file(tmp_path: Path) -> None:
    with pytest.raises(URDFError, match=r"URDF file '.*nowhere\.urdf' does not exist"):
        ElasticRobot.from_urdf(tmp_path / "nowhere.urdf", 100.0, 1.0)


def test_malformed_xml(tmp_path: Path) -> None:
    path = tmp_path / "broken.urdf"
    path.write_text('<robot name="x"><link name="a">')
    with pytest.raises(URDFError, match=r"broken\.urdf' is not well-formed XML"):
        ElasticRobot.from_urdf(path, 100.0, 1.0)


def test_root_element_is_not_robot(tmp_path: Path) -> None:
    path = tmp_path / "model.urdf"
    path.write_text('<sdf version="1.6"><model name="m"/></sdf>')
    with pytest.raises(URDFError, match=r"root element <sdf>, expected <robot>"):
        ElasticRobot.from_urdf(path, 100.0, 1.0)


def test_urdf_without_links(tmp_path: Path) -> None:
    with pytest.raises(URDFError, match=r"has no <link> element"):
        ElasticRobot.from_urdf(write_urdf(tmp_path / "empty.urdf", ""), 100.0, 1.0)


def test_urdf_that_pinocchio_rejects(tmp_path: Path) -> None:
    body = ONE_LINK.format(axis="1 0 0", mass=1, ixx=0.1).replace(
        '<child link="l1"/>', '<child link="missing"/>'
    )
    with pytest.raises(URDFError, match=r"Pinocchio cannot build a model from .*dangling\.urdf"):
        ElasticRobot.from_urdf(write_urdf(tmp_path / "dangling.urdf", body), 100.0, 1.0)


@pytest.mark.parametrize("kind", ["floating", "planar"])
def test_multi_dof_joint_in_urdf(tmp_path: Path, kind: str) -> None:
    path = write_urdf(tmp_path / f"{kind}.urdf", FLOATING_BASE.format(kind=kind))
    with pytest.raises(ModelError, match=rf"cannot model: 'base' \({kind}\)"):
        ElasticRobot.from_urdf(path, 100.0, 1.0)


def test_free_flyer_model() -> None:
    path = flexobs.models.example_robot_urdf("ur5")
    model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    with pytest.raises(ModelError, match=r"'root_joint' \(JointModelFreeFlyer\)"):
        ElasticRobot(model, 100.0, 1.0)


def test_pinocchio_continuous_joint_model(tmp_path: Path) -> None:
    """A (cos, sin) joint built by Pinocchio directly is refused; from_urdf rewrites it."""
    body = ONE_LINK.format(axis="1 0 0", mass=1, ixx=0.1).replace("revolute", "continuous")
    model = pin.buildModelFromUrdf(str(write_urdf(tmp_path / "spin.urdf", body)))
    with pytest.raises(ModelError, match=r"'j1' \(JointModelRUBX\).*continuous"):
        ElasticRobot(model, 100.0, 1.0)


def test_model_without_moving_joints(tmp_path: Path) -> None:
    body = """
  <link name="a"/>
  <joint name="weld" type="fixed"><parent link="a"/><child link="b"/></joint>
  <link name="b">
    <inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
  </link>"""
    with pytest.raises(ModelError, match=r"nq=0, nv=0; expected nq == nv >= 1"):
        ElasticRobot.from_urdf(write_urdf(tmp_path / "welded.urdf", body), 100.0, 1.0)


def test_not_a_pinocchio_model() -> None:
    with pytest.raises(ModelError, match=r"model must be a pinocchio\.Model, got str"):
        ElasticRobot("ur5", 100.0, 1.0)


@pytest.mark.parametrize(
    ("axis", "mass", "ixx"),
    [
        pytest.param("0 0 0", 1.0, 0.1, id="zero-axis"),
        pytest.param("1 0 0", -1.0, 0.1, id="negative-mass"),
        pytest.param("1 0 0", 0.0, 0.0, id="massless-link"),
    ],
)
def test_link_mass_matrix_must_be_positive_definite(
    tmp_path: Path, axis: str, mass: float, ixx: float
) -> None:
    """Model (1) needs B1 > 0: URDFs whose B1 would be 0, -1e62 or 0 kg·m² are refused.

    Checks that loading raises (naming positive definiteness) instead of returning a robot whose
    forward dynamics would give NaN or garbage.
    """
    path = write_urdf(tmp_path / "degenerate.urdf", ONE_LINK.format(axis=axis, mass=mass, ixx=ixx))
    with pytest.raises(FlexobsError, match=r"positive definite"):
        ElasticRobot.from_urdf(path, 100.0, 1.0)


def test_unparseable_mass(tmp_path: Path) -> None:
    """A mass that is not a number is a URDFError naming the mass.

    urdfdom only logs 'mass [heavy] is not a float' and drops the inertial element; checks that
    flexobs refuses the file instead of loading a massless link.
    """
    path = write_urdf(tmp_path / "typo.urdf", ONE_LINK.format(axis="1 0 0", mass="heavy", ixx=0.1))
    with pytest.raises(URDFError, match=r"mass"):
        ElasticRobot.from_urdf(path, 100.0, 1.0)


# ---------------------------------------------------------------------------------- parameters
def test_unknown_joint_in_stiffness_mapping(ur5_model: pin.Model) -> None:
    stiffness = {name: 1000.0 for name in UR5_NAMES} | {"wrist_4_joint": 1000.0}
    valid = r"\['shoulder_pan_joint', 'shoulder_lift_joint', 'elbow_joint', 'wrist_1_joint'"
    with pytest.raises(
        ParameterError, match=rf"stiffness names unknown joints \['wrist_4_joint'\]; .*{valid}"
    ):
        ElasticRobot(ur5_model, stiffness, 0.5)


def test_unknown_joint_in_rotor_inertia_mapping(ur5_model: pin.Model) -> None:
    rotor_inertia = {name: 0.5 for name in UR5_NAMES} | {"gripper": 0.5}
    with pytest.raises(
        ParameterError, match=r"rotor_inertia names unknown joints \['gripper'\]; valid joint"
    ):
        ElasticRobot(ur5_model, 1000.0, rotor_inertia)


def test_missing_joint_in_stiffness_mapping(ur5_model: pin.Model) -> None:
    stiffness = {name: 1000.0 for name in UR5_NAMES[:-1]}
    with pytest.raises(
        ParameterError, match=r"stiffness is missing for joints \['wrist_3_joint'\]"
    ):
        ElasticRobot(ur5_model, stiffness, 0.5)


def test_unknown_joint_in_parameters_file(tmp_path: Path) -> None:
    urdf = pendulum_copy(tmp_path, toml_joint("joint1") + toml_joint("joint9"))
    with pytest.raises(
        ParameterError,
        match=r"pendulum\.elastic\.toml' names unknown joints \['joint9'\]; "
        r"valid joint names are \['joint1'\]",
    ):
        ElasticRobot.from_urdf(urdf)


@pytest.mark.parametrize("quantity", ["stiffness", "rotor_inertia"])
def test_joint_missing_from_parameters_file(tmp_path: Path, quantity: str) -> None:
    urdf = pendulum_copy(tmp_path, toml_joint("joint1", **{quantity: None}))
    with pytest.raises(ParameterError, match=rf"gives no {quantity} for joints \['joint1'\]"):
        ElasticRobot.from_urdf(urdf)


def test_no_parameters_file_and_no_stiffness(tmp_path: Path) -> None:
    urdf = pendulum_copy(tmp_path, None)
    with pytest.raises(
        ParameterError,
        match=r"no stiffness and no rotor_inertia given for .* and no elastic-parameters file "
        r"'.*pendulum\.elastic\.toml'",
    ):
        ElasticRobot.from_urdf(urdf)
    with pytest.raises(ParameterError, match=r"^no stiffness given for "):
        ElasticRobot.from_urdf(urdf, rotor_inertia=0.02)
    with pytest.raises(ParameterError, match=r"^no rotor_inertia given for "):
        ElasticRobot.from_urdf(urdf, stiffness=100.0)


def test_named_parameters_file_is_missing(tmp_path: Path) -> None:
    urdf = pendulum_copy(tmp_path, None)
    with pytest.raises(ParameterError, match=r"no elastic-parameters file '.*other\.toml'"):
        ElasticRobot.from_urdf(urdf, parameters_file=tmp_path / "other.toml")


def test_invalid_toml(tmp_path: Path) -> None:
    urdf = pendulum_copy(tmp_path, "[joints.joint1\nstiffness = 100.0\n")
    with pytest.raises(ParameterError, match=r"pendulum\.elastic\.toml' is not valid TOML"):
        ElasticRobot.from_urdf(urdf)


def test_toml_without_joint_tables(tmp_path: Path) -> None:
    urdf = pendulum_copy(tmp_path, "stiffness = 100.0\n")
    with pytest.raises(ParameterError, match=r"has no \[joints\.<name>\] tables"):
        ElasticRobot.from_urdf(urdf)


def test_toml_unknown_key(tmp_path: Path) -> None:
    urdf = pendulum_copy(tmp_path, toml_joint("joint1") + "damping = 0.1\n")
    with pytest.raises(ParameterError, match=r"joints\.joint1 has unknown keys \['damping'\]"):
        ElasticRobot.from_urdf(urdf)


def test_toml_value_not_a_number(tmp_path: Path) -> None:
    urdf = pendulum_copy(tmp_path, toml_joint("joint1", stiffness='"stiff"'))
    with pytest.raises(
        ParameterError, match=r"joints\.joint1\.stiffness = 'stiff' is not a number"
    ):
        ElasticRobot.from_urdf(urdf)


@pytest.mark.parametrize("value", ["-100.0", "0.0", "nan", "inf"])
def test_toml_value_not_positive_finite(tmp_path: Path, value: str) -> None:
    urdf = pendulum_copy(tmp_path, toml_joint("joint1", stiffness=value))
    with pytest.raises(ParameterError, match=r"stiffness must be positive and finite .*joint1="):
        ElasticRobot.from_urdf(urdf)


BAD_VALUES = [
    pytest.param(-1.0, id="negative"),
    pytest.param(0.0, id="zero"),
    pytest.param(math.nan, id="nan"),
    pytest.param(math.inf, id="inf"),
    pytest.param(-math.inf, id="minus-inf"),
]


@pytest.mark.parametrize("value", BAD_VALUES)
@pytest.mark.parametrize("quantity", ["stiffness", "rotor_inertia"])
def test_value_not_positive_finite(ur5_model: pin.Model, quantity: str, value: float) -> None:
    good = {"stiffness": 1000.0, "rotor_inertia": 0.5}
    pattern = rf"{quantity} must be positive and finite \[.*\], got shoulder_pan_joint="
    with pytest.raises(ParameterError, match=pattern):
        ElasticRobot(ur5_model, **(good | {quantity: value}))
    # One bad entry in a vector or a mapping is named alone.
    vector = [good[quantity]] * 4 + [value, good[quantity]]
    with pytest.raises(ParameterError, match=rf"got wrist_2_joint={value!r}$"):
        ElasticRobot(ur5_model, **(good | {quantity: vector}))
    mapping = dict(zip(UR5_NAMES, vector, strict=True))
    with pytest.raises(ParameterError, match=rf"got wrist_2_joint={value!r}$"):
        ElasticRobot(ur5_model, **(good | {quantity: mapping}))


def test_value_not_a_number(ur5_model: pin.Model) -> None:
    with pytest.raises(ParameterError, match=r"stiffness = 'stiff' is not a number"):
        ElasticRobot(ur5_model, "stiff", 0.5)
    with pytest.raises(ParameterError, match=r"rotor_inertia\['elbow_joint'\] = True is not a"):
        ElasticRobot(ur5_model, 1000.0, dict.fromkeys(UR5_NAMES, 0.5) | {"elbow_joint": True})


def test_stiffness_matrix_not_symmetric(ur5_model: pin.Model) -> None:
    K = 1000.0 * np.eye(6)
    K[0, 1] = 5.0
    with pytest.raises(ParameterError, match=r"must be symmetric, got max \|K - K\^T\| = 5"):
        ElasticRobot(ur5_model, K, 0.5)


def test_stiffness_matrix_indefinite(ur5_model: pin.Model) -> None:
    K = 1000.0 * np.eye(6)
    K[0, 1] = K[1, 0] = 2000.0  # eigenvalues of that block: 1000 ± 2000
    with pytest.raises(
        ParameterError, match=r"must be positive definite, its smallest eigenvalue is -1000"
    ):
        ElasticRobot(ur5_model, K, 0.5)


def test_stiffness_matrix_not_finite(ur5_model: pin.Model) -> None:
    K = 1000.0 * np.eye(6)
    K[2, 2] = math.nan
    with pytest.raises(ParameterError, match=r"stiffness matrix holds non-finite values"):
        ElasticRobot(ur5_model, K, 0.5)


# ---------------------------------------------------------------------------------- shapes
def test_stiffness_of_wrong_shape(ur5_model: pin.Model) -> None:
    with pytest.raises(ShapeError, match=r"stiffness has shape \(5,\), expected \(6,\)"):
        ElasticRobot(ur5_model, [1000.0] * 5, 0.5)
    with pytest.raises(ShapeError, match=r"stiffness matrix has shape \(5, 5\), expected \(6, 6\)"):
        ElasticRobot(ur5_model, 1000.0 * np.eye(5), 0.5)
    with pytest.raises(ShapeError, match=r"rotor_inertia has shape \(6, 6\), expected \(6,\)"):
        ElasticRobot(ur5_model, 1000.0, 0.5 * np.eye(6))


def test_arguments_of_wrong_shape(ur5: ElasticRobot) -> None:
    q = np.zeros(6)
    with pytest.raises(ShapeError, match=r"q1 has shape \(5,\), expected \(6,\)"):
        ur5.B1(np.zeros(5))
    with pytest.raises(ShapeError, match=r"q1 has shape \(6, 1\), expected \(6,\)"):
        ur5.h(np.zeros((6, 1)))
    with pytest.raises(ShapeError, match=r"v has shape \(7,\), expected \(6,\)"):
        ur5.C1(q, np.zeros(7))
    with pytest.raises(ShapeError, match=r"tau has shape \(2,\), expected \(6,\)"):
        ur5.fd(q, q, np.zeros(2))
    with pytest.raises(ArgumentError, match=r"q1 holds non-finite values"):
        ur5.B1([0, 0, math.nan, 0, 0, 0])
    with pytest.raises(ShapeError, match=r"state has shape \(18,\), expected \(24,\)"):
        ur5.plant_derivative(np.zeros(18), q)
    with pytest.raises(ShapeError, match=r"u has shape \(5,\), expected \(6,\)"):
        ur5.plant_derivative(np.zeros(24), np.zeros(5))


@pytest.mark.parametrize(
    ("name", "length"),
    [
        pytest.param("ur5", 23, id="ur5-short"),
        pytest.param("pendulum", 3, id="pendulum-short"),
        pytest.param("pendulum", 6, id="pendulum-long"),
    ],
)
def test_plant_derivative_out_of_wrong_shape(
    request: pytest.FixtureRequest, name: str, length: int
) -> None:
    """An ``out`` buffer that is not of shape (4 n,) is a ShapeError naming both shapes.

    Covers one too short on the UR5 (numpy alone gives a bare broadcast error) and, on the
    pendulum, one too short (q2'' would be dropped) and one too long (q2'' would be broadcast
    into the tail), which numpy alone accepts silently.
    """
    robot: ElasticRobot = request.getfixturevalue(name)
    n = robot.nv
    with pytest.raises(ShapeError, match=rf"out has shape \({length},\), expected \({4 * n},\)"):
        robot.plant_derivative(np.zeros(4 * n), np.ones(n), out=np.empty(length))


# ---------------------------------------------------------------------------------- the CLI
def run_info(*arguments: str) -> subprocess.CompletedProcess:
    """Run ``python -m flexobs info ARGUMENTS`` from the repository root.

    Parameters
    ----------
    *arguments : str
        The command-line arguments after ``info``.

    Returns
    -------
    subprocess.CompletedProcess
        With text stdout and stderr.
    """
    environment = dict(os.environ)
    environment["PYTHONPATH"] = os.pathsep.join(
        [str(REPO_ROOT)] + ([environment["PYTHONPATH"]] if environment.get("PYTHONPATH") else [])
    )
    return subprocess.run(
        [sys.executable, "-m", "flexobs", "info", *arguments],
        capture_output=True,
        text=True,
        cwd=REPO_ROOT,
        env=environment,
        timeout=60,
        check=False,
    )


@pytest.fixture(scope="module")
def bad_inputs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[list[str], str]]:
    """Command-line arguments for each kind of bad input, with a phrase the message must hold."""
    folder = tmp_path_factory.mktemp("cli")
    broken = folder / "broken.urdf"
    broken.write_text('<robot name="x"><link name="a">')
    dangling = ONE_LINK.format(axis="1 0 0", mass=1, ixx=0.1).replace(
        '<child link="l1"/>', '<child link="missing"/>'
    )
    unknown = folder / "unknown"
    missing_joint = folder / "missing_joint"
    no_parameters = folder / "no_parameters"
    for sub in (unknown, missing_joint, no_parameters):
        sub.mkdir()
    return {
        "missing file": ([str(folder / "nowhere.urdf")], "does not exist"),
        "malformed XML": ([str(broken)], "is not well-formed XML"),
        "rejected by Pinocchio": (
            [str(write_urdf(folder / "dangling.urdf", dangling))],
            "Pinocchio cannot build a model",
        ),
        "floating base": (
            [str(write_urdf(folder / "floating.urdf", FLOATING_BASE.format(kind="floating")))],
            "'base' (floating)",
        ),
        "unknown joint in parameters": (
            [str(pendulum_copy(unknown, toml_joint("joint1") + toml_joint("joint9")))],
            "names unknown joints ['joint9']",
        ),
        "joint missing from parameters": (
            [str(pendulum_copy(missing_joint, toml_joint("joint1", stiffness=None)))],
            "gives no stiffness for joints ['joint1']",
        ),
        "no stiffness": (
            [str(pendulum_copy(no_parameters, None)), "--rotor-inertia", "0.1"],
            "no stiffness given for",
        ),
        "stiffness for two joints of six": (
            ["ur5", "--stiffness", "1", "2", "--rotor-inertia", "1"],
            "stiffness has shape (2,), expected (6,): one value per joint ['shoulder_pan_joint'",
        ),
    }


@pytest.mark.parametrize(
    "case",
    [
        "missing file",
        "malformed XML",
        "rejected by Pinocchio",
        "floating base",
        "unknown joint in parameters",
        "joint missing from parameters",
        "no stiffness",
        "stiffness for two joints of six",
    ],
)
def test_cli_reports_bad_input_in_one_line(bad_inputs: dict, case: str) -> None:
    arguments, phrase = bad_inputs[case]
    result = run_info(*arguments)
    assert result.returncode == 2, result.stderr  # cli.py documents exit code 2
    assert "Traceback" not in result.stderr
    assert result.stderr.splitlines() == [result.stderr.rstrip("\n")], result.stderr
    assert result.stderr.startswith("flexobs info: error: ")
    assert phrase in result.stderr
    assert result.stdout == ""


@pytest.mark.parametrize(
    ("arguments", "joint_names"),
    [
        (["elastic_pendulum"], ("joint1",)),
        (["ur5", "--stiffness", "1000", "--rotor-inertia", "0.5"], UR5_NAMES),
    ],
)
def test_cli_info_prints_every_joint(arguments: list[str], joint_names: tuple[str, ...]) -> None:
    result = run_info(*arguments)
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""
    table = result.stdout.splitlines()
    for name in joint_names:
        assert any(line.split()[0] == name for line in table[3:]), result.stdout
    assert len(table) == 3 + len(joint_names)  # name, source and header lines
