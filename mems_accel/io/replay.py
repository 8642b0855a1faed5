"""Offline replay: the node's model over the commands of a bag, written as the node would.

Deterministic and independent of wall time. The output bag has the node's output topics
(same types, stamps on the same grid of the output rate, or with ``output_mode: on_input`` at
the input bag's own stamps, same frame), the commands and die temperatures that drove them,
and custom data with the full parameter set, the replay settings and the source scenario, so
that the bag explains itself.

A ``temperature`` topic (sensor_msgs/Temperature, degrees Celsius) changes ``temperature_k`` as
it does in the node, which takes each message on arrival (its header stamp is not read): the
new axis models act after the last sample published by then, from the exact state there
(:meth:`~mems_accel.sensor.live.LiveSensor.reconfigure`). Offline, the arrival is the message's
bag time (what ``ros2 bag record`` stores), and the replay is a sequence of pieces, one per
temperature, each started from the state where the previous one ended.

Memory stays bounded: commands are read once, the output grid is generated, evaluated and
written in chunks, and a replay larger than ``max_samples`` is refused before anything is
allocated for it.
"""

from __future__ import annotations

from collections.abc import Callable, Generator, Iterable, Iterator, Mapping, Sequence
from contextlib import closing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np

from ..config.modes import check_replayed_temperature, published_topology
from ..config.params import NodeSettings, ReadoutMode, SenseTopology, SensorParams
from ..constants import CELSIUS_ZERO_K
from ..errors import MemsAccelError
from ..motion.dynamics import NS_PER_S
from ..motion.inputs import IntArray
from ..motion.mounting import IDENTITY_RPY, to_sensor_axes
from ..motion.sampling import first_sample_ns, grid_size, period_ns
from ..motion.simulate import PreparedAxis
from ..motion.trajectory import ContactEvent
from ..names import NO_REMAPS, ROOT, topic_name
from ..names import namespace as normalized
from ..readout.chain import Readings
from ..readout.sigma_delta import MAX_EVENTS as LOOP_EVENTS
from ..sensor.engines import Run
from ..sensor.live import seconds_to_ns
from ..sensor.offline import Commands, Sensor
from .ahead import ahead
from .bags import (
    CUSTOM_PARAMETERS,
    CUSTOM_REPLAY,
    CUSTOM_SCENARIO,
    DEFAULT_COMPRESSION,
    BagError,
    BagReader,
    BagWriter,
    Compression,
    Engine,
    Storage,
    deserialize,
)
from .messages import (
    ACCELERATION_TOPICS,
    COMMAND_TYPES,
    MAX_STAMP_NS,
    TEMPERATURE_TOPIC,
    TEMPERATURE_TYPE,
    OutputEncoder,
    output_types,
    read_command,
)
from .scenarios import Scenario

CHUNK: Final = 65_536
#: Output samples a replay writes unless told otherwise (``--max-samples``): about 6.7 GB of
#: bag (:data:`BYTES_PER_SAMPLE`); peak RSS is flat in the count (docs/benchmarks.md).
MAX_SAMPLES: Final = 10_000_000
#: Bytes of output bag per message of each output message type, uncompressed, per storage:
#: measured (docs/tools.md: a 2 s step replayed at 1e5 Hz, default parameters, empty
#: frame_id; Vector3Stamped from the bag of a differential device less that of a single-sided
#: one, Imu the rest), the index and the summary included.
MESSAGE_BYTES: Final[dict[Storage, dict[str, float]]] = {
    'mcap': {'geometry_msgs/msg/Vector3Stamped': 99.0, 'sensor_msgs/msg/Imu': 372.3},
    'sqlite3': {'geometry_msgs/msg/Vector3Stamped': 85.1, 'sensor_msgs/msg/Imu': 386.5},
}
#: What MCAP chunk compression leaves of :data:`MESSAGE_BYTES`, per message type (measured as
#: above; noise in the outputs compresses less: up to 1.45 x these, docs/tools.md).
COMPRESSION_RATIO: Final[dict[Compression, dict[str, float]]] = {
    'none': {'geometry_msgs/msg/Vector3Stamped': 1.0, 'sensor_msgs/msg/Imu': 1.0},
    'lz4': {'geometry_msgs/msg/Vector3Stamped': 0.461, 'sensor_msgs/msg/Imu': 0.128},
    'zstd': {'geometry_msgs/msg/Vector3Stamped': 0.351, 'sensor_msgs/msg/Imu': 0.097},
}


