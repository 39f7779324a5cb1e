"""What a sweep runs: the robot, the k1 values, the radii and directions of w̃(0), the criteria.

A :class:`SweepPlan` is a small frozen value: everything else (controller, plant run,
observers) is rebuilt from it, in this process or on a cluster's worker, so that a plan is all
a worker needs. The robot is either one of the paper's two examples by name (its robot, gains,
reference and initial state, :data:`SWEEP_ROBOTS`) or any :class:`flexobs.ElasticRobot` with
observer gains and a reference of one's own. A plan travels as its JSON description
(:meth:`SweepPlan.describe`): a worker rebuilds the robot from it
(:func:`flexobs.model.registry.robot_from_description`, checked against the recorded
fingerprint) once per process; only a robot made from a ``pinocchio.Model`` in memory, which
no description can rebuild, is pickled with the plan. A robot loaded from a URDF file is
rebuilt from that file's absolute path, which must hold the same file on a cluster's workers
(a changed file is refused by its fingerprint). Run ``index`` is, with R radii and M
directions,

    index = (i_k1 R + i_radius) M + i_direction

and starts the observer from w̃(0) = radius · d[i_direction], where the directions d are unit
vectors of R^{4 n} drawn once from the plan's seed; the same directions serve every radius and
k1, so that runs at two radii differ only in size.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import threading
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from .._validate import as_number
from ..errors import ArgumentError, ArgumentTypeError
from ..estimators.gains import ObserverGains
from ..model.reference import ConstantReference, Reference, SigmoidReference
from ..model.robot import ElasticRobot

__all__ = ["SweepPlan", "SWEEP_ROBOTS", "DEFAULT_AMPLITUDE", "geometric_radii"]

#: The robots a sweep knows, each with the paper's example: its gains, reference, controller
#: and initial plant state (true-state feedback).
SWEEP_ROBOTS = {
    "pendulum": "Example 1 (elastic pendulum), P1 = H21 = 1",
    "puma560": "Example 2 (PUMA 560), case 1",
}

#: Amplitude of the default reference of a robot plan on its revolute joints [rad], the
#: default of ``flexobs simulate`` (prismatic joints are held still).
DEFAULT_AMPLITUDE = 0.5

#: The references a plan can name in its description (and so rebuild on a worker).
REFERENCE_TYPES = {"SigmoidReference": SigmoidReference, "ConstantReference": ConstantReference}


def geometric_radii(smallest: float, largest: float, count: int) -> tuple[float, ...]:
    """``count`` radii from ``smallest`` to ``largest``, evenly spaced in log.

    Parameters
    ----------
    smallest, largest : float
        End points, 0 < smallest <= largest [mixed units of w̃: rad, rad/s].
    count : int
        Number of radii, >= 1 (1 gives ``smallest`` alone) [count].

    Returns
    -------
    tuple of float
    """
    smallest = as_number(smallest, "smallest radius", positive=True)
    largest = as_number(largest, "largest radius", positive=True)
    if not isinstance(count, int) or isinstance(count, bool) or count < 1:
        raise ArgumentError(f"the number of radii must be an integer >= 1, got {count!r}")
    if largest < smallest:
        raise ArgumentError(f"the radius range must increase, got {smallest:g} to {largest:g}")
    if count == 1:
        return (float(smallest),)
    return tuple(float(r) for r in np.geomspace(smallest, largest, count))


def _positive_tuple(values, name: str, unit: str) -> tuple[float, ...]:
    if isinstance(values, (int, float)):
        values = [values]
    try:
        values = list(values)
    except TypeError as exc:
        raise ArgumentTypeError(f"{name} must be a list of numbers, got {values!r}") from exc
    if not values:
        raise ArgumentError(f"{name} must hold at least one value, got none")
    checked = [as_number(v, name, unit, positive=True) for v in values]
    return tuple(sorted(set(checked)))


@dataclass(frozen=True, eq=False)
class SweepPlan:
    """A sweep of observer runs from initial estimation errors of growing size.

    Parameters
    ----------
    robot : {"pendulum", "puma560"} or ElasticRobot
        A name: the paper's example whose robot, gains, reference, tracking controller and
        initial state are used (see :data:`SWEEP_ROBOTS`). An ElasticRobot: that robot, with
        ``gains`` and ``reference``, the tracking controller, and the start at rest at qd(0),
        the springs holding the links against gravity (:meth:`flexobs.ElasticRobot.rest_state`). The
        controller is fed the true state either way.
    k1 : sequence of float
        Link velocity gains k1 to sweep [1/s]; the other gains are the example's (or
        ``gains``').
    radii : sequence of float
        Sizes ‖w̃(0)‖ of the initial estimation error (Euclidean norm in R^{4 n}) [rad, rad/s].
    directions : int
        Random unit directions per radius (the same for every radius and k1) [count].
    seed : int
        Seed of the directions.
    t_final : float
        Span of every run [s].
    samples : int
        Samples of each run kept for the classification, evenly spaced over [0, t_final]
        [count].
    converge_fraction : float
        A run converged when V0 of (13) has fallen below this fraction [-] of V0(0) by t_final and
        stayed there (and is finite); see :mod:`flexobs.sweep.engine`.
    v0_floor : float
        Absolute floor of that test: V0 below it counts as converged whatever V0(0) [mixed].
    divergence_limit : float
        A run stops as diverged when max|ξ - x| exceeds ``divergence_limit`` ×
        max(1, max|ξ(0) - x(0)|): relative to the start's size (in the units of ξ's
        components, rad and rad/s) once that is above 1, so that the limit means the same for
        every radius; > 1 [-].
    max_evaluations : int
        Right-hand-side evaluations a run may take [count]; a run that needs more stops as
        ``failed``, its message saying so (a bound on the work per run, far above what
        a run takes: 0.3k-9k evaluations on the examples).
    rtol, atol : float
        Integrator tolerances of the observer runs: relative [-] and absolute, in the units of
        each component of ξ [rad, rad/s].
    gains : ObserverGains, optional
        With a robot only: the observer's gains, k1 replaced by each swept value; default
        :func:`flexobs.estimators.catalogue.default_gains` of the robot.
    reference : SigmoidReference or ConstantReference, optional
        With a robot only: the link reference qd(t) [rad or m]; default the sigmoid of
        ``flexobs simulate``, :data:`DEFAULT_AMPLITUDE` on revolute joints, 0 on prismatic ones.
        Only these two kinds, whose descriptions identify them in the sweep file.

    Notes
    -----
    Two plans are equal when their descriptions are; a robot plan's description holds the
    robot's (:meth:`flexobs.ElasticRobot.describe`, fingerprint included), the gains' and the
    reference's.
    """

    robot: object
    k1: tuple
    radii: tuple
    directions: int = 8
    seed: int = 0
    t_final: float = 2.0
    samples: int = 201
    converge_fraction: float = 0.1
    v0_floor: float = 1e-16
    divergence_limit: float = 1e6
    rtol: float = 1e-8
    atol: float = 1e-10
    max_evaluations: int = 200_000
    gains: object = None
    reference: object = None

    def __post_init__(self) -> None:
        self._check_robot()
        object.__setattr__(self, "k1", _positive_tuple(self.k1, "k1", " [1/s]"))
        object.__setattr__(self, "radii", _positive_tuple(self.radii, "radius", ""))
        for name, low in (("directions", 1), ("seed", 0), ("samples", 3), ("max_evaluations", 1)):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < low:
                raise ArgumentError(f"{name} must be an integer >= {low}, got {value!r}")
        for name in ("t_final", "v0_floor", "divergence_limit", "rtol", "atol"):
            object.__setattr__(self, name, as_number(getattr(self, name), name, positive=True))
        if not self.divergence_limit > 1.0:
            raise ArgumentError(
                f"divergence_limit must be > 1 (a multiple of the start's size), got "
                f"{self.divergence_limit!r}"
            )
        fraction = as_number(self.converge_fraction, "converge_fraction", positive=True)
        if not fraction < 1.0:
            raise ArgumentError(f"converge_fraction must be in (0, 1), got {fraction!r}")
        object.__setattr__(self, "converge_fraction", fraction)
        object.__setattr__(self, "_key", json.dumps(self.describe(), sort_keys=True))
        if self.is_example:
            return
        _remember(self)

    def _check_robot(self) -> None:
        robot = self.robot
        if isinstance(robot, str):
            if robot not in SWEEP_ROBOTS:
                raise ArgumentError(
                    f"robot must be one of {sorted(SWEEP_ROBOTS)} or an ElasticRobot "
                    f"(flexobs.load(NAME_OR_URDF, ...)), got {robot!r}"
                )
            for name in ("gains", "reference"):
                if getattr(self, name) is not None:
                    raise ArgumentError(
                        f"{name} belongs to a plan of an ElasticRobot; the example {robot!r} "
                        f"uses its own ({SWEEP_ROBOTS[robot]})"
                    )
            return
        if not isinstance(robot, ElasticRobot):
            raise ArgumentTypeError(
                f"robot must be one of {sorted(SWEEP_ROBOTS)} or an ElasticRobot, got "
                f"{type(robot).__name__}"
            )
        gains = self.gains
        if gains is None:
            from ..estimators.catalogue import default_gains

            gains = default_gains(robot)
        if not isinstance(gains, ObserverGains):
            raise ArgumentTypeError(f"gains must be ObserverGains, got {type(gains).__name__}")
        gains.matrices_for_size(robot.nv, check_only=True)  # shapes, SPD, (22)
        reference = self.reference
        if reference is None:
            revolute = np.array([kind == "revolute" for kind in robot.joint_types], dtype=float)
            reference = SigmoidReference(DEFAULT_AMPLITUDE * revolute)
        if type(reference) not in REFERENCE_TYPES.values():
            raise ArgumentTypeError(
                f"reference must be one of {', '.join(REFERENCE_TYPES)} (a sweep file "
                f"identifies its reference by its description), got {type(reference).__name__}"
            )
        if reference.n != robot.nv:
            raise ArgumentError(
                f"reference has {reference.n} coordinates, robot {robot.name!r} has "
                f"{robot.nv} joints"
            )
        object.__setattr__(self, "gains", gains)
        object.__setattr__(self, "reference", reference)
        object.__setattr__(self, "_robot_description", robot.describe())

    # ------------------------------------------------------------------ identity
    @property
    def is_example(self) -> bool:
        """Whether the plan is one of the paper's examples (``robot`` a name)."""
        return isinstance(self.robot, str)

    @property
    def label(self) -> str:
        """The example's name, or the robot's."""
        return self.robot if self.is_example else self.robot.name

    @property
    def plant_key(self) -> tuple:
        """What the plant run depends on: robot, reference, span (not the observer)."""
        if self.is_example:
            return (self.robot, self.t_final)
        description = self.describe()
        return (
            json.dumps(description["robot"], sort_keys=True),
            json.dumps(description["reference"], sort_keys=True),
            self.t_final,
        )

    def __eq__(self, other) -> bool:
        return isinstance(other, SweepPlan) and self._key == other._key

    def __hash__(self) -> int:
        return hash(self._key)

    def __reduce__(self):
        # A worker rebuilds the plan from its description (the robot from its source); only a
        # robot that no description can rebuild travels pickled.
        objects = {}
        if not self.is_example and self.robot.source.get("kind") == "model":
            objects["robot"] = self.robot
        return (_rebuild, (self.describe(), objects))

    # ------------------------------------------------------------------ parts
    def parts(self) -> tuple:
        """(robot, gains, reference) of a robot plan, new ones for one user (thread) each.

        ElasticRobot and the references keep work buffers, so concurrent users each need
        their own: the robot is made anew from the plan's (its pinocchio model copied, new
        data) and the reference from its description.
        """
        if self.is_example:
            raise ArgumentError(f"the example {self.robot!r} builds its own robot")
        robot = self.robot
        fresh = ElasticRobot(
            robot.model, robot.K, robot.rotor_inertia, name=robot.name,
            urdf_path=robot.urdf_path, source=robot.source,
        )  # fmt: skip
        return fresh, self.gains, _reference(self.reference.describe())

    # ------------------------------------------------------------------ runs
    @property
    def size(self) -> int:
        """Number of runs."""
        return len(self.k1) * len(self.radii) * self.directions

    def run(self, index: int) -> tuple[float, float, int]:
        """(k1 [1/s], radius, direction index) of run ``index``.

        Parameters
        ----------
        index : int
            Run index [index].
        """
        if not 0 <= index < self.size:
            raise ArgumentError(f"run index must be in [0, {self.size}), got {index!r}")
        per_k1 = len(self.radii) * self.directions
        i_k1, rest = divmod(index, per_k1)
        i_radius, i_direction = divmod(rest, self.directions)
        return self.k1[i_k1], self.radii[i_radius], i_direction

    def direction_vectors(self, size: int) -> np.ndarray:
        """The unit directions of w̃(0), shape (directions, size), size = 4 n.

        Parameters
        ----------
        size : int
            Dimension of w̃, 4 n [count].
        """
        rng = np.random.default_rng(self.seed)
        vectors = rng.standard_normal((self.directions, size))
        return vectors / np.linalg.norm(vectors, axis=1, keepdims=True)

    def chunks(self, indices, size: int) -> list[list[int]]:
        """``indices`` cut into lists of at most ``size`` runs, each of one k1 value.

        Parameters
        ----------
        indices : iterable of int
            Run indices [index].
        size : int
            Most runs per list [count].
        """
        per_k1 = len(self.radii) * self.directions
        groups: dict[int, list[int]] = {}
        for index in sorted(indices):
            groups.setdefault(index // per_k1, []).append(index)
        out = []
        for group in groups.values():
            out.extend(group[i : i + size] for i in range(0, len(group), size))
        return out

    # ------------------------------------------------------------------ description
    def describe(self) -> dict:
        """A JSON-serialisable description; :meth:`from_description` inverts it.

        An example's holds its name as ``robot``; a robot plan's holds the robot's
        description as ``robot`` and ``gains`` (:meth:`flexobs.ObserverGains.describe`) and
        ``reference`` (the reference's description).
        """
        out = {}
        for f in dataclasses.fields(self):
            if f.name not in ("gains", "reference"):
                out[f.name] = getattr(self, f.name)
        out["k1"] = list(self.k1)
        out["radii"] = list(self.radii)
        if not self.is_example:
            out["robot"] = copy.deepcopy(self._robot_description)
            out["gains"] = self.gains.describe()
            out["reference"] = self.reference.describe()
        return out

    @classmethod
    def from_description(cls, description: dict, *, robot: ElasticRobot | None = None):
        """The plan of :meth:`describe`; unknown keys are refused.

        Parameters
        ----------
        description : dict
            As made by :meth:`describe`.
        robot : ElasticRobot, optional
            The robot itself, for a description of a robot that cannot be rebuilt from its
            source (one made from a ``pinocchio.Model`` in memory); it must match the
            recorded fingerprint.

        Raises
        ------
        ArgumentError
            For unknown entries, or a robot whose rebuilt fingerprint differs from the
            recorded one (its URDF file changed, for instance).
        ModelError
            If the robot cannot be rebuilt (:func:`flexobs.model.registry.robot_from_description`).
        """
        if not isinstance(description, dict):
            raise ArgumentTypeError(
                f"description must be a dict made by SweepPlan.describe(), got "
                f"{type(description).__name__}"
            )
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(description) - names)
        if unknown:
            raise ArgumentError(f"unknown sweep plan entries {unknown}")
        with _LOCK:
            known = _PLANS.get(json.dumps(description, sort_keys=True))
        if known is not None:
            return known
        values = dict(description)
        if isinstance(values.get("robot"), dict):
            values["robot"] = _robot(values["robot"], robot)
            values["gains"] = _gains(values.get("gains"))
            values["reference"] = _reference(values.get("reference"))
        return cls(**values)

    def differences(self, description: dict) -> list[str]:
        """What differs between this plan and ``description`` (another plan's), in words.

        Parameters
        ----------
        description : dict
            Another plan's :meth:`describe`.
        """
        mine = self.describe()
        out = []
        for name, value in mine.items():
            other = description.get(name, "(missing)")
            if name == "robot" and not self.is_example and isinstance(other, dict):
                out += [f"robot: {line}" for line in _robot_differences(self.robot, other)]
            elif name == "gains" and isinstance(other, dict):
                out += _dict_differences("gains", other, value, skip=("k1",))
            elif name == "reference" and isinstance(other, dict):
                out += _dict_differences("reference", other, value)
            elif not _same(value, other):
                label = {"k1": "k1 list", "radii": "radii"}.get(name, name)
                if name == "robot":
                    other = other.get("name", other) if isinstance(other, dict) else other
                    value = self.label
                out.append(f"{label} differs: file has {other!r}, asked {value!r}")
        for name in ("gains", "reference"):
            if name in description and name not in mine:
                out.append(f"{name}: the file has its own, the example {self.robot!r} uses "
                           "the paper's")  # fmt: skip
        return out


