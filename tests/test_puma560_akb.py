"""Check ``urdf/puma560.urdf`` against the independent AKB reference model.

The reference (``tests/akb_puma560.py``) is a pure-numpy Newton-Euler
implementation written directly from the Armstrong-Khatib-Burdick modified-DH
table; the URDF is evaluated with Pinocchio. Agreement at many random
configurations means that the URDF reproduces the table (frames, joint
directions, masses, centres of mass, inertias) and that the quantities the
observer needs -- B1(q), h(q), C1(q, v) v -- are the ones of the paper.

The model under test is ``flexobs.models.puma560()``, the package's
``ElasticRobot`` loaded from the bundled URDF.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg

import flexobs
from flexobs.model.elastic_params import tomllib

TESTS_DIR = Path(__file__).resolve().parent
REPO_ROOT = TESTS_DIR.parent
URDF_PATH = REPO_ROOT / "urdf" / "puma560.urdf"
ELASTIC_PATH = REPO_ROOT / "urdf" / "puma560.elastic.toml"

if str(TESTS_DIR) not in sys.path:  # the reference model lives beside this file
    sys.path.insert(0, str(TESTS_DIR))
import akb_puma560 as akb  # noqa: E402

N_JOINTS = 6
N_CONFIGS = 256
SEED = 560_1986

JOINT_NAMES = [f"joint{i}" for i in range(1, N_JOINTS + 1)]
LINK_NAMES = [f"link{i}" for i in range(1, N_JOINTS + 1)]

# Joint limits documented in the URDF header [deg]: qlim of Corke's mdl_puma560
# (after Wang & Chen 1991), with joints 2 and 3 negated to the AKB joint directions.
DOCUMENTED_LIMITS_DEG = np.array(
    [
        [-160.0, 160.0],
        [-225.0, 45.0],
        [-45.0, 225.0],
        [-110.0, 170.0],
        [-100.0, 100.0],
        [-266.0, 266.0],
    ]
)

# Relative agreement required between Pinocchio-on-URDF and the AKB reference:
# both evaluate the same rigid-body equations in double precision (only the
# order of operations differs), so the differences are a few ulp times the
# condition of the recursion, ~1e-15..1e-13; 1e-9 leaves ample margin while
# still catching any wrong parameter digit (the smallest data are ~1e-5).
REL_TOL = 1e-9

# Table values are printed with 4 decimals: accept half a unit of the last digit.
TABLE_ATOL = 5e-5


def _load_pinocchio_model():
    """Return the PUMA 560 under test: ``flexobs.models.puma560()``, the bundled URDF."""
    return flexobs.models.puma560()


@pytest.fixture(scope="module")
def robot():
    """The model under test, built once per module."""
    return _load_pinocchio_model()


@pytest.fixture(scope="module")
def configs(robot):
    """Seeded random joint configurations within the URDF joint limits.

    Returns
    -------
    ndarray, shape (N_CONFIGS, 6)
    """
    rng = np.random.default_rng(SEED)
    lo = robot.model.lowerPositionLimit
    hi = robot.model.upperPositionLimit
    return rng.uniform(lo, hi, size=(N_CONFIGS, N_JOINTS))


@pytest.fixture(scope="module")
def velocities():
    """Seeded random joint velocities [rad/s], shape (N_CONFIGS, 6)."""
    rng = np.random.default_rng(SEED + 1)
    return rng.uniform(-3.0, 3.0, size=(N_CONFIGS, N_JOINTS))


def _rel_err(value: np.ndarray, reference: np.ndarray) -> float:
    """Norm of the difference divided by the norm of the reference."""
    return float(np.linalg.norm(value - reference) / np.linalg.norm(reference))


# ---------------------------------------------------------------- structure


def test_model_structure(robot):
    """Six revolute z joints and links named as documented, armature zero."""
    model = robot.model
    assert model.nq == N_JOINTS and model.nv == N_JOINTS
    assert list(model.names)[1:] == JOINT_NAMES
    for name in LINK_NAMES + ["base_link"]:
        assert model.existFrame(name), name
    for jid in range(1, model.njoints):
        assert model.joints[jid].shortname() == "JointModelRZ"
    # Rotor inertia belongs to B3 (elastic.toml), never to B1: exact zeros.
    np.testing.assert_array_equal(model.armature, np.zeros(N_JOINTS))
    # Pinocchio's default gravity, -9.81 along z_0; exact by construction.
    np.testing.assert_array_equal(model.gravity.linear, [0.0, 0.0, -9.81])


def test_joint_limits_are_the_documented_ones(robot):
    """URDF joint limits equal the degrees given in the URDF header comment."""
    lim = np.deg2rad(DOCUMENTED_LIMITS_DEG)
    # The URDF stores the radians with 16 significant digits: 1e-12 rad is far
    # below any meaningful limit difference and far above the print rounding.
    np.testing.assert_allclose(robot.model.lowerPositionLimit, lim[:, 0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(robot.model.upperPositionLimit, lim[:, 1], rtol=0, atol=1e-12)
    # The named poses of the data set must be reachable.
    for q in (akb.Q_ZERO, akb.Q_READY):
        assert np.all(q >= lim[:, 0]) and np.all(q <= lim[:, 1])


def test_forward_kinematics_matches_dh(robot, configs):
    """Every link frame of the URDF equals the modified-DH product of transforms."""
    model = robot.model
    data = model.createData()
    frame_ids = [model.getFrameId(name) for name in LINK_NAMES]
    worst = 0.0
    for q in configs:
        pin.framesForwardKinematics(model, data, q)
        T_dh = akb.forward_kinematics(q)
        for fid, T in zip(frame_ids, T_dh, strict=True):
            worst = max(worst, np.abs(data.oMf[fid].homogeneous - T).max())
    # Rotation entries are O(1) and positions O(1 m); a chain of six products
    # in double precision agrees to ~1e-15, so 1e-12 is a strict but safe bound.
    assert worst < 1e-12, worst


def test_zero_pose_geometry(robot):
    """At q = 0 the wrist centre is at (a2 + a3, d2 + d3, d4) in frame 0."""
    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, akb.Q_ZERO)
    p6 = data.oMf[model.getFrameId("link6")].translation
    # Exact sums of table entries; 1e-12 m covers cos(pi/2) ~ 6e-17 terms.
    np.testing.assert_allclose(p6, [0.4318 - 0.0203, 0.2435 - 0.0934, 0.4331], atol=1e-12)
    R6 = data.oMf[model.getFrameId("link6")].rotation
    # z_6 points up along the forearm at q = 0 (same 1e-12 reasoning).
    np.testing.assert_allclose(R6[:, 2], [0.0, 0.0, 1.0], atol=1e-12)


# ------------------------------------------------------ table check values


def test_reference_model_reproduces_table():
    """The numpy AKB model alone reproduces the 4-decimal check values."""
    B = akb.mass_matrix(akb.Q_ZERO)
    # 4-decimal table values: half a unit in the 4th decimal (TABLE_ATOL).
    assert B[0, 0] == pytest.approx(3.1332, abs=TABLE_ATOL)
    assert B[1, 1] == pytest.approx(2.0424, abs=TABLE_ATOL)
    assert B[2, 2] == pytest.approx(0.3162, abs=TABLE_ATOL)
    assert B[1, 2] == pytest.approx(0.3053, abs=TABLE_ATOL)
    np.testing.assert_allclose(
        akb.gravity_torque(akb.Q_ZERO), [0, -36.9858, 0.2489, 0, 0, 0], atol=TABLE_ATOL
    )
    np.testing.assert_allclose(
        akb.gravity_torque(akb.Q_READY), [0, -0.7752, 0.2489, 0, 0, 0], atol=TABLE_ATOL
    )


def test_urdf_reproduces_table(robot):
    """Pinocchio on the URDF reproduces the 4-decimal check values."""
    B = robot.B1(akb.Q_ZERO)
    # Same 4-decimal criterion as for the reference model.
    assert B[0, 0] == pytest.approx(3.1332, abs=TABLE_ATOL)
    assert B[1, 1] == pytest.approx(2.0424, abs=TABLE_ATOL)
    assert B[2, 2] == pytest.approx(0.3162, abs=TABLE_ATOL)
    assert B[1, 2] == pytest.approx(0.3053, abs=TABLE_ATOL)
    assert B[2, 1] == pytest.approx(0.3053, abs=TABLE_ATOL)
    np.testing.assert_allclose(robot.h(akb.Q_ZERO), [0, -36.9858, 0.2489, 0, 0, 0], atol=TABLE_ATOL)
    np.testing.assert_allclose(robot.h(akb.Q_READY), [0, -0.7752, 0.2489, 0, 0, 0], atol=TABLE_ATOL)
    # "about 3.9e-5": the table gives two significant digits, so 2 % relative.
    assert np.linalg.eigvalsh(B)[0] == pytest.approx(3.9e-5, rel=0.02)


# --------------------------------------------- random-configuration agreement


def test_mass_matrix_matches_reference(robot, configs):
    """B1(q) from crba equals the Newton-Euler mass matrix at random q."""
    worst = 0.0
    for q in configs:
        B = robot.B1(q)
        # Symmetry is exact for the symmetrised crba output; positive definite.
        np.testing.assert_array_equal(B, B.T)
        assert np.linalg.eigvalsh(B)[0] > 0.0
        worst = max(worst, _rel_err(B, akb.mass_matrix(q)))
    assert worst < REL_TOL, worst


def test_gravity_matches_reference(robot, configs):
    """h(q) equals the Newton-Euler torque that holds the arm still."""
    worst = max(_rel_err(robot.h(q), akb.gravity_torque(q)) for q in configs)
    assert worst < REL_TOL, worst


def test_coriolis_matches_reference(robot, configs, velocities):
    """C1(q, v) v equals the Newton-Euler velocity torques, both as vector and matrix."""
    worst_vec = 0.0
    worst_mat = 0.0
    for q, v in zip(configs, velocities, strict=True):
        ref = akb.coriolis_torque(q, v)
        worst_vec = max(worst_vec, _rel_err(robot.coriolis(q, v), ref))
        worst_mat = max(worst_mat, _rel_err(robot.C1(q, v) @ v, ref))
    assert worst_vec < REL_TOL, worst_vec
    assert worst_mat < REL_TOL, worst_mat


def test_full_inverse_dynamics_matches_reference(robot, configs, velocities):
    """pin.rnea(q, v, a) equals the reference rnea with gravity, velocity and acceleration."""
    model = robot.model
    data = model.createData()
    rng = np.random.default_rng(SEED + 2)
    worst = 0.0
    for q, v in zip(configs, velocities, strict=True):
        a = rng.uniform(-10.0, 10.0, size=N_JOINTS)
        tau = pin.rnea(model, data, q, v, a)
        worst = max(worst, _rel_err(tau, akb.rnea(q, v, a)))
    # Same floating-point argument as REL_TOL.
    assert worst < REL_TOL, worst


def test_link1_transverse_inertia_has_no_effect(robot, configs):
    """Ixx, Iyy of link 1 (added for a valid tensor) do not change B1.

    The URDF has Ixx = Iyy = 0.18 kg m^2 for link 1 (so that the tensor obeys
    the triangle inequality), the table has 0. The comparisons with the
    reference model already cover this; this test states it on its own by
    zeroing them in a copy of the Pinocchio model.
    """
    model = robot.model
    link1 = model.inertias[1]
    assert link1.inertia[2, 2] == pytest.approx(0.35, abs=0.0)
    # Triangle inequality Ixx + Iyy >= Izz holds for the URDF's link 1.
    Ixx, Iyy, Izz = np.diag(link1.inertia)
    assert Ixx + Iyy >= Izz
    # Zeroing link 1's transverse inertia changes nothing: those entries only
    # ever multiply zero angular-velocity components; 1e-12 relative covers
    # any reassociation of floating-point sums.
    model0 = pin.Model(model)
    model0.inertias[1] = pin.Inertia(link1.mass, link1.lever, np.diag([0.0, 0.0, Izz]))
    data, data0 = model.createData(), model0.createData()
    for q in configs[:32]:
        B = pin.crba(model, data, q)
        B0 = pin.crba(model0, data0, q)
        assert _rel_err(B0, B) < 1e-12


# ------------------------------------------------------ elastic parameters


@pytest.fixture(scope="module")
def elastic():
    """Parsed ``urdf/puma560.elastic.toml``."""
    with open(ELASTIC_PATH, "rb") as fh:
        return tomllib.load(fh)["joints"]


def test_elastic_file_matches_table(elastic):
    """One table per joint; rotor_inertia = Jm G^2 from the AKB data; K > 0."""
    assert sorted(elastic) == JOINT_NAMES
    B3 = np.array([elastic[n]["rotor_inertia"] for n in JOINT_NAMES])
    K = np.array([elastic[n]["stiffness"] for n in JOINT_NAMES])
    # The file gives Jm G^2 with 10 significant digits: relative 1e-9.
    np.testing.assert_allclose(B3, akb.ROTOR_INERTIA, rtol=1e-9)
    assert np.all(K > 0.0)


def test_elastic_frequencies_as_documented(robot, elastic, configs):
    """Elastic modes at q = 0 are the ones in the file's comment, all below 2 kHz."""
    K = np.diag([elastic[n]["stiffness"] for n in JOINT_NAMES])
    B3 = np.diag([elastic[n]["rotor_inertia"] for n in JOINT_NAMES])
    Z = np.zeros((N_JOINTS, N_JOINTS))
    stiff = np.block([[K, -K], [-K, K]])

    def elastic_freqs(q):
        mass = np.block([[robot.B1(q), Z], [Z, B3]])
        w2 = scipy.linalg.eigh(stiff, mass, eigvals_only=True)
        # Six rigid-body modes (w^2 ~ 0 up to roundoff) come first.
        return np.sqrt(w2[N_JOINTS:]) / (2.0 * np.pi)

    f0 = elastic_freqs(akb.Q_ZERO)
    # The comment prints 2 decimals in Hz: half a unit of the last digit.
    np.testing.assert_allclose(
        f0, [17.31, 18.24, 26.29, 124.78, 200.75, 805.98], rtol=0, atol=0.005
    )
    # Keep the ODE affordable: highest mode below ~2 kHz everywhere in range.
    fmax = max(elastic_freqs(q)[-1] for q in configs[:64])
    assert fmax < 2000.0, fmax