def bytes_per_sample(
    *,
    storage: Storage = 'mcap',
    compression: Compression | None = None,
    sense_topology: SenseTopology,
    readout_mode: ReadoutMode,
) -> float:
    """About how many bytes of output bag one sample makes: one message per output topic
    (:func:`~mems_accel.io.messages.output_types` of ``sense_topology`` and ``readout_mode``:
    force feedback adds ``pulse_count``), ``MESSAGE_BYTES x COMPRESSION_RATIO``.

    ``compression`` None is :data:`~mems_accel.io.bags.DEFAULT_COMPRESSION` on MCAP; sqlite3
    is uncompressed. Within a factor 1.5 of the bags replay writes
    (test/io/test_replay_size.py); the commands, a few per sample at most, are left out.
    """
    chosen: Compression = 'none' if storage == 'sqlite3' else compression or DEFAULT_COMPRESSION
    sizes, ratios = MESSAGE_BYTES[storage], COMPRESSION_RATIO[chosen]
    return sum(
        sizes[kind] * ratios[kind]
        for kind in output_types(sense_topology, readout_mode=readout_mode).values()
    )


def written_topology(params: SensorParams) -> SenseTopology:
    """The topology of the outputs replay writes: force feedback always writes both plates
    (:func:`~mems_accel.config.modes.published_topology`)."""
    return published_topology(params.readout_mode, params.sense_topology)


#: :func:`bytes_per_sample` of a default replay (MCAP, lz4, single-sided).
BYTES_PER_SAMPLE: Final = bytes_per_sample(sense_topology='single', readout_mode='open_loop')
#: Contact events kept per axis in the output bag's replay info (the count is always whole);
#: the force-feedback loop keeps as many (:data:`~mems_accel.readout.sigma_delta.MAX_EVENTS`).
MAX_EVENTS: Final = LOOP_EVENTS


@dataclass(frozen=True)
class TemperatureMessage:
    """One message of the ``temperature`` topic.

    ``bag_ns``: its bag time [int ns] (the recorder's arrival time: the node acts on arrival);
    ``celsius``: its ``temperature`` [degrees C], as recorded (a non-finite or out-of-range one
    is refused when replayed, as the node refuses it); ``data``: its CDR bytes.
    """

    bag_ns: int
    celsius: float
    data: bytes


@dataclass(frozen=True)
class CommandLog:
    """The commands of a bag, keyed by the node's relative topic name (``accel_cmd``).

    ``streams``: per topic, stamps [int ns] (the header stamp, or the bag time where it is
    zero), strictly increasing, and values (N, 3): the messages sorted by stamp (stably), and
    of several with one stamp the one later in the bag wins, as the node and
    :func:`~mems_accel.motion.inputs.hold_commands` take them. ``raw``: (topic, bag time [int ns],
    CDR bytes) in bag order, every message; ``namespace``: where the bag's topics were found;
    ``temperatures``: the ``temperature`` topic's messages in bag order (none without one).
    """

    streams: dict[str, tuple[IntArray, np.ndarray]]
    raw: list[tuple[str, int, bytes]]
    start_ns: int
    end_ns: int
    scenario: object
    namespace: str = ROOT
    temperatures: tuple[TemperatureMessage, ...] = ()

    def acceleration(
        self, mount_rpy_rad: Sequence[float] = IDENTITY_RPY
    ) -> tuple[IntArray, np.ndarray] | None:
        """The acceleration input in the sensor axes: ``accel_cmd`` and ``imu_truth`` as one
        stream (by stamp; of two with one stamp the ``imu_truth`` one), rotated by the mount
        (:func:`~mems_accel.motion.mounting.to_sensor_axes`). None without either.
        """
        given = [self.streams[topic] for topic in ACCELERATION_TOPICS if topic in self.streams]
        if not given:
            return None
        if len(given) == 1:
            stamps, values = given[0]
        else:
            stamps, values = _in_order(
                np.concatenate([s for s, _ in given]), np.concatenate([v for _, v in given])
            )
        return stamps, to_sensor_axes(values, mount_rpy_rad)

    def input_stamps(self) -> IntArray:
        """Every input stamp once, in order: the samples of ``output_mode: on_input`` [int ns]."""
        return np.unique(np.concatenate([stamps for stamps, _ in self.streams.values()]))


@dataclass(frozen=True)
class ReplaySummary:
    """What a replay wrote."""

    samples: int
    start_ns: int
    end_ns: int
    contacts: dict[str, int]
    #: Temperature messages that changed ``temperature_k``, and those refused (not finite,
    #: or a parameter set the node refuses: out of range).
    temperatures: int = 0
    refused_temperatures: int = 0
    #: Why the last refused one was refused (empty when none was).
    last_refusal: str = ''


