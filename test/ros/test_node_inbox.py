"""The node's command inbox wired to its subscriptions and tick: a flood cannot starve the grid.

In-process: the subscription callback is called directly, as the executor would call it for
each message, and the tick is run by hand. The inbox itself (budget, drops, order) is tested
without ROS in test_inbox.py.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from geometry_msgs.msg import AccelStamped
from rclpy.serialization import deserialize_message, serialize_message
from ros_support import sensor_node

from mems_accel.ros.node import SensorNode
from mems_accel.sensor.inbox import INBOX_COMMANDS


@pytest.fixture
def node() -> Iterator[SensorNode]:
    with sensor_node(max_command_latency_s=1.0) as sensor:
        yield sensor


def command(stamp_ns: int, value: float) -> AccelStamped:
    message = AccelStamped()
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    message.accel.linear.x = value
    return message


def test_a_flood_fills_the_inbox_drops_the_oldest_and_the_tick_goes_on(
    node: SensorNode,
) -> None:
    callback = node._command_callback('accel_cmd')
    node._on_tick()  # the model starts on the node's clock
    start = node._now_ns()
    flood = 5 * INBOX_COMMANDS
    for i in range(flood):  # what the executor hands over in a burst, before any tick
        callback(serialize_message(command(start + i, float(i))))
    live = node.live
    assert live is not None
    at_once = live.counters.applied  # applied on arrival until the budget was spent
    assert 1 <= at_once < 100
    assert len(node.inbox.arrivals) == INBOX_COMMANDS
    assert node.inbox.dropped == flood - INBOX_COMMANDS - at_once
    _, first = next(iter(node.inbox.arrivals))
    oldest = deserialize_message(first.data, AccelStamped)
    assert oldest.accel.linear.x == flood - INBOX_COMMANDS  # the oldest went
    published = node._published
    ticks = 0
    while node.inbox.arrivals:  # every tick applies a bounded share and still publishes
        node._on_tick()
        ticks += 1
        assert ticks < 10 * INBOX_COMMANDS
    assert ticks > 1  # not all in one tick: the budget held
    live = node.live
    assert live is not None
    assert live.counters.applied == at_once + INBOX_COMMANDS
    node._on_tick()
    assert node._published > published
    sample = live.sample(node.grid.next_ns)
    assert np.all(np.isfinite(sample.displacement_m))
