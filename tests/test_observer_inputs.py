"""Bad input to the observer, the gains, the simulator and the result files.

Every check expects a :class:`flexobs.FlexobsError` subclass with a message that names the
argument and what was wrong (``pytest.raises(..., match=...)``).
"""

from __future__ import annotations

import json
import re
import zipfile
from pathlib import Path

import numpy as np
import pytest

import flexobs
from flexobs import (
    ArgumentError,
    ArgumentTypeError,
    FlexobsError,
    GainError,
    Observer,
    ObserverGains,
    ResultFileError,
    ShapeError,
    SigmoidReference,
    SimulationError,
    SimulationResult,
    ZeroController,
    simulate,
)
from flexobs.paper.examples import example1_setup, example2_setup

N = 6  # joints of the PUMA 560
ARRAYS = ("t", "x", "x_hat", "u", "reference", "xi")


# ---------------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def example2():
    """Robot, observer, controller, x0, x̂(0) of Example 2, case 1."""
    return example2_setup(1)


@pytest.fixture(scope="module")
def observer(example2) -> Observer:
    return example2[1]


@pytest.fixture(scope="module")
def inputs():
    """Valid (t, xi, y1, y2, u) for the PUMA."""
    rng = np.random.default_rng(11)
    return 0.7, rng.normal(size=4 * N), rng.normal(size=N), rng.normal(size=N), rng.normal(size=N)


@pytest.fixture(scope="module")
def short_result() -> SimulationResult:
    """A completed 0.2 s run of Example 1, P1 = 10."""
    robot, observer, controller, x0, x_hat0 = example1_setup(10.0)
    return simulate(observer, controller, 0.2, x0, x_hat0, sample_time=0.02)


@pytest.fixture(scope="module")
def diverged():
    """Example 1 stopped by ``divergence_limit=0.5``: the SimulationError and the t_final."""
    robot, observer, controller, x0, x_hat0 = example1_setup(1.0)
    t_final = 10.0
    with pytest.raises(SimulationError) as info:
        simulate(
            observer, controller, t_final, x0, x_hat0,
            divergence_limit=0.5, sample_time=0.001,
        )  # fmt: skip
    return info.value, t_final, observer


# ---------------------------------------------------------------------------------- observer
@pytest.mark.parametrize(
    ("argument", "value", "message"),
    [
        ("xi", np.zeros(4 * N - 1), r"xi has shape \(23,\), expected \(24,\)"),
        ("xi", np.zeros((3, N)), r"xi has shape \(3, 6\), expected \(24,\)"),
        ("xi", np.zeros((N, 4)), r"xi has shape \(6, 4\), expected \(24,\)"),
        ("y1", np.zeros(N - 1), r"y1 has shape \(5,\), expected \(6,\)"),
        ("y1", np.zeros((N, 1)), r"y1 has shape \(6, 1\), expected \(6,\)"),
        ("y2", np.zeros(N + 1), r"y2 has shape \(7,\), expected \(6,\)"),
        ("y2", 0.0, r"y2 has shape \(\), expected \(6,\)"),
        ("u", np.zeros(2 * N), r"u has shape \(12,\), expected \(6,\)"),
        ("u", "torque", r"u must be an array of 6 numbers, got 'torque'"),
    ],
)
def test_derivative_rejects_wrong_shapes(observer, inputs, argument, value, message):
    t, xi, y1, y2, u = inputs
    arguments = {"xi": xi, "y1": y1, "y2": y2, "u": u} | {argument: value}
    expected = ArgumentTypeError if isinstance(value, str) else ShapeError
    with pytest.raises(expected, match=message):
        observer.derivative(t, **arguments)


def test_derivative_accepts_xi_as_four_rows(observer, inputs):
    """(4, n) is a documented form of xi; it must give the same ξ' as the flat (4 n,)."""
    t, xi, y1, y2, u = inputs
    flat = observer.derivative(t, xi, y1, y2, u).copy()
    np.testing.assert_array_equal(observer.derivative(t, xi.reshape(4, N), y1, y2, u), flat)


