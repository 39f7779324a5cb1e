"""Benchmark the observer's right-hand side against a bare Pinocchio ABA call.

Measures, on the PUMA 560 with the gains of Example 2 case 1, the cost per call of

* ``pin.aba(model, data, q, v, tau)`` alone: the unit every other time is divided by;
* ``Observer.derivative_unchecked`` (the hot path of an ODE right-hand side) and
  ``Observer.derivative`` (the same with input validation);
* ``LiteralObserver.derivative_unchecked``: (10.2) with B1, C1, h formed and a Cholesky solve;
* plant + observer: ``robot.plant_derivative_unchecked`` + ``observer.derivative_unchecked``;
* the full ``ClosedLoop`` right-hand side (plant, TrackingController, observer);
* ``ClosedLoop.jacobian`` (what Radau and BDF call).

Every function that takes a time is called with a different t on each call (cycling through a
precomputed array), so the reference cache never hides the reference evaluation. The functions
are measured in the same run, interleaved: each round runs every function for ``--calls`` calls
in a rotated order, the time per call is the median over rounds, and ratios are ratios of
medians, so machine noise common to a round cancels. The Python loop overhead is included in
every row and reported in a row of its own. Garbage collection is off while timing.

Target: Observer.derivative_unchecked at most 4 times a bare ABA call.

Run from a checkout::

    python scripts/bench.py [--repeat N] [--calls N] [--json FILE] [--reproduce] [--strict]

``--reproduce`` also times the paper's runs, ``example1`` for P1 = 1, 10, 30 and ``example2``
for cases 1-3 (the simulations behind ``flexobs reproduce``), and reports the total wall time.
``--strict`` exits with status 1 when a target is missed.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
import scipy  # noqa: E402

from flexobs.estimators.literal import LiteralObserver  # noqa: E402
from flexobs.paper.examples import example2_setup  # noqa: E402
from flexobs.simulation.closed_loop import ClosedLoop  # noqa: E402

#: Largest allowed ratio to a bare ABA call, per benchmark name.
TARGETS = {"Observer.derivative_unchecked": 4.0}
REFERENCE_UNIT = "pin.aba (bare)"


def _build_cases(calls: int):
    """The measured functions: name -> (loop, number of calls per round).

    Each loop runs its function ``number`` times and returns the elapsed nanoseconds.
    """
    robot, observer, controller, x0, x_hat0 = example2_setup(1)
    n = robot.nv
    model, data = robot.model, robot.model.createData()
    literal = LiteralObserver(robot, observer.gains, observer.reference)
    loop = ClosedLoop(robot, observer, controller)

    # A state off the reference and off the observer's estimate, as during a transient.
    rng = np.random.default_rng(0)
    q1 = rng.uniform(-1.0, 1.0, n)
    state = np.concatenate([q1, rng.normal(size=n), q1 + 0.01 * rng.normal(size=n),
                            rng.normal(size=n)])  # fmt: skip
    xi = observer.initial_state(0.0, x_hat0, state[:n], state[2 * n : 3 * n])
    xi = xi + 0.01 * rng.normal(size=4 * n)
    s = np.concatenate([state, xi])
    y1, y2 = s[:n].copy(), s[2 * n : 3 * n].copy()
    u = 10.0 * rng.normal(size=n)
    v = rng.normal(size=n)
    tau = rng.normal(size=n)
    times = np.linspace(0.0, 10.0, calls)  # distinct times: no reference-cache hits
    times_list = times.tolist()
    out4 = np.empty(4 * n)
    plant_out = np.empty(4 * n)
    out8 = np.empty(8 * n)
    clock = time.perf_counter_ns

    def empty_loop(number):
        ts = times_list[:number]
        start = clock()
        for _t in ts:
            pass
        return clock() - start

    def bare_aba(number):
        aba = pin.aba
        start = clock()
        for _ in range(number):
            aba(model, data, q1, v, tau)
        return clock() - start

    def observer_unchecked(number):
        f = observer.derivative_unchecked
        ts = times_list[:number]
        start = clock()
        for t in ts:
            f(t, xi, y1, y2, u, out4)
        return clock() - start

    def observer_checked(number):
        f = observer.derivative
        ts = times_list[:number]
        start = clock()
        for t in ts:
            f(t, xi, y1, y2, u, out4)
        return clock() - start

    def literal_unchecked(number):
        f = literal.derivative_unchecked
        ts = times_list[:number]
        start = clock()
        for t in ts:
            f(t, xi, y1, y2, u, out4)
        return clock() - start

    def plant_and_observer(number):
        plant = robot.plant_derivative_unchecked
        f = observer.derivative_unchecked
        plant_state = s[: 4 * n]
        ts = times_list[:number]
        start = clock()
        for t in ts:
            plant(plant_state, u, plant_out)
            f(t, xi, y1, y2, u, out4)
        return clock() - start

    def closed_loop(number):
        ts = times_list[:number]
        start = clock()
        for t in ts:
            loop(t, s, out8)
        return clock() - start

    def closed_loop_jacobian(number):
        jacobian = loop.jacobian
        ts = times_list[:: max(1, len(times_list) // number)][:number]
        start = clock()
        for t in ts:
            jacobian(t, s)
        return clock() - start

    jacobian_calls = max(1, calls // 10)  # about 50 times dearer than ABA
    cases = {
        "python loop (empty)": (empty_loop, calls),
        REFERENCE_UNIT: (bare_aba, calls),
        "Observer.derivative_unchecked": (observer_unchecked, calls),
        "Observer.derivative": (observer_checked, calls),
        "LiteralObserver.derivative_unchecked": (literal_unchecked, calls),
        "plant + observer rhs": (plant_and_observer, calls),
        "ClosedLoop.__call__ (Tracking)": (closed_loop, calls),
        "ClosedLoop.jacobian": (closed_loop_jacobian, jacobian_calls),
    }
    return cases


def measure(repeat: int, calls: int) -> dict:
    """Median time per call [ns] of every case, interleaved over ``repeat`` rounds."""
    cases = _build_cases(calls)
    names = list(cases)
    per_call = {name: [] for name in names}
    for loop_function, number in cases.values():  # warm-up: caches, lazy imports
        loop_function(min(number, 200))
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        for round_index in range(repeat):
            shift = round_index % len(names)  # rotate the order to cancel order effects
            for name in names[shift:] + names[:shift]:
                loop_function, number = cases[name]
                per_call[name].append(loop_function(number) / number)
    finally:
        if gc_was_enabled:
            gc.enable()
    unit = statistics.median(per_call[REFERENCE_UNIT])
    results = {}
    for name in names:
        samples = sorted(per_call[name])
        median = statistics.median(samples)
        quartiles = statistics.quantiles(samples, n=4) if len(samples) > 1 else [median] * 3
        results[name] = {
            "calls_per_round": cases[name][1],
            "median_ns": median,
            "q1_ns": quartiles[0],
            "q3_ns": quartiles[2],
            "ratio_to_aba": median / unit,
            "target_ratio": TARGETS.get(name),
        }
    return results


def time_reproduction() -> dict:
    """Wall time [s] of the paper's runs: Example 1 for P1 = 1, 10, 30, Example 2 cases 1-3."""
    from flexobs.paper.examples import EXAMPLE1_P1, example1, example2

    runs = {}
    started_all = time.perf_counter()
    for p1 in EXAMPLE1_P1:
        started = time.perf_counter()
        result = example1(p1)
        runs[f"example1 P1={p1:g}"] = (time.perf_counter() - started, result.stats)
    for case in (1, 2, 3):
        started = time.perf_counter()
        result = example2(case)
        runs[f"example2 case {case}"] = (time.perf_counter() - started, result.stats)
    total = time.perf_counter() - started_all
    return {
        "total_s": total,
        "runs": {
            name: {"wall_s": wall, "rhs_evaluations": stats.get("rhs_evaluations")}
            for name, (wall, stats) in runs.items()
        },
    }


