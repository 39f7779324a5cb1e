"""The notebooks run, are stored without outputs, and what they compute and say is true.

Each notebook is executed with nbclient in a kernel started in a scratch folder
(``notebook_support.execute``). It writes a JSON of its key numbers there; the tests run the
command-line equivalents the notebook shows in its markdown (``flexobs example1 ...``,
``flexobs estimate ...``) in a folder of their own and compare, so neither the code nor the
prose can go stale:

- the runs, logs and estimate files the notebook writes equal those of the commands, sample by
  sample;
- the key numbers equal those the commands print or write, to the digits they are printed
  with, and to rounding when the commands write them in full;
- every figure and every comparative claim of the markdown is recomputed from those runs.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from notebook_support import (
    NOTEBOOK_DIR,
    NUMBER,
    agrees_to_digits,
    execute,
    markdown_cell,
    option,
    prose,
    read_notebook,
    run_cli,
    shell_command,
    shell_commands,
)

import flexobs
from flexobs.cli import build_parser
from flexobs.compare.metrics import velocity_errors
from flexobs.paper.examples import EXAMPLE2_CASES
from flexobs.sweep import read_sweep

PENDULUM = NOTEBOOK_DIR / "01_elastic_pendulum.ipynb"
PUMA = NOTEBOOK_DIR / "02_puma560.ipynb"
OWN_ROBOT = NOTEBOOK_DIR / "03_your_robot_your_data.ipynb"
REGION = NOTEBOOK_DIR / "04_region_of_attraction.ipynb"
EXPECTED = (PENDULUM, PUMA, OWN_ROBOT, REGION)
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))

# Two runs of the same configuration, one in the notebook's kernel and one in the command's
# process, integrate the same equations with the same method and tolerances from initial states
# built by the same formula: they agree to rounding. The loops are stable, so rounding (1e-16
# on states of order 1) cannot grow to this over 10 s, while any change of a parameter moves the
# states by far more.
SAME_RUN_ATOL = 1e-12
# Numbers the commands write in full (summary.json) and the notebook computes from equal runs by
# the same function: the rates are least-squares slopes of log ‖x̃‖ over samples above 1e-7,
# where a 1e-12 difference of the states moves log ‖x̃‖ by at most 1e-5 per sample and the slope
# by far less; 1e-6 relative leaves room for that and for nothing else.
SAME_NUMBER_RTOL = 1e-6


# ---------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    """Each notebook executed once for the whole module, in a folder of its own."""
    done: dict = {}

    def run(path: Path) -> dict:
        if path not in done:
            done[path] = execute(path, tmp_path_factory.mktemp(path.stem))
        return done[path]

    return run


@pytest.fixture(scope="module")
def pendulum(executed):
    return executed(PENDULUM)


@pytest.fixture(scope="module")
def puma(executed):
    return executed(PUMA)


@pytest.fixture(scope="module")
def own_robot(executed):
    return executed(OWN_ROBOT)


@pytest.fixture(scope="module")
def region(executed):
    return executed(REGION)


def _load_runs(folder: Path, pattern: str) -> dict:
    return {path.name: flexobs.load_result(path) for path in sorted(folder.glob(pattern))}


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


def _sample(result, time: float) -> int:
    # The sample at ``time`` exactly (1e-12: the grid is k * sample_time in floating point).
    matches = np.flatnonzero(np.isclose(result.t, time, rtol=0, atol=1e-12))
    assert matches.size == 1, f"no sample at t = {time} s in a run over {result.t[-1]} s"
    return int(matches[0])


@pytest.fixture(scope="module")
def cli_example1(pendulum, tmp_path_factory):
    """The notebook's ``flexobs example1`` command, run here: its folder."""
    arguments = shell_command(markdown_cell(pendulum["document"], "## 3."), "example1")
    folder = tmp_path_factory.mktemp("cli_example1")
    run_cli(arguments, folder)
    return folder / option(arguments, "--out")


@pytest.fixture(scope="module")
def cli_example2(puma, tmp_path_factory):
    """The notebook's ``flexobs example2`` command, run here: its folder."""
    arguments = shell_command(markdown_cell(puma["document"], "## 2."), "example2")
    folder = tmp_path_factory.mktemp("cli_example2")
    run_cli(arguments, folder)
    return folder / option(arguments, "--out")


# ---------------------------------------------------------------------------- every notebook
def test_the_notebooks_are_there():
    missing = [path.name for path in EXPECTED if not path.is_file()]
    assert not missing, f"missing notebooks: {missing}"


@pytest.mark.parametrize("notebook", NOTEBOOKS, ids=lambda path: path.name)
def test_notebook_is_stored_without_outputs(notebook):
    document = read_notebook(notebook)
    assert document["nbformat"] == 4
    assert document["metadata"]["kernelspec"]["name"] == "python3"
    for index, cell in enumerate(document["cells"]):
        if cell["cell_type"] == "code":
            assert cell["outputs"] == [], f"cell {index} of {notebook.name} has stored outputs"
            assert cell["execution_count"] is None, f"cell {index} of {notebook.name} was run"


@pytest.mark.parametrize("notebook", EXPECTED, ids=lambda path: path.name)
def test_notebook_runs_in_its_folder(notebook, executed):
    before = sorted(path.name for path in NOTEBOOK_DIR.iterdir())
    run = executed(notebook)
    for index, cell in enumerate(run["document"].cells):
        if cell.cell_type == "code":
            errors = [out for out in cell.outputs if out["output_type"] == "error"]
            assert not errors, f"cell {index} of {notebook.name}: {errors}"
    # Executed here or by an earlier test, the notebook wrote nothing beside itself.
    assert sorted(path.name for path in NOTEBOOK_DIR.iterdir()) == before
    # Its introduction names the files it writes; they are in its folder.
    written = {path.name for path in run["folder"].iterdir()}
    assert f"{notebook.stem}.json" in written


