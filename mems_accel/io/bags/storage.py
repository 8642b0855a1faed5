"""The storage backends: rosbags' MCAP and sqlite3 writers with checkpoints, and
foxglove-sdk's compiled MCAP writer, each behind the same ``write``, ``write_many`` and
``write_block`` (:class:`Rosbag2Writer`, :class:`CompiledRosbag2Writer`).

rosbags' storages are subclassed to add a checkpoint (the data so far and a ``metadata.yaml``
describing it, readable after a crash); the compiled writer holds SIGINT and SIGTERM while a
block goes into its Rust core (:func:`signals_held`), so a signal never leaves a torn chunk.
"""

from __future__ import annotations

import os
import signal
import threading
from collections import deque
from collections.abc import Iterable, Iterator
from contextlib import contextmanager, suppress
from io import BytesIO
from itertools import islice
from pathlib import Path
from typing import Any, Final, cast

import foxglove
import numpy as np
import yaml
from foxglove.mcap import MCAPWriteOptions
from rosbags.interfaces import (
    ConnectionExtRosbag2,
)
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.storage_mcap import Channel, McapWriter, write_channel, write_string
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer

from .common import (
    _FOXGLOVE_COMPRESSION,
    CHUNK_BYTES,
    HELD_MESSAGES,
    LIBRARY,
    ROS_DISTRO,
    Compression,
    Engine,
)
from .mcap_blocks import BlockMcapWriter

#: libyaml's emitter where PyYAML has it: the text of PyYAML's own (``yaml.safe_dump``), 6x
#: faster; the two dumps of a bag's close were a fifth of a short replay's fixed cost
#: (docs/benchmarks.md, Replay).
_DUMPER: Final[Any] = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)


def _dump(data: object) -> str:
    """``yaml.safe_dump(data)``, by :data:`_DUMPER`."""
    return str(yaml.dump(data, Dumper=_DUMPER))


class _McapStorage(McapWriter):
    """rosbags' MCAP storage, with rosbag2 Jazzy's channel metadata, and checkpoints.

    rosbag2 Jazzy's channels carry ``topic_type_hash`` (the RIHS01 hash) beside
    ``offered_qos_profiles``; the channel record is built here as rosbags builds it, plus that key
    (rosbags 0.11's layout; requirements.txt pins the version). :meth:`checkpoint` makes the
    file a complete MCAP of what was written so far.
    """

    def add_connection(self, connection: Any, offered_qos_profiles: str) -> None:
        metadata = BytesIO()
        for key, value in (
            ('offered_qos_profiles', offered_qos_profiles),
            ('topic_type_hash', connection.digest),
        ):
            write_string(metadata, key)
            write_string(metadata, value)
        channel = Channel(
            connection.id,
            connection.msgtype,
            connection.topic,
            connection.ext.serialization_format,
            metadata.getvalue(),
        )
        self.channels.append(channel)
        self.channel_stats[connection.id] = 0
        write_channel(self.chunk.bio, channel, self.schemas)

    #: The last checkpoint that reached the file: where its tail (summary, footer, magic)
    #: starts, and the tail's bytes.
    _good: tuple[int, bytes] | None = None
    #: Whether the file ends with that tail now (the next chunk writes over it).
    _tail_in_file = False
    #: Whether the file was put back to the last checkpoint after a failed write (and then
    #: detached: nothing more reaches it).
    _restored = False

    def checkpoint(self, metadata: str) -> None:
        """Make the file a complete MCAP of every message so far: summary, footer, flushed.

        The open chunk is closed, and the summary, footer and magic that :meth:`close` writes
        are appended; the next chunk (or the final close) writes over them. When the file
        cannot take more (disk full), it is put back as the previous checkpoint left it.
        """
        try:
            self._drop_tail()
            if self.chunk.bio.tell():
                self.close_chunk()
            tail = _Tail(self.bio.tell())
            file = self.bio
            self.bio = cast(Any, tail)
            try:
                super().close(0, metadata)
            finally:
                self.bio = file
            self.bio.write(tail.data.getvalue())
            self.bio.flush()
        except OSError:
            self._restore()
            raise
        self._good = (tail.start, tail.data.getvalue())
        self._tail_in_file = True

    def close_chunk(self) -> None:
        try:
            self._drop_tail()
            super().close_chunk()
        except OSError:
            self._restore()
            raise

    def close(self, version: int, metadata: str) -> None:
        try:
            self._drop_tail()
            super().close(version, metadata)
        except OSError:
            self._restore()
            raise

    def _drop_tail(self) -> None:
        if self._tail_in_file and self._good is not None:
            self.bio.seek(self._good[0])
            self.bio.truncate()
            self._tail_in_file = False

    def _restore(self) -> None:
        """The file as the last checkpoint left it, and nothing more written to it."""
        if self._restored or self._good is None:
            return
        self._restored = True
        descriptor = self.bio.fileno()
        start, tail = self._good
        os.ftruncate(descriptor, start)
        os.pwrite(descriptor, tail, start)
        # What the buffer still holds must not land behind the footer: it goes nowhere.
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, descriptor)
        os.close(null)


