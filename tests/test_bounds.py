"""Robot bounds (3) and (4): exact values where the structure gives them, estimates on the safe
side of dense independent sampling, and the identities the bounds and the sharp certificate
rest on (B1 and C1 ignore a root joint's angle, C1 is linear in v, sym C1 = ½ B1').
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import flexobs
from flexobs.errors import ArgumentError, ArgumentTypeError, ModelError
from flexobs.theory import robot_bounds
from flexobs.theory.bounds import coriolis_gain, coriolis_slices, joint_box

SEEDS = st.integers(0, 2**32 - 1)
FD_STEP = 1e-6  # central-difference step for ∂B1/∂q_j [rad]


def random_configuration(rng: np.random.Generator, robot) -> np.ndarray:
    """A configuration drawn uniformly over the box the bounds hold over, shape (n,)."""
    lower, upper, _ = joint_box(robot)
    return rng.uniform(lower, upper)


def two_link_model(second: str) -> pin.Model:
    """A revolute root joint carrying a second joint ("RZ" root-parented or "PX" chained)."""
    model = pin.Model()
    first = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "j1")
    model.appendBodyToJoint(first, pin.Inertia.FromBox(1.0, 0.1, 0.1, 0.5), pin.SE3.Identity())
    offset = pin.SE3(np.eye(3), np.array([0.5, 0.0, 0.0]))
    if second == "RZ":  # a second root joint: two independent pendulums
        joint = model.addJoint(0, pin.JointModelRY(), offset, "j2")
    else:  # a prismatic joint on the first link, without limits
        joint = model.addJoint(first, pin.JointModelPX(), offset, "j2")
    model.appendBodyToJoint(joint, pin.Inertia.FromBox(2.0, 0.1, 0.3, 0.1), pin.SE3.Identity())
    return model


# ---------------------------------------------------------------------------------- exact
def test_pendulum_bounds_are_exact(pendulum) -> None:
    bounds = robot_bounds(pendulum)
    # J_L = 0.4 kg·m² of Example 1; the URDF gives it to rounding.
    assert bounds.B1m == pytest.approx(0.4, rel=1e-12)
    assert bounds.B1M == pytest.approx(0.4, rel=1e-12)
    assert bounds.C1M == 0.0
    assert bounds.exact and bounds.samples == 0
    assert all(detail.exact for detail in bounds.details.values())
    assert "constant" in bounds.details["C1M"].method
    # ... and they are the exact extremes: B1 and C1 at any angle.
    rng = np.random.default_rng(1)
    for q in rng.uniform(-np.pi, np.pi, (20, 1)):
        assert pendulum.B1(q)[0, 0] == pytest.approx(0.4, rel=1e-12)
        assert pendulum.C1(q, rng.normal(size=1))[0, 0] == 0.0


def test_two_root_joints_give_exact_constant_bounds() -> None:
    robot = flexobs.ElasticRobot(two_link_model("RZ"), 100.0, 0.1)
    bounds = robot_bounds(robot)
    assert bounds.exact and bounds.C1M == 0.0
    eigenvalues = np.linalg.eigvalsh(robot.B1(np.zeros(2)))
    assert (bounds.B1m, bounds.B1M) == (eigenvalues[0], eigenvalues[-1])
    rng = np.random.default_rng(2)
    for _ in range(20):  # B1 constant, C1 zero: the structure the exact branch relies on
        q, v = rng.uniform(-np.pi, np.pi, 2), rng.normal(size=2)
        np.testing.assert_allclose(robot.B1(q), robot.B1(np.zeros(2)), rtol=0, atol=1e-14)
        np.testing.assert_allclose(robot.C1(q, v), 0.0, rtol=0, atol=1e-14)


# ---------------------------------------------------------------------------------- identities
@pytest.mark.parametrize("name", ["puma", "ur5", "panda"])
@given(seed=SEEDS)
@settings(max_examples=20)
def test_root_joint_angle_changes_neither_B1_nor_C1(
    request: pytest.FixtureRequest, name: str, seed: int
) -> None:
    robot = request.getfixturevalue(name)
    rng = np.random.default_rng(seed)
    q = random_configuration(rng, robot)
    v = rng.normal(size=robot.nv)
    _, _, sampled = joint_box(robot)
    shifted = q.copy()
    shifted[~sampled] += rng.uniform(-3.0, 3.0, (~sampled).sum())
    scale = np.max(np.abs(robot.B1(q)))
    # rounding of CRBA and of the Coriolis matrix, relative to the largest entry of B1 (1e-15
    # measured); C1 is compared per unit speed.
    np.testing.assert_allclose(robot.B1(shifted), robot.B1(q), rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(robot.C1(shifted, v), robot.C1(q, v), rtol=0,
                               atol=1e-12 * scale * (1 + np.linalg.norm(v)))  # fmt: skip


@pytest.mark.parametrize("name", ["puma", "ur5"])
@given(seed=SEEDS)
@settings(max_examples=20)
def test_coriolis_matrix_is_linear_in_v_and_its_symmetric_part_is_half_B1_dot(
    request: pytest.FixtureRequest, name: str, seed: int
) -> None:
    """C1(q, v) = Σ_j v_j C1(q, e_j), and sym C1(q, v) = ½ B1'(q, v) (skew symmetry of
    B1' - 2 C1), the identity the sharp certificate uses, against central differences of B1."""
    robot = request.getfixturevalue(name)
    rng = np.random.default_rng(seed)
    q = random_configuration(rng, robot)
    v = rng.normal(size=robot.nv)
    slices = coriolis_slices(robot, q)
    C1 = robot.C1(q, v)
    scale = np.max(np.abs(robot.B1(q)))
    np.testing.assert_allclose(np.tensordot(v, slices, 1), C1, rtol=0,
                               atol=1e-12 * scale * np.linalg.norm(v))  # rounding  # fmt: skip
    B1_dot = (robot.B1(q + FD_STEP * v) - robot.B1(q - FD_STEP * v)) / (2 * FD_STEP)
    # Truncation plus rounding of the difference quotient: <= 9e-10 max|B1| per entry for
    # |v| <= 3 (test_lyapunov), scaled here by |v|; 1e-8 is ten times that.
    np.testing.assert_allclose(0.5 * (C1 + C1.T), 0.5 * B1_dot, rtol=0,
                               atol=1e-8 * scale * max(1.0, np.linalg.norm(v)))  # fmt: skip


