"""Tests of flexobs.model.urdf_loading beyond the errors of tests/test_errors.py: mimic joints.

A joint with a ``<mimic>`` element is frozen as a fixed joint at q = offset. Each frozen model
is checked against an independent one: the same robot written by hand with the offset as an
extra fixed joint, so that urdfdom itself composes the transforms.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import flexobs
from flexobs import ModelError
from flexobs.model.urdf_loading import load_urdf

TESTS_DIR = Path(__file__).resolve().parent
if str(TESTS_DIR) not in sys.path:  # the shared helpers live beside this file
    sys.path.insert(0, str(TESTS_DIR))
from conftest import EXAMPLE_ROTOR_INERTIA, EXAMPLE_STIFFNESS  # noqa: E402
from urdf_support import write_urdf  # noqa: E402

_INERTIAL = """<inertial><origin xyz="{lever}"/><mass value="{mass}"/>
      <inertia ixx="0.02" ixy="0.001" ixz="0" iyy="0.03" iyz="0" izz="0.04"/></inertial>"""

# j1 moves l1; j2 (origin turned and shifted, so that the order of origin and offset matters)
# carries l2, whose centre of mass is off the axis, so that the frozen pose shows in B1.
_TWO_LINKS = """
  <link name="base"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="5"/>
  </joint>
  <link name="l1">{l1}</link>
  {j2}
  <link name="l2">{l2}</link>"""

_MIMIC = """<joint name="j2" type="{kind}">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0.4 0.1 -0.2" rpy="0.3 -0.2 0.5"/><axis xyz="{axis}"/>
    <limit lower="-3" upper="3" effort="10" velocity="5"/>
    <mimic joint="j1" multiplier="-1.5" offset="{offset}"/>
  </joint>"""

# the same frozen joint by hand: its origin, then the offset motion, as two fixed joints
_BY_HAND = """<joint name="j2_origin" type="fixed">
    <parent link="l1"/><child link="j2_frame"/><origin xyz="0.4 0.1 -0.2" rpy="0.3 -0.2 0.5"/>
  </joint>
  <link name="j2_frame"/>
  <joint name="j2_offset" type="fixed">
    <parent link="j2_frame"/><child link="l2"/><origin xyz="{xyz}" rpy="{rpy}"/>
  </joint>"""


def _urdfs(tmp_path: Path, kind: str, axis: str, offset: float, xyz: str, rpy: str):
    links = {
        "l1": _INERTIAL.format(lever="0.3 0 0", mass=2.0),
        "l2": _INERTIAL.format(lever="0.1 0.25 -0.05", mass=1.5),
    }
    mimic = _MIMIC.format(kind=kind, axis=axis, offset=offset)
    by_hand = _BY_HAND.format(xyz=xyz, rpy=rpy)
    return (
        write_urdf(tmp_path / "mimic.urdf", _TWO_LINKS.format(j2=mimic, **links)),
        write_urdf(tmp_path / "by_hand.urdf", _TWO_LINKS.format(j2=by_hand, **links)),
    )


@pytest.mark.parametrize(
    ("kind", "axis", "offset", "xyz", "rpy"),
    [
        # a turn of 0.7 rad about x is roll 0.7
        pytest.param("revolute", "1 0 0", 0.7, "0 0 0", "0.7 0 0", id="revolute"),
        pytest.param("continuous", "1 0 0", 0.7, "0 0 0", "0.7 0 0", id="continuous"),
        # a slide of 0.15 m along y
        pytest.param("prismatic", "0 1 0", 0.15, "0 0.15 0", "0 0 0", id="prismatic"),
        pytest.param("revolute", "1 0 0", 0.0, "0 0 0", "0 0 0", id="no-offset"),
    ],
)
def test_mimic_joint_is_frozen_at_its_offset(tmp_path, kind, axis, offset, xyz, rpy):
    mimic, by_hand = _urdfs(tmp_path, kind, axis, offset, xyz, rpy)
    loaded = load_urdf(mimic)
    expected = pin.buildModelFromUrdf(str(by_hand))
    assert loaded.mimic_joints == ("j2",)
    assert loaded.model.nv == expected.nv == 1
    assert list(loaded.model.names) == ["universe", "j1"]
    data, expected_data = loaded.model.createData(), expected.createData()
    rng = np.random.default_rng(7)
    for q in rng.uniform(-3, 3, size=(5, 1)):
        # B1 holds the frozen link's mass at its pose; 1e-12 is rounding of ~0.1 kg·m² entries
        B1 = pin.crba(loaded.model, data, q)
        assert np.allclose(B1, pin.crba(expected, expected_data, q), rtol=0, atol=1e-12)
        # and the gravity torque sees its centre of mass, 1e-12 N·m of rounding
        h = pin.computeGeneralizedGravity(loaded.model, data, q)
        assert np.allclose(h, pin.computeGeneralizedGravity(expected, expected_data, q), atol=1e-12)
    # the frozen link's frame itself, 1e-12 m / rad of rounding
    pin.framesForwardKinematics(loaded.model, data, np.array([0.4]))
    pin.framesForwardKinematics(expected, expected_data, np.array([0.4]))
    frame, expected_frame = loaded.model.getFrameId("l2"), expected.getFrameId("l2")
    assert np.allclose(
        data.oMf[frame].homogeneous, expected_data.oMf[expected_frame].homogeneous, atol=1e-12
    )


def test_mimic_of_an_unknown_joint_is_refused(tmp_path):
    mimic, _ = _urdfs(tmp_path, "revolute", "1 0 0", 0.1, "0 0 0", "0.1 0 0")
    mimic.write_text(mimic.read_text().replace('mimic joint="j1"', 'mimic joint="j9"'))
    with pytest.raises(ModelError, match=r"joint 'j2' mimics joint 'j9', which is not another"):
        load_urdf(mimic)


def test_mimic_offset_must_be_a_number(tmp_path):
    mimic, _ = _urdfs(tmp_path, "revolute", "1 0 0", 0.1, "0 0 0", "0.1 0 0")
    mimic.write_text(mimic.read_text().replace('offset="0.1"', 'offset="tenth"'))
    with pytest.raises(flexobs.URDFError, match=r"joint 'j2' has <mimic offset='tenth'>"):
        load_urdf(mimic)


def test_panda_second_finger_follows_the_first_and_is_frozen():
    panda = flexobs.models.example_robot("panda", EXAMPLE_STIFFNESS, EXAMPLE_ROTOR_INERTIA)
    loaded = load_urdf(flexobs.models.example_robot_urdf("panda"))
    assert loaded.mimic_joints == ("panda_finger_joint2",)
    assert panda.nv == 8
    assert panda.joint_names[-1] == "panda_finger_joint1"
    assert "panda_finger_joint2" not in panda.joint_names
