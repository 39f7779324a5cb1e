"""The sweep's figure: measured and certified radii against k1 (Remark 1 made quantitative).

Drawn on a :class:`matplotlib.figure.Figure` with the Agg canvas, without pyplot: drawing
leaves the process's matplotlib backend (a notebook's inline one, say) as it was.
"""

from __future__ import annotations

import math
from pathlib import Path

__all__ = ["plot_sweep"]


def plot_sweep(summaries, path: str | Path | None = None, *, title: str | None = None, radii=None):
    """Log-log plot of the measured radius and the two certified radii against k1.

    The measured radius is drawn with a bar up to the first radius at which a run failed
    (open-ended arrow when none did, up to the largest radius tried). A certified radius of 0
    (no region certified) is drawn as a downward triangle on the bottom edge, an infinite one
    as an upward triangle on the top edge, and one whose conditions fail hollow.

    Parameters
    ----------
    summaries : list of K1Summary
        One per k1, from :func:`flexobs.sweep.summarise`.
    path : str or pathlib.Path, optional
        Where to save the figure (PNG, PDF, SVG by suffix).
    title : str, optional
        Figure title.
    radii : sequence of float, optional
        The radii the sweep tried [rad, rad/s]: the vertical axis covers them.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    k1 = [s.k1 for s in summaries]
    finite = [
        v
        for s in summaries
        for v in (s.measured_radius, s.first_failure, s.paper_radius, s.sharp_radius)
        if v is not None and 0 < v < math.inf
    ]
    finite += [r for r in (radii or ()) if 0 < r < math.inf]
    low = min(finite) / 10 if finite else 1e-3
    high = max(finite) * 10 if finite else 1e3
    figure = Figure(figsize=(6.4, 4.4))
    FigureCanvasAgg(figure)
    axes = figure.subplots()
    measured = [(s.k1, s.measured_radius) for s in summaries if s.measured_radius is not None]
    if measured:
        axes.plot(
            *zip(*measured, strict=True), "o-", color="C0", label="measured (all runs converged)"
        )
    for s in summaries:
        if s.measured_radius is None:
            continue
        if s.first_failure is not None:
            axes.plot([s.k1, s.k1], [s.measured_radius, s.first_failure], color="C0", alpha=0.4)
            axes.plot(s.k1, s.first_failure, "x", color="C3")
        else:
            axes.annotate("", (s.k1, s.measured_radius * 3), (s.k1, s.measured_radius),
                          arrowprops={"arrowstyle": "->", "color": "C0"})  # fmt: skip
    failures = [s for s in summaries if s.first_failure is not None]
    if failures:
        axes.plot([], [], "x", color="C3", label="first radius with a failed run")
    edge = {"paper": 0.9, "sharp": 1.1}  # side by side where both sit on an edge
    for bound, color, marker in (("paper", "C1", "s"), ("sharp", "C2", "D")):
        points = [(s.k1, getattr(s, f"{bound}_radius"), getattr(s, f"{bound}_holds"))
                  for s in summaries]  # fmt: skip
        shown = [(k, r) for k, r, _ in points if r is not None and 0 < r < math.inf]
        label = f"certified, {bound}"
        if shown:
            axes.plot(*zip(*shown, strict=True), marker + "--", color=color, label=label)
            label = None
        zeros = [k * edge[bound] for k, r, _ in points if r == 0]
        infinite = [k * edge[bound] for k, r, _ in points if r is not None and math.isinf(r)]
        if zeros:
            axes.plot(zeros, [low] * len(zeros), "v", color=color, markerfacecolor="none",
                      clip_on=False, label=f"certified, {bound}: no region (0)")  # fmt: skip
        if infinite:
            axes.plot(infinite, [high] * len(infinite), "^", color=color, clip_on=False,
                      label=f"certified, {bound}: infinite")  # fmt: skip
        failing = [(k, r) for k, r, h in points if r is not None and 0 < r < math.inf and not h]
        if failing:
            axes.plot(*zip(*failing, strict=True), marker, color=color, markerfacecolor="none",
                      label=f"certified, {bound}: conditions not met")  # fmt: skip
    axes.set_xscale("log")
    axes.set_yscale("log")
    axes.set_ylim(low, high)
    if k1:
        axes.set_xlim(min(k1) / 1.5, max(k1) * 1.5)
    axes.set_xlabel("k1 [1/s]")
    axes.set_ylabel("radius of ‖w̃(0)‖")
    axes.grid(True, which="both", alpha=0.3)
    axes.legend(fontsize=8, loc="best")
    if title:
        axes.set_title(title)
    figure.tight_layout()
    if path is not None:
        figure.savefig(path, dpi=120)
    return figure
