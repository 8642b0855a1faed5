"""The live model without ROS: commands at their stamps, late and bad ones, no jumps."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from mems_accel import Commands, Sensor
from mems_accel.analysis.closed_form import ramp_response_m, step_response_m
from mems_accel.sensor.live import LiveSensor, Sample

SENSOR = Sensor()
X = SENSOR.axes['x']
K, M = X.stiffness_n_per_m, X.proof_mass_kg
T0 = 1_700_000_000_000_000_000  # a realistic ROS time: beyond 2^53 ns, so no float time
MS = 1_000_000


def _step(ts: np.ndarray, t_cmd: int, accel: float, damping: float = 0.0) -> np.ndarray:
    return step_response_m(
        np.maximum(ts - t_cmd, 0) / 1e9,
        force_n=M * accel,
        stiffness_n_per_m=K,
        mass_kg=M,
        damping_n_s_per_m=damping,
    )


def test_a_late_command_acts_from_its_stamp() -> None:
    live = LiveSensor(SENSOR.axes, start_ns=T0)
    t_cmd = T0 + 10 * MS
    stamps, xs = [], []
    for k in range(40):
        t = T0 + k * MS + 37  # off-grid, like a jittery timer
        if k == 13:  # arrives 3 ms after its stamp, within the 5 ms window
            assert live.command('accel', t_cmd, [100.0, 0.0, 0.0], now_ns=t) == 'applied'
        sample = live.sample(t)
        stamps.append(t)
        xs.append(sample.displacement_m[0])
    ts = np.array(stamps)
    expected = _step(ts - T0, t_cmd - T0, 100.0)
    after = np.arange(40) >= 13
    assert np.max(np.abs(np.array(xs) - expected)[after]) < 1e-12 * M * 100.0 / K
    assert np.all(np.array(xs)[:13] == 0.0)  # published before it arrived: at rest


@pytest.mark.parametrize(('stamp_offset', 'outcome'), [(-20 * MS, 'late'), (7 * MS, 'future')])
def test_stamps_outside_the_window_act_on_arrival(stamp_offset: int, outcome: str) -> None:
    live = LiveSensor(SENSOR.axes, start_ns=T0)
    now = T0 + 30 * MS
    live.sample(now)
    assert live.command('accel', now + stamp_offset, [50.0, 0, 0], now_ns=now) == outcome
    t = now + 77_000
    x = live.sample(t).displacement_m[0]
    assert x == pytest.approx(float(_step(np.array([t - now]), 0, 50.0)[0]), rel=1e-12)
    assert getattr(live.counters, outcome) == 1


def test_zero_stamp_means_now() -> None:
    live = LiveSensor(SENSOR.axes, start_ns=T0)
    now = T0 + 3 * MS
    assert live.command('force', 0, [1e-9, 0, 0], now_ns=now) == 'applied'
    x = live.sample(now + 50_000).displacement_m[0]
    assert x == pytest.approx(
        1e-9 / K * (1 - math.cos(X.oscillator.natural_frequency_rad_per_s * 50e-6)), rel=1e-12
    )


@pytest.mark.parametrize('values', [[math.nan, 0, 0], [0, math.inf, 0], [1e308, 0, 0], [1, 2]])
def test_bad_commands_change_nothing(values: list[float]) -> None:
    live = LiveSensor(SENSOR.axes, start_ns=T0)
    live.command('accel', T0 + MS, [10.0, 0, 0], now_ns=T0 + MS)
    reference = LiveSensor(SENSOR.axes, start_ns=T0)
    reference.command('accel', T0 + MS, [10.0, 0, 0], now_ns=T0 + MS)
    assert live.command('force', T0 + 2 * MS, values, now_ns=T0 + 2 * MS) == 'rejected'
    assert live.counters.rejected == 1 and live.counters.last_rejection
    for k in range(3, 9):
        t = T0 + k * MS
        assert live.sample(t) == reference.sample(t)


def test_live_first_order_hold_follows_a_ramp_exactly() -> None:
    live = LiveSensor(SENSOR.axes, start_ns=T0, hold='foh')
    slope = 1000.0  # m/s^2 per s
    xs, ts = [], []
    for k in range(60):
        t = T0 + k * MS
        live.command('accel', t, [slope * k * 1e-3, 0, 0], now_ns=t)
        for sub in range(4):
            ts.append(t + sub * 250_000)
            xs.append(live.sample(ts[-1]).displacement_m[0])
    tau = (np.array(ts) - T0) / 1e9
    expected = ramp_response_m(tau, slope_n_per_s=M * slope, stiffness_n_per_m=K, mass_kg=M)
    amplitude = M * slope / (K * X.oscillator.natural_frequency_rad_per_s)
    # Each command corrects the segment behind it (period 1 ms < 5 ms window), and a ramp's
    # extrapolation is the ramp: exact but for the first segment, where the slope was unknown.
    later = tau >= 2e-3
    assert np.max(np.abs(np.array(xs) - expected)[later]) < 1e-9 * amplitude


def test_reconfigure_keeps_the_state_continuous() -> None:
    live = LiveSensor(SENSOR.axes, start_ns=T0)
    live.command('accel', T0, [100.0, 0, 0], now_ns=T0)
    before = live.sample(T0 + 2 * MS + 12_345)
    damped = Sensor.from_values({'damping_n_s_per_m': 1e-6}).axes
    live.reconfigure(damped, 'zoh')
    again = live.sample(T0 + 2 * MS + 12_345)
    assert again.displacement_m == before.displacement_m
    assert again.velocity_m_per_s == before.velocity_m_per_s
    settled = live.sample(T0 + 20 * MS).displacement_m[0]
    assert settled == pytest.approx(M * 100.0 / K, rel=1e-9)  # now it settles


def test_contact_is_counted_and_bounded() -> None:
    live = LiveSensor(SENSOR.axes, start_ns=T0)
    accel = 1.2 * X.rest_gap_m * K / M  # the static displacement would be 1.2 gap
    live.command('accel', T0, [accel, 0, 0], now_ns=T0)
    xs = [live.sample(T0 + k * 10_000).displacement_m[0] for k in range(100)]
    assert max(xs) == X.stop_m  # d0 - contact_gap: C stays finite
    assert live.counters.contacts == 1
    assert live.sample(T0 + 2 * MS).at_stop == (1, 0, 0)
    assert live.at_stop == (1, 0, 0)  # what the diagnostics report


def test_a_command_stamped_ahead_of_the_samples_leaves_earlier_samples_alone() -> None:
    # Under sim time a command can arrive before the samples up to its stamp are published.
    live = LiveSensor(SENSOR.axes, start_ns=T0)
    live.sample(T0)
    t_cmd = T0 + 10 * MS
    assert live.command('accel', t_cmd, [100.0, 0, 0], now_ns=t_cmd) == 'applied'
    stamps = np.array([T0 + k * MS for k in range(1, 30)])
    xs = np.array([live.sample(int(t)).displacement_m[0] for t in stamps])
    np.testing.assert_allclose(xs, _step(stamps, t_cmd, 100.0), rtol=0, atol=1e-12 * M * 100 / K)
    assert np.all(xs[stamps <= t_cmd] == 0.0)


def test_streamed_commands_match_the_offline_simulation() -> None:
    # In-order ZOH commands take the append fast path; late ones the rebuild. Both must give
    # what the offline simulation of the same commands gives, stops included.
    rng = np.random.default_rng(5)
    stamps = T0 + np.arange(300, dtype=np.int64) * MS
    values = np.zeros((300, 3))
    values[:, 0] = rng.choice([0.0, 1000.0, 2000.0], 300)
    values[:, 2] = rng.normal(0.0, 20.0, 300)
    live = LiveSensor(SENSOR.axes, start_ns=T0)
    xs = []
    for k, t in enumerate(stamps.tolist()):
        stamp = t - 2 * MS if k % 7 == 3 else t  # now and then a late one (re-propagated)
        live.command('accel', stamp, values[k], now_ns=t)
        xs.append(live.sample(t + 500_000).displacement_m)
    late = np.arange(300) % 7 == 3
    command_stamps = np.where(late, stamps - 2 * MS, stamps)
    order = np.argsort(command_stamps, kind='stable')
    offline = SENSOR.simulate(
        stamps + 500_000, start_ns=T0, accel_mps2=Commands(command_stamps[order], values[order])
    )
    assert offline.contacts['x'], 'the case must reach the stops'
    # A sample published before a late command arrived cannot contain it: compare the others.
    final = ~(
        np.isin(np.arange(300) + 1, np.flatnonzero(late))
        | np.isin(np.arange(300) + 2, np.flatnonzero(late))
    )
    np.testing.assert_allclose(
        np.array(xs)[final], offline.displacement_m[final], rtol=0, atol=1e-12 * X.rest_gap_m
    )


def _deep_size_b(root: object) -> int:
    """Bytes of every object reachable from ``root`` (numpy arrays with their data)."""
    import gc
    import sys
    import types

    seen: set[int] = set()
    stack = [root]
    total = 0
    while stack:
        item = stack.pop()
        if id(item) in seen or isinstance(item, (type, types.ModuleType, types.FunctionType)):
            continue
        seen.add(id(item))
        total += sys.getsizeof(item)
        stack.extend(gc.get_referents(item))
    return total


def _held_work(live: LiveSensor) -> int:
    """What one command re-propagates: the commands held and the input segments' pieces."""
    commands = live._input
    pieces = sum(s.start_ns.size for s in commands.segments.values())
    return sum(len(stream) for stream in commands.streams.values()) + pieces


