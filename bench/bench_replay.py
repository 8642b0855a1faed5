"""Benchmark: replay throughput and memory, the MCAP writers against each other.

One run, one machine, side by side. A step scenario bag is replayed at 1 MHz; the tables give
output samples per second (each sample is four messages: displacement, capacitance,
imu/data_raw, delta_velocity):

- simulate: the exact model alone (three axes, vectorized, no bag);
- encode: the bulk CDR encoding of the four messages (``OutputEncoder.encode_many``);
- compress: lz4 (the frames mcap-rust writes, and the block writer's: no content checksum,
  independent blocks), zstd and crc32 of the same bytes as 1 MiB pieces, and whether each
  releases the GIL (a Python loop's speed in the main thread while another thread
  compresses, against its speed alone: near 1 released, near 0 held);
- write: the already-encoded messages into a bag, by rosbags' writer (mcap, sqlite3), by
  foxglove-sdk's compiled writer (a call per message: the old path) and by the block writer
  (chunks built whole with numpy: the new path), each chunk compression; and the limit: the
  same bytes written to a file as they are, no framing;
- replay: the whole tool end to end (read commands, simulate, encode, write): rosbags' writer,
  foxglove-sdk's one stage after the other (the old path), the block writer one stage after
  the other and overlapped (the new path: the next block simulated and encoded in a thread),
  each compression, and the bag's bytes per sample; and the fixed cost of a run (the same bag
  at 1 kHz), with the rate of the samples beyond it;
and the peak resident memory of ``replay`` run as a subprocess for a short and a 100x longer
bag (bounded memory: the same peak).

Each stage and each replay is also given as CPU microseconds per sample (every thread of the
process). The machine is shared: the CPU time is about what an idle machine's wall time would
be for one thread, and it moves far less with the load than the wall time does.

Run: ``.venv/bin/python bench/bench_replay.py`` (``--long-s 2`` for a 2e6-sample memory run
instead of 2e7).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import zlib
from collections.abc import Callable
from pathlib import Path

import numpy as np
import zstandard

from mems_accel import Sensor
from mems_accel.config.params import NodeSettings, SensorParams
from mems_accel.constants import AXES
from mems_accel.io.bags import BagWriter
from mems_accel.io.bags.mcap_blocks import _compressor
from mems_accel.io.messages import OutputEncoder, output_types
from mems_accel.io.replay import CHUNK, grid, prepare, read_commands, replay
from mems_accel.readout.chain import Readings

BIN = Path(sys.executable).parent
RATE = 1e6
COMPRESSIONS = ('zstd', 'lz4', 'none')
#: End-to-end runs of each variant, taken round robin.
REPEATS = 5
#: The same bag replayed at 1 kHz (201 samples): the fixed cost of a run (source bag and
#: metadata read, topics declared, model set up, metadata.yaml written) [Hz].
FIXED_RATE = 1e3
#: The child's own peak RSS: VmHWM of /proc/self/status. (``ru_maxrss`` is not: Linux keeps
#: the maximum across exec, so it starts at the RSS of the forking benchmark process.)
PEAK = (
    'def _peak_kb():\n'
    '    with open("/proc/self/status") as status:\n'
    '        return next(int(l.split()[1]) for l in status if l.startswith("VmHWM:"))\n'
)


def scenario(path: Path, duration_s: float) -> None:
    subprocess.run(
        [str(BIN / 'scenario'), 'step', '--out', str(path), '--duration', str(duration_s)],
        check=True,
        capture_output=True,
    )


def peak_rss_mb(args: list[str]) -> tuple[float, float]:
    """Peak RSS [MB] and wall time [s] of ``replay ARGS`` in a fresh interpreter."""
    code = (
        PEAK + 'import sys\n'
        'from mems_accel.cli.replay import main\n'
        'main(sys.argv[1:])\n'
        'print(_peak_kb())\n'
    )
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, '-c', code, *args], check=True, capture_output=True, text=True
    )
    return int(done.stdout.strip().splitlines()[-1]) / 1024, time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--long-s', type=float, default=20.0, help='memory run [s of bag]')
    parser.add_argument(
        '--dir',
        type=Path,
        default=Path('/dev/shm') if Path('/dev/shm').is_dir() else None,
        help='where the bags go (default /dev/shm: memory, so that the disk and its '
        'writeback of earlier rows do not time the writers)',
    )
    args = parser.parse_args(argv)
    load_before = os.getloadavg()[0]
    work = Path(tempfile.mkdtemp(prefix='bench_replay_', dir=args.dir))
    try:
        bag = work / 'step'
        scenario(bag, 0.2)
        log = read_commands(bag)
        sensor = Sensor()
        stamps = grid(log.start_ns, log.end_ns, RATE)
        n = stamps.size
        rows: list[tuple[str, float, float]] = []

        clock = Clock()
        prepared = prepare(sensor, log)
        x = np.zeros((n, 3))
        for first in range(0, n, CHUNK):
            chunk = stamps[first : first + CHUNK]
            for column, axis in enumerate(AXES):
                x[first : first + chunk.size, column] = prepared[axis].evaluate(chunk)[0]
        rows.append(('simulate (3 axes)', *clock.per(n)))

        encoder = OutputEncoder(
            'imu_link', (1e-6,) * 9, sense_topology='single', readout_mode='open_loop'
        )
        blocks = [slice(first, first + CHUNK) for first in range(0, n, CHUNK)]
        payloads = []
        clock = Clock()
        for sl in blocks:
            payloads.append(encoder.encode_many(stamps[sl], Readings(x[sl], x[sl], x[sl])))
        rows.append(('encode CDR (4 messages)', *clock.per(n)))

        data = b''.join(blob for block in payloads for blob, _ in block.values())
        pieces = [data[i : i + 2**20] for i in range(0, len(data), 2**20)]
        codecs: dict[str, Callable[[bytes], object]] = {
            'lz4 as mcap-rust (content checksum, linked blocks)': _compressor(
                'lz4', exact_lz4=True
            ),
            'lz4 as the block writer (no checksum, independent blocks)': _compressor('lz4'),
            'zstd': zstandard.ZstdCompressor(level=3).compress,
            'crc32': zlib.crc32,
        }
        gil: dict[str, float] = {}
        for name, codec in codecs.items():
            clock = Clock()
            for piece in pieces:
                codec(piece)
            rows.append((f'{name} of the encoded bytes, 1 MiB pieces', *clock.per(n)))
            gil[name] = _python_speed_beside(lambda codec=codec: [codec(p) for p in pieces])

        def write(name: str, **options: object) -> tuple[float, float]:
            clock = Clock()
            with BagWriter(work / f'raw_{name}', **options) as writer:  # type: ignore[arg-type]
                for topic, kind in output_types('single', readout_mode='open_loop').items():
                    writer.add_topic(topic, kind)
                for sl, block in zip(blocks, payloads, strict=True):
                    for topic, (blob, size) in block.items():
                        writer.write_block(topic, stamps[sl], blob, size)
            rate = clock.per(n)
            shutil.rmtree(work / f'raw_{name}')
            return rate

        rows.append(('write, rosbags mcap', *write('old_mcap')))
        rows.append(('write, rosbags sqlite3', *write('sqlite3', storage='sqlite3')))
        for compression in COMPRESSIONS:
            rate = write(
                f'fox_{compression}', compiled=True, compression=compression, engine='foxglove'
            )
            rows.append((f'write, foxglove-sdk mcap {compression} (old)', *rate))
            rate = write(f'new_{compression}', compiled=True, compression=compression)
            rows.append((f'write, block writer mcap {compression} (new)', *rate))
        clock = Clock()
        with (work / 'raw.bin').open('wb') as stream:
            for block in payloads:
                for blob, _ in block.values():
                    stream.write(blob)
        limit = clock.per(n)
        (work / 'raw.bin').unlink()
        rows.append(('write the same bytes to a file (the limit)', *limit))

        variants: dict[str, dict[str, object]] = {
            'rosbags': {'compiled': False},
            'sqlite3': {'storage': 'sqlite3'},
            **{
                f'fox_{c}': {'compression': c, 'engine': 'foxglove', 'overlap': False}
                for c in COMPRESSIONS
            },
            **{f'seq_{c}': {'compression': c, 'overlap': False} for c in COMPRESSIONS},
            **{c: {'compression': c} for c in COMPRESSIONS},
        }
        times: dict[str, list[float]] = {key: [] for key in variants}
        fixed: dict[str, list[float]] = {key: [] for key in variants}
        cpu: dict[str, list[float]] = {key: [] for key in variants}
        per_sample: dict[str, float] = {}
        for _repeat in range(REPEATS):  # round robin: a change of load hits every variant
            for key, options in variants.items():
                for rate_hz, taken in ((RATE, times), (FIXED_RATE, fixed)):
                    out = work / f'out_{key}'
                    clock = Clock()
                    replay(
                        bag,
                        out,
                        params=SensorParams(),
                        settings=NodeSettings(),
                        rate_hz=rate_hz,
                        **options,  # type: ignore[arg-type]
                    )
                    taken[key].append(time.perf_counter() - clock.wall)
                    if rate_hz == RATE:
                        cpu[key].append((time.process_time() - clock.cpu) / n * 1e6)
                        (data,) = [p for p in out.iterdir() if p.suffix in ('.mcap', '.db3')]
                        per_sample[key] = data.stat().st_size / n
                    shutil.rmtree(out)
        e2e = {
            key: (
                n / float(np.median(times[key])),
                float(np.median(fixed[key])),
                n / max(float(np.median(times[key]) - np.median(fixed[key])), 1e-9),
                float(np.median(cpu[key])),
                per_sample[key],
            )
            for key in variants
        }

        print(
            f'{n} output samples at {RATE:.0e} Hz (0.2 s step bag), one run in {work.parent}; '
            f'replay: median of {REPEATS}, round robin; load average {load_before:.1f} before, '
            f'{os.getloadavg()[0]:.1f} after, on {os.cpu_count()} cores\n'
        )
        print('| stage | output samples/s | CPU us per sample |')
        print('| --- | ---: | ---: |')
        for name, rate, cpu_us in rows:
            print(f'| {name} | {rate:.3g} | {cpu_us:.2f} |')
        print('\n| beside a thread running | Python loop speed / alone |')
        print('| --- | ---: |')
        for name, ratio in gil.items():
            print(f'| {name} | {ratio:.2f} |')
        old_rate = e2e['fox_lz4'][0]
        print(
            '\n| replay end to end | samples/s | vs old lz4 | fixed s per run | samples/s '
            'beyond it | CPU us per sample | bag bytes per sample |'
        )
        print('| --- | ---: | ---: | ---: | ---: | ---: | ---: |')
        labels = {
            'rosbags': 'rosbags writer, mcap',
            'sqlite3': 'rosbags writer, sqlite3',
            **{f'fox_{c}': f'foxglove-sdk, mcap {c}, stages in turn (old)' for c in COMPRESSIONS},
            **{f'seq_{c}': f'block writer, mcap {c}, stages in turn' for c in COMPRESSIONS},
            **{c: f'block writer, mcap {c}, overlapped (new)' for c in COMPRESSIONS},
        }
        for key, (rate, cost, beyond, cpu_us, size) in e2e.items():
            print(
                f'| {labels[key]} | {rate:.3g} | {rate / old_rate:.2f}x | {cost:.3f} | '
                f'{beyond:.3g} | {cpu_us:.2f} | {size:.1f} |'
            )

        long_bag = work / 'long'
        scenario(long_bag, args.long_s)
        long_n = grid(0, round(args.long_s * 1e9), RATE).size
        print('\n| peak RSS of replay | samples | MB | wall s |')
        print('| --- | ---: | ---: | ---: |')
        for label, source, count, extra in (
            ('compiled, lz4 (new default)', bag, n, []),
            ('rosbags writer (old)', bag, n, ['--compression', 'none']),
            ('compiled, lz4 (new default)', long_bag, long_n, ['--max-samples', '1e9']),
        ):
            out = work / f'mem_{source.name}_{len(extra)}'
            args_ = [str(source), '--out', str(out), '--rate', '1e6', *extra]
            if label.startswith('rosbags'):
                mb, wall = _old_peak(args_)
            else:
                mb, wall = peak_rss_mb(args_)
            shutil.rmtree(out, ignore_errors=True)
            print(f'| {label} | {count:.0e} | {mb:.0f} | {wall:.1f} |')
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


class Clock:
    """Wall and process CPU time from its making (CPU: every thread of the process)."""

    def __init__(self) -> None:
        self.wall = time.perf_counter()
        self.cpu = time.process_time()

    def per(self, n: int) -> tuple[float, float]:
        """Samples per second of wall time, and CPU microseconds per sample, for ``n``."""
        wall, cpu = time.perf_counter() - self.wall, time.process_time() - self.cpu
        return n / wall, cpu / n * 1e6


def _python_speed_beside(work: Callable[[], object]) -> float:
    """A pure-Python loop's iterations per second while ``work`` runs in another thread,
    over its speed alone: near 1 when ``work`` releases the GIL (and a core is free), near 0
    when it holds it."""

    def spin(seconds: float, busy: threading.Event | None) -> float:
        count = 0
        start = time.perf_counter()
        while (busy is None and time.perf_counter() - start < seconds) or (
            busy is not None and busy.is_set()
        ):
            count += 1
        return count / (time.perf_counter() - start)

    alone = spin(0.3, None)
    busy = threading.Event()
    busy.set()

    def run() -> None:
        for _ in range(3):
            work()
        busy.clear()

    thread = threading.Thread(target=run)
    thread.start()
    beside = spin(0.0, busy)
    thread.join()
    return beside / alone


def _old_peak(args: list[str]) -> tuple[float, float]:
    """:func:`peak_rss_mb` of the replay with rosbags' writer (``compiled=False``)."""
    code = (
        PEAK + 'import functools, sys\n'
        'from mems_accel.cli import replay as cli\n'
        'cli.replay = functools.partial(cli.replay, compiled=False)\n'
        'cli.main(sys.argv[1:])\n'
        'print(_peak_kb())\n'
    )
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, '-c', code, *args], check=True, capture_output=True, text=True
    )
    return int(done.stdout.strip().splitlines()[-1]) / 1024, time.perf_counter() - start


if __name__ == '__main__':
    sys.exit(main())
