"""The compiled MCAP writers against rosbags' writer: same bag, every reader.

Every bag the block writer (chunks built whole with numpy, the default) makes here (replay
outputs with commands, a scenario, each chunk compression) is read back by rosbags (AnyReader
with the Jazzy typestore and with the definitions embedded in the file) and by the ``mcap`` +
``mcap-ros2-support`` readers (what Foxglove uses), and compared message for message with the
bag rosbags' writer makes of the same input; and record by record with the file foxglove-sdk's
compiled writer (the previous path) makes of it. The rosbag2 conventions are checked record by
record.
"""

from __future__ import annotations

import functools
import math
import os
import signal
import struct
import subprocess
import sys
import zlib
from pathlib import Path
from typing import Any

import lz4.frame
import numpy as np
import pytest
import yaml
import zstandard
from mcap.reader import make_reader
from mcap.records import Chunk, ChunkIndex, DataEnd, Footer, Header, Metadata, MetadataIndex
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
from support import indexed_messages

from mems_accel.config.params import NodeSettings, SensorParams
from mems_accel.io.bags import TYPESTORE, BagError, BagReader, BagWriter, storage
from mems_accel.io.bags.mcap_blocks import BlockMcapWriter
from mems_accel.io.bags.storage import _signals_held
from mems_accel.io.messages import OUTPUT_TYPES, OutputEncoder, output_types
from mems_accel.io.replay import replay
from mems_accel.readout.chain import Readings

BIN = Path(sys.executable).parent
COMPRESSION_NAMES = {'zstd': 'zstd', 'lz4': 'lz4', 'none': ''}
#: A single-sided open-loop device's outputs, then its input.
OUTPUTS = tuple(f'/imu1/{topic}' for topic in output_types('single', readout_mode='open_loop'))
TOPICS = (*OUTPUTS, '/imu1/accel_cmd')
#: The 0.02 s step scenario: one command a millisecond, both ends included.
COMMANDS = 21
#: Output samples of its replay at 200 kHz: the grid over 0.02 s, both ends included.
SAMPLES = 4001


def _scenario(path: Path, *extra: str) -> Path:
    subprocess.run(
        [str(BIN / 'scenario'), 'step', '--out', str(path), '--duration', '0.02', *extra],
        check=True,
        capture_output=True,
        timeout=60,
    )
    return path


