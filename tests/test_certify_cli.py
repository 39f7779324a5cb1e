"""``flexobs certify``: the table and the JSON agree with :func:`flexobs.theory.certify`; bad
values are one line and exit code 2."""

from __future__ import annotations

import json
import math

import pytest

import flexobs
from flexobs.cli import main
from flexobs.model.reference import SigmoidReference
from flexobs.theory import certify


def _rows(output: str) -> list[list[str]]:
    """The table's rows after its header line (the one starting with 'k1 [1/s]')."""
    lines = output.splitlines()
    start = next(i for i, line in enumerate(lines) if line.lstrip().startswith("k1 [1/s]"))
    rows = []
    for line in lines[start + 1 :]:
        cells = line.split()
        if not cells or not cells[0].replace(".", "").replace("e+", "").isdigit():
            break
        rows.append(cells)
    return rows


def test_pendulum_table(capsys) -> None:
    assert main(["certify", "--robot", "elastic_pendulum", "--p1", "30"]) == 0
    output = capsys.readouterr().out
    assert "B1m = 0.4 kg·m², B1M = 0.4 kg·m², C1M = 0 kg·m² (exact" in output
    (row,) = _rows(output)
    # k1, beta0, k1_any paper, radius paper, k1_any sharp, radius sharp, rate, holds ×2
    assert row == ["100", "1", "2.5", "inf", "2.5", "inf", "0.03333", "True", "True"]


def test_puma_rows_and_json_match_certify(capsys, tmp_path, puma) -> None:
    path = tmp_path / "certificates.json"
    argv = ["certify", "--robot", "puma560", "--case", "1", "--k1", "100", "100000",
            "--json", str(path)]  # fmt: skip
    assert main(argv) == 0
    output = capsys.readouterr().out
    rows = _rows(output)
    assert [row[0] for row in rows] == ["100", "100000"]
    assert rows[0][-2:] == ["False", "True"]  # k1 = 100: only the sharp certificate holds
    assert rows[1][-2:] == ["True", "True"]
    assert "k1 = 100, paper: k1 = 100 1/s is too small for any region" in output
    document = json.loads(path.read_text(encoding="utf-8"))
    assert document["bounds"]["exact"] is False and document["gains_name"] == "example2-case1"
    reference = SigmoidReference([0.0, 1.0, 1.0, 0.0, 0.0, 0.0])  # Example 2's
    for row, k1 in zip(document["rows"], (100.0, 1e5), strict=True):
        for bound in ("paper", "sharp"):
            expected = certify(puma, flexobs.ObserverGains.example2(1), bound=bound,
                               reference=reference, t_final=10.0, k1=k1)  # fmt: skip
            assert row[bound]["radius"] == pytest.approx(expected.radius, rel=1e-12)
            assert row[bound]["holds"] == expected.holds
            assert row[bound]["alpha1"] == pytest.approx(1.2 * math.sqrt(0.5), rel=1e-12)


def test_one_bound_and_given_values(capsys) -> None:
    argv = ["certify", "--robot", "elastic_pendulum", "--bound", "paper", "--alpha1", "2",
            "--beta0", "50"]  # fmt: skip
    assert main(argv) == 0
    output = capsys.readouterr().out
    assert "radius sharp" not in output
    (row,) = _rows(output)
    # k1 B1m = 40 < β0 = 50: no region, k1 needs β0 / B1m = 125; γ3 = min(1, 50, 1, 10) = 1,
    # γ2 = 0.5, rate 1.
    assert row == ["100", "50", "125", "0", "1", "False"]
    assert "too small for any region" in output


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--k1", "0"], "argument --k1: expected a positive number, got '0'"),
        (["--k1", "-5"], "argument --k1: expected a positive number, got '-5'"),
        (["--alpha1", "0"], "argument --alpha1: expected a positive number, got '0'"),
        (["--beta0", "-1"], "argument --beta0: expected a positive number, got '-1'"),
        (["--beta0", "nan"], "argument --beta0: expected a positive number, got 'nan'"),
        (["--case", "1", "--p1", "3"], "give one of --gains, --case and --p1"),
        (["--gains", "nonsense"], "gains file 'nonsense' does not exist"),
    ],
)
def test_bad_values_are_one_line_and_exit_2(capsys, argv, message) -> None:
    with pytest.raises(SystemExit) as raised:
        code = main(["certify", "--robot", "elastic_pendulum", *argv])
        raise SystemExit(code)
    assert raised.value.code == 2
    error = capsys.readouterr().err.strip()
    assert message in error and len(error.splitlines()) == 1


def test_robot_is_needed(capsys) -> None:
    assert main(["certify"]) == 2
    assert "--robot ROBOT is needed" in capsys.readouterr().err
