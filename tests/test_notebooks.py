"""The notebooks run, are stored without outputs, and the quick start's numbers are true.

Every notebook's code cells are executed in order in a scratch folder (MPLBACKEND Agg), with
what each cell prints captured. For ``quickstart.ipynb`` the test then checks, against runs it
makes itself through the command line:

- the shell commands the notebook shows (``flexobs example1 ...``, ``flexobs simulate ...``)
  reproduce the notebook's Python runs sample by sample, so the code and the commands describe
  the same configuration;
- every figure the prose states (the Example 1 table, the UR5 sentence) agrees with those runs
  to the digits written, so a claim goes stale the moment the code or the text changes;
- the numbers the code cells print agree with the results saved or recomputed;
- the replay page was written from the saved file alone.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import flexobs

NOTEBOOK_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))
QUICKSTART = NOTEBOOK_DIR / "quickstart.ipynb"

# A number as the notebook writes it: 0.17, 5.0e-4, 3, 1.732e-01.
NUMBER = r"\d+(?:\.\d+)?(?:e[-+]?\d+)?"

# Two runs of the same configuration integrate the same equations with the same method and
# tolerances from initial states built by the same formula, so they agree to rounding; the loop
# is stable, so rounding (1e-16 on states of order 1) cannot grow to this over a few seconds,
# while any change of a parameter moves the states by far more.
SAME_RUN_ATOL = 1e-12


# ---------------------------------------------------------------------------- helpers
def _read(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))


def _source(cell: dict) -> str:
    return "".join(cell["source"])


def _execute(path: Path, folder: Path) -> dict:
    """Run the code cells of ``path`` in ``folder``; the namespace and each cell's output."""
    document = _read(path)
    namespace: dict = {}
    printed: list[str] = []
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(folder)
        patch.setenv("MPLBACKEND", "Agg")
        for cell in document["cells"]:
            if cell["cell_type"] != "code":
                continue
            stream = io.StringIO()
            with contextlib.redirect_stdout(stream):
                exec(compile(_source(cell), path.name, "exec"), namespace)  # noqa: S102
            printed.append(stream.getvalue())
    pyplot = sys.modules.get("matplotlib.pyplot")
    if pyplot is not None:  # the notebook's figures are not needed past this point
        pyplot.close("all")
    return {"document": document, "namespace": namespace, "printed": printed, "folder": folder}


def _markdown_cell(document: dict, heading: str) -> str:
    """The text of the markdown cell that starts with ``heading``."""
    for cell in document["cells"]:
        if cell["cell_type"] == "markdown" and _source(cell).startswith(heading):
            return _source(cell)
    raise AssertionError(f"no markdown cell starts with {heading!r}")


def _shell_command(text: str, subcommand: str) -> list[str]:
    """The arguments of the one ``flexobs <subcommand>`` line in the fenced blocks of ``text``."""
    blocks = re.findall(r"```[^\n]*\n(.*?)```", text, flags=re.DOTALL)
    lines = [
        line.strip()
        for block in blocks
        for line in block.splitlines()
        if line.strip().startswith(f"flexobs {subcommand} ")
    ]
    assert len(lines) == 1, f"expected one 'flexobs {subcommand}' command, found {lines}"
    return shlex.split(lines[0])[1:]


def _half_unit(text: str) -> float:
    """Half a unit in the last digit written in ``text`` (``5.0e-4`` -> 0.05e-4)."""
    mantissa, _, exponent = text.partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 0.5 * 10.0 ** (-decimals) * 10.0 ** int(exponent or 0)


def _unit(text: str) -> float:
    return 2.0 * _half_unit(text)


def _agrees(text: str, value: float) -> bool:
    """``value`` rounds to the number written as ``text``."""
    return abs(float(text) - value) <= _half_unit(text) * (1 + 1e-9)  # 1e-9: float of the text


def _settles_below(result, level: float) -> float:
    """The first sample time from which ‖x̃‖ stays below ``level`` (inf if it ends above)."""
    below_to_the_end = np.logical_and.accumulate((result.error_norm < level)[::-1])[::-1]
    if not below_to_the_end.any():
        return np.inf
    return float(result.t[np.argmax(below_to_the_end)])


