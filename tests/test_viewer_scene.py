"""Tests of flexobs.viewer's scenes: what is drawn and how it moves, options, and bad input.

The scenes are checked through the meshcat commands decoded from their static pages, so what is
checked is what a browser receives.
"""

from __future__ import annotations

import re
import shutil
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import trimesh

import flexobs
from flexobs import models
from flexobs.errors import (
    MeshNotFoundError,
    ModelError,
    ReplayError,
    ReplayOutputError,
    ResultFileError,
    URDFError,
)
from flexobs.io.results import SimulationResult
from flexobs.viewer import GHOST_COLOR, TRUE_COLOR, build_scene, replay
from flexobs.viewer.meshes import DEFAULT_MAX_TRIANGLES, simplify_triangles

TESTS_DIR = Path(__file__).resolve().parent
if str(TESTS_DIR) not in sys.path:  # the shared helpers live beside this file
    sys.path.insert(0, str(TESTS_DIR))
from viewer_support import (  # noqa: E402
    MAX_SHARE_SIZE,
    animation_clips,
    example2_case1,
    nothing_written,
    objects_by_path,
    one_link_robot,
    page_commands,
    synthetic_result,
    track,
)


@pytest.fixture(scope="module")
def pendulum_result(pendulum):
    return synthetic_result(pendulum, moving=[0])


@pytest.fixture(scope="module")
def pendulum_file(pendulum_result, tmp_path_factory) -> Path:
    return pendulum_result.save(tmp_path_factory.mktemp("pendulum") / "pendulum.npz")


# ------------------------------------------------------------------------------ scenes
def test_pendulum_scene_draws_robot_ghost_bars_gauges_and_animation(pendulum, pendulum_result):
    scene = build_scene(pendulum_result, pendulum, fps=20)
    commands = page_commands(scene.static_html())
    objects = objects_by_path(commands)
    robot = [p for p in objects if p.startswith("/meshcat/flexobs/robot/joint1/shape_")]
    ghost = [p for p in objects if p.startswith("/meshcat/flexobs/ghost/joint1/shape_")]
    # the URDF's two visuals on link1, drawn twice; the base only once
    assert len(robot) == len(ghost) == 2
    assert any(p.startswith("/meshcat/flexobs/base/") for p in objects)
    assert not any("base" in p for p in objects if p.startswith("/meshcat/flexobs/ghost/"))
    for node in ("velocity/shape", "motor/needle"):
        assert f"/meshcat/flexobs/robot/joint1/gauge/{node}" in objects
        assert f"/meshcat/flexobs/ghost/joint1/gauge/{node}" in objects
    assert "/meshcat/flexobs/robot/joint1/gauge/dial" in objects
    assert "/Cameras/default/rotated/<object>/flexobs_legend" in objects

    clips = animation_clips(commands)
    times, positions = track(clips, "/meshcat/flexobs/robot/joint1", "position")
    assert times.size == scene.n_frames == 3 * 20 + 1  # 3 s at 20 frames per second
    assert clips["/meshcat/flexobs/robot/joint1"]["fps"] == 20
    _, quaternions = track(clips, "/meshcat/flexobs/robot/joint1", "quaternion")
    assert np.allclose(np.linalg.norm(quaternions, axis=1), 1.0, atol=1e-6)  # float32 page
    assert "/meshcat/flexobs/ghost/joint1" in clips
    assert "/meshcat/flexobs/robot/joint1/gauge/motor" in clips


def test_ghost_is_translucent_and_coloured_apart(pendulum, pendulum_result):
    objects = objects_by_path(page_commands(build_scene(pendulum_result, pendulum).static_html()))
    (true_material,) = objects["/meshcat/flexobs/robot/joint1/shape_1"]["materials"]
    (ghost_material,) = objects["/meshcat/flexobs/ghost/joint1/shape_1"]["materials"]
    assert true_material["color"] == TRUE_COLOR and true_material["opacity"] == 1.0
    assert ghost_material["color"] == GHOST_COLOR != TRUE_COLOR
    assert ghost_material["transparent"] is True
    assert 0.0 < ghost_material["opacity"] < 1.0
    custom = build_scene(pendulum_result, pendulum, ghost_color=0x00AA00, ghost_opacity=0.3)
    (material,) = objects_by_path(page_commands(custom.static_html()))[
        "/meshcat/flexobs/ghost/joint1/shape_1"
    ]["materials"]
    assert material["color"] == 0x00AA00
    assert material["opacity"] == pytest.approx(0.3)


