"""The node's block publishing against one wake per sample, in process (no DDS, no wall time).

A fake clock steps the wakes; recorders stand in for the publishers' handles. The same
commands reach both runs at the same instants (instants where both runs have woken), so the
published streams must be equal byte for byte: every topic's messages, stamps and order.
"""

from __future__ import annotations

import pytest
from support import Recorder

from mems_accel import Sensor
from mems_accel.config.params import MAX_WAKE_RATE_HZ
from mems_accel.io.messages import OutputEncoder, header_stamp_ns
from mems_accel.io.outputs import OutputStream
from mems_accel.readout.chain import Readout, ReadoutSettings
from mems_accel.sensor.grid import SampleGrid
from mems_accel.sensor.live import LiveSensor

T0 = 1_700_000_000_000_000_000
MS = 1_000_000
#: Block wakes (ms after T0): on time, then late by 2.5 ms and 4 ms (rcl drops late ticks).
WAKES_MS = [*range(1, 11), 13.5, 14.5, 18.5, *range(19, 25)]
#: Where commands arrive (ms after T0), each after both runs' wakes at that instant: a late
#: one (stamped 2 ms before, re-propagated) and an in-order held one.
COMMANDS_MS = {5: (-2.0, (3.0, 0.0, 9.81)), 14.5: (0.0, (-1.0, 2.0, 9.81))}
#: A stand-in for a die temperature: from this stamp on the IMU covariance changes.
SWAP_MS = 9


def chain(rate_hz: float) -> tuple[LiveSensor, SampleGrid, OutputEncoder, OutputEncoder]:
    sensor = Sensor.from_values(
        {'readout_noise_mps2_per_rthz': 1e-3, 'brownian_noise': True, 'noise_seed': 7}
    )
    readout = Readout(sensor.axes, ReadoutSettings.of(sensor.params), rate_hz=rate_hz)
    live = LiveSensor(sensor.axes, start_ns=T0, readout=readout, max_command_latency_ns=5 * MS)
    grid = SampleGrid(rate_hz=rate_hz)
    grid.start(T0 + 1)  # the first stamp one period after the model's start
    make = lambda covariance: OutputEncoder(  # noqa: E731
        'imu_link', covariance, sense_topology='single', readout_mode='open_loop'
    )
    return live, grid, make(live.covariance), make((1.0,) * 9)


def command(live: LiveSensor, now_ns: int) -> None:
    at = (now_ns - T0) / MS
    if at in COMMANDS_MS:
        offset_ms, values = COMMANDS_MS[at]
        outcome = live.command('accel', now_ns + round(offset_ms * MS), values, now_ns=now_ns)
        assert outcome == 'applied'


def per_sample(rate_hz: float) -> list[tuple[str, bytes]]:
    """What the node published before blocks: a wake per sample, encode() per sample."""
    live, grid, encoder, swapped = chain(rate_hz)
    log: list[tuple[str, bytes]] = []
    arrivals = sorted(T0 + round(at * MS) for at in COMMANDS_MS)
    now = T0
    while now < T0 + WAKES_MS[-1] * MS:
        now += grid.period_ns
        while arrivals and arrivals[0] < now:  # arrived between the last wake and this one
            command(live, arrivals.pop(0))
        for stamp in grid.due(now):
            if stamp >= T0 + SWAP_MS * MS:
                encoder = swapped
            log += list(encoder.encode(live.sample(stamp)).items())
    return log


def in_blocks(rate_hz: float) -> tuple[list[tuple[str, bytes]], SampleGrid, list[Recorder]]:
    live, grid, encoder, swapped = chain(rate_hz)
    log: list[tuple[str, bytes]] = []
    recorders = [Recorder(topic, log) for topic in encoder.topics]
    stream = OutputStream(encoder, recorders)

    def before(stamp_ns: int) -> None:
        if stamp_ns >= T0 + SWAP_MS * MS:
            stream.encoder = swapped

    for wake in WAKES_MS:
        now = T0 + round(wake * MS)
        stream.publish(live, grid.due(now), before=before)
        command(live, now)
    return log, grid, recorders


@pytest.mark.parametrize('rate_hz', [1000.0, 5000.0, 10000.0])
def test_block_publishing_equals_one_wake_per_sample_bit_for_bit(rate_hz: float) -> None:
    want = per_sample(rate_hz)
    got, grid, recorders = in_blocks(rate_hz)
    samples = round(WAKES_MS[-1] * MS / grid.period_ns)
    topics = len(recorders)
    assert len(got) == len(want) == samples * topics
    assert got == want  # every message, byte for byte, in the same order
    stamps = [header_stamp_ns(data) for topic, data in got if topic == 'displacement']
    assert stamps == [T0 + (k + 1) * grid.period_ns for k in range(samples)]
    # a handle is entered once per wake that published, not once per message
    assert all(r.entered == len(WAKES_MS) for r in recorders)


def test_a_block_counts_as_late_only_the_stamps_due_at_an_earlier_wake() -> None:
    _, grid, _ = in_blocks(10_000.0)
    per_wake = round(1e9 / MAX_WAKE_RATE_HZ) // grid.period_ns  # 10 stamps per 1 ms wake
    assert grid.wake_ns == per_wake * grid.period_ns
    # on time: none late; the wake at 13.5 ms (2.5 ms late) publishes 10.1-12.5 ms late (25
    # stamps, due at earlier wakes), the one at 18.5 ms (4 ms late) 14.6-17.5 ms (30)
    assert grid.late == 25 + 30 and grid.skipped == 0
