"""Bags that survive their writer: checkpoints and SIGKILL, disk full, signals of ``record``.

rosbag2's promise, held here: a recording killed with SIGKILL loses at most what came after
its last checkpoint (``record --checkpoint``, 1 s), and what it leaves opens in rosbags and in
the ``mcap`` reader as it is; a full disk is a one-line error, never a bag that looks finished;
SIGINT and SIGTERM lose nothing that was received.
"""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
from functools import partial
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import AccelStamped
from mcap.reader import make_reader
from ros_support import graph, isolated_env, new_domain
from support import call, make

from mems_accel.cli import replay as replay_cli
from mems_accel.io.bags import BagReader, BagWriter
from mems_accel.io.bags.mcap_blocks import BlockMcapWriter
from mems_accel.io.bags.storage import _GuardedFile, _McapStorage
from mems_accel.io.messages import COMMAND_TYPES, command_payloads, split_payloads
from mems_accel.ros.qos import TOOL_QOS

BIN = Path(sys.executable).parent
N = 3000
STAMPS = 1_000_000_000 + 1_000_000 * np.arange(N, dtype=np.int64)
WRITER = """
import os, signal, sys
import numpy as np
from mems_accel.io.bags import BagWriter
from mems_accel.io.messages import command_payloads, split_payloads
stamps = 1_000_000_000 + 1_000_000 * np.arange({n}, dtype=np.int64)
blob, size = command_payloads(stamps, '', np.ones(({n}, 3)))
payloads = split_payloads(blob, size)
bag = BagWriter(sys.argv[1], storage=sys.argv[2]).__enter__()
bag.add_topic('/accel_cmd', 'geometry_msgs/msg/AccelStamped')
bag.checkpoint()
bag.add_topic('/force_cmd', 'geometry_msgs/msg/WrenchStamped')
for first in range(0, 2500, 500):  # five checkpoints, then 500 more messages and the kill
    bag.write_many('/accel_cmd', stamps[first:first + 500].tolist(), payloads[first:first + 500])
    bag.checkpoint()
bag.write_many('/accel_cmd', stamps[2500:].tolist(), payloads[2500:])
os.kill(os.getpid(), signal.SIGKILL)
"""


def step_bag(path: Path) -> Path:
    """A 0.05 s step command bag, made by ``scenario`` (in-process)."""
    make('scenario', 'step', '--out', path, '--duration', '0.05')
    return path


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_sigkill_loses_only_what_came_after_the_last_checkpoint(
    tmp_path: Path, storage: str
) -> None:
    bag = tmp_path / 'bag'
    done = subprocess.run(
        [sys.executable, '-c', WRITER.format(n=N), str(bag), storage], timeout=60, check=False
    )
    assert done.returncode == -signal.SIGKILL
    assert not bag.exists()  # nothing that looks finished
    remains = tmp_path / 'bag.partial' / 'bag'
    with BagReader(remains) as reader:  # rosbags, as it is
        assert reader.topics == {'/accel_cmd': COMMAND_TYPES['accel_cmd']}
        stamps = [stamp for _, stamp, _ in reader.raw(['/accel_cmd'])]
    np.testing.assert_array_equal(stamps, STAMPS[:2500])
    if storage == 'mcap':
        with (remains / 'bag.mcap').open('rb') as stream:  # an independent reader, seeking
            mcap = make_reader(stream)
            times = [m.log_time for _, _, m in mcap.iter_messages()]
            summary = mcap.get_summary()
            assert summary is not None and summary.statistics is not None
            assert summary.statistics.message_count == 2500
        np.testing.assert_array_equal(times, STAMPS[:2500])


def test_checkpoints_leave_the_finished_bag_unchanged(tmp_path: Path) -> None:
    blob, size = command_payloads(STAMPS, '', np.ones((N, 3)))
    payloads = split_payloads(blob, size)
    for name, every in (('plain', N), ('checkpointed', 7)):
        with BagWriter(tmp_path / name) as bag:
            bag.add_topic('/accel_cmd', 'geometry_msgs/msg/AccelStamped')
            for first in range(0, N, every):
                chunk = slice(first, first + every)
                bag.write_many('/accel_cmd', STAMPS[chunk].tolist(), payloads[chunk])
                bag.checkpoint()
    read = {}
    for name in ('plain', 'checkpointed'):
        with BagReader(tmp_path / name) as reader:
            read[name] = [(s, bytes(d)) for _, s, d in reader.raw(['/accel_cmd'])]
        with (tmp_path / name / f'{name}.mcap').open('rb') as stream:
            assert sum(1 for _ in make_reader(stream).iter_messages()) == N
    assert read['plain'] == read['checkpointed'] and len(read['plain']) == N