def read_commands(
    path: str | Path, *, namespace: str = ROOT, remaps: Mapping[str, str] = NO_REMAPS
) -> CommandLog:
    """Every command in a bag under ``namespace``, with its header stamp, and the die
    temperatures (the ``temperature`` topic there) with their bag time.

    Raises
    ------
    BagError
        No command topic under the namespace, a command or temperature topic of another type,
        a corrupt message, or a corrupt bag.
    """
    with BagReader(path) as reader:
        return commands_of(reader, namespace=namespace, remaps=remaps)


def commands_of(
    reader: BagReader, *, namespace: str = ROOT, remaps: Mapping[str, str] = NO_REMAPS
) -> CommandLog:
    """The commands of an open bag under ``namespace``, topics renamed by ``remaps`` (see
    :func:`read_commands`).

    Raises
    ------
    BagError
        No command topic, or none that holds a message; a command or temperature topic of
        another type; a corrupt message, a non-finite command or a stamp before the epoch; a
        source scenario (custom data) that is not a JSON object.
    """
    path = reader.path
    namespace = normalized(namespace)
    topics = reader.topics
    present = reader.match(COMMAND_TYPES, namespace=namespace, remaps=remaps)
    if not present:
        raise BagError(f'{path}: {reader.describe(COMMAND_TYPES, namespace=namespace)}')
    for name, topic in present.items():
        if topics[topic] != COMMAND_TYPES[name]:
            raise BagError(f'{path}: {topic} is {topics[topic]}, expected {COMMAND_TYPES[name]}')
    scenario = reader.custom(CUSTOM_SCENARIO)
    if scenario is not None and not isinstance(scenario, dict):
        kind = type(scenario).__name__
        raise BagError(f'{path}: custom data {CUSTOM_SCENARIO} is a {kind}, expected an object')
    names = {topic: name for name, topic in present.items()}
    stamps: dict[str, list[int]] = {name: [] for name in present}
    values: dict[str, list[tuple[float, float, float]]] = {name: [] for name in present}
    raw: list[tuple[str, int, bytes]] = []
    for topic, stamp, data in reader.raw(names):
        name = names[topic]
        try:
            message = deserialize(data, topics[topic])
            command = read_command(name, message)
        except MemsAccelError as error:
            raise BagError(f'{path}: message {len(raw)} on {topic}: {error}') from None
        except Exception as error:
            raise BagError(f'{path}: corrupt message on {topic}: {error}') from None
        if command.stamp_ns < 0:
            raise BagError(
                f'{path}: message {len(raw)} on {topic} is stamped {command.stamp_ns} ns, '
                'before the epoch'
            )
        stamps[name].append(command.stamp_ns or stamp)
        values[name].append(command.values)
        raw.append((name, stamp, bytes(data)))
    streams = {
        name: _in_order(np.array(stamps[name], dtype=np.int64), np.array(values[name]))
        for name in present
        if stamps[name]
    }
    if not streams:
        listed = ', '.join(present.values())
        raise BagError(f'{path}: no commands: {listed} hold no messages in the data file')
    first = min(int(s[0]) for s, _ in streams.values())
    last = max(int(s[-1]) for s, _ in streams.values())
    return CommandLog(
        streams,
        raw,
        min(first, reader.start_ns),
        max(last, reader.end_ns),
        scenario,
        namespace,
        temperatures_of(reader, namespace=namespace, remaps=remaps),
    )


def temperatures_of(
    reader: BagReader, *, namespace: str = ROOT, remaps: Mapping[str, str] = NO_REMAPS
) -> tuple[TemperatureMessage, ...]:
    """The ``temperature`` topic of an open bag under ``namespace``, in bag order (may be none).

    Raises
    ------
    BagError
        The topic is of another type than sensor_msgs/msg/Temperature, or a message is corrupt.
    """
    found = reader.match([TEMPERATURE_TOPIC], namespace=namespace, remaps=remaps)
    if not found:
        return ()
    topic = found[TEMPERATURE_TOPIC]
    kind = reader.topics[topic]
    if kind != TEMPERATURE_TYPE:
        raise BagError(f'{reader.path}: {topic} is {kind}, expected {TEMPERATURE_TYPE}')
    messages: list[TemperatureMessage] = []
    for _, stamp, data in reader.raw([topic]):
        try:
            celsius = float(deserialize(data, kind).temperature)
        except Exception as error:
            raise BagError(
                f'{reader.path}: corrupt message {len(messages)} on {topic}: {error}'
            ) from None
        messages.append(TemperatureMessage(stamp, celsius, bytes(data)))
    return tuple(messages)


def _in_order(stamps: IntArray, values: np.ndarray) -> tuple[IntArray, np.ndarray]:
    """Commands sorted by stamp (stably); of several with one stamp, the last one is kept."""
    order = np.argsort(stamps, kind='stable')
    stamps, values = stamps[order], values.reshape(-1, 3)[order]
    last = np.ones(stamps.size, dtype=bool)
    last[:-1] = stamps[1:] != stamps[:-1]
    return stamps[last], values[last]