def test_poses_follow_q1_and_estimate(pendulum, pendulum_result):
    """The ghost is at x̂1 + qd, the robot at q1: compare the animated link orientation."""
    scene = build_scene(pendulum_result, pendulum, fps=10)
    clips = animation_clips(page_commands(scene.static_html()))
    times, robot_quaternion = track(clips, "/meshcat/flexobs/robot/joint1", "quaternion")
    _, ghost_quaternion = track(clips, "/meshcat/flexobs/ghost/joint1", "quaternion")
    sample_times = times / 10.0
    for quaternions, angles in (
        (robot_quaternion, pendulum_result.q1[:, 0]),
        (ghost_quaternion, pendulum_result.q1_hat[:, 0]),
    ):
        expected = np.interp(sample_times, pendulum_result.t, angles)
        # joint1 turns about x: quaternion (sin(q/2), 0, 0, cos(q/2))
        drawn = 2 * np.arctan2(quaternions[:, 0], quaternions[:, 3])
        assert np.allclose(drawn, expected, atol=1e-5)  # float32 page


def test_error_gain_magnifies_the_estimation_error(pendulum, pendulum_result):
    scene = build_scene(pendulum_result, pendulum, fps=10, error_gain=20.0)
    commands = page_commands(scene.static_html())
    clips = animation_clips(commands)
    times, ghost_quaternion = track(clips, "/meshcat/flexobs/ghost/joint1", "quaternion")
    q1 = np.interp(times / 10.0, pendulum_result.t, pendulum_result.q1[:, 0])
    q1_hat = np.interp(times / 10.0, pendulum_result.t, pendulum_result.q1_hat[:, 0])
    drawn = 2 * np.arctan2(ghost_quaternion[:, 0], ghost_quaternion[:, 3])
    assert np.allclose(drawn, q1 + 20.0 * (q1_hat - q1), atol=1e-5)


def test_velocity_bars_show_the_velocity_error(pendulum, pendulum_result):
    """At t = 0 the positions agree but x̃2 = -0.51: the ghost's bar is longer than the robot's."""
    scene = build_scene(pendulum_result, pendulum, velocity_scale=0.5)
    clips = animation_clips(page_commands(scene.static_html()))
    _, robot_bar = track(clips, "/meshcat/flexobs/robot/joint1/gauge/velocity", "scale")
    times, ghost_bar = track(clips, "/meshcat/flexobs/ghost/joint1/gauge/velocity", "scale")
    expected_robot = 0.5 * np.interp(
        times / scene.fps, pendulum_result.t, pendulum_result.q1_dot[:, 0]
    )
    expected_ghost = 0.5 * np.interp(
        times / scene.fps, pendulum_result.t, pendulum_result.q1_dot_hat[:, 0]
    )
    assert np.allclose(robot_bar[:, 1], expected_robot, atol=1e-5)
    assert np.allclose(ghost_bar[:, 1], expected_ghost, atol=1e-5)
    assert ghost_bar[0, 1] - robot_bar[0, 1] == pytest.approx(0.5 * 0.51, abs=1e-5)


def test_deflection_needles_turn_by_magnified_q2_minus_q1(pendulum, pendulum_result):
    scene = build_scene(pendulum_result, pendulum, deflection_gain=10.0)
    clips = animation_clips(page_commands(scene.static_html()))
    times, needle = track(clips, "/meshcat/flexobs/robot/joint1/gauge/motor", "quaternion")
    deflection = pendulum_result.q2[:, 0] - pendulum_result.q1[:, 0]
    expected = 10.0 * np.interp(times / scene.fps, pendulum_result.t, deflection)
    # turned about the gauge's y axis, the joint axis
    assert np.allclose(2 * np.arctan2(needle[:, 1], needle[:, 3]), expected, atol=1e-5)
    assert np.max(np.abs(expected)) > 0.05  # the gravity deflection of the pendulum, magnified


