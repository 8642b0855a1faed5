"""The readout engines: the same bits as the pipelines they wrap, and one table of what each
mode supports."""

from __future__ import annotations

import numpy as np
import pytest

from mems_accel import Commands, Sensor
from mems_accel.config.modes import (
    SUPPORTS,
    check_output_mode,
    check_topology,
    published_topology,
)
from mems_accel.constants import AXES
from mems_accel.errors import CommandError, ParameterError
from mems_accel.readout.chain import Readings
from mems_accel.readout.sigma_delta import ForceFeedback, LoopSettings
from mems_accel.sensor.engines import (
    ENGINES,
    ForceFeedbackEngine,
    OpenLoopEngine,
    engine_for,
    front_end,
)
from mems_accel.sensor.live import LiveSensor

LOOP = {'sense_topology': 'differential', 'readout_mode': 'force_feedback'}
#: A small grid over what changes the engines' paths: topology, noise (seeded), turn-on
#: bias, a readout filter (which rides on the motion), the ADC, and the loop.
GRID = {
    'open_loop': {},
    'noise': {'readout_noise_mps2_per_rthz': 1e-3, 'noise_seed': 3},
    'turn_on_bias': {'turn_on_bias_sigma_mps2': 0.01, 'noise_seed': 5},
    'differential_lowpass2_adc': {
        'sense_topology': 'differential',
        'readout_filter': 'lowpass2',
        'adc_bits': 12,
        'adc_full_scale_mps2': 50.0,
    },
    'integrate_dump': {'readout_filter': 'integrate_dump', 'readout_noise_mps2_per_rthz': 1e-3},
    'force_feedback': LOOP,
}
MS = 1_000_000
STAMPS = np.arange(0, 5 * MS, 10_000, dtype=np.int64)  # 100 kHz for 5 ms


def commands(amplitude_mps2: float) -> Commands:
    """Steps on x and z every 1 ms from 0 (8000 m/s^2 drives the mass onto the stop)."""
    t = np.arange(0, 4 * MS, MS, dtype=np.int64)
    values = np.zeros((t.size, 3))
    values[:, 0] = amplitude_mps2 * np.array([1.0, 0.5, -1.0, 0.0])
    values[:, 2] = amplitude_mps2 / 3
    return Commands(t, values)


def wrapped(sensor: Sensor, accel: Commands, stamps: np.ndarray) -> tuple[Readings, np.ndarray]:
    """The pipeline each engine wraps, built by hand from its parts as the callers did:
    the prepared axes read by a readout chain, or the sigma-delta loop."""
    rate = 1.0e5
    segments = sensor.input_segments(accel_mps2=accel)
    if sensor.params.readout_mode == 'force_feedback':
        loop = ForceFeedback(
            sensor.axes,
            LoopSettings.of(sensor.params),
            segments,
            start_ns=0,
            output_rate_hz=rate,
            readout=sensor.readout(rate_hz=rate),
        )
        return loop.block(stamps)
    prepared = sensor.prepare(accel_mps2=accel, start_ns=0, end_ns=int(stamps[-1]))
    x = np.column_stack([prepared[axis].evaluate(stamps)[0] for axis in AXES])
    v = np.column_stack([prepared[axis].evaluate(stamps)[1] for axis in AXES])
    readings = sensor.readout(rate_hz=rate).block(stamps, x, front_end(prepared, stamps))
    return readings, v


def same(a: np.ndarray | None, b: np.ndarray | None) -> bool:
    """Bit for bit (NaN nowhere expected)."""
    if a is None or b is None:
        return a is b
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize('amplitude', [20.0, 8000.0])
@pytest.mark.parametrize('name', list(GRID))
def test_every_engine_gives_the_bits_of_the_pipeline_it_wraps(name: str, amplitude: float) -> None:
    """A run evaluated in three uneven blocks gives bit for bit what the hand-built pipeline
    gives in one, and ``Sensor.simulate`` does the same; the contacts (on the stop at 8000
    m/s^2) and the plates agree."""
    sensor = Sensor.from_values(GRID[name])
    accel = commands(amplitude)
    expected, velocity = wrapped(sensor, accel, STAMPS)
    run = sensor.engine.run(
        sensor,
        sensor.input_segments(accel_mps2=accel),
        start_ns=0,
        end_ns=int(STAMPS[-1]),
        rate_hz=1.0e5,
    )
    parts = [run.block(part) for part in np.split(STAMPS, [7, 180])]
    fields = ('displacement_m', 'capacitance_f', 'acceleration_mps2', 'opposite_capacitance_f')
    for field in fields:
        got = [getattr(readings, field) for readings, _ in parts]
        joined = None if got[0] is None else np.concatenate(got)
        assert same(joined, getattr(expected, field)), field
    assert same(np.concatenate([v for _, v in parts]), velocity)
    result = Sensor.from_values(GRID[name]).simulate(STAMPS, accel_mps2=accel)
    assert same(result.acceleration_mps2, expected.acceleration_mps2)
    assert same(result.displacement_m, expected.displacement_m)
    counts = run.contact_counts
    assert counts == {axis: len(events) for axis, events in run.contact_events.items()}
    assert counts == {axis: len(events) for axis, events in result.contacts.items()}
    assert (counts['x'] > 0) == (amplitude > 1000.0)  # 8000 m/s^2 is past every range here
    assert run.topology == published_topology(
        sensor.params.readout_mode, sensor.params.sense_topology
    )
    assert (expected.opposite_capacitance_f is not None) == (run.topology == 'differential')


