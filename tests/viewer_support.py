"""Shared by the tests of flexobs.viewer: synthetic results, the robots of the mesh tests, and
decoding the meshcat commands of a static page.

Not a test module: the test modules import it (it lives beside them).
"""

from __future__ import annotations

import base64
import functools
import re
from pathlib import Path

import numpy as np
import umsgpack

import flexobs
from flexobs.io.results import SimulationResult

REPO = Path(__file__).resolve().parent.parent
MAX_SHARE_SIZE = 5e6  # [bytes], the limit for the page of Example 2


def synthetic_result(robot: flexobs.ElasticRobot, duration=3.0, rate=100.0, moving=None):
    """A plausible run: qd = tanh(t/2) on ``moving`` joints, a lagging robot deflected by
    gravity, and an estimate whose errors decay (x̃2(0) = -0.51 as in the paper's examples)."""
    n = robot.nv
    moving = list(range(n)) if moving is None else list(moving)
    t = np.linspace(0.0, duration, int(round(duration * rate)) + 1)
    reference = np.zeros((t.size, 3, n))
    reference[:, 0, moving] = np.tanh(t / 2)[:, None]
    reference[:, 1, moving] = (0.5 / np.cosh(t / 2) ** 2)[:, None]
    reference[:, 2, moving] = (-0.5 * np.tanh(t / 2) / np.cosh(t / 2) ** 2)[:, None]
    q1 = reference[:, 0] - 0.05 * (1 - np.exp(-3 * t))[:, None] * (reference[:, 0] != 0)
    q1_dot = np.gradient(q1, t, axis=0)
    # quasi-static deflection of model (1): K (q1 - q2) + h(q1) = 0
    q2 = q1 + np.array([np.linalg.solve(robot.K, robot.h(q)) for q in q1])
    x = np.stack(
        [q1 - reference[:, 0], q1_dot - reference[:, 1], q2, np.gradient(q2, t, axis=0)], 1
    )
    decay = np.exp(-20 * t)[:, None]
    x_hat = x.copy()
    x_hat[:, 1, moving] += 0.51 * decay
    x_hat[:, 0, moving] += 0.02 * (np.exp(-2 * t) - np.exp(-20 * t))[:, None]
    x_hat[:, 2] += 0.01 * decay
    return SimulationResult(
        t=t,
        x=x,
        x_hat=x_hat,
        u=np.zeros((t.size, n)),
        reference=reference,
        xi=x_hat.copy(),
        robot_name=robot.name,
        robot_fingerprint=robot.fingerprint(),
        joint_names=robot.joint_names,
        robot=robot.describe(),
        settings={"synthetic": True},
    )


@functools.cache
def example2_case1() -> SimulationResult:
    """Example 2, case 1 (10 s of the PUMA 560), computed once per test session."""
    from flexobs import examples

    return examples.example2(1)


# ------------------------------------------------------------------------------ page helpers
_COMMAND = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)')


def page_commands(page: str) -> list[dict]:
    """The meshcat commands embedded in a static page, decoded."""
    return [umsgpack.unpackb(base64.b64decode(data)) for data in _COMMAND.findall(page)]


def objects_by_path(commands) -> dict:
    return {c["path"]: c["object"] for c in commands if c["type"] == "set_object"}


def animation_clips(commands) -> dict:
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    return {clip["path"]: clip["clip"] for clip in animation["animations"]}


def track(clips, path, name) -> tuple[np.ndarray, np.ndarray]:
    """Key times [frame numbers] and values of one animation track."""
    (found,) = [t for t in clips[path]["tracks"] if t["name"] == "." + name]
    return (
        np.array([key["time"] for key in found["keys"]]),
        np.array([key["value"] for key in found["keys"]]),
    )


def nothing_written(folder: Path, keep=()) -> bool:
    """Whether ``folder`` holds no file but those named in ``keep``."""
    return sorted(p.name for p in folder.iterdir() if p.name not in keep) == []


_URDF = """<?xml version="1.0"?>
<robot name="one_link">
  <link name="base"/>
  <joint name="joint1" type="revolute">
    <parent link="base"/><child link="link1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="5"/>
  </joint>
  <link name="link1">
    <inertial><origin xyz="0.2 0 0"/><mass value="1"/>
      <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><mesh filename="{mesh}"/></geometry></visual>
  </link>
</robot>
"""


def one_link_robot(folder: Path, mesh: str) -> flexobs.ElasticRobot:
    """A one-link robot, its URDF written in ``folder``, whose visual is the mesh ``mesh``."""
    path = folder / "one_link.urdf"
    path.write_text(_URDF.format(mesh=mesh))
    return flexobs.ElasticRobot.from_urdf(path, stiffness=100.0, rotor_inertia=0.01)