def test_speed_stretches_the_animation(pendulum, pendulum_result):
    real_time = build_scene(pendulum_result, pendulum, fps=30)
    slow = build_scene(pendulum_result, pendulum, fps=30, speed=0.25)
    assert real_time.playback_duration == pytest.approx(3.0)
    assert slow.playback_duration == pytest.approx(12.0)
    assert slow.n_frames == 12 * 30 + 1
    clips = animation_clips(page_commands(slow.static_html()))
    times, _ = track(clips, "/meshcat/flexobs/robot/joint1", "position")
    assert times[-1] / 30 == pytest.approx(12.0)


def test_ur5_meshes_are_drawn(ur5):
    result = synthetic_result(ur5, duration=1.0)
    scene = build_scene(result, ur5, fps=10)
    page = scene.static_html()
    objects = objects_by_path(page_commands(page))
    meshes = [
        path
        for path, obj in objects.items()
        if path.startswith("/meshcat/flexobs/ghost/") and "/shape_" in path
        and obj["geometries"][0]["type"] == "BufferGeometry"
    ]  # fmt: skip
    assert len(meshes) == 6  # one visual mesh per moving link
    collision = build_scene(result, ur5, fps=10, geometry="collision").static_html()
    assert len(collision) < len(page)


def _mesh_triangles(page: str) -> dict[str, int]:
    """Triangles of every indexed mesh of the true robot in a page, by node path."""
    counts = {}
    for path, obj in objects_by_path(page_commands(page)).items():
        geometry = obj["geometries"][0]
        if path.startswith("/meshcat/flexobs/robot/") and "index" in geometry.get("data", {}):
            index = geometry["data"]["index"]
            width = 2 if index["type"] == "Uint16Array" else 4
            counts[path] = len(index["array"].data) // width // 3
    return counts


def test_visual_meshes_are_simplified_to_the_triangle_budget(panda):
    """The Panda's visual meshes (closed surfaces of 7000 to 22000 triangles) are simplified
    to the budget: the page shrinks, and every mesh is drawn with at most the budget."""
    result = synthetic_result(panda, duration=0.5)
    full = build_scene(result, panda, fps=10, max_triangles=None).static_html()
    default = build_scene(result, panda, fps=10).static_html()
    small = build_scene(result, panda, fps=10, max_triangles=500).static_html()
    full_counts, default_counts = _mesh_triangles(full), _mesh_triangles(default)
    small_counts = _mesh_triangles(small)
    assert full_counts.keys() == default_counts.keys() == small_counts.keys()
    # links 1-7, the hand and both fingers (the second frozen on the hand); link 0 is the base
    assert len(full_counts) == 10
    assert max(full_counts.values()) > 20000
    assert max(default_counts.values()) <= DEFAULT_MAX_TRIANGLES
    assert max(small_counts.values()) <= 500
    # the two small finger meshes (624 triangles) are kept whole under the default budget
    assert sorted(default_counts.values())[:1] == [624]
    assert len(small.encode()) < len(default.encode()) < 0.5 * len(full.encode())


def test_ur5_meshes_with_seams_are_simplified_to_the_budget(ur5):
    """The UR5's visual meshes have seams of nearly coincident vertices, where quadric collapse
    alone stops at 4000 to 8700 triangles; welded, they reach the default budget."""
    result = synthetic_result(ur5, duration=0.5)
    counts = _mesh_triangles(build_scene(result, ur5, fps=10).static_html())
    assert len(counts) == 6
    assert max(counts.values()) <= DEFAULT_MAX_TRIANGLES, counts


