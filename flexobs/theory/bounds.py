"""Robot bounds (3) and (4) over the joint range: B1m, B1M and C1M.

    B1m <= λm(B1(q1)) <= λM(B1(q1)) <= B1M,   ‖C1(q1, v)‖ <= C1M ‖v‖            (3), (4)

for every q1 in the joint range (the URDF limits; a revolute joint without limits, or with a
range longer than a full turn, over one full turn, since B1 and C1 are 2π-periodic in it), or
over a box of one's own (``lower=``, ``upper=``: for a run that leaves the URDF range, say).

How each bound is obtained
--------------------------
- **Joints that need no sampling.** B1 does not depend on the coordinate of a joint whose parent
  is the fixed base: moving that joint moves its whole subtree by one rigid motion of the world
  (a rotation about, or a translation along, a fixed axis), which leaves the kinetic energy
  ½ vᵀ B1(q) v unchanged for every v. Pinocchio's C1 is assembled from the bodies' spatial
  velocities, inertias and Jacobians in the world frame, combined in frame-invariant products,
  so the same rigid motion leaves it unchanged too (the tests check both). Those coordinates are
  held at 0.
- **Exact values.** When every joint is such a root joint (the 1-DOF pendulum), B1 is constant:
  B1m and B1M are its extreme eigenvalues, exactly up to rounding, and C1 = 0: by (2) a constant
  B1 gives C1(q, v) v = 0 for every v, and with property (5) the polarisation
  C1(y) z + C1(z) y = 0 becomes 2 C1(y) z = 0.
- **Estimated values** (any other robot). ``samples`` configurations of a scrambled Halton
  sequence (seeded) over the box of the sampled coordinates, plus its corners (up to 10 sampled
  coordinates), are evaluated; from the ``REFINE_STARTS`` worst samples of each quantity a
  bounded local search (scipy's Powell method) looks for a worse configuration. In v the bound
  is rigorous at each configuration: C1 is linear in v, C1(q, v) = Σ_j v_j C1(q, e_j), so

      ‖C1(q, v)‖ <= ‖v‖ min( sqrt(Σ_j ‖C1(q, e_j)‖²),  sqrt(λM(G)) ),
      G_jk = ⟨C1(q, e_j), C1(q, e_k)⟩_F

  (the first by the triangle and Cauchy-Schwarz inequalities, the second because the spectral
  norm is at most the Frobenius norm, and ‖Σ_j v_j C_j‖_F² = vᵀ G v). Only the sampling in q is
  an estimate; to err on the safe side the extreme found is widened by ``safety_margin``
  (default 5 %): B1m = (smallest λm found) / (1 + margin), B1M and C1M = (largest found) ×
  (1 + margin).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc

from .._validate import as_number
from ..errors import ArgumentError, ArgumentTypeError, ModelError, ShapeError
from ..model.robot import ElasticRobot

__all__ = [
    "BoundEstimate",
    "RobotBounds",
    "SampleSet",
    "robot_bounds",
    "joint_box",
    "local_minimum",
    "coriolis_slices",
    "coriolis_gain",
    "SAFETY_MARGIN",
    "REFINE_STARTS",
]

#: Relative widening of a sampled extreme towards the safe side (see the module docstring).
SAFETY_MARGIN = 0.05
#: Number of worst samples each local search starts from.
REFINE_STARTS = 5
#: Largest number of sampled coordinates whose box corners are added to the samples (2^10).
_MAX_CORNER_DIMENSION = 10

#: Joint limits at or beyond this magnitude mean "no limit" [rad or m].
_NO_LIMIT = 1e300

_CACHE: dict = {}


@dataclass(frozen=True)
class BoundEstimate:
    """One of the bounds B1m, B1M, C1M and how it was obtained.

    Attributes
    ----------
    name : str
        ``"B1m"``, ``"B1M"`` or ``"C1M"``.
    value : float
        The bound: [kg·m²] for B1m and B1M; for C1M, [kg·m²/s] of C1 per [rad/s] of ‖v‖,
        that is [kg·m²].
    exact : bool
        Whether the value follows from the robot's structure (True) or from sampling (False).
    method : str
        How it was obtained, one sentence.
    samples : int
        Number of configurations evaluated (0 when exact) [count].
    extreme : float
        The extreme found (samples plus local search) before the safety margin; equals
        ``value`` when exact [kg·m²].
    at : tuple of float
        The configuration q1 where ``extreme`` was found [rad or m], shape (n,).
    """

    name: str
    value: float
    exact: bool
    method: str
    samples: int
    extreme: float
    at: tuple

    def describe(self) -> dict:
        """A JSON-serialisable description."""
        return {
            "name": self.name,
            "value": self.value,
            "exact": self.exact,
            "method": self.method,
            "samples": self.samples,
            "extreme": self.extreme,
            "at": list(self.at),
        }


@dataclass(frozen=True)
class SampleSet:
    """The configurations evaluated for the bounds, kept for the sharp certificate.

    Attributes
    ----------
    q : numpy.ndarray, shape (S, n)
        Configurations q1 [rad or m].
    B1 : numpy.ndarray, shape (S, n, n)
        B1(q1) at each [kg·m²].
    D : numpy.ndarray, shape (S, n, n, n)
        D[s, j] = sym C1(q_s, e_j) = ½ ∂B1/∂q_j at q_s [kg·m²].
    eigenvalues : numpy.ndarray, shape (S, n)
        Eigenvalues of each B1, ascending [kg·m²].
    D_eigenbasis : numpy.ndarray, shape (S, n, n, n)
        Uᵀ D_j U with U the eigenvectors of B1 at the same sample [kg·m²].
    """

    q: np.ndarray
    B1: np.ndarray
    D: np.ndarray
    eigenvalues: np.ndarray = field(init=False, repr=False)
    D_eigenbasis: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        eigenvalues, vectors = np.linalg.eigh(self.B1)
        rotated = np.swapaxes(vectors, -1, -2)[:, None] @ self.D @ vectors[:, None]
        object.__setattr__(self, "eigenvalues", eigenvalues)
        object.__setattr__(self, "D_eigenbasis", rotated)

    def __len__(self) -> int:
        return int(self.q.shape[0])

    def subset(self, keep: np.ndarray) -> SampleSet:
        """The samples selected by ``keep`` (a boolean mask or indices), without recomputing.

        Parameters
        ----------
        keep : numpy.ndarray, shape (S,) of bool, or of int
            A mask over the samples, or their indices [index].
        """
        chosen = object.__new__(SampleSet)
        for name in ("q", "B1", "D", "eigenvalues", "D_eigenbasis"):
            object.__setattr__(chosen, name, getattr(self, name)[keep])
        return chosen


@dataclass(frozen=True)
class RobotBounds:
    """Bounds (3) and (4) of a robot over its joint range.

    Attributes
    ----------
    robot_name : str
        The robot's name.
    rigid_fingerprint : str
        :meth:`flexobs.ElasticRobot.rigid_fingerprint` of the robot (the bounds depend on the
        links only).
    joint_names : tuple of str
        Joints, in the order of q1.
    lower, upper : numpy.ndarray, shape (n,)
        The joint range the bounds hold over [rad or m].
    sampled : tuple of bool
        Per joint: whether its coordinate was sampled (False for root joints, held at 0).
    B1m, B1M : float
        Bounds (3) on the eigenvalues of B1 [kg·m²].
    C1M : float
        Bound (4), ‖C1(q1, v)‖ <= C1M ‖v‖ ([kg·m²/s] of C1 per [rad/s] of v: [kg·m²]).
    exact : bool
        Whether all three are exact (structure) rather than estimated (sampling).
    samples : int
        Number of configurations evaluated (0 when exact) [count].
    safety_margin : float
        Relative widening of the sampled extremes (module docstring) [-].
    seconds : float
        Time taken to compute the bounds [s].
    details : dict of str to BoundEstimate
        How each bound was obtained.
    box : str
        Where the joint range came from: ``"URDF limits"`` or ``"given"`` (``lower=``,
        ``upper=`` of :func:`robot_bounds`, with the URDF range where one was not given).
    sample_set : SampleSet or None
        The configurations evaluated, kept for the sharp certificate.
    """

    robot_name: str
    rigid_fingerprint: str
    joint_names: tuple
    lower: np.ndarray
    upper: np.ndarray
    sampled: tuple
    B1m: float
    B1M: float
    C1M: float
    exact: bool
    samples: int
    safety_margin: float
    seconds: float
    details: dict
    sample_set: SampleSet | None = field(default=None, repr=False, compare=False)
    box: str = "URDF limits"

    def describe(self) -> dict:
        """A JSON-serialisable description."""
        return {
            "robot_name": self.robot_name,
            "rigid_fingerprint": self.rigid_fingerprint,
            "joint_names": list(self.joint_names),
            "lower": self.lower.tolist(),
            "upper": self.upper.tolist(),
            "box": self.box,
            "sampled": list(self.sampled),
            "B1m": self.B1m,
            "B1M": self.B1M,
            "C1M": self.C1M,
            "exact": self.exact,
            "samples": self.samples,
            "safety_margin": self.safety_margin,
            "seconds": self.seconds,
            "details": {name: estimate.describe() for name, estimate in self.details.items()},
        }


# ---------------------------------------------------------------------------------- C1 in v
def coriolis_slices(robot: ElasticRobot, q1) -> np.ndarray:
    """C1(q1, e_j) for each unit vector e_j, shape (n, n, n) [kg·m²]; C1(q1, v) = Σ_j v_j C_j.

    Parameters
    ----------
    robot : ElasticRobot
        The robot.
    q1 : array_like, shape (n,)
        Link positions [rad].
    """
    return np.stack([robot.C1(q1, e) for e in np.eye(robot.nv)])


def coriolis_gain(slices: np.ndarray) -> np.ndarray:
    """Rigorous c with ‖Σ_j v_j C_j‖ <= c ‖v‖ for all v (module docstring).

    Parameters
    ----------
    slices : numpy.ndarray, shape (..., n, n, n)
        Matrices C_j (index -3), for instance :func:`coriolis_slices` [kg·m²].

    Returns
    -------
    numpy.ndarray, shape (...)
        min(sqrt(Σ_j ‖C_j‖²), sqrt(λM(G))), G_jk = ⟨C_j, C_k⟩_F.
    """
    spectral = np.linalg.norm(slices, 2, axis=(-2, -1))
    by_slices = np.sqrt(np.sum(spectral**2, axis=-1))
    gram = np.einsum("...jab,...kab->...jk", slices, slices)
    by_gram = np.sqrt(np.maximum(np.linalg.eigvalsh(gram)[..., -1], 0.0))
    return np.minimum(by_slices, by_gram)


# ---------------------------------------------------------------------------------- ranges
def joint_box(robot: ElasticRobot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The range each coordinate is sampled over, and which coordinates are sampled.

    Parameters
    ----------
    robot : ElasticRobot
        The robot.

    Returns
    -------
    lower, upper : numpy.ndarray, shape (n,)
        The range [rad or m]: URDF limits; a revolute joint over at most one full turn.
    sampled : numpy.ndarray of bool, shape (n,)
        False for root joints (parent: the fixed base), whose coordinate B1 and C1 ignore.

    Raises
    ------
    ModelError
        For a prismatic joint without finite limits (B1 may grow without bound along it).
    """
    lower, upper = robot.lower_limits, robot.upper_limits
    sampled = np.ones(robot.nv, dtype=bool)
    for joint in range(1, robot.model.njoints):
        index = robot.model.joints[joint].idx_q
        if robot.model.parents[joint] == 0:
            sampled[index] = False
        limited = _is_limit(lower[index]) and _is_limit(upper[index])
        if robot.joint_types[index] == "revolute":
            if not limited:
                lower[index], upper[index] = -math.pi, math.pi
            elif upper[index] - lower[index] > 2 * math.pi:
                upper[index] = lower[index] + 2 * math.pi
        elif not limited and sampled[index]:
            raise ModelError(
                f"joint {robot.joint_names[index]!r} of {robot.name!r} is prismatic without "
                f"finite limits ({lower[index]:.3g}, {upper[index]:.3g}); B1 may grow without "
                "bound along it, so no bound (3) exists: give the URDF limits"
            )
    return lower, upper, sampled


