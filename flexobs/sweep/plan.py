"""What a sweep runs: the robot, the k1 values, the radii and directions of w̃(0), the criteria.

A :class:`SweepPlan` is a small frozen value: everything else (robot, gains, controller,
reference, the plant run) is rebuilt from it, in this process or on a cluster's worker, so
that a plan is all a worker needs. Run ``index`` is, with R radii and M directions,

    index = (i_k1 R + i_radius) M + i_direction

and starts the observer from w̃(0) = radius · d[i_direction], where the directions d are unit
vectors of R^{4 n} drawn once from the plan's seed; the same directions serve every radius and
k1, so that runs at two radii differ only in size.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .._validate import as_number
from ..errors import ArgumentError, ArgumentTypeError

__all__ = ["SweepPlan", "SWEEP_ROBOTS", "geometric_radii"]

#: The robots a sweep knows, each with the paper's example: its gains, reference, controller
#: and initial plant state (true-state feedback).
SWEEP_ROBOTS = {
    "pendulum": "Example 1 (elastic pendulum), P1 = H21 = 1",
    "puma560": "Example 2 (PUMA 560), case 1",
}


def geometric_radii(smallest: float, largest: float, count: int) -> tuple[float, ...]:
    """``count`` radii from ``smallest`` to ``largest``, evenly spaced in log.

    Parameters
    ----------
    smallest, largest : float
        End points, 0 < smallest <= largest [mixed units of w̃: rad, rad/s].
    count : int
        Number of radii, >= 1 (1 gives ``smallest`` alone).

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


@dataclass(frozen=True)
class SweepPlan:
    """A sweep of observer runs from initial estimation errors of growing size.

    Parameters
    ----------
    robot : {"pendulum", "puma560"}
        The example whose robot, gains, reference, tracking controller and initial state are
        used (see :data:`SWEEP_ROBOTS`); the controller is fed the true state.
    k1 : sequence of float
        Link velocity gains k1 to sweep [1/s]; the other gains are the example's.
    radii : sequence of float
        Sizes ‖w̃(0)‖ of the initial estimation error (Euclidean norm in R^{4 n}) [rad, rad/s].
    directions : int
        Random unit directions per radius (the same for every radius and k1).
    seed : int
        Seed of the directions.
    t_final : float
        Span of every run [s].
    samples : int
        Samples of each run kept for the classification, evenly spaced over [0, t_final].
    converge_fraction : float
        A run converged when V0 of (13) has fallen below this fraction of V0(0) by t_final and
        stayed there (and is finite); see :mod:`flexobs.sweep.engine`.
    v0_floor : float
        Absolute floor of that test: V0 below it counts as converged whatever V0(0) [mixed].
    divergence_limit : float
        A run stops as diverged when any component of ξ - x leaves this bound.
    rtol, atol : float
        Integrator tolerances of the observer runs.
    """

    robot: str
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

    def __post_init__(self) -> None:
        if self.robot not in SWEEP_ROBOTS:
            raise ArgumentError(f"robot must be one of {sorted(SWEEP_ROBOTS)}, got {self.robot!r}")
        object.__setattr__(self, "k1", _positive_tuple(self.k1, "k1", " [1/s]"))
        object.__setattr__(self, "radii", _positive_tuple(self.radii, "radius", ""))
        for name, low in (("directions", 1), ("seed", 0), ("samples", 3)):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < low:
                raise ArgumentError(f"{name} must be an integer >= {low}, got {value!r}")
        for name in ("t_final", "v0_floor", "divergence_limit", "rtol", "atol"):
            object.__setattr__(self, name, as_number(getattr(self, name), name, positive=True))
        fraction = as_number(self.converge_fraction, "converge_fraction", positive=True)
        if not fraction < 1.0:
            raise ArgumentError(f"converge_fraction must be in (0, 1), got {fraction!r}")
        object.__setattr__(self, "converge_fraction", fraction)

    # ------------------------------------------------------------------ runs
    @property
    def size(self) -> int:
        """Number of runs."""
        return len(self.k1) * len(self.radii) * self.directions

    def run(self, index: int) -> tuple[float, float, int]:
        """(k1 [1/s], radius, direction index) of run ``index``."""
        if not 0 <= index < self.size:
            raise ArgumentError(f"run index must be in [0, {self.size}), got {index!r}")
        per_k1 = len(self.radii) * self.directions
        i_k1, rest = divmod(index, per_k1)
        i_radius, i_direction = divmod(rest, self.directions)
        return self.k1[i_k1], self.radii[i_radius], i_direction

    def direction_vectors(self, size: int) -> np.ndarray:
        """The unit directions of w̃(0), shape (directions, size), size = 4 n."""
        rng = np.random.default_rng(self.seed)
        vectors = rng.standard_normal((self.directions, size))
        return vectors / np.linalg.norm(vectors, axis=1, keepdims=True)

    def chunks(self, indices, size: int) -> list[list[int]]:
        """``indices`` cut into lists of at most ``size`` runs, each of one k1 value."""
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
        """A JSON-serialisable description; :meth:`from_description` inverts it."""
        out = dataclasses.asdict(self)
        out["k1"] = list(self.k1)
        out["radii"] = list(self.radii)
        return out

    @classmethod
    def from_description(cls, description: dict) -> SweepPlan:
        """The plan of :meth:`describe`; unknown keys are refused."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(description) - names)
        if unknown:
            raise ArgumentError(f"unknown sweep plan entries {unknown}")
        return cls(**description)

    def differences(self, description: dict) -> list[str]:
        """What differs between this plan and ``description`` (another plan's), in words."""
        mine = self.describe()
        out = []
        for name, value in mine.items():
            other = description.get(name, "(missing)")
            if not _same(value, other):
                label = {"k1": "k1 list", "radii": "radii"}.get(name, name)
                out.append(f"{label} differs: file has {other!r}, asked {value!r}")
        return out


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, (int, float)) and not isinstance(b, bool):
        return math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b
