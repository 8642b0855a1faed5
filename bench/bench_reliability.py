"""Benchmark: the live node under a long soak, a command flood and a frozen peer, over DDS.

Each mode starts ``sensor_node`` (1 kHz output) on its own DDS domain and watches it from this
process: samples received on ``displacement`` by a healthy subscriber, the node's own counters
from ``/diagnostics`` (published, late, skipped, rejected, non-finite resets), and its RSS and
CPU from /proc, every report period.

- ``soak``: commands at a rate that sweeps 100 Hz .. 1 kHz with changing values (a slow sine
  plus steps), for ``--seconds`` (600 for the written figures): RSS and CPU every 10 s.
- ``flood``: ``--flood-hz`` commands per second (as fast as this process can, batched) for
  ``--seconds``, then a burst of late and future stamps; output rate during and after, RSS.
- ``peer``: a second subscriber process with reliable QoS on all three outputs is frozen
  (SIGSTOP) for ``--seconds``, then killed (SIGKILL); what the healthy subscriber receives.

Run: ``.venv/bin/python bench/bench_reliability.py soak --seconds 600`` (also ``flood``,
``peer``); prints one Markdown table per mode. Results are written down in docs/, not asserted.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped, Vector3Stamped
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

TICKS = os.sysconf('SC_CLK_TCK')
PAGE = os.sysconf('SC_PAGE_SIZE')
QOS = QoSProfile(
    depth=100,
    reliability=ReliabilityPolicy.BEST_EFFORT
    if os.environ.get('BE')
    else ReliabilityPolicy.RELIABLE,
)
FROZEN_PEER = """
import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from geometry_msgs.msg import Vector3Stamped
from sensor_msgs.msg import Imu
rclpy.init()
node = Node('frozen_peer')
qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
for topic, kind in (('displacement', Vector3Stamped), ('capacitance', Vector3Stamped),
                    ('imu/data_raw', Imu)):
    node.create_subscription(kind, topic, lambda message: None, qos)
while True:
    rclpy.spin_once(node, timeout_sec=0.1)
