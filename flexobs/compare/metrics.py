"""Error and cost metrics: velocity errors after the skip, timed estimator passes, bare ABA."""

from __future__ import annotations

import statistics
import time

import numpy as np
import pinocchio as pin

from ..errors import ArgumentError
from ..estimators.streaming import single_threaded_blas
from ..model.robot import ElasticRobot
from ..simulation.sampled import SensorRun

__all__ = ["velocity_errors"]


def velocity_errors(t, x_hat, x_true, skip: float) -> dict:
    """RMS and peak velocity errors after ``skip``.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times [s].
    x_hat, x_true : array_like, shape (N, 4, n)
        Estimated and true (q1, q1', q2, q2') [rad, rad/s, rad, rad/s].
    skip : float
        Samples with t < t[0] + skip are left out [s].

    Returns
    -------
    dict
        ``link_rms``, ``link_peak``, ``motor_rms``, ``motor_peak`` [rad/s] (RMS over joints
        and samples, max |error|), ``link_rms_per_joint``, ``motor_rms_per_joint`` (lists, n)
        and ``samples`` (how many were measured).
    """
    t = np.asarray(t, dtype=float)
    x_hat = np.asarray(x_hat, dtype=float)
    x_true = np.asarray(x_true, dtype=float)
    if x_hat.shape != x_true.shape or x_hat.ndim != 3 or x_hat.shape[:2] != (t.size, 4):
        raise ArgumentError(
            f"x_hat {x_hat.shape} and x_true {x_true.shape} must both be ({t.size}, 4, n)"
        )
    kept = t >= t[0] + skip - 1e-9 * max(1.0, abs(skip))  # t on the sample grid, up to rounding
    if not kept.any():
        raise ArgumentError(f"skip = {skip!r} s leaves no samples of a run of {t[-1] - t[0]} s")
    result = {"samples": int(kept.sum())}
    for label, row in (("link", 1), ("motor", 3)):
        error = x_hat[kept, row] - x_true[kept, row]
        result[f"{label}_rms"] = float(np.sqrt(np.mean(error**2)))
        result[f"{label}_peak"] = float(np.max(np.abs(error)))
        result[f"{label}_rms_per_joint"] = np.sqrt(np.mean(error**2, axis=0)).tolist()
    return result


def _estimate(estimator, run: SensorRun, samples: int | None = None):
    """Estimates (N, 4, n) over the run (or its first ``samples``), and s per update."""
    count = run.t.size if samples is None else min(samples, run.t.size)
    times = run.t[:count].tolist()
    y1, y2, u = run.y1, run.y2, run.u_measured
    x = np.empty((count, 4, estimator.n))
    with single_threaded_blas():  # as in a control loop (see single_threaded_blas)
        x[0] = estimator.reset(times[0], y1[0], y2[0], None, u[0]).x
        update = estimator.update
        start = time.perf_counter()
        for k in range(1, count):
            x[k] = update(times[k], y1[k], y2[k], u[k]).x
        elapsed = time.perf_counter() - start
    return x, elapsed / max(count - 1, 1)


def _aba_microseconds(robot: ElasticRobot, x: np.ndarray, calls: int = 2000) -> float:
    """µs of one bare ``pin.aba`` call at state ``x`` (4, n), median of five loops."""
    model = robot.model
    data = model.createData()
    q, v = x[0].copy(), x[1].copy()
    tau = np.zeros(robot.nv)
    loops = []
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(calls):
            pin.aba(model, data, q, v, tau)
        loops.append((time.perf_counter() - start) / calls * 1e6)
    return float(statistics.median(loops))