@pytest.mark.parametrize("argument", ["xi", "y1", "y2", "u"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_derivative_rejects_non_finite_values(observer, inputs, argument, bad):
    t, xi, y1, y2, u = inputs
    arguments = {"xi": xi.copy(), "y1": y1.copy(), "y2": y2.copy(), "u": u.copy()}
    arguments[argument][2] = bad
    with pytest.raises(ArgumentError, match=f"{argument} holds non-finite values"):
        observer.derivative(t, **arguments)


def test_derivative_rejects_out_of_wrong_shape(observer, inputs):
    with pytest.raises(ShapeError, match=r"out has shape \(6,\), expected \(24,\)"):
        observer.derivative(*inputs, out=np.empty(N))


@pytest.mark.parametrize("out", [[0.0] * (4 * N), np.zeros(4 * N, dtype=int)])
def test_derivative_rejects_out_that_is_not_a_float_array(observer, inputs, out):
    with pytest.raises(ShapeError, match="out"):
        observer.derivative(*inputs, out=out)


@pytest.mark.parametrize("t", [np.nan, np.inf, "x"])
def test_derivative_rejects_a_bad_time(observer, inputs, t):
    _, xi, y1, y2, u = inputs
    expected = ArgumentTypeError if isinstance(t, str) else ArgumentError
    with pytest.raises(expected, match="t must be"):
        observer.derivative(t, xi, y1, y2, u)


# ---------------------------------------------------------------------------------- reference
def test_reference_of_wrong_size(example2):
    robot, observer = example2[:2]
    with pytest.raises(ShapeError, match="reference has 5 coordinates, the robot has 6 joints"):
        Observer(robot, observer.gains, SigmoidReference(np.ones(5)))


@pytest.mark.parametrize(
    ("returned", "shape"), [(np.zeros((3, 5)), r"\(3, 5\)"), (np.zeros(N), r"\(6,\)")]
)
def test_reference_callable_of_wrong_shape_fails_at_construction(example2, returned, shape):
    robot, observer = example2[:2]
    with pytest.raises(ShapeError, match=rf"returned shape {shape} at t=0.0, expected \(3, 6\)"):
        Observer(robot, observer.gains, lambda t: returned)


def test_reference_callable_that_goes_wrong_later(example2, inputs):
    """A callable right at t = 0 and wrong at t = 1 is caught when the observer asks at t = 1."""
    robot, observer = example2[:2]
    later = Observer(
        robot, observer.gains, lambda t: np.zeros((3, N)) if t < 0.5 else np.zeros((2, N))
    )
    _, xi, y1, y2, u = inputs
    later.derivative(0.0, xi, y1, y2, u)
    with pytest.raises(ShapeError, match=r"returned shape \(2, 6\) at t=1.0"):
        later.derivative(1.0, xi, y1, y2, u)


def test_reference_callable_returning_nan(example2, inputs):
    robot, observer = example2[:2]
    with pytest.raises(ArgumentError, match="non-finite"):
        Observer(robot, observer.gains, lambda t: np.full((3, N), np.nan))


def test_reference_that_is_not_a_trajectory(example2):
    robot, observer = example2[:2]
    with pytest.raises(ArgumentTypeError, match="reference must be a flexobs Reference or a"):
        Observer(robot, observer.gains, 3.0)


# ---------------------------------------------------------------------------------- gains
@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"H11": -1.0}, r"condition \(22\) violated: Q1 = H11\^T P1 \+ P1 H11 must be positive"),
        # H32 = [[1, 4], [0, 1]] has both eigenvalues 1, yet Q2 = H32ᵀ + H32 is indefinite:
        # (22) is on Q2, not on the eigenvalues of H32
        ({"H32": [[1.0, 4.0], [0.0, 1.0]]}, r"condition \(22\) violated: Q2 = H32\^T P3"),
        ({"H32": [1.0, -30.0, 25.0, 1.0, 1.0, 1.0]}, r"\(22\) violated: Q2 .* eigenvalue is -60"),
        ({"P1": [[1.0, 0.5], [0.0, 1.0]]}, r"P1 must be symmetric, got max \|P1 - P1\^T\| = 0.5"),
        ({"P3": [1.0, 0.0, 1.0]}, "P3 must be positive definite, its smallest eigenvalue is 0"),
        ({"P3": [[1.0, 2.0], [2.0, 1.0]]}, "P3 must be positive definite, .* is -1"),
        ({"P4": -2.0}, "P4 must be positive definite, its smallest eigenvalue is -2"),
        ({"k1": 0.0}, "k1 must be positive and finite, got 0.0"),
        ({"k1": -100.0}, "k1 must be positive and finite, got -100.0"),
        ({"k2": np.inf}, "k2 must be positive and finite, got inf"),
        ({"H31": [[np.nan]]}, "H31 must be a finite scalar, vector or matrix"),
        ({"H11": np.ones((2, 2, 2))}, "H11 must be a finite scalar, vector or matrix"),
    ],
)
def test_gains_violating_the_design_conditions(options, message):
    arguments = {"k1": 100.0, "k2": 10.0} | options
    with pytest.raises(GainError, match=message):
        ObserverGains(**arguments)


