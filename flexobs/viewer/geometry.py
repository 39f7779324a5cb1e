"""What a replay draws for each link, and where: transforms, joint frames and shapes.

The shapes are the URDF's visual or collision geometry, read through Pinocchio (mesh files found
and simplified by :mod:`.meshes`) and converted to meshcat geometry; a joint without any gets a
sphere and rods to its children. The joint frames come from Pinocchio's forward kinematics.
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import MeshNotFoundError, URDFError
from ..model.robot import ElasticRobot
from .meshes import check_meshes, package_folders, simplify_triangles

__all__ = [
    "Y_TO_Z", "translation", "rotation_y_to", "transform_points", "box_corners", "quaternions",
    "joint_axes", "joint_poses", "child_offsets", "Shape", "load_shapes", "fallback_shapes",
]  # fmt: skip


# meshcat's cylinders are along y, Pinocchio's along z
Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])


def translation(offset) -> np.ndarray:
    """The (4, 4) transform that translates by ``offset``, shape (3,) [m].

    Parameters
    ----------
    offset : array_like, shape (3,)
        The translation [m].
    """
    matrix = np.eye(4)
    matrix[:3, 3] = offset
    return matrix


def rotation_y_to(direction: np.ndarray) -> np.ndarray:
    """A rotation (3, 3) taking the y axis to the unit vector ``direction``.

    Parameters
    ----------
    direction : numpy.ndarray, shape (3,)
        A unit vector [-].
    """
    y = np.array([0.0, 1.0, 0.0])
    return pin.Quaternion.FromTwoVectors(y, direction).toRotationMatrix()


def transform_points(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (P, 3) moved by the transform ``matrix`` (4, 4).

    Parameters
    ----------
    matrix : numpy.ndarray, shape (4, 4)
        Homogeneous transform [m].
    points : numpy.ndarray, shape (P, 3)
        Points [m].
    """
    return points @ matrix[:3, :3].T + matrix[:3, 3]


def box_corners(low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """The 8 corners (8, 3) of the axis-aligned box from ``low`` to ``high``, shape (3,).

    Parameters
    ----------
    low, high : numpy.ndarray, shape (3,)
        Opposite corners [m].
    """
    return np.array(
        [[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1]) for z in (low[2], high[2])]
    )


def quaternions(rotations: np.ndarray) -> np.ndarray:
    """three.js quaternions (x, y, z, w), shape (F, 4), of rotation matrices (F, 3, 3).

    Parameters
    ----------
    rotations : numpy.ndarray, shape (F, 3, 3)
        Rotation matrices [-].
    """
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(rotations).as_quat()


# -------------------------------------------------------------------------------- joint frames
def joint_axes(model: pin.Model, data: pin.Data) -> tuple[list[np.ndarray], list[bool]]:
    """Unit axis of every joint in its own frame, and whether it is prismatic.

    Parameters
    ----------
    model : pinocchio.Model
        The robot's model.
    data : pinocchio.Data
        Its data.
    """
    pin.forwardKinematics(model, data, pin.neutral(model))
    axes, prismatic = [], []
    for j in range(1, model.njoints):
        subspace = np.asarray(data.joints[j].S).reshape(6)
        linear, angular = subspace[:3], subspace[3:]
        is_prismatic = np.linalg.norm(angular) < 1e-12
        axis = linear if is_prismatic else angular
        axes.append(axis / np.linalg.norm(axis))
        prismatic.append(bool(is_prismatic))
    return axes, prismatic


def joint_poses(model: pin.Model, data: pin.Data, q: np.ndarray) -> np.ndarray:
    """Placement of every joint frame in the world for each row of q, shape (F, njoints-1, 4, 4).

    Parameters
    ----------
    model : pinocchio.Model
        The robot's model.
    data : pinocchio.Data
        Its data.
    q : numpy.ndarray, shape (F, n)
        Link positions [rad] ([m] for prismatic joints).
    """
    poses = np.empty((q.shape[0], model.njoints - 1, 4, 4))
    for f, configuration in enumerate(q):
        pin.forwardKinematics(model, data, configuration)
        for j in range(1, model.njoints):
            poses[f, j - 1] = data.oMi[j].homogeneous
    return poses


def child_offsets(model: pin.Model, joint: int) -> list[np.ndarray]:
    """Positions (3,) of the joint's child joints in its frame [m].

    Parameters
    ----------
    model : pinocchio.Model
        The robot's model.
    joint : int
        Pinocchio joint index [index].
    """
    return [
        np.asarray(model.jointPlacements[c].translation)
        for c in range(1, model.njoints)
        if model.parents[c] == joint
    ]


