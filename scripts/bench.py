"""Benchmark the observer and the closed loop against a bare Pinocchio ABA call, and whole runs
against the 0.1 code.

Per call (PUMA 560, gains of Example 2 case 1), the cost of

* ``pin.aba(model, data, q, v, tau)`` alone: the unit every other row is divided by;
* ``Observer.derivative_unchecked`` and ``Observer.derivative`` (with input validation);
* ``LiteralObserver.derivative_unchecked``: (10.2) with B1, C1, h formed and a Cholesky solve;
* plant + observer: ``robot.plant_derivative_unchecked`` + ``observer.derivative_unchecked``;
* the ``ClosedLoop`` right-hand side with the TrackingController, with its time-only inputs
  evaluated exactly at each call and tabulated (what :func:`flexobs.simulate` uses by default);
* ``ClosedLoop.jacobian`` (what Radau and BDF call).

Every function that takes a time is called with a different t on each call (cycling through a
precomputed array), so no cache hides the time-only work. The functions are measured in the same
run, interleaved: each round runs every function for ``--calls`` calls in a rotated order, the
time per call is the median over rounds, and ratios are ratios of medians, so machine noise
common to a round cancels. The Python loop overhead is included in every row and reported in a
row of its own. Garbage collection is off while timing.

Targets: Observer.derivative at most 4x a bare ABA call, the tabulated closed-loop right-hand
side at most 8x.

Streaming estimators (skipped with ``--no-estimators``): µs per ``update`` of each estimator
(the observer with its AB2 and RK4 steps, finite differences, the high-gain observer, the EKF)
on the pendulum and the PUMA 560, each fed a recorded 1 kHz log (quantized encoders) sample by
sample, interleaved in rounds with a bare ``pin.aba`` call on the same robot; ratios are to
that call. Target: the paper's observer (AB2) at most 10x one ABA call per sample on the PUMA.
Then ``flexobs estimate`` (in this process, through ``flexobs.cli.main``) on a long PUMA log of
``--log-rows`` samples (default 100000, a smooth motion written as a log CSV): samples per
second, reading, estimating and writing included. Then the wall time of ``design_gains`` (gains
for given sensors) on the PUMA 560 (its sensor file) and on the Panda of example-robot-data (7
arm joints and a finger, 14-bit link and 17-bit motor encoders behind 100:1 gears).

``--runs`` also times whole runs, "before" against "after", each in a fresh subprocess and
interleaved (before, after, before, after, ...), ``--run-repeat`` times each; the ratio is
median before / median after:

* Example 2, case 1, 10 s: ``flexobs.examples.example2(1)``;
* UR5, 5 s: ``flexobs.models.example_robot("ur5", 2000, 0.5)`` (elastic modes 10.6-57.5 Hz at
  q = 0, gravity left out), paper gains (25), sigmoid reference of amplitude 0.5 rad on joints 2
  and 3, TrackingController, robot at rest at q = 0, estimate x̂(0) = (qd(0), qd'(0), 0, 0)
  (zero in the error coordinates of 0.1);

"before" is the 0.1 code itself, commit ``--before`` (default 8314047, the last commit before
the 0.2 regrouping), extracted with ``git archive`` into a temporary folder and imported from
there: its right-hand side, its controller and its Radau default. "after" is this checkout with
its defaults (``method="auto"``, tabulated time terms). ``--reproduce`` times ``reproduce()``
(every run of ``flexobs reproduce``, one process, ``jobs=1``) the same way, once each.

``--sweep`` (``--sweep-only`` for that alone) times ``flexobs sweep`` on the PUMA 560: observer
runs per second of 2 s each (Example 2 case 1 gains with k1 = 100 and 300, radii 0.1, 1, 10,
8 directions: 48 runs) in this process (1 worker), on 2 local worker processes and on a Dask
``LocalCluster`` of 2 single-thread worker processes, one after the other in the same run so
that their ratios compare like with like (the plant run is built before the clock starts, as
a long sweep amortises it); then the wall time of a 500-run sweep on 2 local workers (k1 = 30,
100, 300, 1000, 3000, 10 radii from 0.01 to 100, 10 directions), everything included. Target:
under 2 minutes.

Run from a checkout::

    python scripts/bench.py [--repeat N] [--calls N] [--runs] [--run-repeat N] [--reproduce]
                            [--before COMMIT] [--json FILE] [--strict] [--sweep | --sweep-only]

``--strict`` exits with status 1 when a target is missed.
"""

