"""Logs as ROS 2 bags (rosbag2, sqlite3 or MCAP storage), read and written with ``rosbags``.

A bag log holds ``sensor_msgs/msg/JointState`` messages on two topics:

- the link topic (default ``/link/joint_states``): ``position`` = measured link positions y1
  [rad, or m for a prismatic joint];
- the motor topic (default ``/motor/joint_states``): ``position`` = measured motor positions y2,
  reflected to the link side [rad or m], and ``effort`` = motor torques u on the link side
  [N·m or N].

Joints are found by ``name`` in each message, in any order; other joints in a message are
ignored, a joint of the robot missing from a message is an error. A sample's time is its
message's ``header.stamp``, ``sec + nanosec * 1e-9`` [s] (a float: stamps of the Unix epoch
keep about 0.2 µs); ``velocity`` is not read. Bags carry no reference qd.

Alignment of the two topics. Each link message makes one sample. It is paired with the motor
message of the same stamp when there is one, otherwise with the latest motor message stamped
before it (its values held, as a zero-order hold). Link messages stamped before the first motor
message are dropped (:attr:`BagReader.dropped` counts them). Stamps must increase strictly on
each topic. Messages are read in the bag's (recording) order; a link message waits for the
motor message of its stamp until a motor message stamped at or after it arrives or the bag ends.
Memory stays bounded: at most 10000 link messages wait (the oldest is then paired with what has
arrived) and at most 10000 motor messages are kept.

Errors are :class:`flexobs.errors.LogError`, naming the bag, the topic, the message's index on
its topic (0-based) and the joint.
"""

from __future__ import annotations

import math
import shutil
from collections import deque
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import Reader, StoragePlugin, Writer, WriterError
from rosbags.typesys import Stores, get_typestore

from ..errors import ArgumentError, LogError
from .logs import (
    DEFAULT_LINK_TOPIC,
    DEFAULT_MOTOR_TOPIC,
    LogChunk,
    LogReader,
    _as_samples,
    _as_times,
    _check_joint_names,
    _DegreesCheck,
)

__all__ = ["BagReader", "STORAGES", "open_bag", "write_bag"]

JOINT_STATE = "sensor_msgs/msg/JointState"
STORAGES = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}
# Link messages that may wait for the motor message of their stamp.
_MAX_PENDING = 10000

_typestore = None


def _types():
    """The ROS 2 Humble type store, built once."""
    global _typestore
    if _typestore is None:
        _typestore = get_typestore(Stores.ROS2_HUMBLE)
    return _typestore


def _one_line(exc: BaseException) -> str:
    """An exception's message on one line."""
    return " ".join(str(exc).split()) or type(exc).__name__


def _stamp_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _stamp_seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _check_topics(link_topic, motor_topic) -> None:
    for label, topic in (("link_topic", link_topic), ("motor_topic", motor_topic)):
        if not isinstance(topic, str) or not topic.startswith("/"):
            raise ArgumentError(f"{label} is {topic!r}, expected a topic name such as '/a/b'")
    if link_topic == motor_topic:
        raise ArgumentError(f"link_topic and motor_topic are both {link_topic!r}")


