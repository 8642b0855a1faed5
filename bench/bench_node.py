"""Benchmark: the live node's sustained output rate, CPU share and command latency.

For each row (an executor, a requested rate and the most wakes a second,
``max_wake_rate_hz``), starts ``sensor_node`` on its own DDS domain, lets it run, and from this
(second) process measures over a window:

- samples received per wall-clock second against the requested rate;
- the node's late (caught-up) and skipped samples, from its /diagnostics;
- its CPU share of one core (user + system time from /proc over the window), and that CPU time
  per sample received (on a loaded machine, where the node gets less than the core it needs,
  the cost per sample still compares runs); and the CPU share of this process (the probe: on
  2 cores it competes with the node);
- command-to-first-affected-sample latency: wall time from publishing an accel_cmd stamped
  now to receiving the first displacement sample stamped at or after it (median and p99).

Run: ``.venv/bin/python bench/bench_node.py [--seconds S] [--loop]``; prints a Markdown table
(``--loop``: force feedback at 1 kHz output, one row per loop clock). ``--profile N``: one row
instead (events, ``--rate``), the node run under cProfile, then the top N functions of its
profile by their own CPU time and by cumulative CPU time (the profile inflates the CPU row).
``--rows events:1000,single:1000:250``: only those rows (``KIND:HZ[:WAKE_HZ]``; the
default is :data:`DEFAULT_ROWS`). A ``floor-events`` or ``floor-single`` row runs
:func:`serve_floor` instead of the node: the same publishers, subscriptions, wakes and bytes
without the model, which is what rclpy and DDS cost alone. ``--compare DIR``: an A/B in one run,
each row first with the package in ``DIR`` (e.g. an older commit's ``git archive``, put first
on PYTHONPATH) and then with this one.
``--write FILE``: the table, with the date, the machine and the load before the run, also
replaces the block between ``<!-- bench_node: begin -->`` and ``<!-- bench_node: end -->`` of
FILE (docs/benchmarks.md).
"""

from __future__ import annotations

import argparse
import datetime
import fcntl
import io
import os
import platform
import pstats
import random
import re
import signal
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped, Vector3Stamped
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.node import Node

from mems_accel.config.params import MAX_WAKE_RATE_HZ
from mems_accel.sensor.grid import wake_period_ns

TICKS = os.sysconf('SC_CLK_TCK')