@pytest.mark.parametrize("name", ["puma", "ur5"])
@given(seed=SEEDS)
@settings(max_examples=30)
def test_coriolis_gain_bounds_every_direction(
    request: pytest.FixtureRequest, name: str, seed: int
) -> None:
    """‖C1(q, v)‖ <= c(q) ‖v‖ for the rigorous-in-v bound, and c(q) is at most sqrt(n) times
    the norm reached in the worst coordinate direction (each of its two forms is)."""
    robot = request.getfixturevalue(name)
    rng = np.random.default_rng(seed)
    q = random_configuration(rng, robot)
    slices = coriolis_slices(robot, q)
    gain = float(coriolis_gain(slices))
    for v in rng.normal(size=(20, robot.nv)):
        norm = np.linalg.norm(robot.C1(q, v), 2)
        assert norm <= gain * np.linalg.norm(v) * (1 + 1e-12)  # rounding of the norms
    worst_axis = max(np.linalg.norm(c, 2) for c in slices)
    assert gain <= np.sqrt(robot.nv) * worst_axis * (1 + 1e-12)


# ---------------------------------------------------------------------------------- estimates
def test_puma_bounds_are_safe_against_dense_independent_sampling(puma) -> None:
    bounds = robot_bounds(puma)
    assert not bounds.exact and bounds.samples >= 2000
    assert bounds.sampled == (False, True, True, True, True, True)  # joint 1 is the root
    assert all("configurations" in d.method for d in bounds.details.values())
    # 20 000 configurations drawn uniformly (another generator than the Halton sequence used),
    # with a random speed direction each.
    rng = np.random.default_rng(12345)
    lower, upper, _ = joint_box(puma)
    smallest, largest, coriolis, gain = np.inf, 0.0, 0.0, 0.0
    for q in rng.uniform(lower, upper, (20000, puma.nv)):
        eigenvalues = np.linalg.eigvalsh(puma.B1(q))
        smallest, largest = min(smallest, eigenvalues[0]), max(largest, eigenvalues[-1])
        v = rng.normal(size=puma.nv)
        coriolis = max(coriolis, np.linalg.norm(puma.C1(q, v), 2) / np.linalg.norm(v))
    for q in rng.uniform(lower, upper, (2000, puma.nv)):
        gain = max(gain, float(coriolis_gain(coriolis_slices(puma, q))))
    assert bounds.B1m <= smallest
    assert bounds.B1M >= largest
    assert bounds.C1M >= coriolis and bounds.C1M >= gain
    # The margin, not luck, makes them safe: the extremes found before widening are within
    # 1 % of the dense sampling's (measured: B1m and B1M found beyond the dense sampling's
    # extremes, C1M 0.07 % short of it).
    assert bounds.details["B1m"].extreme <= smallest * 1.01
    assert bounds.details["B1M"].extreme >= largest * 0.99
    assert bounds.details["C1M"].extreme >= gain * 0.99
    # The PUMA's wrist: B1m of order 1e-5 kg·m².
    assert 1e-5 < bounds.B1m < 1e-4