def test_the_live_history_is_bounded_and_exact() -> None:
    # Zero-stamp commands with changing values at 500 Hz, one sample after each: the load
    # that grew the node's cost per command 16x over 1e5 commands. Memory is
    # measured as the size of everything the LiveSensor holds (tracemalloc slows this path
    # 40x); the work per command as the commands and input segments it holds, which each
    # command re-propagates (counted, not timed: the machine's load cannot decide it). 2e4
    # commands: a leak of one segment or 100 bytes per command shows 10x over the first block.
    count, block = 20_000, 2_000
    sensor = Sensor.from_values({'damping_n_s_per_m': 1e-6})
    rng = np.random.default_rng(3)
    values = rng.normal(0.0, 100.0, (count, 3))
    values[::200, 2] = 1000.0  # and now and then onto a stop, on z
    stamps = T0 + np.arange(count, dtype=np.int64) * 2 * MS
    rows = values.tolist()
    live = LiveSensor(sensor.axes, start_ns=T0)
    xs = np.zeros((count, 3))
    held = np.zeros(count, dtype=np.int64)
    sizes = {}
    for k, t in enumerate(stamps.tolist()):
        live.command('accel', 0, rows[k], now_ns=t)
        xs[k] = live.sample(t + MS).displacement_m
        held[k] = _held_work(live)
        if k + 1 in (block, count):
            sizes[k + 1] = _deep_size_b(live)
    assert live.counters.contacts >= 50, 'the case must reach the stops'
    assert sizes[count] < 1.1 * sizes[block] + 64_000, sizes
    first, last = held[:block].max(), held[-block:].max()
    assert 0 < last < 2.0 * first, (first, last)
    offline = sensor.simulate(stamps + MS, start_ns=T0, accel_mps2=Commands(stamps, values))
    scale = np.abs(offline.displacement_m).max()
    np.testing.assert_allclose(xs, offline.displacement_m, rtol=0, atol=1e-12 * scale)


def test_a_live_sample_is_the_dataclass_value() -> None:
    # the open-loop engine fills a Sample's fields directly (its hot path): the value must be
    # the one Sample(...) makes, field for field, equal and with the same hash and repr
    sensor = Sensor.from_values({'sense_topology': 'differential', 'sense_voltage_v': 0.2})
    live = LiveSensor(sensor.axes, start_ns=0, readout=sensor.readout(rate_hz=1e3))
    live.command('accel', 0, (1.0, -2.0, 9.81), now_ns=0)
    sample = live.sample(1_000_000)
    names = [field.name for field in dataclasses.fields(Sample)]
    assert list(vars(sample)) == names
    made = Sample(**{name: getattr(sample, name) for name in names})
    assert made == sample and hash(made) == hash(sample) and repr(made) == repr(sample)
    assert sample.opposite_capacitance_f is not None and sample.pulse_count is None
    with pytest.raises(dataclasses.FrozenInstanceError):
        sample.stamp_ns = 0  # type: ignore[misc]
