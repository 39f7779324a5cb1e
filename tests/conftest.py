"""Shared fixtures: the four robots and two with coupled elasticity, built once per session,
and the test settings.

Hypothesis runs with the ``flexobs`` profile: derandomized (the same examples on every run and
every machine, so a failure reproduces), no deadline (the first call into Pinocchio is slow) and
50 examples per property.

Every test runs on every invocation: the whole suite takes about six minutes on 2 cores (the
notebooks a minute and a half of it), so nothing is set aside as slow. Tests marked ``browser`` need headless Chromium; they skip, saying so, when it is
missing, except under CI=true, where they fail.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

import flexobs

settings.register_profile(
    "flexobs",
    derandomize=True,
    deadline=None,
    max_examples=50,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile("flexobs")

# Stiffness [N·m/rad] and rotor inertia [kg·m²] given to the example-robot-data arms, which come
# without an elastic layer; any positive values do for the rigid-link identities.
EXAMPLE_STIFFNESS = 1000.0
EXAMPLE_ROTOR_INERTIA = 0.5

ALL_ROBOT_NAMES = ("pendulum", "puma", "ur5", "panda")


@pytest.fixture(scope="session")
def pendulum() -> flexobs.ElasticRobot:
    """The 1-DOF elastic pendulum of Example 1."""
    return flexobs.models.elastic_pendulum()


@pytest.fixture(scope="session")
def puma() -> flexobs.ElasticRobot:
    """The PUMA 560 of Example 2 (bundled URDF and elastic-parameters file)."""
    return flexobs.models.puma560()


@pytest.fixture(scope="session")
def ur5() -> flexobs.ElasticRobot:
    """The UR5 of example-robot-data, 6 revolute joints."""
    return flexobs.models.example_robot(
        "ur5", stiffness=EXAMPLE_STIFFNESS, rotor_inertia=EXAMPLE_ROTOR_INERTIA
    )


@pytest.fixture(scope="session")
def panda() -> flexobs.ElasticRobot:
    """The Panda of example-robot-data: 7 revolute joints and 1 prismatic finger (the other
    finger mimics it and is frozen)."""
    return flexobs.models.example_robot(
        "panda", stiffness=EXAMPLE_STIFFNESS, rotor_inertia=EXAMPLE_ROTOR_INERTIA
    )


@pytest.fixture(scope="session", params=ALL_ROBOT_NAMES)
def robot(request: pytest.FixtureRequest) -> flexobs.ElasticRobot:
    """Each of the four robots in turn."""
    return request.getfixturevalue(request.param)


def coupled_stiffness(diagonal: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A full symmetric positive definite K with the given diagonal [N·m/rad].

    K = D C D with D = diag(sqrt(diagonal)) and C a random correlation matrix (unit diagonal,
    eigenvalues of the matrix it is normalised from in [0.3, 1.7]), so that every pair of joints
    is coupled by a fraction of order 0.3 of their geometric-mean stiffness.

    Returns
    -------
    numpy.ndarray, shape (n, n)
        Exactly symmetric.
    """
    n = diagonal.size
    basis, _ = np.linalg.qr(rng.standard_normal((n, n)))
    correlation = basis @ np.diag(rng.uniform(0.3, 1.7, n)) @ basis.T
    scale = 1.0 / np.sqrt(np.diag(correlation))
    correlation = scale[:, None] * correlation * scale[None, :]
    root = np.sqrt(diagonal)
    K = root[:, None] * correlation * root[None, :]
    return 0.5 * (K + K.T)


@pytest.fixture(scope="session")
def coupled_puma(puma: flexobs.ElasticRobot) -> flexobs.ElasticRobot:
    """The PUMA 560's links with a full K around its own diagonal and its own B3 (which varies
    from 0.18 to 4.75 kg·m² along the arm), so that B3⁻¹K ≠ K B3⁻¹."""
    K = coupled_stiffness(np.diag(puma.K).copy(), np.random.default_rng(560))
    return flexobs.ElasticRobot(puma.model, K, puma.rotor_inertia, name="puma560-coupled")


@pytest.fixture(scope="session")
def coupled_ur5(ur5: flexobs.ElasticRobot) -> flexobs.ElasticRobot:
    """The UR5's links with a full K (diagonal 500-3000 N·m/rad) and a rotor inertia per joint
    (0.1-1 kg·m²)."""
    rng = np.random.default_rng(5)
    K = coupled_stiffness(rng.uniform(500.0, 3000.0, ur5.nv), rng)
    return flexobs.ElasticRobot(ur5.model, K, rng.uniform(0.1, 1.0, ur5.nv), name="ur5-coupled")


@pytest.fixture(scope="session", params=("coupled_puma", "coupled_ur5"))
def coupled_robot(request: pytest.FixtureRequest) -> flexobs.ElasticRobot:
    """Each robot with coupled elasticity in turn."""
    return request.getfixturevalue(request.param)


@pytest.fixture
def dask_distributed():
    """``dask.distributed`` for the tests of the Dask path: a skip outside CI without it, a
    failure under CI=true (a CI run must test that path)."""
    try:
        import dask.distributed
    except ImportError:
        if os.environ.get("CI"):
            raise
        pytest.skip("dask.distributed is not installed (needed for --scheduler)")
    return dask.distributed
