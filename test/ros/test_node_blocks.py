"""The node's block publishing equals one wake per sample, bit for bit, in process.

The node's own tick (:meth:`SensorNode._on_tick`) runs by hand on a fake clock. Recorders stand
in for its publishers' handles. So nothing depends on the machine's speed. One run wakes once
per sample (the clock at every grid stamp). The other wakes as the timer does: once per 1 ms,
three wakes late (rcl drops late ticks). The same commands and die temperatures reach both nodes
through their callbacks at the same instants. A command arrives just after both runs' wakes at
its instant (it acts on the samples not yet out). A temperature acts from its stamp whatever was
published, so one arrives inside a late wake's block. Every topic's messages, stamps and order
must then be equal, at rates up to the node's top (10 kHz); test_outputs.py drives the same
OutputStream without a node.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import pytest
from geometry_msgs.msg import AccelStamped
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from ros_support import sensor_node
from sensor_msgs.msg import Temperature
from support import Recorder

from mems_accel.config.params import MAX_OUTPUT_RATE_HZ, MAX_WAKE_RATE_HZ
from mems_accel.io.messages import header_stamp_ns
from mems_accel.ros.node import SensorNode

T0 = 1_700_000_000_000_000_000  # a multiple of 1 ms: the grids of every rate start here
MS = 1_000_000
#: The block run's wakes (ms after T0): on time, then 2.5 ms, 1 ms and 4 ms late.
WAKES_MS = [*range(1, 11), 13.5, 14.5, 18.5, *range(19, 25)]
#: Commands (ms after T0 they arrive: stamped that many ms before, x acceleration): one
#: re-propagated from 2 ms back, one on time, one 0.5 ms back.
COMMANDS_MS = {5.0: (2.0, 3.0), 10.0: (0.0, -4.0), 14.5: (0.5, 1.5)}
#: Die temperatures (ms after T0 they arrive: Celsius), each acting from the first sample after
#: its arrival (bias, scale and kB T change): one after a wake, one inside the late block of
#: 13.5 ms (the node then has published 10 ms, one wake per sample 11 ms; both act after 11 ms).
TEMPERATURES_MS = {7.0: 46.85, 11.0: 30.0}


@contextmanager
def clocked_node(
    rate_hz: float, wake_rate_hz: float = MAX_WAKE_RATE_HZ
) -> Iterator[tuple[SensorNode, list[int]]]:
    """A node at ``rate_hz`` waking at most ``wake_rate_hz`` times a second, whose clock reads
    the list's one entry [int ns]."""
    with sensor_node(
        output_rate_hz=rate_hz,
        max_wake_rate_hz=wake_rate_hz,
        readout_noise_mps2_per_rthz=1e-3,
        brownian_noise=True,
        noise_seed=7,
    ) as node:
        clock = [T0]
        node._now_ns = lambda: clock[0]  # type: ignore[method-assign]
        yield node, clock


def accel(stamp_ns: int, x_mps2: float) -> bytes:
    message = AccelStamped()
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    message.accel.linear.x, message.accel.linear.z = x_mps2, 9.81
    return serialize_message(message)


def run(
    rate_hz: float,
    wakes_ns: list[int],
    *,
    commands_ms: dict[float, tuple[float, float]] = COMMANDS_MS,
    wake_rate_hz: float = MAX_WAKE_RATE_HZ,
) -> tuple[list[tuple[str, bytes]], SensorNode, int]:
    """Tick the node at ``wakes_ns`` (after one at T0 that starts the model); what it
    published, the node (destroyed) and its timer's period [int ns]. Inputs arrive at their
    instants, after the wake there (or before the first wake past them)."""
    log: list[tuple[str, bytes]] = []
    inputs = sorted(
        [(T0 + round(at * MS), 'accel', at) for at in commands_ms]
        + [(T0 + round(at * MS), 'temperature', at) for at in TEMPERATURES_MS]
    )
    with clocked_node(rate_hz, wake_rate_hz) as (node, clock):
        node._on_tick()  # the model and the grid start at T0
        recorders = [Recorder(topic, log) for topic in node._stream.encoder.topics]
        node._stream.publishers = tuple(recorders)
        accel_callback = node._command_callback('accel_cmd')
        for wake in wakes_ns:
            while inputs and inputs[0][0] < wake:
                arrival, kind, at = inputs.pop(0)
                clock[0] = arrival
                if kind == 'accel':
                    back_ms, x = commands_ms[at]
                    accel_callback(accel(arrival - round(back_ms * MS), x))
                else:
                    node._on_temperature(Temperature(temperature=TEMPERATURES_MS[at]))
            clock[0] = wake
            node._on_tick()
        assert not inputs
        assert node.live is not None and node.live.counters.applied == len(commands_ms)
        assert node._params.temperature_k == pytest.approx(303.15)
        return log, node, node._tick_timer.timer_period_ns