class _Tail:
    """Collects what :meth:`McapWriter.close` writes, as if at file offset ``start``."""

    def __init__(self, start: int) -> None:
        self.start = start
        self.data = BytesIO()

    def write(self, data: bytes) -> int:
        return self.data.write(data)

    def tell(self) -> int:
        return self.start + self.data.tell()

    def close(self) -> None:
        pass


class _Sqlite3Storage(Sqlite3Writer):
    """rosbags' sqlite3 storage, committed at each checkpoint."""

    def checkpoint(self, metadata: str) -> None:
        """Commit every message written so far (the metadata table is written at close)."""
        del metadata
        self.conn.commit()


class _Rosbag2Writer(Writer):
    """rosbags' writer, finishing a bag as rosbag2 Jazzy does, and readable after a crash.

    :meth:`checkpoint` puts what was written into the data file and writes a ``metadata.yaml``
    that describes it, so a process killed between checkpoints loses only what came after the
    last one: the directory opens in rosbags (and, MCAP, in the ``mcap`` readers) as it is.
    """

    STORAGE_PLUGINS = {  # noqa: RUF012 (rosbags declares it an instance attribute)
        StoragePlugin.MCAP: _McapStorage,
        StoragePlugin.SQLITE3: _Sqlite3Storage,
    }

    def checkpoint(self) -> None:
        """Make the bag so far readable as it is (data flushed, metadata.yaml up to date)."""
        assert isinstance(self.storage, (_McapStorage, _Sqlite3Storage))
        self.storage.checkpoint(_dump(self._info()).strip())
        self._write_metadata()

    def close(self) -> None:
        """Finish the storage (MCAP: summary and footer) and write the final metadata."""
        assert self.storage is not None
        self.storage.close(self.version, _dump(self._info()).strip())
        self.storage = None
        self._write_metadata()

    def write_many(
        self, connection: Any, stamps_ns: Iterable[int], payloads: Iterable[bytes | memoryview]
    ) -> None:
        """Write messages of one connection in order, one :meth:`write` each.

        Raises
        ------
        ValueError
            Not as many stamps as payloads.
        """
        write = self.write
        for stamp, data in zip(stamps_ns, payloads, strict=True):
            write(connection, stamp, data)

    def write_block(
        self, connection: Any, stamps_ns: np.ndarray, blob: bytes | memoryview, size: int
    ) -> None:
        """Write ``stamps_ns.size`` messages of ``size`` bytes laid end to end in ``blob``
        (views of it, no copy)."""
        view = memoryview(blob)
        slices = [view[start : start + size] for start in range(0, len(blob), size)]
        self.write_many(connection, stamps_ns.tolist(), slices)

    def _write_metadata(self) -> None:
        """metadata.yaml for the messages counted so far, replaced atomically."""
        text = _dump({'rosbag2_bagfile_information': self._info()})
        temporary = self.metapath.with_suffix('.yaml.tmp')
        try:
            temporary.write_text(text, 'utf-8')
        except OSError:
            temporary.unlink(missing_ok=True)  # the previous metadata.yaml stays
            raise
        temporary.replace(self.metapath)

    def _info(self) -> dict[str, Any]:
        """The bag's metadata as rosbag2 Jazzy (format version 9) writes it.

        Not rosbags' own builder: in rosbags 0.11 it is inline in ``Writer.close`` (no method
        of its own), which also closes the storage and writes the file, so a checkpoint
        cannot call it; and it writes ``ros_distro: rosbags`` and, for a bag of no message,
        the ``min_timestamp`` sentinel as the start. The keys are those of that builder.
        """
        duration = max(0, self.max_timestamp - self.min_timestamp)
        start = self.min_timestamp if self.counts and any(self.counts.values()) else 0
        count = sum(self.counts.values())
        data = (
            self.path
            / f'{self.path.name}.{"mcap" if self.storage_plugin == StoragePlugin.MCAP else "db3"}'
        )
        return {
            'version': self.version,
            'storage_identifier': self.storage_plugin.name.lower(),
            'relative_file_paths': [data.name],
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count,
            'topics_with_message_count': [
                {
                    'topic_metadata': {
                        'name': c.topic,
                        'type': c.msgtype,
                        'serialization_format': 'cdr',
                        'offered_qos_profiles': dump_qos_v9(
                            cast('ConnectionExtRosbag2', c.ext).offered_qos_profiles
                        ),
                        'type_description_hash': c.digest,
                    },
                    'message_count': self.counts[c.id],
                }
                for c in self.connections
            ],
            'compression_format': '',
            'compression_mode': '',
            'files': [
                {
                    'path': data.name,
                    'starting_time': {'nanoseconds_since_epoch': start},
                    'duration': {'nanoseconds': duration},
                    'message_count': count,
                }
            ],
            'custom_data': self.custom_data or None,
            'ros_distro': ROS_DISTRO,
        }