# ---------------------------------------------------------------------------- 01: Example 1
def test_pendulum_runs_are_the_shell_command(pendulum, cli_example1):
    mine = _load_runs(pendulum["folder"], "example1_p1-*.npz")
    theirs = _load_runs(cli_example1, "example1_p1-*.npz")
    assert sorted(mine) == sorted(theirs) and len(mine) == 3
    for name in mine:
        _assert_same_run(mine[name], theirs[name], name)
        assert mine[name].settings["observer"] == theirs[name].settings["observer"], name


def test_pendulum_summary_is_the_commands(pendulum, cli_example1):
    """The notebook's norms and rates against the command's summary.json."""
    summary = json.loads((cli_example1 / "summary.json").read_text(encoding="utf-8"))
    theirs = {re.search(rf"P1 = ({NUMBER})", entry["label"])[1]: entry for entry in summary}
    mine = pendulum["key"]["runs"]
    assert sorted(mine) == sorted(theirs)
    for p1, numbers in mine.items():
        for name in ("rate", "rate_link", "rate_motor"):
            # reason at SAME_NUMBER_RTOL
            assert numbers[name] == pytest.approx(theirs[p1][name], rel=SAME_NUMBER_RTOL)
        for time, value in numbers["norm_at"].items():
            assert value == pytest.approx(theirs[p1]["norm_at"][time], rel=SAME_NUMBER_RTOL)


def test_pendulum_printed_lines_are_the_key_numbers(pendulum):
    printed = "".join(pendulum["printed"])
    lines = re.findall(
        rf"P1 = +({NUMBER}): ‖x̃‖ = ({NUMBER}) at 0 s, ({NUMBER}) at 1 s, ({NUMBER}) at 5 s, "
        rf"({NUMBER}) at 10 s; rates \[1/s\]: ‖x̃‖ ({NUMBER}), link ({NUMBER}), motor ({NUMBER})",
        printed,
    )
    assert len(lines) == 3, printed
    for p1, *values in lines:
        numbers = pendulum["key"]["runs"][p1]
        expected = [numbers["norm_at"][t] for t in ("0", "1", "5", "10")]
        expected += [numbers["rate"], numbers["rate_link"], numbers["rate_motor"]]
        for text, value in zip(values, expected, strict=True):
            assert agrees_to_digits(text, value, 4 if "e" in text else len(text) - 1), (p1, text)


def test_pendulum_model(pendulum):
    """The model's numbers against the bundled files and an independent h = ½ m g l sin q1."""
    robot = flexobs.models.elastic_pendulum()
    model = pendulum["key"]["model"]
    assert model["K"] == robot.K[0, 0] == 100.0  # the elastic-parameter file
    assert model["B3"] == robot.B3[0, 0] == 0.02
    assert model["B1"] == pytest.approx(0.4, rel=1e-12)  # J_L of the URDF, rounding only
    # m = 1 kg, l = 1 m, g = 9.81 m/s² (README): h(π/2) = ½ m g l.
    assert model["h_at_half_pi"] == pytest.approx(0.5 * 1.0 * 9.81 * 1.0, rel=1e-12)
    printed = pendulum["printed"][1]
    assert "differences from the model built from the URDF path: []" in printed


def test_pendulum_gains_cell(pendulum):
    """The gains' prose and printed (17) against the presets and an independent (17)."""
    text = prose(pendulum["document"], "## 2.")
    assert "k1 = 100, k2 = 10, P3 = P4 = H11 = H32 = 1, H31 = 0 and P1 = H21 = p1" in text
    for p1 in (1.0, 10.0, 30.0):
        described = flexobs.ObserverGains.example1(p1)
        assert (described.k1, described.k2) == (100.0, 10.0)
        assert (described.P3, described.P4, described.H11, described.H32) == (1, 1, 1, 1)
        assert (described.H31, described.P1) == (0, p1)
    lines = re.findall(
        rf"P1 = ({NUMBER}): k1 = ({NUMBER}), k2 = ({NUMBER}), H12 = ({NUMBER}), "
        rf"H21 = ({NUMBER}), H22 = ({NUMBER}), H42 = ({NUMBER}), Q1 = ({NUMBER}), "
        rf"Q2 = ({NUMBER})",
        pendulum["printed"][2],
    )
    assert len(lines) == 3
    K, B3, k1, k2, P3, P4, H11, H31, H32 = 100.0, 0.02, 100.0, 10.0, 1.0, 1.0, 1.0, 0.0, 1.0
    for p1, *values in lines:
        p1 = float(p1)
        expected = [
            k1,
            k2,
            -H31 * P3 / p1,  # H12 = -P1⁻¹ H31ᵀ P3
            p1,  # H21 = P1
            K,  # H22 = K
            P3 / P4 - K / B3,  # H42 = P4⁻¹ P3 − B3⁻¹ K
            2 * H11 * p1,  # Q1 = H11ᵀ P1 + P1 H11
            2 * H32 * P3,  # Q2
        ]
        assert [float(value) for value in values] == pytest.approx(expected, rel=1e-12)
    assert "refused: condition (22) violated: Q1" in pendulum["printed"][2]