@pytest.mark.parametrize("value", [True, "100", None])
def test_a_gain_that_is_no_number_is_a_type_error(value):
    with pytest.raises(ArgumentTypeError, match=f"k2 must be a number, got {value!r}"):
        ObserverGains(k1=100.0, k2=value)


def test_gain_matrices_of_different_sizes():
    with pytest.raises(ShapeError, match=r"gain matrices have different sizes \[2, 3\]"):
        ObserverGains(k1=100.0, k2=10.0, P1=[1.0, 2.0, 3.0], H32=[1.0, 2.0])


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"P1": [1.0, 2.0, 3.0, 4.0, 5.0]}, "P1 has 5 diagonal entries, the robot has 6 joints"),
        ({"H31": np.zeros((5, 5))}, r"H31 has shape \(5, 5\), expected \(6, 6\)"),
        ({"H11": np.eye(7)}, r"H11 has shape \(7, 7\), expected \(6, 6\)"),
    ],
)
def test_gain_matrix_of_wrong_size_for_the_robot(example2, options, message):
    robot = example2[0]
    gains = ObserverGains(k1=100.0, k2=10.0, **options)  # consistent on its own
    with pytest.raises(ShapeError, match=message):
        Observer(robot, gains, SigmoidReference(np.zeros(N)))


def test_gains_valid_on_their_own_can_violate_22_for_the_robot(example2):
    """A 2x2 full H32 fixes n = 2; (22) is checked again at the robot's size."""
    with pytest.raises(ShapeError, match=r"H32 has shape \(2, 2\), expected \(6, 6\)"):
        Observer(
            example2[0], ObserverGains(k1=1.0, k2=1.0, H32=np.eye(2)), SigmoidReference(np.ones(N))
        )


def test_gain_that_is_not_a_number():
    with pytest.raises(GainError, match="P1 must be"):
        ObserverGains(k1=100.0, k2=10.0, P1="a")


def test_gains_accept_numpy_integers():
    assert ObserverGains(k1=np.int64(100), k2=np.int32(10)).k1 == 100