from __future__ import annotations

import argparse
import gc
import itertools
import json
import os
import platform
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

# Per-sample work on small matrices runs single-threaded, as in a control loop: a threaded BLAS
# on a busy machine waits for its threads longer than the products take (see
# flexobs.estimators.streaming.single_threaded_blas). Set before numpy loads BLAS.
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
import scipy  # noqa: E402

from flexobs.estimators.literal import LiteralObserver  # noqa: E402
from flexobs.paper.examples import example2_setup  # noqa: E402
from flexobs.simulation.closed_loop import ClosedLoop  # noqa: E402

#: Largest allowed ratio to a bare ABA call, per benchmark name.
TARGETS = {"Observer.derivative": 4.0, "ClosedLoop.__call__ (tabulated)": 8.0}
#: Largest allowed ratio of a streaming update to a bare ABA call, per (robot, estimator).
ESTIMATOR_TARGETS = {("puma560", "observer (ab2)"): 10.0}
#: Smallest allowed speed-up of a whole run over the 0.1 code.
RUN_TARGETS = {"example2 case 1, 10 s": 3.0, "ur5, 5 s": 3.0}
REFERENCE_UNIT = "pin.aba (bare)"
BEFORE_COMMIT = "8314047"


def _build_cases(calls: int):
    """The measured functions: name -> (loop, number of calls per round).

    Each loop runs its function ``number`` times and returns the elapsed nanoseconds.
    """
    robot, observer, controller, x0, x_hat0 = example2_setup(1)
    n = robot.nv
    model, data = robot.model, robot.model.createData()
    literal = LiteralObserver(robot, observer.gains, observer.reference)
    exact_loop = ClosedLoop(robot, observer, controller)
    tabulated_loop = ClosedLoop(robot, observer, controller, tabulate_until=10.0)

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
    times = np.linspace(0.0, 10.0, calls)  # distinct times: no cache hits
    times_list = times.tolist()
    for t in times_list:  # build the tables over the times used, outside the timing
        tabulated_loop(t, s)
    out4 = np.empty(4 * n)
    plant_out = np.empty(4 * n)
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

    def timed(function, *arguments):
        def run(number):
            ts = times_list[:number]
            start = clock()
            for t in ts:
                function(t, *arguments)
            return clock() - start

        return run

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

    def closed_loop_jacobian(number):
        jacobian = tabulated_loop.jacobian
        ts = times_list[:: max(1, len(times_list) // number)][:number]
        start = clock()
        for t in ts:
            jacobian(t, s)
        return clock() - start

    jacobian_calls = max(1, calls // 10)  # some 20 times dearer than ABA
    return {
        "python loop (empty)": (empty_loop, calls),
        REFERENCE_UNIT: (bare_aba, calls),
        "Observer.derivative_unchecked": (
            timed(observer.derivative_unchecked, xi, y1, y2, u, out4),
            calls,
        ),
        "Observer.derivative": (timed(observer.derivative, xi, y1, y2, u, out4), calls),
        "LiteralObserver.derivative_unchecked": (
            timed(literal.derivative_unchecked, xi, y1, y2, u, out4),
            calls,
        ),
        "plant + observer rhs": (plant_and_observer, calls),
        "ClosedLoop.__call__ (exact)": (timed(exact_loop, s), calls),
        "ClosedLoop.__call__ (tabulated)": (timed(tabulated_loop, s), calls),
        "ClosedLoop.jacobian": (closed_loop_jacobian, jacobian_calls),
    }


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


# ---------------------------------------------------------------------------- streaming estimators
def _estimator_cases(samples: int) -> dict:
    """(robot name, estimator label) -> (estimator, log arrays), and the robots' ABA inputs."""
    from flexobs.estimators import make_estimator
    from flexobs.paper.examples import example1_setup
    from flexobs.sensors import Sensors
    from flexobs.simulation.sampled import record

    cases, robots = {}, {}
    puma_sensors = Sensors.from_toml(ROOT / "urdf" / "puma560.sensors.toml")
    pendulum_sensors = Sensors.quantized(1000.0, gear_ratios=50.0)
    for robot_name, setup, sensors in (
        ("elastic_pendulum", lambda: example1_setup(1.0), pendulum_sensors),
        ("puma560", lambda: example2_setup(1), puma_sensors),
    ):
        robot, observer, controller, x0, _ = setup()
        run = record(robot, controller, sensors, samples / 1000.0, x0, seed=1)
        log = (run.t, run.y1, run.y2, run.u_measured)
        robots[robot_name] = (robot, log)
        for label, name, options in (
            ("observer (ab2)", "observer", {}),
            ("observer (rk4)", "observer", {"method": "rk4"}),
            ("observer (exponential)", "observer", {"method": "exponential"}),
            ("finite-difference", "finite-difference", {}),
            ("high-gain", "high-gain", {}),
            ("ekf", "ekf", {}),
        ):
            cases[robot_name, label] = (make_estimator(name, robot, **options), log)
    return cases, robots


def measure_estimators(repeat: int, samples: int) -> dict:
    """Median ns per update of every estimator, interleaved with bare ABA on the same robot."""
    cases, robots = _estimator_cases(samples)
    clock = time.perf_counter_ns

    def stream(estimator, log):
        t, y1, y2, u = log
        times = t.tolist()
        estimator.reset(times[0], y1[0], y2[0], None, u[0])
        update = estimator.update
        start = clock()
        for k in range(1, len(times)):
            update(times[k], y1[k], y2[k], u[k])
        return (clock() - start) / (len(times) - 1)

    def bare(robot, log):
        model, data = robot.model, robot.model.createData()
        _, y1, _, u = log
        velocity = np.zeros(robot.nv)
        aba = pin.aba
        start = clock()
        for k in range(len(y1)):
            aba(model, data, y1[k], velocity, u[k])
        return (clock() - start) / len(y1)

    jobs = {(name, REFERENCE_UNIT): (bare, robots[name]) for name in robots}
    jobs |= {key: (stream, value) for key, value in cases.items()}
    for function, arguments in jobs.values():  # warm-up
        function(*arguments)
    per_call = {key: [] for key in jobs}
    keys = list(jobs)
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        for round_index in range(repeat):
            shift = round_index % len(keys)
            for key in keys[shift:] + keys[:shift]:
                function, arguments = jobs[key]
                per_call[key].append(function(*arguments))
    finally:
        if gc_was_enabled:
            gc.enable()
    results = {}
    for (robot_name, label), values in per_call.items():
        unit = statistics.median(per_call[robot_name, REFERENCE_UNIT])
        median = statistics.median(values)
        results[f"{robot_name}: {label}"] = {
            "robot": robot_name,
            "estimator": label,
            "median_ns": median,
            "ratio_to_aba": median / unit,
            "target_ratio": ESTIMATOR_TARGETS.get((robot_name, label)),
        }
    return results


def print_estimators(results: dict, repeat: int, samples: int) -> list[str]:
    print(f"\nstreaming estimators, µs per update over a {samples}-sample 1 kHz log (quantized "
          f"encoders); median of {repeat} interleaved rounds")  # fmt: skip
    header = f"{'robot: estimator':<38} {'median µs':>10} {'x aba':>7}  target"
    print(header)
    print("-" * len(header))
    missed = []
    for name, row in results.items():
        target, verdict = row["target_ratio"], ""
        if target is not None:
            ok = row["ratio_to_aba"] <= target
            verdict = f"<= {target:g}x {'ok' if ok else 'MISSED'}"
            if not ok:
                missed.append(name)
        print(f"{name:<38} {row['median_ns'] / 1e3:>10.3f} {row['ratio_to_aba']:>7.2f}  {verdict}")
    return missed


def estimate_throughput(rows: int) -> dict:
    """Samples per second of ``flexobs estimate`` on a long PUMA 560 log CSV."""
    import contextlib
    import io as text_io

    from flexobs.cli import main as cli_main
    from flexobs.io.logs import write_log
    from flexobs.model.registry import puma560

    robot = puma560()
    t = 1e-3 * np.arange(rows)
    phase = np.linspace(0.0, 1.0, robot.nv)
    q1 = 0.5 * np.sin(0.5 * t[:, None] + phase)  # a smooth motion of every joint [rad]
    q2 = q1 + 1e-4 * np.cos(0.5 * t[:, None] + phase)
    u = 5.0 * np.cos(0.5 * t[:, None] + phase)
    with tempfile.TemporaryDirectory() as folder:
        log = write_log(Path(folder) / "long.csv", robot.joint_names, t, q1, q2, u)
        size = log.stat().st_size
        out = Path(folder) / "estimates.csv"
        started = time.perf_counter()
        with contextlib.redirect_stdout(text_io.StringIO()):
            code = cli_main(["estimate", "--robot", "puma560", str(log), "--out", str(out)])
        wall = time.perf_counter() - started
    if code != 0:
        raise RuntimeError(f"flexobs estimate failed with exit code {code}")
    return {"rows": rows, "log_bytes": size, "wall_s": wall, "rows_per_s": rows / wall}


def design_times() -> dict:
    """Wall time [s] of design_gains for the PUMA 560 and the Panda, for each discretisation."""
    from flexobs.estimators.design import design_gains
    from flexobs.model.registry import example_robot, puma560
    from flexobs.sensors import Sensors

    robots = {
        "puma560": (puma560(), Sensors.from_toml(ROOT / "urdf" / "puma560.sensors.toml")),
        "panda": (
            example_robot("panda", [1e4] * 4 + [3e3] * 3 + [2e3], [0.5] * 4 + [0.1] * 3 + [0.05]),
            Sensors.quantized(1000.0, gear_ratios=100.0),
        ),
    }
    results = {}
    methods = ("ab2", "exponential")
    for (name, (robot, sensors)), method in itertools.product(robots.items(), methods):
        started = time.perf_counter()
        design = design_gains(robot, sensors, method=method)
        wall = time.perf_counter() - started
        results[f"{name}, {method}"] = {
            "joints": robot.nv,
            "wall_s": wall,
            "rate": design.rate,
            "link_rms_before": None if design.paper is None else design.paper.link_rms.tolist(),
            "link_rms_after": design.designed.link_rms.tolist(),
        }
    return results


# ---------------------------------------------------------------------------------- whole runs
#: Runs one job in a fresh interpreter against whichever flexobs is first on sys.path, and
#: prints {"wall_s": ..., "stats": ...}. Written for both the 0.1 and the current API.
_RUN_SNIPPET = r"""
import json, sys, time
import numpy as np
import flexobs
job = sys.argv[1]
new_api = hasattr(flexobs, "simulation") and hasattr(flexobs.simulation, "integrator")
if job == "example2":
    from flexobs.examples import example2
    started = time.perf_counter()
    result = example2(1)
    wall = time.perf_counter() - started
elif job == "ur5":
    robot = flexobs.models.example_robot("ur5", 2000.0, 0.5)
    reference = flexobs.SigmoidReference([0.0, 0.5, 0.5, 0.0, 0.0, 0.0])
    observer = flexobs.Observer(robot, flexobs.ObserverGains.paper(), reference)
    controller = flexobs.TrackingController(robot, reference)
    x0 = np.zeros(24)
    x_hat0 = np.zeros((4, 6))  # zero in the error coordinates of 0.1
    started = time.perf_counter()
    if new_api:
        x_hat0[:2] += reference.evaluate(0.0)[:2]  # the same estimate, absolute
        result = flexobs.simulate(observer, controller, 5.0, x0, x_hat0)
    else:
        result = flexobs.simulate(robot, observer, controller, 5.0, x0, x_hat0)
    wall = time.perf_counter() - started
elif job == "reproduce":
    import tempfile
    try:
        from flexobs.paper.reproduce import reproduce
    except ImportError:
        from flexobs.reproduce import reproduce
    import io
    with tempfile.TemporaryDirectory() as folder:
        started = time.perf_counter()
        reproduce(folder, jobs=1, log=io.StringIO())
        wall = time.perf_counter() - started
    result = None
final = None if result is None else [result.x[-1].tolist(), result.x_hat[-1].tolist()]
stats = {} if result is None else {k: v for k, v in result.stats.items() if k != "wall_time"}
print(json.dumps({"wall_s": wall, "stats": stats, "final": final}))
"""


def extract_before(commit: str, folder: Path) -> Path:
    """The 0.1 package at ``commit``, extracted into ``folder``; returns the import root."""
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", "--format=tar", commit, "flexobs"],
        check=True,
        capture_output=True,
    ).stdout
    archive_path = folder / "before.tar"
    archive_path.write_bytes(archive)
    with tarfile.open(archive_path) as tar:
        tar.extractall(folder / "before", filter="data")
    return folder / "before"


def run_job(job: str, import_root: Path) -> dict:
    environment = dict(os.environ, PYTHONPATH=str(import_root))
    completed = subprocess.run(
        [sys.executable, "-c", _RUN_SNIPPET, job],
        check=True,
        capture_output=True,
        text=True,
        env=environment,
        cwd=str(import_root),
    )
    return json.loads(completed.stdout.strip().splitlines()[-1])


def time_runs(jobs: dict, before_root: Path, repeat: int) -> dict:
    """Interleaved before/after wall times of each job; ratios of medians."""
    rows = {}
    for label, job in jobs.items():
        before, after = [], []
        last = {}
        for _ in range(repeat):
            last["before"] = run_job(job, before_root)
            before.append(last["before"]["wall_s"])
            last["after"] = run_job(job, ROOT)
            after.append(last["after"]["wall_s"])
        row = {
            "before_s": before,
            "after_s": after,
            "speedup": statistics.median(before) / statistics.median(after),
            "target": RUN_TARGETS.get(label),
            "before_stats": last["before"]["stats"],
            "after_stats": last["after"]["stats"],
        }
        if last["before"]["final"] is not None:
            row["final_state_difference"] = float(
                np.max(np.abs(np.array(last["before"]["final"]) - np.array(last["after"]["final"])))
            )
        rows[label] = row
    return rows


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


def print_runs(rows: dict) -> list[str]:
    header = f"{'run':<24} {'before s':>18} {'after s':>18} {'speed-up':>9}  target"
    print(header)
    print("-" * len(header))
    missed = []
    for label, row in rows.items():
        target = row["target"]
        verdict = ""
        if target is not None:
            ok = row["speedup"] >= target
            verdict = f">= {target:g}x {'ok' if ok else 'MISSED'}"
            if not ok:
                missed.append(label)
        before = ", ".join(f"{v:.2f}" for v in row["before_s"])
        after = ", ".join(f"{v:.2f}" for v in row["after_s"])
        print(f"{label:<24} {before:>18} {after:>18} {row['speedup']:>8.2f}x  {verdict}")
        for when in ("before", "after"):
            stats = row[f"{when}_stats"]
            if stats:
                print(f"    {when}: {json.dumps(stats)}")
        if "final_state_difference" in row:
            print(f"    max |final x, x̂ before - after| = {row['final_state_difference']:.3g}")
    return missed


SWEEP_TARGET_S = 120.0


def sweep_times() -> dict:
    """Observer runs per second of ``flexobs sweep`` (1, 2 workers, Dask) and a 500-run sweep."""
    from dask.distributed import Client, LocalCluster

    from flexobs.sweep import SweepPlan, geometric_radii, run_sweep
    from flexobs.sweep.engine import warm
    from flexobs.sweep.executors import run_dask, run_local

    plan = SweepPlan("puma560", k1=[100.0, 300.0], radii=[0.1, 1.0, 10.0], directions=8)
    description = plan.describe()
    warm(description)
    chunks = plan.chunks(range(plan.size), 4)
    rows = {}

    def timed(label, batches):
        started = time.perf_counter()
        count = sum(len(batch) for batch in batches)
        wall = time.perf_counter() - started
        rows[label] = {"runs": count, "wall_s": wall, "runs_per_s": count / wall}

    timed("1 local worker", run_local(plan, chunks, 1))
    timed("2 local workers", run_local(plan, chunks, 2))
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as cluster, Client(cluster) as client:  # fmt: skip
        client.run(warm, description)
        timed("Dask LocalCluster, 2 workers", run_dask(plan, chunks, client))
    big = SweepPlan("puma560", k1=[30.0, 100.0, 300.0, 1000.0, 3000.0],
                    radii=geometric_radii(0.01, 100.0, 10), directions=10)  # fmt: skip
    with tempfile.TemporaryDirectory() as folder:
        started = time.perf_counter()
        result = run_sweep(big, Path(folder) / "sweep.jsonl", workers=2, certificates=False)
        wall = time.perf_counter() - started
    converged = sum(bool(r["converged"]) for r in result.records.values())
    return {"rates": rows, "sweep_500": {"runs": big.size, "wall_s": wall, "converged": converged}}


def print_sweep(results: dict) -> list[str]:
    rows = results["rates"]
    base = rows["1 local worker"]["runs_per_s"]
    print("\nflexobs sweep, PUMA 560, observer runs of 2 s (48 runs each)")
    print(f"{'executor':<30} {'runs/s':>8} {'ratio to 1 worker':>18}")
    for label, row in rows.items():
        print(f"{label:<30} {row['runs_per_s']:8.2f} {row['runs_per_s'] / base:18.2f}")
    big = results["sweep_500"]
    print(f"500-run PUMA 560 sweep on 2 local workers: {big['wall_s']:.1f} s "
          f"({big['converged']} converged; target < {SWEEP_TARGET_S:g} s)")  # fmt: skip
    return [] if big["wall_s"] < SWEEP_TARGET_S else ["500-run sweep under 2 minutes"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=21, help="rounds (at least 15; default 21)")
    parser.add_argument("--calls", type=int, default=2000, help="calls per round (default 2000)")
    parser.add_argument("--json", type=Path, metavar="FILE", help="also write results as JSON")
    parser.add_argument("--runs", action="store_true", help="also time whole runs before/after")
    parser.add_argument("--run-repeat", type=int, default=3, help="runs of each (default 3)")
    parser.add_argument(
        "--reproduce", action="store_true", help="also time reproduce() before/after, once each"
    )
    parser.add_argument("--before", default=BEFORE_COMMIT, help="commit of the 'before' code")
    parser.add_argument("--strict", action="store_true", help="exit 1 when a target is missed")
    parser.add_argument(
        "--no-estimators", action="store_true", help="skip the streaming-estimator benchmarks"
    )
    parser.add_argument("--sweep", action="store_true", help="also time flexobs sweep")
    parser.add_argument("--sweep-only", action="store_true", help="time flexobs sweep alone")
    parser.add_argument(
        "--log-rows", type=int, default=100_000, help="samples of the long log (default 100000)"
    )
    args = parser.parse_args(argv)
    if args.repeat < 15:
        parser.error(f"--repeat must be at least 15, got {args.repeat}")
    if args.calls < 10:
        parser.error(f"--calls must be at least 10, got {args.calls}")
    if args.run_repeat < 1:
        parser.error(f"--run-repeat must be at least 1, got {args.run_repeat}")

    env = environment()
    print(
        f"python {env['python']}, numpy {env['numpy']}, scipy {env['scipy']}, "
        f"pinocchio {env['pinocchio']}, os.cpu_count() = {env['cpu_count']}, "
        f"{env['machine']} ({env['platform']})"
    )
    if args.sweep_only:
        sweep = sweep_times()
        missed = print_sweep(sweep)
        if args.json:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps({"environment": env, "sweep": sweep}, indent=2))
        return 1 if (missed and args.strict) else 0
    results = measure(args.repeat, args.calls)
    missed = print_table(results, args.repeat)
    report = {
        "environment": env,
        "settings": {
            "repeat": args.repeat,
            "calls": args.calls,
            "robot": "puma560",
            "gains": "example2 case 1",
            "before": args.before,
        },
        "results": results,
    }
    if not args.no_estimators:
        samples = 1000
        estimator_results = measure_estimators(args.repeat, samples)
        missed += print_estimators(estimator_results, args.repeat, samples)
        throughput = estimate_throughput(args.log_rows)
        print(
            f"\nflexobs estimate (observer) on a {throughput['rows']}-sample PUMA 560 log CSV "
            f"({throughput['log_bytes'] / 1e6:.1f} MB): {throughput['wall_s']:.2f} s, "
            f"{throughput['rows_per_s']:,.0f} samples/s"
        )
        report["estimators"] = estimator_results
        report["estimate_throughput"] = throughput
        designs = design_times()
        for name, row in designs.items():
            print(f"design_gains on {name} step ({row['joints']} joints): {row['wall_s']:.2f} s, "
                  f"slowest rate {row['rate']:.3g} 1/s")  # fmt: skip
        report["design"] = designs
    if args.runs or args.reproduce:
        with tempfile.TemporaryDirectory() as folder:
            before_root = extract_before(args.before, Path(folder))
            jobs = {}
            if args.runs:
                jobs |= {"example2 case 1, 10 s": "example2", "ur5, 5 s": "ur5"}
            rows = time_runs(jobs, before_root, args.run_repeat) if jobs else {}
            if args.reproduce:
                rows |= time_runs({"reproduce (6 runs)": "reproduce"}, before_root, 1)
        print(f"\nwhole runs, before = commit {args.before} (0.1), after = this checkout")
        missed += print_runs(rows)
        report["runs"] = rows
    if args.sweep:
        report["sweep"] = sweep_times()
        missed += print_sweep(report["sweep"])
    report["missed_targets"] = missed
    print("\ntargets: " + ("all met" if not missed else f"MISSED: {', '.join(missed)}"))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2))
        print(f"\nwrote {args.json}")
    return 1 if (missed and args.strict) else 0


if __name__ == "__main__":
    sys.exit(main())