def test_pendulum_simulation_prose(pendulum, cli_example1):
    text = prose(pendulum["document"], "## 3.")
    runs = _load_runs(cli_example1, "example1_p1-*.npz")
    reference = flexobs.SigmoidReference([1.0])
    for result in runs.values():
        t = result.t
        qd = np.array([reference.evaluate(time)[0, 0] for time in t[::50]])
        # "qd(t) = 1 − 2/(1 + eᵗ) = tanh(t/2)"
        np.testing.assert_allclose(qd, 1 - 2 / (1 + np.exp(t[::50])), rtol=0, atol=1e-14)
        np.testing.assert_allclose(qd, np.tanh(t[::50] / 2), rtol=0, atol=1e-14)
        for name in ("q1", "q1_dot", "q2", "q2_dot"):  # "the arm at rest at q = 0"
            np.testing.assert_array_equal(getattr(result, name)[0], 0.0, err_msg=name)
        assert result.error[0, 1, 0] == pytest.approx(-0.51, abs=1e-15)  # "x̃2(0) = −0.51"
        assert result.t[-1] == 10.0  # "10 s"
        assert result.settings["feedback"] == "state"  # "fed the true state"
    assert "x̃2(0) = −0.51" in text and "10 s" in text


def test_pendulum_p1_claims(pendulum, cli_example1):
    """§4-§5: atol; larger P1, faster link error; motor part independent of P1; at 5 s."""
    errors_text = prose(pendulum["document"], "## 4.")
    assert "`atol` = 1e-10" in errors_text
    runs = _load_runs(cli_example1, "example1_p1-*.npz")
    assert {result.settings["atol"] for result in runs.values()} == {1e-10}

    text = prose(pendulum["document"], "## 5.")
    assert "a larger P1 makes the link error converge faster" in text
    effect = pendulum["key"]["p1_effect"]
    p1_values = sorted(effect, key=float)
    fitted = [effect[p1]["fitted"] for p1 in p1_values]
    assert fitted == sorted(fitted) and len(set(fitted)) == 3
    for p1 in p1_values:
        # The slowest eigenvalue of [[-1, 1], [-P1 / J_L, -k1]], computed here independently:
        # λ = (k1 + 1)/2 − sqrt(((k1 − 1)/2)² − P1/J_L).
        slowest = (101.0 / 2) - math.sqrt((99.0 / 2) ** 2 - float(p1) / 0.4)
        assert effect[p1]["eigenvalue"] == pytest.approx(slowest, rel=1e-12)
        # A least-squares fit over t >= 0.5 s, where the fast mode (rate ~100) has died out:
        # the slow eigenvalue to within 1 %.
        assert effect[p1]["fitted"] == pytest.approx(slowest, rel=1e-2)

    assert "The motor part (x̃3, x̃4) does not depend on P1 at all" in text
    ordered = [runs[f"example1_p1-{p1}.npz"] for p1 in p1_values]
    motor = [result.error[:, 2:] for result in ordered]
    for other in motor[1:]:
        # Separate runs with their own steps: they agree to the integrator's global error, a
        # few rtol = 1e-8 on states of order 1, not to rounding.
        np.testing.assert_allclose(other, motor[0], rtol=0, atol=1e-7)

    assert "for P1 = 30 it is most of what is left of x̃ at t = 5 s" in text
    at_5 = ordered[-1].error[_sample(ordered[-1], 5.0)]
    link, motor_part = np.linalg.norm(at_5[:2]), np.linalg.norm(at_5[2:])
    assert motor_part > link
    assert effect["30"]["link_at_5"] == pytest.approx(link, rel=1e-6)  # SAME_NUMBER_RTOL
    assert effect["30"]["motor_at_5"] == pytest.approx(motor_part, rel=1e-6)


@pytest.fixture(scope="module")
def cli_certificates(pendulum, tmp_path_factory):
    """The notebook's ``flexobs certify`` command for each P1, and without --alpha1: JSONs."""
    arguments = shell_command(markdown_cell(pendulum["document"], "## 6."), "certify")
    folder = tmp_path_factory.mktemp("cli_certify")
    documents = {}
    for p1 in ("1", "10", "30", "default"):
        changed = list(arguments)
        if p1 == "default":  # the same command without --alpha1
            at = changed.index("--alpha1")
            del changed[at : at + 2]
        else:
            changed[changed.index("--p1") + 1] = p1
        changed[changed.index("--json") + 1] = f"{p1}.json"
        run_cli(changed, folder)
        documents[p1] = json.loads((folder / f"{p1}.json").read_text(encoding="utf-8"))
    return documents


def test_pendulum_certificates_are_the_commands(pendulum, cli_certificates):
    certificates = pendulum["key"]["certificates"]
    assert sorted(certificates) == ["1", "10", "30"]
    for p1, row in certificates.items():
        (cli_row,) = cli_certificates[p1]["rows"]
        for bound in ("paper", "sharp"):
            mine, theirs = row[bound]["alpha1_1"], cli_row[bound]
            assert theirs["alpha1"] == 1.0
            for name, value in mine.items():
                expected = math.inf if theirs[name] is None else theirs[name]  # JSON: inf
                # The same functions on the same robot and gains (the sharp bisection and the
                # sampled bounds are seeded): equal but for the last bits.
                assert value == pytest.approx(expected, rel=1e-12), (p1, bound, name)
    (default_row,) = cli_certificates["default"]["rows"]
    for bound in ("paper", "sharp"):
        mine = certificates["10"][bound]["default"]
        assert mine["alpha1"] == pytest.approx(default_row[bound]["alpha1"], rel=1e-12)
        assert mine["holds"] == default_row[bound]["holds"]


