"""Plots of the Lyapunov monitor; matplotlib is imported only when a plot is drawn.

Drawn on :class:`matplotlib.figure.Figure` objects with the Agg canvas, without pyplot, like
the paper's figures: no display is needed, and drawing leaves the process's matplotlib backend
(a notebook's inline one, say) as it was.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ArgumentTypeError
from .lyapunov import LyapunovTrace

__all__ = ["plot_lyapunov"]


def _outside_spans(t: np.ndarray, inside: np.ndarray) -> list[tuple[float, float]]:
    """Time spans [s] where ``inside`` is False, each from its first to its last sample."""
    spans = []
    start = None
    for i, flag in enumerate(inside):
        if not flag and start is None:
            start = i
        if flag and start is not None:
            spans.append((float(t[start]), float(t[i - 1])))
            start = None
    if start is not None:
        spans.append((float(t[start]), float(t[-1])))
    return spans


def plot_lyapunov(trace: LyapunovTrace, path: str | Path | None = None):
    """Draw V0(t), and -V0'(t) against γ3 ‖w̃‖² of (24), shading where region (20) is left.

    Parameters
    ----------
    trace : LyapunovTrace
        From :func:`flexobs.theory.lyapunov_trace`.
    path : str or pathlib.Path, optional
        Where to save the figure (format from the suffix); its folder is made if needed.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not isinstance(trace, LyapunovTrace):
        raise ArgumentTypeError(f"trace must be a LyapunovTrace, got {type(trace).__name__}")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    certificate = trace.certificate
    figure = Figure(figsize=(7.5, 6.0))
    FigureCanvasAgg(figure)
    top, bottom = figure.subplots(2, 1, sharex=True)
    positive = np.where(trace.V0 > 0, trace.V0, np.nan)
    top.semilogy(trace.t, positive, label="V0 (13)")
    top.set_ylabel("V0")
    # (24) reads -V0' >= γ3 ‖w̃‖²: both sides drawn as magnitudes on a log axis, and any
    # sample where V0 would increase (V0' > 0) marked, since a log axis cannot show it.
    decrease = -trace.V0_dot
    bottom.semilogy(trace.t, np.where(decrease > 0, decrease, np.nan), label="-V0' (18)")
    bottom.semilogy(trace.t, np.where(-trace.bound > 0, -trace.bound, np.nan), "--",
                    label="γ3 ‖w̃‖², bound (24)")  # fmt: skip
    increasing = decrease <= 0
    if increasing.any():
        floor = np.nanmin(np.where(decrease > 0, decrease, np.nan)) if (~increasing).any() else 1
        bottom.plot(trace.t[increasing], np.full(increasing.sum(), floor), "rv",
                    label="V0' >= 0")  # fmt: skip
    bottom.set_ylabel("-V0'")
    bottom.set_xlabel("t [s]")
    spans = _outside_spans(trace.t, trace.inside_region)
    for axis in (top, bottom):
        for index, (start, end) in enumerate(spans):
            label = "outside region (20)" if index == 0 and axis is top else None
            axis.axvspan(start, end, color="0.85", zorder=0, label=label)
        axis.grid(True, which="both", alpha=0.3)
        axis.legend(loc="best", fontsize="small")
    top.set_title(
        f"{trace.robot_name}: {certificate.bound} certificate, k1 = {certificate.k1:g}, "
        f"γ3 = {certificate.gamma3:.3g}, α1 = {certificate.alpha1:.3g}, "
        f"α2 = {certificate.alpha2:.3g}",
        fontsize="medium",
    )
    figure.tight_layout()
    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        figure.savefig(path, dpi=120)
    return figure
