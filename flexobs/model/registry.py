"""Where robots come from: one registry for the Python API, the command line and the replay.

A robot is named in one of three ways:

- a model bundled with flexobs, :data:`BUNDLED_MODELS`: the paper's two examples, with their
  elastic parameters (``<stem>.elastic.toml`` beside the URDF);
- a robot of the example-robot-data package by name, :data:`EXAMPLE_ROBOTS` (every one of its
  URDFs that flexobs can model; they carry no elastic parameters, so stiffness and rotor
  inertia must be given);
- the path of a URDF file, with its elastic parameters given or read from
  ``<stem>.elastic.toml`` beside it.

:func:`load` takes any of them; :func:`robot_names` lists the names; a robot's
:meth:`flexobs.ElasticRobot.describe` records which it was, and :func:`robot_from_description`
rebuilds it from that record.
"""

from __future__ import annotations

import difflib
import importlib.metadata
from pathlib import Path

from ..errors import ArgumentTypeError, ModelError, ParameterError
from .elastic_params import missing_quantities
from .robot import ElasticRobot

__all__ = [
    "elastic_pendulum",
    "puma560",
    "bundled_urdf",
    "example_robot_urdf",
    "example_robot",
    "load",
    "robot_names",
    "robot_urdf",
    "robot_from_description",
    "BUNDLED_MODELS",
    "EXAMPLE_ROBOTS",
]

BUNDLED_MODELS = ("elastic_pendulum", "puma560")

# The URDFs of example-robot-data (6.0) that flexobs can model, by the name flexobs gives them,
# relative to the package's robots/ folder. Left out because they do not load as model (1):
# hector_description/robots/quadrotor_base.urdf and iris_description/robots/iris_simple.urdf
# (no joint), icub_description/robots/icub.urdf, romeo_description/urdf/romeo.urdf and
# romeo_laas_small.urdf (singular link mass matrix B1), ur_description/urdf/ur3.urdf (no link),
# alex_description/urdf/alex_psyonic_hands.urdf (a joint mimics one the file does not have) and
# talos_data/robots/talos_{reduced,reduced_box,reduced_corrected,left_arm}.urdf (a fixed joint
# with a <mimic> element). tests/test_registry.py checks the table against what the installed
# package holds and what loads.
EXAMPLE_ROBOTS = {
    "a1": "a1_description/urdf/a1.urdf",
    "alex_nub_hands": "alex_description/urdf/alex_nub_hands.urdf",
    "alex_sake_hands": "alex_description/urdf/alex_sake_hands.urdf",
    "alexander_lower_body": "alexander_description/urdf/alexander_v1.lowerBodyOnly.urdf",
    "allegro_left_hand": "allegro_hand_description/urdf/allegro_left_hand.urdf",
    "allegro_right_hand": "allegro_hand_description/urdf/allegro_right_hand.urdf",
    "anymal": "anymal_b_simple_description/robots/anymal.urdf",
    "anymal_kinova": "anymal_b_simple_description/robots/anymal-kinova.urdf",
    "anymal_c": "anymal_c_simple_description/urdf/anymal.urdf",
    "asr_twodof": "asr_twodof_description/urdf/TwoDofs.urdf",
    "b1": "b1_description/urdf/b1.urdf",
    "b1_z1": "b1_description/urdf/b1-z1.urdf",
    "baxter": "baxter_description/urdf/baxter.urdf",
    "bolt": "bolt_description/robots/bolt.urdf",
    "borinot": "borinot_description/urdf/borinot_flying_arm_2.urdf",
    "centauro": "centauro_description/urdf/centauro.urdf",
    "double_pendulum": "double_pendulum_description/urdf/double_pendulum.urdf",
    "double_pendulum_continuous": (
        "double_pendulum_description/urdf/double_pendulum_continuous.urdf"
    ),
    "double_pendulum_simple": "double_pendulum_description/urdf/double_pendulum_simple.urdf",
    "finger_edu": "finger_edu_description/robots/finger_edu.urdf",
    "g1": "g1_description/urdf/g1_29dof_rev_1_0.urdf",
    "g1_with_hand": "g1_description/urdf/g1_29dof_with_hand_rev_1_0.urdf",
    "go1": "go1_description/urdf/go1.urdf",
    "go2": "go2_description/urdf/go2.urdf",
    "hextilt": "hextilt_description/urdf/hextilt_flying_arm_5.urdf",
    "human": "human_description/robots/human.urdf",
    "hyq": "hyq_description/robots/hyq_no_sensors.urdf",
    "icub_reduced": "icub_description/robots/icub_reduced.urdf",
    "iris": "iris_description/robots/iris.urdf",
    "kinova": "kinova_description/robots/kinova.urdf",
    "laikago": "laikago_description/urdf/laikago.urdf",
    "panda": "panda_description/urdf/panda.urdf",
    "panda_collision": "panda_description/urdf/panda_collision.urdf",
    "pr2": "pr2_description/urdf/pr2.urdf",
    "quadruped": "quadruped_description/urdf/quadruped.urdf",
    "romeo_small": "romeo_description/urdf/romeo_small.urdf",
    "simple_humanoid": "simple_humanoid_description/urdf/simple_humanoid.urdf",
    "simple_humanoid_classical": "simple_humanoid_description/urdf/simple_humanoid_classical.urdf",
    "so100": "so_arm_description/urdf/so100.urdf",
    "so101": "so_arm_description/urdf/so101.urdf",
    "solo8": "solo_description/robots/solo.urdf",
    "solo12": "solo_description/robots/solo12.urdf",
    "talos_full": "talos_data/robots/talos_full_v2.urdf",
    "talos_full_box": "talos_data/robots/talos_full_v2_box.urdf",
    "tiago": "tiago_description/robots/tiago.urdf",
    "tiago_dual": "tiago_description/robots/tiago_dual.urdf",
    "tiago_no_hand": "tiago_description/robots/tiago_no_hand.urdf",
    "tiago_pro": "tiago_pro_description/robots/tiago_pro.urdf",
    "ur3": "ur_description/urdf/ur3_robot.urdf",
    "ur3_gripper": "ur_description/urdf/ur3_gripper.urdf",
    "ur3_limited": "ur_description/urdf/ur3_joint_limited_robot.urdf",
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "ur5_gripper": "ur_description/urdf/ur5_gripper.urdf",
    "ur5_limited": "ur_description/urdf/ur5_joint_limited_robot.urdf",
    "ur10": "ur_description/urdf/ur10_robot.urdf",
    "ur10_limited": "ur_description/urdf/ur10_joint_limited_robot.urdf",
    "xarm7": "xarm_description/urdf/xarm7.urdf",
    "z1": "z1_description/urdf/z1.urdf",
}