def test_pendulum_certificate_claims(pendulum, cli_example1):
    """§6, each claim: C1M = 0, infinite radius, paper = sharp, the rates, the envelope, α1."""
    text = prose(pendulum["document"], "## 6.")
    certificates = pendulum["key"]["certificates"]
    runs = _load_runs(cli_example1, "example1_p1-*.npz")
    p1_values = sorted(certificates, key=float)
    assert "C1 = 0 and C1M = 0: the region is unbounded (the radius is infinite)" in text
    assert "the paper's and the sharp certificates coincide" in text
    for p1 in p1_values:
        paper, sharp = (certificates[p1][bound]["alpha1_1"] for bound in ("paper", "sharp"))
        assert paper["C1M"] == 0.0 and paper["radius"] == sharp["radius"] == math.inf
        assert paper["rate"] == sharp["rate"] and paper["holds"] and sharp["holds"]
        # (23), (24) by hand: γ1 = ½ min(P1, B1m, P3, P4), γ2 = ½ max(P1, B1M, P3, P4),
        # γ3 = min(½ λm(Q1), β0, ½ λm(Q2), k2 λm(P4)) with β0 = min(½ k1 B1m, ½ λm(Q1),
        # ½ λm(Q2), k2 λm(P4)); Q1 = 2 P1, Q2 = 2, B1m = B1M = J_L = 0.4, k1 = 100, k2 = 10.
        gamma1 = 0.5 * min(float(p1), 0.4, 1.0, 1.0)
        gamma2 = 0.5 * max(float(p1), 0.4, 1.0, 1.0)
        gamma3 = min(float(p1), 0.5 * 100 * 0.4, 1.0, 10.0)
        assert paper["gamma1"] == pytest.approx(gamma1, rel=1e-12)
        assert paper["gamma2"] == pytest.approx(gamma2, rel=1e-12)
        assert paper["gamma3"] == pytest.approx(gamma3, rel=1e-12)
        assert paper["rate"] == pytest.approx(gamma3 / (2 * gamma2), rel=1e-12)
    assert "it falls as P1 grows" in text and "while the measured rate rises" in text
    guaranteed = [certificates[p1]["paper"]["alpha1_1"]["rate"] for p1 in p1_values]
    measured = [pendulum["key"]["runs"][p1]["rate"] for p1 in p1_values]
    assert guaranteed[0] > guaranteed[1] > guaranteed[2]
    assert measured[0] < measured[1] < measured[2]
    # "Every run stays under its certified envelope": recomputed here from the command's runs.
    assert "Every run stays under its certified envelope" in text
    for p1 in p1_values:
        result = runs[f"example1_p1-{p1}.npz"]
        numbers = certificates[p1]["paper"]["alpha1_1"]
        envelope = math.sqrt(numbers["gamma2"] / numbers["gamma1"]) * result.error_norm[0]
        ratio = result.error_norm / (envelope * np.exp(-numbers["rate"] * result.t))
        assert ratio.max() < 1.0
        mine = certificates[p1]["paper"]["largest_ratio_to_envelope"]
        assert mine == pytest.approx(ratio.max(), rel=1e-6)  # SAME_NUMBER_RTOL
    # "the link overshoot[s] the reference's speed by more than 20 %, so the default α1 does not
    # cover the run and the certificate does not hold along it. With α1 = 1 rad/s it does."
    assert "overshoot the reference's speed by more than 20 %" in text
    assert "With α1 = 1 rad/s it does" in text
    reference = flexobs.SigmoidReference([1.0])
    for p1 in p1_values:
        result = runs[f"example1_p1-{p1}.npz"]
        peak_reference = max(abs(reference.evaluate(t)[1, 0]) for t in result.t)
        peak_link = np.abs(result.q1_dot).max()
        assert 1.2 * peak_reference < peak_link <= 1.0
        for bound in ("paper", "sharp"):
            row = certificates[p1][bound]
            assert row["default"]["holds"] and not row["along_the_run"]["holds"]
            assert row["default"]["alpha1"] == pytest.approx(1.2 * peak_reference, rel=1e-6)
            assert row["alpha1_1"]["holds"]


# ---------------------------------------------------------------------------- 02: PUMA 560
def test_puma_runs_are_the_shell_command(puma, cli_example2):
    mine = _load_runs(puma["folder"], "example2_case*.npz")
    theirs = _load_runs(cli_example2, "example2_case*.npz")
    assert sorted(mine) == sorted(theirs) and len(mine) == 3
    for name in mine:
        _assert_same_run(mine[name], theirs[name], name)


def test_puma_summary_is_the_commands(puma, cli_example2):
    summary = json.loads((cli_example2 / "summary.json").read_text(encoding="utf-8"))
    theirs = {re.search(r"case (\d)", entry["label"])[1]: entry for entry in summary}
    mine = puma["key"]["runs"]
    assert sorted(mine) == sorted(theirs) == ["1", "2", "3"]
    for case, numbers in mine.items():
        # reason at SAME_NUMBER_RTOL
        assert numbers["rate"] == pytest.approx(theirs[case]["rate"], rel=SAME_NUMBER_RTOL)
        joints = theirs[case]["rate_joints"]
        assert numbers["rate_link2"] == pytest.approx(joints["1"], rel=SAME_NUMBER_RTOL)
        assert numbers["rate_link3"] == pytest.approx(joints["2"], rel=SAME_NUMBER_RTOL)
        for time, value in numbers["norm_at"].items():
            assert value == pytest.approx(theirs[case]["norm_at"][time], rel=SAME_NUMBER_RTOL)