def _given_box(robot: ElasticRobot, lower, upper) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`joint_box` with ``lower`` and/or ``upper`` (n,) [rad or m] replacing its ends.

    A revolute coordinate whose given range is longer than a full turn is sampled over one
    full turn from its lower end (B1 and C1 are 2π-periodic in it).
    """
    try:
        default_lower, default_upper, sampled = joint_box(robot)
    except ModelError:
        if lower is None or upper is None:
            raise
        default_lower, default_upper = robot.lower_limits, robot.upper_limits
        sampled = np.array(_sampled_joints(robot))
    ends = []
    for name, value, default in (("lower", lower, default_lower), ("upper", upper, default_upper)):
        if value is None:
            ends.append(default)
            continue
        try:
            value = np.array(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ArgumentTypeError(f"{name} must be an array of numbers, got {value!r}") from exc
        if value.shape != (robot.nv,):
            raise ShapeError(
                f"{name} must have shape ({robot.nv},) (one value per joint of {robot.name!r}) "
                f"[rad or m], got shape {value.shape}"
            )
        if not np.all(np.isfinite(value)):
            raise ArgumentError(f"{name} must be finite [rad or m], got {value.tolist()}")
        ends.append(value)
    lower, upper = ends
    if np.any(lower > upper):
        j = int(np.flatnonzero(lower > upper)[0])
        raise ArgumentError(
            f"lower must not exceed upper: joint {robot.joint_names[j]!r} has lower "
            f"{lower[j]:.6g} > upper {upper[j]:.6g} [rad or m]"
        )
    lower, upper = lower.copy(), upper.copy()
    for j, kind in enumerate(robot.joint_types):
        if kind == "revolute" and upper[j] - lower[j] > 2 * math.pi:
            upper[j] = lower[j] + 2 * math.pi
    return lower, upper, sampled


def _sampled_joints(robot: ElasticRobot) -> tuple[bool, ...]:
    """Per coordinate: whether B1 and C1 depend on it (False for root joints)."""
    sampled = np.ones(robot.nv, dtype=bool)
    for joint in range(1, robot.model.njoints):
        if robot.model.parents[joint] == 0:
            sampled[robot.model.joints[joint].idx_q] = False
    return tuple(bool(s) for s in sampled)


def _is_limit(value: float) -> bool:
    """Whether a joint limit is a real one (Pinocchio writes ±DBL_MAX for "none")."""
    return math.isfinite(value) and abs(value) < _NO_LIMIT


def _configurations(lower, upper, sampled, samples: int, seed: int) -> np.ndarray:
    """Halton samples (scrambled, seeded) plus the corners of the sampled box, shape (S, n)."""
    n = lower.size
    free = np.flatnonzero(sampled)
    base = np.zeros(n)  # root joints held at 0
    points = np.tile(base, (samples, 1))
    unit = qmc.Halton(d=free.size, scramble=True, seed=seed).random(samples)
    points[:, free] = lower[free] + unit * (upper[free] - lower[free])
    if free.size <= _MAX_CORNER_DIMENSION:
        corners = np.array(np.meshgrid(*[(0.0, 1.0)] * free.size, indexing="ij"))
        corners = corners.reshape(free.size, -1).T
        extra = np.tile(base, (corners.shape[0], 1))
        extra[:, free] = lower[free] + corners * (upper[free] - lower[free])
        points = np.vstack([points, extra])
    return points


# ---------------------------------------------------------------------------------- bounds
def robot_bounds(
    robot: ElasticRobot,
    *,
    samples: int = 2000,
    seed: int = 0,
    safety_margin: float = SAFETY_MARGIN,
    lower=None,
    upper=None,
) -> RobotBounds:
    """B1m, B1M of (3) and C1M of (4) over the joint range (module docstring for the method).

    Results are cached per rigid-link fingerprint, joint range (the box actually used, given or
    not), ``samples``, ``seed`` and ``safety_margin``: a second call returns the same object.

    Parameters
    ----------
    robot : ElasticRobot
        The robot.
    samples : int
        Number of Halton configurations (corners of the box come on top) [-].
    seed : int
        Seed of the scrambled Halton sequence [-].
    safety_margin : float
        Relative widening of sampled extremes towards the safe side, >= 0 [-].
    lower, upper : array_like, shape (n,), optional
        A joint box of one's own [rad or m], replacing the URDF range's lower or upper ends
        (finite, lower <= upper; a revolute range beyond a full turn is cut to one turn).
        Root joints stay unsampled whatever the box. Recorded as ``box = "given"``.

    Returns
    -------
    RobotBounds

    Raises
    ------
    ArgumentTypeError
        If ``robot`` is not an ElasticRobot.
    ArgumentError
        If ``samples`` < 1, ``seed`` < 0 or ``safety_margin`` < 0, or for a ``lower`` above
        ``upper`` or a non-finite end.
    ShapeError
        For ``lower`` or ``upper`` not of shape (n,).
    ModelError
        For a prismatic joint without finite limits (and no box given for it).
    """
    if not isinstance(robot, ElasticRobot):
        raise ArgumentTypeError(f"robot must be an ElasticRobot, got {type(robot).__name__}")
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 1:
        raise ArgumentError(f"samples must be a whole number >= 1, got {samples!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ArgumentError(f"seed must be a whole number >= 0, got {seed!r}")
    safety_margin = as_number(safety_margin, "safety_margin")
    if safety_margin < 0:
        raise ArgumentError(f"safety_margin must be >= 0, got {safety_margin!r}")
    given = lower is not None or upper is not None
    if given:
        lower, upper, sampled = _given_box(robot, lower, upper)
    else:
        lower, upper, sampled = joint_box(robot)
    box = "given" if given else "URDF limits"
    key = (robot.rigid_fingerprint(), lower.tobytes(), upper.tobytes(), int(samples), int(seed),
           safety_margin, box)  # fmt: skip
    if key in _CACHE:
        return _CACHE[key]
    started = time.perf_counter()
    if not sampled.any():
        bounds = _exact_bounds(robot, lower, upper, sampled)
    else:
        bounds = _sampled_bounds(robot, lower, upper, sampled, int(samples), int(seed),
                                 safety_margin)  # fmt: skip
    bounds = _with_time(bounds, time.perf_counter() - started, box)
    _CACHE[key] = bounds
    return bounds


def _with_time(bounds: RobotBounds, seconds: float, box: str) -> RobotBounds:
    from dataclasses import replace

    return replace(bounds, seconds=seconds, box=box)


def _exact_bounds(robot, lower, upper, sampled) -> RobotBounds:
    """Every joint is a root joint: B1 constant, C1 = 0 (module docstring)."""
    q = np.zeros(robot.nv)
    B1 = robot.B1(q)
    eigenvalues = np.linalg.eigvalsh(B1)
    at = tuple(q.tolist())
    constant = "B1 is constant (every joint's parent is the fixed base)"
    details = {
        "B1m": BoundEstimate("B1m", float(eigenvalues[0]), True,
                             f"{constant}: its smallest eigenvalue", 0, float(eigenvalues[0]), at),
        "B1M": BoundEstimate("B1M", float(eigenvalues[-1]), True,
                             f"{constant}: its largest eigenvalue", 0, float(eigenvalues[-1]), at),
        "C1M": BoundEstimate("C1M", 0.0, True,
                             f"{constant}, so C1 = 0 by (2) and (5)", 0, 0.0, at),
    }  # fmt: skip
    D = np.zeros((1, robot.nv, robot.nv, robot.nv))  # sym C1 = ½ B1' = 0
    return RobotBounds(
        robot_name=robot.name,
        rigid_fingerprint=robot.rigid_fingerprint(),
        joint_names=robot.joint_names,
        lower=lower,
        upper=upper,
        sampled=tuple(bool(s) for s in sampled),
        B1m=details["B1m"].value,
        B1M=details["B1M"].value,
        C1M=0.0,
        exact=True,
        samples=0,
        safety_margin=0.0,
        seconds=0.0,
        details=details,
        sample_set=SampleSet(q[None, :].copy(), B1[None], D),
    )


def _evaluate(robot: ElasticRobot, q: np.ndarray):
    """B1(q), its extreme eigenvalues, the C1 slices' rigorous gain and sym C1 slices."""
    B1 = robot.B1(q)
    eigenvalues = np.linalg.eigvalsh(B1)
    slices = coriolis_slices(robot, q)
    return B1, eigenvalues, float(coriolis_gain(slices)), 0.5 * (slices + slices.transpose(0, 2, 1))