def robot_names() -> list[str]:
    """Every name :func:`load` knows: the bundled models, then example-robot-data's robots."""
    return [*BUNDLED_MODELS, *EXAMPLE_ROBOTS]


def _urdf_folder() -> Path:
    """The folder of the bundled URDFs: ``urdf/`` of a checkout, or the installed data package."""
    checkout = Path(__file__).resolve().parent.parent.parent / "urdf"
    if (checkout / "elastic_pendulum.urdf").is_file():
        return checkout
    from importlib.resources import files

    return Path(str(files("flexobs.urdf")))


def bundled_urdf(name: str) -> Path:
    """Path of a bundled URDF model, ``name`` in :data:`BUNDLED_MODELS`.

    Parameters
    ----------
    name : str
        Name of the bundled model.
    """
    if name not in BUNDLED_MODELS:
        raise ModelError(
            f"no bundled model {name!r}; bundled models are {', '.join(BUNDLED_MODELS)}"
        )
    return _urdf_folder() / f"{name}.urdf"


def elastic_pendulum() -> ElasticRobot:
    """The 1-DOF elastic link of Example 1.

    J_L = 0.4 kg·m², m = 1 kg, l = 1 m, h(q1) = ½ m g l sin q1 (q1 = 0 hanging down),
    k = 100 N·m/rad, J_R = 0.02 kg·m².
    """
    return _bundled("elastic_pendulum")


def puma560() -> ElasticRobot:
    """The PUMA 560 of Example 2, Armstrong-Khatib-Burdick parameters, B3 = Jm G².

    The joint stiffness is a modelling choice documented in ``urdf/puma560.elastic.toml``.
    """
    return _bundled("puma560")


def example_robot_data_share() -> Path:
    """The ``share`` folder of the installed example-robot-data package.

    URDFs there name their meshes ``package://example-robot-data/robots/...``, which resolve
    against this folder.
    """
    try:
        distribution = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:
        raise ModelError("the package example-robot-data is not installed") from exc
    for file in distribution.files or ():
        parts = Path(str(file)).parts
        if "example-robot-data" in parts and "robots" in parts:
            full = Path(str(distribution.locate_file(file)))
            index = len(full.parts) - len(parts) + parts.index("example-robot-data")
            return Path(*full.parts[:index])
    raise ModelError("example-robot-data is installed but holds no robots/ folder")