class _GuardedFile:
    """The data file as foxglove-sdk's writer sees it (write, seek, flush).

    The writer reports an exception raised in these methods only as a log line per message
    and a ``RuntimeError`` at close: a full disk (OSError ENOSPC) would be a stream of log
    lines, and SIGINT or SIGTERM (raised by the tools' handlers wherever Python code runs)
    would be swallowed. So the first exception of any kind is kept here, every later write
    goes nowhere, and :meth:`check` raises it where the bag's writer can act on it; and
    SIGINT and SIGTERM wait while the writer runs (:func:`_signals_held`).
    """

    def __init__(self, path: Path) -> None:
        self._file = path.open('xb')
        self.error: BaseException | None = None
        #: Where the writer believes it is, and the end it believes the file has [bytes]:
        #: after an error the writes go nowhere but move these, as the writer checks them.
        self._position = 0
        self._end = 0

    def write(self, data: bytes | bytearray) -> int:
        if self.error is None:
            try:
                self._file.write(data)
            except BaseException as error:
                self.error = error
        self._position += len(data)
        self._end = max(self._end, self._position)
        return len(data)

    def seek(self, offset: int, whence: int = 0) -> int:
        target = (offset, self._position + offset, self._end + offset)[whence]
        if self.error is None:
            try:
                target = self._file.seek(offset, whence)
            except BaseException as error:
                self.error = error
        self._position = target
        return target

    def flush(self) -> None:
        if self.error is None:
            try:
                self._file.flush()
            except BaseException as error:
                self.error = error

    def check(self) -> None:
        """Raise the first exception met, if any."""
        if self.error is not None:
            raise self.error

    def close(self) -> None:
        with suppress(OSError):
            self._file.close()


_HELD: Final = {signal.SIGINT, signal.SIGTERM}


