"""rosbag2 recording and reading through `rosbags`, without ROS (no rclpy import).

`BagRecorder` takes messages already serialized to CDR (e.g. by
`rclpy.serialization.serialize_message`) and writes a rosbag2 folder, MCAP or sqlite3, whose
message definitions come from rosbags' ROS 2 Kilted typestore, so `ros2 bag info` and
Foxglove read it. `read_bag` yields the messages of chosen topics as rosbags objects
(`msg.header.stamp.sec`, PointCloud2's `data` as a uint8 numpy array), in log-time order.

Limits: message types must be known to the Kilted typestore (standard ROS 2 interfaces;
no custom ones); no compression; a bag is one recording folder, not a set of bags.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sqlite3
import struct
import tempfile
import threading
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import apsw  # rosbags' sqlite3 reader; its errors escape while iterating a corrupt .db3
from rosbags.rosbag2 import Reader, ReaderError, StoragePlugin, Writer
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_typestore

from ess.errors import InputError
from ess.fileio import Transactional

STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}

# What rosbags' readers raise on a truncated or corrupt .mcap/.db3 besides ReaderError
# (measured by cutting and flipping bytes): corrupt lengths and offsets reach struct,
# bytes.decode, dict lookups, seek and allocation before any check of theirs.
_CORRUPT = (
    ReaderError,
    apsw.Error,
    struct.error,
    ValueError,
    KeyError,
    IndexError,
    TypeError,
    OverflowError,
    MemoryError,
    OSError,
)


@cache
def typestore():
    """rosbags' ROS 2 Kilted typestore (built once; about 0.1 s)."""
    return get_typestore(Stores.ROS2_KILTED)


class _SharedSqlite3Writer(Sqlite3Writer):
    """rosbags' sqlite3 storage, usable from any thread.

    rosbags connects with sqlite3's default check_same_thread=True, which fails when ROS
    executor threads write; BagRecorder's lock already serializes every use.
    """

    def __init__(self, path, compression):
        super().__init__(path, compression)
        # The schema is committed: executescript runs outside any transaction.
        self.conn.close()
        self.conn = sqlite3.connect(f"file:{self.path}", uri=True, check_same_thread=False)
        self.cursor = self.conn.cursor()


class _Writer(Writer):
    STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.SQLITE3: _SharedSqlite3Writer}


