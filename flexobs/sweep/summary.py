"""The result of a sweep per k1: the measured radius beside the two certified radii.

For each k1 the *measured radius* is the largest radius of the grid up to which every sampled
run converged (every run at that radius and at every smaller one), and the *first failure* the
smallest radius at which some run did not converge; the region of attraction, sampled in the
plan's directions, reaches at least the first and not in every direction to the second. The
certified radii are those of :func:`flexobs.theory.certify` with ``bound="paper"`` (Theorem 1,
bound (21)) and ``bound="sharp"``, for the plant run the sweep integrates: α1 is that run's peak
link speed ‖q1'(t)‖ (with the allowance between samples of
:class:`flexobs.sweep.plant.PlantEnvelope`), and the robot bounds hold over the joint box that
contains both the URDF range and the run's q1(t) (:func:`certificate_box`).
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

__all__ = [
    "K1Summary",
    "summarise",
    "certified_radii",
    "certificate_box",
    "certificate_bounds",
    "write_summary",
    "format_table",
]


@dataclass(frozen=True)
class K1Summary:
    """The sweep's result for one k1.

    Attributes
    ----------
    k1 : float
        [1/s].
    runs, converged : int
        Runs recorded and how many converged [count].
    measured_radius : float or None
        Largest radius ‖w̃(0)‖ up to which every sampled run converged [rad, rad/s]; None if
        one failed at the smallest radius.
    first_failure : float or None
        Smallest radius at which a run did not converge [rad, rad/s]; None if all converged.
    median_rate : float or None
        Median exponential rate of the converged runs [1/s].
    paper_radius, sharp_radius : float or None
        Certified radii [rad, rad/s] (may be inf; 0 when the certificate covers no region);
        None when no certificate could be computed.
    paper_holds, sharp_holds : bool or None
        Whether the certificate's conditions hold.
    complete : bool
        Whether every run of this k1 is recorded.
    alpha1 : float or None
        The α1 of the certificates: the plant run's peak ‖q1'‖ plus the allowance between
        samples [rad/s]; None without certificates.
    """

    k1: float
    runs: int
    converged: int
    measured_radius: float | None
    first_failure: float | None
    median_rate: float | None
    paper_radius: float | None
    sharp_radius: float | None
    paper_holds: bool | None
    sharp_holds: bool | None
    complete: bool
    alpha1: float | None = None


def certificate_box(robot, envelope) -> tuple:
    """The joint box the certificates' robot bounds hold over: URDF range ∪ the run's q1(t).

    A revolute coordinate whose range is a full turn already (no URDF limits, or limits more
    than a turn apart) keeps it: B1 and C1 are 2π-periodic in it, so that turn covers every
    q1(t).

    Parameters
    ----------
    robot : ElasticRobot
    envelope : PlantEnvelope
        Of the plant run (:meth:`flexobs.sweep.plant.PlantRun.envelope`).

    Returns
    -------
    lower, upper : numpy.ndarray, shape (n,)
        [rad or m]: the range of :func:`flexobs.theory.bounds.joint_box` widened to the run's
        q1_min, q1_max.
    """
    import numpy as np

    from ..theory.bounds import joint_box

    lower, upper, _ = joint_box(robot)
    revolute = np.array([kind == "revolute" for kind in robot.joint_types])
    periodic = revolute & (upper - lower >= 2 * math.pi - 1e-12)
    wide_lower = np.where(periodic, lower, np.minimum(lower, envelope.q1_min))
    wide_upper = np.where(periodic, upper, np.maximum(upper, envelope.q1_max))
    return wide_lower, wide_upper


def certificate_bounds(robot, envelope):
    """:func:`flexobs.theory.robot_bounds` over :func:`certificate_box` (cached there).

    Parameters
    ----------
    robot : ElasticRobot
        The robot.
    envelope : PlantEnvelope
        Of the plant run (:meth:`flexobs.sweep.plant.PlantRun.envelope`).
    """
    from ..theory import robot_bounds

    lower, upper = certificate_box(robot, envelope)
    return robot_bounds(robot, lower=lower, upper=upper)


def certified_radii(robot, gains, envelope) -> dict:
    """{"paper": (radius, holds, note), "sharp": ...} from :func:`flexobs.theory.certify`.

    For the plant run of ``envelope``: α1 = ``envelope.alpha1`` and robot bounds over
    :func:`certificate_box` (module docstring). Each entry is (None, None, reason) when the
    certificate cannot be computed.

    Parameters
    ----------
    robot : ElasticRobot
    gains : ObserverGains
        With the k1 of the entry.
    envelope : PlantEnvelope
        Peak link speed and q1 range of the plant run
        (:meth:`flexobs.sweep.plant.PlantRun.envelope`).
    """
    try:
        from ..theory import certify
    except ImportError:
        return {b: (None, None, "flexobs.theory.certify is not available") for b in BOUNDS}
    out = {}
    try:
        bounds = certificate_bounds(robot, envelope)
    except Exception as exc:  # noqa: BLE001 - reported, not fatal
        return {b: (None, None, f"{type(exc).__name__}: {exc}") for b in BOUNDS}
    for bound in BOUNDS:
        try:
            certificate = certify(robot, gains, envelope.alpha1, bound=bound, bounds=bounds)
        except Exception as exc:  # noqa: BLE001 - a certificate that fails is reported, not fatal
            out[bound] = (None, None, f"{type(exc).__name__}: {exc}")
            continue
        out[bound] = (float(certificate.radius), bool(certificate.holds), certificate.explanation)
    out["alpha1"] = float(envelope.alpha1)
    return out


#: The two certificates shown beside the measurement.
BOUNDS = ("paper", "sharp")


def summarise(plan, records: dict, certificates: dict | None = None) -> list[K1Summary]:
    """One :class:`K1Summary` per k1 of ``plan`` from its ``records`` (by run index).

    Parameters
    ----------
    plan : SweepPlan
        The sweep.
    records : dict of int to dict
        Run index -> record.
    certificates : dict, optional
        k1 -> the output of :func:`certified_radii` (missing: None).
    """
    certificates = certificates or {}
    per_k1 = len(plan.radii) * plan.directions
    out = []
    for i_k1, k1 in enumerate(plan.k1):
        mine = [records[i] for i in range(i_k1 * per_k1, (i_k1 + 1) * per_k1) if i in records]
        by_radius: dict[float, list[bool]] = {}
        for record in mine:
            by_radius.setdefault(record["radius"], []).append(bool(record["converged"]))
        measured = first_failure = None
        for radius in plan.radii:
            results = by_radius.get(radius)
            if not results:
                break  # not run yet: nothing is known beyond
            if not all(results):
                first_failure = radius
                break
            measured = radius
        rates = sorted(r["rate"] for r in mine if r["converged"] and r["rate"] is not None)
        median = rates[len(rates) // 2] if rates else None
        certificate = certificates.get(k1, {})
        alpha1 = certificate.get("alpha1")
        paper = certificate.get("paper", (None, None, ""))
        sharp = certificate.get("sharp", (None, None, ""))
        out.append(
            K1Summary(
                k1=float(k1),
                runs=len(mine),
                converged=sum(bool(r["converged"]) for r in mine),
                measured_radius=measured,
                first_failure=first_failure,
                median_rate=median,
                paper_radius=paper[0],
                sharp_radius=sharp[0],
                paper_holds=paper[1],
                sharp_holds=sharp[1],
                complete=len(mine) == per_k1,
                alpha1=alpha1,
            )
        )
    return out


def _number(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    return f"{value:.3g}"


def format_table(summaries: list[K1Summary]) -> str:
    """A Markdown table: k1, runs, converged, measured radius, first failure, certified radii.

    Parameters
    ----------
    summaries : list of K1Summary
        One row each.
    """
    header = (
        "| k1 [1/s] | runs | converged | measured radius | first failure | median rate [1/s] "
        "| paper radius | sharp radius |\n"
        "|---:|---:|---:|---:|---:|---:|---:|---:|\n"
    )
    rows = []
    for s in summaries:
        paper = _number(s.paper_radius) + ("" if s.paper_holds in (None, True) else " (fails)")
        sharp = _number(s.sharp_radius) + ("" if s.sharp_holds in (None, True) else " (fails)")
        measured = _number(s.measured_radius)
        if s.first_failure is None and s.measured_radius is not None:
            measured = ">= " + measured
        rows.append(
            f"| {s.k1:g} | {s.runs} | {s.converged} | {measured} | {_number(s.first_failure)} "
            f"| {_number(s.median_rate)} | {paper} | {sharp} |"
        )
    return header + "\n".join(rows) + "\n"


def _json_value(value):
    if isinstance(value, float) and not math.isfinite(value):
        return "inf" if value > 0 else str(value)
    return value


def write_summary(
    path: str | Path, summaries: list[K1Summary], plan, certificate_inputs: dict | None = None
) -> Path:
    """Write the summaries as CSV (``.csv``) or JSON (anything else); returns the path.

    Parameters
    ----------
    path : str or pathlib.Path
        The file to write.
    summaries : list of K1Summary
        The rows.
    plan : SweepPlan
        The sweep.
    certificate_inputs : dict, optional
        :attr:`flexobs.sweep.SweepResult.certificate_inputs` (α1, its source and the joint box
        of the certificates), written into the JSON; the CSV has α1 per row.
    """
    path = Path(path)
    rows = [{k: _json_value(v) for k, v in asdict(s).items()} for s in summaries]
    if path.suffix.lower() == ".csv":
        with path.open("w", newline="", encoding="utf-8") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(rows[0]) if rows else ["k1"])
            writer.writeheader()
            writer.writerows(rows)
    else:
        path.write_text(
            json.dumps(
                {
                    "plan": plan.describe(),
                    "certificate_inputs": certificate_inputs,
                    "summary": rows,
                },
                indent=2,
            )  # fmt: skip
            + "\n",
            encoding="utf-8",
        )
    return path