@pytest.fixture(scope='module')
def bags(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A scenario's commands replayed at 200 kHz by each writer (4001 samples, 3 topics):
    rosbags', the block writer and foxglove-sdk's (``fox_``) with each compression."""
    work = tmp_path_factory.mktemp('compiled')
    source = _scenario(work / 'step', '--namespace', '/imu1')
    made = {}
    for name, options in (
        ('rosbags', {'compiled': False}),
        ('zstd', {'compression': 'zstd'}),
        ('lz4', {'compression': 'lz4'}),
        ('lz4_exact', {'compression': 'lz4'}),
        ('none', {'compression': 'none'}),
        ('fox_zstd', {'compression': 'zstd', 'engine': 'foxglove'}),
        ('fox_lz4', {'compression': 'lz4', 'engine': 'foxglove'}),
        ('fox_none', {'compression': 'none', 'engine': 'foxglove'}),
    ):
        made[name] = work / name
        with pytest.MonkeyPatch.context() as patch:
            if name == 'lz4_exact':  # the block writer's lz4 frames as mcap-rust's
                exact = functools.partial(BlockMcapWriter, exact_lz4=True)
                patch.setattr(storage, 'BlockMcapWriter', exact)
            replay(
                source,
                made[name],
                params=SensorParams(),
                settings=NodeSettings(),
                rate_hz=2e5,
                namespace='/imu1',
                **options,  # type: ignore[arg-type]
            )
    return made


def _raw(path: Path) -> list[tuple[str, int, bytes]]:
    with BagReader(path) as reader:
        return [(topic, stamp, bytes(data)) for topic, stamp, data in reader.raw(reader.topics)]


def _fields(message: Any) -> tuple[int, int, str, tuple[float, ...]]:
    """Header and every float of an output or command message, read the same in any library."""
    header = message.header
    if hasattr(message, 'vector'):
        values = [message.vector]
    elif hasattr(message, 'linear_acceleration'):
        values = [message.orientation, message.angular_velocity, message.linear_acceleration]
        values += [
            np.asarray(message.linear_acceleration_covariance, dtype=float),
            np.asarray(message.orientation_covariance, dtype=float),
        ]
    else:
        values = [message.accel.linear, message.accel.angular]
    floats: list[float] = []
    for value in values:
        if isinstance(value, np.ndarray):
            floats += value.tolist()
        else:
            floats += [float(getattr(value, a)) for a in ('x', 'y', 'z', 'w') if hasattr(value, a)]
    return int(header.stamp.sec), int(header.stamp.nanosec), str(header.frame_id), tuple(floats)


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_same_messages_as_rosbags_writer_in_every_reader(
    bags: dict[str, Path], compression: str
) -> None:
    reference = _raw(bags['rosbags'])
    counts = {t: sum(1 for topic, _, _ in reference if topic == t) for t in TOPICS}
    assert counts == {**dict.fromkeys(OUTPUTS, SAMPLES), '/imu1/accel_cmd': COMMANDS}
    assert _raw(bags[compression]) == reference  # rosbags, raw: same order, times and bytes
    expected = [
        (topic, stamp, _fields(TYPESTORE.deserialize_cdr(data, _type(topic))))
        for topic, stamp, data in reference
    ]
    for typestore in (get_typestore(Stores.ROS2_JAZZY), None):  # None: embedded definitions
        with AnyReader([bags[compression]], default_typestore=typestore) as reader:
            read = [
                (c.topic, stamp, _fields(reader.deserialize(data, c.msgtype)))
                for c, stamp, data in reader.messages()
            ]
        assert sorted(read) == sorted(expected)
    in_file = {
        name: _mcap_messages(bags[name] / f'{name}.mcap') for name in ('rosbags', compression)
    }
    assert in_file[compression] == in_file['rosbags']  # in the files' own order, as written
    assert sorted(in_file[compression]) == sorted(expected)


def _mcap_messages(path: Path) -> list[tuple[str, int, tuple[int, int, str, tuple[float, ...]]]]:
    """(topic, log time, fields) in file order, by the ``mcap`` + ``mcap-ros2-support`` reader."""
    with path.open('rb') as stream:
        mcap = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert all(m.publish_time == m.log_time for _, _, m in mcap.iter_messages())
        return [
            (m.channel.topic, m.message.log_time, _fields(m.decoded_message))
            for m in mcap.iter_decoded_messages(log_time_order=False)
        ]


def _type(topic: str) -> str:
    return {**OUTPUT_TYPES, 'accel_cmd': 'geometry_msgs/msg/AccelStamped'}[
        topic.removeprefix('/imu1/')
    ]


def _records(path: Path) -> list[Any]:
    """The file's records in order, each chunk as (its header fields, its records
    decompressed, its compressed bytes); chunk CRCs checked."""
    found: list[Any] = []
    with path.open('rb') as stream:
        for record in StreamReader(stream, skip_magic=False, emit_chunks=True).records:
            if isinstance(record, Chunk):
                data = record.data
                if record.compression == 'lz4':
                    data = lz4.frame.decompress(data)
                elif record.compression == 'zstd':
                    data = zstandard.ZstdDecompressor().decompress(
                        data, max_output_size=record.uncompressed_size
                    )
                assert len(data) == record.uncompressed_size
                assert zlib.crc32(data) == record.uncompressed_crc
                head = (record.message_start_time, record.message_end_time, record.compression)
                found.append((head, data, record.data))
            else:
                found.append(record)
    return found


def _offsetless(record: Any) -> Any:
    """A record without what depends on where the file's records start (file offsets)."""
    if isinstance(record, ChunkIndex):
        return (
            record.message_start_time,
            record.message_end_time,
            sorted(record.message_index_offsets),
            record.message_index_length,
            record.compression,
            record.uncompressed_size,
        )
    if isinstance(record, (MetadataIndex, Footer, DataEnd)) or type(record).__name__ in (
        'SummaryOffset',
    ):
        return type(record).__name__
    return record


