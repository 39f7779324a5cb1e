"""Logs of sampled measurements (CSV, or ROS 2 bags through :mod:`flexobs.io.rosbag`) and the
estimate files written from them.

Log CSV
-------
Plain text, UTF-8, comma-separated, one sample per line:

- Lines that start with ``#`` before the header are comments; blank lines are skipped anywhere.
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
time. Every defect of a log raises :class:`~flexobs.errors.LogError` with one line that names the
file, the line (1-based) and the column; values that look like degrees in a revolute joint's
position column give one :class:`DegreesWarning` per column.
"""

from __future__ import annotations

import math
import os
import secrets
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
        index of its link message on the link topic of a bag (0-based).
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
                f"joint_names holds {name!r}, expected non-empty strings without surrounding "
                "spaces"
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
            f"{name}[{k + 1}] = {t[k + 1]!r} is not after {name}[{k}] = {t[k]!r}; times must "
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
                f"t[0] = {t[0]!r} is not after the last time written, {self._last_t!r}"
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
