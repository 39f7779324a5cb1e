"""Ready-made robots: the paper's two examples and robots from example-robot-data."""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

from ..errors import ArgumentTypeError, ModelError
from .robot import ElasticRobot

__all__ = [
    "elastic_pendulum",
    "puma560",
    "bundled_urdf",
    "example_robot_urdf",
    "example_robot",
    "load",
    "robot_from_description",
    "BUNDLED_MODELS",
    "EXAMPLE_ROBOTS",
]

# Files of the robots from example-robot-data that flexobs knows by name, relative to its
# robots/ folder.
EXAMPLE_ROBOTS = {
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "panda": "panda_description/urdf/panda.urdf",
    "double_pendulum": "double_pendulum_description/urdf/double_pendulum.urdf",
}
BUNDLED_MODELS = ("elastic_pendulum", "puma560")


def _urdf_folder() -> Path:
    """The folder of the bundled URDFs: ``urdf/`` of a checkout, or the installed data package."""
    checkout = Path(__file__).resolve().parent.parent.parent / "urdf"
    if (checkout / "elastic_pendulum.urdf").is_file():
        return checkout
    from importlib.resources import files

    return Path(str(files("flexobs.urdf")))


def bundled_urdf(name: str) -> Path:
    """Path of a bundled URDF model, ``name`` in :data:`BUNDLED_MODELS`."""
    if name not in BUNDLED_MODELS:
        raise ModelError(f"no bundled model {name!r}; bundled models are {list(BUNDLED_MODELS)}")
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
    """Path of a URDF from example-robot-data, ``name`` in :data:`EXAMPLE_ROBOTS`."""
    if name not in EXAMPLE_ROBOTS:
        raise ModelError(
            f"no example-robot-data robot {name!r} known; known names are {list(EXAMPLE_ROBOTS)}"
        )
    return example_robot_data_share() / "example-robot-data" / "robots" / EXAMPLE_ROBOTS[name]


def example_robot(name: str, stiffness, rotor_inertia) -> ElasticRobot:
    """A robot from example-robot-data with the given elastic layer.

    Parameters
    ----------
    name : str
        One of :data:`EXAMPLE_ROBOTS`.
    stiffness, rotor_inertia
        As for :class:`~flexobs.ElasticRobot` [N·m/rad], [kg·m²].
    """
    return ElasticRobot.from_urdf(
        example_robot_urdf(name),
        stiffness,
        rotor_inertia,
        name=name,
        source={"kind": "example-robot-data", "name": name},
    )


def load(name_or_path: str, stiffness=None, rotor_inertia=None) -> ElasticRobot:
    """A bundled model by name, an example-robot-data robot by name, or a URDF file by path."""
    if name_or_path in BUNDLED_MODELS:
        return _bundled(name_or_path, stiffness, rotor_inertia)
    if name_or_path in EXAMPLE_ROBOTS:
        return example_robot(name_or_path, stiffness, rotor_inertia)
    return ElasticRobot.from_urdf(name_or_path, stiffness, rotor_inertia)


def _bundled(name: str, stiffness=None, rotor_inertia=None) -> ElasticRobot:
    return ElasticRobot.from_urdf(
        bundled_urdf(name),
        stiffness,
        rotor_inertia,
        name=name,
        source={"kind": "bundled", "name": name},
    )


def robot_from_description(description: dict, *, stiffness=None, rotor_inertia=None):
    """Rebuild a robot from :meth:`ElasticRobot.describe`'s description.

    Parameters
    ----------
    description : dict
        As made by :meth:`ElasticRobot.describe`, for instance :attr:`SimulationResult.robot`.
        A description without a ``source`` (a result file of flexobs 0.1) is rebuilt by its
        ``name`` when that is a registry name.
    stiffness, rotor_inertia : optional
        As for :class:`ElasticRobot` [N·m/rad or N/m], [kg·m² or kg]; override the stored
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
            "NAME_OR_URDF with --stiffness and --rotor-inertia)"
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