#: The FLG byte of an lz4 frame (its fifth byte): version 01, then block independence (0x20)
#: and content checksum (0x04) set or not.
LZ4_FLAGS = {'lz4': 0x40 | 0x20, 'lz4_exact': 0x40 | 0x04}


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'lz4_exact', 'none'])
def test_the_block_writer_frames_and_indexes_as_foxglove_sdk(
    bags: dict[str, Path], compression: str
) -> None:
    """Record by record the file foxglove-sdk writes, but for the header's library, the file
    name in the rosbag2 metadata and so the offsets; every chunk's records byte for byte
    (decompressed), and its compressed bytes too uncompressed and with ``exact_lz4``; by
    default the lz4 frames have independent blocks and no content checksum, zstd is another
    build. Every offset and CRC is checked."""
    reference = f'fox_{compression.removesuffix("_exact")}'
    new_path, old_path = (bags[n] / f'{n}.mcap' for n in (compression, reference))
    new, old = _records(new_path), _records(old_path)
    assert len(new) == len(old) and sum(isinstance(r, tuple) for r in new) >= 2
    for mine, theirs in zip(new, old, strict=True):
        if isinstance(mine, tuple):
            assert mine[:2] == theirs[:2]  # the chunk's times, compression and records
            if compression in ('none', 'lz4_exact'):
                assert mine[2] == theirs[2]
            if compression.startswith('lz4'):
                assert (mine[2][4], theirs[2][4]) == (LZ4_FLAGS[compression], 0x44)
        elif isinstance(mine, Header):
            assert (mine.profile, theirs.profile) == ('ros2', 'ros2')
            assert mine.library == 'mems_accel' and 'foxglove' in theirs.library
        elif isinstance(mine, Metadata):
            text = theirs.metadata['serialized_metadata'].replace(f'{reference}.', '')
            assert mine.metadata['serialized_metadata'].replace(f'{compression}.', '') == text
        else:
            assert _offsetless(mine) == _offsetless(theirs)
    _check_offsets_and_crcs(new_path)
    assert indexed_messages(new_path) == indexed_messages(old_path)


def test_the_block_writer_cuts_mixed_messages_into_chunks_as_foxglove_sdk(tmp_path: Path) -> None:
    """Messages one at a time (one larger than a chunk), runs of several sizes, blocks that
    span chunks, three topics interleaved (one declared and never written): the same records
    as foxglove-sdk's."""
    rng = np.random.default_rng(7)
    made = {}
    for engine in ('blocks', 'foxglove'):
        rng = np.random.default_rng(7)
        path = tmp_path / engine
        with BagWriter(path, compiled=True, engine=engine) as bag:  # type: ignore[arg-type]
            for topic in ('/a', '/b', '/unused', '/c'):
                bag.add_topic(topic, OUTPUT_TYPES['displacement'])
            stamp = 0
            for step in range(40):
                topic = ('/a', '/b', '/c')[step % 3]
                count = int(rng.integers(1, 3000))
                sizes = rng.integers(40, 400, size=count) if step % 4 == 0 else None
                stamps = stamp + np.arange(count, dtype=np.int64) * 7
                stamp = int(stamps[-1]) + 1
                if sizes is not None:
                    payloads = [rng.bytes(int(n)) for n in sizes]
                    bag.write_many(topic, stamps.tolist(), payloads)
                elif step % 4 == 1:  # once a message larger than a chunk's buffer
                    bag.write(topic, int(stamps[0]), rng.bytes(1_200_000 if step == 21 else 100))
                else:
                    size = int(rng.integers(20, 600))
                    bag.write_block(topic, stamps, rng.bytes(size * count), size)
        made[engine] = path / f'{engine}.mcap'
    new, old = _records(made['blocks']), _records(made['foxglove'])
    assert sum(isinstance(r, tuple) for r in new) >= 10
    assert [
        r[1] if isinstance(r, tuple) else _offsetless(r)
        for r in new[1:]
        if not isinstance(r, Metadata)
    ] == [
        r[1] if isinstance(r, tuple) else _offsetless(r)
        for r in old[1:]
        if not isinstance(r, Metadata)
    ]
    _check_offsets_and_crcs(made['blocks'])
    assert indexed_messages(made['blocks']) == indexed_messages(made['foxglove'])