def grid(start_ns: int, end_ns: int, rate_hz: float) -> IntArray:
    """The node's sample grid: multiples of the rounded period from ``start_ns`` on."""
    return np.concatenate(
        [np.zeros(0, np.int64), *grid_chunks(start_ns, end_ns, rate_hz, chunk=CHUNK)]
    )


def grid_chunks(
    start_ns: int, end_ns: int, rate_hz: float, *, chunk: int = CHUNK
) -> Iterator[IntArray]:
    """:func:`grid` in consecutive pieces of at most ``chunk`` stamps [int ns]."""
    period = period_ns(rate_hz)
    first = first_sample_ns(start_ns, period)
    count = grid_size(start_ns, end_ns, rate_hz)
    for begin in range(0, count, chunk):
        size = min(chunk, count - begin)
        yield first + period * (begin + np.arange(size, dtype=np.int64))


def check_size(
    log: CommandLog,
    path: str | Path,
    *,
    rate_hz: float,
    max_samples: int,
    on_input: bool = False,
    bytes_per_sample: float = BYTES_PER_SAMPLE,
) -> int:
    """The number of output samples a replay of ``log`` at ``rate_hz`` writes, when allowed.

    ``on_input``: one sample per input stamp (``output_mode: on_input``), not the grid.
    ``bytes_per_sample``: for the size of bag a refused replay would have written
    (:func:`bytes_per_sample`).

    Raises
    ------
    MemsAccelError
        More than ``max_samples`` (``--max-samples``), none at all, or a span that runs past
        the last instant a header stamp holds.
    """
    if log.end_ns > MAX_STAMP_NS:
        raise BagError(
            f'{path}: the bag reaches {log.end_ns} ns, past {MAX_STAMP_NS} ns, the last '
            'instant a ROS header stamp holds (2038-01-19): its outputs cannot be stamped'
        )
    if on_input:
        count = int(log.input_stamps().size)
        if count > max_samples:
            raise MemsAccelError(
                f'{path}: {count} input stamps (output_mode on_input) is more than '
                f'--max-samples {max_samples}: raise it, or replay a shorter bag'
            )
        return count
    count = grid_size(log.start_ns, log.end_ns, rate_hz)
    span_s = (log.end_ns - log.start_ns) / NS_PER_S
    if count == 0:
        raise MemsAccelError(
            f'{path}: no output sample: the span of {span_s:g} s holds no multiple of the '
            f'period {period_ns(rate_hz) / NS_PER_S:g} s of {rate_hz:g} Hz'
        )
    if count > max_samples:
        size_gb = count * bytes_per_sample / 1e9
        raise MemsAccelError(
            f'{path}: {count} output samples ({span_s:.6g} s at {rate_hz:g} Hz, about '
            f'{size_gb:.3g} GB of bag) is more than --max-samples {max_samples}: raise it, '
            'lower --rate, or replay a shorter bag'
        )
    return count


def prepare(
    sensor: Sensor,
    log: CommandLog,
    *,
    mount_rpy_rad: Sequence[float] = IDENTITY_RPY,
    end_ns: int | None = None,
) -> dict[str, PreparedAxis]:
    """Every axis of ``sensor`` under the commands of ``log``, from rest at its start.

    The acceleration inputs are rotated into the sensor axes by ``mount_rpy_rad``
    (:meth:`CommandLog.acceleration`); ``force_cmd`` acts in the sensor axes as given.
    ``end_ns``: the last instant evaluated (default: the log's end).
    """
    accel, force = _commands(log, mount_rpy_rad)
    return sensor.prepare(
        accel_mps2=accel,
        force_n=force,
        start_ns=log.start_ns,
        end_ns=log.end_ns if end_ns is None else end_ns,
    )


def log_run(
    sensor: Sensor,
    log: CommandLog,
    *,
    rate_hz: float,
    mount_rpy_rad: Sequence[float] = IDENTITY_RPY,
    end_ns: int | None = None,
) -> Run:
    """The sensor's engine run (:meth:`~mems_accel.sensor.engines.Engine.run`) under the
    commands of ``log``, from rest at its start, for outputs at ``rate_hz``.

    The acceleration inputs are rotated into the sensor axes by ``mount_rpy_rad``;
    ``end_ns``: the last instant the open-loop motion is prepared to (default: the log's end).
    """
    accel, force = _commands(log, mount_rpy_rad)
    return sensor.engine.run(
        sensor,
        sensor.input_segments(accel_mps2=accel, force_n=force),
        start_ns=log.start_ns,
        end_ns=log.end_ns if end_ns is None else end_ns,
        rate_hz=rate_hz,
    )