# ---------------------------------------------------------------------------------- simulate
@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"x0": np.zeros(4 * N - 1)}, r"x0 has shape \(23,\), expected \(24,\)"),
        ({"x0": np.zeros((4, N - 1))}, r"x0 has shape \(20,\), expected \(24,\)"),
        ({"x0": np.full(4 * N, np.nan)}, "x0 holds non-finite values"),
        ({"x_hat0": np.zeros((3, N))}, r"x_hat0 has shape \(18,\), expected \(24,\)"),
        ({"x_hat0": np.zeros(4 * N + 1)}, r"x_hat0 has shape \(25,\), expected \(24,\)"),
        ({"t_final": 0.0}, r"t_final must be positive and finite \[s\], got 0.0"),
        ({"t_final": -1.0}, r"t_final must be positive and finite \[s\], got -1.0"),
        ({"t_final": np.inf}, r"t_final must be positive and finite \[s\], got inf"),
        ({"t_final": np.nan}, r"t_final must be positive and finite \[s\], got nan"),
        ({"sample_time": 2.0}, r"sample_time must be in \(0, t_final\]"),
        ({"sample_time": 0.0}, r"sample_time must be in \(0, t_final\]"),
        ({"feedback": "magic"}, "feedback must be one of"),
        ({"controller": ZeroController(5)}, "controller is for 5 joints, the robot has 6"),
    ],
)
def test_simulate_rejects_bad_arguments(example2, change, message):
    robot, observer, controller, x0, x_hat0 = example2
    arguments = {
        "controller": controller, "t_final": 1.0, "x0": x0, "x_hat0": x_hat0,
    } | change  # fmt: skip
    feedback = arguments.pop("feedback", "state")
    sample_time = arguments.pop("sample_time", 0.01)
    # wrong sizes are ShapeErrors, wrong values ArgumentErrors (ShapeError derives from it)
    expected = ShapeError if "shape" in message or "joints" in message else ArgumentError
    with pytest.raises(expected, match=message):
        simulate(observer, feedback=feedback, sample_time=sample_time, **arguments)


def test_simulate_with_an_observer_for_another_robot(example2):
    robot, _, controller, x0, x_hat0 = example2
    other = flexobs.models.example_robot("ur5", 1000.0, 0.5)
    observer = Observer(other, ObserverGains.paper(), SigmoidReference(np.zeros(N)))
    with pytest.raises(
        ArgumentError, match="observer must be an Observer built for the same robot"
    ):
        simulate(robot, observer, controller, 1.0, x0, x_hat0)


def test_simulate_rejects_a_time_that_is_not_a_number(example2):
    robot, observer, controller, x0, x_hat0 = example2
    with pytest.raises(ArgumentTypeError, match="t_final must be a number"):
        simulate(observer, controller, "1", x0, x_hat0)


def test_divergence_raises_with_the_samples_up_to_the_stop(diverged):
    error, t_final, _ = diverged
    assert isinstance(error, FlexobsError) and isinstance(error, RuntimeError)
    message = str(error)
    assert re.search(
        r"simulation of 'elastic_pendulum' stopped at t = [0-9.e-]+ s of 10 s: the state left "
        r"\|s\| < 0.5 at t = [0-9.e-]+ s",
        message,
    ), message
    result = error.result
    assert isinstance(result, SimulationResult)
    assert result.status == "diverged"
    assert result.message in message
    stop = float(re.search(r"at t = ([0-9.e-]+) s$", message).group(1))
    assert 0.0 < stop < t_final
    samples = result.t.size
    assert samples >= 2
    assert result.t[0] == 0.0
    assert np.all(np.diff(result.t) > 0)
    assert result.t[-1] <= stop < t_final
    n = len(result.joint_names)
    assert result.x.shape == result.x_hat.shape == result.xi.shape == (samples, 4, n)
    assert result.u.shape == (samples, n)
    assert result.reference.shape == (samples, 3, n)
    for name in ARRAYS:
        assert np.all(np.isfinite(getattr(result, name))), name
    assert result.stats["rhs_evaluations"] > 0