def local_minimum(
    function, starts: np.ndarray, lower, upper, sampled, *, tolerance=1e-10, evaluations=2000
) -> tuple[float, np.ndarray]:
    """Smallest ``function`` found by bounded Powell searches over the sampled coordinates.

    Parameters
    ----------
    function : callable
        q1 (n,) -> a number, the quantity to minimise.
    starts : numpy.ndarray, shape (m, n)
        Configurations to start the searches from [rad or m].
    lower, upper : numpy.ndarray, shape (n,)
        The search box [rad or m].
    sampled : numpy.ndarray of bool, shape (n,)
        Which coordinates are searched (the others stay at their start).
    tolerance : float
        Powell's relative ``ftol`` [-].
    evaluations : int
        Most function evaluations per search [count].
    """
    free = np.flatnonzero(sampled)
    best_value, best_q = math.inf, None
    for start in starts:
        template = start.copy()

        def objective(z, template=template):
            template[free] = z
            return function(template)

        result = minimize(
            objective,
            start[free],
            method="Powell",
            bounds=list(zip(lower[free], upper[free], strict=True)),
            options={"xtol": 1e-6, "ftol": tolerance, "maxfev": evaluations},
        )
        q = start.copy()
        q[free] = np.clip(result.x, lower[free], upper[free])
        value = function(q)
        if value < best_value:
            best_value, best_q = value, q
    return best_value, best_q


