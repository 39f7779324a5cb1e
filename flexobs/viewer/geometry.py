"""The shapes drawn for each link: the URDF's visual or collision geometry, or simple stand-ins.

Geometry comes from the URDF through Pinocchio (meshes resolved by :mod:`.meshes`) and is
converted to meshcat geometry; a joint without any gets a sphere and rods to its children.
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import MeshNotFoundError, URDFError
from ..model.robot import ElasticRobot
from .kinematics import _child_offsets
from .meshes import _check_meshes, _package_folders
from .transforms import _Y_TO_Z, _box_corners, _rotation_y_to, _transform_points


@dataclass
class _Shape:
    """One piece of drawn geometry, fixed to a joint frame."""

    joint: int  # Pinocchio joint index, 0 for the fixed base
    placement: np.ndarray  # (4, 4) in the joint frame, meshcat's intrinsic rotation included
    geometry: object  # a meshcat geometry
    corners: np.ndarray  # (8, 3) corners of its bounding box in the joint frame


def _load_shapes(robot: ElasticRobot, kind: str, package_dirs) -> list[_Shape]:
    """The URDF's visual or collision geometry, or nothing if the robot has no URDF."""
    if robot.urdf_path is None:
        return []
    urdf = Path(robot.urdf_path)
    folders = _package_folders(urdf, package_dirs)
    _check_meshes(urdf, kind, folders)
    geometry_type = pin.GeometryType.VISUAL if kind == "visual" else pin.GeometryType.COLLISION
    try:
        geometry_model = pin.buildGeomFromUrdf(
            robot.model, str(urdf), geometry_type, package_dirs=[str(f) for f in folders]
        )
    except (ValueError, RuntimeError) as exc:
        if "could not be found" in str(exc):
            raise MeshNotFoundError(
                f"URDF {str(urdf)!r}: {exc} (package folders searched: {[str(f) for f in folders]})"
            ) from exc
        raise URDFError(f"cannot load the {kind} geometry of {str(urdf)!r}: {exc}") from exc
    shapes = []
    for item in geometry_model.geometryObjects:
        converted = _meshcat_geometry(item.geometry)
        if converted is None:
            continue
        geometry, intrinsic = converted
        placement = item.placement.homogeneous
        shapes.append(
            _Shape(
                joint=int(item.parentJoint),
                placement=placement @ intrinsic,
                geometry=geometry,
                corners=_transform_points(placement, _aabb_corners(item.geometry)),
            )
        )
    return shapes


def _meshcat_geometry(shape):
    """A meshcat geometry for a coal shape and the rotation meshcat's convention needs."""
    import meshcat.geometry as mg

    kind = type(shape).__name__
    identity = np.eye(4)
    if kind == "Box":
        return mg.Box(list(2.0 * np.asarray(shape.halfSide))), identity
    if kind == "Sphere":
        return mg.Sphere(float(shape.radius)), identity
    if kind == "Ellipsoid":
        return mg.Ellipsoid(list(np.asarray(shape.radii))), identity
    if kind == "Cylinder":
        return mg.Cylinder(2.0 * float(shape.halfLength), float(shape.radius)), _Y_TO_Z
    if kind == "Cone":
        cone = mg.Cylinder(
            2.0 * float(shape.halfLength), radiusTop=0.0, radiusBottom=float(shape.radius)
        )
        return cone, _Y_TO_Z
    if kind == "Capsule":
        from pinocchio.visualize.meshcat_visualizer import createCapsule

        return createCapsule(2.0 * float(shape.halfLength), float(shape.radius)), identity
    if hasattr(shape, "num_tris") and hasattr(shape, "tri_indices"):  # a triangle mesh
        triangles = [shape.tri_indices(k) for k in range(shape.num_tris)]
        return _IndexedMesh.of(shape.vertices(), triangles), identity
    if hasattr(shape, "points") and hasattr(shape, "polygons"):  # a convex hull
        triangles = [shape.polygons(k) for k in range(shape.num_polygons)]
        return _IndexedMesh.of(shape.points(), triangles), identity
    return None


