"""The one module that touches bags: rosbag2 directories written and read with rosbags.

Bags are written to a ``<out>.partial`` sibling and renamed to ``<out>`` only when complete, so
an interrupted or failed write never leaves output that looks finished. Every connection
offers reliable, volatile, keep-last QoS (what ``ros2 bag play`` then offers), and the
serialization is CDR with the message definitions of ROS 2 Jazzy (type hashes included).
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from types import TracebackType
from typing import Any, Final, Literal

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader, ReaderError, StoragePlugin, Writer, WriterError
from rosbags.typesys import Stores, get_typestore

from .errors import MemsAccelError

Storage = Literal['mcap', 'sqlite3']
TYPESTORE: Final = get_typestore(Stores.ROS2_JAZZY)
#: Keys of the bag's custom data (metadata.yaml) that mems_accel writes; values are JSON.
CUSTOM_SCENARIO: Final = 'mems_accel.scenario'
CUSTOM_PARAMETERS: Final = 'mems_accel.parameters'
CUSTOM_REPLAY: Final = 'mems_accel.replay'

_ZERO = QosTime(sec=0, nsec=0)
RELIABLE: Final = Qos(
    history=QosHistory.KEEP_LAST,
    depth=1000,
    reliability=QosReliability.RELIABLE,
    durability=QosDurability.VOLATILE,
    deadline=_ZERO,
    lifespan=_ZERO,
    liveliness=QosLiveliness.AUTOMATIC,
    liveliness_lease_duration=_ZERO,
    avoid_ros_namespace_conventions=False,
)
_PLUGINS: Final = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}


class BagError(MemsAccelError):
    """A bag is missing, corrupt, lacks what is needed, or cannot be written."""


def serialize(message: Any, msgtype: str) -> bytes:
    """CDR bytes of a typestore message."""
    return bytes(TYPESTORE.serialize_cdr(message, msgtype))


def deserialize(data: bytes | memoryview, msgtype: str) -> Any:
    """A typestore message from CDR bytes."""
    return TYPESTORE.deserialize_cdr(bytes(data), msgtype)


class BagWriter:
    """Writes one bag; use as a context manager (``with BagWriter(...) as bag:``).

    Parameters
    ----------
    path
        The bag directory to create.
    storage
        ``'mcap'`` (default) or ``'sqlite3'``.
    force
        Replace an existing ``path`` (only once the new bag is complete).
    custom
        Custom data: key -> JSON-serializable value.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        storage: Storage = 'mcap',
        force: bool = False,
        custom: Mapping[str, object] | None = None,
    ) -> None:
        self.path = Path(path)
        if self.path.exists() and not force:
            raise BagError(f'{self.path}: exists (use --force to replace it)')
        if storage not in _PLUGINS:
            raise BagError(f'storage {storage!r} is not one of mcap, sqlite3')
        self._partial = self.path.with_name(self.path.name + '.partial')
        if self._partial.exists():
            shutil.rmtree(self._partial)
        self._writer = Writer(self._partial, version=9, storage_plugin=_PLUGINS[storage])
        self._connections: dict[str, Any] = {}
        self._custom = dict(custom or {})
        self._open = False

    def __enter__(self) -> BagWriter:
        try:
            self._writer.open()
        except (WriterError, OSError) as error:
            raise BagError(f'{self.path}: cannot write: {error}') from None
        for key, value in self._custom.items():
            self._writer.set_custom_data(key, json.dumps(value, sort_keys=True))
        self._open = True
        return self

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Declare a topic of type ``msgtype`` (reliable QoS offered)."""
        self._connections[topic] = self._writer.add_connection(
            topic,
            msgtype,
            typestore=TYPESTORE,
            rihs01=TYPESTORE.hash_rihs01(msgtype),
            offered_qos_profiles=[RELIABLE],
        )

    def write(self, topic: str, stamp_ns: int, data: bytes | memoryview) -> None:
        """Write serialized ``data`` on ``topic`` at bag time ``stamp_ns``."""
        self._writer.write(self._connections[topic], stamp_ns, data)

    def write_many(
        self, topic: str, stamps_ns: Iterable[int], payloads: Iterable[bytes | memoryview]
    ) -> None:
        """Write many serialized messages of one topic."""
        connection = self._connections[topic]
        write = self._writer.write
        for stamp, data in zip(stamps_ns, payloads, strict=True):
            write(connection, stamp, data)

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self.close(complete=kind is None)

    def close(self, *, complete: bool = True) -> None:
        """Finish the bag; an incomplete one is deleted, a complete one takes its name."""
        if not self._open:
            return
        self._open = False
        self._writer.close()
        if not complete:
            shutil.rmtree(self._partial, ignore_errors=True)
            return
        if self.path.exists():
            shutil.rmtree(self.path)
        self._partial.rename(self.path)


class BagReader:
    """Reads one bag; use as a context manager.

    Raises
    ------
    BagError
        The path is missing, or not a readable rosbag2 bag.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise BagError(f'{self.path}: no such bag')
        self._reader = Reader(self.path)

    def __enter__(self) -> BagReader:
        try:
            self._reader.open()
        except (ReaderError, OSError, KeyError, ValueError) as error:
            reason = str(error).splitlines()[0] if str(error) else type(error).__name__
            raise BagError(f'{self.path}: not a readable bag: {reason}') from None
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self._reader.close()

    @property
    def topics(self) -> dict[str, str]:
        """Topic -> message type."""
        return {c.topic: c.msgtype for c in self._reader.connections}

    @property
    def start_ns(self) -> int:
        """Bag time of the first message [int ns]."""
        return int(self._reader.start_time)

    @property
    def end_ns(self) -> int:
        """Bag time of the last message [int ns]."""
        return int(self._reader.end_time) - 1

    def custom(self, key: str) -> Any:
        """A custom-data entry, decoded from JSON; None when absent."""
        metadata = getattr(self._reader.storage, 'metadata', None)  # a directory bag's
        custom = getattr(metadata, 'custom', None) or {}
        text = custom.get(key)
        if text is None:
            return None
        try:
            return json.loads(text)
        except json.JSONDecodeError:
            raise BagError(f'{self.path}: custom data {key} is not JSON') from None

    def raw(self, topics: Iterable[str]) -> Iterator[tuple[str, int, bytes]]:
        """(topic, bag time [int ns], CDR bytes) of the given topics, in bag-time order."""
        wanted = set(topics)
        connections = [c for c in self._reader.connections if c.topic in wanted]
        try:
            for connection, stamp, data in self._reader.messages(connections=connections):
                yield connection.topic, int(stamp), data
        except (ReaderError, OSError, ValueError) as error:
            raise BagError(f'{self.path}: corrupt: {error}') from None

    def messages(self, topics: Iterable[str]) -> Iterator[tuple[str, int, Any]]:
        """(topic, bag time [int ns], message) of the given topics, deserialized."""
        types = self.topics
        for topic, stamp, data in self.raw(topics):
            try:
                yield topic, stamp, deserialize(data, types[topic])
            except Exception as error:
                raise BagError(f'{self.path}: corrupt message on {topic}: {error}') from None
