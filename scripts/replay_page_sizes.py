"""Size of the self-contained replay page of the example-robot-data arms, by triangle budget.

Simulates a short run of the UR5 and the Panda (a step on their first three joints), builds the
replay scene with every triangle of the visual meshes (``max_triangles=None``), with the default
budget and with a smaller one, and with the collision meshes, and prints each page's size.

    python scripts/replay_page_sizes.py [--duration 1.0] [--fps 10]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import flexobs
from flexobs.viewer import build_scene
from flexobs.viewer.meshes import DEFAULT_MAX_TRIANGLES

STIFFNESS = 1000.0  # [N·m/rad] or [N/m]
ROTOR_INERTIA = 0.5  # [kg·m²] or [kg]


def brief_run(name: str, duration: float) -> flexobs.SimulationResult:
    robot = flexobs.models.example_robot(name, STIFFNESS, ROTOR_INERTIA)
    target = np.zeros(robot.nv)
    target[:3] = [0.6, -0.4, 0.5]
    reference = flexobs.SigmoidReference(target)
    observer = flexobs.Observer(robot, flexobs.ObserverGains(k1=20.0, k2=20.0), reference)
    controller = flexobs.TrackingController(robot, reference)
    x_hat0 = np.zeros((4, robot.nv))
    x_hat0[1] = 0.3
    return flexobs.simulate(observer, controller, duration, np.zeros(4 * robot.nv), x_hat0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=1.0, help="simulated span [s]")
    parser.add_argument("--fps", type=float, default=10.0, help="replay frames per second")
    args = parser.parse_args()
    variants = [
        ("visual", None),
        ("visual", DEFAULT_MAX_TRIANGLES),
        ("visual", 1000),
        ("collision", DEFAULT_MAX_TRIANGLES),
    ]
    print(f"{args.duration:g} s at {args.fps:g} fps")
    header = ("robot", "geometry", "max_triangles", "page [MB]", "build [s]")
    print("{:8s} {:10s} {:>13s} {:>10s} {:>10s}".format(*header))
    for name in ("ur5", "panda"):
        result = brief_run(name, args.duration)
        for geometry, budget in variants:
            start = time.perf_counter()
            scene = build_scene(result, fps=args.fps, geometry=geometry, max_triangles=budget)
            size = len(scene.static_html().encode())
            seconds = time.perf_counter() - start
            print(
                f"{name:8s} {geometry:10s} {budget!s:>13s} {size / 1e6:10.2f} {seconds:10.1f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
