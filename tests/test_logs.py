"""Log CSV and estimate CSV files: exact round trips, chunked reading, atomic writing, and one
clear error (file, line, column) for every defect of a log."""

from __future__ import annotations

import gc
import re
import warnings

import numpy as np
import pytest

from flexobs.errors import ArgumentError, ArgumentTypeError, LogError, ShapeError
from flexobs.io.logs import (
    DegreesWarning,
    EstimateWriter,
    LogReader,
    open_log,
    read_estimates,
    read_log,
    write_log,
)

NAMES = ("shoulder", "elbow", "wrist")
ROWS = 10


def _awkward(rng, shape):
    """Floats whose shortest decimal form is long, over many magnitudes."""
    return rng.normal(size=shape) * 10.0 ** rng.integers(-8, 4, size=shape) / 3.0


@pytest.fixture
def data():
    rng = np.random.default_rng(8)
    t = np.cumsum(rng.uniform(1e-4, 2e-3, ROWS)) + 1.0 / 3.0  # irregular periods
    y1, y2, u, qd = (_awkward(rng, (ROWS, len(NAMES))) for _ in range(4))
    # Positions within a turn, so that no degrees warning interferes.
    return {"t": t, "y1": np.tanh(y1), "y2": np.tanh(y2), "u": u, "qd": np.tanh(qd)}