def _sample(result, time: float) -> int:
    # The sample at ``time`` exactly (1e-12: the grid is k * sample_time in floating point).
    matches = np.flatnonzero(np.isclose(result.t, time, rtol=0, atol=1e-12))
    assert matches.size == 1, f"no sample at t = {time} s in a run over {result.t[-1]} s"
    return int(matches[0])


def _norm(result, blocks: slice, time: float) -> float:
    """‖x̃‖ over the state blocks ``blocks`` (0: x̃1 ... 3: x̃4) at the sample at ``time``."""
    error = result.x[_sample(result, time)] - result.x_hat[_sample(result, time)]
    return float(np.sqrt(np.sum(error[blocks] ** 2)))


def _check_time_claim(claimed: str, actual: float, what: str) -> None:
    # "from t = 3.9 s" / "within 0.4 s": the tightest statement at the precision written.
    unit = _unit(claimed)
    assert float(claimed) - unit < actual <= float(claimed) + 1e-12, (
        f"{what}: the notebook says {claimed} s, the run gives {actual:g} s"
    )


def _check_value_claim(claimed: str, actual: float, what: str) -> None:
    message = f"{what}: the notebook says {claimed}, the run gives {actual:.4g}"
    assert _agrees(claimed, actual), message


def _run_cli(arguments: list[str], folder: Path) -> None:
    folder.mkdir()
    completed = subprocess.run(
        [sys.executable, "-m", "flexobs", *arguments],
        cwd=folder,
        capture_output=True,
        text=True,
        env={**os.environ, "MPLBACKEND": "Agg"},
        timeout=300,  # a guard against a hang, not a performance check
        check=False,
    )
    assert completed.returncode == 0, completed.stderr


def _assert_same_run(mine, theirs, label: str) -> None:
    np.testing.assert_array_equal(mine.t, theirs.t, err_msg=f"{label}: sample times")
    for name in ("x", "x_hat", "u", "reference", "xi"):
        np.testing.assert_allclose(
            getattr(mine, name),
            getattr(theirs, name),
            rtol=0,
            atol=SAME_RUN_ATOL,  # reason at SAME_RUN_ATOL
            err_msg=f"{label}: {name}",
        )


# ---------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    """Each notebook executed once for the whole module."""
    done: dict = {}

    def run(path: Path) -> dict:
        if path not in done:
            done[path] = _execute(path, tmp_path_factory.mktemp(path.stem))
        return done[path]

    return run


@pytest.fixture(scope="module")
def quickstart(executed):
    return executed(QUICKSTART)


@pytest.fixture(scope="module")
def cli_example1(quickstart, tmp_path_factory):
    """The notebook's ``flexobs example1`` command, run here: {P1: result}."""
    text = _markdown_cell(quickstart["document"], "## Example 1")
    folder = tmp_path_factory.mktemp("cli") / "example1"
    _run_cli([*_shell_command(text, "example1"), "--out", str(folder / "out")], folder)
    results = [flexobs.load_result(path) for path in sorted((folder / "out").glob("*.npz"))]
    return {result.settings["p1"]: result for result in results}


@pytest.fixture(scope="module")
def cli_ur5(quickstart, tmp_path_factory):
    """The notebook's ``flexobs simulate`` command, run here."""
    text = _markdown_cell(quickstart["document"], "## The observer on your own robot")
    folder = tmp_path_factory.mktemp("cli") / "simulate"
    _run_cli([*_shell_command(text, "simulate"), "--out", "cli.npz"], folder)
    return flexobs.load_result(folder / "cli.npz")


# ---------------------------------------------------------------------------- every notebook
@pytest.mark.parametrize("notebook", NOTEBOOKS, ids=lambda path: path.name)
def test_notebook_is_stored_without_outputs(notebook):
    document = _read(notebook)
    assert document["nbformat"] == 4
    for index, cell in enumerate(document["cells"]):
        if cell["cell_type"] == "code":
            assert cell["outputs"] == [], f"cell {index} of {notebook.name} has stored outputs"
            assert cell["execution_count"] is None, f"cell {index} of {notebook.name} was run"


@pytest.mark.parametrize("notebook", NOTEBOOKS, ids=lambda path: path.name)
def test_notebook_runs(notebook, executed):
    run = executed(notebook)
    n_code = sum(cell["cell_type"] == "code" for cell in run["document"]["cells"])
    assert len(run["printed"]) == n_code


