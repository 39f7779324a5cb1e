"""The ``flexobs replay`` subcommand, and the replay options of the example commands.

``flexobs replay RESULT_FILE`` serves the replay from meshcat's server on localhost, prints its
URL and then blocks until Ctrl-C, which stops the server (exit code 0); no browser is opened.
With ``--html FILE`` it writes one self-contained page instead and returns at once; ``--serve``
with ``--html`` does both. ``flexobs example1 --replay`` / ``example2 --replay`` do the same
after their runs, one server per run (``--html`` names one file per run when there are several).

:mod:`flexobs.cli` adds these to the ``flexobs`` command.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from ..errors import ResultFileError
from ..io.results import SimulationResult
from ..model import registry as models
from ..viewer import build_scene, default_robot, terminate_as_interrupt, wait_for_servers

__all__ = ["add_replay_parser", "add_replay_options", "run_replay", "replay_results"]


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def _add_output_options(parser) -> None:
    parser.add_argument(
        "--html",
        metavar="FILE",
        help="write the replay as one self-contained HTML page that opens offline",
    )
    parser.add_argument(
        "--speed",
        type=_positive,
        default=1.0,
        help="playback speed: 1 is real time (default), 0.1 ten times slower",
    )
    parser.add_argument(
        "--fps",
        type=_positive,
        default=30.0,
        help="animation frames per second of playback (default 30)",
    )
    parser.add_argument(
        "--error-gain",
        type=_positive,
        default=1.0,
        help="draw the estimate with its errors magnified by this factor (default 1: the "
        "estimate itself); the legend states it",
    )
    parser.add_argument(
        "--geometry",
        choices=("visual", "collision"),
        default="visual",
        help="draw the URDF's visual geometry (default) or its collision geometry, whose "
        "meshes are usually smaller",
    )


def add_replay_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--replay``, ``--html``, ``--speed``, ``--fps``, ``--error-gain``, ``--geometry``.

    Its handler then calls :func:`replay_results` with its results when ``args.replay`` or
    ``args.html`` is set.
    """
    group = parser.add_argument_group("replay in meshcat")
    group.add_argument(
        "--replay",
        action="store_true",
        help="after the runs, serve their replays (true robot and estimate) from meshcat's "
        "server on localhost, print the URLs and wait until Ctrl-C",
    )
    _add_output_options(group)


def add_replay_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``replay`` subcommand."""
    parser = subparsers.add_parser(
        "replay",
        help="replay a saved result in meshcat: true robot, estimate, velocities, deflections",
        description="Replay a saved simulation result in meshcat: the true robot solid, the "
        "observer's estimate as a translucent ghost, true and estimated joint velocities as "
        "bars on the joint axes, and the elastic deflection q2 - q1 on a gauge at every joint. "
        "Without --html the replay is served from meshcat's server on localhost: the URL is "
        "printed and the command waits until Ctrl-C. No browser is opened.",
    )
    parser.add_argument("result_file", metavar="RESULT_FILE", help="a result file (.npz)")
    parser.add_argument(
        "--robot",
        metavar="NAME_OR_URDF",
        help="the robot the result was computed for: a bundled model, an example-robot-data "
        "robot or a URDF file (default: the robot named in the result)",
    )
    parser.add_argument(
        "--stiffness", type=float, help="joint stiffness for every joint [N·m/rad], with --robot"
    )
    parser.add_argument(
        "--rotor-inertia", type=float, help="rotor inertia for every joint [kg·m²], with --robot"
    )
    _add_output_options(parser)
    parser.add_argument(
        "--serve",
        dest="replay",
        action="store_true",
        help="serve the replay on localhost even when --html is given",
    )
    parser.set_defaults(handler=run_replay)
    return parser


def run_replay(args: argparse.Namespace) -> int:
    """Handler of ``flexobs replay``."""
    result = SimulationResult.load(args.result_file)
    name = args.robot or result.robot_name
    if args.robot is None and name not in (*models.BUNDLED_MODELS, *models.EXAMPLE_ROBOTS):
        raise ResultFileError(
            f"result file {args.result_file!r} was computed for robot {name!r}, which flexobs "
            "does not know by name; give its URDF with --robot"
        )
    robot = models.load(name, args.stiffness, args.rotor_inertia)
    return replay_results(args, [result], [robot], serve=args.replay or args.html is None)


def replay_results(args: argparse.Namespace, results, robots=None, *, serve=None) -> int:
    """Write and/or serve the replays that ``args`` asks for, one per result.

    Parameters
    ----------
    args : argparse.Namespace
        With ``html``, ``speed``, ``fps``, ``error_gain``, ``geometry`` and ``replay`` from
        :func:`add_replay_options`.
    results : sequence of SimulationResult
    robots : sequence of ElasticRobot, optional
        Default: the bundled model each result names.
    serve : bool, optional
        Default ``args.replay``. Serving blocks until Ctrl-C.

    Every scene is built (and so every input checked) before anything is written or served.
    Returns the exit code, 0.
    """
    results = list(results)
    if robots is None:
        robots = [default_robot(result) for result in results]
    if serve is None:
        serve = bool(getattr(args, "replay", False))
    html = getattr(args, "html", None)
    if not results or (not serve and html is None):
        return 0
    scenes = [
        build_scene(
            result,
            robot,
            speed=args.speed,
            fps=args.fps,
            error_gain=args.error_gain,
            geometry=args.geometry,
        )
        for result, robot in zip(results, robots, strict=True)
    ]
    if html is not None:
        for scene, path in zip(scenes, _html_paths(Path(html), results), strict=True):
            written = scene.write_html(path)
            print(
                f"wrote {written} ({written.stat().st_size / 1e6:.1f} MB): {scene.n_frames} "
                f"frames, {scene.playback_duration:.3g} s at speed {scene.speed:g}",
                flush=True,
            )
    if serve:
        with terminate_as_interrupt():
            try:
                for index, scene in enumerate(scenes):
                    url = scene.serve(quiet=True)
                    run = f" ({_run_label(results[index], index)})" if len(scenes) > 1 else ""
                    print(f"meshcat replay of {scene.robot_name!r}{run}: {url}", flush=True)
                print("serving until Ctrl-C", flush=True)
                wait_for_servers(scenes)
            except KeyboardInterrupt:
                pass  # Ctrl-C is how a served replay ends
            finally:
                for scene in scenes:
                    scene.close()
    return 0


def _html_paths(path: Path, results) -> list[Path]:
    """``path`` for one result; ``<stem>_<run><suffix>`` for several."""
    if len(results) == 1:
        return [path]
    suffix = path.suffix or ".html"
    return [
        path.with_name(f"{path.stem}_{_run_label(r, i)}{suffix}") for i, r in enumerate(results)
    ]


def _run_label(result, index: int) -> str:
    settings = result.settings or {}
    if "case" in settings:
        return f"case{settings['case']}"
    if "p1" in settings:
        return f"p1-{settings['p1']:g}"
    return f"run{index + 1}"
