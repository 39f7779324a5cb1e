"""Around the robot: background, floor, a camera that frames the whole motion, and the legend
(colours, scales and speed) as an image fixed to the camera."""

from __future__ import annotations

import io
import math

import numpy as np

from .drawing import color_word, nice_floor
from .geometry import Y_TO_Z, translation

__all__ = ["ROOT", "motion_points", "set_stage", "add_legend"]


ROOT = "flexobs"  # the meshcat node everything of a replay is drawn under
_FOV = 75.0  # meshcat's default camera, vertical field of view [deg]
_LEGEND_HEIGHT = 0.2  # height of the legend panel at unit depth before the camera
_LEGEND_TOP = _LEGEND_HEIGHT + 0.05  # its top edge above the view's bottom edge, same units


def motion_points(shapes, poses: np.ndarray) -> np.ndarray:
    """Points (P, 3) [m] in the world that the true robot reaches over the animation: its joint
    origins and the corners of its shapes' bounding boxes.

    Parameters
    ----------
    shapes : list of Shape
        The drawn geometry.
    poses : numpy.ndarray, shape (F, n, 4, 4)
        The joint frames at every frame [m]; at most 40 of them are sampled.
    """
    picks = np.unique(np.linspace(0, poses.shape[0] - 1, min(40, poses.shape[0])).astype(int))
    points = [poses[picks, :, :3, 3].reshape(-1, 3)]
    for shape in shapes:
        if shape.joint == 0:
            points.append(shape.corners)
            continue
        frames = poses[picks, shape.joint - 1]
        points.append(
            np.einsum("fij,cj->fci", frames[:, :3, :3], shape.corners).reshape(-1, 3)
            + np.repeat(frames[:, :3, 3], len(shape.corners), axis=0)
        )
    return np.vstack(points)


def set_stage(vis, points: np.ndarray, poses: np.ndarray, size: float) -> None:
    """Light background, a floor under the robot, and a camera that frames the motion.

    Parameters
    ----------
    vis : meshcat.Visualizer
        The scene's root.
    points : numpy.ndarray, shape (P, 3)
        The points of :func:`motion_points` [m].
    poses : numpy.ndarray, shape (F, n, 4, 4)
        The joint frames at every frame [m].
    size : float
        The robot's size [m].
    """
    import meshcat.geometry as mg

    vis["/Background"].set_property("top_color", [1.0, 1.0, 1.0])
    vis["/Background"].set_property("bottom_color", [0.82, 0.82, 0.82])
    vis["/Axes"].set_property("visible", False)
    vis["/Grid"].set_property("visible", False)

    lower, upper = points.min(axis=0), points.max(axis=0)
    center = 0.5 * (lower + upper)
    direction = _view_direction(poses)
    target, distance = _frame_points(points, direction)
    floor = vis[ROOT]["floor"]
    floor.set_object(mg.Cylinder(0.002 * size, 1.5 * size), mg.MeshLambertMaterial(color=0xE4E4E4))
    floor_height = min(0.0, float(lower[2])) - 0.01 * size
    floor.set_transform(translation([center[0], center[1], floor_height]) @ np.linalg.inv(Y_TO_Z))
    # meshcat's orbit controls turn about the world origin, so the robot is moved there
    vis[ROOT].set_transform(translation(-target))
    offset = distance * direction
    # meshcat's camera sits in a frame turned by +90 degrees about x (three.js is y-up)
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(offset[0]), float(offset[2]), float(-offset[1])]
    )


def _frame_points(points: np.ndarray, direction: np.ndarray):
    """Camera target (3,) [m] and distance [m] that show all ``points`` (P, 3) [m], the camera
    looking back along ``direction`` (3,), a unit vector.

    The points must fall inside the view, above the legend at its bottom, for a window at least
    1.2 times as wide as it is high; the camera is brought as close as that allows.
    """
    half = math.tan(math.radians(_FOV / 2))  # half the view's height at unit depth
    top, bottom, side = 0.92 * half, half - _LEGEND_TOP, 0.92 * 1.2 * half
    up = np.array([0.0, 0.0, 1.0]) - direction[2] * direction  # the camera keeps z up
    up /= np.linalg.norm(up)
    right = np.cross(up, direction)
    lower, upper = points.min(axis=0), points.max(axis=0)
    center = 0.5 * (lower + upper)
    corners = points - center
    radius = max(0.5 * float(np.linalg.norm(upper - lower)), 0.05)
    distance = 0.5 * radius / math.sin(math.radians(_FOV / 2))
    for _ in range(200):
        depth = distance - corners @ direction
        if np.all(depth > 0.05 * distance):
            vertical = corners @ up / depth
            horizontal = np.abs(corners @ right / depth)
            # moving camera and target by s along up moves every corner by about -s/distance
            shift = 0.5 * (vertical.max() + vertical.min()) - 0.5 * (top - bottom)
            if (
                vertical.max() - shift <= top
                and vertical.min() - shift >= -bottom
                and horizontal.max() <= side
            ):
                return center + shift * distance * up, distance
        distance *= 1.03
    return center, distance


