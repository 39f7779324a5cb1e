"""Tests of flexobs.viewer in headless Chromium: the static page of Example 2 offline, its
animation, the live meshcat server, and ``flexobs replay`` of saved UR5 and Panda runs with no
robot options (their meshes simplified), checked on the screenshots' pixels.

All are marked ``browser``. They skip when Chromium is missing, except with CI=true, where they
fail instead.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import rgb_to_hsv
from PIL import Image

import flexobs
from flexobs.viewer import GHOST_COLOR, TRUE_COLOR, build_scene, replay

TESTS_DIR = Path(__file__).resolve().parent
if str(TESTS_DIR) not in sys.path:  # the shared helpers live beside this file
    sys.path.insert(0, str(TESTS_DIR))
from conftest import EXAMPLE_ROTOR_INERTIA, EXAMPLE_STIFFNESS  # noqa: E402
from viewer_support import MAX_SHARE_SIZE, REPO, example2_case1, synthetic_result  # noqa: E402


def chromium() -> str:
    path = shutil.which("chromium")
    if path is None:
        if os.environ.get("CI") == "true":
            pytest.fail("CI=true but Chromium is missing: apt-get install -y chromium")
        pytest.skip("Chromium is not installed (Debian package `chromium`); CI runs this test")
    return path


def screenshot(url: str, out: Path, profile: Path, *, budget_ms=1000, offline=False) -> float:
    """Screenshot ``url`` in headless Chromium (800 x 600); returns the wall time [s].

    Chromium runs in its own process group, which is killed afterwards, so that no renderer
    outlives the test. A page that does not finish in 60 s is tried once more.
    """
    command = [
        chromium(), "--headless", "--no-sandbox", "--disable-gpu",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--no-first-run", "--disable-quic", "--disable-extensions", "--disable-default-apps",
        "--mute-audio", f"--user-data-dir={profile}", "--window-size=800,600",
        f"--virtual-time-budget={budget_ms}", f"--screenshot={out}",
    ]  # fmt: skip
    if offline:
        # any network request goes to a closed port: the page must need none
        command += ["--proxy-server=http://127.0.0.1:9", "--proxy-bypass-list=<-loopback>"]
    for attempt in (1, 2):
        start = time.monotonic()
        process = subprocess.Popen(
            [*command, url], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
            start_new_session=True,
        )  # fmt: skip
        try:
            _, errors = process.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            errors = b"timed out"
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGKILL)
            process.wait()
        if process.returncode == 0 and out.is_file():
            return time.monotonic() - start
        if attempt == 2:
            pytest.fail(f"chromium failed on {url}: {errors.decode(errors='replace')[-2000:]}")
    raise AssertionError("unreachable")


def colour_pixels(png: Path, color: int, *, min_saturation: float) -> int:
    """Pixels of the hue of ``color`` (so also when shaded or blended with grey or white)."""
    image = np.asarray(Image.open(png).convert("RGB"), dtype=float) / 255.0
    hsv = rgb_to_hsv(image)
    rgb = np.array([(color >> 16) & 255, (color >> 8) & 255, color & 255]) / 255.0
    hue = rgb_to_hsv(rgb[None, None])[0, 0, 0]
    distance = np.abs(hsv[..., 0] - hue)
    distance = np.minimum(distance, 1.0 - distance)
    return int(np.sum((distance < 0.035) & (hsv[..., 1] > min_saturation) & (hsv[..., 2] > 0.2)))


def assert_robot_and_ghost_drawn(png: Path, *, robot_pixels: int = 5000) -> tuple[int, int]:
    image = np.asarray(Image.open(png).convert("RGB"), dtype=float)
    assert image.shape[:2] == (600, 800)
    assert image.std() > 10, "blank page"
    true_pixels = colour_pixels(png, TRUE_COLOR, min_saturation=0.5)
    # The ghost, 40 % opaque over the light background: same hue, lower saturation. Where it
    # coincides with the robot it is hidden; its velocity sleeves always show. Nothing else in
    # the scene has its hue (background, floor, dials and legend are grey, needles purple).
    # Example 2 at about 1 s shows some 600 ghost and 30000 robot pixels.
    ghost_pixels = colour_pixels(png, GHOST_COLOR, min_saturation=0.15)
    assert true_pixels > robot_pixels, f"true robot: {true_pixels} pixels of its colour"
    assert ghost_pixels > 50, f"ghost: {ghost_pixels} pixels of its colour"
    return true_pixels, ghost_pixels


@pytest.mark.browser
def test_static_page_of_example2_renders_offline(puma, tmp_path, record_property):
    path = replay(example2_case1(), puma, html=tmp_path / "example2.html", quiet=True).html_path
    size = path.stat().st_size
    assert size < MAX_SHARE_SIZE
    png = tmp_path / "example2.png"
    seconds = screenshot(path.as_uri(), png, tmp_path / "profile", offline=True)
    record_property("page_bytes", size)
    record_property("render_seconds", round(seconds, 2))
    assert_robot_and_ghost_drawn(png)


@pytest.mark.browser
def test_static_page_animates(pendulum, tmp_path):
    pendulum_result = synthetic_result(pendulum, moving=[0])
    path = replay(pendulum_result, pendulum, html=tmp_path / "p.html", quiet=True).html_path
    early, late = tmp_path / "early.png", tmp_path / "late.png"
    screenshot(path.as_uri(), early, tmp_path / "profile1", budget_ms=300)
    screenshot(path.as_uri(), late, tmp_path / "profile2", budget_ms=2500)
    difference = np.abs(
        np.asarray(Image.open(early).convert("L"), float)
        - np.asarray(Image.open(late).convert("L"), float)
    )
    assert np.mean(difference > 30) > 0.002, "the pendulum did not move"


@pytest.mark.browser
def test_live_server_renders(puma, tmp_path):
    scene = build_scene(example2_case1(), puma)
    server = None
    try:
        url = scene.serve(quiet=True)
        server = scene.visualizer.window.server_proc
        assert url.startswith("http://127.0.0.1:")
        png = tmp_path / "live.png"
        screenshot(url, png, tmp_path / "profile")
        assert_robot_and_ghost_drawn(png)
    finally:
        scene.close()
    assert server is not None and server.poll() is not None, "meshcat server still running"
    assert scene.url is None and scene.visualizer is None


# ------------------------------------------------------------------- example-robot-data runs
def simulate_briefly(name: str) -> flexobs.SimulationResult:
    """0.4 s of an example-robot-data arm tracking a step on its first three joints, the
    estimate starting with a link-velocity error of 0.3 rad/s (or m/s) on every joint."""
    robot = flexobs.models.example_robot(name, EXAMPLE_STIFFNESS, EXAMPLE_ROTOR_INERTIA)
    target = np.zeros(robot.nv)
    target[:3] = [0.6, -0.4, 0.5]
    reference = flexobs.SigmoidReference(target)
    observer = flexobs.Observer(robot, flexobs.ObserverGains(k1=20.0, k2=20.0), reference)
    controller = flexobs.TrackingController(robot, reference)
    x_hat0 = np.zeros((4, robot.nv))
    x_hat0[1] = 0.3
    result = flexobs.simulate(observer, controller, 0.4, np.zeros(4 * robot.nv), x_hat0)
    assert result.status == "completed", result.message
    return result


@pytest.fixture(scope="module")
def saved_runs(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("runs")
    return {name: simulate_briefly(name).save(folder / f"{name}.npz") for name in ("ur5", "panda")}


@pytest.mark.browser
@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_cli_replays_a_saved_run_without_robot_options(saved_runs, tmp_path, name):
    """``flexobs replay RESULT --html PAGE``: the robot, its stiffness and rotor inertia come
    from the result file; the page, with the meshes simplified to the default budget, shows the
    arm and its ghost."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    completed = subprocess.run(
        [sys.executable, "-m", "flexobs", "replay", str(saved_runs[name]), "--html", "page.html"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert completed.returncode == 0, completed.stderr
    page = tmp_path / "page.html"
    png = tmp_path / f"{name}.png"
    screenshot(page.as_uri(), png, tmp_path / "profile", offline=True)
    # the arm fills a good part of the 800 x 600 view: 15400 (UR5) and 12600 (Panda) pixels of
    # its colour, the ghost 5200 and 1500
    assert_robot_and_ghost_drawn(png, robot_pixels=10000)


@pytest.mark.browser
def test_simplified_meshes_draw_the_same_silhouette(saved_runs, tmp_path):
    """The Panda drawn with every triangle and with the default budget covers the same pixels."""
    result = flexobs.load_result(saved_runs["panda"])
    # held at its last pose, so that both screenshots show the same picture whenever taken
    held = {key: np.repeat(getattr(result, key)[-1:], len(result.t), axis=0)
            for key in ("x", "x_hat", "xi", "reference", "u")}  # fmt: skip
    result = flexobs.SimulationResult(**{**result.__dict__, **held})
    counts = []
    for label, budget in (("full", None), ("simplified", 3000)):
        # velocity bars too short to see: the robot's own surfaces make the count
        page = replay(
            result, html=tmp_path / f"{label}.html", quiet=True, max_triangles=budget,
            velocity_scale=1e-6,
        )  # fmt: skip
        png = tmp_path / f"{label}.png"
        screenshot(page.html_path.as_uri(), png, tmp_path / f"profile_{label}", offline=True)
        counts.append(assert_robot_and_ghost_drawn(png, robot_pixels=10000)[0])
    full, simplified = counts
    # 2 %: the simplified surfaces move by well under a pixel at this size, but the shading at
    # the silhouette (where the colour test counts a pixel or not) shifts a little; measured:
    # 13130 and 13175 pixels (0.3 %), the same to a few pixels from one run to the next
    assert simplified == pytest.approx(full, rel=0.02), counts
