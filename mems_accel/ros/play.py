"""``play BAG``: publishes a bag's command topics on the ROS graph at recorded pace.

A ``temperature`` topic (the die temperature the node takes) is played with them, each message
at its bag time, so that a live run of the bag is the bag's ``replay``.

The bag's commands are found under ``--namespace`` (fully qualified as rosbag2 writes them, or
relative as older bags have them) and published under play's own namespace, which is that
namespace unless ``--ros-args -r __ns:=/other`` moves them; remaps apply as to any node.

SIGINT and SIGTERM stop the playback at once (in a long gap between messages too, and with
``--loop``, which only they end) and play exits 0: there is nothing to undo, as with
``ros2 bag play`` and the node. play handles both itself, not rclpy: rclpy's handler raised
KeyboardInterrupt wherever the main thread was (tracebacks from ``destroy_node``), and under a
fast ``--rate`` it could lose the signal altogether.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Final

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.publisher import Publisher

from ..cli.common import ArgumentParser, add_namespace_option, run
from ..config.params import NODE_NAME
from ..errors import MemsAccelError
from ..io.bags import BagReader
from ..io.messages import (
    COMMAND_TYPES,
    MAX_STAMP_NS,
    OUTPUT_TYPES,
    TEMPERATURE_TOPIC,
    TEMPERATURE_TYPE,
    MessageFactory,
    header_stamp_ns,
    with_header_stamp,
)
from ..io.replay import commands_of
from ..motion.sampling import first_sample_ns, period_ns
from ..names import qualify
from .node_parameters import ParameterRequest
from .qos import STATUS_DEPTH, TOOL_QOS
from .shutdown import StopSignals
from .startup import init_rclpy, own_arguments

PROG = 'play'
#: Fast DDS profile of play's writers (a 2 ms heartbeat: see the file and :func:`_fast_acks`).
WRITER_PROFILE = Path(__file__).with_name('play_writer_profile.xml')
#: Seconds between repeats of the last /clock while play waits in lockstep for the samples the
#: node owes: the node's /clock reader is best effort (depth 1, rclpy's TimeSource), so a lost
#: last /clock would leave both waiting until --wait. A repeat of one instant changes nothing.
CLOCK_RESEND_S: Final = 0.1
#: Seconds play waits for the node of --node to show up on the graph before it plays without
#: lockstep (a node that is there is waited for up to --wait).
NODE_GRACE_S = 5.0
#: Exit code of a playback that nobody received.
EXIT_UNHEARD = 1


def _parser() -> ArgumentParser:
    parser = ArgumentParser(
        prog=PROG,
        description='Publish the command topics (accel_cmd, force_cmd, imu_truth) of a bag, '
        'and its temperature topic, at recorded pace; with --clock also /clock, so a node '
        'with use_sim_time follows the bag. '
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
    parser.add_argument(
        '--lead',
        type=float,
        default=0.1,
        metavar='S',
        help='with --clock, let /clock run at most S seconds ahead of the samples the sensor '
        'node owes (lockstep; default 0.1); the node is asked for its output rate and delay',
    )
    parser.add_argument(
        '--node',
        default=NODE_NAME,
        metavar='NAME',
        help='with --clock, the sensor node to keep in lockstep (relative: in the namespace; '
        f'default {NODE_NAME})',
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
        default=30.0,
        metavar='S',
        help='wait up to S seconds for a subscriber on every command topic, for a reader to '
        'acknowledge and for the node to publish (default 30: a loaded machine can take 10 s '
        'to start a node)',
    )
    return parser


class _Pace:
    """The playback's wall-clock pace, its /clock, and with --clock the lockstep with the node.

    ``wait(instant)`` returns once ``instant`` (bag time) is due at ``--rate``, and, in
    lockstep, once the node has published every sample it owes for /clock ``--lead`` before
    it: the node's newest ``displacement`` stamp is then at least the last grid instant at or
    before ``instant - lead - output_delay_s``. So a loaded node slows sim time down instead of
    falling behind it (the rate is an upper bound). While it waits, the last /clock is sent
    again every :data:`CLOCK_RESEND_S` (the node may have lost it). A node that stops
    publishing for ``--wait`` seconds ends the lockstep (warned). SIGINT or SIGTERM ends any
    wait at once.
    """

    def __init__(
        self, node: Node, args: argparse.Namespace, signals: StopSignals, start_ns: int
    ) -> None:
        self.node = node
        self.args = args
        self.signals = signals
        self.start_ns = start_ns
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(node)
        self.factory = MessageFactory.for_rclpy()
        self.clock_type = self.factory.type('rosgraph_msgs/msg/Clock')
        self.clock = None
        if args.clock:
            self.clock = node.create_publisher(self.clock_type, '/clock', STATUS_DEPTH)
        #: The node's output grid (period, delay [int ns]) once it answered; None: no lockstep.
        self.grid: tuple[int, int] | None = None
        #: Newest stamp the node published on ``displacement`` [int ns] (-1 before any).
        self.newest_ns = -1
        self._heard_at = time.monotonic()
        self.outputs = None
        if args.clock:
            self.outputs = node.create_subscription(
                self.factory.type(OUTPUT_TYPES['displacement']),
                'displacement',
                self._on_output,
                TOOL_QOS,
                raw=True,
            )
        #: The last /clock published [int ns] (None before any): sent again while play
        #: waits for the node (see _follow).
        self.clock_ns: int | None = None
        #: Whether /clock still waits for every command to be acknowledged (see acked).
        self.acks = True
        self.wall0 = time.monotonic()

    def _on_output(self, data: bytes) -> None:
        self.newest_ns = max(self.newest_ns, header_stamp_ns(data))
        self._heard_at = time.monotonic()

    def sleep(self, seconds: float) -> None:
        """Spin (the outputs come in) for ``seconds``; a stop request ends it at once."""
        self.until(time.monotonic() + seconds)

    def until(self, deadline: float) -> None:
        while True:
            if self.signals.stopped or not rclpy.ok():
                raise ExternalShutdownException
            left = deadline - time.monotonic()
            if left <= 0:
                return
            self.executor.spin_once(timeout_sec=min(left, 0.05))

    def lockstep(self, request: ParameterRequest, target: str) -> None:
        """Ask the node ``target`` for its output grid; without one, no lockstep.

        Up to ``--wait`` while the node is on the graph (then warned); when no node of that
        name has shown up within :data:`NODE_GRACE_S` (play feeding something else), none.
        """
        values = None
        began = time.monotonic()
        while values is None and not request.expired:
            values = request.poll()
            late = time.monotonic() - began > NODE_GRACE_S
            if values is None and late and not self._on_graph(target):
                return  # no such node: nothing to keep in step with, nothing to say
            self.sleep(0.02)
        if values is None:
            print(
                f'{PROG}: warning: no answer from {request.service}: /clock is paced by '
                '--rate alone (a loaded node may fall behind it)',
                file=sys.stderr,
            )
            return
        if values.get('output_mode') == 'on_input':
            return  # samples at the inputs' stamps: nothing owed on the grid
        rate = float(values['output_rate_hz'])  # type: ignore[arg-type]
        delay = float(values['output_delay_s'])  # type: ignore[arg-type]
        self.grid = (period_ns(rate), round(delay * 1e9))

    def _on_graph(self, target: str) -> bool:
        namespace, _, name = target.rpartition('/')
        return (name, namespace or '/') in self.node.get_node_names_and_namespaces()

    def tick(self, instant_ns: int) -> None:
        """Publish /clock = ``instant_ns`` once it is due (see the class)."""
        self.until(self.wall0 + (instant_ns - self.start_ns) / 1e9 / self.args.rate)
        self._follow(instant_ns - round(self.args.lead * 1e9))
        self.publish_clock(instant_ns)

    def publish_clock(self, instant_ns: int) -> None:
        """/clock = ``instant_ns`` now (with --clock; without, nothing)."""
        if self.clock is not None:
            self.clock.publish(self.clock_type(clock=self.factory.time(instant_ns)))
            self.clock_ns = instant_ns

    def finish(self, last_clock_ns: int) -> None:
        """In lockstep: wait until the node has published what /clock ``last_clock_ns`` owes."""
        self._follow(last_clock_ns)

    def _follow(self, clock_ns: int) -> None:
        if self.grid is None:
            return
        period, delay = self.grid
        owed = (clock_ns - delay) // period * period
        if owed < first_sample_ns(self.start_ns, period):
            return
        began = resent = time.monotonic()
        while self.newest_ns < owed:
            now = time.monotonic()
            if self.clock_ns is not None and now - resent >= CLOCK_RESEND_S:
                # the node's /clock reader is best effort (rclpy's TimeSource): the last
                # /clock may be lost, and the node waits for it as play waits for the samples
                self.publish_clock(self.clock_ns)
                resent = now
            if now - max(self._heard_at, began) > self.args.wait:
                print(
                    f'{PROG}: warning: the node published nothing for --wait '
                    f'{self.args.wait:g} s: /clock no longer waits for it',
                    file=sys.stderr,
                )
                self.grid = None
                return
            self.sleep(0.01)

    def acked(self, publisher: Publisher) -> None:
        """With --clock: wait until every reader acknowledged what ``publisher`` sent, so the
        node holds a message before /clock passes its stamp. A reader that does not
        acknowledge within ``--wait`` ends these waits for the rest of the playback (warned)."""
        if self.clock is None or not self.acks:
            return
        deadline = time.monotonic() + self.args.wait
        while not publisher.wait_for_all_acked(Duration(nanoseconds=20_000_000)):
            if self.signals.stopped or not rclpy.ok():
                raise ExternalShutdownException
            if time.monotonic() > deadline:
                print(
                    f'{PROG}: warning: {publisher.topic_name}: not acknowledged within --wait '
                    f'{self.args.wait:g} s: /clock no longer waits for acknowledgements, and '
                    'a reader may take commands late',
                    file=sys.stderr,
                )
                self.acks = False
                return


def _play(
    node: Node,
    args: argparse.Namespace,
    topics: dict[str, str],
    items: list[tuple[str, int, bytes]],
    start_ns: int,
    end_ns: int,
    signals: StopSignals,
) -> bool:
    """Play ``items``; False when no command topic had a subscriber (nothing was played).

    Command topics with fewer subscribers than ``--subscribers`` after ``--wait`` are warned
    about; the temperature topic, like /clock, waits for one. With ``--clock`` each message is
    published, acknowledged by its readers, and only then is /clock advanced to its stamp.
    """
    factory = MessageFactory.for_rclpy()
    every = {
        topic: node.create_publisher(factory.type(kind), topic, TOOL_QOS)
        for topic, kind in topics.items()
    }
    publishers = {topic: p for topic, p in every.items() if topic in COMMAND_TYPES}
    temperature = every.get(TEMPERATURE_TOPIC)
    pace = _Pace(node, args, signals, start_ns)
    clock = pace.clock
    request = None
    if args.clock:
        target = qualify(args.node, node.get_namespace())
        request = ParameterRequest(node, target, args.wait)
    deadline = time.monotonic() + args.wait
    waited_for = [*publishers.values(), *(p for p in (clock, temperature) if p is not None)]

    def ready() -> bool:
        commands = all(p.get_subscription_count() >= args.subscribers for p in publishers.values())
        return commands and all(p.get_subscription_count() for p in waited_for)

    while time.monotonic() < deadline and not ready():
        pace.sleep(0.02)
    short = [
        f'{p.topic_name} has {p.get_subscription_count()} of {args.subscribers} subscribers'
        for p in publishers.values()
        if p.get_subscription_count() < args.subscribers
    ]
    short += [
        f'{p.topic_name} has no subscriber'
        for p in (clock, temperature)
        if p is not None and not p.get_subscription_count()
    ]
    for line in short:
        print(f'{PROG}: warning: {line} after --wait {args.wait:g} s', file=sys.stderr)
    if not any(p.get_subscription_count() for p in publishers.values()):
        return False  # nobody listens to the commands: playing would only pass the time
    # A matched writer does not mean the reader has matched it back yet; a first message sent
    # before that arrives late or not at all. Let discovery settle, holding /clock at the
    # bag's start meanwhile so that a node on sim time starts there.
    settle = time.monotonic() + 0.5
    while time.monotonic() < settle:
        pace.publish_clock(start_ns)
        pace.sleep(0.05)
    if request is not None:
        pace.lockstep(request, target)
    step_ns = max(1, round(args.clock_period * 1e9))
    tail_end = end_ns + round(args.tail * 1e9)
    while True:
        pace.wall0 = time.monotonic()
        last_clock = start_ns
        pace.tick(start_ns)
        for topic, stamp, data in items:
            while clock is not None and last_clock + step_ns < stamp:
                last_clock += step_ns
                pace.tick(last_clock)
            pace.until(pace.wall0 + (stamp - start_ns) / 1e9 / args.rate)
            every[topic].publish(data)
            pace.acked(every[topic])
            pace.tick(stamp)
            last_clock = stamp
        pace.tick(end_ns)
        last_clock = max(last_clock, end_ns)
        while clock is not None and last_clock + step_ns <= tail_end:
            last_clock += step_ns
            pace.tick(last_clock)
        pace.finish(last_clock)
        if not args.loop:
            return True


def _fast_acks() -> None:
    """Let Fast DDS load :data:`WRITER_PROFILE` unless the user names a profile file.

    A reliable Fast DDS reader acknowledges a sample when the writer's next heartbeat asks,
    every 3 s by default: play's wait for each command's acknowledgement would take that
    long. The profile sets play's writers' heartbeat to 2 ms. With a profile file of one's
    own (``FASTRTPS_DEFAULT_PROFILES_FILE``) play keeps it and the waits are as long as its
    heartbeat period. Must run before the first participant exists (before rclpy.init).
    """
    os.environ.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', str(WRITER_PROFILE))


def _check(args: argparse.Namespace) -> None:
    """The numeric options, each finite and in its range."""
    ranges = (
        ('--rate', args.rate, 0.0, False),
        ('--clock-period', args.clock_period, 1e-6, True),
        ('--tail', args.tail, 0.0, True),
        ('--lead', args.lead, 0.0, True),
        ('--wait', args.wait, 0.0, True),
    )
    for flag, value, low, inclusive in ranges:
        if not (math.isfinite(value) and (value >= low if inclusive else value > low)):
            bound = f'at least {low:g}' if inclusive else 'positive'
            raise MemsAccelError(f'{flag} {value:g}: must be finite and {bound}')
    if args.subscribers < 1:
        raise MemsAccelError(f'--subscribers {args.subscribers}: must be at least 1')


def _main(full: list[str]) -> int:
    args = _parser().parse_args(own_arguments(full))
    _check(args)
    with BagReader(args.bag) as reader:
        log = commands_of(reader, namespace=args.namespace)
        start_ns, end_ns = reader.start_ns, reader.end_ns
    last_clock_ns = end_ns + round(args.tail * 1e9)
    if args.clock and last_clock_ns > MAX_STAMP_NS:
        raise MemsAccelError(
            f'{args.bag}: --clock would reach {last_clock_ns} ns, past {MAX_STAMP_NS} ns, '
            'the last instant builtin_interfaces/Time holds'
        )
    topics = {name: COMMAND_TYPES[name] for name in log.streams}
    items = log.raw
    if args.clock:  # on sim time "now" is the bag time: a zero stamp says it
        items = [
            (topic, stamp, data if header_stamp_ns(data) else with_header_stamp(data, stamp))
            for topic, stamp, data in items
        ]
    if log.temperatures:
        topics[TEMPERATURE_TOPIC] = TEMPERATURE_TYPE
        temperatures = [
            (
                TEMPERATURE_TOPIC,
                m.bag_ns,
                with_header_stamp(m.data, m.bag_ns) if args.clock else m.data,
            )
            for m in log.temperatures
        ]
        items = sorted([*items, *temperatures], key=lambda item: item[1])  # by bag time
    if args.clock:
        _fast_acks()
    init_rclpy(full)
    node = None
    heard = True
    with StopSignals() as signals:
        try:
            node = Node('mems_accel_play', namespace=args.namespace)
            heard = _play(node, args, topics, items, start_ns, end_ns, signals)
            # the last messages leave before the publishers go
            deadline = time.monotonic() + 0.2
            while time.monotonic() < deadline and not signals.stopped:
                time.sleep(0.02)
        except ExternalShutdownException:
            pass  # SIGINT or SIGTERM: the playback stops here, which is all they ask
        finally:
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    if not heard:
        print(f'{PROG}: error: nobody subscribed to the commands: nothing played', file=sys.stderr)
        return EXIT_UNHEARD
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``play``.

    Exit codes: 0 when played, or stopped by SIGINT or SIGTERM; 1 when nobody subscribed; 2
    for a bad bag or bad options (one line).
    """
    full = list(sys.argv) if argv is None else [PROG, *argv]
    return run(lambda _: _main(full), None, PROG, stop_is_done=True)


if __name__ == '__main__':
    sys.exit(main())
