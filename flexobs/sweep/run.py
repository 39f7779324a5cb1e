"""run_sweep: a plan's runs, executed locally or on Dask, recorded in one file as they finish."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ArgumentError
from .executors import connect, default_workers, run_dask, run_local
from .plan import SweepPlan
from .store import FORMAT, FORMAT_VERSION, SweepFile, read_sweep
from .summary import K1Summary, certificate_bounds, certificate_box, certified_radii, summarise

__all__ = ["run_sweep", "SweepResult", "sweep_header"]

#: Largest number of runs per task: small, so that records reach the file soon after they
#: are computed, large enough that a task's overhead (a few ms) does not count.
CHUNK_SIZE = 8


@dataclass
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    plan : SweepPlan
    records : dict
        Run index -> record, every finished run (those of an earlier, resumed, session too).
    summaries : list of K1Summary
        Per k1 (:func:`flexobs.sweep.summary.summarise`).
    path : pathlib.Path
        The sweep file.
    new_runs : int
        Runs computed in this call [count].
    wall_time : float
        Wall time of this call's runs [s].
    certificates : dict
        k1 -> :func:`flexobs.sweep.summary.certified_radii` (empty without certificates).
    certificate_inputs : dict or None
        What the certificates were computed for: ``alpha1`` [rad/s] with ``alpha1_source``,
        the joint box ``lower``, ``upper`` [rad or m] with ``box_source``, and the plant run's
        ``envelope`` (:meth:`flexobs.sweep.plant.PlantEnvelope.describe`); None without
        certificates.
    """

    plan: SweepPlan
    records: dict
    summaries: list[K1Summary]
    path: Path
    new_runs: int
    wall_time: float
    certificates: dict = field(default_factory=dict)
    certificate_inputs: dict | None = None


def sweep_header(plan: SweepPlan, robot, gains, reference=None) -> dict:
    """The first line of the sweep file.

    Parameters
    ----------
    plan : SweepPlan
    robot : ElasticRobot
        The plan's robot.
    gains : ObserverGains
        The plan's gains (k1 replaced by each swept value).
    reference : Reference, optional
        The plan's reference, recorded (``"reference"``) for a robot plan; an example's header
        is that of the examples' files, without it.

    Returns
    -------
    dict
        ``format``, ``format_version``, ``flexobs_version``, ``plan`` (its description: for a
        robot plan the robot's description, gains and reference), ``robot`` (name),
        ``robot_fingerprint``, ``gains``, ``directions`` and, for a robot plan, ``reference``.
    """
    from .._version import __version__

    header = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "flexobs_version": __version__,
        "plan": plan.describe(),
        "robot": robot.name,
        "robot_fingerprint": robot.fingerprint(),
        "gains": gains.describe(),
        "directions": plan.direction_vectors(4 * robot.nv).tolist(),
    }
    if not plan.is_example and reference is not None:
        header["reference"] = reference.describe()
    return header


def _check_resume(path: Path, plan: SweepPlan, header: dict) -> dict:
    """The records of ``path``, after checking it is a file of this very sweep."""
    old_header, records = read_sweep(path)
    differences = plan.differences(old_header.get("plan", {}))
    if not differences and old_header.get("robot_fingerprint") != header["robot_fingerprint"]:
        differences.append(
            f"robot differs: file has fingerprint {old_header.get('robot_fingerprint')!r}, "
            f"this {header['robot']} has {header['robot_fingerprint']!r}"
        )
    if not differences and old_header.get("gains") != header["gains"]:
        differences.append(
            f"gains differ: file has {old_header.get('gains')!r}, asked {header['gains']!r}"
        )
    if not differences and old_header.get("flexobs_version") != header["flexobs_version"]:
        differences.append(
            f"flexobs version differs: file written by {old_header.get('flexobs_version')!r}, "
            f"this is {header['flexobs_version']!r}"
        )
    if not differences and old_header.get("directions") != header["directions"]:
        differences.append(
            f"direction vectors of seed {plan.seed} differ (numpy's random streams may change "
            "between versions): "
            + _first_difference(old_header.get("directions"), header["directions"])
        )
    if differences:
        raise ArgumentError(
            f"--resume: {str(path)!r} holds another sweep: " + "; ".join(differences)
        )
    return records


def _first_difference(old, new) -> str:
    """Where two headers' direction vectors first differ, both values to 6 digits."""
    if not isinstance(old, list) or len(old) != len(new):
        return f"the file has {old!r:.80}, this numpy draws {len(new)} vectors"
    for i, (a, b) in enumerate(zip(old, new, strict=True)):
        if a != b:
            mine = ", ".join(f"{v:.6g}" for v in b)
            theirs = ", ".join(f"{v:.6g}" for v in a) if isinstance(a, list) else repr(a)
            return f"vector {i}: the file has [{theirs}], this numpy draws [{mine}]"
    return "(none)"