def _commands(
    log: CommandLog, mount_rpy_rad: Sequence[float] = IDENTITY_RPY
) -> tuple[Commands | None, Commands | None]:
    """The log's acceleration [m/s^2] in the sensor axes and force [N] (None where absent)."""
    accel = log.acceleration(mount_rpy_rad)
    force = log.streams.get('force_cmd')
    return (
        None if accel is None else Commands(*accel),
        None if force is None else Commands(*force),
    )


@dataclass(frozen=True)
class TemperatureChange:
    """From here on the axis models are those of ``params`` (a ``temperature`` message).

    ``split_ns``: output samples at or before it keep the previous models (the node had
    published them when the message arrived); ``at_ns``: where the state is handed over, the
    last of those samples (the log's start when there is none) [int ns].
    """

    split_ns: int
    at_ns: int
    params: SensorParams

    def record(self) -> dict[str, float | int]:
        """As JSON, for the output bag's replay info: the instants [int ns] and kelvin."""
        kelvin = self.params.temperature_k
        return {'split_ns': self.split_ns, 'at_ns': self.at_ns, 'kelvin': kelvin}


@dataclass(frozen=True)
class TemperatureSchedule:
    """The temperature changes of a replay, in order (at most one per ``split_ns``), and how
    many messages were refused (and the last reason)."""

    changes: tuple[TemperatureChange, ...] = ()
    applied: int = 0
    refused: int = 0
    last_refusal: str = ''

    def end_ns(self, index: int, default_ns: int) -> int:
        """Where the piece before change ``index`` ends: that change's ``at_ns`` [int ns]."""
        return self.changes[index].at_ns if index < len(self.changes) else default_ns


