"""Measured region of attraction: many observer runs against one plant run, in parallel.

:class:`SweepPlan` says what runs (one of the paper's two examples, or any ElasticRobot with
its gains and reference; k1 values, radii and directions of w̃(0)),
:func:`run_sweep` runs it (local processes or a Dask cluster) into a JSON-lines file,
:func:`summarise` gives the measured radius per k1 beside the certified ones, and
:func:`plot_sweep` draws them against k1. :class:`SweepWarning` says when t_final is too short
for the convergence test.
"""

from .engine import RUN_STATUSES, SweepContext, SweepWarning
from .figures import plot_sweep
from .plan import SWEEP_ROBOTS, SweepPlan, geometric_radii
from .run import SweepResult, run_sweep
from .store import read_sweep
from .summary import K1Summary, format_table, summarise, write_summary

__all__ = [
    "SweepPlan",
    "SweepContext",
    "SweepResult",
    "SweepWarning",
    "K1Summary",
    "SWEEP_ROBOTS",
    "RUN_STATUSES",
    "geometric_radii",
    "run_sweep",
    "read_sweep",
    "summarise",
    "format_table",
    "write_summary",
    "plot_sweep",
]