def run_sweep(
    plan: SweepPlan,
    out: str | Path,
    *,
    resume: bool = False,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = False,
    certificates: bool = True,
) -> SweepResult:
    """Run every run of ``plan`` not yet in ``out`` and record each as it finishes.

    Parameters
    ----------
    plan : SweepPlan
    out : str or pathlib.Path
        The sweep file (JSON lines, :mod:`flexobs.sweep.store`); overwritten unless ``resume``.
    resume : bool
        Carry on the sweep in ``out``, skipping finished runs; refused (ArgumentError naming
        what differs) if ``out`` holds another sweep, ResultFileError if it is no sweep file.
    workers : int, optional
        Local worker processes (default os.cpu_count()) [count]; ignored with ``scheduler``.
    scheduler : str, optional
        Address of a Dask scheduler, ``tcp://HOST:PORT``: the runs are its tasks.
    progress : bool
        Show a tqdm progress bar on stderr.
    certificates : bool
        Compute the certified radii per k1 (:func:`flexobs.theory.certify`).

    Returns
    -------
    SweepResult
    """
    if not isinstance(plan, SweepPlan):
        raise ArgumentError(f"plan must be a SweepPlan, got {type(plan).__name__}")
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise ArgumentError(f"workers must be >= 1, got {workers}")
    from .engine import plan_setup

    robot, gains, reference, _, _ = plan_setup(plan)
    header = sweep_header(plan, robot, gains, reference)
    path = Path(out)
    records: dict[int, dict] = {}
    if resume and path.exists():
        records = _check_resume(path, plan, header)
    client = connect(scheduler) if scheduler else None  # fails fast, before any file is made
    from .engine import check_convergence_time, context_for

    check_convergence_time(context_for(plan))  # SweepWarning when t_final is too short
    todo = [i for i in range(plan.size) if i not in records]
    chunk_size = max(1, min(CHUNK_SIZE, len(todo) // (4 * max(workers, 1)) or 1))
    chunks = plan.chunks(todo, chunk_size)
    bar = None
    if progress and todo:
        from tqdm import tqdm

        bar = tqdm(total=plan.size, initial=plan.size - len(todo), desc="sweep", unit="run",
                   file=sys.stderr)  # fmt: skip
    started = time.perf_counter()
    try:
        with SweepFile(path, header, resume=resume and path.exists()) as store:
            if client is not None:
                batches = run_dask(plan, chunks, client)
            else:
                batches = run_local(plan, chunks, workers)
            for batch in batches:
                for record in batch:
                    store.write(record)
                    records[record["run"]] = record
                if bar is not None:
                    bar.update(len(batch))
    finally:
        if bar is not None:
            bar.close()
        if client is not None:
            client.close()
    wall_time = time.perf_counter() - started
    radii, inputs = {}, None
    if certificates:
        envelope = context_for(plan).plant.envelope()
        for k1 in plan.k1:
            radii[k1] = certified_radii(robot, _with_k1(gains, k1), envelope)
        try:
            box = certificate_bounds(robot, envelope)  # cached: the certificates' bounds
            lower, upper, box_source = (
                box.lower,
                box.upper,
                (
                    "the URDF range widened to the plant run's q1(t) (a full turn kept for a "
                    "revolute joint without limits)"
                ),
            )
        except Exception as exc:  # noqa: BLE001 - the certificates report it
            lower, upper = certificate_box(robot, envelope)
            box_source = f"no bounds ({type(exc).__name__}: {exc})"
        inputs = {
            "alpha1": envelope.alpha1,
            "alpha1_source": (
                f"peak ‖q1'‖ {envelope.peak_speed:.6g} rad/s of the plant run over "
                f"[0, {plan.t_final:g}] s ({envelope.samples} samples) plus "
                f"{envelope.speed_allowance:.3g} rad/s between samples"
            ),
            "lower": lower.tolist(),
            "upper": upper.tolist(),
            "box_source": box_source,
            "envelope": envelope.describe(),
        }
    return SweepResult(
        plan=plan,
        records=records,
        summaries=summarise(plan, records, radii),
        path=path,
        new_runs=len(todo),
        wall_time=wall_time,
        certificates=radii,
        certificate_inputs=inputs,
    )


def _with_k1(gains, k1: float):
    import dataclasses

    return dataclasses.replace(gains, k1=float(k1))
