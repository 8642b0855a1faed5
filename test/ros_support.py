"""Helpers for tests over real DDS: isolated domains, the node as a subprocess, waiting."""

from __future__ import annotations

import fcntl
import itertools
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

if TYPE_CHECKING:
    from mems_accel.ros.node import SensorNode

# The test process's own participants stay on this machine too.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_LOCALHOST_ONLY', None)

# One domain per graph: a random base spreads parallel pytest runs (a pid is no spread in
# containers, where each run's processes get the same pids, and CI runners may share a
# network), and a lock file per domain, held while this process lives, keeps the runs that
# share this /tmp apart (other worktrees' tests run at the same time on a shared machine).
_DOMAINS = itertools.count(10 + random.SystemRandom().randrange(80))
#: The domains this process holds, the one taken longest ago first, with their lock files.
_HELD: dict[int, IO[str]] = {}


def isolated_env(domain: int) -> dict[str, str]:
    """The environment of a process in its own DDS domain, on this machine only."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.pop('ROS_LOCALHOST_ONLY', None)
    env['PYTHONUNBUFFERED'] = '1'
    return env


#: Domains one process keeps at most: a test runs a few graphs at a time; taking one more
#: lets go of the one taken longest ago (its test is over). Seven suites at once on one machine
#: (worktrees, two workers each) held all of 1..100 when every process kept every domain.
MAX_HELD = 8


def new_domain() -> int:
    """A domain id no other graph of this test run, nor of another one now, uses.

    When every one of 1..100 is held by other processes (several suites at once on one
    machine), it waits for one to be let go of: an event, however long it takes.
    """
    while True:
        for _ in range(100):
            domain = next(_DOMAINS) % 100 + 1
            if domain in _HELD:
                continue
            path = Path(tempfile.gettempdir()) / f'mems_accel_ros_domain_{domain}.lock'
            lock = path.open('w')  # held open: the lock lasts until let go of, or the process
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                lock.close()
                continue
            _HELD[domain] = lock
            while len(_HELD) > MAX_HELD:
                oldest = next(iter(_HELD))
                _HELD.pop(oldest).close()  # closing the file releases the lock
            return domain
        if _HELD:
            oldest = next(iter(_HELD))
            _HELD[oldest] = _HELD.pop(oldest)  # now the newest: the next reuse takes another
            return oldest
        time.sleep(0.2)  # all held elsewhere: poll until another suite lets one go


class NodeProcess:
    """``sensor_node`` running as a subprocess (the venv's console script)."""

    def __init__(
        self,
        domain: int,
        ros_args: Sequence[str] = (),
        *,
        executable: Path | None = None,
        env: dict[str, str] | None = None,
        args: Sequence[str] = (),
    ) -> None:
        script = executable or Path(sys.executable).with_name('sensor_node')
        self.process = subprocess.Popen(
            [str(script), *args, '--ros-args', *ros_args],
            env=env or isolated_env(domain),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )

    def stop(self, sig: int = signal.SIGINT, timeout: float = 300.0) -> tuple[int, str, str]:
        """Send ``sig`` and wait; returns (exit code, stdout, stderr)."""
        if self.process.poll() is None:
            self.process.send_signal(sig)
        try:
            out, err = self.process.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.process.kill()
            out, err = self.process.communicate()
        return self.process.returncode, out, err


class Graph:
    """A test-side rclpy node in its own Context, with an executor to spin it."""

    def __init__(self, domain: int, name: str = 'test_probe', **node_kwargs: Any) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = Node(name, context=self.context, **node_kwargs)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, done: Callable[[], bool], timeout: float = 60.0) -> bool:
        """Spin until ``done()`` or the timeout [s]; returns ``done()``."""
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline:
                return done()
            self.executor.spin_once(timeout_sec=0.02)
        return True

    def call(self, client: Any, request: Any, *, timeout: float, retry_s: float = 5.0) -> Any:
        """A service call's response, asked again every ``retry_s`` until ``timeout`` [s].

        ``wait_for_service`` is true once the request topic has matched; the reply topic may
        match later, and a reply sent before it did is lost for good (seen once in a loaded
        fresh-clone run: a get_parameters that never answered in 120 s). The services the
        tests call (get/set parameters) give the same answer when asked again.
        """
        deadline = time.monotonic() + timeout
        while True:
            future = client.call_async(request)
            wait = min(retry_s, deadline - time.monotonic())
            if self.spin_until(future.done, timeout=max(wait, 0.0)):
                return future.result()
            client.remove_pending_request(future)
            assert time.monotonic() < deadline, f'{client.srv_name}: no answer in {timeout} s'

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@contextmanager
def graph(domain: int, **kwargs: Any) -> Iterator[Graph]:
    """A :class:`Graph` that is closed afterwards."""
    probe = Graph(domain, **kwargs)
    try:
        yield probe
    finally:
        probe.close()


@contextmanager
def sensor_node(**parameters: object) -> Iterator[SensorNode]:
    """A :class:`~mems_accel.ros.node.SensorNode` in this process, on a context of its own
    domain, with ``parameters`` as overrides; destroyed and its context shut down after."""
    from rclpy.parameter import Parameter

    from mems_accel.ros.node import SensorNode

    context = Context()
    rclpy.init(context=context, domain_id=new_domain())
    node = SensorNode(
        context=context,
        parameter_overrides=[Parameter(name, value=value) for name, value in parameters.items()],
    )
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