def test_divergence_samples_are_inside_the_limit(diverged):
    """Every stored sample precedes the event, so its ODE state (q1, q1', q2, q2', ξ) is inside."""
    error, _, observer = diverged
    result = error.result
    state = np.concatenate(
        [result.q1, result.q1_dot, result.q2, result.q2_dot, result.xi.reshape(result.t.size, -1)],
        axis=1,
    )
    assert np.max(np.abs(state)) < 0.5
    # and the stored reference is the observer's
    np.testing.assert_array_equal(result.reference, observer.reference.evaluate_many(result.t))


@pytest.mark.parametrize(("q0", "limit"), [(0.6, 0.5), (0.0, -1.0), (0.0, np.nan)])
def test_divergence_limit_already_exceeded_or_invalid(q0, limit):
    robot, observer, controller, _, x_hat0 = example1_setup(1.0)
    with pytest.raises(FlexobsError, match="divergence_limit|left"):
        simulate(observer, controller, 0.5, [q0, 0.0, q0, 0.0], x_hat0, divergence_limit=limit)


# ---------------------------------------------------------------------------------- result files
def _assert_same_result(loaded: SimulationResult, original: SimulationResult) -> None:
    for name in ARRAYS:
        a, b = getattr(loaded, name), getattr(original, name)
        assert a.dtype == b.dtype and a.shape == b.shape, name
        np.testing.assert_array_equal(a, b, err_msg=name)  # saved losslessly: bit-identical
    for name in ("robot_name", "robot_fingerprint", "joint_names", "status", "message"):
        assert getattr(loaded, name) == getattr(original, name), name
    assert isinstance(loaded.joint_names, tuple)
    assert loaded.settings == original.settings
    assert loaded.stats == original.stats


def test_save_load_round_trip(short_result, tmp_path):
    path = short_result.save(tmp_path / "run")
    assert path == tmp_path / "run.npz"  # the suffix is added
    _assert_same_result(SimulationResult.load(path), short_result)
    _assert_same_result(flexobs.load_result(path), short_result)


def test_save_load_round_trip_of_a_diverged_run(diverged, tmp_path):
    result = diverged[0].result
    loaded = SimulationResult.load(result.save(tmp_path / "sub" / "diverged.npz"))
    _assert_same_result(loaded, result)
    assert loaded.status == "diverged"


def test_to_csv(short_result, tmp_path):
    path = short_result.to_csv(tmp_path / "run.csv")
    lines = path.read_text().splitlines()
    comments = [line for line in lines if line.startswith("#")]
    assert comments[0].startswith("# flexobs simulation result, robot elastic_pendulum")
    assert "status completed" in comments[0]
    assert comments[1].startswith("# units: t [s]")
    settings = json.loads(comments[2].removeprefix("# settings: "))
    assert settings == json.loads(json.dumps(short_result.settings))
    names = comments[3].removeprefix("# ").split(",")
    n = len(short_result.joint_names)
    assert len(names) == 1 + 4 * 3 * n + n + n  # t, (x, x̂, x̃) for 4 blocks, u, qd
    assert names[:4] == ["t", "x1[joint1]", "x1_hat[joint1]", "x1_err[joint1]"]
    table = np.loadtxt(path, delimiter=",", ndmin=2)
    assert table.shape == (short_result.t.size, len(names))
    # savetxt writes 19 significant digits: the round trip is exact
    np.testing.assert_array_equal(table[:, 0], short_result.t)
    np.testing.assert_array_equal(table[:, names.index("x2_err[joint1]")],
                                  short_result.error[:, 1, 0])  # fmt: skip
    np.testing.assert_array_equal(table[:, names.index("u[joint1]")], short_result.u[:, 0])


def test_load_missing_file(tmp_path):
    with pytest.raises(ResultFileError, match="does not exist"):
        SimulationResult.load(tmp_path / "nothing.npz")


def test_load_garbage(tmp_path):
    path = tmp_path / "garbage.npz"
    path.write_bytes(b"this is not a zip archive" * 10)
    with pytest.raises(ResultFileError, match="is not a readable flexobs result"):
        SimulationResult.load(path)


