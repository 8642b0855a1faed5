"""record stores an input stamped zero ("now", as the node reads it) at its receive time, and
says so in the bag; a stamped input keeps its stamp."""

from __future__ import annotations

import signal
import subprocess
from pathlib import Path

from live_chain import wait_for_lines
from rclpy.duration import Duration
from ros_support import graph, isolated_env, new_domain
from support import BIN

from mems_accel.io.bags import CUSTOM_RECEIVE_STAMPED, BagReader
from mems_accel.io.messages import COMMAND_TYPES, MessageFactory

STAMPED_NS = 1_700_000_000_000_000_000
TIMEOUT_S = 600  # a hang guard


def test_zero_stamped_inputs_are_stored_at_their_receive_time(tmp_path: Path) -> None:
    domain = new_domain()
    out = tmp_path / 'bag'
    record = subprocess.Popen(
        [
            str(BIN / 'record'),
            '--out',
            str(out),
            '--topics',
            'accel_cmd',
            '--no-params',
        ],
        env=isolated_env(domain),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        with graph(domain) as probe:
            factory = MessageFactory.for_rclpy()
            accel = factory.type(COMMAND_TYPES['accel_cmd'])
            publisher = probe.node.create_publisher(accel, 'accel_cmd', 10)
            # record's reader has matched this writer (it says so): nothing sent is missed
            wait_for_lines(record, {'record: /accel_cmd has a publisher'}, TIMEOUT_S)
            assert probe.spin_until(lambda: publisher.get_subscription_count() > 0, TIMEOUT_S)
            before = probe.node.get_clock().now().nanoseconds
            for _ in range(3):
                publisher.publish(accel(header=factory.header(0, '')))
            publisher.publish(accel(header=factory.header(STAMPED_NS, '')))
            # Acknowledged by record's reader: received, so in the bag once record stops (a
            # --duration of wall time from the first message could end before the others came)
            assert publisher.wait_for_all_acked(Duration(seconds=TIMEOUT_S))
            record.send_signal(signal.SIGINT)
            _, err = record.communicate(timeout=TIMEOUT_S)
            after = probe.node.get_clock().now().nanoseconds
    finally:
        if record.poll() is None:
            record.kill()
            record.communicate()
    assert record.returncode == 0, err
    with BagReader(out) as reader:
        stamps = [stamp for _, stamp, _ in reader.raw(['/accel_cmd'])]
        said = reader.custom(CUSTOM_RECEIVE_STAMPED)
    assert said == {'/accel_cmd': 3}, said
    assert sorted(stamps)[0] == STAMPED_NS  # its own stamp, before the receive times
    received = sorted(stamps)[1:]
    assert len(received) == 3 and all(before <= s <= after for s in received), (before, stamps)
