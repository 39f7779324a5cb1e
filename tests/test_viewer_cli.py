"""Tests of ``flexobs replay`` (flexobs.cli.replay): the page written, bad input as one line on
stderr, and a served replay that stops its meshcat server on Ctrl-C or SIGTERM.
"""

from __future__ import annotations

import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import pytest

TESTS_DIR = Path(__file__).resolve().parent
if str(TESTS_DIR) not in sys.path:  # the shared helpers live beside this file
    sys.path.insert(0, str(TESTS_DIR))
from viewer_support import REPO, nothing_written, one_link_robot, synthetic_result  # noqa: E402


@pytest.fixture(scope="module")
def pendulum_file(pendulum, tmp_path_factory) -> Path:
    result = synthetic_result(pendulum, moving=[0])
    return result.save(tmp_path_factory.mktemp("pendulum") / "pendulum.npz")


def run_cli(*args, cwd: Path, timeout=120) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run(
        [sys.executable, "-m", "flexobs", *args],
        cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout,
    )  # fmt: skip


def assert_one_line_error(completed: subprocess.CompletedProcess, pattern: str) -> None:
    assert completed.returncode == 2, completed.stderr
    assert "Traceback" not in completed.stderr
    lines = completed.stderr.strip().splitlines()
    assert len(lines) == 1, completed.stderr
    assert lines[0].startswith("flexobs replay: error: ")
    assert re.search(pattern, lines[0]), lines[0]


def test_cli_writes_the_page(pendulum_file, tmp_path):
    completed = run_cli("replay", str(pendulum_file), "--html", "page.html", "--speed", "0.5",
                        cwd=tmp_path)  # fmt: skip
    assert completed.returncode == 0, completed.stderr
    assert (tmp_path / "page.html").is_file()
    assert "wrote page.html" in completed.stdout and "at speed 0.5" in completed.stdout


@pytest.mark.parametrize(
    ("args", "pattern"),
    [
        (["missing.npz"], "does not exist"),
        (["corrupt.npz"], "not a readable flexobs result"),
        (["PENDULUM", "--robot", "puma560"], "computed for robot 'elastic_pendulum'.*'puma560'"),
        (["one_link.npz", "--robot", "one_link.urdf", "--stiffness", "100", "--rotor-inertia",
          "0.01"], "nowhere/meshes/link1.stl"),
    ],
)  # fmt: skip
def test_cli_bad_input_is_one_line_and_writes_nothing(pendulum_file, tmp_path, args, pattern):
    (tmp_path / "corrupt.npz").write_bytes(b"\x00garbage" * 100)
    robot = one_link_robot(tmp_path, "package://nowhere/meshes/link1.stl")
    synthetic_result(robot, duration=0.5).save(tmp_path / "one_link.npz")
    args = [str(pendulum_file) if a == "PENDULUM" else a for a in args]
    completed = run_cli("replay", *args, "--html", "page.html", cwd=tmp_path)
    assert_one_line_error(completed, pattern)
    assert nothing_written(tmp_path, keep={"corrupt.npz", "one_link.urdf", "one_link.npz"})


def test_cli_refuses_a_bad_speed(pendulum_file, tmp_path):
    completed = run_cli("replay", str(pendulum_file), "--speed", "0", cwd=tmp_path)
    assert completed.returncode == 2 and "expected a positive number" in completed.stderr
    assert "Traceback" not in completed.stderr


def _children(pid: int) -> list[int]:
    children = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                children.append(int(entry.name))
    return children


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc to find the server process")
@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_cli_serves_until_interrupted_and_stops_its_server(pendulum_file, tmp_path, stop):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    # As in a terminal: SIGINT at its default. A test run started in the background (``&`` in a
    # non-interactive shell) ignores SIGINT, children inherit that, and Python then installs no
    # KeyboardInterrupt handler, so Ctrl-C would never arrive.
    process = subprocess.Popen(
        [sys.executable, "-m", "flexobs", "replay", str(pendulum_file)],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(x) for x in process.stdout], daemon=True).start()
    try:
        url = None
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and url is None:
            try:
                line = lines.get(timeout=1)
            except queue.Empty:
                assert process.poll() is None, process.stderr.read()
                continue
            found = re.search(r"(http://127\.0\.0\.1:\d+/static/)", line)
            url = found and found.group(1)
        assert url, "no URL printed"
        assert lines.get(timeout=10).strip() == "serving until Ctrl-C"
        servers = _children(process.pid)
        assert servers, "no meshcat server subprocess"
        opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))
        with opener.open(url, timeout=10) as response:
            assert response.status == 200 and b"MeshCat" in response.read()
        process.send_signal(stop)
        assert process.wait(timeout=20) == 0, process.stderr.read()
        assert "Traceback" not in process.stderr.read()
        assert not [pid for pid in servers if _alive(pid)], "meshcat server left running"
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