def _check_offsets_and_crcs(path: Path) -> None:
    """The footer, summary offsets, chunk and metadata indexes point at their records; the
    data section's and the summary's CRCs are right."""
    data = path.read_bytes()

    def at(offset: int) -> tuple[int, int]:
        return data[offset], struct.unpack_from('<Q', data, offset + 1)[0]

    records = _records(path)
    footer = records[-1]
    assert isinstance(footer, Footer) and data.endswith(b'\x89MCAP0\r\n')
    end = len(data) - 8 - 29  # the footer record: 1 + 8 + 20 bytes
    assert zlib.crc32(data[footer.summary_start : end + 25]) == footer.summary_crc
    (data_end,) = [r for r in records if isinstance(r, DataEnd)]
    assert zlib.crc32(data[: footer.summary_start - 13]) == data_end.data_section_crc
    for index in [r for r in records if isinstance(r, ChunkIndex)]:
        assert at(index.chunk_start_offset) == (0x06, index.chunk_length - 9)
        for channel, offset in index.message_index_offsets.items():
            assert data[offset] == 0x07
            assert struct.unpack_from('<H', data, offset + 9)[0] == channel
    for index in [r for r in records if isinstance(r, MetadataIndex)]:
        assert at(index.offset) == (0x0C, index.length - 9)
    for offset in [r for r in records if type(r).__name__ == 'SummaryOffset']:
        assert data[offset.group_start] == offset.group_opcode


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_rosbag2_conventions_record_by_record(bags: dict[str, Path], compression: str) -> None:
    bag = bags[compression]
    for made in (bag, bags['rosbags']):  # written by libyaml's emitter: PyYAML's own text
        text = (made / 'metadata.yaml').read_text()
        assert text == yaml.dump(yaml.safe_load(text), Dumper=yaml.SafeDumper)
    metadata = yaml.safe_load((bag / 'metadata.yaml').read_text())
    old = yaml.safe_load((bags['rosbags'] / 'metadata.yaml').read_text())
    info, old_info = metadata['rosbag2_bagfile_information'], old['rosbag2_bagfile_information']
    full_info = dict(info)
    assert info['relative_file_paths'] == [f'{compression}.mcap']
    for key in ('relative_file_paths', 'files'):
        del info[key], old_info[key]
    assert metadata == old  # metadata.yaml as rosbags' path writes it, but for the file name
    assert info['ros_distro'] == 'jazzy' and info['version'] == 9
    assert info['compression_format'] == '' and info['compression_mode'] == ''  # chunk-level
    with (bag / f'{compression}.mcap').open('rb') as stream:
        mcap = make_reader(stream)
        header = mcap.get_header()
        summary = mcap.get_summary()
        records = list(mcap.iter_metadata())
    assert header.profile == 'ros2'
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == len(OUTPUTS) * SAMPLES + COMMANDS
    topics = {c.topic: c for c in summary.channels.values()}
    assert sorted(topics) == sorted(TOPICS)
    for topic, channel in topics.items():
        msgtype = _type(topic)
        schema = summary.schemas[channel.schema_id]
        assert (schema.name, schema.encoding) == (msgtype, 'ros2msg')
        full, _ = TYPESTORE.generate_msgdef(msgtype, ros_version=2)
        assert schema.data.decode() == full  # the full definition, dependencies included
        assert channel.message_encoding == 'cdr'
        assert channel.metadata['topic_type_hash'] == TYPESTORE.hash_rihs01(msgtype)
        qos = yaml.safe_load(channel.metadata['offered_qos_profiles'])
        assert qos[0]['reliability'] == 'reliable' and qos[0]['depth'] == 1000
    # Chunks of 1 MiB uncompressed (the messages are about 2.1 MB): compressed as asked,
    # indexed in the summary, each followed by message indexes of its channels.
    assert len(summary.chunk_indexes) >= 2
    for chunk in summary.chunk_indexes:
        assert chunk.compression == COMPRESSION_NAMES[compression]
        assert chunk.message_index_offsets
    # The rosbag2 metadata record: what metadata.yaml holds, as rosbag2 serializes it.
    (record,) = [r for r in records if r.name == 'rosbag2']
    serialized = record.metadata['serialized_metadata']
    assert yaml.safe_load(serialized) == full_info
    assert serialized == yaml.dump(full_info, Dumper=yaml.SafeDumper).strip()


