"""Logs of sampled measurements (CSV, or ROS 2 bags through :mod:`flexobs.io.rosbag`) and the
estimate files written from them.

Log CSV
-------
Plain text, UTF-8, comma-separated, one sample per line:

- Lines that start with ``#`` before the header are comments (after it, such a line is a bad
  row); blank lines are skipped anywhere. A UTF-8 byte-order mark and CRLF line ends are read.
- The header names the columns; their order is free:

  ``t``
      Sample time [s]; strictly increasing from line to line.
  ``q1_J``
      Measured link position y1 of joint ``J`` [rad, or m for a prismatic joint].
  ``q2_J``
      Measured motor position y2 of joint ``J``, reflected to the link side [rad or m].
  ``u_J``
      Motor torque u of joint ``J`` on the link side, held until the next sample [N·m or N].
  ``qd_J`` (optional)
      Link reference qd of joint ``J`` [rad or m]; for every joint or for none.

  ``J`` is the joint's name in the URDF; every joint of the robot needs its ``q1_``, ``q2_`` and
  ``u_`` columns. A column whose name starts with ``q1_``, ``q2_``, ``u_`` or ``qd_`` but names
  no joint of the robot is an error; other columns (``dq1_J``, notes, ...) are ignored.
- Every row has a value for every column of the header; values are decimal numbers (Python's
  ``float`` syntax), finite.

Estimate CSV
------------
What an estimator writes (:class:`EstimateWriter`) and what "truth" files hold: a header, then
``t`` [s] and, for each joint ``J`` in the robot's order, ``q1_J`` [rad or m], ``dq1_J``
[rad/s or m/s], ``q2_J`` [rad or m], ``dq2_J`` [rad/s or m/s].

Both writers print floats with ``repr`` (the shortest text that reads back to the same double),
so a file read back gives the written arrays bit for bit, and both write a temporary file beside
the target and move it into place, so that a failed run leaves nothing half-written at the path.

Reading streams: :func:`open_log` returns a :class:`LogReader` that yields
:class:`LogChunk` blocks of at most ``chunk_size`` samples, holding one block in memory at a
time. Every defect of a log raises :class:`flexobs.errors.LogError` with one line that names the
file, the line (1-based) and the column; values that look like degrees in a revolute joint's
position column give one :class:`DegreesWarning` per column.
"""

from __future__ import annotations

import math
import os
import secrets
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ArgumentError, ArgumentTypeError, LogError, ShapeError

__all__ = [
    "DEFAULT_LINK_TOPIC",
    "DEFAULT_MOTOR_TOPIC",
    "DegreesWarning",
    "EstimateWriter",
    "LogChunk",
    "LogReader",
    "open_log",
    "read_estimates",
    "read_log",
    "write_log",
]

DEFAULT_LINK_TOPIC = "/link/joint_states"
DEFAULT_MOTOR_TOPIC = "/motor/joint_states"

# Prefixes of the log's joint columns, in the order write_log writes them.
_LOG_PREFIXES = ("q1", "q2", "u", "qd")
# The estimate file's four columns per joint, in their order.
_ESTIMATE_PREFIXES = ("q1", "dq1", "q2", "dq2")


class DegreesWarning(UserWarning):
    """A revolute joint's position column holds values that look like degrees, not radians."""


@dataclass
class LogChunk:
    """A block of consecutive samples of a log.

    Attributes
    ----------
    t : numpy.ndarray, shape (m,)
        Sample times [s], strictly increasing.
    y1 : numpy.ndarray, shape (m, n)
        Measured link positions [rad or m], in the robot's joint order.
    y2 : numpy.ndarray, shape (m, n)
        Measured motor positions, reflected to the link side [rad or m].
    u : numpy.ndarray, shape (m, n)
        Motor torques on the link side [N·m or N].
    qd : numpy.ndarray, shape (m, n), or None
        Link reference [rad or m], when the log has one.
    first : int
        Where the block's first sample comes from: its line in a CSV file (1-based), or the
        index of its link message on the link topic of a bag (0-based) [index].
    """

    t: np.ndarray
    y1: np.ndarray
    y2: np.ndarray
    u: np.ndarray
    qd: np.ndarray | None
    first: int

    def __len__(self) -> int:
        return len(self.t)