def _aabb_corners(shape) -> np.ndarray:
    """The 8 corners (8, 3) of a coal shape's bounding box in its own frame [m]."""
    shape.computeLocalAABB()
    return _box_corners(np.asarray(shape.aabb_local.min_), np.asarray(shape.aabb_local.max_))


class _IndexedMesh:
    """A triangle mesh for meshcat: float32 vertices, the smallest index type that fits.

    meshcat's own TriangularMeshGeometry always writes 32-bit indices; 16-bit ones halve the
    largest part of a mesh-heavy page.
    """

    field = "geometries"

    def __init__(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        self.uuid = str(uuid.uuid4())
        self.vertices = np.ascontiguousarray(vertices, dtype=np.float32)
        self.faces = np.ascontiguousarray(faces)

    @classmethod
    def of(cls, vertices, triangles) -> _IndexedMesh:
        """The mesh of coal's vertices and triangles (each indexable by 0, 1, 2)."""
        faces = np.array([[f[0], f[1], f[2]] for f in triangles], dtype=np.int64).reshape(-1, 3)
        return cls(np.asarray(vertices, dtype=np.float32), faces)

    def intrinsic_transform(self) -> np.ndarray:
        return np.eye(4)

    def lower_in_object(self, object_data: dict) -> str:
        object_data.setdefault(self.field, []).append(self.lower(object_data))
        return self.uuid

    def lower(self, object_data: dict) -> dict:
        import umsgpack

        small = self.vertices.shape[0] < 65536
        index = self.faces.astype(np.uint16 if small else np.uint32).ravel()
        return {
            "uuid": self.uuid,
            "type": "BufferGeometry",
            "data": {
                "attributes": {
                    "position": {
                        "itemSize": 3,
                        "type": "Float32Array",
                        # msgpack-lite's extension codes for typed arrays
                        "array": umsgpack.Ext(0x17, self.vertices.ravel().tobytes()),
                        "normalized": False,
                    }
                },
                "index": {
                    "itemSize": 1,
                    "type": "Uint16Array" if small else "Uint32Array",
                    "array": umsgpack.Ext(0x14 if small else 0x16, index.tobytes()),
                    "normalized": False,
                },
            },
        }


def _fallback_shapes(model: pin.Model, data: pin.Data, joints: list[int]) -> list[_Shape]:
    """A sphere at each joint, rods to its child joints (at a tip: to twice its centre of mass)."""
    if not joints:
        return []
    import meshcat.geometry as mg

    pin.forwardKinematics(model, data, pin.neutral(model))
    points = [data.oMi[j].translation for j in range(1, model.njoints)]
    points += [data.oMi[j].act(model.inertias[j].lever) for j in range(1, model.njoints)]
    spread = np.ptp(np.array(points), axis=0) if points else np.zeros(3)
    reach = max(float(np.max(spread)), 0.2)
    radius = 0.03 * reach
    shapes = []
    for j in joints:
        ends = _child_offsets(model, j)
        if not ends and np.linalg.norm(model.inertias[j].lever) > 1e-6:
            ends = [2.0 * np.asarray(model.inertias[j].lever)]
        shapes.append(
            _Shape(j, np.eye(4), mg.Sphere(1.5 * radius), _cube_corners(np.zeros(3), 1.5 * radius))
        )
        for end in ends:
            length = float(np.linalg.norm(end))
            if length < 1e-6:
                continue
            placement = np.eye(4)
            placement[:3, :3] = _rotation_y_to(end / length)
            placement[:3, 3] = 0.5 * end
            corners = np.vstack([_cube_corners(np.zeros(3), radius), _cube_corners(end, radius)])
            shapes.append(_Shape(j, placement, mg.Cylinder(length, radius), corners))
    return shapes


def _cube_corners(center: np.ndarray, half: float) -> np.ndarray:
    return _box_corners(center - half, center + half)