def temperature_schedule(
    log: CommandLog, params: SensorParams, *, settings: NodeSettings, rate_hz: float
) -> TemperatureSchedule:
    """The node's response to the log's ``temperature`` messages, in bag order.

    As :meth:`SensorNode._on_temperature <mems_accel.ros.node.SensorNode>`: ``kelvin = celsius
    + 273.15``; equal to the current ``temperature_k``: nothing; not finite, or a parameter set
    the node refuses (out of range, axes that cannot be built): refused, counted, nothing
    changed. An accepted one acts on arrival (its bag time ``t``) after the last sample
    published by then: the last output stamp at or before ``t - output_delay_s`` (the grid, or
    with ``output_mode: on_input`` the input stamps).
    """
    delay_ns = seconds_to_ns(settings.output_delay_s)
    if settings.output_mode == 'on_input':
        stamps = log.input_stamps()

        def last_sample(t_ns: int) -> int | None:
            index = int(np.searchsorted(stamps, t_ns, side='right'))
            return int(stamps[index - 1]) if index else None
    else:
        period = period_ns(rate_hz)
        first = first_sample_ns(log.start_ns, period)
        count = grid_size(log.start_ns, log.end_ns, rate_hz)

        def last_sample(t_ns: int) -> int | None:
            if t_ns < first or not count:
                return None
            return first + period * min((t_ns - first) // period, count - 1)

    current = params
    changes: dict[int, TemperatureChange] = {}
    applied = refused = 0
    reason = ''
    for message in log.temperatures:
        kelvin = message.celsius + CELSIUS_ZERO_K
        if kelvin == current.temperature_k:
            continue
        try:
            if not np.isfinite(kelvin):
                raise MemsAccelError(f'temperature {message.celsius} is not finite')
            candidate = SensorParams.from_values({**current.to_values(), 'temperature_k': kelvin})
            Sensor(candidate)  # the axes must build, as the node validates them
        except MemsAccelError as error:
            refused += 1
            reason = f'temperature {message.celsius} C at {message.bag_ns} ns refused: {error}'
            continue
        current = candidate
        applied += 1
        last = last_sample(message.bag_ns - delay_ns)
        split = log.start_ns - 1 if last is None else last
        changes[split] = TemperatureChange(split, max(log.start_ns, split), current)
    return TemperatureSchedule(tuple(changes.values()), applied, refused, reason)


class OutputSource:
    """The outputs of a replay, chunk by chunk: the engine's run across the temperature pieces.

    One :class:`~mems_accel.sensor.engines.Run` from the log's start; at each change of the
    schedule the run switches to the new axis models from the exact state (and readout filter
    state) where the previous piece ended, the readout retuned with its noise continuing, as
    :meth:`~mems_accel.sensor.live.LiveSensor.reconfigure` does. Each piece is prepared when the
    samples reach it, from its own commands (:func:`_window`).
    """

    def __init__(self, plan: ReplayPlan) -> None:
        self.plan = plan
        self._commands = _commands(plan.log, plan.settings.mount_rpy_rad)
        self.run = log_run(
            Sensor(plan.params),
            plan.log,
            rate_hz=plan.rate_hz,
            mount_rpy_rad=plan.settings.mount_rpy_rad,
            end_ns=plan.schedule.end_ns(0, plan.log.end_ns),
        )
        self._next = 0

    def parts(self, stamps: IntArray) -> Iterator[tuple[IntArray, Readings]]:
        """``stamps`` (one chunk, in order, after the previous chunk) cut where the
        temperature changes, each part with its readings (the covariance is :attr:`covariance`
        when the part is taken)."""
        changes = self.plan.schedule.changes
        begin = 0
        while self._next < len(changes):
            cut = int(np.searchsorted(stamps, changes[self._next].split_ns, side='right'))
            if cut == stamps.size:
                break  # the change comes after this chunk
            if cut > begin:
                yield stamps[begin:cut], self.run.block(stamps[begin:cut])[0]
            begin = cut
            self._switch()
        if begin < stamps.size:
            yield stamps[begin:], self.run.block(stamps[begin:])[0]

    @property
    def covariance(self) -> tuple[float, ...]:
        """The Imu covariance of the current piece."""
        return self.run.covariance

    def encoded(
        self, chunks: Iterable[IntArray]
    ) -> Generator[tuple[IntArray, list[tuple[IntArray, dict[str, tuple[memoryview, int]]]]]]:
        """Per chunk of output stamps, its parts (:meth:`parts`) with their CDR: topic ->
        (the part's messages end to end, the size of one)
        (:meth:`~mems_accel.io.messages.OutputEncoder.encode_many`)."""
        plan = self.plan
        for chunk in chunks:
            parts = []
            for part, readings in self.parts(chunk):  # one part per temperature
                encoder = OutputEncoder(
                    plan.settings.frame_id,
                    self.covariance,
                    sense_topology=self.run.topology,
                    readout_mode=plan.params.readout_mode,
                )
                parts.append((part, encoder.encode_many(part, readings)))
            yield chunk, parts

    def record(self) -> dict[str, Any]:
        """The replay record's contacts (:func:`contact_record`), and with a ``temperature``
        topic the changes and the refusals."""
        found: dict[str, Any] = contact_record(self.run)
        if self.plan.log.temperatures:
            schedule = self.plan.schedule
            found['temperatures'] = [change.record() for change in schedule.changes]
            found['refused_temperatures'] = schedule.refused
        return found

    def _switch(self) -> None:
        """Start the next piece: its models, from the state where the current one is."""
        change = self.plan.schedule.changes[self._next]
        self._next += 1
        sensor = Sensor(change.params)
        end = self.plan.schedule.end_ns(self._next, self.plan.log.end_ns)
        accel, force = (_window(c, change.at_ns, end) for c in self._commands)
        segments = sensor.input_segments(accel_mps2=accel, force_n=force)
        self.run.switch(sensor, segments, at_ns=change.at_ns, end_ns=end)


def _window(commands: Commands | None, start_ns: int, end_ns: int) -> Commands | None:
    """The commands a piece from ``start_ns`` to ``end_ns`` needs: from the two before its
    start (the held one, and the one a first-order hold ramps from) to the two after its end
    (so a piece costs its own commands, not the whole log's)."""
    if commands is None:
        return None
    stamps = np.asarray(commands.stamps_ns)
    begin = max(0, int(np.searchsorted(stamps, start_ns, side='right')) - 2)
    end = int(np.searchsorted(stamps, end_ns, side='right')) + 2
    return Commands(stamps[begin:end], np.asarray(commands.values)[begin:end])


@dataclass(frozen=True)
class ReplayPlan:
    """What a replay decides before it writes: the commands, the samples, the topics, the record.

    Made by :meth:`of`, which refuses what the node would refuse (the engine's row of
    :data:`~mems_accel.config.modes.SUPPORTS`) and more samples than allowed; nothing is
    written or allocated for the samples by then.
    """

    source: str
    log: CommandLog
    params: SensorParams
    settings: NodeSettings
    rate_hz: float
    count: int
    schedule: TemperatureSchedule
    namespace: str = ROOT
    #: The node's relative topic names renamed as ``-r FROM:=TO`` would (:func:`topic_name`).
    remaps: Mapping[str, str] = field(default_factory=lambda: NO_REMAPS)

    @classmethod
    def of(
        cls,
        in_path: str | Path,
        *,
        params: SensorParams,
        settings: NodeSettings,
        rate_hz: float | None = None,
        max_samples: int = MAX_SAMPLES,
        namespace: str = ROOT,
        remaps: Mapping[str, str] = NO_REMAPS,
        bytes_per_sample: float = BYTES_PER_SAMPLE,
    ) -> ReplayPlan:
        """Read the commands of ``in_path`` and plan their replay (see :func:`replay`)."""
        log = read_commands(in_path, namespace=namespace, remaps=remaps)
        if log.temperatures:
            check_replayed_temperature(params.readout_mode, str(in_path))
        rate = rate_hz or settings.output_rate_hz
        count = check_size(
            log,
            in_path,
            rate_hz=rate,
            max_samples=max_samples,
            on_input=settings.output_mode == 'on_input',
            bytes_per_sample=bytes_per_sample,
        )
        schedule = temperature_schedule(log, params, settings=settings, rate_hz=rate)
        Sensor(params).engine.check(output_mode=settings.output_mode)
        return cls(str(in_path), log, params, settings, rate, count, schedule, namespace, remaps)

    def chunks(self) -> Iterator[IntArray]:
        """The output stamps [int ns], ``CHUNK`` at a time: the grid, or with ``output_mode:
        on_input`` the input stamps."""
        if self.settings.output_mode == 'on_input':
            return _pieces(self.log.input_stamps(), CHUNK)
        return grid_chunks(self.log.start_ns, self.log.end_ns, self.rate_hz, chunk=CHUNK)

    def topics(self) -> dict[str, tuple[str, str]]:
        """Per relative topic name, its fully qualified name and its type: the outputs of the
        configured topology (the writer writes the plates the engine gives), then the inputs."""
        # capacitance_opposite: differential; pulse_count: force feedback
        outputs = output_types(self.params.sense_topology, readout_mode=self.params.readout_mode)
        inputs = {t: COMMAND_TYPES[t] for t in self.log.streams}
        if self.log.temperatures:
            inputs[TEMPERATURE_TOPIC] = TEMPERATURE_TYPE
        return {
            t: (topic_name(t, self.namespace, self.remaps), k)
            for t, k in {**outputs, **inputs}.items()
        }

    def inputs(self) -> list[tuple[str, int, bytes]]:
        """Every command and temperature message (relative topic, bag time, CDR) by bag time."""
        temperatures = [(TEMPERATURE_TOPIC, m.bag_ns, m.data) for m in self.log.temperatures]
        return sorted([*self.log.raw, *temperatures], key=lambda item: item[1])

    def info(self) -> dict[str, Any]:
        """The replay record (custom data) without what the run finds (its contacts)."""
        return {
            'source': self.source,
            'rate_hz': self.rate_hz,
            'output_mode': self.settings.output_mode,
            'mount_rpy_rad': list(self.settings.mount_rpy_rad),
            'start_ns': self.log.start_ns,
            'end_ns': self.log.end_ns,
        }

    def custom(self) -> dict[str, object]:
        """The output bag's custom data: the parameters, the record, the source scenario."""
        custom: dict[str, object] = {
            CUSTOM_PARAMETERS: {**self.params.to_values(), 'frame_id': self.settings.frame_id},
            CUSTOM_REPLAY: self.info(),
        }
        if self.log.scenario is not None:
            custom[CUSTOM_SCENARIO] = self.log.scenario
        return custom


class ReplayWriter:
    """Writes a plan's inputs and the source's outputs into an open bag, in bag-time order."""

    def __init__(self, bag: BagWriter, plan: ReplayPlan) -> None:
        self.bag = bag
        self.frame_id = plan.settings.frame_id
        topics = plan.topics()
        self.name = {topic: qualified for topic, (qualified, _) in topics.items()}
        for qualified, kind in topics.values():
            bag.add_topic(qualified, kind)
        self._inputs = plan.inputs()
        self._next = 0

    def inputs_through(self, stamp_ns: int | None) -> None:
        """The inputs at bag times up to ``stamp_ns`` not yet written (None: all the rest)."""
        inputs = self._inputs
        while self._next < len(inputs) and (stamp_ns is None or inputs[self._next][1] <= stamp_ns):
            topic, stamp, data = inputs[self._next]
            self.bag.write(self.name[topic], stamp, data)
            self._next += 1

    def outputs(
        self, stamps: IntArray, encoded: Mapping[str, tuple[bytes | memoryview, int]]
    ) -> None:
        """One block of encoded outputs (:meth:`OutputSource.encoded`), written with
        :meth:`BagWriter.write_block`."""
        for topic, (blob, size) in encoded.items():
            self.bag.write_block(self.name[topic], stamps, blob, size)


def replay(
    in_path: str | Path,
    out_path: str | Path,
    *,
    params: SensorParams,
    settings: NodeSettings,
    rate_hz: float | None = None,
    storage: Storage = 'mcap',
    compression: Compression | None = None,
    compiled: bool = True,
    engine: Engine = 'blocks',
    overlap: bool = True,
    force: bool = False,
    progress: Callable[[int, int], None] | None = None,
    namespace: str = ROOT,
    remaps: Mapping[str, str] = NO_REMAPS,
    max_samples: int = MAX_SAMPLES,
) -> ReplaySummary:
    """Replay the commands of ``in_path`` through the model into ``out_path``.

    Plan (:class:`ReplayPlan`), run (:class:`OutputSource`) and write (:class:`ReplayWriter`):
    the commands are found under ``namespace`` (renamed by ``remaps``, as ``-r FROM:=TO`` renames
    the node's topics) and every topic is written fully qualified under
    it, the samples at the output rate ``rate_hz`` (default ``settings.output_rate_hz``), with
    ``settings.output_mode`` ``on_input`` at the input stamps. The output is made ``CHUNK``
    samples at a time; more than ``max_samples`` are refused before the model is built. MCAP
    is written by the compiled writer (chunks compressed with ``compression``, default
    :data:`~mems_accel.io.bags.DEFAULT_COMPRESSION`) unless ``compiled`` is False (rosbags'
    writer, uncompressed; ``engine``: which compiled writer, :class:`BagWriter`); the next chunk
    is simulated and encoded in a thread while this one is written (:func:`.ahead.ahead`;
    ``overlap`` False: one after the other, for the benchmark); ``progress`` is told (samples
    done, samples in all) after each chunk.

    Raises
    ------
    BagError
        The input bag is unreadable or has no usable commands (:func:`commands_of`); the
        output cannot be written.
    MemsAccelError
        What :meth:`ReplayPlan.of` refuses: too many samples or none (:func:`check_size`),
        settings or a ``temperature`` topic the readout mode does not support.
    """
    plan = ReplayPlan.of(
        in_path,
        params=params,
        settings=settings,
        rate_hz=rate_hz,
        max_samples=max_samples,
        namespace=namespace,
        remaps=remaps,
        bytes_per_sample=bytes_per_sample(
            storage=storage,
            compression=compression if compiled else 'none',  # rosbags' writer: uncompressed
            sense_topology=written_topology(params),
            readout_mode=params.readout_mode,
        ),
    )
    source = OutputSource(plan)
    custom = plan.custom()
    with BagWriter(
        out_path,
        storage=storage,
        force=force,
        custom=custom,
        compiled=compiled,
        compression=compression,
        engine=engine,
    ) as bag:
        writer = ReplayWriter(bag, plan)
        done = 0
        # The next chunk is simulated and encoded in a thread while this one is written.
        made = source.encoded(plan.chunks())
        with closing(ahead(made) if overlap else made) as blocks:
            for chunk, parts in blocks:
                writer.inputs_through(int(chunk[-1]))
                for part, messages in parts:
                    writer.outputs(part, messages)
                done += chunk.size
                if progress is not None:
                    progress(done, plan.count)
        writer.inputs_through(None)
        bag.set_custom(CUSTOM_REPLAY, {**plan.info(), **source.record()})
    schedule = plan.schedule
    return ReplaySummary(
        plan.count,
        plan.log.start_ns,
        plan.log.end_ns,
        source.run.contact_counts,
        schedule.applied,
        schedule.refused,
        schedule.last_refusal,
    )


def contact_record(run: Run) -> dict[str, dict[str, Any]]:
    """The replay record's ``contacts`` (count per axis) and ``contact_events`` (the first
    :data:`MAX_EVENTS` per axis, :func:`event_record`) of a run so far."""
    return {
        'contacts': run.contact_counts,
        'contact_events': {
            axis: [event_record(e) for e in found[:MAX_EVENTS]]
            for axis, found in run.contact_events.items()
        },
    }


def scenario_log(scenario: Scenario) -> CommandLog:
    """The :class:`CommandLog` a bag of ``scenario`` (as ``scenario`` writes it) reads back as.

    Its stamps are strictly increasing and the bag's span is that of its commands, so no bag
    is needed to replay it.
    """
    return CommandLog(
        {scenario.topic: (scenario.stamps_ns, scenario.values)},
        [],
        int(scenario.stamps_ns[0]),
        int(scenario.stamps_ns[-1]),
        scenario.custom_data(),
    )


def _pieces(stamps: IntArray, chunk: int) -> Iterator[IntArray]:
    for begin in range(0, stamps.size, chunk):
        yield stamps[begin : begin + chunk]


def event_record(event: ContactEvent) -> dict[str, float | int | bool]:
    """One contact as JSON: when [int ns], which stop (+1 electrode, -1 opposite), how fast,
    and whether the nonlinear electrostatic pull took it there (dynamic pull-in)."""
    return {
        't_ns': event.base_ns + round(event.offset_s * NS_PER_S),
        'side': event.side,
        'impact_speed_m_per_s': event.impact_speed_m_per_s,
        'pull_in': event.pull_in,
    }