# --------------------------------------------------------------------------------------------
# Arguments


def _check_joint_names(joint_names) -> tuple[str, ...]:
    """Return ``joint_names`` as a tuple of distinct names that can head CSV columns."""
    if isinstance(joint_names, str) or not hasattr(joint_names, "__iter__"):
        raise ArgumentTypeError(
            f"joint_names must be a sequence of joint names, got {joint_names!r}"
        )
    names = tuple(joint_names)
    if not names:
        raise ArgumentError("joint_names is empty, expected at least one joint name")
    for name in names:
        if not isinstance(name, str) or not name or name != name.strip():
            raise ArgumentError(
                f"joint_names holds {name!r}, expected non-empty strings without surrounding spaces"
            )
        if "," in name or "\n" in name or "\r" in name:
            raise ArgumentError(
                f"joint_names holds {name!r}; a name with a comma or line break cannot head a "
                "CSV column"
            )
    if len(set(names)) != len(names):
        repeated = sorted({name for name in names if names.count(name) > 1})
        raise ArgumentError(f"joint_names repeats {repeated}, expected distinct names")
    return names


def _as_samples(value, shape: tuple[int, ...], name: str) -> np.ndarray:
    """Return ``value`` as a finite float array of ``shape`` or raise."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ArgumentTypeError(f"{name} must be an array of numbers, got {value!r}") from exc
    if array.shape != shape:
        raise ShapeError(f"{name} has shape {array.shape}, expected {shape}")
    if not np.all(np.isfinite(array)):
        index = tuple(int(i) for i in np.argwhere(~np.isfinite(array))[0])
        raise ArgumentError(f"{name} holds a non-finite value at index {index}: {array[index]}")
    return array


def _as_times(value, name: str = "t") -> np.ndarray:
    """Return ``value`` as a finite, strictly increasing float array of shape (m,)."""
    try:
        t = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ArgumentTypeError(f"{name} must be an array of times [s], got {value!r}") from exc
    if t.ndim != 1:
        raise ShapeError(f"{name} has shape {t.shape}, expected (m,)")
    t = _as_samples(t, t.shape, name)
    if t.size > 1 and not np.all(np.diff(t) > 0.0):
        k = int(np.argmax(~(np.diff(t) > 0.0)))
        raise ArgumentError(
            f"{name}[{k + 1}] = {float(t[k + 1])!r} is not after {name}[{k}] = {float(t[k])!r}; "
            "times must "
            "increase strictly"
        )
    return t


def _log_columns(names: tuple[str, ...], with_reference: bool) -> list[str]:
    prefixes = _LOG_PREFIXES if with_reference else _LOG_PREFIXES[:3]
    return ["t"] + [f"{prefix}_{name}" for prefix in prefixes for name in names]


def _estimate_columns(names: tuple[str, ...]) -> list[str]:
    return ["t"] + [f"{prefix}_{name}" for name in names for prefix in _ESTIMATE_PREFIXES]


# --------------------------------------------------------------------------------------------
# Writing


def _format_rows(table: np.ndarray) -> str:
    """The rows of a (m, k) float table as CSV lines, each value in its exact ``repr``."""
    return "".join(",".join(map(repr, row)) + "\n" for row in table.tolist())


class _AtomicTextFile:
    """A text file written beside ``path`` under a temporary name and moved onto ``path`` by
    :meth:`commit` (``os.replace``); :meth:`discard` deletes it instead."""

    def __init__(self, path) -> None:
        self.path = Path(path)
        if self.path.is_dir():
            raise LogError(f"{self.path}: is a directory, expected a file name to write")
        self.temporary = self.path.with_name(f".{self.path.name}.{secrets.token_hex(4)}.tmp")
        try:
            # O_EXCL: never write into someone else's file; mode 0o666 follows the umask.
            descriptor = os.open(self.temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except OSError as exc:
            raise LogError(f"{self.path}: cannot write there ({exc.strerror})") from exc
        self.file = open(descriptor, "w", encoding="utf-8", newline="\n")  # noqa: SIM115

    @property
    def closed(self) -> bool:
        return self.file.closed

    def write(self, text: str) -> None:
        try:
            self.file.write(text)
        except OSError as exc:
            self.discard()
            raise LogError(f"{self.path}: writing failed ({exc.strerror})") from exc

    def commit(self) -> None:
        try:
            self.file.close()
            os.replace(self.temporary, self.path)
        except OSError as exc:
            self.discard()
            raise LogError(f"{self.path}: cannot write there ({exc.strerror})") from exc

    def discard(self) -> None:
        if not self.file.closed:
            self.file.close()
        try:
            os.unlink(self.temporary)
        except FileNotFoundError:
            pass


def write_log(path, joint_names, t, y1, y2, u, qd=None, *, comment=None) -> Path:
    """Write a log CSV (see the module's description) atomically.

    Parameters
    ----------
    path : str or path-like
        The file to write; an existing file is replaced only once the new one is complete.
    joint_names : sequence of str, length n
        The robot's joint names, in its joint order; they name the columns.
    t : array_like, shape (m,)
        Sample times [s], finite and strictly increasing.
    y1 : array_like, shape (m, n)
        Measured link positions [rad or m].
    y2 : array_like, shape (m, n)
        Measured motor positions, reflected to the link side [rad or m].
    u : array_like, shape (m, n)
        Motor torques on the link side [N·m or N].
    qd : array_like, shape (m, n), optional
        Link reference [rad or m]; written as the ``qd_J`` columns.
    comment : str, optional
        Text written before the header, each of its lines as a ``# `` comment line.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    ArgumentError
        Arrays of the wrong shape, non-finite values, times not strictly increasing, or joint
        names that cannot head a column.
    LogError
        The file cannot be written.
    """
    names = _check_joint_names(joint_names)
    t = _as_times(t)
    shape = (t.size, len(names))
    columns = [t[:, None]]
    columns += [_as_samples(value, shape, label) for value, label in ((y1, "y1"), (y2, "y2"))]
    columns.append(_as_samples(u, shape, "u"))
    if qd is not None:
        columns.append(_as_samples(qd, shape, "qd"))
    table = np.hstack(columns)
    header = ",".join(_log_columns(names, qd is not None)) + "\n"
    out = _AtomicTextFile(path)
    try:
        if comment is not None:
            out.write("".join(f"# {line}\n" for line in str(comment).splitlines()))
        out.write(header)
        # Blocks keep the text of a long log out of memory.
        for start in range(0, t.size, 4096):
            out.write(_format_rows(table[start : start + 4096]))
        out.commit()
    except BaseException:
        out.discard()
        raise
    return out.path


class EstimateWriter:
    """Write estimates to an estimate CSV (see the module's description), atomically.

    The rows go to a temporary file beside ``path``; a clean exit from the ``with`` block (or
    :meth:`close`) moves it onto ``path``, an exception (or :meth:`discard`) deletes it, so that
    ``path`` never holds a half-written file.

    Parameters
    ----------
    path : str or path-like
        The file to write.
    joint_names : sequence of str, length n
        The robot's joint names, in its joint order.

    Examples
    --------
    >>> with EstimateWriter("est.csv", robot.joint_names) as out:  # doctest: +SKIP
    ...     out.write(t, x_hat)  # t (m,), x_hat (m, 4, n)
    """

    def __init__(self, path, joint_names) -> None:
        self.joint_names = _check_joint_names(joint_names)
        self.path = Path(path)
        self.rows = 0
        self._last_t = -math.inf
        self._file = _AtomicTextFile(self.path)
        try:
            self._file.write(",".join(_estimate_columns(self.joint_names)) + "\n")
        except BaseException:
            self._file.discard()
            raise

    def write(self, t, x) -> None:
        """Append estimates.

        Parameters
        ----------
        t : float or array_like, shape (m,)
            Times [s], strictly increasing and after those already written.
        x : array_like, shape (m, 4, n), or (4, n) for a single time
            Estimates (q̂1, q̂1', q̂2, q̂2') [rad, rad/s, rad, rad/s] (m, m/s for prismatic
            joints) at each time.

        Raises
        ------
        ArgumentError
            Wrong shapes, non-finite values, or times not increasing; nothing is written.
        """
        if self._file.closed:
            raise ArgumentError(f"EstimateWriter for {self.path} is closed; write nothing more")
        n = len(self.joint_names)
        if np.ndim(t) == 0:
            t = _as_times([t])
            x = _as_samples(x, (4, n), "x")[None]
        else:
            t = _as_times(t)
            x = _as_samples(x, (t.size, 4, n), "x")
        if t.size == 0:
            return
        if not t[0] > self._last_t:
            raise ArgumentError(
                f"t[0] = {float(t[0])!r} is not after the last time written, {self._last_t!r}"
            )
        # (m, 4, n) -> per joint q1, dq1, q2, dq2: the column order of _estimate_columns.
        table = np.hstack([t[:, None], x.transpose(0, 2, 1).reshape(t.size, 4 * n)])
        self._file.write(_format_rows(table))
        self._last_t = float(t[-1])
        self.rows += t.size

    def close(self) -> Path:
        """Finish the file and move it onto ``path``; returns ``path``."""
        if not self._file.closed:
            self._file.commit()
        return self.path

    def discard(self) -> None:
        """Delete the temporary file; ``path`` is left as it was."""
        self._file.discard()

    def __enter__(self) -> EstimateWriter:
        return self

    def __exit__(self, exc_type, exc, traceback) -> None:
        if exc_type is None:
            self.close()
        else:
            self.discard()

    def __del__(self) -> None:
        # An abandoned writer leaves no temporary file behind.
        file = getattr(self, "_file", None)
        if file is not None and not file.closed:
            file.discard()


# --------------------------------------------------------------------------------------------
# Reading

# A revolute position beyond two turns is implausible in radians; degrees up to 720 are not.
_RADIANS_PLAUSIBLE = 4.0 * math.pi
_DEGREES_PLAUSIBLE = math.degrees(_RADIANS_PLAUSIBLE)
_JOINT_TYPES = ("revolute", "prismatic")


def _check_joint_types(joint_types, n: int) -> tuple[str, ...]:
    if joint_types is None:
        return ("revolute",) * n
    if isinstance(joint_types, str) or not hasattr(joint_types, "__iter__"):
        raise ArgumentTypeError(
            f"joint_types must be a sequence of {n} of {_JOINT_TYPES}, got {joint_types!r}"
        )
    types = tuple(joint_types)
    if len(types) != n or any(kind not in _JOINT_TYPES for kind in types):
        raise ArgumentError(
            f"joint_types is {types!r}, expected {n} entries, each one of {_JOINT_TYPES}"
        )
    return types


def _check_chunk_size(chunk_size) -> int:
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, int | np.integer):
        raise ArgumentTypeError(f"chunk_size must be an integer, got {chunk_size!r}")
    if chunk_size < 1:
        raise ArgumentError(f"chunk_size is {chunk_size}, expected at least 1")
    return int(chunk_size)


class _DegreesCheck:
    """Warn once per column when a revolute joint's positions look like degrees.

    A column warns when its largest magnitude exceeds two turns in radians (4π) but would be
    within two turns read as degrees (720).
    """

    def __init__(self, source: str, labels: list[str], revolute: list[bool]) -> None:
        self.source = source
        self.labels = labels
        self.pending = [i for i, is_revolute in enumerate(revolute) if is_revolute]

    def check(self, values: np.ndarray) -> None:
        """Check the columns of ``values``, shape (m, len(labels))."""
        if not self.pending or values.shape[0] == 0:
            return
        peak = np.max(np.abs(values[:, self.pending]), axis=0)
        looks_like_degrees = (peak > _RADIANS_PLAUSIBLE) & (peak <= _DEGREES_PLAUSIBLE)
        for column, value, warn in zip(list(self.pending), peak, looks_like_degrees, strict=True):
            if warn:
                warnings.warn(
                    f"{self.source}: {self.labels[column]} reaches {value:.6g}, more than two "
                    f"turns in radians; it looks like degrees (radians are expected)",
                    DegreesWarning,
                    stacklevel=4,
                )
                self.pending.remove(column)


def _locate_number_error(path, header, columns, cells, lines) -> LogError | None:
    """The error for the first cell of ``cells`` (rows of text, ``columns`` of them used) that
    is not a number, or None when Python reads them all."""
    for row, line in zip(cells, lines, strict=True):
        for column in columns:
            text = row[column].strip()
            if not text:
                return LogError(f"{path}, line {line}, column {header[column]}: missing value")
            try:
                float(text)
            except ValueError:
                return LogError(
                    f"{path}, line {line}, column {header[column]}: {text!r} is not a number"
                )
    return None


class _CsvTable:
    """The header and the numeric rows of a CSV file, read a block at a time.

    ``prefixes`` are the joint columns' prefixes, ``optional`` those that may be absent (for
    every joint at once). Rows come as float arrays of the ``columns`` (``t`` first, then the
    joint columns present, prefix by prefix in joint order).
    """

    def __init__(self, path, names, prefixes, optional=()) -> None:
        self.path = Path(path)
        self.names = names
        try:
            self.file = open(self.path, "rb")  # noqa: SIM115
        except FileNotFoundError:
            raise LogError(f"{self.path}: no such file") from None
        except OSError as exc:
            raise LogError(f"{self.path}: cannot be read ({exc.strerror})") from exc
        try:
            self.size = os.fstat(self.file.fileno()).st_size
            self._read_header(prefixes, optional)
        except BaseException:
            self.file.close()
            raise

    def _decode(self, raw: bytes, line: int) -> str:
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError:
            raise LogError(f"{self.path}, line {line}: not UTF-8 text") from None

    def _read_header(self, prefixes, optional) -> None:
        line = 0
        self.done = 0
        for raw in self.file:
            line += 1
            self.done += len(raw)
            if line == 1 and raw.startswith(b"\xef\xbb\xbf"):
                raw = raw[3:]
            text = self._decode(raw, line).strip()
            if text and not text.startswith("#"):
                break
        else:
            what = "empty file" if line == 0 else "no header line, only comments or blank lines"
            raise LogError(f"{self.path}: {what}")
        self.header_line = line
        self.data_offset = self.done
        header = [name.strip() for name in text.split(",")]
        self.header = header
        where = f"{self.path}, line {line} (header)"
        for k, name in enumerate(header):
            if not name:
                raise LogError(f"{where}: column {k + 1} has no name")
        repeated = sorted({name for name in header if header.count(name) > 1})
        if repeated:
            raise LogError(f"{where}: repeated columns {', '.join(repeated)}")
        joints = ", ".join(self.names)
        required = ", ".join(f"{prefix}_J" for prefix in prefixes if prefix not in optional)
        extra = ", ".join(f"{prefix}_J" for prefix in optional)
        expected = f"t and {required}{f' (optional: {extra})' if optional else ''} for each "
        expected += f"joint J of {joints}"
        if "t" not in header:
            raise LogError(f"{where}: no column t (sample time [s]); expected {expected}")
        index = {name: k for k, name in enumerate(header)}
        for name in header:
            for prefix in prefixes:
                if name.startswith(prefix + "_") and name[len(prefix) + 1 :] not in self.names:
                    raise LogError(
                        f"{where}: column {name} names no joint of the robot; expected joint "
                        f"names: {joints}"
                    )
        self.present = []
        for prefix in prefixes:
            wanted = [f"{prefix}_{joint}" for joint in self.names]
            have = [column for column in wanted if column in index]
            if prefix in optional and have and len(have) < len(wanted):
                absent = [joint for joint in self.names if f"{prefix}_{joint}" not in index]
                given = [joint for joint in self.names if f"{prefix}_{joint}" in index]
                raise LogError(
                    f"{where}: {prefix} columns for {', '.join(given)} but not for "
                    f"{', '.join(absent)}; give {prefix}_J for every joint or for none"
                )
            if prefix in optional and not have:
                continue
            self.present.append(prefix)
        missing = [
            f"{prefix}_{joint}"
            for prefix in self.present
            for joint in self.names
            if f"{prefix}_{joint}" not in index
        ]
        if missing:
            raise LogError(f"{where}: missing columns {', '.join(missing)}; expected {expected}")
        self.columns = ["t"] + [
            f"{prefix}_{joint}" for prefix in self.present for joint in self.names
        ]
        self.used = [index[name] for name in self.columns]

    def blocks(self, chunk_size: int) -> Iterator[tuple[int, np.ndarray]]:
        """Yield (first line, values (m, len(columns))) for blocks of at most ``chunk_size``
        rows, checking every row; the file is read from the first row on each call."""
        self.file.seek(self.data_offset)
        self.done = self.data_offset
        line = self.header_line
        ncols = len(self.header)
        last_t, last_line = -math.inf, 0
        texts: list[str] = []
        lines: list[int] = []
        rows = 0
        raw = b""
        while True:
            raw = self.file.readline()
            if raw:
                line += 1
                self.done += len(raw)
                text = self._decode(raw, line).strip()
                if text:
                    count = text.count(",") + 1
                    if count != ncols:
                        raise self._row_length_error(line, count, raw)
                    texts.append(text)
                    lines.append(line)
            if texts and (len(texts) == chunk_size or not raw):
                values = self._convert(texts, lines)
                t = values[:, 0]
                steps = np.diff(t, prepend=last_t)
                if not np.all(steps > 0.0):
                    k = int(np.argmax(~(steps > 0.0)))
                    previous_line = lines[k - 1] if k else last_line
                    previous_t = float(t[k - 1]) if k else last_t
                    verb = "repeats" if t[k] == previous_t else "is before"
                    raise LogError(
                        f"{self.path}, line {lines[k]}, column t: t = {float(t[k])!r} [s] {verb} "
                        f"t = {previous_t!r} of line {previous_line}; times must increase "
                        "strictly"
                    )
                last_t, last_line = float(t[-1]), lines[-1]
                rows += len(lines)
                yield lines[0], values
                texts, lines = [], []
            if not raw:
                break
        if rows == 0:
            raise LogError(f"{self.path}: no samples after the header (line {self.header_line})")

    def _row_length_error(self, line: int, count: int, raw: bytes) -> LogError:
        ncols = len(self.header)
        where = f"{self.path}, line {line}"
        if not raw.endswith(b"\n") and count < ncols:
            return LogError(
                f"{where}: {count} of {ncols} values, the log is cut short in the middle of its "
                f"last line; column {self.header[count]} and after are missing"
            )
        if count < ncols:
            return LogError(
                f"{where}: {count} values for {ncols} columns; column {self.header[count]} and "
                "after are missing"
            )
        return LogError(f"{where}: {count} values for {ncols} columns, {count - ncols} too many")

    def _convert(self, texts: list[str], lines: list[int]) -> np.ndarray:
        """The used columns of the rows ``texts`` (of the right length) as floats."""
        try:
            values = np.loadtxt(
                texts, delimiter=",", usecols=self.used, comments=None, ndmin=2, dtype=float
            )
        except ValueError:
            # Python's reading finds the cell at fault (or reads what numpy's would not).
            cells = [text.split(",") for text in texts]
            error = _locate_number_error(self.path, self.header, self.used, cells, lines)
            if error is not None:
                raise error from None
            values = np.array([[float(row[k]) for k in self.used] for row in cells])
        finite = np.isfinite(values)
        if not finite.all():
            row, column = (int(i) for i in np.argwhere(~finite)[0])
            reading = texts[row].split(",")[self.used[column]].strip()
            raise LogError(
                f"{self.path}, line {lines[row]}, column {self.columns[column]}: "
                f"{reading} is not a finite reading"
            )
        return values

    def close(self) -> None:
        self.file.close()


class LogReader:
    """A log opened by :func:`open_log`: a context manager and an iterable of
    :class:`LogChunk`, read a block at a time (iterating again starts from the beginning).

    Parameters
    ----------
    path : str or path-like
        The log CSV file.
    joint_names : sequence of str, length n
        The robot's joint names, in its joint order.
    joint_types : sequence of {"revolute", "prismatic"}, length n, optional
        For the degrees check, which skips prismatic joints; default: all revolute.
    chunk_size : int
        Most samples per :class:`LogChunk` [count].

    Attributes
    ----------
    path : pathlib.Path
        The log.
    format : str
        ``"csv"`` or ``"rosbag2"``.
    joint_names : tuple of str
        The robot's joints; every chunk's columns follow this order.
    has_reference : bool
        Whether the chunks carry ``qd``.
    chunk_size : int
        Most samples per chunk.
    progress_total, progress_done : int
        Size of the log and how much of it has been read: bytes for a CSV file, messages of
        the two topics for a bag. For a progress bar.
    dropped : int
        Samples read but not yielded (link messages of a bag stamped before its first motor
        message); 0 for a CSV file.
    """

    format = ""

    def __init__(self, path, joint_names, joint_types, chunk_size) -> None:
        self.path = Path(path)
        self.joint_names = _check_joint_names(joint_names)
        self.joint_types = _check_joint_types(joint_types, len(self.joint_names))
        self.chunk_size = _check_chunk_size(chunk_size)
        self.has_reference = False
        self.progress_total = 0
        self.dropped = 0

    @property
    def progress_done(self) -> int:
        return 0

    def __iter__(self) -> Iterator[LogChunk]:
        raise NotImplementedError

    def read_all(self) -> LogChunk:
        """All samples (from the first) in one :class:`LogChunk`."""
        chunks = list(self)
        qd = np.concatenate([c.qd for c in chunks]) if self.has_reference else None
        return LogChunk(
            t=np.concatenate([c.t for c in chunks]),
            y1=np.concatenate([c.y1 for c in chunks]),
            y2=np.concatenate([c.y2 for c in chunks]),
            u=np.concatenate([c.u for c in chunks]),
            qd=qd,
            first=chunks[0].first,
        )

    def close(self) -> None:
        """Release the file."""

    def __enter__(self) -> LogReader:
        return self

    def __exit__(self, exc_type, exc, traceback) -> None:
        self.close()

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}({str(self.path)!r}, format={self.format!r}, "
            f"joints={len(self.joint_names)})"
        )


class CsvLogReader(LogReader):
    """A log CSV file (see the module's description), read a block at a time."""

    format = "csv"

    def __init__(self, path, joint_names, *, joint_types=None, chunk_size=4096) -> None:
        super().__init__(path, joint_names, joint_types, chunk_size)
        self._table = _CsvTable(self.path, self.joint_names, _LOG_PREFIXES, optional=("qd",))
        self.has_reference = "qd" in self._table.present
        self.progress_total = self._table.size
        n = len(self.joint_names)
        position_prefixes = ["q1", "q2"] + (["qd"] if self.has_reference else [])
        self._position_columns = [1 + i for i in range(n)] + [1 + n + i for i in range(n)]
        if self.has_reference:
            self._position_columns += [1 + 3 * n + i for i in range(n)]
        labels = [f"column {p}_{joint}" for p in position_prefixes for joint in self.joint_names]
        revolute = [kind == "revolute" for kind in self.joint_types] * len(position_prefixes)
        self._degrees = _DegreesCheck(str(self.path), labels, revolute)

    @property
    def progress_done(self) -> int:
        return self._table.done

    def __iter__(self) -> Iterator[LogChunk]:
        n = len(self.joint_names)
        for first, values in self._table.blocks(self.chunk_size):
            self._degrees.check(values[:, self._position_columns])
            yield LogChunk(
                t=values[:, 0].copy(),
                y1=values[:, 1 : 1 + n].copy(),
                y2=values[:, 1 + n : 1 + 2 * n].copy(),
                u=values[:, 1 + 2 * n : 1 + 3 * n].copy(),
                qd=values[:, 1 + 3 * n : 1 + 4 * n].copy() if self.has_reference else None,
                first=first,
            )

    def close(self) -> None:
        self._table.close()


_BAG_SUFFIXES = (".db3", ".mcap")


def open_log(
    path,
    joint_names,
    *,
    joint_types=None,
    link_topic=DEFAULT_LINK_TOPIC,
    motor_topic=DEFAULT_MOTOR_TOPIC,
    chunk_size=4096,
) -> LogReader:
    """Open a log for reading a block at a time.

    Parameters
    ----------
    path : str or path-like
        A log CSV file, or a ROS 2 bag: a folder with ``metadata.yaml``, or a ``.db3``
        (sqlite3) or ``.mcap`` storage file (see :mod:`flexobs.io.rosbag`).
    joint_names : sequence of str, length n
        The robot's joint names, in its joint order.
    joint_types : sequence of {"revolute", "prismatic"}, length n, optional
        For the degrees check, which skips prismatic joints; default: all revolute.
    link_topic, motor_topic : str
        For a bag: the topics of the link and motor ``sensor_msgs/msg/JointState`` messages.
    chunk_size : int
        Most samples per :class:`LogChunk` [count].

    Returns
    -------
    LogReader
        Iterate over it for the chunks; use it as a context manager, or call ``close()``.

    Raises
    ------
    LogError
        The log is missing, or its header (CSV) or topics (bag) do not fit the robot. Defects
        further in are raised while iterating.
    """
    path = Path(path)
    if not path.exists():
        raise LogError(f"{path}: no such file or folder")
    if path.is_dir() or path.suffix.lower() in _BAG_SUFFIXES:
        if path.is_dir() and not (path / "metadata.yaml").is_file():
            raise LogError(
                f"{path}: a folder without metadata.yaml; expected a log CSV file or a ROS 2 bag"
            )
        from .rosbag import BagReader  # rosbags loads only for bags

        return BagReader(
            path,
            joint_names,
            joint_types=joint_types,
            link_topic=link_topic,
            motor_topic=motor_topic,
            chunk_size=chunk_size,
        )
    return CsvLogReader(path, joint_names, joint_types=joint_types, chunk_size=chunk_size)


def read_log(path, joint_names, **options) -> LogChunk:
    """Read a whole log into one :class:`LogChunk`, whose ``first`` is the first sample's line
    (CSV) or link message index (bag).

    Parameters
    ----------
    path : str or path-like
        A log CSV file or a ROS 2 bag, as for :func:`open_log`.
    joint_names : sequence of str, length n
        The robot's joint names, in its joint order.
    **options
        The other keyword arguments of :func:`open_log` (``joint_types``, ``link_topic``,
        ``motor_topic``, ``chunk_size``).
    """
    with open_log(path, joint_names, **options) as reader:
        return reader.read_all()


def read_estimates(path, joint_names) -> tuple[np.ndarray, np.ndarray]:
    """Read an estimate CSV (see the module's description), as written by
    :class:`EstimateWriter`.

    Parameters
    ----------
    path : str or path-like
        The file.
    joint_names : sequence of str, length n
        The robot's joint names, in its joint order.

    Returns
    -------
    t : numpy.ndarray, shape (N,)
        Times [s].
    x : numpy.ndarray, shape (N, 4, n)
        (q1, q1', q2, q2') at each time [rad, rad/s, rad, rad/s] (m, m/s for prismatic
        joints).

    Raises
    ------
    LogError
        As for a log: the file, the line and the column at fault.
    """
    names = _check_joint_names(joint_names)
    table = _CsvTable(path, names, _ESTIMATE_PREFIXES)
    try:
        blocks = [values for _, values in table.blocks(65536)]
    finally:
        table.close()
    values = np.concatenate(blocks)
    n = len(names)
    # Columns are t, then prefix by prefix (q1, dq1, q2, dq2) in joint order.
    return values[:, 0].copy(), values[:, 1:].reshape(len(values), 4, n).copy()
