"""``play BAG``: publishes a bag's command topics on the ROS graph at recorded pace.

The bag's commands are found under ``--namespace`` (fully qualified as rosbag2 writes them, or
relative as older bags have them) and published under play's own namespace, which is that
namespace unless ``--ros-args -r __ns:=/other`` moves them; remaps apply as to any node.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

import rclpy
import rclpy.utilities
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from ..bags import BagReader
from ..cli.common import EXIT_USAGE, ArgumentParser, add_namespace_option
from ..errors import MemsAccelError
from ..replay import commands_of
from ..ros.messages import COMMAND_TYPES, MessageFactory

PROG = 'play'
#: Exit code of a playback that nobody received.
EXIT_UNHEARD = 1
_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def _parser() -> ArgumentParser:
    parser = ArgumentParser(
        prog=PROG,
        description='Publish the command topics (accel_cmd, force_cmd) of a bag at '
        'recorded pace; with --clock also /clock, so a node with use_sim_time follows the bag. '
        'ROS arguments follow --ros-args (-r __ns:=/imu1, remaps).',
    )
    parser.add_argument('bag', metavar='BAG')
    add_namespace_option(
        parser, what="the bag's commands /NS/accel_cmd, /NS/force_cmd, published there"
    )
    parser.add_argument(
        '--rate',
        type=float,
        default=1.0,
        metavar='FACTOR',
        help='playback speed factor (default 1.0)',
    )
    parser.add_argument(
        '--clock', action='store_true', help='publish /clock with the bag time before each message'
    )
    parser.add_argument(
        '--clock-period',
        type=float,
        default=1e-3,
        metavar='S',
        help='with --clock, also advance /clock every S of bag time between '
        'messages (default 0.001)',
    )
    parser.add_argument(
        '--tail',
        type=float,
        default=0.0,
        metavar='S',
        help='with --clock, go on advancing /clock S seconds past the last '
        'message (for a node with output_delay_s)',
    )
    parser.add_argument('--loop', action='store_true', help='play again and again')
    parser.add_argument(
        '--subscribers',
        type=int,
        default=1,
        metavar='N',
        help='wait for N subscribers on every command topic (e.g. 2: the node '
        'and a recorder): messages sent before a reader matches are lost',
    )
    parser.add_argument(
        '--wait',
        type=float,
        default=10.0,
        metavar='S',
        help='wait up to S seconds for a subscriber on every command topic (default 10)',
    )
    return parser


def _sleep_until(deadline: float) -> None:
    """Sleep until ``deadline`` (monotonic); a SIGTERM (context shut down) ends it at once."""
    while True:
        if not rclpy.ok():
            raise ExternalShutdownException
        left = deadline - time.monotonic()
        if left <= 0:
            return
        time.sleep(min(left, 0.05))


def _play(
    node: Node,
    args: argparse.Namespace,
    topics: dict[str, str],
    items: list[tuple[str, int, bytes]],
    start_ns: int,
    end_ns: int,
) -> bool:
    """Play ``items``; False when no command topic had a subscriber (nothing was played).

    Topics with fewer subscribers than ``--subscribers`` after ``--wait`` are warned about.
    """
    factory = MessageFactory.for_rclpy()
    publishers = {
        topic: node.create_publisher(factory.type(kind), topic, _QOS)
        for topic, kind in topics.items()
    }
    clock = None
    clock_type = factory.type('rosgraph_msgs/msg/Clock')
    if args.clock:
        clock = node.create_publisher(factory.type('rosgraph_msgs/msg/Clock'), '/clock', 10)
    deadline = time.monotonic() + args.wait
    waited_for = [*publishers.values(), *([clock] if clock is not None else [])]

    def ready() -> bool:
        commands = all(p.get_subscription_count() >= args.subscribers for p in publishers.values())
        return commands and all(p.get_subscription_count() for p in waited_for)

    while time.monotonic() < deadline and not ready():
        _sleep_until(time.monotonic() + 0.02)
    short = [
        f'{p.topic_name} has {p.get_subscription_count()} of {args.subscribers} subscribers'
        for p in publishers.values()
        if p.get_subscription_count() < args.subscribers
    ]
    if clock is not None and not clock.get_subscription_count():
        short.append('/clock has no subscriber')
    for line in short:
        print(f'{PROG}: warning: {line} after --wait {args.wait:g} s', file=sys.stderr)
    if not any(p.get_subscription_count() for p in publishers.values()):
        return False  # nobody listens to the commands: playing would only pass the time
    # A matched writer does not mean the reader has matched it back yet; a first message sent
    # before that arrives late or not at all. Let discovery settle, holding /clock at the
    # bag's start meanwhile so that a node on sim time starts there.
    settle = time.monotonic() + 0.5
    while time.monotonic() < settle:
        if clock is not None:
            clock.publish(clock_type(clock=factory.time(start_ns)))
        _sleep_until(time.monotonic() + 0.05)
    rate = args.rate
    step_ns = max(1, round(args.clock_period * 1e9))

    def tick(stamp_ns: int) -> None:
        if clock is not None:
            clock.publish(clock_type(clock=factory.time(stamp_ns)))

    while True:
        wall0 = time.monotonic()
        last_clock = start_ns
        tick(start_ns)
        for topic, stamp, data in items:
            while clock is not None and last_clock + step_ns < stamp:
                last_clock += step_ns
                _sleep_until(wall0 + (last_clock - start_ns) / 1e9 / rate)
                tick(last_clock)
            _sleep_until(wall0 + (stamp - start_ns) / 1e9 / rate)
            tick(stamp)
            last_clock = stamp
            publishers[topic].publish(data)
        tick(end_ns)
        tail_end = end_ns + round(args.tail * 1e9)
        while clock is not None and last_clock + step_ns <= tail_end:
            last_clock += step_ns
            _sleep_until(wall0 + (last_clock - start_ns) / 1e9 / rate)
            tick(last_clock)
        if not args.loop:
            return True


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``play``."""
    full = list(sys.argv) if argv is None else [PROG, *argv]
    args = _parser().parse_args(rclpy.utilities.remove_ros_args(full)[1:])
    if not args.rate > 0.0:
        print(f'{PROG}: error: --rate must be positive', file=sys.stderr)
        return EXIT_USAGE
    try:
        with BagReader(args.bag) as reader:
            log = commands_of(reader, namespace=args.namespace)
            start_ns, end_ns = reader.start_ns, reader.end_ns
    except MemsAccelError as error:
        print(f'{PROG}: error: {error}', file=sys.stderr)
        return EXIT_USAGE
    topics = {name: COMMAND_TYPES[name] for name in log.streams}
    rclpy.init(args=full)
    node = None
    heard = True
    try:
        node = Node('mems_accel_play', namespace=args.namespace)
        heard = _play(node, args, topics, log.raw, start_ns, end_ns)
        time.sleep(0.2)  # let the last messages leave before the publishers go
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    if not heard:
        print(f'{PROG}: error: nobody subscribed to the commands: nothing played', file=sys.stderr)
        return EXIT_UNHEARD
    return 0


if __name__ == '__main__':
    sys.exit(main())