def test_bounds_are_cached_per_robot(puma) -> None:
    first = robot_bounds(puma)
    assert robot_bounds(flexobs.models.puma560()) is first  # same links, same fingerprint
    assert robot_bounds(puma, seed=1) is not first


def test_describe_is_json(puma) -> None:
    import json

    text = json.dumps(robot_bounds(puma).describe(), allow_nan=False)
    assert '"exact": false' in text


# ---------------------------------------------------------------------------------- refusals
def test_bad_input() -> None:
    robot = flexobs.models.elastic_pendulum()
    with pytest.raises(ArgumentTypeError, match="robot must be an ElasticRobot"):
        robot_bounds("puma560")
    with pytest.raises(ArgumentError, match="samples must be a whole number >= 1, got 0"):
        robot_bounds(robot, samples=0)
    with pytest.raises(ArgumentError, match="seed must be a whole number >= 0, got -1"):
        robot_bounds(robot, seed=-1)
    with pytest.raises(ArgumentError, match="safety_margin must be >= 0, got -0.1"):
        robot_bounds(robot, safety_margin=-0.1)
    unlimited = flexobs.ElasticRobot(two_link_model("PX"), 100.0, 0.1)
    with pytest.raises(ModelError, match="'j2' .* prismatic without finite limits"):
        robot_bounds(unlimited)


# ---------------------------------------------------------------------------------- own box
def test_bounds_over_a_given_box_hold_there_and_are_cached_by_it(puma) -> None:
    lower, upper, _ = joint_box(puma)
    wide = upper.copy()
    wide[1] = 1.2  # joint 2 beyond its URDF upper limit 0.785 rad
    bounds = robot_bounds(puma, samples=500, upper=wide)
    assert bounds.box == "given" and robot_bounds(puma).box == "URDF limits"
    np.testing.assert_array_equal(bounds.lower, lower)  # not given: the URDF's
    np.testing.assert_array_equal(bounds.upper, wide)
    described = bounds.describe()
    assert described["box"] == "given" and described["upper"][1] == 1.2
    assert robot_bounds(puma, samples=500, upper=wide) is bounds  # the box is in the key
    assert robot_bounds(puma, samples=500) is not bounds
    other = wide.copy()
    other[1] = 1.1
    assert robot_bounds(puma, samples=500, upper=other).upper[1] == 1.1
    # Safe over that box: 3000 uniform configurations of it (another generator) with a random
    # speed direction each, at least 100 of them beyond the URDF range of joint 2.
    rng = np.random.default_rng(7)
    q = rng.uniform(lower, wide, (3000, puma.nv))
    assert np.count_nonzero(q[:, 1] > upper[1]) > 100
    for point in q:
        eigenvalues = np.linalg.eigvalsh(puma.B1(point))
        assert bounds.B1m <= eigenvalues[0] and eigenvalues[-1] <= bounds.B1M
        v = rng.normal(size=puma.nv)
        assert np.linalg.norm(puma.C1(point, v), 2) <= bounds.C1M * np.linalg.norm(v)
    # A revolute range beyond a full turn is one turn, from its lower end.
    turn = robot_bounds(puma, samples=50, lower=np.full(6, -4.0), upper=np.full(6, 4.0))
    np.testing.assert_allclose(turn.upper, -4.0 + 2 * np.pi, rtol=0, atol=1e-15)


def test_a_given_box_is_checked(puma) -> None:
    with pytest.raises(flexobs.errors.ShapeError, match=r"lower must have shape \(6,\)"):
        robot_bounds(puma, lower=np.zeros(5))
    with pytest.raises(ArgumentError, match="upper must be finite"):
        robot_bounds(puma, upper=np.full(6, np.inf))
    with pytest.raises(ArgumentError, match="lower must not exceed upper: joint .* 1 > upper 0"):
        robot_bounds(puma, lower=np.ones(6), upper=np.zeros(6))
    # the unlimited prismatic joint takes its range from the box
    unlimited = flexobs.ElasticRobot(two_link_model("PX"), 100.0, 0.1)
    bounds = robot_bounds(unlimited, samples=50, lower=[-1.0, -0.5], upper=[1.0, 0.5])
    assert bounds.upper.tolist() == [1.0, 0.5] and bounds.sampled == (False, True)
