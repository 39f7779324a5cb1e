"""Tests of :class:`flexobs.ElasticRobot`: the rigid-link terms of model (1) and its loading.

Every identity is checked on hypothesis-drawn configurations within the joint limits (unbounded
joints within [-pi, pi]) and velocities in [-3, 3] rad/s (m/s for the Panda's fingers), on the
four robots of ``conftest.ALL_ROBOT_NAMES``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given
from hypothesis import strategies as st
from urdf_support import write_urdf  # beside this file

import flexobs
from flexobs import ElasticRobot

EPS = np.finfo(float).eps
GRAVITY = 9.81  # Pinocchio's default |g| [m/s²]
SPEED = 3.0  # velocity bound of the drawn states [rad/s]


# ---------------------------------------------------------------------------------- helpers
def configuration_box(robot: ElasticRobot) -> tuple[np.ndarray, np.ndarray]:
    """The box configurations are drawn from: the joint limits, [-pi, pi] where unbounded.

    Parameters
    ----------
    robot : ElasticRobot
        The robot.

    Returns
    -------
    lower, upper : numpy.ndarray
        Shape (n,) each [rad] or [m].
    """
    lower = np.where(np.isfinite(robot.lower_limits), robot.lower_limits, -math.pi)
    upper = np.where(np.isfinite(robot.upper_limits), robot.upper_limits, math.pi)
    return lower, upper


def draw_vector(data: st.DataObject, n: int, low: float, high: float) -> np.ndarray:
    """Draw a vector of ``n`` finite floats in [low, high].

    Parameters
    ----------
    data : hypothesis.strategies.DataObject
        The test's hypothesis data.
    n : int
        Length.
    low, high : float
        Bounds.

    Returns
    -------
    numpy.ndarray
        Shape (n,).
    """
    values = data.draw(
        st.lists(
            st.floats(low, high, allow_nan=False, allow_infinity=False), min_size=n, max_size=n
        )
    )
    return np.array(values, dtype=float)


def draw_configuration(data: st.DataObject, robot: ElasticRobot) -> np.ndarray:
    """Draw a configuration q1 within :func:`configuration_box`.

    Parameters
    ----------
    data : hypothesis.strategies.DataObject
        The test's hypothesis data.
    robot : ElasticRobot
        The robot.

    Returns
    -------
    numpy.ndarray
        Shape (n,) [rad] or [m].
    """
    lower, upper = configuration_box(robot)
    fractions = draw_vector(data, robot.nv, 0.0, 1.0)
    return lower + fractions * (upper - lower)


def draw_velocity(data: st.DataObject, robot: ElasticRobot) -> np.ndarray:
    """Draw a velocity in [-3, 3]^n [rad/s].

    Parameters
    ----------
    data : hypothesis.strategies.DataObject
        The test's hypothesis data.
    robot : ElasticRobot
        The robot.

    Returns
    -------
    numpy.ndarray
        Shape (n,).
    """
    return draw_vector(data, robot.nv, -SPEED, SPEED)


def inf_norm(*arrays: np.ndarray) -> float:
    """The largest absolute entry over all ``arrays``, at least 1 (a scale for tolerances).

    Parameters
    ----------
    *arrays : numpy.ndarray
        Any shapes.

    Returns
    -------
    float
    """
    return max([1.0] + [float(np.max(np.abs(a))) for a in arrays if np.size(a)])


def inertial(mass: float, com: tuple[float, float, float], ixx: float) -> str:
    """A URDF ``<inertial>`` element with inertia ``ixx`` about the x axis through the com.

    Parameters
    ----------
    mass : float
        [kg].
    com : tuple of float
        Centre of mass in the link frame [m].
    ixx : float
        Moment of inertia about the x axis through the centre of mass [kg·m²]; iyy and izz are
        set to arbitrary valid values, they play no part about an x-axis joint.

    Returns
    -------
    str
    """
    x, y, z = com
    return (
        f'<inertial><origin xyz="{x} {y} {z}" rpy="0 0 0"/><mass value="{mass}"/>'
        f'<inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{ixx + 0.01}" iyz="0" izz="0.01"/></inertial>'
    )


# ---------------------------------------------------------------------------------- B1, C1, h
@given(data=st.data())
def test_B1_is_symmetric_positive_definite(robot: ElasticRobot, data: st.DataObject) -> None:
    q = draw_configuration(data, robot)
    B1 = robot.B1(q)
    assert B1.shape == (robot.nv, robot.nv)
    # CRBA fills one triangle; any asymmetry beyond rounding would be a bug.
    np.testing.assert_allclose(B1, B1.T, rtol=0, atol=1e-12 * inf_norm(B1))
    assert np.linalg.eigvalsh(B1)[0] > 0


@given(data=st.data())
def test_B1_dot_minus_2_C1_is_skew_symmetric(robot: ElasticRobot, data: st.DataObject) -> None:
    q = draw_configuration(data, robot)
    v = draw_velocity(data, robot)
    B1 = robot.B1(q)
    # B1' along the motion by central differences in time, step e [s].
    # Error = truncation e²/6 |B1'''| + rounding ~eps |B1| / e. Scanning e on the UR5 and the
    # Panda gives truncation <= 140 e² max|B1| and rounding <= 6e-16 max|B1| / e, the sum
    # smallest near e = 1e-6 where it is <= 9e-10 max|B1|.
    e = 1e-6
    B1_dot = (robot.B1(q + e * v) - robot.B1(q - e * v)) / (2 * e)
    N = B1_dot - 2 * robot.C1(q, v)
    # 1e-8 max|B1|: ten times the finite-difference error bound above.
    np.testing.assert_allclose(N + N.T, 0.0, rtol=0, atol=1e-8 * inf_norm(B1))


@given(data=st.data())
def test_C1_is_symmetric_in_its_velocity_arguments(
    robot: ElasticRobot, data: st.DataObject
) -> None:
    """Property (5): C1(q, y) z = C1(q, z) y."""
    q = draw_configuration(data, robot)
    y = draw_velocity(data, robot)
    z = draw_velocity(data, robot)
    left = robot.C1(q, y) @ z
    right = robot.C1(q, z) @ y
    # Both sides are sums of n products of size max|B1| |y| |z| rounded independently, error
    # ~n eps of that (measured <= 2e-15 relative on the UR5 and Panda); 1e-12 is 100 times that.
    scale = inf_norm(robot.B1(q)) * inf_norm(y) * inf_norm(z)
    np.testing.assert_allclose(left, right, rtol=0, atol=1e-12 * scale)


@given(data=st.data())
def test_C1_v_plus_h_is_rnea_at_zero_acceleration(robot: ElasticRobot, data: st.DataObject) -> None:
    q = draw_configuration(data, robot)
    v = draw_velocity(data, robot)
    independent = robot.model.createData()
    expected = pin.rnea(robot.model, independent, q, v, np.zeros(robot.nv))
    from_matrix = robot.C1(q, v) @ v + robot.h(q)
    # Two different recursions over the same terms: ~n eps relative (measured <= 2e-15).
    atol = 1e-12 * inf_norm(expected)
    np.testing.assert_allclose(from_matrix, expected, rtol=0, atol=atol)
    np.testing.assert_allclose(robot.coriolis(q, v) + robot.h(q), expected, rtol=0, atol=atol)
    np.testing.assert_allclose(robot.rnea(q, v, np.zeros(robot.nv)), expected, rtol=0, atol=atol)


def fd_tolerance(B1: np.ndarray, acceleration: np.ndarray, *torques: np.ndarray) -> float:
    """Absolute tolerance for comparing two solutions of B1 a = tau - C1 v - h.

    A backward-stable solve has error ~ eps (cond(B1) |a| + |B1⁻¹| |rhs terms|); the second term
    is the rounding of the right-hand side, amplified by B1⁻¹. The factor 100 covers the
    constants of ABA and LU (the measured ratio is <= 6).

    Parameters
    ----------
    B1 : numpy.ndarray
        Mass matrix, shape (n, n).
    acceleration : numpy.ndarray
        Reference solution, shape (n,).
    *torques : numpy.ndarray
        The terms summed on the right-hand side, each shape (n,).

    Returns
    -------
    float
    """
    condition = np.linalg.cond(B1)
    inverse_norm = np.linalg.norm(np.linalg.inv(B1), 2)
    torque_scale = sum(float(np.max(np.abs(t))) for t in torques)
    return 100 * EPS * (condition * inf_norm(acceleration) + inverse_norm * torque_scale)


@given(data=st.data())
def test_fd_solves_the_link_equation(robot: ElasticRobot, data: st.DataObject) -> None:
    q = draw_configuration(data, robot)
    v = draw_velocity(data, robot)
    tau = draw_vector(data, robot.nv, -50.0, 50.0)
    B1 = robot.B1(q)
    coriolis = robot.C1(q, v) @ v
    gravity = robot.h(q)
    expected = np.linalg.solve(B1, tau - coriolis - gravity)
    tolerance = fd_tolerance(B1, expected, tau, coriolis, gravity)  # see fd_tolerance
    np.testing.assert_allclose(robot.fd(q, v, tau), expected, rtol=0, atol=tolerance)


@given(data=st.data())
def test_plant_derivative_is_model_1(robot: ElasticRobot, data: st.DataObject) -> None:
    q1 = draw_configuration(data, robot)
    v1 = draw_velocity(data, robot)
    q2 = q1 + draw_vector(data, robot.nv, -0.1, 0.1)  # spring deflections [rad]
    v2 = draw_velocity(data, robot)
    u = draw_vector(data, robot.nv, -50.0, 50.0)
    state = np.concatenate([q1, v1, q2, v2])

    derivative = robot.plant_derivative(state, u)

    n = robot.nv
    spring = robot.K @ (q1 - q2)
    B1 = robot.B1(q1)
    coriolis = robot.C1(q1, v1) @ v1
    gravity = robot.h(q1)
    link_acceleration = np.linalg.solve(B1, -spring - coriolis - gravity)  # (1), links
    rotor_acceleration = np.linalg.solve(robot.B3, u + spring)  # (1), rotors
    # Velocities are copied.
    np.testing.assert_array_equal(derivative[:n], v1)
    np.testing.assert_array_equal(derivative[2 * n : 3 * n], v2)
    tolerance = fd_tolerance(B1, link_acceleration, spring, coriolis, gravity)
    np.testing.assert_allclose(derivative[n : 2 * n], link_acceleration, rtol=0, atol=tolerance)
    # Division by a diagonal vs multiplication by its reciprocals: a few ulp of the result.
    np.testing.assert_allclose(derivative[3 * n :], rotor_acceleration, rtol=1e-14, atol=0)

    out = np.full(4 * n, np.nan)
    returned = robot.plant_derivative(state, u, out=out)
    assert returned is out
    np.testing.assert_array_equal(out, derivative)  # same arithmetic, same bits


# ---------------------------------------------------------------------------------- Example 1
@given(q=st.floats(-2 * math.pi, 2 * math.pi, allow_nan=False))
def test_pendulum_is_example_1(pendulum: ElasticRobot, q: float) -> None:
    # J_L = 0.15 + 1 kg · (0.5 m)² = 0.4 kg·m²; CRBA rotates O(1) numbers, a few roundings of
    # ~1e-16 each, so 1e-12 absolute leaves four orders of margin.
    np.testing.assert_allclose(pendulum.B1([q]), [[0.4]], rtol=0, atol=1e-12)
    # h = ½ m g l sin q = 0.5 · 1 · 9.81 · sin q [N·m]; values <= 4.9, same rounding argument.
    np.testing.assert_allclose(
        pendulum.h([q]), [0.5 * 1.0 * GRAVITY * math.sin(q)], rtol=0, atol=1e-12
    )
    np.testing.assert_array_equal(pendulum.K, [[100.0]])
    np.testing.assert_array_equal(pendulum.B3, [[0.02]])


# ---------------------------------------------------------------------------------- armature
@pytest.mark.parametrize("name", ["pendulum", "ur5"])
@given(data=st.data())
def test_armature_does_not_leak_into_B1(
    request: pytest.FixtureRequest, name: str, data: st.DataObject
) -> None:
    reference: ElasticRobot = request.getfixturevalue(name)
    with_armature = pin.Model(reference.model)
    with_armature.armature[:] = 0.7
    with_armature.rotorInertia[:] = 0.3
    q = draw_configuration(data, reference)
    v = draw_velocity(data, reference)
    tau = draw_vector(data, reference.nv, -50.0, 50.0)

    # Precondition: Pinocchio itself does add the armature to the mass matrix.
    raw = pin.crba(with_armature, with_armature.createData(), q)
    raw = np.triu(raw) + np.triu(raw, 1).T
    # Same CRBA plus 0.7 on the diagonal, rounding of O(max|B1|) numbers.
    np.testing.assert_allclose(
        raw - reference.B1(q), 0.7 * np.eye(reference.nv), rtol=0, atol=1e-12 * inf_norm(raw)
    )

    robot = ElasticRobot(with_armature, reference.K, reference.rotor_inertia)
    # After zeroing, the model equals the reference one: same arithmetic, same bits.
    np.testing.assert_array_equal(robot.B1(q), reference.B1(q))
    np.testing.assert_array_equal(robot.fd(q, v, tau), reference.fd(q, v, tau))
    np.testing.assert_array_equal(robot.rnea(q, v, tau), reference.rnea(q, v, tau))
    assert robot.fingerprint() == reference.fingerprint()
    # The caller's model is copied, not changed.
    np.testing.assert_array_equal(with_armature.armature, 0.7)


# ---------------------------------------------------------------------------------- URDF forms
# Two links swinging about x in the y-z plane: a planar double pendulum (lengths [m], masses
# [kg], inertias about the com [kg·m²]).
M1, A1, L1, I1 = 2.0, 0.3, 0.7, 0.05
M2, A2, I2 = 1.5, 0.25, 0.02


@pytest.fixture(scope="module")
def continuous_robot(tmp_path_factory: pytest.TempPathFactory) -> ElasticRobot:
    """A double pendulum whose first joint is ``continuous`` and second ``revolute``."""
    body = f"""
  <link name="base_link"/>
  <joint name="spin" type="continuous">
    <parent link="base_link"/><child link="upper"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
  </joint>
  <link name="upper">{inertial(M1, (0, 0, -A1), I1)}</link>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="lower"/>
    <origin xyz="0 0 {-L1}" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-2" upper="2" effort="10" velocity="5"/>
  </joint>
  <link name="lower">{inertial(M2, (0, 0, -A2), I2)}</link>"""
    path = write_urdf(tmp_path_factory.mktemp("continuous") / "double.urdf", body)
    return ElasticRobot.from_urdf(path, stiffness=200.0, rotor_inertia=0.1)


def test_continuous_joint_is_one_unbounded_coordinate(continuous_robot: ElasticRobot) -> None:
    robot = continuous_robot
    assert (robot.nv, robot.model.nq) == (2, 2)
    assert robot.joint_names == ("spin", "elbow")
    assert robot.joint_types == ("revolute", "revolute")
    np.testing.assert_array_equal(robot.lower_limits, [-math.inf, -2.0])
    np.testing.assert_array_equal(robot.upper_limits, [math.inf, 2.0])


@given(
    q1=st.floats(-10.0, 10.0, allow_nan=False),  # beyond ±pi: the joint has no limits
    q2=st.floats(-2.0, 2.0, allow_nan=False),
)
def test_continuous_joint_dynamics_are_analytic(
    continuous_robot: ElasticRobot, q1: float, q2: float
) -> None:
    q = np.array([q1, q2])
    # Potential m g z with z = -a cos(angle): h = dV/dq.
    h_expected = GRAVITY * np.array(
        [
            M1 * A1 * math.sin(q1) + M2 * (L1 * math.sin(q1) + A2 * math.sin(q1 + q2)),
            M2 * A2 * math.sin(q1 + q2),
        ]
    )
    b22 = I2 + M2 * A2**2
    b12 = b22 + M2 * L1 * A2 * math.cos(q2)
    b11 = I1 + M1 * A1**2 + I2 + M2 * (L1**2 + A2**2 + 2 * L1 * A2 * math.cos(q2))
    # O(10) numbers through a few products: rounding ~1e-15; 1e-12 absolute is ample.
    np.testing.assert_allclose(continuous_robot.h(q), h_expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(continuous_robot.B1(q), [[b11, b12], [b12, b22]], rtol=0, atol=1e-12)


def test_fixed_joint_is_folded_into_its_parent(tmp_path: Path) -> None:
    tilt = 0.4  # rotation of the fixed joint about x [rad]
    length, m_tip, b_tip, i_tip = 0.8, 0.6, 0.2, 0.004
    body = f"""
  <link name="base_link"/>
  <joint name="swing" type="revolute">
    <parent link="base_link"/><child link="arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="5"/>
  </joint>
  <link name="arm">{inertial(M1, (0, 0, -A1), I1)}</link>
  <joint name="weld" type="fixed">
    <parent link="arm"/><child link="tip"/>
    <origin xyz="0 0 {-length}" rpy="{tilt} 0 0"/>
  </joint>
  <link name="tip">{inertial(m_tip, (0, 0, -b_tip), i_tip)}</link>"""
    robot = ElasticRobot.from_urdf(
        write_urdf(tmp_path / "welded.urdf", body), stiffness=50.0, rotor_inertia=0.01
    )
    assert robot.nv == 1
    assert robot.joint_names == ("swing",)

    # Tip com in the arm frame: (0, 0, -length) + R_x(tilt) (0, 0, -b_tip).
    py = b_tip * math.sin(tilt)
    pz = -length - b_tip * math.cos(tilt)
    b1 = I1 + M1 * A1**2 + i_tip + m_tip * (py**2 + pz**2)
    rng = np.random.default_rng(20240601)
    for q in rng.uniform(-3.0, 3.0, size=20):
        h = GRAVITY * (M1 * A1 * math.sin(q) + m_tip * (py * math.cos(q) - pz * math.sin(q)))
        # O(1) numbers, a few roundings: 1e-12 absolute leaves four orders of margin.
        np.testing.assert_allclose(robot.B1([q]), [[b1]], rtol=0, atol=1e-12)
        np.testing.assert_allclose(robot.h([q]), [h], rtol=0, atol=1e-12)


# ---------------------------------------------------------------------------------- K and B3
def test_stiffness_and_rotor_inertia_forms(ur5: ElasticRobot) -> None:
    names = ur5.joint_names
    values = np.array([900.0, 800.0, 700.0, 600.0, 500.0, 400.0])

    scalar = ElasticRobot(ur5.model, 1234.0, 0.25)
    np.testing.assert_array_equal(scalar.K, 1234.0 * np.eye(6))
    np.testing.assert_array_equal(scalar.B3, 0.25 * np.eye(6))
    np.testing.assert_array_equal(scalar.rotor_inertia, np.full(6, 0.25))

    vector = ElasticRobot(ur5.model, values, values / 1000)
    np.testing.assert_array_equal(vector.K, np.diag(values))
    np.testing.assert_array_equal(vector.B3, np.diag(values / 1000))

    # A mapping in reverse joint order still lands in joint order.
    mapping = ElasticRobot(
        ur5.model,
        {name: float(k) for name, k in reversed(list(zip(names, values, strict=True)))},
        {name: float(k) / 1000 for name, k in reversed(list(zip(names, values, strict=True)))},
    )
    np.testing.assert_array_equal(mapping.K, np.diag(values))
    np.testing.assert_array_equal(mapping.B3, np.diag(values / 1000))

    rng = np.random.default_rng(7)
    root = rng.normal(size=(6, 6))
    K = root @ root.T * 100 + 500 * np.eye(6)  # symmetric positive definite, coupled
    K = 0.5 * (K + K.T)
    matrix = ElasticRobot(ur5.model, K, 0.25)
    np.testing.assert_array_equal(matrix.K, K)
    assert "off-diagonal" in matrix.table()


@given(data=st.data())
def test_coupled_stiffness_enters_plant_derivative(ur5: ElasticRobot, data: st.DataObject) -> None:
    rng = np.random.default_rng(11)
    root = rng.normal(size=(6, 6))
    K = root @ root.T * 100 + 500 * np.eye(6)
    K = 0.5 * (K + K.T)
    robot = ElasticRobot(ur5.model, K, [0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    q1 = draw_configuration(data, robot)
    v1 = draw_velocity(data, robot)
    q2 = q1 + draw_vector(data, 6, -0.1, 0.1)
    v2 = draw_velocity(data, robot)
    u = draw_vector(data, 6, -50.0, 50.0)

    derivative = robot.plant_derivative(np.concatenate([q1, v1, q2, v2]), u)

    spring = K @ (q1 - q2)  # not diag(K) * (q1 - q2)
    B1 = robot.B1(q1)
    coriolis = robot.C1(q1, v1) @ v1
    gravity = robot.h(q1)
    link_acceleration = np.linalg.solve(B1, -spring - coriolis - gravity)
    tolerance = fd_tolerance(B1, link_acceleration, spring, coriolis, gravity)
    np.testing.assert_allclose(derivative[6:12], link_acceleration, rtol=0, atol=tolerance)
    # Division by a diagonal vs multiplication by its reciprocals, and two matrix-vector
    # products that may sum in another order: a few ulp of |u| + |K (q1 - q2)|.
    np.testing.assert_allclose(
        derivative[18:],
        (u + spring) / robot.rotor_inertia,
        rtol=0,
        atol=16 * EPS * inf_norm(u, spring) / robot.rotor_inertia.min(),
    )


# ---------------------------------------------------------------------------------- fingerprint
def test_fingerprint_is_stable_across_loads() -> None:
    first = flexobs.models.example_robot("ur5", stiffness=1000.0, rotor_inertia=0.5)
    second = flexobs.models.example_robot("ur5", stiffness=1000.0, rotor_inertia=0.5)
    assert first.fingerprint() == second.fingerprint()
    assert flexobs.models.elastic_pendulum().fingerprint() == (
        flexobs.models.elastic_pendulum().fingerprint()
    )


def test_fingerprint_changes_with_the_elastic_layer(ur5: ElasticRobot) -> None:
    base = ElasticRobot(ur5.model, 1000.0, 0.5).fingerprint()
    stiffer = ElasticRobot(ur5.model, 1000.5, 0.5).fingerprint()
    one_joint = ElasticRobot(ur5.model, [1000.0] * 5 + [1001.0], 0.5).fingerprint()
    coupled_K = 1000.0 * np.eye(6)
    coupled_K[0, 1] = coupled_K[1, 0] = 1.0
    coupled = ElasticRobot(ur5.model, coupled_K, 0.5).fingerprint()
    heavier_rotor = ElasticRobot(ur5.model, 1000.0, 0.51).fingerprint()
    fingerprints = [base, stiffer, one_joint, coupled, heavier_rotor]
    assert len(set(fingerprints)) == len(fingerprints)
    assert ElasticRobot(ur5.model, 1000.0, 0.5).fingerprint() == base


def test_fingerprint_changes_with_an_unaligned_joint_axis(tmp_path: Path) -> None:
    """Robots that differ only in the axis of a RevoluteUnaligned joint have other dynamics.

    Checks that the fingerprint tells them apart: it must hash the joint's axis, not only the
    joint type's short name.
    """
    robots = []
    for index, axis in enumerate(["0 0.6 0.8", "0 0.8 0.6"]):
        body = f"""
  <link name="base_link"/>
  <joint name="j1" type="revolute">
    <parent link="base_link"/><child link="l1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="{axis}"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
  <link name="l1">{inertial(2.0, (0.3, 0.1, -0.5), 0.1)}</link>"""
        path = write_urdf(tmp_path / f"axis{index}.urdf", body)
        robots.append(ElasticRobot.from_urdf(path, stiffness=100.0, rotor_inertia=1.0))
    first, second = robots
    assert first.model.joints[1].shortname() == "JointModelRevoluteUnaligned"
    # Precondition: the dynamics differ (B1 = 0.7328 vs 0.8392 kg·m² at q = 0).
    assert abs(first.B1([0.0])[0, 0] - second.B1([0.0])[0, 0]) > 0.1
    assert first.fingerprint() != second.fingerprint()


def test_table_lists_each_coupling_with_its_units(panda: ElasticRobot) -> None:
    K = np.diag(np.full(panda.nv, 1000.0))
    K[0, 2] = K[2, 0] = 25.0  # revolute - revolute
    K[6, 7] = K[7, 6] = 4.0  # revolute joint 7 - prismatic finger
    table = ElasticRobot(panda.model, K, 0.5, name="panda").table().splitlines()
    names = panda.joint_names
    assert table[-3:] == [
        "stiffness matrix K has off-diagonal coupling terms:",
        f"  K[{names[0]}, {names[2]}] = 25 N·m/rad",
        f"  K[{names[6]}, {names[7]}] = 4 N·m/m",
    ]
    assert table[1] == "source: a pinocchio.Model in memory"


def test_rest_state_is_an_equilibrium_of_model_1():
    # A full, coupled K: at rest_state with its torque the plant (1) does not move at all.
    robot = flexobs.models.load("puma560")
    coupled = flexobs.ElasticRobot(robot.model, _coupling(robot.K), robot.rotor_inertia)
    q1 = np.array([0.3, -0.7, 1.1, 0.2, -0.4, 0.9])
    state, u = coupled.rest_state(q1)
    np.testing.assert_array_equal(state[0], q1)
    np.testing.assert_array_equal(state[[1, 3]], 0.0)
    # Tolerance: rounding of forces up to 40 N·m against accelerations of links down to 1e-5
    # kg·m² inertia gives ~1e-9 rad/s².
    np.testing.assert_allclose(coupled.plant_derivative(state.reshape(-1), u), 0.0, atol=1e-8)
    np.testing.assert_allclose(u, coupled.K @ (state[2] - state[0]), rtol=1e-12, atol=1e-12)


def _coupling(K):
    """K made fully coupled: D (0.8 I + 0.2 11ᵀ) D with D² its diagonal, still SPD."""
    d = np.sqrt(np.diag(K))
    return K + 0.2 * (np.outer(d, d) - np.diag(d**2))