def test_puma_model_and_modes(puma):
    """K and B3 from the file; the modes against the file's own independent computation."""
    robot = flexobs.models.puma560()
    model = puma["key"]["model"]
    assert model["K"] == np.diag(robot.K).tolist()
    assert model["B3"] == np.diag(robot.B3).tolist()
    # puma560.elastic.toml states its modes at q = 0, computed with scipy.linalg.eigh (a
    # symmetric generalised solver; the notebook uses a plain eigenvalue solve): to the 0.01 Hz
    # it writes.
    parameters = (NOTEBOOK_DIR.parent / "urdf" / "puma560.elastic.toml").read_text("utf-8")
    line = next(line for line in parameters.splitlines() if re.search(r"Hz \[1\]", line))
    stated = [float(value) for value in re.findall(rf"({NUMBER}) Hz", line)]
    assert len(stated) == len(model["modes_hz"]) == 6
    np.testing.assert_allclose(model["modes_hz"], stated, rtol=0, atol=0.005 * (1 + 1e-9))
    assert "stiffness" in puma["printed"][1] and "[joints.joint1]" in puma["printed"][1]


def test_puma_cases_prose(puma, cli_example2):
    text = prose(puma["document"], "## 2.")
    assert (
        "k1 = 100, k2 = 10, P3 = P4 = H11 = I, H31 = 0 and P1 = diag(1, p1, p2, 1, 1, 1), "
        "H32 = diag(1, p3, p4, 1, 1, 1)" in text
    )
    runs = _load_runs(cli_example2, "example2_case*.npz")
    printed = puma["printed"][2]
    for case in (1, 2, 3):
        p1, p2, p3, p4 = EXAMPLE2_CASES[case]
        gains = flexobs.ObserverGains.example2(case)
        assert (gains.k1, gains.k2, gains.P3, gains.P4, gains.H11, gains.H31) == (
            100.0, 10.0, 1.0, 1.0, 1.0, 0.0,
        )  # fmt: skip
        np.testing.assert_array_equal(gains.P1, [1, p1, p2, 1, 1, 1])
        np.testing.assert_array_equal(gains.H32, [1, p3, p4, 1, 1, 1])
        assert f"case {case}: (p1, p2, p3, p4) = {EXAMPLE2_CASES[case]}" in printed
        result = runs[f"example2_case{case}.npz"]
        for name in ("q1", "q1_dot", "q2", "q2_dot"):  # "at rest at q = 0"
            np.testing.assert_array_equal(getattr(result, name)[0], 0.0, err_msg=name)
        assert result.t[-1] == 10.0
        # The introduction's "qd(t) = tanh(t/2) on links 2 and 3" (the others at 0).
        qd = result.reference[:, 0]  # (N, n): qd, of (qd, qd', qd'')
        for joint in (1, 2):
            np.testing.assert_allclose(qd[:, joint], np.tanh(result.t / 2), rtol=0, atol=1e-14)
        np.testing.assert_array_equal(qd[:, [0, 3, 4, 5]], 0.0)
        # "x̂2(0) = x̂4(0) = 0.01 on links 2 and 3 in the error coordinates (6)"
        x_hat_error_coordinates = result.x_hat[0]
        np.testing.assert_allclose(x_hat_error_coordinates[[1, 3]][:, [1, 2]], 0.01, atol=1e-15)
        np.testing.assert_array_equal(x_hat_error_coordinates[[1, 3]][:, [0, 3, 4, 5]], 0.0)


def test_puma_figures_prose(puma):
    text = prose(puma["document"], "## 3.")
    assert "From case 1 to case 3 both links converge faster" in text
    runs = puma["key"]["runs"]
    for name in ("rate_link2", "rate_link3"):
        rates = [runs[case][name] for case in ("1", "2", "3")]
        assert rates[0] < rates[1] < rates[2], (name, rates)
    # "below about 1e-18 (the square of ten times the integrator's absolute tolerance)"
    assert "below about 1e-18 (the square of ten times the integrator's absolute tolerance)" in text
    saved = flexobs.load_result(puma["folder"] / "example2_case1.npz")
    assert (10 * saved.settings["atol"]) ** 2 == pytest.approx(1e-18, rel=1e-12)


@pytest.fixture(scope="module")
def puma_cli_replay(puma):
    """``flexobs replay`` as the notebook's markdown gives it, on the notebook's result file."""
    arguments = shell_command(markdown_cell(puma["document"], "## 4."), "replay")
    folder = puma["folder"] / "cli_replay"
    folder.mkdir()
    result_file = arguments[1]  # after the subcommand
    (folder / result_file).write_bytes((puma["folder"] / result_file).read_bytes())
    stdout = run_cli(arguments, folder)
    return folder / option(arguments, "--html"), stdout


def test_puma_replay_page(puma, puma_cli_replay):
    cli_page, stdout = puma_cli_replay
    replay = puma["key"]["replay"]
    page = puma["folder"] / replay["page"]
    assert page.name == cli_page.name
    # meshcat gives every object a fresh uuid1, so the pages differ in those bytes only: the
    # same scene, frames and playback make pages of the same length to the byte.
    assert page.stat().st_size == cli_page.stat().st_size == replay["bytes"]
    frames = re.search(r"(\d+) frames", stdout)
    assert frames and int(frames[1]) == replay["frames"]
    assert replay["time_span"] == [0.0, 10.0]
    text = prose(puma["document"], "## 4.")
    assert "`error_gain=20`" in text and "10 frames per second" in text
    arguments = shell_command(markdown_cell(puma["document"], "## 4."), "replay")
    assert option(arguments, "--fps") == "10" and option(arguments, "--error-gain") == "20"
    assert replay["frames"] == 101  # 10 s at 10 frames/s, both ends
    line = re.search(
        rf"wrote {page.name} \(({NUMBER}) MB, (\d+) frames\)", "".join(puma["printed"])
    )
    assert line and float(line[1]) == pytest.approx(replay["bytes"] / 1e6, abs=0.005)
    assert int(line[2]) == replay["frames"]