def test_engine_covariance_is_the_readouts_or_unknown() -> None:
    """Open loop publishes the readout's white-noise covariance, ``(q^2 / 12) + N^2 f_s / 2``
    per axis on the diagonal; force feedback zeros (REP 145: unknown), its noise is tonal."""
    noisy = Sensor.from_values(GRID['noise'])
    segments = noisy.input_segments()
    run = noisy.engine.run(noisy, segments, start_ns=0, end_ns=MS, rate_hz=1.0e5)
    variance = (1e-3) ** 2 * 1.0e5 / 2
    assert run.covariance[0] == pytest.approx(variance, rel=1e-12)
    assert run.covariance[4] == run.covariance[8] == run.covariance[0]
    loop = Sensor.from_values(LOOP)
    loop_run = loop.engine.run(loop, loop.input_segments(), start_ns=0, end_ns=MS, rate_hz=1e5)
    assert loop_run.covariance == (0.0,) * 9


def test_the_engine_is_chosen_once_by_readout_mode() -> None:
    assert set(ENGINES) == set(SUPPORTS) == {'open_loop', 'force_feedback'}
    assert isinstance(engine_for(Sensor().params), OpenLoopEngine)
    assert isinstance(Sensor.from_values(LOOP).engine, ForceFeedbackEngine)


def test_force_feedback_needs_differential_sensing_in_one_place() -> None:
    """The refusal of one electrode comes from the table, with the same words for
    ``engine_for`` and ``LoopSettings.of``; open loop runs on either."""
    single = Sensor.from_values({'readout_mode': 'force_feedback'}).params
    with pytest.raises(ParameterError, match='needs sense_topology differential') as first:
        engine_for(single)
    with pytest.raises(ParameterError) as second:
        LoopSettings.of(single)
    assert str(first.value) == str(second.value)
    for topology in ('single', 'differential'):
        check_topology('open_loop', topology)
    assert published_topology('force_feedback', 'single') == 'differential'
    assert published_topology('open_loop', 'single') == 'single'


def test_on_input_and_a_start_state_are_open_loop_only() -> None:
    check_output_mode('open_loop', 'on_input')
    check_output_mode('force_feedback', 'grid')
    with pytest.raises(ParameterError, match='on_input cannot go with readout_mode'):
        Sensor.from_values(LOOP).engine.check(output_mode='on_input')
    sensor = Sensor.from_values(LOOP)
    state = {axis: model.rest_state for axis, model in sensor.axes.items()}
    with pytest.raises(CommandError, match='start state is for open loop'):
        sensor.engine.run(
            sensor, sensor.input_segments(), start_ns=0, end_ns=MS, rate_hz=1e5, state=state
        )


@pytest.mark.filterwarnings('error::RuntimeWarning')  # refused as a command, not by numpy
@pytest.mark.parametrize('values', [{'input_hold': 'foh'}, {**LOOP, 'input_hold': 'foh'}])
def test_a_refused_live_command_puts_the_snapshot_back(values: dict[str, object]) -> None:
    """A first-order-hold command whose slope overflows (1e308 m/s^2 after 0) is refused:
    the commands and the engine's state swap back as one frozen value, so every later sample
    is bit for bit that of a sensor that never got it, and the input is what it was."""
    sensor = Sensor.from_values(values)
    loop = LoopSettings.of(sensor.params) if 'readout_mode' in values else None

    def live() -> LiveSensor:
        return LiveSensor(sensor.axes, start_ns=0, hold='foh', loop=loop)

    refused, clean = live(), live()
    for t in range(0, 3 * MS, 100_000):
        for each in (refused, clean):
            if t == MS:
                each.command('accel', t - 200_000, [5.0, 0.0, -2.0], now_ns=t)
            each.sample(t)
        if t == 2 * MS:
            before = refused._snapshot()
            outcome = refused.command('accel', t - 100_000, [1e308] * 3, now_ns=t)
            assert outcome == 'rejected'
            after = refused._snapshot()
            assert after.engine == before.engine
            assert after.input.streams == before.input.streams
    for t in range(3 * MS, 4 * MS, 100_000):
        assert refused.sample(t) == clean.sample(t)
    assert refused.counters.rejected == 1 and clean.counters.rejected == 0
