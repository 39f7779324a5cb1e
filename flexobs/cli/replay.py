"""The ``flexobs replay`` subcommand, and the replay options of the example commands.

``flexobs replay RESULT_FILE`` rebuilds the robot from the result's description (``--robot``,
``--stiffness``, ``--rotor-inertia`` and ``--elastic-params`` override it), serves the replay
from meshcat's server on localhost, prints its URL and then blocks until Ctrl-C, which stops
the server (exit code 0); no browser is opened. With ``--html FILE`` it writes one
self-contained page instead and returns at once; ``--serve`` with ``--html`` does both.
``flexobs example1 --replay`` / ``example2 --replay`` do the same after their runs, one server
per run (``--html`` names one file per run when there are several).

:mod:`flexobs.cli` adds these to the ``flexobs`` command.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..io.results import SimulationResult
from ..viewer import build_scene, terminate_as_interrupt, wait_for_servers
from .options import (
    add_robot_options,
    check_output_file,
    elastic_overrides,
    positive_number,
)

__all__ = ["add_replay_parser", "add_replay_options", "run_replay", "replay_results"]


def _add_output_options(parser) -> None:
    parser.add_argument(
        "--html",
        metavar="FILE",
        help="write the replay as one self-contained HTML page that opens offline",
    )
    parser.add_argument(
        "--speed",
        type=positive_number,
        default=1.0,
        help="playback speed: 1 is real time (default), 0.1 ten times slower",
    )
    parser.add_argument(
        "--fps",
        type=positive_number,
        default=30.0,
        help="animation frames per second of playback (default 30)",
    )
    parser.add_argument(
        "--error-gain",
        type=positive_number,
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

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The subcommand's parser.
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
    """Register the ``replay`` subcommand.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``flexobs`` command's subcommands.
    """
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
    add_robot_options(parser, positional=False)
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
    """Handler of ``flexobs replay``.

    The robot is rebuilt from the result's description, unless ``--robot`` names it. Its
    stiffness and rotor inertia come from ``--stiffness`` / ``--rotor-inertia``, else from
    ``--elastic-params``, else from the result (when the named robot has as many joints),
    else from the ``<stem>.elastic.toml`` beside its URDF.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.
    """
    if args.html is not None:
        check_output_file(args.html, "--html")
    result = SimulationResult.load(args.result_file)
    if args.robot is not None:
        robot = _robot_named(args, result)
    else:
        from ..model.registry import robot_from_description

        stiffness, rotor_inertia = _elastic_values(args)
        robot = robot_from_description(
            result.robot, stiffness=stiffness, rotor_inertia=rotor_inertia
        )
    return replay_results(args, [result], [robot], serve=args.replay or args.html is None)


def _elastic_values(args: argparse.Namespace, stored: dict | None = None) -> tuple:
    """(stiffness, rotor_inertia): the options, else ``--elastic-params``, else ``stored``."""
    from ..model.elastic_params import read_elastic_parameters

    stiffness, rotor_inertia = elastic_overrides(args)
    if args.elastic_params is not None:
        parameters = read_elastic_parameters(args.elastic_params)
        if stiffness is None and parameters.stiffness:
            stiffness = parameters.stiffness
        if rotor_inertia is None and parameters.rotor_inertia:
            rotor_inertia = parameters.rotor_inertia
    if stored is not None:
        stiffness = stored.get("stiffness") if stiffness is None else stiffness
        rotor_inertia = stored.get("rotor_inertia") if rotor_inertia is None else rotor_inertia
    return stiffness, rotor_inertia


def _robot_named(args: argparse.Namespace, result: SimulationResult):
    """The robot of ``--robot``, with the result's elastic values where none are given."""
    from ..errors import ShapeError
    from ..model.registry import load

    try:
        return load(args.robot, *_elastic_values(args, result.robot))
    except ShapeError:
        pass  # another number of joints: the result's values do not fit this robot
    return load(args.robot, *_elastic_values(args))


def replay_results(args: argparse.Namespace, results, robots=None, *, serve=None) -> int:
    """Write and/or serve the replays that ``args`` asks for, one per result.

    Parameters
    ----------
    args : argparse.Namespace
        With ``html``, ``speed``, ``fps``, ``error_gain``, ``geometry`` and ``replay`` from
        :func:`add_replay_options`.
    results : sequence of SimulationResult
    robots : sequence of ElasticRobot, optional
        Default: each result's robot, rebuilt from its description.
    serve : bool, optional
        Default ``args.replay``. Serving blocks until Ctrl-C.

    Every scene is built (and so every input checked) before anything is written or served.
    Returns the exit code, 0.
    """
    results = list(results)
    if robots is None:
        from ..model.registry import robot_from_description

        robots = [robot_from_description(result.robot) for result in results]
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