def test_puma_replay_shows_inline_offline(puma):
    """The scene's cell displays the page itself (an iframe's srcdoc), fetching nothing."""
    cells = [cell for cell in puma["document"].cells if cell.cell_type == "code"]
    replay_cell = next(cell for cell in cells if "flexobs.replay(" in cell.source)
    shown = [out for out in replay_cell.outputs if out["output_type"] == "execute_result"]
    assert len(shown) == 1
    html = shown[0]["data"]["text/html"]
    assert "<iframe srcdoc=" in html
    assert 'src="http' not in html  # no server, no address
    assert len(html) > 0.9 * puma["key"]["replay"]["bytes"]  # the whole page, escaped


# ---------------------------------------------------------------------------- 03: own robot
@pytest.fixture(scope="module")
def cli_own_robot(own_robot, tmp_path_factory):
    """The notebook's commands in a folder of their own, from its elastic and sensor files."""
    document = own_robot["document"]
    folder = tmp_path_factory.mktemp("cli_own_robot")
    for name in ("ur5.elastic.toml", "sensors.toml"):
        (folder / name).write_bytes((own_robot["folder"] / name).read_bytes())
    run_cli(shell_command(markdown_cell(document, "## 2."), "simulate"), folder)
    printed = {}
    for heading in ("## 3.", "## 5."):
        for arguments in shell_commands(markdown_cell(document, heading), "estimate"):
            printed[Path(option(arguments, "--out")).stem] = run_cli(arguments, folder)
    return folder, printed


def _per_joint_rms(stdout: str, robot) -> tuple[list[str], list[str]]:
    rows = dict(
        (match[0], (match[1], match[2]))
        for match in re.findall(rf"^\s+(\S+)\s+({NUMBER})\s+({NUMBER})$", stdout, re.MULTILINE)
    )
    assert sorted(rows) == sorted(robot.joint_names), stdout
    return [rows[name][0] for name in robot.joint_names], [rows[n][1] for n in robot.joint_names]


def test_own_robot_log_is_the_commands(own_robot, cli_own_robot):
    folder, _ = cli_own_robot
    robot = flexobs.models.load("ur5", parameters_file=folder / "ur5.elastic.toml")
    for name in ("ur5.csv", "ur5_truth.csv"):
        mine = own_robot["folder"] / name
        theirs = folder / name
        if name == "ur5.csv":
            a, b = (
                flexobs.read_log(mine, robot.joint_names),
                flexobs.read_log(theirs, robot.joint_names),
            )
            for field in ("t", "y1", "y2", "u", "qd"):
                np.testing.assert_allclose(
                    getattr(a, field), getattr(b, field), rtol=0, atol=SAME_RUN_ATOL
                )
        else:
            t_a, x_a = flexobs.read_estimates(mine, robot.joint_names)
            t_b, x_b = flexobs.read_estimates(theirs, robot.joint_names)
            np.testing.assert_array_equal(t_a, t_b)
            np.testing.assert_allclose(x_a, x_b, rtol=0, atol=SAME_RUN_ATOL)


def test_own_robot_estimates_are_the_commands(own_robot, cli_own_robot):
    """Each estimate file of the notebook against the command's on the command's own log."""
    folder, printed = cli_own_robot
    robot = flexobs.models.load("ur5", parameters_file=folder / "ur5.elastic.toml")
    assert sorted(printed) == sorted(
        ["observer_paper_cli", "observer_designed", "finite_difference", "ekf"]
    )
    t_true, x_true = flexobs.read_estimates(folder / "ur5_truth.csv", robot.joint_names)
    for stem, stdout in printed.items():
        label = "observer_paper" if stem == "observer_paper_cli" else stem
        mine = flexobs.read_estimates(own_robot["folder"] / f"{label}.csv", robot.joint_names)
        theirs = flexobs.read_estimates(folder / f"{stem}.csv", robot.joint_names)
        np.testing.assert_array_equal(mine[0], theirs[0])
        # The same estimator on equal logs (previous test): equal to rounding.
        np.testing.assert_allclose(mine[1], theirs[1], rtol=0, atol=SAME_RUN_ATOL)
        # The per-joint RMS the command prints (4 significant digits) against the notebook's.
        errors = own_robot["key"]["errors"][label]
        link, motor = _per_joint_rms(stdout, robot)
        for text, value in zip(
            link + motor, errors["link_rms_per_joint"] + errors["motor_rms_per_joint"], strict=True
        ):
            assert agrees_to_digits(text, value, 4), (label, text, value)
        # And the notebook's table against the command's files, recomputed here.
        recomputed = velocity_errors(t_true, theirs[1], x_true, skip=0.5)
        for name in ("link_rms", "link_peak", "motor_rms", "motor_peak"):
            assert errors[name] == pytest.approx(recomputed[name], rel=1e-9), (label, name)


def test_own_robot_python_equals_the_command(own_robot):
    assert own_robot["key"]["cli_python_difference"] == 0.0
    printed = "".join(own_robot["printed"])
    assert "largest difference between the two estimate files: 0.0e+00" in printed