def cpu_seconds(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


#: The node under cProfile timed by CPU time (``{out}``: where its stats go); argv as given.
PROFILED = (
    'import cProfile, runpy, sys, time; '
    'profiler = cProfile.Profile(time.process_time); '
    "sys.argv[0] = 'sensor_node'; "
    'profiler.enable()\n'
    'try:\n'
    "    runpy.run_module('mems_accel.ros.node', run_name='__main__')\n"
    'except SystemExit:\n'
    '    pass\n'
    'finally:\n'
    '    profiler.disable(); profiler.dump_stats({out!r})'
)
#: The domain lock files this process holds (the test suite's protocol: test/ros_support.py).
_HELD: list[object] = []


def take_domain() -> int:
    """A ROS domain in 1..100 no test suite or other benchmark on this machine uses now: the
    test suite's lock file per domain (``mems_accel_ros_domain_N.lock``), held until exit."""
    for domain in random.SystemRandom().sample(range(1, 101), 100):
        path = Path(tempfile.gettempdir()) / f'mems_accel_ros_domain_{domain}.lock'
        lock = path.open('w')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.close()
            continue
        _HELD.append(lock)
        return domain
    raise SystemExit('bench_node: every ROS domain 1..100 is held by another process')


#: A message's header stamp after the 4-byte CDR encapsulation: int32 sec, uint32 nanosec.
_STAMP = struct.Struct('<iI')


def serve_floor(executor_name: str, rate_hz: float, wake_rate_hz: float) -> int:
    """The floor row's process: what rclpy and DDS cost without the model.

    A node named as the sensor's, with its output publishers and input subscriptions (same
    topics, types and QoS; the inputs are not read), wakes as the sensor does
    (:func:`~mems_accel.sensor.grid.wake_period_ns`) and publishes
    the due grid stamps' messages, the default encoder's bytes of a rest sample with each
    header's stamp set, through the publishers' handles; no model, no readout, no diagnostics.
    """
    from rclpy.executors import SingleThreadedExecutor

    from mems_accel import Sensor
    from mems_accel.io.messages import (
        COMMAND_TYPES,
        OUTPUT_TYPES,
        TEMPERATURE_TOPIC,
        TEMPERATURE_TYPE,
        MessageFactory,
        OutputEncoder,
    )
    from mems_accel.ros.qos import sensor_qos
    from mems_accel.sensor.grid import SampleGrid
    from mems_accel.sensor.live import LiveSensor

    rclpy.init()
    node = Node('mems_accel')
    sensor = Sensor.from_values({})
    live = LiveSensor(sensor.axes, start_ns=0)
    encoder = OutputEncoder(
        'imu_link', live.covariance, sense_topology='single', readout_mode='open_loop'
    )
    factory = MessageFactory.for_rclpy()
    rows = [bytearray(data) for data in encoder.encode_row(live.sample(1))]
    handles = [
        node.create_publisher(factory.type(OUTPUT_TYPES[topic]), topic, sensor_qos()).handle
        for topic in encoder.topics
    ]
    # the node's inputs, raw and unread (the probe sends a command every 100 ms)
    for topic, kind in {**COMMAND_TYPES, TEMPERATURE_TOPIC: TEMPERATURE_TYPE}.items():
        node.create_subscription(factory.type(kind), topic, lambda _: None, sensor_qos(), raw=True)
    grid = SampleGrid(rate_hz=rate_hz, wake_rate_hz=wake_rate_hz)
    clock = node.get_clock()
    grid.start(clock.now().nanoseconds)

    def tick() -> None:
        stamps = grid.due(clock.now().nanoseconds)
        for handle in handles:
            handle.__enter__()
        try:
            for stamp in stamps:
                sec, nanosec = divmod(stamp, 1_000_000_000)
                for handle, data in zip(handles, rows, strict=True):
                    _STAMP.pack_into(data, 4, sec, nanosec)
                    handle.publish_raw(bytes(data))
        finally:
            for handle in handles:
                handle.__exit__(None, None, None)

    node.create_timer(grid.wake_ns / 1e9, tick)
    executor = EventsExecutor() if executor_name == 'events' else SingleThreadedExecutor()
    executor.add_node(node)
    stopped: list[int] = []
    signal.signal(signal.SIGINT, lambda *_: stopped.append(1))
    while not stopped and rclpy.ok():
        executor.spin_once(timeout_sec=0.1)
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def measure(
    executor_name: str,
    rate_hz: float,
    seconds: float,
    domain: int,
    extra: Sequence[str] = (),
    profile: Path | None = None,
    package: Path | None = None,
    *,
    wake_rate_hz: float = MAX_WAKE_RATE_HZ,
    floor: bool = False,
) -> dict[str, float]:
    """One row: the node at ``rate_hz`` waking at most ``wake_rate_hz`` times a second
    (``extra``: more ``NAME:=VALUE`` parameters; ``profile``: run it under cProfile, its stats
    written there; ``package``: the directory whose ``mems_accel`` runs, first on PYTHONPATH;
    ``floor``: :func:`serve_floor` instead of the node)."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    os.environ.update(ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    script = Path(sys.executable).with_name('sensor_node')
    command_line = [str(script)]
    if floor:
        command_line = [
            sys.executable,
            str(Path(__file__).resolve()),
            '--serve-floor',
            f'{executor_name}:{rate_hz}:{wake_rate_hz}',
        ]
    elif profile is not None:
        # cProfile on the process's CPU time, not the wall clock: on a loaded machine the wall
        # clock also counts the time the node waits for a core.
        command_line = [sys.executable, '-c', PROFILED.format(out=str(profile))]
    elif package is not None:
        env['PYTHONPATH'] = os.pathsep.join(filter(None, (str(package), env.get('PYTHONPATH'))))
        command_line = [sys.executable, '-m', 'mems_accel.ros.node']
    if not floor:
        command_line += [
            '--executor',
            executor_name,
            '--ros-args',
            '-p',
            f'output_rate_hz:={rate_hz}',
            '-p',
            'max_command_latency_s:=0.5',
            *(item for name in extra for item in ('-p', name)),
        ]
        if wake_rate_hz != MAX_WAKE_RATE_HZ:  # only then: older code (--compare) lacks it
            command_line += ['-p', f'max_wake_rate_hz:={wake_rate_hz}']
    process = subprocess.Popen(
        command_line,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    node = Node('bench_probe', context=context)
    # the probe spins the events executor too: rclpy's SingleThreadedExecutor cost this process
    # a core at 4 kHz and then limited the row, not the node
    spinner = EventsExecutor(context=context)
    spinner.add_node(node)
    received: list[tuple[float, int]] = []
    diagnostics: list[dict[str, str]] = []

    def on_sample(data: bytes) -> None:
        # raw CDR: the probe reads only the header stamp (a deserialized message cost this
        # process more than the node's core at 4 kHz, and the probe then limited the row)
        sec, nanosec = _STAMP.unpack_from(data, 4)
        received.append((time.monotonic(), sec * 1_000_000_000 + nanosec))

    def on_diagnostics(message: DiagnosticArray) -> None:
        for status in message.status:
            if status.name.endswith('mems_accel: timing'):
                diagnostics.append({kv.key: kv.value for kv in status.values})

    node.create_subscription(Vector3Stamped, 'displacement', on_sample, 1000, raw=True)
    node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 10)
    command = node.create_publisher(AccelStamped, 'accel_cmd', 10)
    try:
        deadline = time.monotonic() + 30
        while (len(received) < 50 or not command.get_subscription_count()) and (
            time.monotonic() < deadline
        ):
            spinner.spin_once(timeout_sec=0.01)
        settle = time.monotonic() + 1.0  # let discovery and the first reports settle
        while time.monotonic() < settle:
            spinner.spin_once(timeout_sec=0.01)
        start_cpu, start = cpu_seconds(process.pid), time.monotonic()
        probe_cpu = time.process_time()
        first = len(received)
        skipped_at_start = diagnostics[-1] if diagnostics else {}
        latencies, pending = [], None
        next_command = start + 0.1
        while time.monotonic() < start + seconds:
            spinner.spin_once(timeout_sec=0.001)
            now = time.monotonic()
            if pending is not None:
                sent_at, stamp = pending
                hit = next((t for t, s in received[-50:] if s >= stamp and t >= sent_at), None)
                if hit is not None:
                    latencies.append(hit - sent_at)
                    pending = None
            if pending is None and now >= next_command:
                message = AccelStamped()
                clock_now = node.get_clock().now()
                message.header.stamp = clock_now.to_msg()
                message.accel.linear.x = float(len(latencies) % 2)
                command.publish(message)
                pending = (time.monotonic(), int(clock_now.nanoseconds))
                next_command = now + 0.1
        elapsed = time.monotonic() - start
        cpu = cpu_seconds(process.pid) - start_cpu
        probe_cpu = time.process_time() - probe_cpu
        count = len(received) - first
        last = diagnostics[-1] if diagnostics else {}
        late = int(last.get('late_samples', 0)) - int(skipped_at_start.get('late_samples', 0))
        skipped = int(last.get('skipped_samples', 0)) - int(
            skipped_at_start.get('skipped_samples', 0)
        )
        ordered = sorted(latencies)
        return {
            'cpu_us_per_sample': 1e6 * cpu / max(count, 1),
            'received_hz': count / elapsed,
            'cpu_share': cpu / elapsed,
            'probe_cpu_share': probe_cpu / elapsed,
            'late_fraction': late / max(count, 1),
            'skipped': skipped,
            'latency_median_ms': 1e3 * statistics.median(ordered) if ordered else float('nan'),
            'latency_p99_ms': 1e3 * ordered[min(len(ordered) - 1, int(0.99 * len(ordered)))]
            if ordered
            else float('nan'),
        }
    finally:
        process.send_signal(signal.SIGINT)
        process.wait(timeout=20)
        spinner.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def profile_row(rate_hz: float, seconds: float, top: int) -> int:
    """The node at ``rate_hz`` under cProfile: its row, then the top of its profile."""
    stats_path = Path(f'/tmp/bench_node_{os.getpid()}.prof')
    row = measure('events', rate_hz, seconds, take_domain(), profile=stats_path)
    print(
        f'events {rate_hz:.0f} Hz under cProfile: received {row["received_hz"]:.0f} Hz, '
        f'CPU {100 * row["cpu_share"]:.0f} %, skipped {row["skipped"]:.0f}'
    )
    for order in ('tottime', 'cumulative'):
        text = io.StringIO()
        stats = pstats.Stats(str(stats_path), stream=text)
        stats.strip_dirs().sort_stats(order).print_stats(top)
        print(text.getvalue())
    stats_path.unlink()
    return 0


#: The rows of a plain run: each executor at 1, 5 and 10 kHz waking at most 1000 times a
#: second, at 1 kHz waking 250 times, and the floor (rclpy and DDS without the model) at 1 kHz.
DEFAULT_ROWS: Final = (
    'events:1000,events:5000,events:10000,events:1000:250,'
    'single:1000,single:5000,single:10000,single:1000:250,floor-events:1000,floor-single:1000'
)


@dataclass(frozen=True)
class Row:
    """One row to measure: a label, the executor, the output rate [Hz], the most wakes a
    second [Hz], more node parameters, and whether it is the floor (:func:`serve_floor`)."""

    label: str
    executor: str
    rate_hz: float
    wake_rate_hz: float = MAX_WAKE_RATE_HZ
    extra: tuple[str, ...] = ()
    floor: bool = False

    @classmethod
    def parse(cls, spec: str) -> Row:
        """``KIND:HZ[:WAKE_HZ]`` (KIND: events, single, floor-events, floor-single)."""
        kind, rate, *wake = spec.split(':')
        executor = kind.removeprefix('floor-')
        if executor not in ('events', 'single') or len(wake) > 1:
            raise SystemExit(f'bench_node: --rows: {spec!r} is not KIND:HZ[:WAKE_HZ]')
        wake_hz = float(wake[0]) if wake else MAX_WAKE_RATE_HZ
        return cls(kind, executor, float(rate), wake_hz, floor=kind != executor)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=8.0)
    parser.add_argument(
        '--loop',
        action='store_true',
        help='force feedback instead: the events executor at 1 kHz output, one row per '
        'loop_rate_hz (the loop is sequential: how fast a clock the node keeps up with)',
    )
    parser.add_argument(
        '--profile',
        type=int,
        default=0,
        metavar='N',
        help='one row (events, --rate) with the node under cProfile; then its top N functions',
    )
    parser.add_argument('--rate', type=float, default=1000.0, help='the --profile row [Hz]')
    parser.add_argument('--compare', type=Path, help='A/B: each row first with DIR/mems_accel')
    parser.add_argument('--write', type=Path, help='replace the marked block of this file')
    parser.add_argument(
        '--rows',
        help='only these rows, KIND:HZ[:WAKE_HZ] with KIND events, single, floor-events or '
        'floor-single, e.g. events:1000,single:1000:250 (default: DEFAULT_ROWS)',
    )
    parser.add_argument('--serve-floor', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.serve_floor:
        executor_name, rate, wake = args.serve_floor.split(':')
        return serve_floor(executor_name, float(rate), float(wake))
    if args.profile:
        return profile_row(args.rate, args.seconds, args.profile)
    first = 'loop Hz' if args.loop else 'executor'
    load = ', '.join(f'{value:.1f}' for value in os.getloadavg())
    lines = [
        f'Run {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC on '
        f'{platform.node() or "this machine"} (`nproc` = {os.cpu_count()}, Python '
        f'{platform.python_version()}); load average before the run {load}; '
        f'{args.seconds:g} s per row.',
        '',
        f'| {first} |{" code |" if args.compare else ""} requested Hz | wakes Hz | '
        'received Hz | CPU (1 core) | CPU us / sample | probe CPU | late samples | skipped | '
        'latency median ms | p99 ms |',
        f'| --- |{" --- |" if args.compare else ""}' + ' ---: |' * 10,
    ]
    for line in lines:
        print(line, flush=True)
    if args.loop:
        cases = [
            Row(
                f'{loop:.0e}',
                'events',
                1000.0,
                extra=(
                    'sense_topology:=differential',
                    'readout_mode:=force_feedback',
                    f'loop_rate_hz:={loop}',
                ),
            )
            for loop in (2.5e5, 1e6, 2e6, 4e6)
        ]
    else:
        cases = [Row.parse(spec) for spec in (args.rows or DEFAULT_ROWS).split(',')]
    codes: list[tuple[str, Path | None]] = (
        [('before', args.compare), ('after', None)] if args.compare else [('', None)]
    )
    for case in cases:
        for code, package in codes:
            domain = take_domain()
            row = measure(
                case.executor,
                case.rate_hz,
                args.seconds,
                domain,
                case.extra,
                package=package,
                wake_rate_hz=case.wake_rate_hz,
                floor=case.floor,
            )
            wakes = 1e9 / wake_period_ns(case.rate_hz, case.wake_rate_hz)
            line = (
                f'| {case.label} |{f" {code} |" if code else ""} {case.rate_hz:.0f} | '
                f'{wakes:.0f} | '
                f'{row["received_hz"]:.0f} | {100 * row["cpu_share"]:.0f} % | '
                f'{row["cpu_us_per_sample"]:.0f} | {100 * row["probe_cpu_share"]:.0f} % | '
                f'{100 * row["late_fraction"]:.1f} % | {row["skipped"]:.0f} | '
                f'{row["latency_median_ms"]:.2f} | {row["latency_p99_ms"]:.2f} |'
            )
            lines.append(line)
            print(line, flush=True)
    end_load = ', '.join(f'{value:.1f}' for value in os.getloadavg())
    lines += ['', f'Load average after the run: {end_load}.']
    print(lines[-1])
    if args.write is not None:
        write_block(args.write, lines)
    return 0


BEGIN, END = '<!-- bench_node: begin -->', '<!-- bench_node: end -->'


def write_block(path: Path, lines: Sequence[str]) -> None:
    """Replace the text between :data:`BEGIN` and :data:`END` in ``path`` with ``lines``."""
    text = path.read_text()
    block = '\n'.join((BEGIN, *lines, END))
    pattern = re.compile(re.escape(BEGIN) + '.*?' + re.escape(END), re.DOTALL)
    if not pattern.search(text):
        raise SystemExit(f'bench_node: {path} has no {BEGIN} ... {END} block')
    path.write_text(pattern.sub(lambda _: block, text, count=1))


if __name__ == '__main__':
    sys.exit(main())
