"""Reading URDF files into Pinocchio models of the rigid links.

Pinocchio's parser already folds ``fixed`` joints into their parent body. Three things are done
here before it sees the file:

- ``continuous`` joints become revolute joints without limits (for Pinocchio a continuous joint
  has a 2-number configuration (cos, sin), which model (1) of the paper has no place for);
- a joint with a ``<mimic>`` element (the second finger of a gripper, driven with the first)
  becomes a ``fixed`` joint, frozen where the rule q = multiplier * q_followed + offset puts it
  when the joint it follows is at zero. It is not an independent elastic joint of model (1), and
  Pinocchio's forward dynamics (ABA) do not support mimic joints; its link's mass then moves
  with the parent link only. The names are kept in :attr:`LoadedURDF.mimic_joints`;
- joints with more than one degree of freedom are refused.

The file is checked by urdfdom, Pinocchio's parser, whose messages (captured here) name the
joint or link at fault; flexobs adds the checks it needs on top, naming the element too.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import ModelError, URDFError

__all__ = ["LoadedURDF", "load_urdf"]

_SUPPORTED_TYPES = ("revolute", "continuous", "prismatic", "fixed")


@dataclass(frozen=True)
class LoadedURDF:
    """A URDF turned into a Pinocchio model of the rigid links.

    Attributes
    ----------
    model : pinocchio.Model
        The rigid-link model, armature zero.
    xml : str
        The URDF text as given to Pinocchio (continuous joints rewritten as revolute).
    path : pathlib.Path
        The file the URDF was read from.
    robot_name : str
        The ``name`` attribute of the URDF's ``<robot>`` element.
    continuous_joints : tuple of str
        Names of the joints that were ``continuous`` in the file.
    mimic_joints : tuple of str
        Names of the joints with a ``<mimic>`` element, frozen as fixed joints.
    """

    model: pin.Model
    xml: str
    path: Path
    robot_name: str
    continuous_joints: tuple[str, ...]
    mimic_joints: tuple[str, ...] = ()


def load_urdf(path: str | Path) -> LoadedURDF:
    """Read a URDF file into a Pinocchio model of the rigid links.

    Parameters
    ----------
    path : str or pathlib.Path
        The URDF file.

    Returns
    -------
    LoadedURDF
        The model and what was read along with it.

    Raises
    ------
    URDFError
        If the file is missing, is not well-formed XML, is not a URDF, or Pinocchio rejects it.
    ModelError
        If a joint is ``floating``, ``planar`` or of another type that has more than one degree
        of freedom, or a ``<mimic>`` element names no joint of the file.
    """
    path = Path(path)
    if not path.is_file():
        raise URDFError(f"URDF file {str(path)!r} does not exist")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise URDFError(f"URDF file {str(path)!r} cannot be read: {exc}") from exc
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise URDFError(f"URDF file {str(path)!r} is not well-formed XML: {exc}") from exc
    if root.tag != "robot":
        raise URDFError(f"URDF file {str(path)!r} has root element <{root.tag}>, expected <robot>")
    if not root.findall("link"):
        raise URDFError(f"URDF file {str(path)!r} has no <link> element")

    unsupported = [
        f"{joint.get('name')!r} ({joint.get('type')})"
        for joint in root.findall("joint")
        if joint.get("type") not in _SUPPORTED_TYPES
    ]
    if unsupported:
        raise ModelError(
            f"URDF file {str(path)!r} has joints flexobs cannot model: {', '.join(unsupported)}; "
            "only revolute, continuous, prismatic and fixed joints are supported "
            "(a floating or planar base is not)"
        )

    mimic = _freeze_mimic_joints(root, path)
    continuous = []
    for joint in root.findall("joint"):
        if joint.get("type") != "continuous":
            continue
        continuous.append(joint.get("name"))
        joint.set("type", "revolute")
        limit = joint.find("limit")
        if limit is None:
            limit = ET.SubElement(joint, "limit")
        # Placeholder limits; they are replaced by infinite ones once the model is built.
        limit.set("lower", "-3.14159")
        limit.set("upper", "3.14159")
        limit.set("effort", limit.get("effort", "0"))
        limit.set("velocity", limit.get("velocity", "0"))
    xml = ET.tostring(root, encoding="unicode")

    with _captured_stderr() as log:
        try:
            model = pin.buildModelFromXML(xml)
        except (RuntimeError, ValueError) as exc:
            model, failure = None, exc
    # urdfdom reports what it rejects on file descriptor 2, and may still build a model after
    # dropping an element (an unparseable <mass> drops the whole <inertial>).
    problems = [line.strip() for line in log[0].splitlines() if line.strip().startswith("Error:")]
    if model is None or problems:
        detail = "; ".join(p.removeprefix("Error:").strip() for p in problems)
        reason = detail or str(failure)
        raise URDFError(f"Pinocchio cannot build a model from {str(path)!r}: {reason}")
    for name in continuous:
        if model.existJointName(name):
            index = model.idx_qs[model.getJointId(name)]
            model.lowerPositionLimit[index] = -math.inf
            model.upperPositionLimit[index] = math.inf
    return LoadedURDF(
        model=model,
        xml=xml,
        path=path,
        robot_name=root.get("name", path.stem),
        continuous_joints=tuple(continuous),
        mimic_joints=tuple(mimic),
    )


def _freeze_mimic_joints(root: ET.Element, path: Path) -> list[str]:
    """Turn every joint with a ``<mimic>`` element into a fixed joint; returns their names.

    The frozen joint sits at q = offset (the joint it follows at zero): its origin becomes
    origin * motion(axis, offset), a turn about the axis or a slide along it.
    """
    joints = {joint.get("name"): joint for joint in root.findall("joint")}
    frozen = []
    for name, joint in joints.items():
        element = joint.find("mimic")
        if element is None:
            continue
        followed = element.get("joint")
        if followed not in joints or followed == name:
            raise ModelError(
                f"URDF file {str(path)!r}: joint {name!r} mimics joint {followed!r}, which is not "
                f"another joint of the file (joints: {sorted(n for n in joints if n != name)})"
            )
        kind = joint.get("type")
        if kind not in ("revolute", "continuous", "prismatic"):
            raise ModelError(
                f"URDF file {str(path)!r}: joint {name!r} of type {kind!r} has a <mimic> element; "
                "only revolute, continuous and prismatic joints can mimic another"
            )
        offset = _number(element, "offset", 0.0, name, path)
        if offset != 0.0:
            origin = joint.find("origin")
            if origin is None:
                origin = ET.SubElement(joint, "origin")
            axis_element = joint.find("axis")
            axis_text = "1 0 0" if axis_element is None else axis_element.get("xyz", "1 0 0")
            axis = _vector(axis_text, "axis xyz", name, path)
            axis /= np.linalg.norm(axis)
            placement = pin.SE3(
                pin.rpy.rpyToMatrix(_vector(origin.get("rpy", "0 0 0"), "origin rpy", name, path)),
                _vector(origin.get("xyz", "0 0 0"), "origin xyz", name, path),
            )
            if kind == "prismatic":
                motion = pin.SE3(np.eye(3), offset * axis)
            else:
                motion = pin.SE3(pin.AngleAxis(offset, axis).matrix(), np.zeros(3))
            placement = placement * motion
            origin.set("xyz", " ".join(repr(float(x)) for x in placement.translation))
            rpy = pin.rpy.matrixToRpy(placement.rotation)
            origin.set("rpy", " ".join(repr(float(x)) for x in rpy))
        joint.set("type", "fixed")
        frozen.append(name)
    return frozen


def _number(element: ET.Element, attribute: str, default: float, joint: str, path: Path) -> float:
    text = element.get(attribute)
    try:
        value = default if text is None else float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise URDFError(
            f"URDF file {str(path)!r}: joint {joint!r} has <{element.tag} {attribute}={text!r}>, "
            "expected a finite number"
        )
    return value


def _vector(text: str, what: str, joint: str, path: Path) -> np.ndarray:
    try:
        values = np.array([float(x) for x in text.split()])
    except ValueError:
        values = np.array([])
    if (
        values.shape != (3,)
        or not np.all(np.isfinite(values))
        or (what == "axis xyz" and not np.any(values))
    ):
        raise URDFError(
            f"URDF file {str(path)!r}: joint {joint!r} has {what}={text!r}, expected three "
            "finite numbers" + (", not all zero" if what == "axis xyz" else "")
        )
    return values


@contextlib.contextmanager
def _captured_stderr():
    """Capture what C++ code writes to file descriptor 2; the text is in ``box[0]`` after."""
    sys.stderr.flush()
    saved = os.dup(2)
    box: list[str] = []
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield box
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            box.append(sink.read().decode("utf-8", "replace"))