def environment() -> dict:
    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "pinocchio": pin.__version__,
        "cpu_count": os.cpu_count(),
        "machine": platform.machine(),
        "processor": platform.processor() or "unknown",
        "platform": platform.platform(),
    }


def print_table(results: dict, repeat: int) -> list[str]:
    """Print the table; return the names of the missed targets."""
    print(f"\nPUMA 560, Example 2 case 1 gains; median of {repeat} interleaved rounds")
    header = f"{'benchmark':<38} {'calls':>6} {'median µs':>10} {'IQR µs':>15} {'x aba':>7}  target"
    print(header)
    print("-" * len(header))
    missed = []
    for name, row in results.items():
        target = row["target_ratio"]
        verdict = ""
        if target is not None:
            ok = row["ratio_to_aba"] <= target
            verdict = f"<= {target:g}x {'ok' if ok else 'MISSED'}"
            if not ok:
                missed.append(name)
        iqr = f"{row['q1_ns'] / 1e3:.3f}-{row['q3_ns'] / 1e3:.3f}"
        print(
            f"{name:<38} {row['calls_per_round']:>6} {row['median_ns'] / 1e3:>10.3f} "
            f"{iqr:>15} {row['ratio_to_aba']:>7.2f}  {verdict}"
        )
    return missed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=21, help="rounds (at least 15; default 21)")
    parser.add_argument("--calls", type=int, default=2000, help="calls per round (default 2000)")
    parser.add_argument("--json", type=Path, metavar="FILE", help="also write results as JSON")
    parser.add_argument(
        "--reproduce", action="store_true", help="also time Example 1 (3 runs) and 2 (3 cases)"
    )
    parser.add_argument("--strict", action="store_true", help="exit 1 when a target is missed")
    args = parser.parse_args(argv)
    if args.repeat < 15:
        parser.error(f"--repeat must be at least 15, got {args.repeat}")
    if args.calls < 10:
        parser.error(f"--calls must be at least 10, got {args.calls}")

    env = environment()
    print(
        f"python {env['python']}, numpy {env['numpy']}, scipy {env['scipy']}, "
        f"pinocchio {env['pinocchio']}, os.cpu_count() = {env['cpu_count']}, "
        f"{env['machine']} ({env['platform']})"
    )
    results = measure(args.repeat, args.calls)
    missed = print_table(results, args.repeat)
    print("\ntargets: Observer.derivative_unchecked <= 4x bare aba; "
          + ("all met" if not missed else f"MISSED: {', '.join(missed)}"))  # fmt: skip

    report = {
        "environment": env,
        "settings": {
            "repeat": args.repeat,
            "calls": args.calls,
            "robot": "puma560",
            "gains": "example2 case 1",
        },
        "results": results,
        "missed_targets": missed,
    }
    if args.reproduce:
        print("\ntiming the paper's runs (example1 P1 = 1, 10, 30; example2 cases 1-3) ...")
        reproduction = time_reproduction()
        for name, row in reproduction["runs"].items():
            print(f"  {name:<20} {row['wall_s']:8.2f} s   {row['rhs_evaluations']} rhs calls")
        print(f"  {'total':<20} {reproduction['total_s']:8.2f} s")
        report["reproduce"] = reproduction
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2))
        print(f"\nwrote {args.json}")
    return 1 if (missed and args.strict) else 0


if __name__ == "__main__":
    sys.exit(main())
