"""Run a streaming estimator over a recorded log, in bounded memory, and write its estimates.

The log is read a block of samples at a time (:func:`flexobs.io.logs.open_log`: a log CSV or
a ROS 2 bag), each sample goes through the estimator's ``update`` exactly as it would in a
control loop (the first through ``reset``), and the estimates are written a block at a time
to an estimate CSV (``t``, then ``q1_J, dq1_J, q2_J, dq2_J`` per joint) that appears at its
path only once the whole log has been estimated. Memory use does not grow with the log.

Columns ``qd_J`` of a log are read and not needed: the estimates are absolute, and observer
(10) integrated in absolute coordinates (qd = 0) is the same observer (its error coordinates
are a change of variables).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ArgumentTypeError, EstimationError, LogError, SampleError
from ..io.logs import EstimateWriter, open_log
from .streaming import StreamingEstimator, single_threaded_blas

__all__ = ["EstimationRun", "estimate_log"]


@dataclass(frozen=True)
class EstimationRun:
    """What :func:`estimate_log` did.

    Attributes
    ----------
    log : pathlib.Path
        The log read.
    out : pathlib.Path or None
        The estimate CSV written (None when not asked).
    samples : int
        Samples estimated [count].
    t_first, t_last : float
        Times of the first and last sample [s].
    wall_time : float
        Wall-clock time of reading, estimating and writing [s].
    estimator : dict
        The estimator's :meth:`flexobs.StreamingEstimator.describe`.
    t : numpy.ndarray or None, shape (N,)
        Sample times [s], when ``keep=True``.
    x : numpy.ndarray or None, shape (N, 4, n)
        Estimates (q̂1, q̂1', q̂2, q̂2') at each sample [rad, rad/s, rad, rad/s], when
        ``keep=True``.
    """

    log: Path
    out: Path | None
    samples: int
    t_first: float
    t_last: float
    wall_time: float
    estimator: dict
    t: np.ndarray | None = None
    x: np.ndarray | None = None

    @property
    def rows_per_second(self) -> float:
        """Samples estimated per second of wall-clock time [1/s]."""
        return self.samples / self.wall_time if self.wall_time > 0 else float("inf")


def estimate_log(
    estimator: StreamingEstimator,
    log,
    out=None,
    *,
    joint_types=None,
    x_hat0=None,
    keep: bool = False,
    progress: bool | None = None,
    chunk_size: int = 4096,
    **log_options,
) -> EstimationRun:
    """Estimate every sample of a log with ``estimator``; write the estimates to ``out``.

    Parameters
    ----------
    estimator : StreamingEstimator
        Any flexobs estimator; it is reset at the log's first sample.
    log : str or path-like
        A log CSV or a ROS 2 bag (:func:`flexobs.io.logs.open_log`), for the estimator's joints.
    out : str or path-like, optional
        The estimate CSV to write; nothing appears there unless the whole log is estimated.
    joint_types : sequence of {"revolute", "prismatic"}, optional
        For the reader's degrees check; by default all revolute.
    x_hat0 : array_like, shape (4, n), optional
        Initial estimate (q̂1, q̂1', q̂2, q̂2') [rad, rad/s, rad, rad/s]; by default the first
        sample's positions and zero velocities.
    keep : bool
        Also return all estimates in memory (``EstimationRun.t`` and ``.x``).
    progress : bool or None
        Show a progress bar (on stderr); None (default) shows one on an interactive terminal.
    chunk_size : int
        Samples per block read and written [count].
    **log_options
        ``link_topic`` and ``motor_topic`` for a ROS 2 bag.

    Returns
    -------
    EstimationRun

    Raises
    ------
    LogError
        If the log cannot be read (the message names the file, line or message and column), or
        a sample makes the estimator diverge (the message names the sample's line).
    """
    if not isinstance(estimator, StreamingEstimator):
        raise ArgumentTypeError(
            f"estimator must be a flexobs StreamingEstimator, got {type(estimator).__name__}"
        )
    start = time.perf_counter()
    kept_t, kept_x = [], []
    samples = 0
    t_first = t_last = float("nan")
    made = _make_folders(Path(out).parent) if out is not None else []
    try:
        writer = EstimateWriter(out, estimator.joint_names) if out is not None else None
    except BaseException:
        _remove_folders(made)
        raise
    try:
        with single_threaded_blas(), open_log(
            log, estimator.joint_names, joint_types=joint_types, chunk_size=chunk_size,
            **log_options,
        ) as reader:  # fmt: skip
            bar = _progress_bar(reader, progress)
            try:
                for chunk in reader:
                    estimates = np.empty((len(chunk.t), 4, estimator.n))
                    for k in range(len(chunk.t)):
                        try:
                            if samples == 0:
                                result = estimator.reset(
                                    float(chunk.t[0]), chunk.y1[0], chunk.y2[0], x_hat0, chunk.u[0]
                                )
                                t_first = result.t
                            else:
                                result = estimator.update(
                                    float(chunk.t[k]), chunk.y1[k], chunk.y2[k], chunk.u[k]
                                )
                        except (SampleError, EstimationError) as exc:
                            raise LogError(
                                f"{reader.path}: sample {_where(reader, chunk, k)}: {exc}"
                            ) from exc
                        estimates[k] = result.x
                        samples += 1
                    t_last = float(chunk.t[-1])
                    if writer is not None:
                        writer.write(chunk.t, estimates)
                    if keep:
                        kept_t.append(np.array(chunk.t))
                        kept_x.append(estimates)
                    if bar is not None:
                        bar.update(reader.progress_done - bar.n)
            finally:
                if bar is not None:
                    bar.close()
        if samples == 0:
            raise LogError(f"{log}: the log holds no samples")
        written = writer.close() if writer is not None else None
    except BaseException:
        if writer is not None:
            writer.discard()
        _remove_folders(made)
        raise
    return EstimationRun(
        log=Path(log),
        out=written,
        samples=samples,
        t_first=t_first,
        t_last=t_last,
        wall_time=time.perf_counter() - start,
        estimator=estimator.describe(),
        t=np.concatenate(kept_t) if keep else None,
        x=np.concatenate(kept_x) if keep else None,
    )


def _make_folders(folder: Path) -> list[Path]:
    """Make ``folder`` and its missing parents; return those made, deepest first."""
    missing = []
    while not folder.exists() and folder != folder.parent:
        missing.append(folder)
        folder = folder.parent
    for path in reversed(missing):
        path.mkdir()
    return missing


def _remove_folders(folders: list[Path]) -> None:
    """Remove the (empty) folders :func:`_make_folders` made, so a failed run leaves nothing."""
    for folder in folders:
        try:
            folder.rmdir()
        except OSError:
            return


def _where(reader, chunk, k: int) -> str:
    """'line N' for a CSV, 'message N' for a bag."""
    unit = "line" if reader.format == "csv" else "message"
    return f"{unit} {chunk.first + k}"


def _progress_bar(reader, progress):
    total = reader.progress_total
    if progress is False or not total:
        return None
    from tqdm import tqdm

    return tqdm(
        total=total,
        unit="B" if reader.format == "csv" else " msg",
        unit_scale=True,
        desc=f"estimating {Path(reader.path).name}",
        disable=None if progress is None else False,  # None: only on a terminal
        leave=False,
    )
