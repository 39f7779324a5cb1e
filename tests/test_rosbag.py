"""ROS 2 bag logs: a bag in either storage reads as the equivalent CSV; joints are found by name;
the two topics are aligned by stamp; defects name the topic, the message and the joint."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
from rosbags.rosbag2 import Writer
from rosbags.typesys import Stores, get_typestore

from flexobs.errors import ArgumentError, LogError
from flexobs.io.logs import DegreesWarning, open_log, read_log, write_log
from flexobs.io.rosbag import write_bag

NAMES = ("shoulder", "elbow", "wrist")
LINK = "/link/joint_states"
MOTOR = "/motor/joint_states"
MS = 1_000_000  # [ns]
TYPES = get_typestore(Stores.ROS2_HUMBLE)
JOINT_STATE = "sensor_msgs/msg/JointState"


def _seconds(stamp_ns):
    """A stamp [ns] as the reader converts it: sec + nanosec * 1e-9."""
    return np.array([s // 10**9 + (s % 10**9) * 1e-9 for s in np.asarray(stamp_ns).tolist()])


@pytest.fixture
def data():
    rng = np.random.default_rng(21)
    stamps = 3 * 10**9 + np.cumsum(rng.integers(MS // 2, 2 * MS, 10))  # irregular, from 3 s
    return {
        "t": _seconds(stamps),
        "y1": rng.uniform(-3.0, 3.0, (10, 3)),
        "y2": rng.uniform(-3.0, 3.0, (10, 3)),
        "u": rng.normal(0.0, 40.0, (10, 3)),
    }


def _message(stamp_ns, names, position, effort=()):
    time = TYPES.types["builtin_interfaces/msg/Time"](
        sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9
    )
    header = TYPES.types["std_msgs/msg/Header"](stamp=time, frame_id="")
    message = TYPES.types[JOINT_STATE](
        header,
        list(names),
        np.asarray(position, dtype=float),
        np.zeros(0),
        np.asarray(effort, dtype=float),
    )
    return TYPES.serialize_cdr(message, JOINT_STATE)


def _write_messages(path, messages, msgtypes=None):
    """A bag of ``messages``: (topic, recorded at [ns], serialised message) in any order."""
    msgtypes = msgtypes or {}
    with Writer(path, version=9) as writer:
        connections = {}
        for topic, _, _ in messages:
            if topic not in connections:
                msgtype = msgtypes.get(topic, JOINT_STATE)
                connections[topic] = writer.add_connection(topic, msgtype, typestore=TYPES)
        for topic, recorded, raw in sorted(messages, key=lambda m: m[1]):
            writer.write(connections[topic], recorded, raw)
    return path


def _regular_messages(data, *, motor_names=NAMES, link_names=NAMES):
    stamps = [round(t * 1e9) for t in data["t"]]
    messages = []
    for k, stamp in enumerate(stamps):
        messages.append((LINK, stamp, _message(stamp, link_names, data["y1"][k])))
        messages.append((MOTOR, stamp, _message(stamp, motor_names, data["y2"][k], data["u"][k])))
    return messages


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_bag_reads_as_the_equivalent_csv(tmp_path, data, storage):
    bag = write_bag(tmp_path / "bag", NAMES, data["t"], data["y1"], data["y2"], data["u"],
                    storage=storage)  # fmt: skip
    csv = write_log(tmp_path / "log.csv", NAMES, data["t"], data["y1"], data["y2"], data["u"])
    from_csv = read_log(csv, NAMES)
    storage_file = next(bag.glob("*.db3" if storage == "sqlite3" else "*.mcap"))
    for source in (bag, storage_file):  # the bag's folder or its storage file alone
        from_bag = read_log(source, NAMES)
        for field in ("t", "y1", "y2", "u"):
            # Exact: the stamps are whole nanoseconds and positions travel as doubles.
            np.testing.assert_array_equal(getattr(from_bag, field), getattr(from_csv, field))
        assert from_bag.qd is None
        assert from_bag.first == 0
    with open_log(bag, NAMES, chunk_size=3) as reader:
        assert reader.format == "rosbag2"
        assert not reader.has_reference
        assert reader.topics == [LINK, MOTOR]
        assert reader.progress_total == 20
        chunks = list(reader)
        assert reader.progress_done == 20 and reader.dropped == 0
    assert [len(c) for c in chunks] == [3, 3, 3, 1]
    assert [c.first for c in chunks] == [0, 3, 6, 9]
    np.testing.assert_array_equal(np.concatenate([c.u for c in chunks]), from_csv.u)


def test_joints_are_found_by_name_in_any_order(tmp_path, data):
    rng = np.random.default_rng(4)
    stamps = [round(t * 1e9) for t in data["t"]]
    messages = []
    for k, stamp in enumerate(stamps):
        # Each message its own order, with a joint the robot does not have.
        for topic in (LINK, MOTOR):
            order = rng.permutation(4)
            names = np.array(NAMES + ("gripper",))[order]
            position = np.append(data["y1" if topic == LINK else "y2"][k], 0.04)[order]
            effort = np.append(data["u"][k], -1.0)[order] if topic == MOTOR else ()
            messages.append((topic, stamp, _message(stamp, names, position, effort)))
    log = read_log(_write_messages(tmp_path / "bag", messages), NAMES)
    np.testing.assert_array_equal(log.y1, data["y1"])
    np.testing.assert_array_equal(log.y2, data["y2"])
    np.testing.assert_array_equal(log.u, data["u"])


def test_motor_topic_at_another_rate_is_aligned_by_stamp(tmp_path, data):
    link_stamps = [10 * MS + k * MS for k in range(10)]  # 10, 11, ..., 19 ms
    motor_stamps = [11 * MS, 12 * MS + MS // 2, 14 * MS, 17 * MS]
    # Motor messages are recorded 2.2 ms after their stamp: the link message of 14 ms must
    # wait for the motor message of 14 ms rather than take the one of 12.5 ms.
    lag = 2 * MS + MS // 5
    messages = [(LINK, s, _message(s, NAMES, data["y1"][k])) for k, s in enumerate(link_stamps)]
    messages += [
        (MOTOR, s + lag, _message(s, NAMES, data["y2"][k], data["u"][k]))
        for k, s in enumerate(motor_stamps)
    ]
    path = _write_messages(tmp_path / "bag", messages)
    # The rule, by hand: the motor message of the same stamp, else the latest before; none
    # for the link message of 10 ms, which comes before the first motor message.
    paired = [None, 0, 0, 1, 2, 2, 2, 3, 3, 3]
    with open_log(path, NAMES, chunk_size=4) as reader:
        chunks = list(reader)
        assert reader.dropped == 1
    assert [c.first for c in chunks] == [1, 5, 9]  # link message indices
    log_t = np.concatenate([c.t for c in chunks])
    np.testing.assert_array_equal(log_t, _seconds(link_stamps[1:]))
    np.testing.assert_array_equal(np.concatenate([c.y1 for c in chunks]), data["y1"][1:10])
    motor = [k for k in paired if k is not None]
    np.testing.assert_array_equal(np.concatenate([c.y2 for c in chunks]), data["y2"][motor])
    np.testing.assert_array_equal(np.concatenate([c.u for c in chunks]), data["u"][motor])


def test_motor_topic_that_ends_early_is_held_within_bounded_memory(tmp_path, data, monkeypatch):
    import flexobs.io.rosbag as rosbag

    # Link messages wait for a motor message of their stamp at most this many messages.
    monkeypatch.setattr(rosbag, "_MAX_PENDING", 2)
    link_stamps = [10 * MS + k * MS for k in range(10)]
    motor_stamps = [10 * MS, 11 * MS, 12 * MS]  # the motor topic stops at 12 ms
    messages = [(LINK, s, _message(s, NAMES, data["y1"][k])) for k, s in enumerate(link_stamps)]
    messages += [
        (MOTOR, s, _message(s, NAMES, data["y2"][k], data["u"][k]))
        for k, s in enumerate(motor_stamps)
    ]
    log = read_log(_write_messages(tmp_path / "bag", messages), NAMES, chunk_size=3)
    paired = [0, 1, 2, 2, 2, 2, 2, 2, 2, 2]  # the last motor message held
    np.testing.assert_array_equal(log.y2, data["y2"][paired])
    np.testing.assert_array_equal(log.u, data["u"][paired])
    np.testing.assert_array_equal(log.t, _seconds(link_stamps))


def test_custom_topic_names(tmp_path, data):
    bag = write_bag(tmp_path / "bag", NAMES, data["t"], data["y1"], data["y2"], data["u"],
                    link_topic="/arm/q", motor_topic="/arm/theta")  # fmt: skip
    log = read_log(bag, NAMES, link_topic="/arm/q", motor_topic="/arm/theta")
    np.testing.assert_array_equal(log.y2, data["y2"])


def _expect(path, message, **options):
    with pytest.raises(LogError, match=re.escape(f"{path}") + message) as caught:
        read_log(path, NAMES, **options)
    assert "\n" not in str(caught.value)


def test_missing_topic_lists_the_bags_topics(tmp_path, data):
    messages = [m for m in _regular_messages(data) if m[0] == LINK]
    messages.append(("/other", 0, _message(0, NAMES, np.zeros(3))))
    path = _write_messages(tmp_path / "bag", messages)
    _expect(
        path,
        ": no motor topic '/motor/joint_states' in the bag; its topics: /link/joint_states, /other",
    )
    _expect(path, ": no link topic '/q' in the bag; its topics: ", link_topic="/q")


def test_topic_of_another_type(tmp_path, data):
    messages = _regular_messages(data)
    messages.append(("/motor/joint_states2", 0, TYPES.serialize_cdr(
        TYPES.types["std_msgs/msg/Float64"](data=1.0), "std_msgs/msg/Float64")))  # fmt: skip
    path = _write_messages(
        tmp_path / "bag", messages, {"/motor/joint_states2": "std_msgs/msg/Float64"}
    )
    _expect(
        path,
        ": topic /motor/joint_states2 carries std_msgs/msg/Float64, expected "
        "sensor_msgs/msg/JointState",
        motor_topic="/motor/joint_states2",
    )


def test_message_missing_a_joint(tmp_path, data):
    messages = _regular_messages(data)
    stamp = round(data["t"][4] * 1e9)
    messages[9] = (MOTOR, stamp, _message(stamp, ("wrist", "shoulder"), [1.0, 2.0], [3.0, 4.0]))
    _expect(
        _write_messages(tmp_path / "bag", messages),
        ": message 4 on /motor/joint_states has no joint elbow \\(it has wrist, shoulder\\)",
    )


def test_motor_message_without_efforts(tmp_path, data):
    messages = _regular_messages(data)
    stamp = round(data["t"][2] * 1e9)
    messages[5] = (MOTOR, stamp, _message(stamp, NAMES, data["y2"][2]))
    _expect(
        _write_messages(tmp_path / "bag", messages),
        ": message 2 on /motor/joint_states has 3 joint names but 0 effort values",
    )


def test_non_finite_reading(tmp_path, data):
    data["y1"][6, 2] = np.nan
    messages = _regular_messages(data)
    _expect(
        _write_messages(tmp_path / "bag", messages),
        ": message 6 on /link/joint_states, position of joint wrist: nan is not a finite reading",
        chunk_size=2,
    )


def test_repeated_stamp_names_both_messages(tmp_path, data):
    data["t"][5] = data["t"][4]
    messages = _regular_messages(data)
    t4 = repr(round(data["t"][4] * 1e9) * 1e-9)
    _expect(
        _write_messages(tmp_path / "bag", messages),
        rf": message 5 on /link/joint_states, header.stamp: {re.escape(t4)} s repeats that of "
        r"message 4; stamps must increase strictly",
    )


def test_no_motor_message_before_the_end(tmp_path, data):
    link = [m for m in _regular_messages(data) if m[0] == LINK]
    late = round(data["t"][-1] * 1e9) + MS
    messages = link + [(MOTOR, late, _message(late, NAMES, np.zeros(3), np.zeros(3)))]
    _expect(
        _write_messages(tmp_path / "bag", messages),
        ": no samples: 10 messages on /link/joint_states, 10 of them before the first motor "
        "message, 1 on /motor/joint_states",
    )


def test_degrees_in_a_bag_warn_once(tmp_path, data):
    data["y2"][:, 0] = np.linspace(0.0, 180.0, 10)
    bag = write_bag(tmp_path / "bag", NAMES, data["t"], data["y1"], data["y2"], data["u"])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        read_log(bag, NAMES, chunk_size=3)
    messages = [str(w.message) for w in caught if issubclass(w.category, DegreesWarning)]
    assert len(messages) == 1
    assert "motor position of joint shoulder on /motor/joint_states reaches 40" in messages[0]


def test_write_bag_refuses_an_existing_path(tmp_path, data):
    (tmp_path / "bag").mkdir()
    with pytest.raises(LogError, match=re.escape(f"{tmp_path / 'bag'}: exists already")):
        write_bag(tmp_path / "bag", NAMES, data["t"], data["y1"], data["y2"], data["u"])


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"storage": "rosbag1"}, r"storage is 'rosbag1', expected one of \['mcap', 'sqlite3'\]"),
        ({"link_topic": "q"}, "link_topic is 'q', expected a topic name"),
        ({"motor_topic": LINK}, "link_topic and motor_topic are both '/link/joint_states'"),
    ],
)
def test_write_bag_checks_its_options(tmp_path, data, options, message):
    with pytest.raises(ArgumentError, match=message):
        write_bag(tmp_path / "bag", NAMES, data["t"], data["y1"], data["y2"], data["u"], **options)
    assert not (tmp_path / "bag").exists()


def test_unreadable_bag(tmp_path):
    path = tmp_path / "broken.mcap"
    path.write_bytes(b"not a bag")
    with pytest.raises(LogError, match=re.escape(f"{path}: not a readable ROS 2 bag")):
        read_log(path, NAMES)


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_bag_cut_short(tmp_path, data, storage):
    bag = write_bag(tmp_path / "bag", NAMES, data["t"], data["y1"], data["y2"], data["u"],
                    storage=storage)  # fmt: skip
    storage_file = next(p for p in bag.iterdir() if p.suffix != ".yaml")
    with open(storage_file, "r+b") as file:
        file.truncate(storage_file.stat().st_size // 2)
    with pytest.raises(LogError, match=re.escape(f"{bag}: ")) as caught:
        read_log(bag, NAMES)
    assert "\n" not in str(caught.value)


def test_damaged_metadata_is_one_line(tmp_path):
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "metadata.yaml").write_text("rosbag2_bagfile_information: [\n")
    with pytest.raises(
        LogError, match=re.escape(f"{tmp_path / 'bag'}: not a readable ROS 2 bag")
    ) as caught:
        read_log(tmp_path / "bag", NAMES)
    assert "\n" not in str(caught.value)


def test_reader_refuses_one_topic_for_both(tmp_path, data):
    bag = write_bag(tmp_path / "bag", NAMES, data["t"], data["y1"], data["y2"], data["u"])
    with pytest.raises(ArgumentError, match="link_topic and motor_topic are both '/motor/"):
        read_log(bag, NAMES, link_topic=MOTOR)


def test_storage_plugins_are_both_written(tmp_path, data):
    for storage, suffix in (("sqlite3", ".db3"), ("mcap", ".mcap")):
        bag = write_bag(tmp_path / storage, NAMES, data["t"], data["y1"], data["y2"], data["u"],
                        storage=storage)  # fmt: skip
        assert {p.suffix for p in bag.iterdir()} == {suffix, ".yaml"}