def _robot_differences(robot: ElasticRobot, other: dict) -> list[str]:
    lines = robot.differences(other, label="the file")
    if not lines and other.get("fingerprint") != robot.fingerprint():
        lines.append(
            f"fingerprint {robot.fingerprint()} for this robot, {other.get('fingerprint')!r} "
            "in the file"
        )
    return lines


def _dict_differences(label: str, file: dict, asked: dict, skip=()) -> list[str]:
    out = []
    for key in sorted(set(file) | set(asked)):
        if key in skip:
            continue
        there, here = file.get(key, "(missing)"), asked.get(key, "(missing)")
        if not _same(here, there):
            out.append(f"{label} {key} differs: file has {there!r}, asked {here!r}")
    return out


def _robot(description: dict, robot: ElasticRobot | None) -> ElasticRobot:
    """The robot of a plan's description: ``robot`` itself, or rebuilt from its source."""
    if robot is None:
        key = json.dumps(description, sort_keys=True)
        with _LOCK:
            robot = _ROBOTS.get(key)
        if robot is None:
            from ..model.registry import robot_from_description

            robot = robot_from_description(description)
            with _LOCK:
                _ROBOTS.clear()  # one robot kept per process: the last plan's
                _ROBOTS[key] = robot
    if not isinstance(robot, ElasticRobot):
        raise ArgumentTypeError(f"robot must be an ElasticRobot, got {type(robot).__name__}")
    recorded = description.get("fingerprint")
    if recorded != robot.fingerprint():
        raise ArgumentError(
            f"robot {description.get('name')!r} rebuilt from {description.get('source')!r} has "
            f"fingerprint {robot.fingerprint()}, the plan recorded {recorded!r} (has its URDF "
            "or its elastic parameters file changed?)"
        )
    return robot


