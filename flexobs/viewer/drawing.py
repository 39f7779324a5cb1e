"""What moves in a replay: the colours and materials, the two bodies (the true robot and the
ghost of the estimate), and the velocity bars and deflection gauges on the joint axes.

Each joint of a body is a meshcat node carrying the joint's shapes and gauge; a pose sets the
node transforms, the animation gives each node tracks over the frames. On every joint axis a bar
shows the link velocity (a thin core for the true q1', a wider sleeve for the estimate), signed
by the right-hand rule; a dial beside it carries needles for the link and for the motor, turned
by the deflection q2 - q1 magnified.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .geometry import child_offsets, quaternions, transform_points, translation

__all__ = [
    "TRUE_COLOR", "GHOST_COLOR", "MOTOR_COLOR", "Materials", "color_word", "node_name",
    "draw_bodies", "pose_body", "animate_body", "Gauge", "gauge_offsets", "gauge_frame",
    "draw_gauges", "default_velocity_scale", "default_deflection_gain", "nice_floor",
]  # fmt: skip


TRUE_COLOR = 0xE8751A  # orange: the true robot and its velocity cores
GHOST_COLOR = 0x1F6FEB  # blue: the estimate, its velocity sleeves and motor needles
MOTOR_COLOR = 0x7B1FA2  # purple: the true motor needles
_GAUGE_COLOR = 0xD0D0D0
_COLOR_NAMES = {TRUE_COLOR: "orange", GHOST_COLOR: "blue", MOTOR_COLOR: "purple"}


class Materials:
    """The meshcat materials of the true robot, the ghost, the motor needles and the dials.

    Parameters
    ----------
    true_color, ghost_color, motor_color : int
        Colours of the true robot, the ghost and the motor needles [0xRRGGBB].
    ghost_opacity : float
        Opacity of the ghost, in (0, 1) [-].
    """

    def __init__(self, true_color, ghost_color, ghost_opacity, motor_color) -> None:
        import meshcat.geometry as mg

        self.solid = mg.MeshLambertMaterial(color=true_color)
        # Pushed back in depth, so that where it coincides with the true robot the true robot
        # is drawn (no z-fighting stripes) and any ghost colour seen is an estimation error;
        # no depth writes, so that the parts of the true robot inside it stay visible.
        self.ghost = mg.MeshLambertMaterial(
            color=ghost_color,
            opacity=ghost_opacity,
            transparent=True,
            depthWrite=False,
            polygonOffset=True,
            polygonOffsetFactor=1.0,
            polygonOffsetUnits=4.0,
        )
        self.motor = mg.MeshLambertMaterial(color=motor_color)
        self.dial = mg.MeshLambertMaterial(color=_GAUGE_COLOR, opacity=0.7, transparent=True)


def color_word(color: int) -> str:
    """The colour's name in the legend: orange, blue, purple, else its hex code.

    Parameters
    ----------
    color : int
        A colour [0xRRGGBB].
    """
    return _COLOR_NAMES.get(color, f"#{color:06x}")


# ------------------------------------------------------------------------------ the two bodies
_TRACK_TYPES = {"position": "vector3", "scale": "vector3", "quaternion": "quaternion"}


def node_name(name: str) -> str:
    """A meshcat node name for a joint name (no slashes, never empty).

    Parameters
    ----------
    name : str
        A joint name.
    """
    return name.replace("/", "_") or "joint"


def draw_bodies(root, shapes, names: dict, materials) -> None:
    """Every shape twice, solid and ghost, under the node of its joint; the base once.

    Parameters
    ----------
    root : meshcat.Visualizer
        The scene's root node.
    shapes : list of Shape
        The geometry to draw.
    names : dict of int to str
        Pinocchio joint index -> node name of the joint.
    materials : Materials
        The materials of the two bodies.
    """
    for index, shape in enumerate(shapes):
        if shape.joint == 0:
            bodies = [(root["base"], materials.solid)]  # fixed: drawn once, not animated
        else:
            bodies = [
                (root["robot"][names[shape.joint]], materials.solid),
                (root["ghost"][names[shape.joint]], materials.ghost),
            ]
        for parent, material in bodies:
            node = parent[f"shape_{index}"]
            node.set_object(shape.geometry, material)
            node.set_transform(shape.placement)


def pose_body(body, names: dict, prismatic, state, poses, velocity_scale, gain) -> None:
    """Static pose of one body: joint frames, velocity bars and motor needles.

    Parameters
    ----------
    body : meshcat.Visualizer
        The node of the true robot or of the ghost.
    names : dict of int to str
        Pinocchio joint index -> node name of the joint.
    prismatic : sequence of bool, length n
        Whether each joint is prismatic.
    state : tuple of numpy.ndarray
        (link positions [rad], link velocities [rad/s], motor positions [rad]) at one instant,
        each shape (1, n) ([m], [m/s] for prismatic joints).
    poses : numpy.ndarray, shape (1, njoints - 1, 4, 4)
        Joint frames in the world [m].
    velocity_scale : float
        Bar length per unit velocity [m per rad/s].
    gain : float
        Magnification of the deflection q2 - q1 on the motor needles [-].
    """
    for k, (j, name) in enumerate(names.items()):
        node = body[name]
        node.set_transform(poses[0, j - 1])
        lengths, motion = _gauge_motion(state, k, prismatic[k], velocity_scale, gain)
        node["gauge"]["velocity"].set_transform(np.diag([1.0, lengths[0], 1.0, 1.0]))
        node["gauge"]["motor"].set_transform(motion[0])


def animate_body(
    animation, body, names: dict, prismatic, state, poses, frames, fps, velocity_scale, gain
) -> None:
    """Animation tracks of one body: joint frames, velocity bars and motor needles.

    As :func:`pose_body`, with ``state`` and ``poses`` at every frame.

    Parameters
    ----------
    animation : meshcat.animation.Animation
        The animation the tracks are added to.
    body : meshcat.Visualizer
        The node of the true robot or of the ghost.
    names : dict of int to str
        Pinocchio joint index -> node name of the joint.
    prismatic : sequence of bool, length n
        Whether each joint is prismatic.
    state : tuple of numpy.ndarray
        (link positions [rad], link velocities [rad/s], motor positions [rad]), each shape
        (F, n) for F frames ([m], [m/s] for prismatic joints).
    poses : numpy.ndarray, shape (F, njoints - 1, 4, 4)
        Joint frames in the world at each frame [m].
    frames : numpy.ndarray, shape (F,)
        Animation frame numbers [count].
    fps : float
        Animation frames per second of playback [1/s].
    velocity_scale : float
        Bar length per unit velocity [m per rad/s].
    gain : float
        Magnification of the deflection q2 - q1 on the motor needles [-].
    """
    for k, (j, name) in enumerate(names.items()):
        node = body[name]
        _add_track(animation, node.path, frames, "position", poses[:, j - 1, :3, 3], fps)
        _add_track(
            animation, node.path, frames, "quaternion", quaternions(poses[:, j - 1, :3, :3]), fps
        )
        lengths, motion = _gauge_motion(state, k, prismatic[k], velocity_scale, gain)
        scale = np.column_stack([np.ones_like(lengths), lengths, np.ones_like(lengths)])
        _add_track(animation, node["gauge"]["velocity"].path, frames, "scale", scale, fps)
        needle = node["gauge"]["motor"].path
        if prismatic[k]:
            _add_track(animation, needle, frames, "position", motion[:, :3, 3], fps)
        else:
            _add_track(animation, needle, frames, "quaternion", quaternions(motion[:, :3, :3]), fps)


def _add_track(animation, path, frames: np.ndarray, prop: str, values, fps: float) -> None:
    """One animation track: ``prop`` of the node at ``path`` takes ``values`` at ``frames``."""
    from meshcat.animation import AnimationClip, AnimationTrack

    clip = animation.clips.setdefault(path, AnimationClip(fps=fps))
    clip.tracks[prop] = AnimationTrack(
        prop, _TRACK_TYPES[prop], frames.tolist(), np.asarray(values).tolist()
    )


# --------------------------------------------------------- velocity bars and deflection gauges
class Gauge:
    """Sizes of the velocity bars and deflection gauges, from the robot's size [m].

    Parameters
    ----------
    size : float
        The robot's size [m].
    """

    def __init__(self, size: float) -> None:
        self.core = 0.006 * size
        self.sleeve = 0.014 * size
        self.radius = 0.05 * size
        self.thickness = 0.003 * size
        self.link_needle = [0.75 * self.radius, 3.0 * self.thickness, 0.22 * self.radius]
        self.motor_needle = [1.0 * self.radius, 4.0 * self.thickness, 0.1 * self.radius]


def gauge_offsets(shapes, model: pin.Model, axes, size: float) -> list[float]:
    """Distance along each joint axis at which its gauge clears the joint's own geometry [m].

    Parameters
    ----------
    shapes : list of Shape
        The drawn geometry.
    model : pinocchio.Model
        The robot's model.
    axes : list of numpy.ndarray, each shape (3,)
        Unit axis of every joint in its own frame [-].
    size : float
        The robot's size [m].
    """
    offsets = []
    for j in range(1, model.njoints):
        axis = axes[j - 1]
        reach = [0.0]
        for shape in shapes:
            if shape.joint == j:
                reach.append(float(np.max(shape.corners @ axis)))
            elif shape.joint == model.parents[j]:
                inverse = model.jointPlacements[j].inverse().homogeneous
                reach.append(float(np.max(transform_points(inverse, shape.corners) @ axis)))
        offsets.append(min(max(reach) + 0.02 * size, 0.6 * size))
    return offsets


def gauge_frame(model: pin.Model, joint: int, axis: np.ndarray, offset: float) -> np.ndarray:
    """Gauge frame in the joint frame: y along the axis, x towards the link's centre of mass.

    Parameters
    ----------
    model : pinocchio.Model
        The robot's model.
    joint : int
        Pinocchio joint index [index].
    axis : numpy.ndarray, shape (3,)
        Unit joint axis in the joint frame [-].
    offset : float
        Distance of the gauge along the axis [m].
    """
    lever = np.asarray(model.inertias[joint].lever)
    pointer = np.zeros(3)
    candidates = [
        lever,
        *child_offsets(model, joint),
        np.array([1.0, 0, 0]),
        np.array([0, 1.0, 0]),
    ]
    for candidate in candidates:
        perpendicular = candidate - (candidate @ axis) * axis
        if np.linalg.norm(perpendicular) > 1e-6:
            pointer = perpendicular / np.linalg.norm(perpendicular)
            break
    frame = np.eye(4)
    frame[:3, 0] = pointer
    frame[:3, 1] = axis
    frame[:3, 2] = np.cross(pointer, axis)
    frame[:3, 3] = offset * axis
    return frame


def draw_gauges(root, frames: dict, names: dict, materials, gauge: Gauge) -> None:
    """Velocity bar and motor needle on both bodies, dial and link needle on the true one.

    Parameters
    ----------
    root : meshcat.Visualizer
        The scene's root node.
    frames : dict of int to numpy.ndarray
        Pinocchio joint index -> gauge frame (4, 4) in the joint frame [m].
    names : dict of int to str
        Pinocchio joint index -> node name of the joint.
    materials : Materials
        The materials of the two bodies.
    gauge : Gauge
        The gauges' sizes.
    """
    import meshcat.geometry as mg

    for j, frame in frames.items():
        for body, true in (("robot", True), ("ghost", False)):
            node = root[body][names[j]]["gauge"]
            node.set_transform(frame)
            bar = node["velocity"]["shape"]
            radius = gauge.core if true else gauge.sleeve
            bar.set_object(mg.Cylinder(1.0, radius), materials.solid if true else materials.ghost)
            bar.set_transform(translation([0.0, 0.5, 0.0]))  # from 0 to 1 along y
            needle = node["motor"]["needle"]
            needle.set_object(
                mg.Box(gauge.motor_needle), materials.motor if true else materials.ghost
            )
            needle.set_transform(translation([0.5 * gauge.motor_needle[0], 0.0, 0.0]))
        gauge_node = root["robot"][names[j]]["gauge"]
        gauge_node["dial"].set_object(mg.Cylinder(gauge.thickness, gauge.radius), materials.dial)
        gauge_node["link"].set_object(mg.Box(gauge.link_needle), materials.solid)
        gauge_node["link"].set_transform(translation([0.5 * gauge.link_needle[0], 0.0, 0.0]))


def _gauge_motion(state, k: int, prismatic: bool, velocity_scale: float, gain: float):
    """Bar lengths (F,) [m] and motor needle transforms (F, 4, 4) of the k-th joint.

    ``state`` is (link angles, link velocities, motor angles), each shape (F, n).
    """
    q, v, motor = state
    lengths = _bar_lengths(v[:, k] * velocity_scale)
    return lengths, _needle_motion(gain * (motor[:, k] - q[:, k]), prismatic)


def _needle_motion(amount: np.ndarray, prismatic: bool) -> np.ndarray:
    """Transforms (F, 4, 4) turning a needle about the gauge's y axis, or sliding it along y."""
    motion = np.tile(np.eye(4), (len(amount), 1, 1))
    if prismatic:
        motion[:, 1, 3] = amount
    else:
        c, s = np.cos(amount), np.sin(amount)
        motion[:, 0, 0], motion[:, 0, 2], motion[:, 2, 0], motion[:, 2, 2] = c, s, -s, c
    return motion


