"""The sweep's figure: measured and certified radii against k1 (Remark 1 made quantitative)."""

from __future__ import annotations

import math
from pathlib import Path

__all__ = ["plot_sweep"]


def plot_sweep(summaries, path: str | Path | None = None, *, title: str | None = None):
    """Log-log plot of the measured radius and the two certified radii against k1.

    The measured radius is drawn with a bar up to the first radius at which a run failed
    (open-ended arrow when none did, up to the largest radius tried). A certified radius of 0
    (no region certified) is drawn as a downward triangle on the bottom edge, an infinite one
    as an upward triangle on the top edge, and one whose conditions fail hollow.

    Parameters
    ----------
    summaries : list of K1Summary
    path : str or pathlib.Path, optional
        Where to save the figure (PNG, PDF, SVG by suffix).
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    k1 = [s.k1 for s in summaries]
    finite = [
        v
        for s in summaries
        for v in (s.measured_radius, s.first_failure, s.paper_radius, s.sharp_radius)
        if v is not None and 0 < v < math.inf
    ]
    low = min(finite) / 10 if finite else 1e-3
    high = max(finite) * 10 if finite else 1e3
    figure, axes = plt.subplots(figsize=(6.4, 4.4))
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
    for bound, color, marker in (("paper", "C1", "s"), ("sharp", "C2", "D")):
        points = [(s.k1, getattr(s, f"{bound}_radius"), getattr(s, f"{bound}_holds"))
                  for s in summaries]  # fmt: skip
        shown = [(k, r) for k, r, _ in points if r is not None and 0 < r < math.inf]
        if shown:
            axes.plot(
                *zip(*shown, strict=True), marker + "--", color=color, label=f"certified, {bound}"
            )
        for k, r, holds in points:
            if r is None:
                continue
            face = color if holds else "none"
            if r == 0:
                axes.plot(k, low, "v", color=color, markerfacecolor=face, clip_on=False)
            elif math.isinf(r):
                axes.plot(k, high, "^", color=color, markerfacecolor=face, clip_on=False)
            elif not holds:
                axes.plot(k, r, marker, color=color, markerfacecolor="none")
        if not shown and any(r is not None for _, r, _ in points):
            axes.plot(
                [], [], marker, color=color, label=f"certified, {bound} (0: bottom, inf: top)"
            )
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
        plt.close(figure)
    return figure