"""


def cpu_seconds(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


def rss_mb(pid: int) -> float:
    return int(Path(f'/proc/{pid}/statm').read_text().split()[1]) * PAGE / 2**20


class Probe:
    """The watching side: a healthy subscriber, the diagnostics, a command publisher."""

    def __init__(self, domain: int) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = Node('bench_probe', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.samples = 0
        self.stamps: list[int] = []
        self.values: dict[str, str] = {}
        self.node.create_subscription(Vector3Stamped, 'displacement', self._on_sample, 1000)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_report, 10)
        self.command = self.node.create_publisher(AccelStamped, 'accel_cmd', QOS)

    def _on_sample(self, message: Vector3Stamped) -> None:
        self.samples += 1
        stamp = message.header.stamp
        self.stamps.append(stamp.sec * 1_000_000_000 + stamp.nanosec)
        if not all(math.isfinite(v) for v in (message.vector.x, message.vector.y)):
            self.values['nonfinite_received'] = 'yes'

    def _on_report(self, message: DiagnosticArray) -> None:
        for status in message.status:
            for item in status.values:
                self.values[item.key] = item.value
            self.values[f'level.{status.name.rsplit(": ", 1)[-1]}'] = str(status.level)

    def spin_for(self, seconds: float, each: Callable[[], None] | None = None) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.001 if each else 0.01)
            if each is not None:
                each()

    def send(self, value: float, stamp_ns: int | None = None) -> None:
        message = AccelStamped()
        now = self.node.get_clock().now().nanoseconds if stamp_ns is None else stamp_ns
        message.header.stamp.sec, message.header.stamp.nanosec = divmod(now, 1_000_000_000)
        message.accel.linear.x = value
        self.command.publish(message)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def start_node(domain: int, extra: Sequence[str] = ()) -> subprocess.Popen[bytes]:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return subprocess.Popen(
        [str(Path(sys.executable).with_name('sensor_node')), '--ros-args', *extra],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def row(probe: Probe, pid: int, label: str, window: tuple[float, float, int]) -> str:
    t0, cpu0, samples0 = window
    elapsed = time.monotonic() - t0
    v = probe.values
    return (
        f'| {label} | {(probe.samples - samples0) / elapsed:.0f} | '
        f'{100 * (cpu_seconds(pid) - cpu0) / elapsed:.0f} % | {rss_mb(pid):.1f} | '
        f'{v.get("published", "-")} | {v.get("late_samples", "-")} | '
        f'{v.get("skipped_samples", "-")} | {v.get("applied", "-")} | '
        f'{v.get("rejected", "-")} | {v.get("dropped", "-")} | '
        f'{v.get("nonfinite_resets", "-")} |'
    )


HEADER = (
    '| when | received Hz | CPU | RSS MB | published | late | skipped | applied | rejected '
    '| dropped | non-finite resets |\n'
    '| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |'
)


def soak(probe: Probe, pid: int, seconds: float) -> None:
    print(HEADER)
    start = time.monotonic()
    window = (start, cpu_seconds(pid), probe.samples)
    next_command = start

    def commands() -> None:
        nonlocal next_command
        now = time.monotonic()
        if now < next_command:
            return
        t = now - start
        rate = 550.0 + 450.0 * math.sin(2 * math.pi * t / 120.0)  # 100 Hz .. 1 kHz
        probe.send(50.0 * math.sin(2 * math.pi * t / 7.0) + (100.0 if int(t) % 20 < 10 else 0))
        next_command += 1.0 / rate

    while time.monotonic() - start < seconds:
        probe.spin_for(10.0, commands)
        print(row(probe, pid, f'{time.monotonic() - start:.0f} s', window), flush=True)
        window = (time.monotonic(), cpu_seconds(pid), probe.samples)


def flood(probe: Probe, pid: int, seconds: float, flood_hz: float) -> None:
    print(HEADER)
    probe.spin_for(5.0)
    print(row(probe, pid, 'before', (time.monotonic() - 5.0, cpu_seconds(pid), probe.samples)))
    window = (time.monotonic(), cpu_seconds(pid), probe.samples)
    sent = 0
    start = time.monotonic()
    while time.monotonic() - start < seconds:
        due = int((time.monotonic() - start) * flood_hz) - sent
        for _ in range(max(0, min(due, 2000))):
            probe.send(float(sent % 100))
            sent += 1
        probe.executor.spin_once(timeout_sec=0.0)
    offered = sent / (time.monotonic() - start)
    print(row(probe, pid, f'flood ({offered:.0f}/s offered)', window))
    window = (time.monotonic(), cpu_seconds(pid), probe.samples)
    now = probe.node.get_clock().now().nanoseconds
    for i in range(2000):  # late by 1 s .. and future by 1 s, alternating
        probe.send(1.0, now + (1 if i % 2 else -1) * 1_000_000_000)
    probe.spin_for(10.0)
    print(row(probe, pid, 'after (late/future burst)', window))


def peer(probe: Probe, pid: int, seconds: float, domain: int) -> None:
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    frozen = subprocess.Popen([sys.executable, '-c', FROZEN_PEER], env=env)
    try:
        print(HEADER)
        probe.spin_for(5.0)
        window = (time.monotonic(), cpu_seconds(pid), probe.samples)
        probe.spin_for(5.0)
        print(row(probe, pid, 'peer healthy', window))
        os.kill(frozen.pid, signal.SIGSTOP)
        first = len(probe.stamps)
        window = (time.monotonic(), cpu_seconds(pid), probe.samples)
        probe.spin_for(seconds)
        print(row(probe, pid, f'peer frozen {seconds:g} s', window))
        gaps = np.diff(probe.stamps[first:])
        largest = max(gaps) / 1e6
        os.kill(frozen.pid, signal.SIGKILL)  # dead without a goodbye: its lease runs out
        window = (time.monotonic(), cpu_seconds(pid), probe.samples)
        probe.spin_for(seconds)
        print(row(probe, pid, f'peer killed, next {seconds:g} s', window))
        print(f'\nlargest stamp gap seen by the healthy subscriber while frozen: {largest:.1f} ms')
    finally:
        frozen.kill()
        frozen.wait()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('mode', choices=('soak', 'flood', 'peer'))
    parser.add_argument('--seconds', type=float, default=60.0)
    parser.add_argument('--flood-hz', type=float, default=20000.0)
    parser.add_argument('--domain', type=int, default=91)
    parser.add_argument('--node-args', nargs='*', default=[], metavar='ARG')
    args = parser.parse_args(argv)
    node = start_node(args.domain, args.node_args)
    probe = Probe(args.domain)
    try:
        probe.spin_for(3.0)
        if args.mode == 'soak':
            soak(probe, node.pid, args.seconds)
        elif args.mode == 'flood':
            flood(probe, node.pid, args.seconds, args.flood_hz)
        else:
            peer(probe, node.pid, args.seconds, args.domain)
    finally:
        probe.close()
        node.send_signal(signal.SIGINT)
        node.wait(timeout=30)
    return 0


if __name__ == '__main__':
    sys.exit(main())