@pytest.mark.parametrize('writer', ['blocks', 'foxglove', 'rosbags'])
def test_a_full_disk_is_one_line_and_leaves_nothing(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    writer: str,
) -> None:
    """A storage fault injected where the data meets the file (the same OSError a full disk
    raises), through the replay tool in-process: the block writer's and foxglove-sdk's file
    refuses every write after the MCAP header; rosbags' writer fails to close its first
    chunk."""
    source = step_bag(tmp_path / 'step')
    before = sorted(p.name for p in tmp_path.iterdir())

    def full(*args: object) -> int:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    if writer == 'blocks':
        started = BlockMcapWriter.__init__

        def full_after_header(self: BlockMcapWriter, path: Path, **options: Any) -> None:
            started(self, path, **options)
            real = self._file
            self._file = SimpleNamespace(write=full, close=real.close)  # type: ignore[assignment]

        monkeypatch.setattr(BlockMcapWriter, '__init__', full_after_header)
    elif writer == 'foxglove':
        monkeypatch.setattr(replay_cli, 'replay', partial(replay_cli.replay, engine='foxglove'))
        opened = _GuardedFile.__init__

        def full_after_open(self: _GuardedFile, path: Path) -> None:
            opened(self, path)
            real = self._file
            self._file = SimpleNamespace(  # type: ignore[assignment]
                write=full, seek=real.seek, flush=real.flush, close=real.close
            )

        monkeypatch.setattr(_GuardedFile, '__init__', full_after_open)
    else:
        monkeypatch.setattr(_McapStorage, 'close_chunk', full)
        monkeypatch.setattr(replay_cli, 'replay', partial(replay_cli.replay, compiled=False))
    code = replay_cli.main([str(source), '--out', str(tmp_path / 'out'), '--rate', '1e5'])
    err = capsys.readouterr().err
    assert code == 2
    assert err == f'replay: error: {tmp_path / "out"}: cannot write: No space left on device\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # no half bag, source as it was


@pytest.fixture
def tiny_disk(tmp_path: Path) -> object:
    """A 1 MiB tmpfs (needs root, as on these machines and CI)."""
    mount = tmp_path / 'tiny'
    mount.mkdir()
    done = subprocess.run(
        ['mount', '-t', 'tmpfs', '-o', 'size=1m', 'tmpfs', str(mount)],
        capture_output=True,
        check=False,
    )
    if done.returncode:
        pytest.skip(f'cannot mount a tmpfs here: {done.stderr.strip()}')
    yield mount
    subprocess.run(['umount', '-l', str(mount)], check=False)


def test_a_really_full_disk(
    tmp_path: Path, tiny_disk: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    source = step_bag(tmp_path / 'step')
    done = call(capfd, 'replay', source, '--out', tiny_disk / 'out', '--rate', '1e6')
    assert done.returncode == 2 and done.stderr.count('\n') == 1, done.stderr
    assert 'cannot write: No space left on device' in done.stderr
    assert not list(tiny_disk.iterdir())


def test_record_on_a_full_disk_keeps_what_it_checkpointed(tiny_disk: Path) -> None:
    env = isolated_env(new_domain())
    node = subprocess.Popen(
        [str(BIN / 'sensor_node'), '--ros-args', '-p', 'output_rate_hz:=5000.0'],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        done = subprocess.run(
            [str(BIN / 'record'), '--out', str(tiny_disk / 'live'), '--checkpoint', '0.2'],
            env=env,
            capture_output=True,
            text=True,
            timeout=600,  # a hang guard: record and the node start at once (minutes at load 25)
            check=False,
        )
    finally:
        node.send_signal(signal.SIGINT)
        node.wait(timeout=300)  # a hang guard
    assert done.returncode == 1, done.stderr
    (line,) = [line for line in done.stderr.splitlines() if 'cannot write' in line]
    assert 'No space left on device; kept up to the last checkpoint' in line
    assert not (tiny_disk / 'live').exists()
    with BagReader(tiny_disk / 'live.partial' / 'live') as reader:
        assert sum(1 for _ in reader.raw(reader.topics)) > 0


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_record_stopped_by_a_signal_keeps_every_message_received(tmp_path: Path, sig: int) -> None:
    domain = new_domain()
    out = tmp_path / 'bag'
    record = subprocess.Popen(
        [str(BIN / 'record'), '--out', str(out), '--topics', 'accel_cmd', '--no-params'],
        env=isolated_env(domain),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    qos = TOOL_QOS  # what record subscribes with
    try:
        with graph(domain) as probe:
            publisher = probe.node.create_publisher(AccelStamped, 'accel_cmd', qos)
            assert probe.spin_until(lambda: publisher.get_subscription_count() > 0, 60)
            for i in range(500):
                message = AccelStamped()
                message.header.stamp.sec = 1
                message.header.stamp.nanosec = i * 1_000_000
                publisher.publish(message)
            # Acknowledged by record's reader: received, so it must be in the bag.
            assert publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=60))
        record.send_signal(sig)
        _, err = record.communicate(timeout=300)  # a hang guard
    finally:
        if record.poll() is None:
            record.kill()
    assert record.returncode == 0, err
    assert 'Traceback' not in err
    with BagReader(out) as reader:
        assert sum(1 for _ in reader.raw(['/accel_cmd'])) == 500
