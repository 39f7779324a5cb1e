"""Helpers of ``test_notebooks.py``: run a notebook with nbclient, read its cells and claims.

A notebook is executed as a reader would run it: in a kernel (``python3``) started in a fresh
folder, cell after cell, with Matplotlib on its Agg backend. What the tests need from the run
is the executed document (its outputs), the folder it wrote into and the JSON of key numbers
the notebook writes last.
"""

from __future__ import annotations

import json
import math
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import nbformat
from nbclient import NotebookClient

NOTEBOOK_DIR = Path(__file__).resolve().parent.parent / "notebooks"

# A number as a notebook writes it: 0.17, 5.0e-4, 3, 1.732e-01.
NUMBER = r"-?\d+(?:\.\d+)?(?:e[-+]?\d+)?"

# Per cell: long enough for the slowest cell (the PUMA's three 10 s runs, about 10 s on two
# cores) many times over; a guard against a hang, not a performance check.
CELL_TIMEOUT = 600


def read_notebook(path: Path) -> dict:
    """The notebook as stored (a plain dict of its JSON)."""
    return json.loads(path.read_text(encoding="utf-8"))


def source(cell: dict) -> str:
    return "".join(cell["source"])


def execute(path: Path, folder: Path) -> dict:
    """Run ``path`` top to bottom in ``folder``; the executed document and what it wrote.

    Returns
    -------
    dict
        ``document`` (the executed nbformat notebook), ``printed`` (the text of each code
        cell's stream outputs, in order), ``key`` (the notebook's JSON of key numbers) and
        ``folder``.
    """
    notebook = nbformat.read(path, as_version=4)
    previous = os.environ.get("MPLBACKEND")
    os.environ["MPLBACKEND"] = "Agg"  # the kernel inherits it
    try:
        NotebookClient(
            notebook,
            timeout=CELL_TIMEOUT,
            kernel_name="python3",
            resources={"metadata": {"path": str(folder)}},
        ).execute()
    finally:
        if previous is None:
            os.environ.pop("MPLBACKEND", None)
        else:
            os.environ["MPLBACKEND"] = previous
    printed = [
        "".join(
            output.get("text", "")
            for output in cell.get("outputs", [])
            if output["output_type"] == "stream" and output.get("name") == "stdout"
        )
        for cell in notebook.cells
        if cell.cell_type == "code"
    ]
    key = json.loads((folder / f"{path.stem}.json").read_text(encoding="utf-8"))
    return {"document": notebook, "printed": printed, "key": key, "folder": folder}


def markdown_cell(document, heading: str) -> str:
    """The text of the markdown cell that starts with ``heading``."""
    for cell in document["cells"]:
        if cell["cell_type"] == "markdown" and source(cell).startswith(heading):
            return source(cell)
    raise AssertionError(f"no markdown cell starts with {heading!r}")


def prose(document, heading: str) -> str:
    """The markdown cell under ``heading`` with its line breaks folded into spaces."""
    return " ".join(markdown_cell(document, heading).split())


def shell_commands(text: str, subcommand: str) -> list[list[str]]:
    """The arguments of each ``flexobs <subcommand>`` line in the fenced blocks of ``text``."""
    blocks = re.findall(r"```[^\n]*\n(.*?)```", text, flags=re.DOTALL)
    return [
        shlex.split(line.strip())[1:]
        for block in blocks
        for line in block.splitlines()
        if line.strip().startswith(f"flexobs {subcommand} ")
    ]


def shell_command(text: str, subcommand: str) -> list[str]:
    """The arguments of the one ``flexobs <subcommand>`` line of ``text``."""
    commands = shell_commands(text, subcommand)
    assert len(commands) == 1, f"expected one 'flexobs {subcommand}' command, found {commands}"
    return commands[0]


def run_cli(arguments: list[str], folder: Path) -> str:
    """Run ``flexobs ARGUMENTS`` in ``folder`` (made if needed); its standard output."""
    folder.mkdir(parents=True, exist_ok=True)
    completed = subprocess.run(
        [sys.executable, "-m", "flexobs", *arguments],
        cwd=folder,
        capture_output=True,
        text=True,
        env={**os.environ, "MPLBACKEND": "Agg"},
        timeout=600,  # a guard against a hang, not a performance check
        check=False,
    )
    assert completed.returncode == 0, f"flexobs {' '.join(arguments)}: {completed.stderr}"
    return completed.stdout


def option(arguments: list[str], name: str) -> str:
    """The value after ``name`` in ``arguments``."""
    assert name in arguments, f"{name} is not in {arguments}"
    return arguments[arguments.index(name) + 1]


def agrees_to_digits(text: str, value: float, digits: int) -> bool:
    """``value`` rounds to ``text``, a number printed with ``digits`` significant digits."""
    written = float(text)
    if written == 0.0:
        return value == 0.0
    half = 0.5 * 10.0 ** (math.floor(math.log10(abs(written))) - digits + 1)
    return abs(written - value) <= half * (1 + 1e-9)  # 1e-9: float of the text