@pytest.mark.parametrize('rate_hz', [1000.0, 2000.0, MAX_OUTPUT_RATE_HZ])
def test_block_publishing_equals_one_wake_per_sample_bit_for_bit(rate_hz: float) -> None:
    period_ns = round(1e9 / rate_hz)
    end_ns = T0 + round(WAKES_MS[-1] * MS)
    samples = (end_ns - T0) // period_ns
    want, single, _ = run(rate_hz, [T0 + (k + 1) * period_ns for k in range(samples)])
    got, blocks, timer_ns = run(rate_hz, [T0 + round(at * MS) for at in WAKES_MS])
    assert timer_ns == max(period_ns, MS)
    topics = len(blocks._stream.publishers)
    assert topics >= 2
    assert len(got) == len(want) == samples * topics
    assert got == want  # every topic's messages byte for byte, in the same order
    stamps = [header_stamp_ns(data) for topic, data in got if topic == got[0][0]]
    assert stamps == [T0 + (k + 1) * period_ns for k in range(samples)]
    assert single.grid.late == 0 and single.grid.skipped == 0
    # the late block wakes: at 13.5 ms the stamps after 10 ms up to 12.5 ms were due at an
    # earlier wake, at 18.5 ms those after 14.5 ms up to 17.5 ms (each 1 ms wake's stamps)
    late = round(2.5 * MS) // period_ns + 3 * MS // period_ns
    assert blocks.grid.late == late and blocks.grid.skipped == 0
    # a handle is entered once per wake, not once per message
    assert all(r.entered == len(WAKES_MS) for r in blocks._stream.publishers)


#: Commands for the 4 ms wakes (arrival ms: stamped ms before, x acceleration): each arrives
#: just after a wake both runs share, so both have published the same samples when it lands.
QUARTER_COMMANDS_MS = {8.0: (2.0, 3.0), 12.0: (0.0, 1.5), 16.0: (0.5, -4.0)}


def test_a_lower_wake_rate_publishes_each_wake_as_a_block_equal_to_one_wake_per_sample() -> None:
    """max_wake_rate_hz 250 at 1 kHz: 4 samples per wake, one wake 1.5 ms late; the bytes,
    stamps and order of one wake per sample, and late counted against the 4 ms wake."""
    samples = 24
    want, _, _ = run(
        1000.0, [T0 + (k + 1) * MS for k in range(samples)], commands_ms=QUARTER_COMMANDS_MS
    )
    wakes_ms = [4, 8, 12, 16, 21.5, 24]
    got, blocks, timer_ns = run(
        1000.0,
        [T0 + round(at * MS) for at in wakes_ms],
        commands_ms=QUARTER_COMMANDS_MS,
        wake_rate_hz=250.0,
    )
    assert blocks.grid.wake_ns == timer_ns == 4 * MS
    topics = len(blocks._stream.publishers)
    assert len(got) == len(want) == samples * topics
    assert got == want
    stamps = [header_stamp_ns(data) for topic, data in got if topic == got[0][0]]
    assert stamps == [T0 + (k + 1) * MS for k in range(samples)]
    # at 21.5 ms the stamp 17 ms was due at an earlier wake (17.5 ms is a wake period back)
    assert blocks.grid.late == 1 and blocks.grid.skipped == 0
    assert all(r.entered == len(wakes_ms) for r in blocks._stream.publishers)


def test_max_wake_rate_hz_changes_at_runtime_without_moving_the_grid() -> None:
    """Set while running: the timer and the grid's wake period follow, the stamps stay on the
    1 kHz grid with none lost; out of range [10, 1000] Hz is refused and changes nothing."""
    log: list[tuple[str, bytes]] = []
    with clocked_node(1000.0) as (node, clock):
        node._on_tick()
        node._stream.publishers = tuple(Recorder(t, log) for t in node._stream.encoder.topics)
        for k in range(1, 4):
            clock[0] = T0 + k * MS
            node._on_tick()
        assert node._tick_timer.timer_period_ns == MS
        result = node.set_parameters([Parameter('max_wake_rate_hz', value=100.0)])
        assert result[0].successful
        assert node._tick_timer.timer_period_ns == node.grid.wake_ns == 10 * MS
        clock[0] = T0 + 13 * MS
        node._on_tick()
        for refused in (5.0, 2000.0):
            result = node.set_parameters([Parameter('max_wake_rate_hz', value=refused)])
            assert not result[0].successful and 'max_wake_rate_hz' in result[0].reason
            assert node.grid.wake_ns == 10 * MS
    stamps = [header_stamp_ns(data) for topic, data in log if topic == log[0][0]]
    assert stamps == [T0 + k * MS for k in range(1, 14)]
