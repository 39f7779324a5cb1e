"""``flexobs certify --robot ROBOT [--k1 K1 ...]``: what Theorem 1 guarantees, in numbers.

Prints the robot's bounds (3) and (4) (B1m, B1M, C1M, exact or estimated) and a table with one
row per k1: β0, the smallest k1 for which any region exists, the certified radius of each
certificate (the paper's bound (21), the sharp one from the same V0: see
:mod:`flexobs.theory.certificate`), the guaranteed rate γ3 / (2 γ2) and whether each holds.
``--json PATH`` also writes every field of every certificate.

α1 defaults to the peak link speed of the reference plus 20 %: the paper's reference for the
bundled robots (Example 1: qd = tanh(t/2); Example 2: on joints 2 and 3), and the default of
``flexobs simulate`` (a sigmoid of 0.5 rad on every revolute joint) for any other robot, over
``--t-final`` seconds.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..errors import ArgumentError
from .options import (
    add_robot_options,
    check_output_file,
    non_negative_integer,
    positive_integer,
    positive_number,
    robot_from_options,
)

__all__ = ["add_certify_parser", "run_certify", "certify_table"]

#: Reference amplitude per joint of the bundled robots (the paper's examples).
_EXAMPLE_AMPLITUDES = {"elastic_pendulum": [1.0], "puma560": [0.0, 1.0, 1.0, 0.0, 0.0, 0.0]}


def add_certify_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``certify`` subcommand.

    Parameters
    ----------
    subparsers : argparse._SubParsersAction
        The ``flexobs`` command's subparsers.

    Returns
    -------
    argparse.ArgumentParser
    """
    parser = subparsers.add_parser(
        "certify",
        help="what Theorem 1 guarantees for a robot and gains: bounds, certified radius, rate",
        description="Compute the robot's bounds (3)-(4) over its joint range and, for each k1, "
        "the region of attraction and exponential rate that Theorem 1 certifies, by the "
        "paper's bound (21) and by a sharper condition from the same Lyapunov function.",
    )
    add_robot_options(parser, positional=False)
    gains = parser.add_argument_group("observer gains (one of)")
    gains.add_argument(
        "--gains",
        metavar="PRESET|FILE.toml",
        help="a preset (paper, example1, example2-case1, ...) or a gains TOML file; default: "
        "example1 for elastic_pendulum, example2-case1 for puma560, paper otherwise",
    )
    gains.add_argument(
        "--case",
        type=positive_integer,
        choices=(1, 2, 3),
        help="the gains of Example 2, case 1, 2 or 3",
    )
    gains.add_argument(
        "--p1", type=positive_number, metavar="P1", help="the gains of Example 1 with P1 = H21 = P1"
    )
    parser.add_argument(
        "--k1",
        type=positive_number,
        nargs="+",
        metavar="K1",
        help="values of k1 to certify [1/s], one row each (default: the gains' own)",
    )
    parser.add_argument("--k2", type=positive_number, metavar="K2", help="replaces k2 [1/s]")
    parser.add_argument(
        "--alpha1",
        type=positive_number,
        metavar="A",
        help="bound on the link speed ‖q1'‖ [rad/s] (default: the reference's peak + 20 %%)",
    )
    parser.add_argument(
        "--beta0",
        type=positive_number,
        metavar="B",
        help="decrease margin β0 [kg·m²/s] (default: min(½ k1 B1m, ½ λm(Q1), ½ λm(Q2), k2 λm(P4)))",
    )
    parser.add_argument(
        "--bound",
        choices=("paper", "sharp", "both"),
        default="both",
        help="which certificate (default: both)",
    )
    parser.add_argument(
        "--t-final",
        type=positive_number,
        default=10.0,
        metavar="S",
        help="span over which the reference's peak speed is taken [s] (default 10)",
    )
    parser.add_argument(
        "--samples",
        type=positive_integer,
        default=2000,
        metavar="N",
        help="configurations sampled for the bounds (default 2000)",
    )
    parser.add_argument(
        "--seed", type=non_negative_integer, default=0, metavar="N", help="sampling seed"
    )
    parser.add_argument("--json", metavar="PATH", help="also write every certificate as JSON")
    parser.set_defaults(handler=run_certify)
    return parser


def _gains(args: argparse.Namespace, robot):
    from ..estimators.catalogue import GAIN_PRESETS, default_gains_name, gains_preset
    from ..estimators.gains import ObserverGains

    given = [name for name in ("gains", "case", "p1") if getattr(args, name) is not None]
    if len(given) > 1:
        raise ArgumentError(
            f"give one of --gains, --case and --p1, not {' and '.join('--' + g for g in given)}"
        )
    if args.case is not None:
        return ObserverGains.example2(args.case), f"example2-case{args.case}"
    if args.p1 is not None:
        return ObserverGains.example1(args.p1), f"example1 (P1 = {args.p1:g})"
    name = args.gains or default_gains_name(robot)
    if name in GAIN_PRESETS:
        return gains_preset(name), name
    from .simulate import read_gains_file

    return read_gains_file(name), name