def example_robot_urdf(name: str) -> Path:
    """Path of a URDF from example-robot-data, ``name`` in :data:`EXAMPLE_ROBOTS`.

    Parameters
    ----------
    name : str
        Name of the example-robot-data robot.
    """
    if name not in EXAMPLE_ROBOTS:
        raise ModelError(f"no example-robot-data robot {name!r}; {_valid_names(name)}")
    return example_robot_data_share() / "example-robot-data" / "robots" / EXAMPLE_ROBOTS[name]


def robot_urdf(name: str) -> Path:
    """Path of the URDF of any registry name (see :func:`robot_names`).

    Parameters
    ----------
    name : str
        A registry name.
    """
    if name in BUNDLED_MODELS:
        return bundled_urdf(name)
    if name in EXAMPLE_ROBOTS:
        return example_robot_urdf(name)
    raise ModelError(f"no robot named {name!r}; {_valid_names(name)}")


def example_robot(name: str, stiffness, rotor_inertia) -> ElasticRobot:
    """A robot from example-robot-data with the given elastic layer.

    Parameters
    ----------
    name : str
        One of :data:`EXAMPLE_ROBOTS`.
    stiffness : float, sequence, mapping or array of shape (n, n)
        Joint stiffness K, as for :class:`flexobs.ElasticRobot` [N·m/rad] (revolute joints),
        [N/m] (prismatic joints).
    rotor_inertia : float, sequence or mapping
        Diagonal of B3, as for :class:`flexobs.ElasticRobot` [kg·m²] (revolute), [kg]
        (prismatic).
    """
    if stiffness is None or rotor_inertia is None:
        missing = missing_quantities(stiffness, rotor_inertia)
        raise ParameterError(
            f"example-robot-data robot {name!r} comes without elastic parameters: give "
            f"{' and '.join(missing)} (stiffness [N·m/rad] or [N/m], rotor inertia [kg·m²] or "
            "[kg], per joint type), or an elastic-parameters file (command line: "
            "--stiffness, --rotor-inertia, --elastic-params)"
        )
    return ElasticRobot.from_urdf(
        example_robot_urdf(name),
        stiffness,
        rotor_inertia,
        name=name,
        source={"kind": "example-robot-data", "name": name},
    )


def load(
    name_or_path: str | Path,
    stiffness=None,
    rotor_inertia=None,
    *,
    parameters_file: str | Path | None = None,
) -> ElasticRobot:
    """A robot by registry name (bundled or example-robot-data) or by URDF path.

    Parameters
    ----------
    name_or_path : str or pathlib.Path
        A name of :func:`robot_names`, or a URDF file.
    stiffness, rotor_inertia : optional
        As for :class:`flexobs.ElasticRobot` [N·m/rad or N/m], [kg·m² or kg]. Either one left
        out comes from ``parameters_file``, else from the ``<stem>.elastic.toml`` beside a
        bundled model or URDF file.
    parameters_file : str or pathlib.Path, optional
        An elastic-parameters TOML file (the format of ``<stem>.elastic.toml``).

    Raises
    ------
    ModelError
        For a name that is neither a registry name nor an existing file; the message lists
        the valid names.
    ParameterError, URDFError
        As for :meth:`flexobs.ElasticRobot.from_urdf`.
    """
    if isinstance(name_or_path, str) and name_or_path in EXAMPLE_ROBOTS and parameters_file:
        return _from_file(
            example_robot_urdf(name_or_path),
            stiffness,
            rotor_inertia,
            parameters_file,
            name_or_path,
            {"kind": "example-robot-data", "name": name_or_path},
        )
    if isinstance(name_or_path, str) and name_or_path in EXAMPLE_ROBOTS:
        return example_robot(name_or_path, stiffness, rotor_inertia)
    if isinstance(name_or_path, str) and name_or_path in BUNDLED_MODELS:
        return _bundled(name_or_path, stiffness, rotor_inertia, parameters_file)
    if not isinstance(name_or_path, (str, Path)):
        raise ArgumentTypeError(
            f"robot must be a registry name or a URDF path, got {type(name_or_path).__name__}"
        )
    path = Path(name_or_path)
    if not path.is_file() and path.suffix.lower() != ".urdf" and len(path.parts) == 1:
        raise ModelError(
            f"{str(name_or_path)!r} is neither a robot name nor a URDF file; "
            f"{_valid_names(str(name_or_path))}"
        )
    return ElasticRobot.from_urdf(path, stiffness, rotor_inertia, parameters_file=parameters_file)


