"""``record --out DIR``: writes topics from the ROS graph into a bag until stopped."""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence

import rclpy
from rcl_interfaces.srv import GetParameters
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from ..bags import CUSTOM_PARAMETERS, BagWriter
from ..cli.common import EXIT_USAGE, ArgumentParser
from ..errors import MemsAccelError
from ..params import PARAMETERS, Value
from ..ros.messages import COMMAND_TYPES, OUTPUT_TYPES, MessageFactory, header_stamp_ns

PROG = 'record'
_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
KNOWN_TYPES = {
    **OUTPUT_TYPES,
    **COMMAND_TYPES,
    '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
}


def _parser() -> ArgumentParser:
    parser = ArgumentParser(
        prog=PROG,
        description='Record topics into a rosbag2 bag until SIGINT/SIGTERM or '
        '--duration; bag time = header stamp. The bag is complete whenever it stops.',
    )
    parser.add_argument('--out', required=True, metavar='DIR')
    parser.add_argument(
        '--topics',
        nargs='+',
        metavar='TOPIC',
        default=[*OUTPUT_TYPES, *COMMAND_TYPES],
        help="topics to record (default: the node's outputs and commands)",
    )
    parser.add_argument(
        '--duration', type=float, metavar='S', help='stop after S seconds of wall time'
    )
    parser.add_argument(
        '--until-ns',
        type=int,
        metavar='NS',
        help="stop once each of the node's output topics recorded has a message stamped at "
        'or after NS (ROS time, integer ns): the end of a played run',
    )
    parser.add_argument(
        '--node',
        default='mems_accel',
        metavar='NAME',
        help="store this sensor node's parameters in the bag (asked over its "
        'parameter service; empty: do not ask)',
    )
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap')
    parser.add_argument('--force', action='store_true', help='replace an existing --out')
    return parser


def _resolve_types(node: Node, topics: list[str], timeout_s: float = 10.0) -> dict[str, str]:
    types = {t: KNOWN_TYPES[t] for t in topics if t in KNOWN_TYPES}
    deadline = time.monotonic() + timeout_s
    while len(types) < len(topics) and time.monotonic() < deadline:
        for name, kinds in node.get_topic_names_and_types():
            for topic in topics:
                if topic not in types and name.lstrip('/') == topic.lstrip('/') and kinds:
                    types[topic] = kinds[0]
        time.sleep(0.05)
    missing = [t for t in topics if t not in types]
    if missing:
        raise MemsAccelError(f'no publisher tells the type of {", ".join(missing)}')
    return types


def _node_parameters(node: Node, name: str, timeout_s: float = 3.0) -> dict[str, Value] | None:
    """The sensor node's parameters, asked over its parameter service (None: no answer)."""
    client = node.create_client(GetParameters, f'/{name}/get_parameters')
    try:
        if not client.wait_for_service(timeout_sec=timeout_s):
            return None
        future = client.call_async(GetParameters.Request(names=list(PARAMETERS)))
        deadline = time.monotonic() + timeout_s
        while not future.done() and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        if not future.done():
            return None
        values = {}
        for spec, value in zip(PARAMETERS.values(), future.result().values, strict=True):
            values[spec.name] = (
                value.bool_value
                if spec.kind is bool
                else value.string_value
                if spec.kind is str
                else value.integer_value
                if spec.kind is int
                else value.double_value
            )
        return values
    finally:
        node.destroy_client(client)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``record``."""
    args = _parser().parse_args(argv)
    if args.duration is not None and not args.duration > 0.0:
        print(f'{PROG}: error: --duration must be positive', file=sys.stderr)
        return EXIT_USAGE
    rclpy.init()
    node = Node('mems_accel_record')
    factory = MessageFactory.for_rclpy()
    bag: BagWriter | None = None
    try:
        types = _resolve_types(node, args.topics)
        parameters = _node_parameters(node, args.node) if args.node else None
        custom = {} if parameters is None else {CUSTOM_PARAMETERS: parameters}
        bag = BagWriter(
            args.out, storage=args.storage, force=args.force, custom=custom
        ).__enter__()
        with_header = {t for t, kind in types.items() if kind != 'rosgraph_msgs/msg/Clock'}
        latest: dict[str, int] = {}  # newest stamp per topic
        gating = [t for t in types if t in OUTPUT_TYPES] or list(types)
        subscriptions = []
        for topic, kind in types.items():
            bag.add_topic(topic, kind)

            def store(data: bytes, topic: str = topic) -> None:
                stamp = (
                    header_stamp_ns(data)
                    if topic in with_header
                    else node.get_clock().now().nanoseconds
                )
                assert bag is not None
                bag.write(topic, stamp, data)
                latest[topic] = max(latest.get(topic, stamp), stamp)

            subscriptions.append(
                node.create_subscription(factory.type(kind), topic, store, _QOS, raw=True)
            )
        print(f'{PROG}: recording {len(types)} topics into {args.out}', flush=True)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        unmatched = dict(zip(types, subscriptions, strict=True))
        stop_at = None if args.duration is None else time.monotonic() + args.duration
        while rclpy.ok() and (stop_at is None or time.monotonic() < stop_at):
            if args.until_ns is not None and all(
                latest.get(topic, -1) >= args.until_ns for topic in gating
            ):
                break
            executor.spin_once(timeout_sec=0.05)
            for topic, subscription in list(unmatched.items()):
                if subscription.get_publisher_count():
                    del unmatched[topic]
                    print(f'{PROG}: {topic} has a publisher', flush=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except MemsAccelError as error:
        print(f'{PROG}: error: {error}', file=sys.stderr)
        return EXIT_USAGE
    except Exception:
        if rclpy.ok():
            raise
    finally:
        if bag is not None:
            bag.close()
        node.destroy_node()
        rclpy.try_shutdown()
    print(f'{PROG}: wrote {args.out}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
