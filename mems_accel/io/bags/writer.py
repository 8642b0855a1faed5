"""Writing a bag: :class:`BagWriter`, which publishes ``<out>`` only once it is complete.

The bag is written as ``<out>.partial/<name>`` by one storage backend
(:mod:`mems_accel.io.bags.storage`) and moved to ``<out>`` when it is closed complete, so an
interrupted or failed write never leaves output that looks finished.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterable, Mapping
from contextlib import suppress
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from rosbags.rosbag2 import WriterError

from .common import (
    _PLUGINS,
    _STORAGE_ERRORS,
    COMPRESSIONS,
    DEFAULT_COMPRESSION,
    ENGINES,
    RELIABLE,
    TYPESTORE,
    BagError,
    Compression,
    Engine,
    Storage,
)
from .storage import (
    _CompiledRosbag2Writer,
    _Rosbag2Writer,
)


class BagWriter:
    """Writes one bag; use as a context manager (``with BagWriter(...) as bag:``).

    Parameters
    ----------
    path
        The bag directory to create.
    storage
        ``'mcap'`` (default) or ``'sqlite3'``.
    force
        Replace an existing ``path`` (only once the new bag is complete), and the debris
        ``<path>.partial`` of an interrupted write.
    custom
        Custom data: key -> JSON-serializable value.
    keep_on_failure
        When the storage fails to finish the bag, keep ``<path>.partial`` (readable up to the
        last :meth:`checkpoint`) instead of deleting it: for recordings, which cannot be made
        again.
    compiled
        MCAP: write with a fast writer without :meth:`checkpoint` (``engine``) instead of
        rosbags' (checkpoints). For bags that can be made again (replay, scenario).
    engine
        That writer: ``'blocks'`` (default; chunks built whole with numpy,
        :mod:`~mems_accel.io.bags.mcap_blocks`) or ``'foxglove'`` (foxglove-sdk's compiled
        writer, a call per message; the reference of the tests and the benchmark).
    compression
        Chunk compression of the compiled writer: ``'zstd'``, ``'lz4'`` or ``'none'``
        (default :data:`DEFAULT_COMPRESSION`). rosbags' writer writes uncompressed chunks:
        anything but ``'none'`` (or None) is refused there.

    Topic names are stored as given: the tools give fully qualified names (:func:`qualify`).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        storage: Storage = 'mcap',
        force: bool = False,
        custom: Mapping[str, object] | None = None,
        keep_on_failure: bool = False,
        compiled: bool = False,
        compression: Compression | None = None,
        engine: Engine = 'blocks',
    ) -> None:
        self.path = Path(path)
        self._keep_on_failure = keep_on_failure
        if self.path.exists() and not force:
            raise BagError(f'{self.path}: exists (use --force to replace it)')
        if storage not in _PLUGINS:
            raise BagError(f'storage {storage!r} is not one of mcap, sqlite3')
        if compression is not None and compression not in COMPRESSIONS:
            raise BagError(f'compression {compression!r} is not one of {", ".join(COMPRESSIONS)}')
        if engine not in ENGINES:
            raise BagError(f'engine {engine!r} is not one of {", ".join(ENGINES)}')
        self.compiled = compiled and storage == 'mcap'
        if not self.compiled and compression not in (None, 'none'):
            raise BagError(f'compression {compression} needs the compiled MCAP writer (mcap)')
        #: Holds the bag while it is written: ``<path>.partial/<name>``.
        self._partial = self.path.with_name(self.path.name + '.partial')
        if self._partial.exists():
            if not force:
                raise BagError(
                    f'{self._partial}: left by an interrupted write (remove it, or use --force)'
                )
            shutil.rmtree(self._partial)
        self._writer: _Rosbag2Writer
        if self.compiled:
            self._writer = _CompiledRosbag2Writer(
                self._partial / self.path.name,
                compression=compression or DEFAULT_COMPRESSION,
                engine=engine,
            )
        else:
            self._writer = _Rosbag2Writer(
                self._partial / self.path.name, version=9, storage_plugin=_PLUGINS[storage]
            )
        self._connections: dict[str, Any] = {}
        self._custom = dict(custom or {})
        self._open = False

    def __enter__(self) -> BagWriter:
        try:
            self._writer.open()
        except (WriterError, OSError) as error:
            raise BagError(f'{self.path}: cannot write: {error}') from None
        self._open = True
        for key, value in self._custom.items():
            self.set_custom(key, value)
        return self

    def set_custom(self, key: str, value: object) -> None:
        """Set (or replace) one custom-data entry; any time before the bag is closed."""
        self._writer.set_custom_data(key, json.dumps(value, sort_keys=True))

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
        """Write serialized ``data`` on ``topic`` at bag time ``stamp_ns``.

        Raises
        ------
        BagError
            The storage refused the write (disk full, I/O error).
        """
        try:
            self._writer.write(self._connections[topic], stamp_ns, data)
        except _STORAGE_ERRORS as error:
            raise self._cannot_write(error) from None

    def write_many(
        self, topic: str, stamps_ns: Iterable[int], payloads: Iterable[bytes | memoryview]
    ) -> None:
        """Write many serialized messages of one topic (raises like :meth:`write`)."""
        try:
            self._writer.write_many(self._connections[topic], stamps_ns, payloads)
        except ValueError as error:
            raise BagError(f'{topic}: {error}') from None
        except _STORAGE_ERRORS as error:
            raise self._cannot_write(error) from None

    def write_block(
        self, topic: str, stamps_ns: np.ndarray, blob: bytes | memoryview, size: int
    ) -> None:
        """Write ``stamps_ns.size`` messages of ``size`` bytes each, laid end to end in ``blob``.

        What :meth:`~mems_accel.io.messages.OutputEncoder.encode_many` makes: message i is
        ``blob[i * size : (i + 1) * size]`` at bag time ``stamps_ns[i]`` [int ns]. Raises
        like :meth:`write`.
        """
        if len(blob) != size * stamps_ns.size:
            raise BagError(f'{topic}: {len(blob)} bytes are not {stamps_ns.size} x {size}')
        try:
            self._writer.write_block(self._connections[topic], stamps_ns, blob, size)
        except _STORAGE_ERRORS as error:
            raise self._cannot_write(error) from None

    def checkpoint(self) -> None:
        """Make everything written so far survive a crash of this process.

        The data goes into the file (MCAP: the open chunk is closed and flushed; sqlite3: the
        transaction is committed) and ``<path>.partial/<name>/metadata.yaml`` describes it, so
        a bag killed with SIGKILL is readable there as it is, short of what came after the last
        checkpoint. (Page cache, not fsync: a power cut may lose more.)

        Raises
        ------
        BagError
            The storage refused the write, or the bag is written by the compiled writer
            (``compiled=True``), which cannot checkpoint.
        """
        if self.compiled:
            raise BagError(f'{self.path}: the compiled MCAP writer cannot checkpoint')
        try:
            self._writer.checkpoint()
        except _STORAGE_ERRORS as error:
            raise self._cannot_write(error) from None

    def abandon(self) -> Path:
        """Stop writing but keep what the last :meth:`checkpoint` made readable; its path."""
        if self._open:
            self._open = False
            self._abort()
        return self._partial / self.path.name

    def _abort(self) -> None:
        """Let go of the storage without finishing it (it may be failing: errors are moot)."""
        with suppress(*_STORAGE_ERRORS):
            self._writer.abort()

    def _discard(self) -> None:
        """Drop the unfinished bag."""
        self._abort()
        shutil.rmtree(self._partial, ignore_errors=True)

    def _cannot_write(self, error: BaseException) -> BagError:
        reason = getattr(error, 'strerror', None) or str(error).splitlines()[0]
        return BagError(f'{self.path}: cannot write: {reason}')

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
        if not complete:
            self._discard()
            return
        try:
            self._writer.close()
        except _STORAGE_ERRORS as error:
            failure = self._cannot_write(error)
            if not self._keep_on_failure:
                self._discard()
                raise failure from None
            self._abort()
            kept = self._partial / self.path.name
            raise BagError(f'{failure}; kept up to the last checkpoint: {kept}') from None
        if self.path.exists():
            shutil.rmtree(self.path)
        (self._partial / self.path.name).rename(self.path)
        self._partial.rmdir()