def _sampled_bounds(robot, lower, upper, sampled, samples, seed, margin) -> RobotBounds:
    q = _configurations(lower, upper, sampled, samples, seed)
    count = q.shape[0]
    n = robot.nv
    B1 = np.empty((count, n, n))
    D = np.empty((count, n, n, n))
    smallest = np.empty(count)
    largest = np.empty(count)
    gain = np.empty(count)
    for s in range(count):
        B1[s], eigenvalues, gain[s], D[s] = _evaluate(robot, q[s])
        smallest[s], largest[s] = eigenvalues[0], eigenvalues[-1]

    def worst(values: np.ndarray, sign: float) -> np.ndarray:
        return q[np.argsort(sign * values)[:REFINE_STARTS]]

    def min_eig(x):
        return float(np.linalg.eigvalsh(robot.B1(x))[0])

    def neg_max_eig(x):
        return -float(np.linalg.eigvalsh(robot.B1(x))[-1])

    def neg_gain(x):
        return -float(coriolis_gain(coriolis_slices(robot, x)))

    found = {}
    for name, function, values, sign in (
        ("B1m", min_eig, smallest, 1.0),
        ("B1M", neg_max_eig, largest, -1.0),
        ("C1M", neg_gain, gain, -1.0),
    ):
        refined, at = local_minimum(function, worst(values, sign), lower, upper, sampled)
        index = int(np.argmin(sign * values))
        sample_value = sign * values[index]
        if sample_value <= refined:
            refined, at = sample_value, q[index]
        found[name] = (sign * refined, at)
    # The refined configurations join the sample set used by the sharp certificate.
    extra = np.array([found[name][1] for name in found])
    for point in extra:
        B1_point, _, _, D_point = _evaluate(robot, point)
        B1 = np.concatenate([B1, B1_point[None]])
        D = np.concatenate([D, D_point[None]])
    q = np.vstack([q, extra])
    how = (
        f"{count} configurations (Halton, seed {seed}, plus box corners) and Powell searches "
        f"from the {REFINE_STARTS} worst"
    )
    B1m_found, B1M_found, C1M_found = (found[name][0] for name in ("B1m", "B1M", "C1M"))
    values = {
        "B1m": B1m_found / (1.0 + margin),
        "B1M": B1M_found * (1.0 + margin),
        "C1M": C1M_found * (1.0 + margin),
    }
    methods = {
        "B1m": f"smallest λm(B1) over {how}, divided by {1 + margin:g}",
        "B1M": f"largest λM(B1) over {how}, times {1 + margin:g}",
        "C1M": f"largest rigorous-in-v bound min(sqrt(Σ‖C1(q,e_j)‖²), sqrt(λM(G))) over {how}, "
        f"times {1 + margin:g}",
    }
    details = {
        name: BoundEstimate(name, float(values[name]), False, methods[name], count,
                            float(found[name][0]), tuple(np.asarray(found[name][1]).tolist()))
        for name in ("B1m", "B1M", "C1M")
    }  # fmt: skip
    if not values["B1m"] > 0:
        raise ModelError(
            f"robot {robot.name!r}: B1 is singular somewhere in the joint range (smallest "
            f"eigenvalue {B1m_found:.3g} at q1 = {found['B1m'][1]})"
        )
    return RobotBounds(
        robot_name=robot.name,
        rigid_fingerprint=robot.rigid_fingerprint(),
        joint_names=robot.joint_names,
        lower=lower,
        upper=upper,
        sampled=tuple(bool(s) for s in sampled),
        B1m=float(values["B1m"]),
        B1M=float(values["B1M"]),
        C1M=float(values["C1M"]),
        exact=False,
        samples=count,
        safety_margin=margin,
        seconds=0.0,
        details=details,
        sample_set=SampleSet(q, B1, D),
    )