def _from_file(urdf, stiffness, rotor_inertia, parameters_file, name, source) -> ElasticRobot:
    return ElasticRobot.from_urdf(
        urdf, stiffness, rotor_inertia, parameters_file=parameters_file, name=name, source=source
    )


def _valid_names(name: str) -> str:
    """The sentence listing the valid names, the closest ones first."""
    close = difflib.get_close_matches(name, robot_names(), n=3)
    hint = f"did you mean {', '.join(close)}? " if close else ""
    return (
        f"{hint}bundled models are {', '.join(BUNDLED_MODELS)}; example-robot-data robots are "
        f"{', '.join(EXAMPLE_ROBOTS)}; or give the path of a URDF file"
    )


def _bundled(name: str, stiffness=None, rotor_inertia=None, parameters_file=None):
    return _from_file(
        bundled_urdf(name),
        stiffness,
        rotor_inertia,
        parameters_file,
        name,
        {"kind": "bundled", "name": name},
    )


def robot_from_description(description: dict, *, stiffness=None, rotor_inertia=None):
    """Rebuild a robot from :meth:`flexobs.ElasticRobot.describe`'s description.

    Parameters
    ----------
    description : dict
        As made by :meth:`flexobs.ElasticRobot.describe`, for instance
        :attr:`flexobs.SimulationResult.robot`.
        A description without a ``source`` (a result file of flexobs 0.1) is rebuilt by its
        ``name`` when that is a registry name.
    stiffness, rotor_inertia : optional
        As for :class:`flexobs.ElasticRobot` [N·m/rad or N/m], [kg·m² or kg]; override the stored
        values.

    Returns
    -------
    ElasticRobot

    Raises
    ------
    ModelError
        If the source cannot be rebuilt: a robot built from a ``pinocchio.Model`` in memory, a
        URDF file that no longer exists, or a name the registry does not know. The message
        says what to pass instead.
    """
    if not isinstance(description, dict):
        raise ArgumentTypeError(
            f"description must be a dict made by ElasticRobot.describe(), got "
            f"{type(description).__name__}"
        )
    name = description.get("name")
    source = description.get("source")
    if source is None:  # format 1: the name is all there is
        if name in BUNDLED_MODELS:
            source = {"kind": "bundled", "name": name}
        elif name in EXAMPLE_ROBOTS:
            source = {"kind": "example-robot-data", "name": name}
        else:
            raise ModelError(
                f"robot {name!r} is described without a source and is not a registry name; "
                "pass the robot (Python: robot=..., command line: --robot NAME_OR_URDF)"
            )
    if not isinstance(source, dict) or "kind" not in source:
        raise ModelError(f"robot {name!r} has a malformed source {source!r}")
    if stiffness is None:
        stiffness = description.get("stiffness")
    if rotor_inertia is None:
        rotor_inertia = description.get("rotor_inertia")
    kind = source["kind"]
    if kind == "model":
        raise ModelError(
            f"robot {name!r} was built from a pinocchio.Model in memory and cannot be rebuilt "
            "from its description; pass the robot (Python: robot=..., command line: --robot "
            "NAME_OR_URDF)"
        )
    if kind == "bundled":
        return _bundled(source["name"], stiffness, rotor_inertia)
    if kind == "example-robot-data":
        if stiffness is None or rotor_inertia is None:
            raise ModelError(
                f"robot {name!r} from example-robot-data is described without its stiffness "
                "and rotor inertia; pass them (Python: stiffness=..., rotor_inertia=..., "
                "command line: --stiffness, --rotor-inertia)"
            )
        return example_robot(source["name"], stiffness, rotor_inertia)
    if kind == "urdf":
        path = Path(source["path"])
        if not path.is_file():
            raise ModelError(
                f"robot {name!r} was loaded from the URDF file {str(path)!r}, which no longer "
                "exists; pass the robot (Python: robot=..., command line: --robot NAME_OR_URDF)"
            )
        return ElasticRobot.from_urdf(path, stiffness, rotor_inertia, name=name)
    raise ModelError(f"robot {name!r} has a source of unknown kind {kind!r}")
