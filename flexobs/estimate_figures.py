"""Figures of estimated velocities against time, with the true ones when they are known.

Drawn on :class:`matplotlib.figure.Figure` objects with the Agg canvas, without pyplot, like
:mod:`flexobs.paper.figures`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import ShapeError
from .paper.figures import _figure, _save

__all__ = ["plot_estimates"]


def plot_estimates(t, x, path, *, joint_names, truth=None, title: str = "") -> Path:
    """Link and motor velocity estimates per joint, and their errors when ``truth`` is given.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times [s].
    x : array_like, shape (N, 4, n)
        Estimates (q̂1, q̂1', q̂2, q̂2') [rad, rad/s, rad, rad/s].
    path : str or path-like
        The image file to write (PNG, SVG or PDF, by its suffix).
    joint_names : sequence of str, length n
    truth : tuple of (t, x) arrays, optional
        True states at the same times, shape (N,) and (N, 4, n), as read from a truth CSV.
    title : str
        Figure title.

    Returns
    -------
    pathlib.Path
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    n = len(joint_names)
    if x.shape != (t.size, 4, n):
        raise ShapeError(f"x has shape {x.shape}, expected ({t.size}, 4, {n})")
    rows = 2 if truth is None else 4
    figure = _figure((3.2 * min(n, 6) + 1.5, 2.2 * rows + 0.8))
    columns = min(n, 6)  # at most six joints drawn; the rest are in the CSV
    axes = np.atleast_2d(figure.subplots(rows, columns, sharex=True, squeeze=False))
    if truth is not None:
        true_t, true_x = (np.asarray(a, dtype=float) for a in truth)
        if true_x.shape != x.shape or not np.allclose(true_t, t, rtol=0, atol=1e-9):
            raise ShapeError(
                f"truth covers {true_t.size} samples of shape {true_x.shape[1:]}, the estimates "
                f"{t.size} of shape {x.shape[1:]} at other times"
            )
    for j in range(columns):
        for row, (index, label) in enumerate(((1, "q1' [rad/s]"), (3, "q2' [rad/s]"))):
            axis = axes[row, j]
            axis.plot(t, x[:, index, j], color="tab:blue", linewidth=0.9, label="estimate")
            if truth is not None:  # on top: a noisy estimate would hide it
                axis.plot(t, true_x[:, index, j], color="black", linewidth=0.8, linestyle="--",
                          label="true")  # fmt: skip
            axis.set_ylabel(label)
            axis.grid(True, alpha=0.3)
            if row == 0:
                axis.set_title(joint_names[j])
            if truth is not None:
                error_axis = axes[row + 2, j]
                error_axis.plot(t, x[:, index, j] - true_x[:, index, j], color="tab:red",
                                linewidth=0.8)  # fmt: skip
                error_axis.set_ylabel(f"error of {label.split()[0]} [rad/s]")
                error_axis.grid(True, alpha=0.3)
    for axis in axes[-1]:
        axis.set_xlabel("t [s]")
    axes[0, 0].legend(fontsize="small")
    figure.suptitle(title or "Estimated velocities")
    figure.tight_layout()
    return _save(figure, path)
