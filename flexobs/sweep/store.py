"""The sweep file: JSON lines, a header describing the sweep, then one line per finished run.

Line 1 is ``{"format": "flexobs-sweep", "format_version": 2, "flexobs_version": ...,
"plan": SweepPlan.describe(), "robot": name, "robot_fingerprint": ..., "gains": ...,
"directions": [...]}``, and for a plan of one's own robot also ``"reference": ...`` (its plan
holds the robot's description, the gains and the reference, :func:`.run.sweep_header`);
every further line is one run's record (:meth:`flexobs.sweep.SweepContext.run`), written
and flushed as soon as the run is back, so that an interrupted sweep loses nothing. A cut last
line (the process killed while writing) is ignored on reading.

Format version 2 (version 1's records meant something else): the divergence limit is relative
to the start's size, max|ξ - x| > divergence_limit × max(1, max|ξ(0) - x(0)|), and a run stops
as ``failed`` after ``max_evaluations`` right-hand-side evaluations. Files of another version
are refused, also by ``--resume``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from ..errors import ResultFileError

__all__ = ["SweepFile", "read_sweep", "FORMAT", "FORMAT_VERSION"]

FORMAT = "flexobs-sweep"
FORMAT_VERSION = 2


def read_sweep(path: str | Path) -> tuple[dict, dict[int, dict]]:
    """The header and the records (by run index) of a sweep file.

    Parameters
    ----------
    path : str or pathlib.Path
        The sweep file.

    Raises
    ------
    ResultFileError
        If the file is missing, empty, or not a sweep file.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ResultFileError(f"cannot read sweep file {str(path)!r}: {exc.strerror}") from exc
    lines = text.splitlines()
    try:
        header = json.loads(lines[0]) if lines else None
    except json.JSONDecodeError:
        header = None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise ResultFileError(
            f"{str(path)!r} is not a flexobs sweep file (its first line is not a '{FORMAT}' header)"
        )
    if header.get("format_version") != FORMAT_VERSION:
        raise ResultFileError(
            f"{str(path)!r} is a sweep file of format version "
            f"{header.get('format_version')!r}, this flexobs reads and writes format version "
            f"{FORMAT_VERSION} (the records' meaning changed: run the sweep anew)"
        )
    records: dict[int, dict] = {}
    for number, line in enumerate(lines[1:], start=2):
        try:
            record = json.loads(line)
        except json.JSONDecodeError as exc:
            if number == len(lines) and not text.endswith("\n"):
                break  # the last line was being written when the sweep stopped
            raise ResultFileError(f"{str(path)!r}, line {number}: not JSON ({exc.msg})") from exc
        if not isinstance(record, dict) or not isinstance(record.get("run"), int):
            raise ResultFileError(f"{str(path)!r}, line {number}: not a run record")
        records[record["run"]] = record
    return header, records


class SweepFile:
    """Append run records to a sweep file, one flushed line each.

    Parameters
    ----------
    path : str or pathlib.Path
    header : dict
        Written as the first line when the file is new (``resume=False``).
    resume : bool
        Append to an existing file (whose header the caller has checked) instead of starting a
        new one; a cut last line is removed first.
    """

    def __init__(self, path: str | Path, header: dict, resume: bool = False) -> None:
        self.path = Path(path)
        if resume:
            _drop_cut_line(self.path)
            self._file = self.path.open("a", encoding="utf-8")
        else:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = self.path.open("w", encoding="utf-8")
            self.write(header)

    def write(self, record: dict) -> None:
        """One JSON line, flushed to the operating system.

        Parameters
        ----------
        record : dict
            A JSON-serialisable record.
        """
        self._file.write(json.dumps(record, allow_nan=False) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        """Close the file."""
        self._file.close()

    def __enter__(self) -> SweepFile:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _drop_cut_line(path: Path) -> None:
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with path.open("r+b") as handle:
            handle.truncate(data.rfind(b"\n") + 1)