# ---------------------------------------------------------------------------- the quick start
def test_quickstart_example1_is_the_shell_command(quickstart, cli_example1):
    runs = quickstart["namespace"]["results"]
    assert sorted(runs) == sorted(cli_example1)
    for p1, result in runs.items():
        _assert_same_run(result, cli_example1[p1], f"Example 1, P1 = {p1:g}")


def test_quickstart_ur5_is_the_shell_command(quickstart, cli_ur5):
    saved = flexobs.load_result(quickstart["folder"] / "ur5_run.npz")
    in_memory = quickstart["namespace"]["result"]
    np.testing.assert_array_equal(saved.x, in_memory.x)  # the file holds the run exactly
    np.testing.assert_array_equal(saved.x_hat, in_memory.x_hat)
    assert saved.robot["fingerprint"] == cli_ur5.robot["fingerprint"]  # robot, K and B3
    np.testing.assert_array_equal(saved.robot["stiffness"], cli_ur5.robot["stiffness"])
    np.testing.assert_array_equal(saved.robot["rotor_inertia"], cli_ur5.robot["rotor_inertia"])
    assert saved.settings["observer"] == cli_ur5.settings["observer"]  # gains and qd(t)
    assert saved.settings["controller"] == cli_ur5.settings["controller"]
    for name in ("t_final", "sample_time", "rtol", "atol", "feedback"):
        assert saved.settings[name] == cli_ur5.settings[name], name
    assert saved.stats["method"] == cli_ur5.stats["method"]
    _assert_same_run(saved, cli_ur5, "UR5")


def test_quickstart_example1_table(quickstart, cli_example1):
    """Every cell of the Example 1 table against the command-line runs."""
    text = _markdown_cell(quickstart["document"], "## Example 1")
    rows = [
        [cell.strip() for cell in line.strip().strip("|").split("|")]
        for line in text.splitlines()
        if line.startswith("|")
    ]
    header, body = rows[0], rows[2:]  # rows[1] is the alignment row
    assert header[0] == "P1"
    assert sorted(float(row[0]) for row in body) == sorted(cli_example1), "a row per P1 run"
    blocks = {"‖x̃‖": slice(0, 4), "‖(x̃1, x̃2)‖": slice(0, 2), "‖(x̃3, x̃4)‖": slice(2, 4)}
    checked = 0
    for row in body:
        result = cli_example1[float(row[0])]
        for column, claimed in zip(header[1:], row[1:], strict=True):
            what = f"P1 = {row[0]}, {column}"
            if at := re.fullmatch(rf"(‖.+‖) at t = ({NUMBER}) s", column):
                actual = _norm(result, blocks[at[1]], float(at[2]))
                _check_value_claim(claimed, actual, what)
            elif below := re.fullmatch(rf"‖x̃‖ < ({NUMBER}) from t =", column):
                time = re.fullmatch(rf"({NUMBER}) s", claimed)
                assert time, f"{what}: {claimed!r} is not a time"
                _check_time_claim(time[1], _settles_below(result, float(below[1])), what)
            else:
                raise AssertionError(f"the test cannot read the column {column!r}")
            checked += 1
    assert checked == 12


def test_quickstart_example1_prose(quickstart, cli_example1):
    text = " ".join(_markdown_cell(quickstart["document"], "## Example 1").split())
    # "A larger P1 speeds up the link part of the error (x̃1, x̃2)": at 1 s and at 5 s.
    assert "A larger P1 speeds up the link part of the error (x̃1, x̃2)" in text
    ordered = [cli_example1[p1] for p1 in sorted(cli_example1)]
    for time in (1.0, 5.0):
        link = [_norm(result, slice(0, 2), time) for result in ordered]
        assert all(np.diff(link) < 0), f"link errors at t = {time} s for P1 ascending: {link}"
    # "the motor part (x̃3, x̃4) does not depend on P1", sample by sample.
    assert "the motor part (x̃3, x̃4) does not depend on P1" in text
    motor = [result.x[:, 2:] - result.x_hat[:, 2:] for result in ordered]
    for other in motor[1:]:
        # Separate runs with their own steps: they agree to the integrator's global error, a
        # few rtol = 1e-8 on states of order 1, not to rounding.
        np.testing.assert_allclose(other, motor[0], rtol=0, atol=1e-7)


