"""Tests of ``flexobs sweep``: a small run, its outputs, and bad input refused in one line."""

from __future__ import annotations

import json

import pytest

from flexobs.cli import main

SMALL = ["--robot", "pendulum", "--k1", "30", "100", "--radii", "0.1", "10", "--directions",
         "2", "--t-final", "1", "--workers", "1", "--quiet"]  # fmt: skip


def test_sweep_cli_writes_records_table_plot_and_summary(tmp_path, capsys):
    out = tmp_path / "s.jsonl"
    code = main(["sweep", *SMALL, "--out", str(out), "--plot", str(tmp_path / "s.png"),
                 "--summary", str(tmp_path / "s.csv")])  # fmt: skip
    assert code == 0
    captured = capsys.readouterr()
    printed = captured.out
    assert "pendulum: 8 runs (8 new" in printed and "| k1 [1/s] |" in printed
    # --t-final 1 is too short for the slowest error mode (~1 1/s): one warning line
    warned = [line for line in captured.err.splitlines() if "warning" in line]
    assert len(warned) == 1
    assert warned[0].startswith("flexobs sweep: warning: t_final = 1 s is short")
    lines = out.read_text().splitlines()
    assert json.loads(lines[0])["format"] == "flexobs-sweep" and len(lines) == 9
    assert (tmp_path / "s.png").stat().st_size > 0
    assert (tmp_path / "s.csv").read_text().startswith("k1,runs,converged,measured_radius")
    # resumed with nothing left to do
    assert main(["sweep", *SMALL, "--out", str(out), "--resume"]) == 0
    assert "(0 new" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--k1", "0"], "expected a positive number, got '0'"),
        (["--radii", "-1"], "expected a positive number, got '-1'"),
        (["--radius-range", "1", "0.1", "3"], "--radius-range must increase"),
        (["--radius-range", "1", "10", "0"], "expected a positive integer"),
    ],
)
def test_sweep_cli_bad_numbers(tmp_path, capsys, arguments, message):
    base = ["sweep", "--robot", "pendulum", "--out", str(tmp_path / "s.jsonl"), "--quiet"]
    with pytest.raises(SystemExit) as raised:
        code = main(base + arguments)
        raise SystemExit(code)
    assert raised.value.code == 2
    error = capsys.readouterr().err
    assert message in error and error.count("\n") == 1


def test_sweep_cli_refuses_foreign_resume_and_dead_scheduler(tmp_path, capsys):
    out = tmp_path / "s.jsonl"
    assert main(["sweep", *SMALL, "--out", str(out)]) == 0
    capsys.readouterr()
    other = [a if a != "30" else "31" for a in SMALL]
    assert main(["sweep", *other, "--out", str(out), "--resume"]) == 2
    error = capsys.readouterr().err
    assert "k1 list differs: file has [30.0, 100.0], asked [31.0, 100.0]" in error
    assert error.count("\n") == 1
    plain = tmp_path / "plain.txt"
    plain.write_text("hello\n")
    assert main(["sweep", *SMALL, "--out", str(plain), "--resume"]) == 2
    assert "not a flexobs sweep file" in capsys.readouterr().err
    at = SMALL.index("--workers")
    no_workers = SMALL[:at] + SMALL[at + 2 :]
    code = main(["sweep", *no_workers, "--out", str(tmp_path / "d.jsonl"),
                 "--scheduler", "tcp://127.0.0.1:9"])  # fmt: skip
    assert code == 2
    error = capsys.readouterr().err
    assert "no Dask scheduler answered at 'tcp://127.0.0.1:9'" in error
    assert error.count("\n") == 1