def test_own_robot_design(own_robot, cli_own_robot):
    """§4: the design's rate and step; ``--gains auto`` designs the same gains for that step."""
    _, printed = cli_own_robot
    text = prose(own_robot["document"], "## 4.")
    design = own_robot["key"]["design"]
    assert "a decay rate of at least 2 1/s" in text
    assert design["rate"] >= 2.0
    assert '`method="exponential"`' in text and design["method"] == "exponential"
    used = re.search(
        rf"gains designed for sensors.toml \(k1 ({NUMBER}), (\w+) step\)",
        printed["observer_designed"],
    )
    assert used, printed["observer_designed"]
    assert float(used[1]) == pytest.approx(design["k1"], rel=5e-6)  # printed with %g
    assert used[2] == design["method"]
    # The estimate files of the two are equal (test_own_robot_estimates_are_the_commands).
    # The design predicts a lower RMS than the paper's gains on every joint.
    assert all(
        new < old
        for new, old in zip(
            design["predicted_link_rms_designed"], design["predicted_link_rms_paper"], strict=True
        )
    )


def test_own_robot_prose(own_robot, cli_own_robot):
    folder, _ = cli_own_robot
    document = own_robot["document"]
    sensors = flexobs.Sensors.from_toml(folder / "sensors.toml")
    text = prose(document, "## 2.")
    assert "1 kHz, 14-bit link encoders, 17-bit motor encoders behind a 100:1 gear" in text
    assert sensors.sample_rate == 1000.0
    joint = sensors.default
    assert (joint.link_counts, joint.motor_counts, joint.gear_ratio) == (2**14, 2**17, 100.0)
    assert (joint.link_noise, joint.motor_noise, joint.torque_noise) == (0.0, 0.0, 0.0)
    assert "qd = 0.4 tanh(t/2) rad on every joint for 2 s from rest" in text
    robot = flexobs.models.load("ur5", parameters_file=folder / "ur5.elastic.toml")
    t, x = flexobs.read_estimates(folder / "ur5_truth.csv", robot.joint_names)
    assert t[-1] == pytest.approx(2.0, abs=1e-12)
    np.testing.assert_array_equal(x[0, [1, 3]], 0.0)  # from rest
    log = flexobs.read_log(folder / "ur5.csv", robot.joint_names)
    np.testing.assert_allclose(log.qd, 0.4 * np.tanh(log.t / 2)[:, None] * np.ones(6), atol=1e-12)
    # §5: "the table ... decides the ranking": the printed ranking is the table's order.
    errors = own_robot["key"]["errors"]
    assert own_robot["key"]["link_ranking"] == sorted(errors, key=lambda k: errors[k]["link_rms"])
    assert "20 Hz low-pass, the default" in prose(document, "## 5.")
    assert flexobs.FiniteDifference(robot).describe()["cutoff"] == [20.0] * robot.nv


# ---------------------------------------------------------------------------- 04: region
SUMMARY_FIELDS = (
    "k1", "runs", "converged", "measured_radius", "first_failure", "median_rate",
    "paper_radius", "sharp_radius", "paper_holds", "sharp_holds",
)  # fmt: skip