def test_quickstart_ur5_sentence(quickstart, cli_ur5):
    """The figures of the UR5 prose against the command-line run."""
    cell = _markdown_cell(quickstart["document"], "## The observer on your own robot")
    text = " ".join(cell.split())  # sentences may wrap
    start = re.findall(rf"‖x̃‖ starts at ({NUMBER})", text)
    crossings = re.findall(rf"below ({NUMBER}) within ({NUMBER}) s", text)
    values = re.findall(rf"is ({NUMBER}) at t = ({NUMBER}) s", text)
    assert len(start) == 1 and crossings and values, "the UR5 claims are no longer readable"
    _check_value_claim(start[0], cli_ur5.error_norm[0], "‖x̃‖ at t = 0")
    for level, time in crossings:
        _check_time_claim(time, _settles_below(cli_ur5, float(level)), f"below {level}")
    for value, time in values:
        _check_value_claim(value, _norm(cli_ur5, slice(0, 4), float(time)), f"at t = {time} s")
    # "The slowest part is the motor position error x̃3": over the second half of the run its
    # norm is above that of each other block.
    assert "slowest part is the motor position error x̃3" in text
    late = cli_ur5.t >= cli_ur5.t[-1] / 2
    norms = np.linalg.norm(cli_ur5.x[late] - cli_ur5.x_hat[late], axis=2)  # (N, 4)
    assert np.all(np.argmax(norms, axis=1) == 2)


def test_quickstart_printed_numbers(quickstart, cli_example1):
    printed = "".join(quickstart["printed"])
    # Example 1: one line per run, against the command-line runs.
    lines = re.findall(
        rf"P1 = ({NUMBER}): ‖x̃‖ = ({NUMBER}) at t = 1 s, ({NUMBER}) at t = ({NUMBER}) s, "
        rf"below 1e-4 from t = ({NUMBER}) s",
        printed,
    )
    assert sorted(float(line[0]) for line in lines) == sorted(cli_example1)
    for p1, at_1, at_end, t_end, settled in lines:
        result = cli_example1[float(p1)]
        _check_value_claim(at_1, _norm(result, slice(0, 4), 1.0), f"printed, P1 = {p1}, t = 1")
        assert float(t_end) == result.t[-1]
        _check_value_claim(at_end, _norm(result, slice(0, 4), result.t[-1]), f"P1 = {p1}, end")
        _check_value_claim(settled, _settles_below(result, 1e-4), f"printed, P1 = {p1}")
    # The UR5 line, against the saved file.
    saved = flexobs.load_result(quickstart["folder"] / "ur5_run.npz")
    line = re.search(
        rf"‖x̃‖ = ({NUMBER}) at t = 0 s, ({NUMBER}) at t = ({NUMBER}) s \((\w+), (\d+) "
        r"right-hand-side evaluations\)",
        printed,
    )
    assert line, f"the UR5 line is missing from the printed output:\n{printed}"
    error = saved.x - saved.x_hat
    _check_value_claim(line[1], float(np.sqrt(np.sum(error[0] ** 2))), "printed, UR5, t = 0")
    _check_value_claim(line[2], float(np.sqrt(np.sum(error[-1] ** 2))), "printed, UR5, end")
    assert float(line[3]) == saved.t[-1]
    assert line[4] == saved.stats["method"]
    assert int(line[5]) == saved.stats["rhs_evaluations"]


def test_quickstart_replays_the_saved_file(quickstart):
    scene = quickstart["namespace"]["scene"]
    page = quickstart["folder"] / "ur5_run.html"
    assert scene.html_path is not None
    assert (quickstart["folder"] / scene.html_path).resolve() == page.resolve()
    assert scene.robot_name == "ur5"
    assert scene.time_span == (0.0, 3.0)
    assert page.read_text(encoding="utf-8").lstrip().lower().startswith("<!doctype html")
    # What replay printed: the page's size and frame count.
    line = re.search(
        rf"wrote ur5_run.html \(({NUMBER}) MB, (\d+) frames\)", quickstart["printed"][-1]
    )
    assert line, quickstart["printed"][-1]
    _check_value_claim(line[1], page.stat().st_size / 1e6, "printed page size [MB]")
    assert int(line[2]) == scene.n_frames
