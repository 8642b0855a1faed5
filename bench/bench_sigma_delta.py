"""Speed of the force-feedback loop's sequential part: periods per second, and numba's costs.

The comparator recurrence as shipped (:func:`mems_accel.readout.sigma_delta.run_loop`, which
calls the numba kernel of :mod:`mems_accel.readout.loop_kernel`) against the same recurrence
run by CPython (the kernel's ``py_func``: the same source, not compiled), bits asserted equal;
the kernel with a 255-level quantizer; the whole ``Sensor.simulate`` of three axes in force
feedback; and, each in fresh processes (median of ``--repeat``): ``import numba``, the import
of the loop's module (numba is not imported with it), and the kernel's first call with an
empty on-disk cache (compile) and with a filled one (load), in a temporary
``NUMBA_CACHE_DIR``. One row per case.

    python bench/bench_sigma_delta.py [--periods 1000000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from mems_accel import Commands, Sensor
from mems_accel.motion.dynamics import discretize, propagate
from mems_accel.readout import loop_kernel
from mems_accel.readout import sigma_delta as sd

LOOP = {'sense_topology': 'differential', 'readout_mode': 'force_feedback'}

#: Run in a fresh process: prints the seconds of one step.
IMPORT_NUMBA = 'import time; t = time.perf_counter(); import numba; print(time.perf_counter() - t)'
IMPORT_LOOP = (
    'import sys, time; t = time.perf_counter(); import mems_accel.readout.sigma_delta; '
    "print(time.perf_counter() - t); assert 'numba' not in sys.modules"
)
FIRST_CALL = """
import time
import numpy as np
import numba
from mems_accel.readout import loop_kernel as lk
n = 10
t = time.perf_counter()
lk.comparator_loop(
    np.zeros(n), np.zeros(n), np.zeros(n), (1.0, 0.0, 0.0, 1.0), (0.0, 0.0), force_n=1.0,
    lead=0.8, integral_gain=1e-3, stop_m=1.0, offset_m=0.0, state=(0.0, 0.0, 0.0, 0.0, False),
    bits=np.empty(n, np.int8), seen=np.empty(n), seen_v=np.empty(n),
    arrivals=np.zeros(0, np.int64), speeds=np.zeros(0),
)
print(time.perf_counter() - t, sum(lk.kernel().stats.cache_hits.values()))
"""


def _fresh(code: str, env: dict[str, str]) -> list[str]:
    done = subprocess.run(
        [sys.executable, '-c', code], env=env, capture_output=True, text=True, check=True
    )
    return done.stdout.split()


def costs(repeat: int) -> None:
    """numba's one-off costs, each in fresh processes, median of ``repeat``."""
    rows: dict[str, list[float]] = {
        'import numba': [],
        'import mems_accel.readout.sigma_delta (numba not imported)': [],
        'first kernel call, empty cache (compile and store)': [],
        'first kernel call, filled cache (load)': [],
    }
    names = list(rows)
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as cache:
            env = {**os.environ, 'NUMBA_CACHE_DIR': cache}
            rows[names[0]].append(float(_fresh(IMPORT_NUMBA, env)[0]))
            rows[names[1]].append(float(_fresh(IMPORT_LOOP, env)[0]))
            cold, hits = _fresh(FIRST_CALL, env)
            assert hits == '0', 'the cache was not empty'
            rows[names[2]].append(float(cold))
            warm, hits = _fresh(FIRST_CALL, env)
            assert hits == '1', 'the cache was not used'
            rows[names[3]].append(float(warm))
    print(f'| one-off cost, fresh process | seconds (median of {repeat}) |')
    print('| --- | ---: |')
    for name, values in rows.items():
        print(f'| {name} | {statistics.median(values):.3f} |')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--periods', type=int, default=1_000_000)
    parser.add_argument('--repeat', type=int, default=3)
    args = parser.parse_args()
    sensor = Sensor.from_values(LOOP)
    settings = sd.LoopSettings.of(sensor.params)
    model = sensor.axes['x']
    force = settings.feedback_force_n(model)
    tau = np.arange(args.periods) * 1e-6
    x_in, v_in = propagate(model.oscillator, 0.0, 0.0, 0.3 * force, 0.0, tau)
    step = discretize(model.oscillator, settings.period_ns)
    (a11, a12), (a21, a22) = step.state_matrix.tolist()
    g1, g2 = step.input_now.tolist()

    def shipped(levels: int = 2) -> np.ndarray:
        return sd.run_loop(
            model.oscillator,
            settings.period_ns,
            x_in,
            v_in,
            force_n=force,
            lead=settings.lead,
            integral_gain=settings.integral_gain,
            stop_m=model.stop_m,
            levels=levels,
            full_scale_m=settings.quantizer_full_scale_m(model),
        ).bits

    def python() -> np.ndarray:
        bits = np.empty(x_in.size, np.int8)
        loop_kernel.kernel().py_func(
            x_in,
            v_in,
            np.zeros(x_in.size),
            (a11, a12, a21, a22),
            (g1, g2),
            force,
            settings.lead,
            settings.integral_gain,
            model.stop_m,
            0.0,
            2,
            1.0,
            0.0,
            0.0,
            0.0,
            0.0,
            False,
            bits,
            np.empty(x_in.size),
            np.empty(x_in.size),
            np.zeros(0, np.int64),
            np.zeros(0),
        )
        return bits

    def multi_bit() -> np.ndarray:
        return shipped(255)

    import numba

    shipped()  # compile or load the kernel: its one-off costs are timed below
    multi_bit()
    cases = {
        f'run_loop, numba {numba.__version__} kernel (shipped)': shipped,
        'the same recurrence in CPython (py_func)': python,
    }
    reference = shipped()
    print(f'| case | periods | periods/s (median of {args.repeat}) |')
    print('| --- | ---: | ---: |')
    rates = {}
    for name, case in cases.items():
        times = []
        for _ in range(args.repeat):
            start = time.perf_counter()
            bits = case()
            times.append(time.perf_counter() - start)
        assert np.array_equal(bits, reference), name
        rates[name] = args.periods / statistics.median(times)
        print(f'| {name} | {args.periods:.0e} | {rates[name]:.3g} |')
    times = []
    for _ in range(args.repeat):
        start = time.perf_counter()
        multi_bit()
        times.append(time.perf_counter() - start)
    rate = args.periods / statistics.median(times)
    print(f'| run_loop, 255 levels (int16 codes) | {args.periods:.0e} | {rate:.3g} |')
    stamps = np.arange(0, args.periods * 1000, 1_000_000)
    commands = Commands(stamps_ns=[0], values=[[100.0, -50.0, 20.0]])
    start = time.perf_counter()
    sensor.simulate(stamps, accel_mps2=commands)
    wall = time.perf_counter() - start
    print(f'| Sensor.simulate, 3 axes | 3 x {args.periods:.0e} | {3 * args.periods / wall:.3g} |')
    first, second = rates.values()
    print(f'\nkernel / CPython: {first / second:.1f}x\n')
    costs(args.repeat)


if __name__ == '__main__':
    main()