@contextmanager
def _signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM wait until the block is left (at most one block of messages).

    A Python signal handler that raises runs at the next Python line, which inside the
    compiled writer is :class:`_GuardedFile`'s, whose caller would swallow the exception. So
    for the block the handlers only note the signal; when it is left the tool's handlers are
    back and the first signal noted is raised again, in the tool's own code. (Outside the
    main thread, or with a handler installed from C, nothing is changed.)
    """
    previous = {number: signal.getsignal(number) for number in _HELD}
    if threading.current_thread() is not threading.main_thread() or None in previous.values():
        yield
        return
    noted: list[int] = []

    def note(number: int, frame: object) -> None:
        noted.append(number)

    for number in _HELD:
        signal.signal(number, note)
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, cast(Any, handler))
        if noted:
            signal.raise_signal(noted[0])


class _CompiledMcapStorage:
    """rosbags' storage interface on foxglove-sdk's MCAP writer (mcap-rust).

    What rosbags' MCAP storage writes, written by compiled code: header profile ``ros2``, one
    ``ros2msg`` schema per type with the full message definition rosbags generates for it,
    one channel per topic with metadata ``offered_qos_profiles`` and ``topic_type_hash``,
    chunks of 1 MiB (compressed with ``compression``) each followed by its message indexes,
    the ``rosbag2`` metadata record (``serialized_metadata``), and a summary with chunk
    indexes and statistics. Each bag has a context of its own, so no channel reaches another
    writer. A channel's record is written with its first message: a topic without messages is
    absent from the file (as readers show it anyway) but listed in ``metadata.yaml``.
    """

    def __init__(self, path: Path, compression: Compression) -> None:
        self.path = path / f'{path.name}.mcap'
        self.file = _GuardedFile(self.path)
        self._context = foxglove.Context()
        options = MCAPWriteOptions(
            compression=_FOXGLOVE_COMPRESSION[compression],
            profile='ros2',
            chunk_size=CHUNK_BYTES,
            compression_threads=0,  # one thread: the machine is shared, and it measures best
        )
        self._writer = foxglove.open_mcap(
            cast(Any, self.file), context=self._context, writer_options=options
        )
        self._channels: dict[int, Any] = {}

    def add_msgtype(self, connection: Any) -> None:
        """Schemas are written with their first channel."""

    def add_connection(self, connection: Any, offered_qos_profiles: str) -> None:
        definition = connection.msgdef
        schema = foxglove.Schema(
            name=connection.msgtype,
            encoding='ros2msg' if definition.format.name == 'MSG' else 'ros2idl',
            data=definition.data.encode(),
        )
        self._channels[connection.id] = foxglove.Channel(  # .base: log(data, log_time)
            connection.topic,
            message_encoding=connection.ext.serialization_format,
            schema=schema,
            context=self._context,
            metadata={
                'offered_qos_profiles': offered_qos_profiles,
                'topic_type_hash': connection.digest,
            },
        ).base

    def write(self, connection: Any, timestamp: int, data: bytes | memoryview) -> None:
        with _signals_held():
            self._channels[connection.id].log(bytes(data), timestamp)
        self.file.check()

    def write_many(self, connection: Any, stamps_ns: list[int], payloads: Iterable[bytes]) -> None:
        """Many messages of one connection; the loop runs in C (``map``), the writer in Rust.

        Signals are held for :data:`HELD_MESSAGES` messages at a time, not for the whole
        block: ``scenario`` writes its million commands in one block, which held a Ctrl-C for
        the 5-7 s of the write.
        """
        log = self._channels[connection.id].log
        messages = iter(payloads)
        for start in range(0, len(stamps_ns), HELD_MESSAGES):
            batch = stamps_ns[start : start + HELD_MESSAGES]
            with _signals_held():
                deque(map(log, islice(messages, len(batch)), batch), maxlen=0)
            self.file.check()

    def write_block(
        self, connection: Any, stamps_ns: np.ndarray, blob: bytes | memoryview, size: int
    ) -> None:
        """``stamps_ns.size`` messages of ``size`` bytes laid end to end in ``blob``: each a
        bytes copy cut in C (from ``bytes`` of the blob: the writer takes no views), then
        :meth:`write_many`."""
        whole = bytes(blob)
        ends = range(size, len(whole) + size, size)
        cut = map(whole.__getitem__, map(slice, range(0, len(whole), size), ends))
        self.write_many(connection, stamps_ns.tolist(), cut)

    def close(self, version: int, metadata: str) -> None:
        del version
        for channel in self._channels.values():
            channel.close()
        try:
            with _signals_held():
                self._writer.write_metadata('rosbag2', {'serialized_metadata': metadata})
                self._writer.close()
        except RuntimeError as error:  # foxglove's report of a failed write
            self.file.check()
            raise OSError(str(error)) from None
        finally:
            self.file.close()
        self.file.check()

    def abort(self) -> None:
        self.file.error = self.file.error or OSError('aborted')  # nothing more reaches it
        with suppress(RuntimeError), _signals_held():
            self._writer.close()
        self.file.close()


class _BlockMcapStorage:
    """rosbags' storage interface on :class:`~.mcap_blocks.BlockMcapWriter` (numpy chunks).

    The records of :class:`_CompiledMcapStorage` (header profile ``ros2``, one ``ros2msg``
    schema per type, channels with ``offered_qos_profiles`` and ``topic_type_hash``, 1 MiB
    chunks, message indexes, the ``rosbag2`` metadata record, the summary), with a block of
    fixed-size messages written as one numpy array, not a call per message.
    """

    def __init__(self, path: Path, compression: Compression) -> None:
        self.path = path / f'{path.name}.mcap'
        self._writer = BlockMcapWriter(self.path, compression=compression, library=LIBRARY)
        self._channels: dict[int, int] = {}

    def add_msgtype(self, connection: Any) -> None:
        """Schemas are written with their first channel."""

    def add_connection(self, connection: Any, offered_qos_profiles: str) -> None:
        definition = connection.msgdef
        self._channels[connection.id] = self._writer.add_channel(
            connection.topic,
            schema_name=connection.msgtype,
            schema_encoding='ros2msg' if definition.format.name == 'MSG' else 'ros2idl',
            schema_data=definition.data.encode(),
            message_encoding=connection.ext.serialization_format,
            metadata={
                'offered_qos_profiles': offered_qos_profiles,
                'topic_type_hash': connection.digest,
            },
        )

    def write(self, connection: Any, timestamp: int, data: bytes | memoryview) -> None:
        self._writer.write(self._channels[connection.id], timestamp, bytes(data))

    def write_many(
        self, connection: Any, stamps_ns: Iterable[int], payloads: Iterable[bytes | memoryview]
    ) -> None:
        self._writer.write_many(self._channels[connection.id], stamps_ns, map(bytes, payloads))

    def write_block(
        self, connection: Any, stamps_ns: np.ndarray, blob: bytes | memoryview, size: int
    ) -> None:
        self._writer.write_block(self._channels[connection.id], stamps_ns, blob, size)

    def close(self, version: int, metadata: str) -> None:
        del version
        self._writer.write_metadata('rosbag2', {'serialized_metadata': metadata})
        self._writer.close()

    def abort(self) -> None:
        self._writer.abort()


class _CompiledRosbag2Writer(_Rosbag2Writer):
    """:class:`_Rosbag2Writer` (same ``metadata.yaml``) on a writer without checkpoints:
    :class:`_BlockMcapStorage` (``engine='blocks'``) or foxglove-sdk's
    :class:`_CompiledMcapStorage` (``engine='foxglove'``: the reference the tests and
    ``bench/bench_replay.py`` compare it with)."""

    def __init__(self, path: Path, *, compression: Compression, engine: Engine = 'blocks') -> None:
        super().__init__(path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._compression = compression
        self._engine = engine
        #: The storage :meth:`open` makes (also ``self.storage``, rosbags' untyped slot).
        self._fast: _BlockMcapStorage | _CompiledMcapStorage

    def open(self) -> None:
        """Create the bag directory and the data file (as rosbags' ``Writer.open`` does)."""
        try:
            self.path.mkdir(mode=0o755, parents=True)
        except FileExistsError:
            raise WriterError(f'{self.path} exists already, not overwriting.') from None
        kind = _BlockMcapStorage if self._engine == 'blocks' else _CompiledMcapStorage
        self._fast = kind(self.path, self._compression)
        self.storage = cast(Any, self._fast)

    def checkpoint(self) -> None:
        raise WriterError('the compiled MCAP writer cannot checkpoint')

    def write_many(
        self, connection: Any, stamps_ns: Iterable[int], payloads: Iterable[bytes | memoryview]
    ) -> None:
        """Write messages of one connection as one block (the storage's ``write_many``).

        Raises
        ------
        ValueError
            Not as many stamps as payloads.
        """
        stamps = np.asarray(list(stamps_ns), dtype=np.int64)
        blocks = [bytes(data) for data in payloads]
        if len(blocks) != stamps.size:
            raise ValueError(f'{stamps.size} stamps for {len(blocks)} messages')
        self._fast.write_many(connection, stamps.tolist(), blocks)
        self._count(connection, stamps)

    def write_block(
        self, connection: Any, stamps_ns: np.ndarray, blob: bytes | memoryview, size: int
    ) -> None:
        """As :meth:`_Rosbag2Writer.write_block`, by the storage: one array (blocks), or each
        message a bytes copy cut in C (foxglove)."""
        self._fast.write_block(connection, stamps_ns, blob, size)
        self._count(connection, stamps_ns)

    def _count(self, connection: Any, stamps_ns: np.ndarray) -> None:
        if not stamps_ns.size:
            return
        self.counts[connection.id] += stamps_ns.size
        self.min_timestamp = min(self.min_timestamp, int(stamps_ns.min()))
        self.max_timestamp = max(self.max_timestamp, int(stamps_ns.max()))