def test_simplified_mesh_keeps_its_shape():
    """A sphere of 20480 triangles cut to 1000 still lies on the sphere and spans it."""
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.1)
    # every triangle with its own three vertices, as some mesh files store them
    vertices = sphere.vertices[sphere.faces].reshape(-1, 3)
    faces = np.arange(len(vertices)).reshape(-1, 3)
    merged_vertices, merged_faces = simplify_triangles(vertices, faces, None)
    assert len(merged_vertices) == len(sphere.vertices) and len(merged_faces) == len(faces)
    simple_vertices, simple_faces = simplify_triangles(vertices, faces, 1000)
    assert 500 < len(simple_faces) <= 1000
    radii = np.linalg.norm(simple_vertices, axis=1)
    # within 3 % of the radius: a 1000-triangle sphere's facets sag by about 1 %
    assert np.allclose(radii, 0.1, rtol=0.03)
    assert np.allclose(np.ptp(simple_vertices, axis=0), 0.2, rtol=0.03)
    # the surface stays closed and outward: its volume is that of the sphere, within 3 %
    simple = trimesh.Trimesh(simple_vertices, simple_faces)
    assert simple.volume == pytest.approx(4 / 3 * np.pi * 0.1**3, rel=0.03)


def test_replay_rebuilds_an_example_robot_from_the_result_file(ur5, tmp_path):
    """No robot given: the UR5 and its elastic layer come from the result's description."""
    saved = synthetic_result(ur5, duration=0.5).save(tmp_path / "ur5.npz")
    scene = replay(saved, html=tmp_path / "ur5.html", quiet=True)
    assert scene.robot_name == "ur5"
    # the six moving links (the base is drawn once, under base/)
    assert len(_mesh_triangles(scene.html_path.read_text())) == 6


def test_result_for_another_stiffness_names_the_joint_and_values(ur5, tmp_path):
    result = synthetic_result(ur5, duration=0.5)
    stiffness = [1000.0, 1000.0, 1200.0, 1000.0, 1000.0, 1000.0]
    stiffer = flexobs.models.example_robot("ur5", stiffness, 0.5)
    expected = "joint 'elbow_joint' stiffness: 1200 N·m/rad for this robot, 1000 N·m/rad"
    with pytest.raises(ResultFileError, match=re.escape(expected)):
        replay(result, stiffer, html=tmp_path / "replay.html", quiet=True)
    assert nothing_written(tmp_path)


def test_puma_page_of_example2_is_small_and_self_contained(puma):
    page = build_scene(example2_case1(), puma).static_html()
    assert len(page.encode()) < MAX_SHARE_SIZE, f"{len(page.encode())} bytes"
    assert not re.search(r"<script[^>]+src=|<link[^>]+href=|<iframe", page)
    commands = page_commands(page)
    assert sum(c["type"] == "set_animation" for c in commands) == 1
    assert any("CylinderGeometry" in str(obj) for obj in objects_by_path(commands).values())


def test_robot_without_geometry_falls_back_to_simple_shapes():
    model = pin.buildSampleModelManipulator()
    robot = flexobs.ElasticRobot(model, 100.0, 0.01, name="sample")
    scene = build_scene(synthetic_result(robot, duration=1.0), robot)
    objects = objects_by_path(page_commands(scene.static_html()))
    kinds = {
        obj["geometries"][0]["type"]
        for path, obj in objects.items()
        if path.startswith("/meshcat/flexobs/ghost/") and "/shape_" in path
    }
    assert kinds == {"SphereGeometry", "CylinderGeometry"}


def test_robot_of_a_model_in_memory_must_be_given():
    """build_scene without a robot rebuilds it from the result; a model in memory cannot be."""
    robot = flexobs.ElasticRobot(pin.buildSampleModelManipulator(), 100.0, 0.01, name="sample")
    result = synthetic_result(robot, duration=0.5)
    with pytest.raises(ModelError, match=r"'sample' was built from a pinocchio\.Model in memory"):
        build_scene(result)
    assert build_scene(result, robot).robot_name == "sample"


