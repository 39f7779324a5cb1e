"""Finding the mesh files a URDF names: package folders, ``package://`` and relative paths."""

from __future__ import annotations

import contextlib
import os
import xml.etree.ElementTree as ET
from pathlib import Path

from ..errors import FlexobsError, MeshNotFoundError, URDFError
from ..model.registry import example_robot_data_share


def _package_folders(urdf: Path, extra) -> list[Path]:
    """Folders for ``package://NAME/...``: the given ones, the URDF's, example-robot-data's."""
    folders = [Path(f) for f in extra]
    folders += list(urdf.resolve().parents)[:3]
    with contextlib.suppress(FlexobsError):
        folders.append(example_robot_data_share())
    unique = []
    for folder in folders:
        if folder not in unique:
            unique.append(folder)
    return unique


def _check_meshes(urdf: Path, kind: str, folders: list[Path]) -> None:
    """Raise MeshNotFoundError naming every mesh file of the URDF that does not exist.

    Parameters
    ----------
    urdf : pathlib.Path
        The URDF file.
    kind : {"visual", "collision"}
        Only the meshes of this kind of element count.
    folders : list of pathlib.Path
        Where ``package://`` paths are looked up, before those of ``ROS_PACKAGE_PATH``.
    """
    try:
        root = ET.parse(urdf).getroot()
    except (OSError, ET.ParseError) as exc:
        raise URDFError(f"cannot read the URDF {str(urdf)!r}: {exc}") from exc
    ros_folders = [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    parents = {child: parent for parent in root.iter() for child in parent}
    missing = []
    for mesh in root.iter("mesh"):
        filename = mesh.get("filename", "")
        element = mesh
        while element in parents and element.tag not in ("visual", "collision"):
            element = parents[element]
        if element.tag != kind:
            continue
        if not _resolve_mesh(filename, urdf, folders + ros_folders):
            missing.append(filename)
    if missing:
        raise MeshNotFoundError(
            f"URDF {str(urdf)!r} names {kind} mesh files that cannot be found: "
            f"{', '.join(repr(m) for m in missing)} (package folders searched: "
            f"{[str(f) for f in folders]})"
        )


def _resolve_mesh(filename: str, urdf: Path, folders: list[Path]) -> Path | None:
    """The file a URDF mesh ``filename`` names, or None if it does not exist."""
    if filename.startswith("package://"):
        relative = filename[len("package://") :]
        for folder in folders:
            if (folder / relative).is_file():
                return folder / relative
        return None
    if filename.startswith("file://"):
        filename = filename[len("file://") :]
    path = Path(filename)
    # relative paths are relative to the URDF's folder, as for Pinocchio
    path = path if path.is_absolute() else urdf.parent / path
    return path if path.is_file() else None
