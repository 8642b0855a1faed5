"""An MCAP writer that builds each chunk whole with numpy: :class:`BlockMcapWriter`.

The records are those foxglove-sdk's compiled writer (mcap-rust) writes, in its order and
framing (the tests compare the two files record by record): header profile ``ros2``; chunks
of :data:`~mems_accel.io.bags.common.CHUNK_BYTES` uncompressed (a message goes into the open
chunk while the chunk holds at most that many bytes before it), each followed by one message
index per channel in it (by channel id, entries in write order); a channel's schema and
channel records in the chunk of its first message (just before it); metadata records outside
chunks; the data end with the CRC of the data section; a summary of schemas, channels,
statistics, chunk indexes, metadata indexes and summary offsets; and the footer with the
summary's CRC.

A block of messages of one size (what :meth:`~mems_accel.io.messages.OutputEncoder.encode_many`
makes) costs no Python per message: its message records are the rows of one ``uint8`` array
(opcode, length, channel id, sequence, log and publish time, then the data, as column views),
and its index entries two ``uint64`` columns, built in place in one chunk buffer that every
chunk reuses. Compression (lz4 frames, zstd), crc32 and the file writes release the GIL, so a
thread can simulate and encode the next block meanwhile.

The lz4 chunks differ from mcap-rust's in the frame only: no content checksum (the chunk
record's CRC covers the same bytes) and independent blocks, unless ``exact_lz4``; the records
inside are the same bytes.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO, Final

import lz4.frame
import numpy as np
import zstandard

from .common import CHUNK_BYTES, Compression

MAGIC: Final = b'\x89MCAP0\r\n'
_HEADER, _FOOTER, _SCHEMA, _CHANNEL, _MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
_CHUNK, _MESSAGE_INDEX, _CHUNK_INDEX, _STATISTICS = 0x06, 0x07, 0x08, 0x0B
_METADATA, _METADATA_INDEX, _SUMMARY_OFFSET, _DATA_END = 0x0C, 0x0D, 0x0E, 0x0F
#: Bytes of a message record before its data: opcode, length, channel id, sequence, log time,
#: publish time.
MESSAGE_HEAD: Final = 1 + 8 + 2 + 4 + 8 + 8
#: The compression names the chunk records carry.
COMPRESSION_NAMES: Final[dict[Compression, str]] = {'zstd': 'zstd', 'lz4': 'lz4', 'none': ''}
#: mcap-rust's levels: zstd 3 (its default), lz4 0 (fast).
ZSTD_LEVEL: Final = 3
#: Whether the lz4 frames' blocks refer to the previous block (mcap-rust's do). Independent
#: blocks compress faster and hardly worse (docs/benchmarks.md, Replay); the frame stays valid.
LZ4_BLOCK_LINKED: Final = False
#: Bytes the chunk buffer starts with beyond ``chunk_bytes`` (it grows for a larger message).
_SPARE: Final = 2**16


def _string(text: str) -> bytes:
    data = text.encode()
    return struct.pack('<I', len(data)) + data


def _map(entries: Mapping[str, str]) -> bytes:
    body = b''.join(_string(k) + _string(v) for k, v in sorted(entries.items()))
    return struct.pack('<I', len(body)) + body


def _record(opcode: int, body: bytes) -> bytes:
    return struct.pack('<BQ', opcode, len(body)) + body


def _compressor(
    compression: Compression, *, exact_lz4: bool = False
) -> Callable[[bytes | memoryview], bytes | memoryview]:
    """The chunk compressor; ``'none'`` gives the data back as it is (a view, not a copy)."""
    if compression == 'lz4':
        # mcap-rust's frames have a content checksum and linked blocks (lz4's defaults)
        checksum, linked = (True, True) if exact_lz4 else (False, LZ4_BLOCK_LINKED)
        return lambda data: lz4.frame.compress(
            data,
            compression_level=0,
            content_checksum=checksum,
            block_linked=linked,
            store_size=False,
        )
    if compression == 'zstd':
        return zstandard.ZstdCompressor(level=ZSTD_LEVEL, write_content_size=False).compress
    return lambda data: data


@dataclass(frozen=True)
class _Declared:
    topic: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes
    message_encoding: str
    metadata: Mapping[str, str]


@dataclass(frozen=True)
class _Channel:
    id: int
    schema_id: int
    topic: str
    encoding: str
    metadata: dict[str, str]

    def record(self) -> bytes:
        body = struct.pack('<HH', self.id, self.schema_id) + _string(self.topic)
        return _record(_CHANNEL, body + _string(self.encoding) + _map(self.metadata))


class _Chunk:
    """The open chunk: its records (uncompressed) in one buffer, reused from chunk to chunk
    (fresh pages cost more than the copy into them), its time bounds, index per channel."""

    def __init__(self, capacity: int) -> None:
        self.buffer = np.empty(capacity, dtype=np.uint8)
        self.size = 0
        self.start_ns = -1
        self.end_ns = -1
        #: channel id -> blocks of (log time, offset) rows [uint64]
        self.index: dict[int, list[np.ndarray]] = {}

    def reserve(self, count: int) -> np.ndarray:
        """The next ``count`` bytes of the chunk, to be filled (the buffer grows if needed)."""
        end = self.size + count
        if end > self.buffer.size:
            grown = np.empty(max(end, 2 * self.buffer.size), dtype=np.uint8)
            grown[: self.size] = self.buffer[: self.size]
            self.buffer = grown
        view = self.buffer[self.size : end]
        self.size = end
        return view

    def add(self, data: bytes) -> None:
        """Append records."""
        self.reserve(len(data))[:] = np.frombuffer(data, dtype=np.uint8)

    def data(self) -> memoryview:
        """The records so far (a view of the buffer: valid until :meth:`clear`)."""
        return self.buffer[: self.size].data

    def clear(self) -> None:
        """Empty, for the next chunk (the buffer stays)."""
        self.size = 0
        self.start_ns = self.end_ns = -1
        self.index = {}


class BlockMcapWriter:
    """Writes one MCAP file: messages one at a time (:meth:`write`) or as blocks.

    Parameters
    ----------
    path
        The file to create (it must not exist).
    compression
        Chunk compression: ``'lz4'``, ``'zstd'`` or ``'none'``.
    library
        The header's ``library``.
    chunk_bytes
        A message goes into the open chunk while it holds at most this many bytes [bytes].
    exact_lz4
        lz4 frames as mcap-rust writes them (content checksum, linked blocks): the chunks
        are then foxglove-sdk's byte for byte. By default the frames have no content
        checksum (the chunk record's CRC covers the same bytes) and independent blocks,
        which compress faster (docs/benchmarks.md, Replay).

    Raises
    ------
    OSError
        From the file (exists, disk full): the file is then incomplete.
    """

    def __init__(
        self,
        path: Path,
        *,
        compression: Compression,
        library: str,
        chunk_bytes: int = CHUNK_BYTES,
        exact_lz4: bool = False,
    ) -> None:
        self._file: BinaryIO = path.open('xb')
        self._compress = _compressor(compression, exact_lz4=exact_lz4)
        self._compression = COMPRESSION_NAMES[compression]
        self._chunk_bytes = chunk_bytes
        self._position = 0
        self._crc = 0
        self._declared: list[_Declared] = []
        self._ids: dict[int, int] = {}  # handle -> channel id, from its first message on
        self._schemas: dict[str, tuple[int, bytes]] = {}  # name -> (id, record), as written
        self._channels: dict[int, _Channel] = {}  # id -> channel, as written
        self._sequence: dict[int, int] = {}
        self._counts: dict[int, int] = {}
        self._chunk = _Chunk(chunk_bytes + _SPARE)
        self._chunk_indexes: list[bytes] = []
        self._metadata_indexes: list[bytes] = []
        self._start_ns = -1
        self._end_ns = -1
        self._emit(MAGIC + _record(_HEADER, _string('ros2') + _string(library)))

    def _emit(self, data: bytes | memoryview) -> None:
        self._file.write(data)
        self._crc = zlib.crc32(data, self._crc)
        self._position += len(data)

    def add_channel(
        self,
        topic: str,
        *,
        schema_name: str,
        schema_encoding: str,
        schema_data: bytes,
        message_encoding: str,
        metadata: Mapping[str, str],
    ) -> int:
        """Declare a channel; the handle to write it by (0, 1, ...).

        Its records are written with its first message, and it takes the next channel id
        then (1, 2, ... in the order of first messages), its schema the next schema id unless
        a channel of that schema came first (as foxglove-sdk numbers them).
        """
        self._declared.append(
            _Declared(topic, schema_name, schema_encoding, schema_data, message_encoding, metadata)
        )
        return len(self._declared) - 1

    def _first(self, handle: int) -> int:
        """Number the channel (and its schema), and put their records in the open chunk."""
        declared = self._declared[handle]
        if declared.schema_name not in self._schemas:
            schema_id = len(self._schemas) + 1
            body = struct.pack('<H', schema_id) + _string(declared.schema_name)
            body += _string(declared.schema_encoding)
            body += struct.pack('<I', len(declared.schema_data)) + declared.schema_data
            self._schemas[declared.schema_name] = (schema_id, _record(_SCHEMA, body))
            self._chunk.add(self._schemas[declared.schema_name][1])
        channel_id = len(self._channels) + 1
        channel = _Channel(
            channel_id,
            self._schemas[declared.schema_name][0],
            declared.topic,
            declared.message_encoding,
            dict(declared.metadata),
        )
        self._channels[channel_id] = channel
        self._chunk.add(channel.record())
        self._ids[handle] = channel_id
        self._sequence[channel_id] = 0
        self._counts[channel_id] = 0
        return channel_id

    def write(self, handle: int, stamp_ns: int, data: bytes) -> None:
        """One message at log (and publish) time ``stamp_ns`` [int ns]."""
        self.write_many(handle, [stamp_ns], [data])

    def write_many(self, handle: int, stamps_ns: Iterable[int], payloads: Iterable[bytes]) -> None:
        """Messages of one channel in order: runs of one size go as blocks."""
        run: list[bytes] = []
        times: list[int] = []
        for stamp, data in zip(stamps_ns, payloads, strict=True):
            if run and len(data) != len(run[0]):
                self._block_of(handle, times, run)
                run, times = [], []
            run.append(bytes(data))
            times.append(stamp)
        if run:
            self._block_of(handle, times, run)

    def _block_of(self, handle: int, times: list[int], run: list[bytes]) -> None:
        self.write_block(handle, np.array(times, dtype=np.int64), b''.join(run), len(run[0]))

    def write_block(
        self, handle: int, stamps_ns: np.ndarray, blob: bytes | memoryview, size: int
    ) -> None:
        """``stamps_ns.size`` messages of ``size`` bytes each, laid end to end in ``blob``."""
        count = int(stamps_ns.size)
        if not count:
            return
        channel_id = self._ids.get(handle) or self._first(handle)
        data = np.frombuffer(blob, dtype=np.uint8).reshape(count, size)
        stamps = np.asarray(stamps_ns, dtype=np.int64)
        record = MESSAGE_HEAD + size
        head = np.frombuffer(struct.pack('<BQH', _MESSAGE, record - 9, channel_id), np.uint8)
        chunk = self._chunk
        done = 0
        while done < count:
            if chunk.size > self._chunk_bytes:
                self._finish_chunk()
            # Message k of the rest goes in while the chunk holds <= chunk_bytes before it.
            room = (self._chunk_bytes - chunk.size) // record + 1
            take = min(room, count - done)
            part = slice(done, done + take)
            start = chunk.size
            # The records are built in place in the chunk's buffer (the payloads copied once).
            rows = chunk.reserve(take * record).reshape(take, record)
            rows[:, : head.size] = head
            sequence = self._sequence[channel_id]
            rows[:, 11:15].view('<u4')[:, 0] = np.arange(
                sequence + 1, sequence + 1 + take, dtype=np.uint32
            )
            times = rows[:, 15:31].view('<u8')
            times[:, 0] = stamps[part]
            times[:, 1] = stamps[part]
            rows[:, MESSAGE_HEAD:] = data[part]
            entries = np.empty((take, 2), dtype='<u8')
            entries[:, 0] = stamps[part]
            entries[:, 1] = start + record * np.arange(take, dtype=np.uint64)
            chunk.index.setdefault(channel_id, []).append(entries)
            first, last = int(stamps[part].min()), int(stamps[part].max())
            chunk.start_ns = first if chunk.start_ns < 0 else min(chunk.start_ns, first)
            chunk.end_ns = max(chunk.end_ns, last)
            self._sequence[channel_id] = sequence + take
            self._counts[channel_id] += take
            done += take
        first, last = int(stamps.min()), int(stamps.max())
        self._start_ns = first if self._start_ns < 0 else min(self._start_ns, first)
        self._end_ns = max(self._end_ns, last)

    def _finish_chunk(self) -> None:
        """Compress and write the open chunk and its message indexes (if it holds anything)."""
        chunk = self._chunk
        if not chunk.size:
            return
        data = chunk.data()
        compressed = self._compress(data)
        start = self._position
        start_ns, end_ns = max(chunk.start_ns, 0), max(chunk.end_ns, 0)
        head = struct.pack('<QQQI', start_ns, end_ns, len(data), zlib.crc32(data))
        head += _string(self._compression) + struct.pack('<Q', len(compressed))
        self._emit(struct.pack('<BQ', _CHUNK, len(head) + len(compressed)) + head)
        self._emit(compressed)
        chunk_length = self._position - start
        offsets = b''
        index_start = self._position
        for channel_id in sorted(chunk.index):
            entries = np.concatenate(chunk.index[channel_id])
            body = struct.pack('<HI', channel_id, entries.nbytes) + entries.tobytes()
            offsets += struct.pack('<HQ', channel_id, self._position)
            self._emit(_record(_MESSAGE_INDEX, body))
        body = struct.pack('<QQQQ', start_ns, end_ns, start, chunk_length)
        body += struct.pack('<I', len(offsets)) + offsets
        body += struct.pack('<Q', self._position - index_start) + _string(self._compression)
        body += struct.pack('<QQ', len(compressed), len(data))
        self._chunk_indexes.append(_record(_CHUNK_INDEX, body))
        chunk.clear()

    def write_metadata(self, name: str, metadata: Mapping[str, str]) -> None:
        """A metadata record (outside chunks), indexed in the summary."""
        self._finish_chunk()
        start = self._position
        record = _record(_METADATA, _string(name) + _map(metadata))
        self._emit(record)
        body = struct.pack('<QQ', start, len(record)) + _string(name)
        self._metadata_indexes.append(_record(_METADATA_INDEX, body))

    def close(self) -> None:
        """Finish the open chunk, write the data end, the summary and the footer; close."""
        self._finish_chunk()
        self._emit(_record(_DATA_END, struct.pack('<I', self._crc)))
        summary_start = self._position
        groups: list[tuple[int, list[bytes]]] = [
            (_SCHEMA, [record for _, record in sorted(self._schemas.values())]),
            (_CHANNEL, [channel.record() for channel in self._channels.values()]),
            (_STATISTICS, [self._statistics()]),
            (_CHUNK_INDEX, self._chunk_indexes),
            (_METADATA_INDEX, self._metadata_indexes),
        ]
        summary = b''
        offsets = b''
        for opcode, records in groups:
            if records:
                group = b''.join(records)
                offsets += _record(
                    _SUMMARY_OFFSET,
                    struct.pack('<BQQ', opcode, summary_start + len(summary), len(group)),
                )
                summary += group
        offset_start = summary_start + len(summary)
        summary += offsets
        footer = struct.pack('<BQQQ', _FOOTER, 20, summary_start, offset_start)
        crc = zlib.crc32(summary + footer)
        self._file.write(summary + footer + struct.pack('<I', crc) + MAGIC)
        self._file.close()

    def _statistics(self) -> bytes:
        counts = b''.join(struct.pack('<HQ', c, n) for c, n in sorted(self._counts.items()))
        body = struct.pack(
            '<QHIIIIQQ',
            sum(self._counts.values()),
            len(self._schemas),
            len(self._channels),
            0,
            len(self._metadata_indexes),
            len(self._chunk_indexes),
            max(self._start_ns, 0),
            max(self._end_ns, 0),
        )
        return _record(_STATISTICS, body + struct.pack('<I', len(counts)) + counts)

    def abort(self) -> None:
        """Close the file as it is (incomplete)."""
        self._file.close()