def _write_text(tmp_path, text, name="log.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _log_lines(tmp_path, data, **options):
    """The lines of a good log (header on line 1, sample k on line k + 2)."""
    path = write_log(tmp_path / "good.csv", NAMES, data["t"], data["y1"], data["y2"], data["u"])
    return path.read_text().splitlines(keepends=True)


def _cell(lines, line, column, value):
    """``lines`` with the cell of 1-based ``line`` in ``column`` replaced by ``value``."""
    header = lines[0].strip().split(",")
    row = lines[line - 1].rstrip("\n").split(",")
    row[header.index(column)] = value
    return lines[: line - 1] + [",".join(row) + "\n"] + lines[line:]


# --------------------------------------------------------------------------------------------
# Round trips


@pytest.mark.parametrize("with_reference", [False, True])
def test_write_read_round_trip_is_exact(tmp_path, data, with_reference):
    qd = data["qd"] if with_reference else None
    path = write_log(
        tmp_path / "log.csv",
        NAMES,
        data["t"],
        data["y1"],
        data["y2"],
        data["u"],
        qd,
        comment="recorded by a test\nsecond line",
    )
    log = read_log(path, NAMES)
    # Exact: repr writes the shortest text that reads back to the same double.
    np.testing.assert_array_equal(log.t, data["t"])
    np.testing.assert_array_equal(log.y1, data["y1"])
    np.testing.assert_array_equal(log.y2, data["y2"])
    np.testing.assert_array_equal(log.u, data["u"])
    if with_reference:
        np.testing.assert_array_equal(log.qd, data["qd"])
    else:
        assert log.qd is None
    assert log.first == 4  # two comment lines, the header, then the first sample
    assert path.read_text().startswith("# recorded by a test\n# second line\nt,")


def test_columns_in_any_order_map_by_name(tmp_path, data):
    path = write_log(tmp_path / "log.csv", NAMES, data["t"], data["y1"], data["y2"], data["u"])
    table = [line.split(",") for line in path.read_text().splitlines()]
    order = np.random.default_rng(3).permutation(len(table[0]))
    table = [[row[k] for k in order] for row in table]
    # An extra column that is no joint column is ignored.
    table = [row + [name] for row, name in zip(table, ["note"] + ["x"] * ROWS, strict=True)]
    shuffled = _write_text(tmp_path, "\n".join(",".join(row) for row in table) + "\n", "s.csv")
    log = read_log(shuffled, NAMES)
    np.testing.assert_array_equal(log.t, data["t"])
    np.testing.assert_array_equal(log.y1, data["y1"])
    np.testing.assert_array_equal(log.y2, data["y2"])
    np.testing.assert_array_equal(log.u, data["u"])


def test_robot_order_decides_the_array_columns(tmp_path, data):
    path = write_log(tmp_path / "log.csv", NAMES, data["t"], data["y1"], data["y2"], data["u"])
    reversed_names = NAMES[::-1]
    log = read_log(path, reversed_names)
    np.testing.assert_array_equal(log.y1, data["y1"][:, ::-1])
    np.testing.assert_array_equal(log.u, data["u"][:, ::-1])


def test_chunked_reading_equals_whole_reading(tmp_path, data):
    path = write_log(
        tmp_path / "log.csv", NAMES, data["t"], data["y1"], data["y2"], data["u"], data["qd"]
    )
    whole = read_log(path, NAMES)
    with open_log(path, NAMES, chunk_size=3) as reader:
        assert isinstance(reader, LogReader)
        assert reader.format == "csv"
        assert reader.has_reference
        assert reader.joint_names == NAMES
        assert reader.progress_total == path.stat().st_size
        chunks, progress = [], []
        for chunk in reader:
            chunks.append(chunk)
            progress.append(reader.progress_done)
        again = [len(chunk) for chunk in reader]  # a second pass starts from the beginning
    assert [len(chunk) for chunk in chunks] == [3, 3, 3, 1] == again
    assert [chunk.first for chunk in chunks] == [2, 5, 8, 11]  # header on line 1
    assert progress == sorted(progress) and progress[-1] == path.stat().st_size
    assert progress[0] < path.stat().st_size / 2  # the first chunk came before the file's end
    for field in ("t", "y1", "y2", "u", "qd"):
        joined = np.concatenate([getattr(chunk, field) for chunk in chunks])
        np.testing.assert_array_equal(joined, getattr(whole, field))


def test_blank_lines_and_windows_line_ends_are_read(tmp_path, data):
    lines = _log_lines(tmp_path, data)
    text = "# comment\n\n" + "".join(line.replace("\n", "\r\n") for line in lines) + "\n\n"
    log = read_log(_write_text(tmp_path, "\ufeff" + text), NAMES)
    np.testing.assert_array_equal(log.y2, data["y2"])
    assert log.first == 4


def test_estimate_writer_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(5)
    t = np.cumsum(rng.uniform(1e-4, 1e-3, 7))
    x = _awkward(rng, (7, 4, len(NAMES)))
    path = tmp_path / "est.csv"
    with EstimateWriter(path, NAMES) as out:
        out.write(t[:5], x[:5])
        out.write(t[5], x[5])  # one sample: t a number, x (4, n)
        out.write(t[6:], x[6:])
        assert not path.exists()  # only a temporary file until the block ends
    assert out.rows == 7
    t_read, x_read = read_estimates(path, NAMES)
    np.testing.assert_array_equal(t_read, t)  # exact: repr round trip
    np.testing.assert_array_equal(x_read, x)
    # The documented column order: t, then q1, dq1, q2, dq2 for each joint in turn.
    lines = path.read_text().splitlines()
    assert lines[0] == "t," + ",".join(
        f"{p}_{j}" for j in NAMES for p in ("q1", "dq1", "q2", "dq2")
    )
    assert float(lines[1].split(",")[1 + 4 * 1 + 1]) == x[0, 1, 1]  # dq1_elbow


def test_estimate_writer_rejects_bad_rows_without_writing(tmp_path):
    with EstimateWriter(tmp_path / "est.csv", NAMES) as out:
        out.write([0.0, 1.0], np.zeros((2, 4, 3)))
        with pytest.raises(ArgumentError, match=r"t\[0\] = 1.0 is not after the last time"):
            out.write([1.0], np.zeros((1, 4, 3)))
        with pytest.raises(ShapeError, match=r"x has shape \(1, 3, 4\), expected \(1, 4, 3\)"):
            out.write([2.0], np.zeros((1, 3, 4)))
        with pytest.raises(ArgumentError, match="x holds a non-finite value"):
            out.write([2.0], np.full((1, 4, 3), np.nan))
    t, x = read_estimates(tmp_path / "est.csv", NAMES)
    np.testing.assert_array_equal(t, [0.0, 1.0])


# --------------------------------------------------------------------------------------------
# Atomic writing


def test_exception_inside_estimate_writer_leaves_nothing(tmp_path):
    path = tmp_path / "est.csv"
    with pytest.raises(RuntimeError, match="stop"):
        with EstimateWriter(path, NAMES) as out:
            out.write([0.0], np.zeros((1, 4, 3)))
            raise RuntimeError("stop")
    assert list(tmp_path.iterdir()) == []  # neither the file nor its temporary file


def test_abandoned_estimate_writer_leaves_nothing(tmp_path):
    out = EstimateWriter(tmp_path / "est.csv", NAMES)
    out.write([0.0], np.zeros((1, 4, 3)))
    assert len(list(tmp_path.iterdir())) == 1  # the temporary file
    del out
    gc.collect()
    assert list(tmp_path.iterdir()) == []


def test_exception_keeps_the_previous_file(tmp_path):
    path = tmp_path / "est.csv"
    path.write_text("previous\n")
    with pytest.raises(RuntimeError):
        with EstimateWriter(path, NAMES) as out:
            out.write([0.0], np.zeros((1, 4, 3)))
            raise RuntimeError
    assert path.read_text() == "previous\n"
    assert list(tmp_path.iterdir()) == [path]


def test_write_log_replaces_only_when_complete(tmp_path, data):
    path = tmp_path / "log.csv"
    path.write_text("previous\n")
    bad_u = data["u"].copy()
    bad_u[4, 1] = np.inf
    with pytest.raises(ArgumentError, match=r"u holds a non-finite value at index \(4, 1\)"):
        write_log(path, NAMES, data["t"], data["y1"], data["y2"], bad_u)
    assert path.read_text() == "previous\n"
    write_log(path, NAMES, data["t"], data["y1"], data["y2"], data["u"])
    np.testing.assert_array_equal(read_log(path, NAMES).u, data["u"])
    assert list(tmp_path.iterdir()) == [path]


def test_unwritable_target_is_a_log_error(tmp_path):
    target = tmp_path / "missing-folder" / "est.csv"
    with pytest.raises(LogError, match=re.escape(f"{target}: cannot write there")):
        EstimateWriter(target, NAMES)


@pytest.mark.parametrize(
    ("change", "error", "message"),
    [
        ({"t": [0.0, 0.0]}, ArgumentError, r"t\[1\] = 0.0 is not after t\[0\] = 0.0"),
        ({"y1": np.zeros((2, 2))}, ShapeError, r"y1 has shape \(2, 2\), expected \(2, 3\)"),
        ({"u": "a lot"}, ArgumentTypeError, "u must be an array of numbers"),
        ({"names": ["a", "a", "b"]}, ArgumentError, r"joint_names repeats \['a'\]"),
        ({"names": ["a,b", "c", "d"]}, ArgumentError, "cannot head a CSV column"),
    ],
)
def test_write_log_checks_its_arguments(tmp_path, change, error, message):
    arguments = {"names": NAMES, "t": [0.0, 1.0], "y1": np.zeros((2, 3))}
    arguments |= {"y2": np.zeros((2, 3)), "u": np.zeros((2, 3))}
    arguments |= change
    with pytest.raises(error, match=message):
        write_log(tmp_path / "log.csv", arguments.pop("names"), **arguments)
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------------------------
# Bad logs: one line naming the file, the line and the column


def _expect(path, message, **options):
    with pytest.raises(LogError, match=re.escape(f"{path}") + message) as caught:
        read_log(path, NAMES, **options)
    assert "\n" not in str(caught.value)


def test_missing_file(tmp_path):
    _expect(tmp_path / "absent.csv", ": no such file")


def test_empty_file(tmp_path):
    _expect(_write_text(tmp_path, ""), ": empty file")


def test_no_header_only_comments(tmp_path):
    _expect(_write_text(tmp_path, "# just a comment\n\n"), ": no header line")


def test_no_samples_after_header(tmp_path, data):
    lines = _log_lines(tmp_path, data)
    _expect(_write_text(tmp_path, lines[0]), r": no samples after the header \(line 1\)")


def test_folder_that_is_no_bag(tmp_path):
    _expect(tmp_path, ": a folder without metadata.yaml")


def test_header_without_t(tmp_path, data):
    lines = _log_lines(tmp_path, data)
    lines[0] = lines[0].replace("t,", "time,", 1)
    _expect(
        _write_text(tmp_path, "".join(lines)),
        r", line 1 \(header\): no column t \(sample time \[s\]\); expected t and q1_J, q2_J, "
        r"u_J \(optional: qd_J\) for each joint J of shoulder, elbow, wrist",
    )


def test_missing_joint_columns_are_listed(tmp_path, data):
    lines = _log_lines(tmp_path, data)
    header = lines[0].strip().split(",")
    keep = [k for k, name in enumerate(header) if name not in ("q2_elbow", "u_wrist")]
    text = "".join(",".join(line.strip().split(",")[k] for k in keep) + "\n" for line in lines)
    _expect(
        _write_text(tmp_path, text),
        r", line 1 \(header\): missing columns q2_elbow, u_wrist; expected t and q1_J, q2_J, u_J"
        r" \(optional: qd_J\) for each joint J of shoulder, elbow, wrist",
    )


def test_log_of_another_robot_lists_the_expected_joints(tmp_path, data):
    lines = _log_lines(tmp_path, data)
    lines[0] = lines[0].replace("q1_wrist", "q1_foo")
    _expect(
        _write_text(tmp_path, "".join(lines)),
        r", line 1 \(header\): column q1_foo names no joint of the robot; expected joint names: "
        r"shoulder, elbow, wrist",
    )


def test_repeated_column(tmp_path, data):
    lines = _log_lines(tmp_path, data)
    lines[0] = lines[0].replace("u_wrist", "u_elbow")
    _expect(_write_text(tmp_path, "".join(lines)), r", line 1 \(header\): repeated columns u_elbow")


def test_reference_for_some_joints_only(tmp_path, data):
    lines = _log_lines(tmp_path, data)
    lines = [lines[0].strip() + ",qd_shoulder\n"] + [line.strip() + ",0.5\n" for line in lines[1:]]
    _expect(
        _write_text(tmp_path, "".join(lines)),
        r", line 1 \(header\): qd columns for shoulder but not for elbow, wrist; give qd_J for "
        r"every joint or for none",
    )


def test_non_numeric_value(tmp_path, data):
    lines = _cell(_log_lines(tmp_path, data), 5, "q2_elbow", "0.5rad")
    _expect(_write_text(tmp_path, "".join(lines)), r", line 5, column q2_elbow: '0.5rad' is not")


def test_missing_value(tmp_path, data):
    lines = _cell(_log_lines(tmp_path, data), 7, "u_shoulder", " ")
    _expect(_write_text(tmp_path, "".join(lines)), r", line 7, column u_shoulder: missing value")


def test_short_row_in_the_middle(tmp_path, data):
    lines = _log_lines(tmp_path, data)
    lines[4] = ",".join(lines[4].split(",")[:6]) + "\n"
    _expect(
        _write_text(tmp_path, "".join(lines)),
        r", line 5: 6 values for 10 columns; column q2_wrist and after are missing",
    )


def test_log_cut_in_the_middle_of_its_last_line(tmp_path, data):
    lines = _log_lines(tmp_path, data)
    text = "".join(lines)
    # The last line loses its end: 4 values, the fourth cut to its first digits.
    text = "".join(lines[:-1]) + ",".join(lines[-1].split(",")[:4])[:-3]
    _expect(
        _write_text(tmp_path, text),
        r", line 11: 4 of 10 values, the log is cut short in the middle of its last line; column "
        r"q2_shoulder and after are missing",
        chunk_size=3,
    )


@pytest.mark.parametrize("reading", ["nan", "inf", "-inf", "NaN"])
def test_non_finite_reading(tmp_path, data, reading):
    lines = _cell(_log_lines(tmp_path, data), 6, "q1_wrist", reading)
    _expect(
        _write_text(tmp_path, "".join(lines)),
        rf", line 6, column q1_wrist: {re.escape(reading)} is not a finite reading",
    )


def test_time_going_back(tmp_path, data):
    lines = _cell(_log_lines(tmp_path, data), 7, "t", "0.25")
    t5 = repr(float(data["t"][4]))
    _expect(
        _write_text(tmp_path, "".join(lines)),
        rf", line 7, column t: t = 0.25 \[s\] is before t = {t5} of line 6; times must increase",
    )


@pytest.mark.parametrize("chunk_size", [3, 4096])
def test_repeated_time_names_both_lines(tmp_path, data, chunk_size):
    # Lines 4 and 5 are the last of the first chunk of 3 and the first of the second.
    t3 = repr(float(data["t"][2]))
    lines = _cell(_log_lines(tmp_path, data), 5, "t", t3)
    _expect(
        _write_text(tmp_path, "".join(lines)),
        rf", line 5, column t: t = {t3} \[s\] repeats t = {t3} of line 4",
        chunk_size=chunk_size,
    )


def test_header_errors_come_at_open_row_errors_while_reading(tmp_path, data):
    lines = _cell(_log_lines(tmp_path, data), 9, "u_elbow", "x")
    path = _write_text(tmp_path, "".join(lines))
    with open_log(path, NAMES, chunk_size=3) as reader:
        chunks = iter(reader)
        assert len(next(chunks)) == 3 and len(next(chunks)) == 3  # lines 2-7 are good
        with pytest.raises(LogError, match=r"line 9, column u_elbow: 'x' is not a number"):
            next(chunks)


@pytest.mark.parametrize(
    ("options", "error", "message"),
    [
        ({"chunk_size": 0}, ArgumentError, "chunk_size is 0, expected at least 1"),
        ({"chunk_size": 2.5}, ArgumentTypeError, "chunk_size must be an integer"),
        ({"joint_types": ["revolute"]}, ArgumentError, "joint_types is .* expected 3 entries"),
    ],
)
def test_reader_options_are_checked(tmp_path, data, options, error, message):
    path = write_log(tmp_path / "log.csv", NAMES, data["t"], data["y1"], data["y2"], data["u"])
    with pytest.raises(error, match=message):
        open_log(path, NAMES, **options)


# --------------------------------------------------------------------------------------------
# Degrees


def _read_warnings(path, **options):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        read_log(path, NAMES, **options)
    return [str(w.message) for w in caught if issubclass(w.category, DegreesWarning)]


def test_degrees_warn_once_per_column(tmp_path, data):
    y1 = data["y1"].copy()
    y2 = data["y2"].copy()
    y1[:, 1] = np.linspace(0.0, 90.0, ROWS)  # elbow link in degrees
    y2[:, 1] = np.linspace(0.0, 91.0, ROWS)
    path = write_log(tmp_path / "log.csv", NAMES, data["t"], y1, y2, data["u"])
    messages = _read_warnings(path, chunk_size=3)  # 90 appears in several chunks
    assert len(messages) == 2
    assert "column q1_elbow reaches 20, more than two turns" in messages[0]  # first chunk's peak
    assert "column q2_elbow reaches 20.2222" in messages[1]
    assert all(m.startswith(str(path)) and "looks like degrees" in m for m in messages)


def test_no_degrees_warning_for_radians_prismatic_joints_or_huge_values(tmp_path, data):
    y1 = data["y1"].copy()
    y1[:, 0] = np.linspace(-12.5, 12.5, ROWS)  # two turns in radians: plausible
    y1[:, 2] = np.linspace(0.0, 30.0, ROWS)  # 30 m on a prismatic joint
    y2 = data["y2"].copy()
    y2[:, 1] = np.linspace(0.0, 5000.0, ROWS)  # no angle in degrees either
    path = write_log(tmp_path / "log.csv", NAMES, data["t"], y1, y2, data["u"])
    types = ("revolute", "revolute", "prismatic")
    assert _read_warnings(path, joint_types=types) == []
    # The same log read as all-revolute does warn on the 30.
    assert len(_read_warnings(path)) == 1


def test_estimates_file_errors_name_line_and_column(tmp_path):
    path = tmp_path / "est.csv"
    with EstimateWriter(path, NAMES) as out:
        out.write([0.0, 1.0, 2.0], np.zeros((3, 4, 3)))
    lines = path.read_text().splitlines(keepends=True)
    bad = _write_text(tmp_path, "".join(_cell(lines, 3, "dq2_wrist", "nan")), "bad.csv")
    with pytest.raises(LogError, match=r"bad.csv, line 3, column dq2_wrist: nan is not a finite"):
        read_estimates(bad, NAMES)
    with pytest.raises(LogError, match=r"column q1_wrist names no joint of the robot"):
        read_estimates(path, ("shoulder", "elbow", "knee"))
    with pytest.raises(LogError, match=r"missing columns q1_knee, dq1_knee, q2_knee, dq2_knee"):
        read_estimates(path, NAMES + ("knee",))
