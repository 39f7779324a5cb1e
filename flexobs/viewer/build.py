"""Making a replay: :func:`build_scene` builds a :class:`.scene.ReplayScene` from a result,
and :func:`replay` builds it, writes its page and serves it in one call."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ReplayError, ResultFileError
from ..io.results import SimulationResult
from ..model import registry as models
from ..model.robot import ElasticRobot
from .drawing import (
    GHOST_COLOR,
    MOTOR_COLOR,
    TRUE_COLOR,
    Gauge,
    Materials,
    animate_body,
    default_deflection_gain,
    default_velocity_scale,
    draw_bodies,
    draw_gauges,
    gauge_frame,
    gauge_offsets,
    node_name,
    pose_body,
)
from .geometry import fallback_shapes, joint_axes, joint_poses, load_shapes
from .inputs import Trajectory, check_options, check_result, finite_samples, frame_numbers
from .meshes import DEFAULT_MAX_TRIANGLES
from .scene import RecordingWindow, ReplayScene, import_meshcat
from .stage import ROOT, add_legend, motion_points, set_stage

__all__ = ["build_scene", "default_robot", "replay"]


def replay(
    result: SimulationResult | str | Path,
    robot: ElasticRobot | None = None,
    *,
    html: str | Path | None = None,
    serve: bool | None = None,
    quiet: bool = False,
    **options,
) -> ReplayScene:
    """Replay a simulation: write a static HTML page, serve it live on localhost, or both.

    Parameters
    ----------
    result : SimulationResult, str or pathlib.Path
        The result, or a result file written by :meth:`flexobs.SimulationResult.save`.
    robot : ElasticRobot, optional
        The robot simulated; by default it is rebuilt from the result's description
        (:func:`default_robot`).
    html : str or pathlib.Path, optional
        Write the self-contained page there.
    serve : bool, optional
        Start meshcat's server on localhost and load the scene (the URL is printed, no browser
        is opened). Default: only when no ``html`` is given.
    quiet : bool
        Print nothing.
    **options
        Passed to :func:`build_scene` (``speed``, ``fps``, colours, scales, ...).

    Returns
    -------
    ReplayScene
        With ``html_path`` and ``url`` set as applicable; call :meth:`flexobs.ReplayScene.close` (or
        use it as a context manager) to stop a server.

    Raises
    ------
    ResultFileError
        If the result file is missing or corrupt, or the result belongs to another robot.
    MeshNotFoundError, URDFError
        If the robot's geometry cannot be loaded.
    ModelError
        If no robot is given and the result's robot cannot be rebuilt (:func:`default_robot`).
    ReplayError
        If an option is out of range.
    ReplayOutputError
        If the page cannot be written or the server cannot be started.

    Nothing is written and no server is started unless the whole scene could be built.
    """
    if not isinstance(result, SimulationResult):
        result = SimulationResult.load(result)
    scene = build_scene(result, robot, **options)
    if html is not None:
        path = scene.write_html(html)
        if not quiet:
            size = path.stat().st_size / 1e6
            print(f"wrote {path} ({size:.1f} MB, {scene.n_frames} frames)", flush=True)
    if serve is None:
        serve = html is None
    if serve:
        scene.serve(quiet=quiet)
    return scene


def default_robot(result: SimulationResult) -> ElasticRobot:
    """The robot a result was computed for, rebuilt from its description ``result.robot``.

    The description names the robot's source (bundled model, example-robot-data robot or URDF
    file) with its stiffness K and rotor inertias B3; see
    :func:`flexobs.model.registry.robot_from_description`.

    Parameters
    ----------
    result : SimulationResult
        The simulation.

    Raises
    ------
    ResultFileError
        If ``result`` is not a SimulationResult.
    ModelError
        If the robot cannot be rebuilt (built from a model in memory, a URDF file that is gone,
        a name flexobs does not know); the message says what to pass instead.
    """
    if not isinstance(result, SimulationResult):
        raise ResultFileError(f"expected a SimulationResult, got {type(result).__name__}")
    return models.robot_from_description(result.robot)


def build_scene(
    result: SimulationResult,
    robot: ElasticRobot | None = None,
    *,
    speed: float = 1.0,
    fps: float = 30.0,
    geometry: str = "visual",
    package_dirs=(),
    max_triangles: int | None = DEFAULT_MAX_TRIANGLES,
    true_color: int = TRUE_COLOR,
    ghost_color: int = GHOST_COLOR,
    ghost_opacity: float = 0.4,
    motor_color: int = MOTOR_COLOR,
    velocity_scale: float | None = None,
    deflection_gain: float | None = None,
    error_gain: float = 1.0,
    time: float | None = None,
    autoplay: bool = True,
    loop: bool = True,
    legend: bool = True,
    max_frames: int = 20000,
) -> ReplayScene:
    """Build the replay scene of ``result`` on ``robot``; nothing is shown or written yet.

    Parameters
    ----------
    result : SimulationResult
        The simulation, on ``robot``.
    robot : ElasticRobot, optional
        The robot simulated; its ``fingerprint()`` must be the result's. By default it is
        rebuilt from the result's description (:func:`default_robot`).
    speed : float
        Playback speed: 1 plays in real time, 0.1 ten times slower [-].
    fps : float
        Animation frames per second of playback [1/s]; the result is interpolated at those
        instants.
    geometry : {"visual", "collision"}
        Which URDF geometry to draw; collision meshes are usually much smaller.
    package_dirs : sequence of path
        Extra folders to resolve ``package://`` mesh paths in; the URDF's own folders and
        example-robot-data are always searched.
    max_triangles : int or None
        Triangles kept per mesh: a mesh with more is simplified (quadric edge collapse), which
        keeps the page of a mesh robot small; None draws every triangle. Default 3000
        [count].
    true_color, ghost_color, motor_color : int
        Colours of the true robot, the estimate and the true motor needles [0xRRGGBB].
    ghost_opacity : float
        Opacity of the ghost, in (0, 1) [-].
    velocity_scale : float, optional
        Bar length per unit velocity [m per rad/s]; by default the fastest true joint gets a
        bar of a quarter of the robot's size.
    deflection_gain : float, optional
        Magnification of q2 - q1 on the gauges [-]; by default the largest deflection shows as
        about 30 degrees.
    error_gain : float
        Draw the estimate with its errors magnified: the ghost at q1 + error_gain (x̂1 + qd - q1),
        its velocity bars and motor needles likewise. 1 (the default) draws the estimate
        itself; the legend states any other value [-].
    time : float, optional
        Time of the pose shown before the animation plays [s]; default the first sample.
    autoplay : bool
        Start the animation when the page opens.
    loop : bool
        Repeat the animation; if False it stops at the end.
    legend : bool
        Show the legend.
    max_frames : int
        Refuse animations with more frames than this [count].

    Raises
    ------
    ResultFileError
        If the result was computed for another robot or holds no finite samples.
    ModelError
        If no robot is given and the result's robot cannot be rebuilt (:func:`default_robot`).
    MeshNotFoundError, URDFError
        If the robot's geometry cannot be loaded.
    ReplayError
        If an option is out of range.
    """
    check_options(
        speed=speed, fps=fps, opacity=ghost_opacity, geometry=geometry,
        velocity_scale=velocity_scale, deflection_gain=deflection_gain, error_gain=error_gain,
        colors=(true_color, ghost_color), max_triangles=max_triangles,
    )  # fmt: skip
    if robot is None:
        robot = default_robot(result)
    check_result(result, robot)
    samples = finite_samples(result)
    start, end = float(result.t[0]), float(result.t[samples - 1])
    shown = start if time is None else float(time)
    if not start <= shown <= end:
        raise ReplayError(f"time={time!r} is outside the result's time span [{start:g}, {end:g}] s")
    frames = frame_numbers(end - start, speed, fps)
    if frames.size > max_frames:
        raise ReplayError(
            f"the replay would have {frames.size} frames, more than max_frames={max_frames}; "
            "lower fps or raise speed"
        )
    track = Trajectory(result, samples, start + frames * speed / fps, error_gain)
    still = Trajectory(result, samples, np.array([shown]), error_gain)

    meshcat = import_meshcat()
    from meshcat.animation import Animation

    model = robot.model
    data = model.createData()
    joints = range(1, model.njoints)
    shapes = load_shapes(robot, geometry, package_dirs, max_triangles)
    axes, prismatic = joint_axes(model, data)
    drawn = {shape.joint for shape in shapes}
    shapes += fallback_shapes(model, data, [j for j in joints if j not in drawn])
    # joint frames in the world at every frame, true (False) and estimated (True)
    poses = {
        estimate: joint_poses(model, data, track.of(estimate)[0]) for estimate in (False, True)
    }
    points = motion_points(shapes, poses[False])
    lower, upper = points.min(axis=0), points.max(axis=0)
    size = max(float(np.max(upper - lower)), 0.1)
    if velocity_scale is None:
        velocity_scale = default_velocity_scale(track.q1_dot, size)
    if deflection_gain is None:
        deflection_gain = default_deflection_gain(track.q1, track.q2)

    window = RecordingWindow()
    vis = meshcat.Visualizer(window=window)
    materials = Materials(true_color, ghost_color, ghost_opacity, motor_color)
    names = {j: node_name(model.names[j]) for j in joints}
    draw_bodies(vis[ROOT], shapes, names, materials)
    offsets = gauge_offsets(shapes, model, axes, size)
    gauge_frames = {j: gauge_frame(model, j, axes[j - 1], offsets[j - 1]) for j in joints}
    draw_gauges(vis[ROOT], gauge_frames, names, materials, Gauge(size))

    animation = Animation(default_framerate=fps)
    for body, estimate in (("robot", False), ("ghost", True)):
        pose = joint_poses(model, data, still.of(estimate)[0])
        pose_body(
            vis[ROOT][body], names, prismatic, still.of(estimate), pose,
            velocity_scale, deflection_gain,
        )  # fmt: skip
        if frames.size > 1:
            animate_body(
                animation, vis[ROOT][body], names, prismatic, track.of(estimate),
                poses[estimate], frames, fps, velocity_scale, deflection_gain,
            )  # fmt: skip

    set_stage(vis, points, poses[False], size)
    if legend:
        add_legend(
            vis, robot.name, (start, end), speed, velocity_scale, deflection_gain, error_gain,
            (true_color, ghost_color, motor_color), any(prismatic),
        )  # fmt: skip
    if frames.size > 1:
        vis.set_animation(animation, play=autoplay, repetitions=1_000_000 if loop else 1)

    return ReplayScene(
        window.commands,
        robot_name=robot.name,
        time_span=(start, end),
        speed=float(speed),
        fps=float(fps),
        n_frames=int(frames.size),
        velocity_scale=float(velocity_scale),
        deflection_gain=float(deflection_gain),
    )