def _view_direction(poses: np.ndarray) -> np.ndarray:
    """From the centre towards the camera: across the plane the joints move in, from above."""
    points = poses[:, :, :3, 3]
    motion = (points - points[:1]).reshape(-1, 3)
    normal = np.array([1.0, 0.0, 0.0])
    if np.linalg.norm(motion) > 1e-9:
        _, values, vectors = np.linalg.svd(motion, full_matrices=False)
        if values[0] > 1e-9 and values.size == 3:
            normal = vectors[2]
    horizontal = np.array([normal[0], normal[1], 0.0])
    if np.linalg.norm(horizontal) < 0.3:  # motion in a horizontal plane: look from the side
        horizontal = np.array([1.0, 0.0, 0.0])
    horizontal /= np.linalg.norm(horizontal)
    if horizontal @ np.array([1.0, 0.35, 0.0]) < 0:
        horizontal = -horizontal
    side = np.cross(np.array([0.0, 0.0, 1.0]), horizontal)
    direction = horizontal + 0.55 * side + 0.45 * np.array([0.0, 0.0, 1.0])
    return direction / np.linalg.norm(direction)


# ---------------------------------------------------------------------------------- the legend
def add_legend(
    vis, name, span, speed, velocity_scale, gain, error_gain, colors, has_prismatic
) -> None:
    """A legend panel fixed to the camera, at the bottom of the view.

    Parameters
    ----------
    vis : meshcat.Visualizer
    name : str
        The robot's name.
    span : tuple of float
        First and last time shown [s].
    speed : float
        Playback speed [-].
    velocity_scale : float
        Bar length per unit velocity [m per rad/s].
    gain, error_gain : float
        Magnification of the deflection q2 - q1, and of the estimation errors [-].
    colors : tuple of int
        Colours of the true robot, the estimate and the true motor needles [0xRRGGBB].
    has_prismatic : bool
        Whether some joint is prismatic (its velocities are in m/s).
    """
    import meshcat.geometry as mg

    true_word, ghost_word, motor_word = (color_word(c) for c in colors)
    reference = nice_floor(0.1 / velocity_scale) if velocity_scale else 1.0
    unit = "rad/s (m/s)" if has_prismatic else "rad/s"
    lines = [
        rf"{name}: solid {true_word} = true robot $q_1$, translucent {ghost_word} = "
        rf"estimate $\hat{{x}}_1 + q_d$"
        + ("" if error_gain == 1 else rf" with its errors magnified $\times${error_gain:g}"),
        rf"bars on the joint axes: velocity $\dot q_1$ ({true_word} core) and its estimate "
        rf"$\hat{{x}}_2 + \dot q_d$ ({ghost_word} sleeve); {reference * velocity_scale:.3g} m "
        rf"= {reference:g} {unit}",
        rf"gauges: motor $q_2$ ({motor_word}) and $\hat{{x}}_3$ ({ghost_word}) against the link; "
        rf"$q_2 - q_1$ magnified $\times${gain:g}",
        rf"t = {span[0]:g} to {span[1]:g} s at speed $\times${speed:g}; play, pause and the "
        "time slider are under Open Controls > Animations",
    ]
    png, aspect = _legend_png(lines)
    height = _LEGEND_HEIGHT
    width = height * aspect
    half_height = math.tan(math.radians(_FOV / 2))
    texture = mg.ImageTexture(mg.PngImage(png))
    # front faces only: the panel is a thin box seen from the camera
    material = mg.MeshBasicMaterial(map=texture, transparent=True, depthTest=False, side=0)
    node = vis["/Cameras/default/rotated/<object>/flexobs_legend"]
    node.set_object(mg.Box([width, height, 1e-4]), material)
    node.set_transform(translation([0.0, -half_height + 0.5 * height + 0.02, -1.0]))


def _legend_png(lines: list[str]) -> tuple[bytes, float]:
    """The legend as PNG bytes (black text on translucent white) and its width/height."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    width, height = 10.0, 0.32 * len(lines) + 0.16
    figure = Figure(figsize=(width, height), dpi=110)
    FigureCanvasAgg(figure)
    figure.patch.set_facecolor((1.0, 1.0, 1.0, 0.82))
    for i, line in enumerate(lines):
        figure.text(
            0.012,
            1.0 - (0.08 + 0.32 * i + 0.16) / height,
            line,
            fontsize=11,
            color="black",
            va="center",
            ha="left",
        )
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", facecolor=figure.get_facecolor())
    return buffer.getvalue(), width / height
