"""The mesh files of a URDF: finding them, and simplifying their triangles for a small page.

Mesh file names are read with yourdfpy (``package://`` paths, ``file://`` and paths relative to
the URDF); a mesh with more triangles than a budget is decimated (quadric edge collapse, by
fast-simplification through trimesh), which keeps a mesh robot's replay page small.
"""

from __future__ import annotations

import contextlib
import math
import os
from pathlib import Path

import numpy as np

from ..errors import FlexobsError, MeshNotFoundError, URDFError
from ..model.registry import example_robot_data_share

__all__ = ["package_folders", "check_meshes", "simplify_triangles", "DEFAULT_MAX_TRIANGLES"]


def package_folders(urdf: Path, extra) -> list[Path]:
    """Folders for ``package://NAME/...``: the given ones, the URDF's, example-robot-data's.

    Parameters
    ----------
    urdf : pathlib.Path
        The URDF file.
    extra : sequence of path
        Folders given by the user, searched first.
    """
    folders = [Path(f) for f in extra]
    folders += list(urdf.resolve().parents)[:3]
    with contextlib.suppress(FlexobsError):
        folders.append(example_robot_data_share())
    unique = []
    for folder in folders:
        if folder not in unique:
            unique.append(folder)
    return unique


def check_meshes(urdf: Path, kind: str, folders: list[Path]) -> None:
    """Raise MeshNotFoundError naming every mesh file of the URDF that does not exist.

    Parameters
    ----------
    urdf : pathlib.Path
        The URDF file.
    kind : {"visual", "collision"}
        Only the meshes of this kind of element count.
    folders : list of pathlib.Path
        Where ``package://`` paths are looked up, before those of ``ROS_PACKAGE_PATH``.

    Raises
    ------
    URDFError
        If yourdfpy cannot read the URDF.
    MeshNotFoundError
        Naming the link and file of every mesh that is missing.
    """
    ros_folders = [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    missing = [
        f"{filename!r} (link {link!r})"
        for link, filename in _mesh_files(urdf, kind)
        if not _resolve_mesh(filename, urdf, folders + ros_folders)
    ]
    if missing:
        raise MeshNotFoundError(
            f"URDF {str(urdf)!r} names {kind} mesh files that cannot be found: "
            f"{', '.join(missing)} (package folders searched: {[str(f) for f in folders]})"
        )


def _mesh_files(urdf: Path, kind: str) -> list[tuple[str, str]]:
    """(link name, mesh file name) of every ``<mesh>`` in the links' ``kind`` elements."""
    import yourdfpy

    try:
        # the element tree only: no scene graph, no mesh loaded
        description = yourdfpy.URDF.load(str(urdf), build_scene_graph=False, load_meshes=False)
    except Exception as exc:  # noqa: BLE001 - yourdfpy's parser raises whatever lxml or float() raise
        raise URDFError(f"yourdfpy cannot read the URDF {str(urdf)!r}: {exc}") from exc
    files = []
    for link in description.robot.links:
        for element in link.visuals if kind == "visual" else link.collisions:
            mesh = element.geometry.mesh if element.geometry is not None else None
            if mesh is not None:
                files.append((link.name, mesh.filename or ""))
    return files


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


# ------------------------------------------------------------------------------ decimation
# Triangles kept per mesh by default: the example-robot-data arms' visual meshes hold 1e4 to 6e4
# triangles each, most of a replay page; 3000 keeps their outline at the size a page shows them.
DEFAULT_MAX_TRIANGLES = 3000


def simplify_triangles(
    vertices: np.ndarray, faces: np.ndarray, max_triangles: int | None
) -> tuple[np.ndarray, np.ndarray]:
    """A triangle mesh with duplicate vertices merged and at most ``max_triangles`` triangles.

    Parameters
    ----------
    vertices : numpy.ndarray
        Vertex positions, shape (V, 3) [m].
    faces : numpy.ndarray
        Vertex indices of the triangles, shape (T, 3) [index].
    max_triangles : int or None
        Triangle budget [count]; a mesh above it is decimated by quadric edge collapse. None
        keeps every triangle (duplicate vertices are still merged).

    Returns
    -------
    tuple of numpy.ndarray
        The vertices (V', 3) and triangles (T', 3); T' <= max_triangles when a budget is
        given, unless the mesh cannot be collapsed that far (then as few as it allows).
    """
    import trimesh

    # process=True merges the vertices that mesh loaders duplicate per face
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=True)
    if max_triangles is None or len(mesh.faces) <= max_triangles:
        return np.asarray(mesh.vertices), np.asarray(mesh.faces)
    simplified = mesh.simplify_quadric_decimation(face_count=int(max_triangles))
    if len(simplified.faces) > max_triangles:
        # The collapse stalls at seams where vertices nearly, but not exactly, coincide (the
        # UR5's meshes stop at 2 to 3 times the budget): weld the vertices closer than about
        # 1/500 of the mesh's size, far below a pixel of the page, and collapse again.
        welded = mesh.copy()
        digits = math.ceil(-math.log10(max(2e-3 * float(np.linalg.norm(mesh.extents)), 1e-12)))
        welded.merge_vertices(digits_vertex=digits)
        welded.update_faces(welded.nondegenerate_faces())
        again = welded.simplify_quadric_decimation(face_count=int(max_triangles))
        if len(again.faces) < len(simplified.faces):
            simplified = again
    return np.asarray(simplified.vertices), np.asarray(simplified.faces)
