"""SIGINT and SIGTERM stop the node cleanly: exit 0, no FATAL/ERROR line, no traceback."""

from __future__ import annotations

import signal
import threading

import pytest
from geometry_msgs.msg import AccelStamped, Vector3Stamped
from ros_support import Graph, NodeProcess, graph, new_domain

#: SIGINT most often (Ctrl-C), SIGTERM a few times (what launch and systemd send).
SIGNALS = [signal.SIGINT] * 10 + [signal.SIGTERM] * 3
#: 2 kHz output with commands arriving: the timer and subscription callbacks are busy when
#: the signal lands.
ARGS = ['-p', 'output_rate_hz:=2000.0']
BAD = ('FATAL', 'Traceback', 'ERROR')


def _commands(probe: Graph, stop: threading.Event) -> threading.Thread:
    """A thread publishing an acceleration command about every millisecond until ``stop``."""
    publisher = probe.node.create_publisher(AccelStamped, 'accel_cmd', 100)

    def run() -> None:
        value = 0.0
        while not stop.wait(0.001):
            message = AccelStamped()
            message.header.stamp = probe.node.get_clock().now().to_msg()
            value = 1.0 - value
            message.accel.linear.x = value
            publisher.publish(message)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def _one_stop(probe: Graph, domain: int, sig: int, executor: str) -> str:
    """Start the node, wait for its first sample while commands flow, signal it.

    Returns '' for a clean stop, else what was wrong.
    """
    received: list[Vector3Stamped] = []
    subscription = probe.node.create_subscription(
        Vector3Stamped, 'displacement', received.append, 100
    )
    node = NodeProcess(domain, ARGS, args=['--executor', executor])
    stop = threading.Event()
    sender = _commands(probe, stop)
    try:
        if not probe.spin_until(lambda: len(received) > 0, timeout=60.0):
            return 'no sample within 60 s'
    finally:
        # Commands keep arriving while the node stops; the thread ends once it has exited.
        # The timeout only guards against a hang (a kill then fails the stop): 60 s, as the
        # suite's other waits for a process (a loaded machine may keep a stop from a CPU).
        code, _out, err = node.stop(sig, timeout=60.0)
        stop.set()
        sender.join()
        probe.node.destroy_subscription(subscription)
    lines = [line for line in err.splitlines() if any(word in line for word in BAD)]
    if code != 0 or lines:
        return f'{signal.Signals(sig).name}: exit {code}: {lines or err[-500:]}'
    return ''


@pytest.mark.parametrize('executor', ['events', 'single'])
def test_signals_stop_the_node_cleanly(executor: str) -> None:
    domain = new_domain()
    failures = []
    with graph(domain) as probe:
        # The default EventsExecutor is the one that printed FATAL; the other gets a few.
        for sig in SIGNALS if executor == 'events' else SIGNALS[:2] + SIGNALS[-1:]:
            failure = _one_stop(probe, domain, sig, executor)
            if failure:
                failures.append(failure)
    assert not failures, f'{len(failures)} unclean stops: {failures}'
