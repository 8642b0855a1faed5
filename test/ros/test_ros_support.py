"""The test helpers' DDS domains: one per graph, apart from other test processes."""

from __future__ import annotations

import fcntl
import itertools
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import IO

import pytest
import ros_support
from live_chain import wait_for_lines

from mems_accel.errors import MemsAccelError


def test_a_domain_is_held_reused_when_all_are_taken_and_waited_for(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(ros_support.tempfile, 'tempdir', str(tmp_path))  # own lock files
    monkeypatch.setattr(ros_support, '_DOMAINS', itertools.count(9))
    monkeypatch.setattr(ros_support, '_HELD', {})
    others: list[IO[str]] = []
    try:
        first, second = ros_support.new_domain(), ros_support.new_domain()
        assert (first, second) == (10, 11)
        for domain in set(range(1, 101)) - {first, second}:  # another process holds the rest
            lock = (tmp_path / f'mems_accel_ros_domain_{domain}.lock').open('w')
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            others.append(lock)
        probe = (tmp_path / f'mems_accel_ros_domain_{first}.lock').open('w')
        others.append(probe)
        with pytest.raises(OSError):  # held: no other process can take it
            fcntl.flock(probe, fcntl.LOCK_EX | fcntl.LOCK_NB)
        # All taken: this process's own, the one taken longest ago first, in turn.
        assert [ros_support.new_domain() for _ in range(3)] == [first, second, first]
        others.extend(ros_support._HELD.values())
        monkeypatch.setattr(ros_support, '_HELD', {})  # a process that holds none of them
        found: list[int] = []
        waiter = threading.Thread(target=lambda: found.append(ros_support.new_domain()))
        waiter.start()  # waits: every domain is held elsewhere
        freed = others.pop(0)  # another process lets one go: the waiting one takes it
        domain = int(Path(freed.name).stem.rsplit('_', 1)[1])
        freed.close()
        waiter.join(timeout=600)  # a hang guard
        assert found == [domain]
    finally:
        for lock in [*others, *ros_support._HELD.values()]:
            lock.close()  # (closing twice is harmless)


def test_a_process_keeps_at_most_max_held_domains(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(ros_support.tempfile, 'tempdir', str(tmp_path))
    monkeypatch.setattr(ros_support, '_DOMAINS', itertools.count(0))
    monkeypatch.setattr(ros_support, '_HELD', {})
    try:
        taken = [ros_support.new_domain() for _ in range(ros_support.MAX_HELD + 2)]
        assert taken == list(range(1, ros_support.MAX_HELD + 3))
        assert list(ros_support._HELD) == taken[2:]  # the two taken longest ago let go of
        lock = (tmp_path / f'mems_accel_ros_domain_{taken[0]}.lock').open('w')
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)  # free for another process again
        lock.close()
    finally:
        for held in ros_support._HELD.values():
            held.close()


def test_wait_for_lines_returns_at_the_last_wanted_line_and_leaves_the_rest() -> None:
    """The wanted lines in any order; what follows them is the caller's to read from
    ``process.stdout`` (its buffer may hold it already: not from the pipe beneath)."""
    process = subprocess.Popen(
        [sys.executable, '-c', "print('b'); print('x'); print('a'); print('rest')"],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        wait_for_lines(process, {'a', 'b'}, 600.0)
        assert process.stdout is not None
        out = process.stdout.read()
        process.wait(timeout=600)
    finally:
        process.kill()
    assert out == 'rest\n'


def test_wait_for_lines_is_bounded_when_the_process_prints_nothing_more() -> None:
    """A process alive and silent (it blocks on its stdin) after its one line: the wait for
    another ends at the timeout, names the line that never came, and kills the process."""
    process = subprocess.Popen(
        [sys.executable, '-c', "import sys; print('a', flush=True); sys.stdin.read()"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        wait_for_lines(process, {'a'}, 600.0)
        with pytest.raises(MemsAccelError, match=r'never printed within 0.5 s: never$'):
            wait_for_lines(process, {'never'}, 0.5)
        assert process.wait(timeout=600) == -signal.SIGKILL
    finally:
        process.kill()
        process.communicate()
