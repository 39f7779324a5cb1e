"""Tests of flexobs.paper.figures: importing flexobs leaves matplotlib's backend alone, and the
figures are still written as files.

Each check runs in a fresh Python process, since a backend, once chosen, stays for the process.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

TESTS_DIR = Path(__file__).resolve().parent
REPO = TESTS_DIR.parent

# Imports flexobs, writes the three figures of a synthetic pendulum run, and prints the backend
# matplotlib reports, whether pyplot was imported, and whether a backend was ever chosen.
_SCRIPT = """
import sys
sys.path.insert(0, {tests!r})
import matplotlib
import flexobs
from flexobs.paper import figures
from viewer_support import synthetic_result

result = synthetic_result(flexobs.models.elastic_pendulum(), duration=0.5)
out = {out!r}
figures.plot_error_components([result], ["run"], out + "/components.png")
figures.plot_w_squared([result], ["run"], 0, out + "/w.png")
figures.plot_error_norms([result], ["run"], out + "/norms.png")
chosen = matplotlib.rcParams._get_backend_or_none()
print("pyplot" if "matplotlib.pyplot" in sys.modules else "no-pyplot")
print("unchosen" if chosen is None else matplotlib.get_backend())
"""


def _run(tmp_path: Path, backend: str | None) -> list[str]:
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    if backend is not None:
        env["MPLBACKEND"] = backend
    env["PYTHONPATH"] = str(REPO)
    script = _SCRIPT.format(tests=str(TESTS_DIR), out=str(tmp_path))
    completed = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=120
    )
    assert completed.returncode == 0, completed.stderr
    for name in ("components.png", "w.png", "norms.png"):
        # a PNG file starts with these 8 bytes
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    return completed.stdout.split()


def test_no_backend_is_chosen_when_none_is_set(tmp_path: Path) -> None:
    """MPLBACKEND unset: flexobs writes its figures without ever choosing a backend, so that a
    later ``import matplotlib.pyplot`` (a notebook's) picks the one it would have picked."""
    assert _run(tmp_path, None) == ["no-pyplot", "unchosen"]


@pytest.mark.parametrize("backend", ["svg", "pdf"])
def test_a_chosen_backend_is_kept(tmp_path: Path, backend: str) -> None:
    """A backend chosen before flexobs is imported is still the backend after it wrote files."""
    assert _run(tmp_path, backend) == ["no-pyplot", backend]


def test_the_notebook_inline_backend_is_kept(tmp_path: Path) -> None:
    """The backend Jupyter sets for inline figures (matplotlib-inline, in the test extras)."""
    backend = "module://matplotlib_inline.backend_inline"
    assert _run(tmp_path, backend) == ["no-pyplot", backend]
