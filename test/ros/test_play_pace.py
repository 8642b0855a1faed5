"""play's lockstep with a node whose /clock reader lost the last /clock.

rclpy's TimeSource reads /clock best effort (depth 1), so the last /clock before play waits for
the samples it owes may never reach the node: without a repeat both would wait until --wait.
"""

from __future__ import annotations

import argparse

import pytest
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_support import new_domain
from rosgraph_msgs.msg import Clock

from mems_accel.ros import play
from mems_accel.ros.shutdown import StopSignals

MS = 1_000_000


def test_lockstep_sends_the_last_clock_again_until_the_node_has_it(
    capsys: pytest.CaptureFixture[str],
) -> None:
    rclpy.init(domain_id=new_domain())  # the default context, as play runs
    try:
        node = rclpy.create_node('play_pace_test')
        args = argparse.Namespace(clock=True, wait=60.0, lead=0.1, rate=1.0)
        with StopSignals() as signals:
            pace = play._Pace(node, args, signals, start_ns=0)
            heard: list[int] = []

            def on_clock(message: Clock) -> None:
                """The node: the first /clock it gets is taken as lost; at the next it
                publishes the sample that instant owes (1 kHz, no output delay)."""
                heard.append(message.clock.sec * 10**9 + message.clock.nanosec)
                if len(heard) >= 2:
                    pace.newest_ns = heard[-1]

            best_effort = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
            node.create_subscription(Clock, '/clock', on_clock, best_effort)
            assert pace.clock is not None
            for _ in range(3000):  # matched within 60 s
                if pace.clock.get_subscription_count():
                    break
                pace.sleep(0.02)
            pace.grid = (MS, 0)
            pace.newest_ns = 5 * MS
            pace.tick(6 * MS)  # owes 5 ms with the 0.1 s lead: no wait, /clock 6 ms out
            pace.finish(6 * MS)  # owes 6 ms itself
            assert pace.grid is not None, 'the lockstep ended'
            assert len(heard) >= 2 and set(heard) == {6 * MS}, heard
            assert pace.newest_ns == 6 * MS
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
    assert 'warning' not in capsys.readouterr().err