def _reference(robot):
    from ..model.reference import SigmoidReference
    from .simulate import DEFAULT_AMPLITUDE

    if robot.source.get("kind") == "bundled" and robot.source.get("name") in _EXAMPLE_AMPLITUDES:
        return SigmoidReference(_EXAMPLE_AMPLITUDES[robot.source["name"]])
    revolute = np.array([kind == "revolute" for kind in robot.joint_types], dtype=float)
    return SigmoidReference(DEFAULT_AMPLITUDE * revolute)


def _number(value: float) -> str:
    return "inf" if math.isinf(value) else f"{value:.4g}"


def certify_table(rows: list[dict], bounds_names: list[str]) -> str:
    """The table printed by ``flexobs certify``.

    Parameters
    ----------
    rows : list of dict
        One per k1: ``{"k1": float, "paper": Certificate, "sharp": Certificate}`` (the
        certificates asked for).
    bounds_names : list of str
        The certificates in the table, from ``"paper"``, ``"sharp"``.

    Returns
    -------
    str
    """
    header = ["k1 [1/s]", "beta0"]
    for name in bounds_names:
        header += [f"k1_any {name}", f"radius {name}"]
    header += ["rate [1/s]"] + [f"holds {name}" for name in bounds_names]
    lines = [header]
    for row in rows:
        first = row[bounds_names[0]]
        cells = [f"{row['k1']:g}", f"{first.beta0:.4g}"]
        for name in bounds_names:
            cells += [_number(row[name].k1_any_region), _number(row[name].radius)]
        cells += [f"{first.rate:.4g}"] + [str(row[name].holds) for name in bounds_names]
        lines.append(cells)
    widths = [max(len(line[i]) for line in lines) for i in range(len(header))]
    return "\n".join(
        "  ".join(cell.rjust(width) for cell, width in zip(line, widths, strict=True))
        for line in lines
    )


def run_certify(args: argparse.Namespace) -> int:
    """Handler of ``flexobs certify``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line.

    Returns
    -------
    int
        The exit code, 0.
    """
    from ..theory import certify, robot_bounds

    if args.robot is None:
        raise ArgumentError("--robot ROBOT is needed: a robot name or a URDF file")
    json_path = None if args.json is None else check_output_file(args.json, "--json")
    robot = robot_from_options(args, args.robot)
    gains, gains_name = _gains(args, robot)
    if args.k2 is not None:
        gains = replace(gains, k2=args.k2)
    bounds = robot_bounds(robot, samples=args.samples, seed=args.seed)
    names = ["paper", "sharp"] if args.bound == "both" else [args.bound]
    reference = None if args.alpha1 is not None else _reference(robot)
    rows = []
    for k1 in args.k1 or [float(gains.k1)]:
        row = {"k1": float(k1)}
        for name in names:
            row[name] = certify(
                robot, gains, args.alpha1, args.beta0, bound=name, reference=reference,
                t_final=args.t_final, bounds=bounds, k1=k1,
            )  # fmt: skip
        rows.append(row)
    first = rows[0][names[0]]
    how = "exact" if bounds.exact else (
        f"estimated from {bounds.samples} configurations, widened by "
        f"{bounds.safety_margin:.0%}"
    )  # fmt: skip
    print(
        f"robot {robot.name!r}: B1m = {bounds.B1m:.4g} kg·m², B1M = {bounds.B1M:.4g} kg·m², "
        f"C1M = {bounds.C1M:.4g} kg·m² ({how}; {bounds.seconds:.2g} s)"
    )
    print(f"gains {gains_name}; alpha1 = {first.alpha1:.4g} rad/s ({first.alpha1_source})")
    print(
        f"beta0: {first.beta0_source}; k1_any: the smallest k1 for which a region exists, with "
        "the row's beta0 held"
    )
    print(certify_table(rows, names))
    for row in rows:
        for name in names:
            if not row[name].holds:
                print(f"k1 = {row['k1']:g}, {name}: {row[name].explanation}")
    if json_path is not None:
        document = {
            "robot": robot.describe(),
            "bounds": bounds.describe(),
            "gains": gains.describe(),
            "gains_name": gains_name,
            "rows": [
                {"k1": row["k1"], **{name: row[name].describe() for name in names}} for row in rows
            ],
        }
        Path(json_path).write_text(json.dumps(document, indent=1) + "\n", encoding="utf-8")
        print(f"wrote {json_path}")
    return 0