def write_bag(
    path,
    joint_names,
    t,
    y1,
    y2,
    u,
    *,
    storage="sqlite3",
    link_topic=DEFAULT_LINK_TOPIC,
    motor_topic=DEFAULT_MOTOR_TOPIC,
) -> Path:
    """Write a log as a ROS 2 bag: one link and one motor ``JointState`` message per sample.

    Parameters
    ----------
    path : str or path-like
        The bag folder to create; it must not exist.
    joint_names : sequence of str, length n
        The robot's joint names, written as each message's ``name``.
    t : array_like, shape (m,)
        Sample times [s], at least 0 and strictly increasing; both messages of a sample are
        stamped with t rounded to the nanosecond (and recorded at that time).
    y1 : array_like, shape (m, n)
        Link positions [rad or m]: the link topic's ``position``.
    y2 : array_like, shape (m, n)
        Motor positions, link side [rad or m]: the motor topic's ``position``.
    u : array_like, shape (m, n)
        Motor torques, link side [N·m or N]: the motor topic's ``effort``.
    storage : {"sqlite3", "mcap"}
        The storage plugin.
    link_topic, motor_topic : str
        The topics.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    ArgumentError
        Bad arrays, storage or topics.
    LogError
        ``path`` exists, or the bag cannot be written (nothing is left at ``path`` then).
    """
    names = list(_check_joint_names(joint_names))
    t = _as_times(t)
    shape = (t.size, len(names))
    y1 = _as_samples(y1, shape, "y1")
    y2 = _as_samples(y2, shape, "y2")
    u = _as_samples(u, shape, "u")
    if storage not in STORAGES:
        raise ArgumentError(f"storage is {storage!r}, expected one of {sorted(STORAGES)}")
    _check_topics(link_topic, motor_topic)
    if t.size and t[0] < 0.0:
        raise ArgumentError(f"t[0] is {t[0]!r}, expected a time of at least 0 s for a bag")
    path = Path(path)
    if path.exists():
        raise LogError(f"{path}: exists already; write_bag creates a new bag, never overwrites")
    types = _types()
    joint_state = types.types[JOINT_STATE]
    header_type = types.types["std_msgs/msg/Header"]
    time_type = types.types["builtin_interfaces/msg/Time"]
    empty = np.zeros(0)
    try:
        with Writer(path, version=9, storage_plugin=STORAGES[storage]) as writer:
            link = writer.add_connection(link_topic, JOINT_STATE, typestore=types)
            motor = writer.add_connection(motor_topic, JOINT_STATE, typestore=types)
            for k, time in enumerate(t.tolist()):
                sec = math.floor(time)
                nanosec = round((time - sec) * 1e9)  # time - sec is exact
                if nanosec == 1_000_000_000:
                    sec, nanosec = sec + 1, 0
                header = header_type(stamp=time_type(sec=sec, nanosec=nanosec), frame_id="")
                stamp = sec * 1_000_000_000 + nanosec
                messages = (
                    (link, joint_state(header, names, y1[k], empty, empty)),
                    (motor, joint_state(header, names, y2[k], empty, u[k])),
                )
                for connection, message in messages:
                    writer.write(connection, stamp, types.serialize_cdr(message, JOINT_STATE))
    except (WriterError, OSError) as exc:
        shutil.rmtree(path, ignore_errors=True)
        raise LogError(f"{path}: the bag cannot be written ({_one_line(exc)})") from exc
    except BaseException:
        shutil.rmtree(path, ignore_errors=True)
        raise
    return path


