"""The live force-feedback loop in-process: the cost of a sample and of a late command.

``LiveSensor`` with ``readout_mode: force_feedback`` (three axes, 1 kHz output) for several
loop clocks, with Brownian force noise: the median cost of one sample (every loop period since
the previous sample, the decimator, a checkpoint), the share of one core that costs at 1 kHz,
and the median cost of a command that arrives 3 ms after its stamp (the loop restarts from the
checkpoint before it and re-runs 3 ms) with its next sample. The node adds its own work (about
25 % of a core at 1 kHz, ``bench_node.py``); ``bench_node.py --loop`` measures the node whole.

    python bench/bench_live_loop.py [--samples 400]
"""

from __future__ import annotations

import argparse
import statistics
import time

from mems_accel import Sensor
from mems_accel.readout.sigma_delta import LoopSettings
from mems_accel.sensor.live import LiveSensor

MS = 1_000_000


def measure(loop_rate_hz: float, samples: int) -> tuple[float, float]:
    """Median seconds per sample, and per late command plus its sample."""
    sensor = Sensor.from_values(
        {
            'sense_topology': 'differential',
            'readout_mode': 'force_feedback',
            'loop_rate_hz': loop_rate_hz,
            'brownian_noise': True,
            'damping_n_s_per_m': 1e-6,
        }
    )
    settings = LoopSettings.of(sensor.params)
    settings.warm_up(sensor.axes['x'])
    live = LiveSensor(
        sensor.axes,
        start_ns=0,
        readout=sensor.readout(rate_hz=1000.0),
        loop=settings,
        max_command_latency_ns=5 * MS,
    )
    plain, late = [], []
    for k in range(1, samples + 1):
        t = k * MS
        if k % 10 == 0:  # a command 3 ms late, then its sample
            start = time.perf_counter()
            live.command('accel', t - 3 * MS, (float(k % 20), 0.0, 0.0), now_ns=t)
            live.sample(t)
            late.append(time.perf_counter() - start)
        else:
            start = time.perf_counter()
            live.sample(t)
            plain.append(time.perf_counter() - start)
    return statistics.median(plain), statistics.median(late)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--samples', type=int, default=400)
    args = parser.parse_args()
    print(
        '| loop clock | sample ms (median) | share of a core at 1 kHz | late command + sample ms |'
    )
    print('| ---: | ---: | ---: | ---: |')
    for rate in (2.5e5, 1e6, 2e6, 4e6):
        sample_s, late_s = measure(rate, args.samples)
        print(
            f'| {rate:.2g} Hz | {1e3 * sample_s:.3f} | {100 * sample_s * 1e3:.0f} % | '
            f'{1e3 * late_s:.3f} |',
            flush=True,
        )


if __name__ == '__main__':
    main()