def test_load_truncated_file(short_result, tmp_path):
    path = short_result.save(tmp_path / "run.npz")
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(ResultFileError, match="is not a readable flexobs result"):
        SimulationResult.load(path)


def test_load_foreign_npz(tmp_path):
    path = tmp_path / "foreign.npz"
    np.savez(path, a=np.arange(3))
    with pytest.raises(ResultFileError, match="is not a readable flexobs result.*meta"):
        SimulationResult.load(path)


def _rewrite(source: Path, target: Path, meta_change=None, arrays_change=None) -> Path:
    with np.load(source) as archive:
        meta = json.loads(str(archive["meta"]))
        arrays = {name: archive[name] for name in ARRAYS}
    meta |= meta_change or {}
    arrays |= arrays_change or {}
    np.savez(target, meta=np.array(json.dumps(meta)), **arrays)
    return target


def test_load_npz_of_another_format(short_result, tmp_path):
    path = _rewrite(short_result.save(tmp_path / "run"), tmp_path / "other.npz",
                    meta_change={"format": "someone-else"})  # fmt: skip
    with pytest.raises(ResultFileError, match="is not a flexobs simulation result"):
        SimulationResult.load(path)


def test_load_npz_of_a_future_version(short_result, tmp_path):
    path = _rewrite(short_result.save(tmp_path / "run"), tmp_path / "future.npz",
                    meta_change={"format_version": 3})  # fmt: skip
    with pytest.raises(ResultFileError, match="has format version 3, this flexobs reads "
                       "versions 1, 2"):  # fmt: skip
        SimulationResult.load(path)


def test_load_npz_with_inconsistent_arrays(short_result, tmp_path):
    path = _rewrite(short_result.save(tmp_path / "run"), tmp_path / "cut.npz",
                    arrays_change={"u": short_result.u[:-1]})  # fmt: skip
    with pytest.raises(ResultFileError, match=r"is corrupt: u has shape \(10, 1\)"):
        SimulationResult.load(path)


def _corrupt_member(path: Path, member: str) -> None:
    """Make one member's deflate stream invalid: a first byte 0xFF declares block type 3,
    which deflate reserves, so decompression must fail whatever the data."""
    with zipfile.ZipFile(path) as archive:
        info = archive.getinfo(member)
    assert info.compress_type == zipfile.ZIP_DEFLATED
    data = bytearray(path.read_bytes())
    name_length = int.from_bytes(data[info.header_offset + 26 : info.header_offset + 28], "little")
    extra_length = int.from_bytes(data[info.header_offset + 28 : info.header_offset + 30], "little")
    data[info.header_offset + 30 + name_length + extra_length] = 0xFF
    path.write_bytes(bytes(data))


def test_load_file_with_damaged_compressed_data(short_result, tmp_path):
    path = short_result.save(tmp_path / "run.npz")
    _corrupt_member(path, "x.npy")
    with pytest.raises(ResultFileError, match="is not a readable flexobs result"):
        SimulationResult.load(path)


def test_load_npz_with_incomplete_metadata(short_result, tmp_path):
    source = short_result.save(tmp_path / "run")
    with np.load(source) as archive:
        arrays = {name: archive[name] for name in ARRAYS}
    path = tmp_path / "incomplete.npz"
    meta = {"format": "flexobs-simulation-result", "format_version": 1}
    np.savez(path, meta=np.array(json.dumps(meta)), **arrays)
    with pytest.raises(ResultFileError, match="corrupt|lacks|missing"):
        SimulationResult.load(path)


def test_load_npy_named_npz(tmp_path):
    path = tmp_path / "array.npz"
    with open(path, "wb") as stream:
        np.save(stream, np.zeros(3))
    with pytest.raises(ResultFileError, match="not"):
        SimulationResult.load(path)