# -------------------------------------------------------------------------------------- shapes
@dataclass
class Shape:
    """One piece of drawn geometry, fixed to a joint frame.

    Attributes
    ----------
    joint : int
        Pinocchio joint index, 0 for the fixed base [index].
    placement : numpy.ndarray, shape (4, 4)
        Placement in the joint frame, meshcat's intrinsic rotation included [m].
    geometry : meshcat.geometry.Geometry
        A meshcat geometry.
    corners : numpy.ndarray, shape (8, 3)
        Corners of its bounding box in the joint frame [m].
    """

    joint: int  # Pinocchio joint index, 0 for the fixed base
    placement: np.ndarray  # (4, 4) in the joint frame, meshcat's intrinsic rotation included
    geometry: object  # a meshcat geometry
    corners: np.ndarray  # (8, 3) corners of its bounding box in the joint frame


def load_shapes(
    robot: ElasticRobot, kind: str, package_dirs, max_triangles: int | None
) -> list[Shape]:
    """The URDF's visual or collision geometry, or nothing if the robot has no URDF.

    Meshes keep at most ``max_triangles`` triangles each (None: all of them).

    Parameters
    ----------
    robot : ElasticRobot
        The robot.
    kind : {"visual", "collision"}
        Which URDF geometry.
    package_dirs : sequence of path
        Extra folders to resolve ``package://`` mesh paths in.
    max_triangles : int or None
        Triangle budget per mesh [count].
    """
    if robot.urdf_path is None:
        return []
    urdf = Path(robot.urdf_path)
    folders = package_folders(urdf, package_dirs)
    check_meshes(urdf, kind, folders)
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
        converted = _meshcat_geometry(item.geometry, max_triangles)
        if converted is None:
            continue
        geometry, intrinsic = converted
        placement = item.placement.homogeneous
        shapes.append(
            Shape(
                joint=int(item.parentJoint),
                placement=placement @ intrinsic,
                geometry=geometry,
                corners=transform_points(placement, _aabb_corners(item.geometry)),
            )
        )
    return shapes


def _meshcat_geometry(shape, max_triangles: int | None):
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
        return mg.Cylinder(2.0 * float(shape.halfLength), float(shape.radius)), Y_TO_Z
    if kind == "Cone":
        cone = mg.Cylinder(
            2.0 * float(shape.halfLength), radiusTop=0.0, radiusBottom=float(shape.radius)
        )
        return cone, Y_TO_Z
    if kind == "Capsule":
        from pinocchio.visualize.meshcat_visualizer import createCapsule

        return createCapsule(2.0 * float(shape.halfLength), float(shape.radius)), identity
    if hasattr(shape, "num_tris") and hasattr(shape, "tri_indices"):  # a triangle mesh
        triangles = [shape.tri_indices(k) for k in range(shape.num_tris)]
        return _IndexedMesh.of(shape.vertices(), triangles, max_triangles), identity
    if hasattr(shape, "points") and hasattr(shape, "polygons"):  # a convex hull
        triangles = [shape.polygons(k) for k in range(shape.num_polygons)]
        return _IndexedMesh.of(shape.points(), triangles, max_triangles), identity
    return None


def _aabb_corners(shape) -> np.ndarray:
    """The 8 corners (8, 3) of a coal shape's bounding box in its own frame [m]."""
    shape.computeLocalAABB()
    return box_corners(np.asarray(shape.aabb_local.min_), np.asarray(shape.aabb_local.max_))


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
    def of(cls, vertices, triangles, max_triangles: int | None) -> _IndexedMesh:
        """The mesh of coal's vertices and triangles (each indexable by 0, 1, 2), vertices
        merged and simplified to at most ``max_triangles`` triangles (None: all kept)."""
        faces = np.array([[f[0], f[1], f[2]] for f in triangles], dtype=np.int64).reshape(-1, 3)
        vertices, faces = simplify_triangles(np.asarray(vertices, float), faces, max_triangles)
        return cls(vertices, faces)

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


def fallback_shapes(model: pin.Model, data: pin.Data, joints: list[int]) -> list[Shape]:
    """A sphere at each joint, rods to its child joints (at a tip: to twice its centre of mass).

    Parameters
    ----------
    model : pinocchio.Model
        The robot's model.
    data : pinocchio.Data
        Its data.
    joints : list of int
        Pinocchio joint indices to draw [index].
    """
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
        ends = child_offsets(model, j)
        if not ends and np.linalg.norm(model.inertias[j].lever) > 1e-6:
            ends = [2.0 * np.asarray(model.inertias[j].lever)]
        shapes.append(
            Shape(j, np.eye(4), mg.Sphere(1.5 * radius), _cube_corners(np.zeros(3), 1.5 * radius))
        )
        for end in ends:
            length = float(np.linalg.norm(end))
            if length < 1e-6:
                continue
            placement = np.eye(4)
            placement[:3, :3] = rotation_y_to(end / length)
            placement[:3, 3] = 0.5 * end
            corners = np.vstack([_cube_corners(np.zeros(3), radius), _cube_corners(end, radius)])
            shapes.append(Shape(j, placement, mg.Cylinder(length, radius), corners))
    return shapes


def _cube_corners(center: np.ndarray, half: float) -> np.ndarray:
    return box_corners(center - half, center + half)