def _bar_lengths(lengths: np.ndarray) -> np.ndarray:
    """Signed bar lengths, never exactly zero (a zero scale makes a singular transform)."""
    return np.where(np.abs(lengths) < 1e-6, np.where(lengths < 0, -1e-6, 1e-6), lengths)


# ---------------------------------------------------------------------------------- scales
def default_velocity_scale(q1_dot: np.ndarray, size: float) -> float:
    """Bar length per unit velocity [m per rad/s]: the fastest true joint gets a quarter of the
    robot's ``size`` [m], rounded to 1, 2 or 5 times a power of ten.

    Parameters
    ----------
    q1_dot : numpy.ndarray, shape (F, n)
        True link velocities along the replay [rad/s].
    size : float
        The robot's size [m].
    """
    fastest = float(np.max(np.abs(q1_dot))) if q1_dot.size else 0.0
    return _nice(0.25 * size / fastest) if fastest > 1e-9 else 0.1 * size


def default_deflection_gain(q1: np.ndarray, q2: np.ndarray) -> float:
    """Magnification of q2 - q1 that shows the largest deflection as about 30 degrees.

    Parameters
    ----------
    q1, q2 : numpy.ndarray, shape (F, n)
        Link and motor positions along the replay [rad].
    """
    largest = float(np.max(np.abs(q1 - q2)))
    return max(1.0, nice_floor(math.radians(30.0) / largest)) if largest else 1.0


def _nice(value: float) -> float:
    """The number of the form 1, 2 or 5 times a power of ten nearest to ``value`` (in log)."""
    exponent = math.floor(math.log10(value))
    candidates = [m * 10.0**e for e in (exponent, exponent + 1) for m in (1.0, 2.0, 5.0)]
    return min(candidates, key=lambda c: abs(math.log(c / value)))


def nice_floor(value: float) -> float:
    """The largest of 1, 2, 5 times a power of ten that is at most ``value``.

    Parameters
    ----------
    value : float
        A positive number, in any unit [any].
    """
    exponent = math.floor(math.log10(value))
    for mantissa in (5.0, 2.0, 1.0):
        if mantissa * 10.0**exponent <= value * (1 + 1e-12):
            return mantissa * 10.0**exponent
    return 10.0**exponent