class BagRecorder(Transactional):
    """Records CDR-serialized messages into a new rosbag2 folder at `path`.

    Contract: the bag is written into a hidden temporary folder beside `path`
    (`.<name>.*.recording`) and renamed to `path` by `close()`, so `path` holds either
    nothing or a complete bag. On an exception inside `with`, or `abort()`, the recording
    is discarded (temporary folder removed). A killed process leaves only that hidden
    folder. `path` must not exist (InputError). `write`, `add_topic` and `close` are
    thread-safe: ROS subscription callbacks may call `write` from executor threads.
    Writing after `close` raises InputError, so destroy subscriptions first.
    """

    def __init__(self, path: str | os.PathLike, storage: str = "mcap"):
        self.path = Path(path)
        if storage not in STORAGES:
            raise InputError(
                f"unknown bag storage {storage!r}; expected one of {', '.join(STORAGES)}",
                path=self.path,
                field="storage",
            )
        if self.path.exists() or self.path.is_symlink():
            raise InputError("exists already; a recording never overwrites", path=self.path)
        self.storage = storage
        self._lock = threading.Lock()
        self._connections = {}  # topic -> rosbags Connection
        self._counts: dict[str, int] = {}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = Path(
            tempfile.mkdtemp(
                prefix=f".{self.path.name}.", suffix=".recording", dir=self.path.parent
            )
        )
        # The bag folder inside carries the final name, so its file is <name>.mcap/.db3.
        self._writer: Writer | None = _Writer(
            self._tmp / self.path.name,
            version=Writer.VERSION_LATEST,
            storage_plugin=STORAGES[storage],
        )
        try:
            self._writer.open()
        except BaseException:
            shutil.rmtree(self._tmp, ignore_errors=True)
            raise

    @property
    def messages(self) -> dict[str, int]:
        """Messages written so far per topic (a copy)."""
        with self._lock:
            return dict(self._counts)

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Registers `topic` with `msgtype` ("sensor_msgs/msg/PointCloud2").

        Adding a topic again with the same type does nothing; with another type, or a type
        the Kilted typestore does not know, it raises InputError.
        """
        with self._lock:
            writer = self._open_writer(topic)
            if topic in self._connections:
                if self._connections[topic].msgtype != msgtype:
                    raise InputError(
                        f"is recorded as {self._connections[topic].msgtype}, not {msgtype}",
                        path=self.path,
                        field=topic,
                    )
                return
            if msgtype not in typestore().fielddefs:
                raise InputError(
                    f"message type {msgtype!r} is unknown to the ROS 2 Kilted typestore",
                    path=self.path,
                    field=topic,
                )
            self._connections[topic] = writer.add_connection(topic, msgtype, typestore=typestore())
            self._counts[topic] = 0

    def write(self, topic: str, stamp_ns: int, raw: bytes | bytearray | memoryview) -> None:
        """Appends one CDR-serialized message of an added `topic` at log time `stamp_ns`.

        The bytes are stored as given (not deserialized); only the 4-byte CDR header is
        checked, to catch a message object or plain bytes passed by mistake.
        """
        with self._lock:
            writer = self._open_writer(topic)
            if topic not in self._connections:
                raise InputError("was not added with add_topic", path=self.path, field=topic)
            if isinstance(stamp_ns, bool) or not isinstance(stamp_ns, int):
                raise InputError(
                    f"stamp_ns must be an int of nanoseconds, not {type(stamp_ns).__name__}",
                    path=self.path,
                    field=topic,
                )
            if not 0 <= stamp_ns < 2**63:
                raise InputError(
                    f"stamp_ns {stamp_ns} is outside 0 .. 2**63-1", path=self.path, field=topic
                )
            if not isinstance(raw, bytes | bytearray | memoryview) or bytes(raw[:2]) not in (
                b"\x00\x00",
                b"\x00\x01",
            ):
                raise InputError(
                    "data is not CDR-serialized (no CDR header)", path=self.path, field=topic
                )
            writer.write(self._connections[topic], stamp_ns, raw)
            self._counts[topic] += 1

    def close(self) -> None:
        """Finishes the bag and renames it to `path`; a second call does nothing.

        If something appeared at `path` meanwhile, the bag stays in its temporary folder,
        named in the InputError.
        """
        with self._lock:
            writer, self._writer = self._writer, None
            if writer is None:
                return
            try:
                writer.close()
            except BaseException:
                with contextlib.suppress(Exception):
                    writer.abort()
                shutil.rmtree(self._tmp, ignore_errors=True)
                raise
            if self.path.exists() or self.path.is_symlink():
                raise InputError(
                    f"appeared while recording; the bag was kept at {self._tmp / self.path.name}",
                    path=self.path,
                )
            os.replace(self._tmp / self.path.name, self.path)
            self._tmp.rmdir()

    def abort(self) -> None:
        """Discards the recording: nothing appears at `path`. Does nothing after close."""
        with self._lock:
            writer, self._writer = self._writer, None
            if writer is None:
                return
            with contextlib.suppress(Exception):
                writer.abort()
            shutil.rmtree(self._tmp, ignore_errors=True)


    def _open_writer(self, topic: str) -> Writer:
        if self._writer is None:
            raise InputError("the recorder is closed", path=self.path, field=topic)
        return self._writer


@dataclass(frozen=True)
class BagMessage:
    """One message read from a bag: `stamp_ns` is its log (receive) time."""

    topic: str
    stamp_ns: int
    msgtype: str
    msg: object  # the rosbags object, e.g. msg.header.stamp.sec


def bag_topics(path: str | os.PathLike) -> dict[str, tuple[str, int]]:
    """Topic -> (message type, message count) of the rosbag2 folder at `path`.

    A topic recorded with several types shows them joined by " | ".
    """
    path = Path(path)
    with _open(path) as reader:
        return {topic: (_msgtype(info), info.msgcount) for topic, info in reader.topics.items()}


def read_bag(path: str | os.PathLike, topics: Mapping[str, str]) -> Iterator[BagMessage]:
    """Messages of `topics` (topic -> expected message type) in log-time order.

    Checks the bag and the topics at once, before the first message: InputError (naming
    the bag and the topic) for a path that is no rosbag2 folder, an unreadable or corrupt
    storage file, an absent topic (listing those present), another message type than
    expected. While iterating, InputError for a message that does not deserialize (topic,
    its index on that topic from 0, and log time) or storage corruption found later.
    Messages with equal log times come in recording order. Order across the files of a
    split bag is file by file (rosbag2 splits by time, so it still holds).
    """
    path, topics = Path(path), dict(topics)
    with _open(path) as reader:
        _connections(path, reader, topics)
    return _messages(path, topics)


def _messages(path: Path, topics: dict[str, str]) -> Iterator[BagMessage]:
    with _open(path) as reader:
        connections = _connections(path, reader, topics)
        if not connections:  # rosbags reads every topic when given none
            return
        index = dict.fromkeys(topics, 0)
        raw_messages = reader.messages(connections=connections)
        while True:
            try:
                connection, stamp, raw = next(raw_messages)
            except StopIteration:
                return
            except _CORRUPT as exc:
                raise InputError(f"storage file is corrupt: {_why(exc)}", path=path) from exc
            topic = connection.topic
            try:
                msg = typestore().deserialize_cdr(raw, connection.msgtype)
            except SerdeError as exc:
                raise InputError(
                    f"message {index[topic]} (log time {stamp} ns) does not deserialize as "
                    f"{connection.msgtype}: {exc}",
                    path=path,
                    field=topic,
                ) from exc
            index[topic] += 1
            yield BagMessage(topic, stamp, connection.msgtype, msg)


def _connections(path: Path, reader: Reader, topics: dict[str, str]) -> list:
    """The bag's connections of `topics`, after checking names and types."""
    present = reader.topics
    connections = []
    for topic, msgtype in topics.items():
        if topic not in present:
            have = ", ".join(f"{t} ({_msgtype(i)})" for t, i in sorted(present.items()))
            raise InputError(
                f"topic not in the bag; it has: {have or 'no topics'}", path=path, field=topic
            )
        info = present[topic]
        if info.msgtype != msgtype:
            raise InputError(f"holds {_msgtype(info)}, expected {msgtype}", path=path, field=topic)
        if msgtype not in typestore().fielddefs:
            raise InputError(
                f"message type {msgtype!r} is unknown to the ROS 2 Kilted typestore",
                path=path,
                field=topic,
            )
        connections += info.connections
    return connections


@contextlib.contextmanager
def _open(path: Path) -> Iterator[Reader]:
    """An open rosbags Reader of the rosbag2 folder `path`; InputError if there is none."""
    if not path.exists():
        raise InputError("no such rosbag2 folder", path=path)
    if not (path / "metadata.yaml").is_file():
        raise InputError("is not a rosbag2 folder (a folder with metadata.yaml)", path=path)
    try:
        reader = Reader(path)
        reader.open()
        reader.topics  # noqa: B018 - computed from metadata.yaml's counts, which may be junk
    except _CORRUPT as exc:
        raise InputError(f"cannot read the bag: {_why(exc)}", path=path) from exc
    try:
        yield reader
    finally:
        with contextlib.suppress(Exception):
            reader.close()


def _msgtype(info) -> str:
    """A topic's message type; several, if it was recorded with more than one."""
    return info.msgtype or " | ".join(sorted({c.msgtype for c in info.connections}))


def _why(exc: BaseException) -> str:
    return str(exc) or type(exc).__name__
