"""Reproduce the paper's simulations: run the examples, save data, draw Figs. 1-3, summarise.

Runs are independent, so they go to a process pool (``jobs``); every result is saved as soon as
it arrives, so an interrupted reproduction keeps what it finished.
"""

from __future__ import annotations

import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from ..errors import SimulationError
from ..estimators.gains import check_example2_case
from ..io.results import SimulationResult
from .examples import EXAMPLE1_P1, EXAMPLE2_CASES, T_FINAL, example1, example2
from .figures import plot_error_components, plot_error_norms, plot_w_squared
from .summary import format_table, summarise

__all__ = ["RunSpec", "run_all", "reproduce", "example1_runs", "example2_runs"]


@dataclass(frozen=True)
class RunSpec:
    """One simulation to run: Example 1 with ``value`` = P1, or Example 2 with ``value`` = case.

    Parameters
    ----------
    example : int
        1 or 2 [-].
    value : float
        P1 = H21 for Example 1 [N·m/rad], the case (1, 2 or 3) for Example 2 [-].
    x_hat0_reading : {"literal", "velocity"}
        How x̂2(0) = 0.01 is read (see :mod:`flexobs.paper.examples`).
    feedback : {"state", "estimate"}
        What the tracking controller sees.
    t_final : float
        Simulated span [s].
    """

    example: int
    value: float
    x_hat0_reading: str = "literal"
    feedback: str = "state"
    t_final: float = T_FINAL

    @property
    def name(self) -> str:
        """File stem of the run's data."""
        if self.example == 1:
            return f"example1_p1-{self.value:g}"
        return f"example2_case{int(self.value)}"

    @property
    def label(self) -> str:
        """Legend label."""
        return f"P1 = {self.value:g}" if self.example == 1 else f"case {int(self.value)}"


def example1_runs(p1_values=EXAMPLE1_P1, **options) -> list[RunSpec]:
    """Run specifications for Example 1.

    Parameters
    ----------
    p1_values : iterable of float
        P1 = H21 of each run [N·m/rad].
    **options
        Fields of :class:`RunSpec` shared by every run (``x_hat0_reading``, ``feedback``,
        ``t_final``).
    """
    return [RunSpec(1, float(p1), **options) for p1 in p1_values]


def example2_runs(cases=tuple(EXAMPLE2_CASES), **options) -> list[RunSpec]:
    """Run specifications for Example 2.

    Parameters
    ----------
    cases : iterable of int
        Cases of Example 2, each 1, 2 or 3 [-].
    **options
        Fields of :class:`RunSpec` shared by every run (``x_hat0_reading``, ``feedback``,
        ``t_final``).
    """
    return [RunSpec(2, check_example2_case(case), **options) for case in cases]


def _run(spec: RunSpec):
    """Worker: one run. Returns (spec, result, error message or None)."""
    options = {
        "x_hat0_reading": spec.x_hat0_reading,
        "feedback": spec.feedback,
        "t_final": spec.t_final,
    }
    try:
        if spec.example == 1:
            result = example1(spec.value, **options)
        else:
            result = example2(int(spec.value), **options)
    except SimulationError as exc:
        return spec, exc.result, str(exc)
    return spec, result, None