def _gains(description) -> ObserverGains:
    if not isinstance(description, dict):
        raise ArgumentError(f"a robot plan's gains must be a description dict, got {description!r}")
    return ObserverGains(**description)


def _reference(description) -> Reference:
    kind = description.get("type") if isinstance(description, dict) else None
    if kind == "SigmoidReference":
        return SigmoidReference(description["amplitude"], description["offset"])
    if kind == "ConstantReference":
        return ConstantReference(description["qd"])
    raise ArgumentError(
        f"a sweep's reference must be one of {', '.join(REFERENCE_TYPES)}, got {description!r}"
    )


def _rebuild(description: dict, objects: dict) -> SweepPlan:
    """Unpickling of a plan (:meth:`SweepPlan.__reduce__`)."""
    return SweepPlan.from_description(description, **objects)


_LOCK = threading.Lock()
#: Robot plans made in this process, by description, the newest last: a worker that unpickles a
#: plan finds it here instead of rebuilding the robot (forked workers inherit them).
_PLANS: OrderedDict = OrderedDict()
_PLANS_KEPT = 4
#: The last robot rebuilt from a description in this process.
_ROBOTS: dict = {}


def _remember(plan: SweepPlan) -> None:
    with _LOCK:
        _PLANS[plan._key] = plan
        _PLANS.move_to_end(plan._key)
        while len(_PLANS) > _PLANS_KEPT:
            _PLANS.popitem(last=False)


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, (int, float)) and not isinstance(b, bool):
        return math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b
