"""The node's command inbox: a flood of commands cannot starve the sample grid.

In-process, deterministic: the subscription callback is called directly, as the executor
would call it for each message, and the tick is run by hand.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
import rclpy
from geometry_msgs.msg import AccelStamped
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message
from ros_support import new_domain

from mems_accel.ros.node import INBOX_COMMANDS, SensorNode


@pytest.fixture
def node() -> Iterator[SensorNode]:
    context = Context()
    rclpy.init(context=context, domain_id=new_domain())
    sensor = SensorNode(
        context=context,
        parameter_overrides=[Parameter('max_command_latency_s', value=1.0)],
    )
    try:
        yield sensor
    finally:
        sensor.destroy_node()
        rclpy.try_shutdown(context=context)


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
    assert node._live is not None
    at_once = node._live.counters.applied  # applied on arrival until the budget was spent
    assert 1 <= at_once < 100
    assert len(node._inbox) == INBOX_COMMANDS
    assert node._dropped_commands == flood - INBOX_COMMANDS - at_once
    oldest = deserialize_message(node._inbox[0][2], AccelStamped)
    assert oldest.accel.linear.x == flood - INBOX_COMMANDS  # the oldest went
    published = node._published
    ticks = 0
    while node._inbox:  # every tick applies a bounded share and still publishes
        node._on_tick()
        ticks += 1
        assert ticks < 10 * INBOX_COMMANDS
    assert ticks > 1  # not all in one tick: the budget held
    assert node._live.counters.applied == at_once + INBOX_COMMANDS
    node._on_tick()
    assert node._published > published
    sample = node._live.sample(node._next_ns)
    assert np.all(np.isfinite(sample.displacement_m))