class BagReader(LogReader):
    """A ROS 2 bag log (see the module's description), read a block at a time.

    Besides :class:`flexobs.io.logs.LogReader`'s attributes: ``link_topic``, ``motor_topic``,
    ``topics`` (every topic of the bag, sorted) and ``dropped``, the link messages of the last
    pass stamped before the first motor message.

    Parameters
    ----------
    path : str or path-like
        The bag: its folder (with ``metadata.yaml``), or one ``.db3`` or ``.mcap`` file.
    joint_names : sequence of str, length n
        The robot's joint names, in its joint order.
    joint_types : sequence of {"revolute", "prismatic"}, length n, optional
        For the degrees check; default: all revolute.
    link_topic, motor_topic : str
        The topics of the link and motor messages.
    chunk_size : int
        Most samples per chunk [count].
    """

    format = "rosbag2"

    def __init__(
        self,
        path,
        joint_names,
        *,
        joint_types=None,
        link_topic=DEFAULT_LINK_TOPIC,
        motor_topic=DEFAULT_MOTOR_TOPIC,
        chunk_size=4096,
    ) -> None:
        super().__init__(path, joint_names, joint_types, chunk_size)
        _check_topics(link_topic, motor_topic)
        self.link_topic = link_topic
        self.motor_topic = motor_topic
        self._done = 0
        self._reader = None
        try:
            reader = Reader(self.path)
            reader.open()
        except FileNotFoundError:
            raise LogError(f"{self.path}: no such file or folder") from None
        except Exception as exc:  # whatever the storage's reader raises on a damaged bag
            raise LogError(f"{self.path}: not a readable ROS 2 bag ({_one_line(exc)})") from exc
        self._reader = reader
        try:
            self._find_topics()
        except BaseException:
            self.close()
            raise
        labels, revolute = [], []
        for topic, quantity in ((link_topic, "link"), (motor_topic, "motor")):
            for joint, kind in zip(self.joint_names, self.joint_types, strict=True):
                labels.append(f"{quantity} position of joint {joint} on {topic}")
                revolute.append(kind == "revolute")
        self._degrees = _DegreesCheck(str(self.path), labels, revolute)

    def _find_topics(self) -> None:
        topics = self._reader.topics
        self.topics = sorted(topics)
        self._connections = {}
        for label, topic in (("link", self.link_topic), ("motor", self.motor_topic)):
            if topic not in topics:
                raise LogError(
                    f"{self.path}: no {label} topic {topic!r} in the bag; its topics: "
                    f"{', '.join(self.topics) or 'none'}"
                )
            msgtype = topics[topic].msgtype
            if msgtype != JOINT_STATE:
                raise LogError(
                    f"{self.path}: topic {topic} carries {msgtype}, expected {JOINT_STATE}"
                )
            self._connections[topic] = topics[topic].connections
            self.progress_total += topics[topic].msgcount

    @property
    def progress_done(self) -> int:
        """Messages of the link and motor topics read so far in this pass [count]."""
        return self._done

    def _values(self, message, topic, index, field, order_cache) -> np.ndarray:
        """The ``field`` values of ``message`` in the robot's joint order."""
        names = tuple(message.name)
        order = order_cache.get(names)
        if order is None:
            where = {name: k for k, name in enumerate(names)}
            for joint in self.joint_names:
                if joint not in where:
                    raise LogError(
                        f"{self.path}: message {index} on {topic} has no joint {joint} (it has "
                        f"{', '.join(names) or 'none'})"
                    )
            order = np.array([where[joint] for joint in self.joint_names], dtype=np.intp)
            order_cache[names] = order
        data = np.asarray(getattr(message, field), dtype=float)
        if data.shape != (len(names),):
            raise LogError(
                f"{self.path}: message {index} on {topic} has {len(names)} joint names but "
                f"{data.size} {field} values"
            )
        values = data[order]
        if not np.all(np.isfinite(values)):
            k = int(np.argmax(~np.isfinite(values)))
            raise LogError(
                f"{self.path}: message {index} on {topic}, {field} of joint "
                f"{self.joint_names[k]}: {values[k]} is not a finite reading"
            )
        return values

    def __iter__(self) -> Iterator[LogChunk]:
        types = _types()
        link_topic, motor_topic = self.link_topic, self.motor_topic
        connections = self._connections[link_topic] + self._connections[motor_topic]
        self._done = 0
        self.dropped = 0
        counts = {link_topic: 0, motor_topic: 0}
        last_stamp = {link_topic: None, motor_topic: None}
        link_orders: dict = {}
        motor_orders: dict = {}
        pending: deque = deque()  # (index, stamp_ns, t, y1) of unpaired link messages
        motors: deque = deque()  # (stamp_ns, y2, u), increasing stamps
        samples: list = []  # (index, t, y1, y2, u)
        yielded = 0

        def pair(entry) -> None:
            index, stamp, t, y1 = entry
            # The motor message of the same stamp, else the latest one before it.
            for motor_stamp, y2, u in reversed(motors):
                if motor_stamp <= stamp:
                    samples.append((index, t, y1, y2, u))
                    break
            else:
                self.dropped += 1
            # Later link messages are stamped after this one: older motor messages are done.
            while len(motors) > 1 and motors[1][0] <= stamp:
                motors.popleft()

        def chunk(block) -> LogChunk:
            return LogChunk(
                t=np.array([s[1] for s in block]),
                y1=np.array([s[2] for s in block]),
                y2=np.array([s[3] for s in block]),
                u=np.array([s[4] for s in block]),
                qd=None,
                first=block[0][0],
            )

        messages = self._reader.messages(connections=connections)
        try:
            while True:
                try:
                    item = next(messages, None)
                except Exception as exc:  # a damaged storage file, whatever its reader raises
                    raise LogError(
                        f"{self.path}: the bag cannot be read after {self._done} messages "
                        f"({_one_line(exc)}); is it cut short?"
                    ) from exc
                if item is None:
                    break
                connection, _, raw = item
                topic = connection.topic
                index = counts[topic]
                counts[topic] += 1
                self._done += 1
                try:
                    message = types.deserialize_cdr(raw, connection.msgtype)
                except Exception as exc:  # a corrupt message, whatever rosbags raises
                    raise LogError(
                        f"{self.path}: message {index} on {topic} cannot be decoded "
                        f"({_one_line(exc)})"
                    ) from exc
                stamp = _stamp_ns(message.header.stamp)
                previous = last_stamp[topic]
                if previous is not None and stamp <= previous[0]:
                    verb = "repeats" if stamp == previous[0] else "is before"
                    raise LogError(
                        f"{self.path}: message {index} on {topic}, header.stamp: "
                        f"{stamp * 1e-9!r} s {verb} that of message {previous[1]}; stamps must "
                        "increase strictly"
                    )
                last_stamp[topic] = (stamp, index)
                if topic == link_topic:
                    y1 = self._values(message, topic, index, "position", link_orders)
                    pending.append((index, stamp, _stamp_seconds(message.header.stamp), y1))
                else:
                    y2 = self._values(message, topic, index, "position", motor_orders)
                    u = self._values(message, topic, index, "effort", motor_orders)
                    motors.append((stamp, y2, u))
                    # Motor messages no later link message needs; at most _MAX_PENDING kept.
                    link_last = last_stamp[link_topic]
                    while len(motors) > 1 and (
                        len(motors) > _MAX_PENDING
                        or (not pending and link_last is not None and motors[1][0] <= link_last[0])
                    ):
                        motors.popleft()
                while pending and (
                    (motors and motors[-1][0] >= pending[0][1]) or len(pending) > _MAX_PENDING
                ):
                    pair(pending.popleft())
                if len(samples) >= self.chunk_size:
                    block = chunk(samples[: self.chunk_size])
                    del samples[: self.chunk_size]
                    self._degrees.check(np.hstack([block.y1, block.y2]))
                    yielded += len(block)
                    yield block
            while pending:
                pair(pending.popleft())
            while samples:
                block = chunk(samples[: self.chunk_size])
                del samples[: self.chunk_size]
                self._degrees.check(np.hstack([block.y1, block.y2]))
                yielded += len(block)
                yield block
        finally:
            messages.close()
        if yielded == 0:
            dropped = f", {self.dropped} of them before the first motor message"
            raise LogError(
                f"{self.path}: no samples: {counts[link_topic]} messages on {link_topic}"
                f"{dropped if self.dropped else ''}, {counts[motor_topic]} on {motor_topic}"
            )

    def close(self) -> None:
        if self._reader is not None and self._reader.is_open:
            self._reader.close()


def open_bag(
    path,
    joint_names,
    *,
    joint_types=None,
    link_topic=DEFAULT_LINK_TOPIC,
    motor_topic=DEFAULT_MOTOR_TOPIC,
    chunk_size=4096,
) -> BagReader:
    """Open a ROS 2 bag log; :func:`flexobs.io.logs.open_log` calls this for bags.

    Parameters
    ----------
    path : str or path-like
        The bag: its folder (with ``metadata.yaml``), or one ``.db3`` or ``.mcap`` file.
    joint_names : sequence of str, length n
        The robot's joint names, in its joint order.
    joint_types : sequence of {"revolute", "prismatic"}, length n, optional
        For the degrees check; default: all revolute.
    link_topic, motor_topic : str
        The topics of the link and motor messages.
    chunk_size : int
        Most samples per chunk [count].

    Returns
    -------
    BagReader

    Raises
    ------
    LogError
        Not a bag, or a topic missing or of another message type.
    """
    return BagReader(
        path,
        joint_names,
        joint_types=joint_types,
        link_topic=link_topic,
        motor_topic=motor_topic,
        chunk_size=chunk_size,
    )