def test_diverged_run_is_replayed_up_to_its_last_finite_sample(pendulum, pendulum_result):
    x = pendulum_result.x.copy()
    x[200:] = np.nan
    broken = SimulationResult(**{**pendulum_result.__dict__, "x": x, "status": "diverged"})
    scene = build_scene(broken, pendulum)
    assert scene.time_span == (0.0, pytest.approx(pendulum_result.t[199]))


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"speed": 0.0}, "speed must be positive and finite"),
        ({"fps": -1.0}, "fps must be positive and finite"),
        ({"fps": 1000.0}, "fps must be at most 240"),
        ({"ghost_opacity": 1.0}, "ghost_opacity must be in"),
        ({"ghost_color": TRUE_COLOR}, "ghost_color must differ"),
        ({"geometry": "both"}, "geometry must be"),
        ({"time": 99.0}, "outside the result's time span"),
        ({"max_frames": 10}, "more than max_frames=10"),
        ({"max_triangles": 2}, "max_triangles must be an integer of at least 4 or None"),
        ({"max_triangles": 1e3}, "max_triangles must be an integer"),
    ],
)
def test_bad_options_are_refused(pendulum, pendulum_result, options, message):
    with pytest.raises(ReplayError, match=message):
        build_scene(pendulum_result, pendulum, **options)


# ------------------------------------------------------------------------------ bad input
def test_result_of_another_robot_is_refused_and_nothing_written(pendulum, puma, tmp_path):
    result = synthetic_result(puma, duration=0.5)
    with pytest.raises(ResultFileError, match=r"'puma560'.*not for robot 'elastic_pendulum'"):
        replay(result, pendulum, html=tmp_path / "replay.html", quiet=True)
    assert nothing_written(tmp_path)


def test_missing_result_file(pendulum, tmp_path):
    with pytest.raises(ResultFileError, match="does not exist"):
        replay(tmp_path / "missing.npz", pendulum, html=tmp_path / "replay.html", quiet=True)
    assert nothing_written(tmp_path)


def test_corrupt_result_file(pendulum, tmp_path):
    corrupt = tmp_path / "corrupt.npz"
    corrupt.write_bytes(np.random.default_rng(0).bytes(2000))
    with pytest.raises(ResultFileError, match="not a readable flexobs result"):
        replay(corrupt, pendulum, html=tmp_path / "replay.html", quiet=True)
    assert nothing_written(tmp_path, keep={"corrupt.npz"})


@pytest.mark.parametrize("mesh", ["package://nowhere/meshes/link1.stl", "meshes/link1.stl"])
def test_missing_mesh_is_a_clear_error_and_nothing_written(tmp_path, mesh):
    robot = one_link_robot(tmp_path, mesh)
    result = synthetic_result(robot, duration=0.5)
    out = tmp_path / "out"
    out.mkdir()
    with pytest.raises(MeshNotFoundError, match=re.escape(mesh)) as error:
        replay(result, robot, html=out / "replay.html", quiet=True)
    assert isinstance(error.value, URDFError) and isinstance(error.value, FileNotFoundError)
    assert nothing_written(out)


def test_mesh_beside_the_urdf_is_found(tmp_path):
    (tmp_path / "meshes").mkdir()
    source = models.example_robot_data_share() / "example-robot-data/robots/ur_description"
    shutil.copy(source / "meshes/ur5/collision/wrist3.stl", tmp_path / "meshes/link1.stl")
    robot = one_link_robot(tmp_path, "meshes/link1.stl")
    scene = replay(
        synthetic_result(robot, duration=0.5), robot, html=tmp_path / "r.html", quiet=True
    )
    assert scene.html_path.is_file() and scene.url is None
    assert not list(tmp_path.glob("*.part"))


def test_replay_from_a_file_finds_the_bundled_robot_and_displays_in_notebooks(
    pendulum_file, tmp_path
):
    scene = replay(pendulum_file, html=tmp_path / "page.html", quiet=True)
    assert scene.robot_name == "elastic_pendulum" and scene.url is None
    assert scene.html_path.stat().st_size > 0
    shown = scene._repr_html_()  # Jupyter shows the page inline, no server needed
    assert shown.startswith("<div") and 'srcdoc="' in shown and "MeshCat" in shown


def test_unwritable_page_is_a_flexobs_error(pendulum, pendulum_result, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(ReplayOutputError, match="cannot write the replay page"):
        replay(pendulum_result, pendulum, html=blocker / "replay.html", quiet=True)