def test_compression_sizes_order(bags: dict[str, Path]) -> None:
    size = {name: (bags[name] / f'{name}.mcap').stat().st_size for name in ('zstd', 'lz4', 'none')}
    old = (bags['rosbags'] / 'rosbags.mcap').stat().st_size
    assert size['zstd'] < size['lz4'] < size['none']
    # No compression: the same records as rosbags' writer, give or take the summary's extras.
    assert math.isclose(size['none'], old, rel_tol=0.02)


def test_scenario_bags_agree_and_sqlite3_is_rosbags(tmp_path: Path) -> None:
    compiled = _scenario(tmp_path / 'compiled', '--compression', 'zstd')
    sqlite = _scenario(tmp_path / 'sqlite', '--storage', 'sqlite3')
    assert (sqlite / 'sqlite.db3').is_file()
    assert _raw(compiled) == _raw(sqlite) and len(_raw(sqlite)) == COMMANDS
    done = subprocess.run(
        [
            str(BIN / 'scenario'),
            'step',
            '--out',
            str(tmp_path / 'x'),
            '--storage',
            'sqlite3',
            '--compression',
            'lz4',
        ],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert done.returncode == 2 and done.stderr.count('\n') == 1, done.stderr
    assert 'only --storage mcap compresses' in done.stderr and not (tmp_path / 'x').exists()


def test_the_compiled_writer_refuses_checkpoints_and_bad_blocks(tmp_path: Path) -> None:
    stamps = np.arange(10, dtype=np.int64) * 1000
    x = np.ones((10, 3))
    blob, size = OutputEncoder('f', sense_topology='single', readout_mode='open_loop').encode_many(
        stamps, Readings(x, x, x)
    )['displacement']
    with BagWriter(tmp_path / 'bag', compiled=True) as bag:
        bag.add_topic('/d', OUTPUT_TYPES['displacement'])
        with pytest.raises(BagError, match='cannot checkpoint'):
            bag.checkpoint()
        with pytest.raises(BagError, match='are not 9 x'):
            bag.write_block('/d', stamps[:9], blob, size)
        bag.write_block('/d', stamps, blob, size)
    assert [s for _, s, _ in _raw(tmp_path / 'bag')] == stamps.tolist()
    with pytest.raises(BagError, match='needs the compiled MCAP writer'):
        BagWriter(tmp_path / 'other', compression='zstd')
    with pytest.raises(BagError, match='is not one of'):
        BagWriter(tmp_path / 'other', compiled=True, compression='gzip')  # type: ignore[arg-type]
    assert not (tmp_path / 'other').exists()


def test_a_signal_during_a_block_is_raised_after_it(tmp_path: Path) -> None:
    """SIGINT while the compiled writer runs: the tool's handler runs once the block is left
    (raised inside the writer's file callback, it would be swallowed)."""
    seen: list[str] = []

    def handler(number: int, frame: object) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, handler)
    try:
        with pytest.raises(KeyboardInterrupt), _signals_held():
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(1000):  # Python lines, where a handler would run
                seen.append('')
            seen.append('end of block')
        assert seen[-1] == 'end of block' and len(seen) == 1001
        assert signal.getsignal(signal.SIGINT) is handler
    finally:
        signal.signal(signal.SIGINT, previous)
