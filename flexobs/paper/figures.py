"""Figures of observer errors, after Figs. 1-3 of the paper, written to files.

The figures are drawn on :class:`matplotlib.figure.Figure` objects with the Agg canvas, without
pyplot: no display is needed, and importing this module leaves the process's matplotlib backend
alone (inline figures in a notebook keep working).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..io.results import SimulationResult

__all__ = ["plot_error_components", "plot_w_squared", "plot_error_norms"]

_COMPONENT_LABELS = (
    "x̃1 (link position) [rad]",
    "x̃2 (link velocity) [rad/s]",
    "x̃3 (motor position) [rad]",
    "x̃4 (motor velocity) [rad/s]",
)


def plot_error_components(
    results: Sequence[SimulationResult],
    labels: Sequence[str],
    path,
    joint: int = 0,
    title="",
    t_max: float = 5.0,
) -> Path:
    """Fig. 1: the four error components of one joint against time [s], one curve per run.

    Parameters
    ----------
    results : sequence of SimulationResult
        The runs, one curve each.
    labels : sequence of str
        Their legend labels.
    path : str or path-like
        The image file to write.
    joint : int
        Joint index, 0-based [index].
    title : str
        Figure title.
    t_max : float
        End of the time axis [s].
    """
    figure = _figure((10, 6.5))
    axes = figure.subplots(2, 2, sharex=True)
    for result, label in zip(results, labels, strict=True):
        for i, axis in enumerate(axes.flat):
            axis.plot(result.t, result.error[:, i, joint], label=label, linewidth=1.2)
    for i, axis in enumerate(axes.flat):
        axis.set_ylabel(_COMPONENT_LABELS[i])
        axis.grid(True, alpha=0.3)
        # The errors have all but vanished after a few seconds; the start is what shows.
        axis.set_xlim(0, min(t_max, max(r.t[-1] for r in results)))
    for axis in axes[1]:
        axis.set_xlabel("t [s]")
    axes[0, 0].legend()
    figure.suptitle(title or "Observer error components")
    figure.tight_layout()
    return _save(figure, path)


def plot_w_squared(
    results: Sequence[SimulationResult], labels: Sequence[str], joint: int, path, title=""
) -> Path:
    """Figs. 2 and 3: ‖w_k‖² = Σ_j x̃_jk² of joint ``joint`` (0-based), log scale.

    Parameters
    ----------
    results : sequence of SimulationResult
        The runs, one curve each.
    labels : sequence of str
        Their legend labels.
    joint : int
        Joint index k, 0-based [index].
    path : str or path-like
        The image file to write.
    title : str
        Figure title.
    """
    figure = _figure((7.5, 4.5))
    axis = figure.subplots()
    for result, label in zip(results, labels, strict=True):
        axis.semilogy(result.t, result.w_squared(joint), label=label, linewidth=1.2)
    _tolerance_floor(axis, results, squared=True)
    axis.set_xlabel("t [s]")
    axis.set_ylabel(f"‖w_{joint + 1}‖² = Σ_j x̃_j{joint + 1}²")
    axis.grid(True, which="both", alpha=0.3)
    axis.legend()
    axis.set_title(title or f"Observer error of link {joint + 1}")
    figure.tight_layout()
    return _save(figure, path)


def plot_error_norms(results: Sequence[SimulationResult], labels: Sequence[str], path, title=""):
    """‖x̃(t)‖ of every run on a log scale.

    Parameters
    ----------
    results : sequence of SimulationResult
        The runs, one curve each.
    labels : sequence of str
        Their legend labels.
    path : str or path-like
        The image file to write.
    title : str
        Figure title.
    """
    figure = _figure((7.5, 4.5))
    axis = figure.subplots()
    for result, label in zip(results, labels, strict=True):
        axis.semilogy(result.t, np.maximum(result.error_norm, 1e-300), label=label, linewidth=1.2)
    _tolerance_floor(axis, results, squared=False)
    axis.set_xlabel("t [s]")
    axis.set_ylabel("‖x̃‖")
    axis.grid(True, which="both", alpha=0.3)
    axis.legend()
    axis.set_title(title or "Norm of the observer error")
    figure.tight_layout()
    return _save(figure, path)


def _tolerance_floor(axis, results, squared: bool) -> None:
    """Shade where the integrator's absolute tolerance makes the error meaningless."""
    atol = max(float(r.settings.get("atol", 0.0)) for r in results)
    if atol <= 0:
        return
    level = (10 * atol) ** 2 if squared else 10 * atol
    bottom = axis.get_ylim()[0]
    if bottom < level:
        axis.axhspan(bottom, level, color="0.85", zorder=0, label="below 10 × integrator atol")
        axis.set_ylim(bottom=bottom)


def _figure(size: tuple[float, float]):
    """A figure of ``size`` (width, height) [inch] on the Agg canvas, unknown to pyplot."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=size)
    FigureCanvasAgg(figure)
    return figure


def _save(figure, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    return path
