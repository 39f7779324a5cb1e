"""Where the chunks of a sweep run: this process, local worker processes, or a Dask cluster.

Each executor takes the plan and a list of chunks (lists of run indices) and yields the records
of each chunk as it finishes, in completion order. A plan pickles as its description (the
robot's source, not its pinocchio model, ``SweepPlan.__reduce__``), and every worker
rebuilds the plan's robot and context (:func:`flexobs.sweep.engine.context_for`, the plant run
included) once and keeps it, so a task carries only the plan's description and its run
indices. Records are the
same whichever executor ran them: the computation is deterministic.

Dask is imported only on the Dask path.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

from ..errors import ArgumentError
from .engine import run_chunk, warm
from .plan import SweepPlan

__all__ = ["run_in_process", "run_local", "run_dask", "connect", "CONNECT_TIMEOUT"]

#: Seconds to wait for a Dask scheduler before giving up.
CONNECT_TIMEOUT = 5.0


def run_in_process(plan: SweepPlan, chunks: list[list[int]]) -> Iterator[list[dict]]:
    """Run the chunks one after the other in this process.

    Parameters
    ----------
    plan : SweepPlan
        The sweep.
    chunks : list of list of int
        Run indices, one list per task [index].
    """
    for chunk in chunks:
        yield run_chunk(plan, chunk)


def run_local(plan: SweepPlan, chunks: list[list[int]], workers: int) -> Iterator[list[dict]]:
    """Run the chunks on ``workers`` local processes (1: in this process).

    On Linux the workers are forked after this process has built the plan's context, so that
    they inherit the plant run instead of repeating it.

    Parameters
    ----------
    plan : SweepPlan
        The sweep.
    chunks : list of list of int
        Run indices, one list per task [index].
    workers : int
        Number of local processes [count].
    """
    if workers <= 1 or len(chunks) <= 1:
        yield from run_in_process(plan, chunks)
        return
    methods = multiprocessing.get_all_start_methods()
    if "fork" in methods:
        warm(plan)  # inherited by the forked workers
        start = multiprocessing.get_context("fork")
    else:  # pragma: no cover - not Linux
        start = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=start) as pool:
        pending = {pool.submit(run_chunk, plan, chunk) for chunk in chunks}
        try:
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    yield future.result()
        finally:
            for future in pending:
                future.cancel()


def connect(address: str, timeout: float = CONNECT_TIMEOUT):
    """A ``dask.distributed.Client`` of the scheduler at ``address`` (``tcp://HOST:PORT``).

    Parameters
    ----------
    address : str
        The scheduler's address.
    timeout : float
        How long to wait for it [s].

    Raises
    ------
    ArgumentError
        If Dask is not installed, or no scheduler answers at ``address`` within ``timeout``
        seconds.
    """
    try:
        from dask.distributed import Client
    except ImportError as exc:  # pragma: no cover - dask is a declared dependency
        raise ArgumentError(
            "--scheduler needs dask.distributed: pip install 'dask[distributed]'"
        ) from exc
    try:
        return Client(address, timeout=f"{timeout}s")
    except (OSError, TimeoutError, ValueError) as exc:
        reason = " ".join(str(exc).split()) or type(exc).__name__
        if len(reason) > 160:
            reason = reason[:157] + "..."
        raise ArgumentError(
            f"no Dask scheduler answered at {address!r} within {timeout:g} s ({reason})"
        ) from None


def run_dask(plan: SweepPlan, chunks: list[list[int]], client) -> Iterator[list[dict]]:
    """Run the chunks as tasks on the Dask cluster of ``client``.

    Every worker first builds the plan's context (``client.run``), so that no task waits for
    another's plant run.

    Parameters
    ----------
    plan : SweepPlan
        The sweep.
    chunks : list of list of int
        Run indices, one list per task [index].
    client : dask.distributed.Client
        The cluster's client.
    """
    from dask.distributed import as_completed

    client.run(warm, plan)
    futures = [client.submit(run_chunk, plan, chunk, pure=False) for chunk in chunks]
    try:
        for future in as_completed(futures):
            yield future.result()
    finally:
        client.cancel([f for f in futures if not f.done()])


def default_workers() -> int:
    """os.cpu_count(), at least 1."""
    return max(1, os.cpu_count() or 1)