def run_all(specs, out: str | Path, jobs: int = 1, log=sys.stderr) -> dict:
    """Run ``specs``, saving each result in ``out`` (``.npz`` and ``.csv``) as it arrives.

    Parameters
    ----------
    specs : sequence of RunSpec
        The runs.
    out : str or pathlib.Path
        Folder for the results.
    jobs : int
        Worker processes [count].
    log : file-like
        Where progress lines (and the summary) are printed.

    Returns
    -------
    dict
        Run name -> SimulationResult.

    Raises
    ------
    SimulationError
        After all runs, if any failed (their partial results are saved as ``*_partial.npz``).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, SimulationResult] = {}
    failures = []
    started = time.perf_counter()

    def collect(spec, result, error):
        if error is not None:
            if result is not None:
                result.save(out / f"{spec.name}_partial.npz")
            failures.append(f"{spec.name}: {error}")
            print(f"  {spec.name}: FAILED: {error}", file=log)
            return
        result.save(out / f"{spec.name}.npz")
        result.to_csv(out / f"{spec.name}.csv")
        results[spec.name] = result
        print(
            f"  {spec.name}: {result.stats['wall_time']:.1f} s, ‖x̃‖ {result.error_norm[0]:.3e} "
            f"-> {result.error_norm[-1]:.3e} at t = {result.t[-1]:g} s",
            file=log,
        )

    print(f"running {len(specs)} simulations with {jobs} process(es) into {out}", file=log)
    if jobs > 1 and len(specs) > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            for spec, result, error in pool.map(_run, specs):
                collect(spec, result, error)
    else:
        for spec in specs:
            collect(*_run(spec))
    print(f"all runs took {time.perf_counter() - started:.1f} s", file=log)
    if failures:
        raise SimulationError(f"{len(failures)} run(s) failed: " + "; ".join(failures))
    return results


def write_figures_and_summary(results: dict, specs, out: str | Path) -> Path:
    """Figures of every example present in ``results``, and ``summary.md`` / ``summary.json``."""
    out = Path(out)
    by_example = {1: [], 2: []}
    for spec in specs:
        if spec.name in results:
            by_example[spec.example].append((spec, results[spec.name]))
    summaries = []
    if by_example[1]:
        specs1, results1 = zip(*by_example[1], strict=True)
        labels = [s.label for s in specs1]
        plot_error_components(
            results1, labels, out / "fig1_example1_errors.png",
            title="Example 1: observer error components (cf. Fig. 1)",
        )  # fmt: skip
        plot_error_norms(results1, labels, out / "fig1_example1_norm.png",
                         title="Example 1: ‖x̃(t)‖")  # fmt: skip
        summaries += [summarise(r, f"Example 1, {s.label}") for s, r in by_example[1]]
    if by_example[2]:
        specs2, results2 = zip(*by_example[2], strict=True)
        labels = [s.label for s in specs2]
        plot_w_squared(results2, labels, 1, out / "fig2_example2_link2.png",
                       title="Example 2 (PUMA 560): ‖w_2‖², link 2 (cf. Fig. 2)")  # fmt: skip
        plot_w_squared(results2, labels, 2, out / "fig3_example2_link3.png",
                       title="Example 2 (PUMA 560): ‖w_3‖², link 3 (cf. Fig. 3)")  # fmt: skip
        summaries += [
            summarise(r, f"Example 2, {s.label}", joints=(1, 2)) for s, r in by_example[2]
        ]
    table = format_table(summaries)
    readings = sorted({s.x_hat0_reading for s in specs})
    text = (
        "# Reproduction summary\n\n"
        f"x̂(0) reading: {', '.join(readings)}; rates λ are least-squares fits of "
        "log ‖x̃‖ = c - λ t over t ≥ 0.5 s where ‖x̃‖ > 1e3 atol.\n\n" + table + "\n"
    )
    (out / "summary.md").write_text(text, encoding="utf-8")
    (out / "summary.json").write_text(
        json.dumps([s.as_dict() for s in summaries], indent=2), encoding="utf-8"
    )
    return out / "summary.md"


def reproduce(out: str | Path, specs=None, jobs: int = 1, log=sys.stderr) -> dict:
    """Run the specified runs (default: every run of both examples), figures and summary.

    Parameters
    ----------
    out : str or pathlib.Path
        Folder for the results, figures and summary.
    specs : sequence of RunSpec, optional
        The runs; by default every run of both examples.
    jobs : int
        Worker processes [count].
    log : file-like
        Where progress lines (and the summary) are printed.

    Returns
    -------
    dict
        Run name -> SimulationResult.
    """
    specs = specs if specs is not None else example1_runs() + example2_runs()
    results = run_all(specs, out, jobs=jobs, log=log)
    summary = write_figures_and_summary(results, specs, out)
    print(summary.read_text(encoding="utf-8"), file=log)
    return results
