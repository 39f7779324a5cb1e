"""Numbers that summarise a run: error norms at chosen times and the fitted exponential rate."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..io.results import SimulationResult

__all__ = ["fit_exponential_rate", "RunSummary", "summarise", "format_table"]

#: Times [s] at which the summary reports ‖x̃‖.
SUMMARY_TIMES = (0.0, 1.0, 2.0, 5.0, 10.0)


def fit_exponential_rate(t: np.ndarray, norm: np.ndarray, floor: float, t_start: float = 0.5):
    """Least-squares rate λ [1/s] of ‖x̃(t)‖ ≈ c e^{-λ t}.

    The fit uses the samples after ``t_start`` [s] (past the fast initial transient) whose norm
    is above ``floor`` (below it the integrator's absolute tolerance dominates).

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times [s].
    norm : numpy.ndarray, shape (N,)
        ‖x̃‖ at those times [rad, rad/s mixed].
    floor : float
        Smallest norm used [same units as ``norm``].
    t_start : float
        First time used [s].

    Returns
    -------
    float
        λ, or nan when fewer than 10 samples qualify.
    """
    t = np.asarray(t, dtype=float)
    norm = np.asarray(norm, dtype=float)
    keep = (t >= t_start) & (norm > floor)
    if np.count_nonzero(keep) < 10:
        return float("nan")
    slope, _ = np.polyfit(t[keep], np.log(norm[keep]), 1)
    return float(-slope)


@dataclass(frozen=True)
class RunSummary:
    """Summary of one run: label, ‖x̃‖ at ``SUMMARY_TIMES`` (0, 1, 2, 5 and 10 s), rates and the
    final ratio.

    Attributes
    ----------
    label : str
        The run's label.
    norms : tuple of float
        ‖x̃‖ at each of the summary times [rad, rad/s mixed].
    rate, rate_link, rate_motor : float
        Fitted decay rates of ‖x̃‖, of its link part (x̃1, x̃2) and of its motor part
        (x̃3, x̃4) [1/s].
    rate_joints : dict of int to float
        Joint index -> fitted decay rate of its ‖w_k‖ [1/s].
    final_over_initial : float
        ‖x̃‖ at the end over ‖x̃‖ at t = 0 [-].
    wall_time : float
        Wall-clock time of the run [s].
    """

    label: str
    norms: tuple
    rate: float
    rate_link: float
    rate_motor: float
    rate_joints: dict
    final_over_initial: float
    wall_time: float

    def as_dict(self) -> dict:
        """JSON-serialisable form."""
        return {
            "label": self.label,
            "norm_at": dict(zip([f"{t:g}" for t in SUMMARY_TIMES], self.norms, strict=True)),
            "rate": self.rate,
            "rate_link": self.rate_link,
            "rate_motor": self.rate_motor,
            "rate_joints": self.rate_joints,
            "final_over_initial": self.final_over_initial,
            "wall_time": self.wall_time,
        }


def summarise(result: SimulationResult, label: str, joints=()) -> RunSummary:
    """Summarise ``result``; ``joints`` (0-based) also get a rate of their own ‖w_k‖.

    Besides the rate of ‖x̃‖, the link part (x̃1, x̃2) and the motor part (x̃3, x̃4) get rates
    of their own: with H31 = 0 the motor part decays independently of P1 and H11.

    Parameters
    ----------
    result : SimulationResult
        The run.
    label : str
        Its label in the table.
    joints : iterable of int
        Joint indices, 0-based, that get a rate of their own ‖w_k‖ [index].
    """
    norm = result.error_norm
    error = result.error
    floor = 1e3 * float(result.settings.get("atol", 1e-10))
    norms = tuple(
        result.error_at(time) if time <= result.t[-1] + 1e-9 else float("nan")
        for time in SUMMARY_TIMES
    )
    rate_joints = {
        int(k): fit_exponential_rate(result.t, np.sqrt(result.w_squared(k)), floor) for k in joints
    }
    initial = max(float(norm[0]), np.finfo(float).tiny)
    return RunSummary(
        label=label,
        norms=norms,
        rate=fit_exponential_rate(result.t, norm, floor),
        rate_link=fit_exponential_rate(
            result.t, np.sqrt(np.sum(error[:, :2] ** 2, axis=(1, 2))), floor
        ),
        rate_motor=fit_exponential_rate(
            result.t, np.sqrt(np.sum(error[:, 2:] ** 2, axis=(1, 2))), floor
        ),
        rate_joints=rate_joints,
        final_over_initial=float(norm[-1]) / initial,
        wall_time=float(result.stats.get("wall_time", float("nan"))),
    )


def format_table(summaries) -> str:
    """A Markdown table of run summaries.

    Parameters
    ----------
    summaries : iterable of RunSummary
        One row each.
    """
    header = (
        "| run | "
        + " | ".join(f"‖x̃‖ at {t:g} s" for t in SUMMARY_TIMES)
        + " | rate λ [1/s] | link (x̃1, x̃2) | motor (x̃3, x̃4) | per joint ‖w_k‖ [1/s]"
        + " | final/initial | wall [s] |"
    )
    lines = [header, "|" + "---|" * (len(SUMMARY_TIMES) + 7)]
    for s in summaries:
        joints = ", ".join(f"link {k + 1}: {rate:.3f}" for k, rate in s.rate_joints.items())
        lines.append(
            f"| {s.label} | "
            + " | ".join(f"{v:.3e}" for v in s.norms)
            + f" | {s.rate:.3f} | {s.rate_link:.3f} | {s.rate_motor:.3f} | {joints or '-'}"
            + f" | {s.final_over_initial:.2e} | {s.wall_time:.1f} |"
        )
    return "\n".join(lines)
