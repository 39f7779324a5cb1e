"""Replay a simulation in meshcat: the true robot and the observer's estimate, side by side.

The scene shows, over the time span of a :class:`flexobs.io.results.SimulationResult`,

- the true robot at the link angles q1, solid, in one colour;
- the estimate at x̂1 + qd (paper, (9)), a translucent ghost in another colour, drawn behind
  the true robot where the two coincide, so that any ghost colour seen is an estimation error
  (``error_gain`` magnifies the errors, to make small ones visible);
- on every joint axis two bars, signed by the right-hand rule: the true link velocity q1' (a
  thin solid core) and its estimate x̂2 + qd' (a wider translucent sleeve), so a velocity error
  shows as a difference in length even where the positions agree;
- at every joint a gauge whose needles show the motor angle against the link angle, the elastic
  deflection q2 - q1 magnified by a stated factor: true q2 and estimated x̂3;
- a legend with the colours and scales, fixed to the camera.

Geometry comes from the URDF's visual (or collision) elements through Pinocchio, meshes
resolved from the URDF's package paths and simplified to a triangle budget (``max_triangles``,
3000 per mesh by default) so that a mesh robot's page stays small; a joint without any gets a
sphere and rods. Without a robot, the one a result was computed for is rebuilt from its
description (``result.robot``). The motion
is a meshcat ``Animation``, whose play/pause buttons, time slider and speed (``timeScale``) are
in meshcat's "Open Controls > Animations" panel. A scene is either sent to meshcat's server on
localhost (:meth:`ReplayScene.serve`) or written as one self-contained HTML page that opens
offline (:meth:`ReplayScene.write_html`).

The modules, in the order a scene is built: :mod:`.inputs` (the options and the result
checked, the result at the frame times), :mod:`.geometry` (joint frames and the shapes of the
links) with :mod:`.meshes` (mesh files found and simplified), :mod:`.drawing` (colours, the two
bodies, velocity bars and gauges), :mod:`.stage` (camera, floor, legend), and :mod:`.scene`
(the :class:`ReplayScene`, rendered offline or served by meshcat's server), all put together by
:mod:`.build`. The ``flexobs replay`` command is in :mod:`flexobs.cli`.

meshcat is imported only when a scene is built, so ``import flexobs`` stays light.
"""

from .build import build_scene, default_robot, replay
from .drawing import GHOST_COLOR, MOTOR_COLOR, TRUE_COLOR
from .scene import ReplayScene, terminate_as_interrupt, wait_for_servers

__all__ = [
    "ReplayScene",
    "build_scene",
    "default_robot",
    "replay",
    "terminate_as_interrupt",
    "wait_for_servers",
    "TRUE_COLOR",
    "GHOST_COLOR",
    "MOTOR_COLOR",
]