@pytest.fixture(scope="module")
def cli_certify_grid(region, tmp_path_factory):
    """The notebook's ``flexobs certify`` over its k1 grid: the JSON."""
    arguments = shell_command(markdown_cell(region["document"], "## 1."), "certify")
    folder = tmp_path_factory.mktemp("cli_certify_grid")
    run_cli(arguments, folder)
    return json.loads((folder / option(arguments, "--json")).read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def cli_sweep(region, tmp_path_factory):
    """The notebook's ``flexobs sweep``: its summary and its sweep file."""
    commands = shell_commands(markdown_cell(region["document"], "## 3."), "sweep")
    (arguments,) = [command for command in commands if "--scheduler" not in command]
    folder = tmp_path_factory.mktemp("cli_sweep")
    run_cli(arguments, folder)
    summary = json.loads((folder / option(arguments, "--summary")).read_text(encoding="utf-8"))
    return summary, read_sweep(folder / option(arguments, "--out"))


def test_region_certificates_are_the_commands(region, cli_certify_grid):
    mine = region["key"]["certificates"]
    rows = {f"{row['k1']:g}": row for row in cli_certify_grid["rows"]}
    assert sorted(mine, key=float) == sorted(rows, key=float) and len(mine) == 7
    # "for k1 from 1 to 1e6 1/s"
    assert min(map(float, mine)) == 1.0 and max(map(float, mine)) == 1e6
    for k1, numbers in mine.items():
        for bound in ("paper", "sharp"):
            theirs = rows[k1][bound]
            for name, value in numbers[bound].items():
                expected = math.inf if theirs[name] is None else theirs[name]
                # The same functions on the same robot, gains and seeded bounds: rounding only.
                assert value == pytest.approx(expected, rel=1e-12), (k1, bound, name)


def test_region_certificate_claims(region, cli_certify_grid):
    text = prose(region["document"], "## 1.")
    rows = sorted(cli_certify_grid["rows"], key=lambda row: row["k1"])
    k1 = [row["k1"] for row in rows]
    paper = [row["paper"]["radius"] or 0.0 for row in rows]
    sharp = [row["sharp"]["radius"] for row in rows]
    threshold = rows[0]["paper"]["k1_any_region"]
    # "it certifies no region at all below k1_any_region (printed), and a radius growing with
    # k1 above it"
    assert "it certifies no region at all below `k1_any_region` (printed)" in text
    assert k1[0] < threshold < k1[-1]
    for value, radius, row in zip(k1, paper, rows, strict=True):
        assert (radius > 0) == (value > threshold) == row["paper"]["holds"], value
    above = [radius for value, radius in zip(k1, paper, strict=True) if value > threshold]
    assert len(above) >= 2 and all(np.diff(above) > 0)
    # "the link-speed bound α1 (the reference's peak speed plus 20 %)": qd' = ½ sech²(t/2) on
    # links 2 and 3 peaks at t = 0, ‖qd'‖ = ½ √2.
    for row in rows:
        for bound in ("paper", "sharp"):
            assert row[bound]["alpha1"] == pytest.approx(1.2 * 0.5 * math.sqrt(2), rel=1e-9)
    # "whose smallest link inertia B1m is small against its Coriolis bound C1M"
    assert "whose smallest link inertia B1m is small against its Coriolis bound C1M" in text
    bounds = cli_certify_grid["bounds"]
    assert bounds["B1m"] < bounds["C1M"] / 10
    printed = "".join(region["printed"])
    line = re.search(rf"k1 > k1_any_region = ({NUMBER}) 1/s", printed)
    assert line and agrees_to_digits(line[1], threshold, 4)
    # "the sharp certificate certifies a region for every k1 of the grid, with a radius that
    # grows with k1, and at large k1 in proportion to it: radius / k1 changes by less than
    # 0.1 % from k1 = 1e3 1/s on"
    assert "certifies a region for every k1 of the grid" in text
    assert all(row["sharp"]["holds"] for row in rows) and all(radius > 0 for radius in sharp)
    assert all(np.diff(sharp) > 0)
    assert "changes by less than 0.1 % from k1 = 1e3 1/s on" in text
    ratios = np.array(sharp) / np.array(k1)
    large = ratios[np.array(k1) >= 1e3]
    assert len(large) >= 3 and large.max() / large.min() - 1 < 1e-3
    with_100 = ratios[np.array(k1) >= 100]  # the tightest statement: not from 100 on
    assert with_100.max() / with_100.min() - 1 >= 1e-3


def test_region_sweep_is_the_commands(region, cli_sweep):
    summary, (header, records) = cli_sweep
    mine = region["key"]["sweep"]
    theirs = summary["summary"]
    assert [row["k1"] for row in mine] == [row["k1"] for row in theirs]
    for mine_row, their_row in zip(mine, theirs, strict=True):
        for name in SUMMARY_FIELDS:
            expected = their_row[name]
            if isinstance(expected, float):
                # The runs are deterministic whichever executor ran them (Dask here, local
                # processes there): the same numbers but for the last bits.
                assert mine_row[name] == pytest.approx(expected, rel=1e-9), name
            else:
                assert mine_row[name] == expected, name
    my_header, my_records = read_sweep(region["folder"] / "sweep.jsonl")
    assert my_header["plan"] == header["plan"] and my_header["directions"] == header["directions"]
    assert sorted(my_records) == sorted(records)
    for index, record in records.items():
        assert my_records[index]["status"] == record["status"], index


def test_region_sweep_claims(region, cli_sweep, cli_certify_grid):
    text = prose(region["document"], "## 2.")
    summary, (header, records) = cli_sweep
    plan = header["plan"]
    # "from initial errors ... for each radius and each random unit direction ... over 1 s"
    assert "over 1 s" in text and plan["t_final"] == 1.0
    assert "a tenth of V0(0)" in text and plan["converge_fraction"] == 0.1
    assert plan["directions"] == 2 and len(plan["radii"]) == 4 and len(records) == 24
    assert "With two directions and four radii" in text and "24 runs" in text
    assert "three values of k1" in prose(region["document"], "# The region")
    assert len(plan["k1"]) == 3
    # "for every k1 the measured radius is at least the sharp certified one, and that at least
    # the paper's (which is 0 at these k1)"
    for row in summary["summary"]:
        assert row["measured_radius"] is not None
        assert row["measured_radius"] >= row["sharp_radius"] >= row["paper_radius"] == 0.0
    # §1: "Both are far below what the sweep of §2 measures": at least 100 times below.
    assert "Both are far below what the sweep of §2 measures" in prose(region["document"], "## 1.")
    for row in summary["summary"]:
        assert row["measured_radius"] > 100 * row["sharp_radius"]
    # "a LocalCluster of two worker processes"
    assert "a `LocalCluster` of two worker processes" in text
    cell = next(
        cell for cell in region["document"].cells
        if cell.cell_type == "code" and "LocalCluster(" in cell.source
    )  # fmt: skip
    assert "n_workers=2" in cell.source and "scheduler=cluster.scheduler_address" in cell.source
    # "its scratch space kept in the working folder"
    assert "its scratch space kept in the working folder" in text
    assert (region["folder"] / "dask-scratch-space").is_dir()


def test_region_dask_commands_are_valid(region):
    """The cluster commands of §3 parse: each option is one that flexobs sweep takes."""
    text = markdown_cell(region["document"], "## 3.")
    commands = shell_commands(text, "sweep")
    assert len(commands) == 2
    cluster = next(command for command in commands if "--scheduler" in command)
    assert option(cluster, "--scheduler").startswith("tcp://")
    parser = build_parser()
    for command in commands:
        parsed = parser.parse_args(command)
        assert parsed.robot == "puma560"


def test_region_cluster_commands_exist():
    """``dask scheduler`` and ``dask worker ... --nworkers --nthreads`` of §3 are Dask's."""
    dask = Path(sys.executable).with_name("dask")
    scheduler = subprocess.run(
        [str(dask), "scheduler", "--help"], capture_output=True, text=True, timeout=120
    )
    assert scheduler.returncode == 0, scheduler.stderr
    worker = subprocess.run(
        [str(dask), "worker", "--help"], capture_output=True, text=True, timeout=120
    )
    assert worker.returncode == 0, worker.stderr
    assert "--nworkers" in worker.stdout and "--nthreads" in worker.stdout
