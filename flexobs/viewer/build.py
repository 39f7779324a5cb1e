"""Making a replay: :func:`build_scene` builds a :class:`ReplayScene` from a result, and
:func:`replay` builds it, writes its page and serves it in one call."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ReplayError, ResultFileError
from ..io.results import SimulationResult
from ..model import registry as models
from ..model.robot import ElasticRobot
from .bodies import _animate_body, _draw_bodies, _node_name, _pose_body
from .gauges import (
    _default_deflection_gain,
    _default_velocity_scale,
    _draw_gauges,
    _Gauge,
    _gauge_frame,
    _gauge_offsets,
)
from .geometry import _fallback_shapes, _load_shapes
from .kinematics import _joint_axes, _joint_poses
from .legend import _add_legend
from .materials import GHOST_COLOR, MOTOR_COLOR, TRUE_COLOR, _Materials
from .scene import ReplayScene
from .stage import _ROOT, _bounding_box, _set_stage
from .trajectory import _finite_samples, _frame_numbers, _Trajectory
from .validation import _check_options, _check_result
from .windows import _import_meshcat, _RecordingWindow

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
        The result, or a result file written by :meth:`SimulationResult.save`.
    robot : ElasticRobot, optional
        The robot simulated; by default the bundled model named by ``result.robot_name``.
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
        With ``html_path`` and ``url`` set as applicable; call :meth:`ReplayScene.close` (or
        use it as a context manager) to stop a server.

    Raises
    ------
    ResultFileError
        If the result file is missing or corrupt, or the result belongs to another robot.
    MeshNotFoundError, URDFError
        If the robot's geometry cannot be loaded.
    ReplayError
        If an option is out of range.
    ReplayOutputError
        If the page cannot be written or the server cannot be started.

    Nothing is written and no server is started unless the whole scene could be built.
    """
    if not isinstance(result, SimulationResult):
        result = SimulationResult.load(result)
    if robot is None:
        robot = default_robot(result)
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
    """The bundled model a result names (``elastic_pendulum`` or ``puma560``).

    Raises
    ------
    ResultFileError
        If the result names another robot.
    """
    if result.robot_name in models.BUNDLED_MODELS:
        return models.load(result.robot_name)
    raise ResultFileError(
        f"the result was computed for robot {result.robot_name!r}, which is not a bundled model "
        f"({', '.join(models.BUNDLED_MODELS)}); pass the robot it was computed for"
    )


def build_scene(
    result: SimulationResult,
    robot: ElasticRobot,
    *,
    speed: float = 1.0,
    fps: float = 30.0,
    geometry: str = "visual",
    package_dirs=(),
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
    robot : ElasticRobot
        The robot simulated; its ``fingerprint()`` must be the result's.
    speed : float
        Playback speed: 1 plays in real time, 0.1 ten times slower.
    fps : float
        Animation frames per second of playback [1/s]; the result is interpolated at those
        instants.
    geometry : {"visual", "collision"}
        Which URDF geometry to draw; collision meshes are usually much smaller.
    package_dirs : sequence of path
        Extra folders to resolve ``package://`` mesh paths in; the URDF's own folders and
        example-robot-data are always searched.
    true_color, ghost_color, motor_color : int
        Colours 0xRRGGBB of the true robot, the estimate and the true motor needles.
    ghost_opacity : float
        Opacity of the ghost, in (0, 1).
    velocity_scale : float, optional
        Bar length per unit velocity [m per rad/s]; by default the fastest true joint gets a
        bar of a quarter of the robot's size.
    deflection_gain : float, optional
        Magnification of q2 - q1 on the gauges; by default the largest deflection shows as
        about 30 degrees.
    error_gain : float
        Draw the estimate with its errors magnified: the ghost at q1 + error_gain (x̂1 + qd - q1),
        its velocity bars and motor needles likewise. 1 (the default) draws the estimate
        itself; the legend states any other value.
    time : float, optional
        Time of the pose shown before the animation plays [s]; default the first sample.
    autoplay : bool
        Start the animation when the page opens.
    loop : bool
        Repeat the animation; if False it stops at the end.
    legend : bool
        Show the legend.
    max_frames : int
        Refuse animations with more frames than this.

    Raises
    ------
    ResultFileError
        If the result was computed for another robot or holds no finite samples.
    MeshNotFoundError, URDFError
        If the robot's geometry cannot be loaded.
    ReplayError
        If an option is out of range.
    """
    _check_options(
        speed=speed, fps=fps, opacity=ghost_opacity, geometry=geometry,
        velocity_scale=velocity_scale, deflection_gain=deflection_gain, error_gain=error_gain,
        colors=(true_color, ghost_color),
    )  # fmt: skip
    _check_result(result, robot)
    samples = _finite_samples(result)
    start, end = float(result.t[0]), float(result.t[samples - 1])
    shown = start if time is None else float(time)
    if not start <= shown <= end:
        raise ReplayError(f"time={time!r} is outside the result's time span [{start:g}, {end:g}] s")
    frames = _frame_numbers(end - start, speed, fps)
    if frames.size > max_frames:
        raise ReplayError(
            f"the replay would have {frames.size} frames, more than max_frames={max_frames}; "
            "lower fps or raise speed"
        )
    track = _Trajectory(result, samples, start + frames * speed / fps, error_gain)
    still = _Trajectory(result, samples, np.array([shown]), error_gain)

    meshcat = _import_meshcat()
    from meshcat.animation import Animation

    model = robot.model
    data = model.createData()
    joints = range(1, model.njoints)
    shapes = _load_shapes(robot, geometry, package_dirs)
    axes, prismatic = _joint_axes(model, data)
    drawn = {shape.joint for shape in shapes}
    shapes += _fallback_shapes(model, data, [j for j in joints if j not in drawn])
    # joint frames in the world at every frame, true (False) and estimated (True)
    poses = {
        estimate: _joint_poses(model, data, track.of(estimate)[0]) for estimate in (False, True)
    }
    lower, upper = _bounding_box(shapes, poses[False])
    size = max(float(np.max(upper - lower)), 0.1)
    if velocity_scale is None:
        velocity_scale = _default_velocity_scale(track.q1_dot, size)
    if deflection_gain is None:
        deflection_gain = _default_deflection_gain(track.q1, track.q2)

    window = _RecordingWindow()
    vis = meshcat.Visualizer(window=window)
    materials = _Materials(true_color, ghost_color, ghost_opacity, motor_color)
    names = {j: _node_name(model.names[j]) for j in joints}
    _draw_bodies(vis[_ROOT], shapes, names, materials)
    offsets = _gauge_offsets(shapes, model, axes, size)
    gauge_frames = {j: _gauge_frame(model, j, axes[j - 1], offsets[j - 1]) for j in joints}
    _draw_gauges(vis[_ROOT], gauge_frames, names, materials, _Gauge(size))

    animation = Animation(default_framerate=fps)
    for body, estimate in (("robot", False), ("ghost", True)):
        pose = _joint_poses(model, data, still.of(estimate)[0])
        _pose_body(
            vis[_ROOT][body], names, prismatic, still.of(estimate), pose,
            velocity_scale, deflection_gain,
        )  # fmt: skip
        if frames.size > 1:
            _animate_body(
                animation, vis[_ROOT][body], names, prismatic, track.of(estimate),
                poses[estimate], frames, fps, velocity_scale, deflection_gain,
            )  # fmt: skip

    _set_stage(vis, lower, upper, poses[False], size)
    if legend:
        _add_legend(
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
