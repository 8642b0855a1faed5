"""Offline replay: the node's model over the commands of a bag, written as the node would.

Deterministic and independent of wall time. The output bag has the node's three output
topics (same types, stamps on the same grid of the output rate, or with ``output_mode:
on_input`` at the input bag's own stamps, same frame), the commands
that drove them, and custom data with the full parameter set, the replay settings and the
source scenario, so that the bag explains itself. Memory stays bounded: commands are read
once, the output grid is generated, evaluated and written in chunks, and a replay larger than
``max_samples`` is refused before anything is allocated for it.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np

from ..config.params import NodeSettings, SenseTopology, SensorParams
from ..constants import AXES
from ..errors import MemsAccelError
from ..motion.dynamics import NS_PER_S
from ..motion.inputs import IntArray
from ..motion.mounting import IDENTITY_RPY, to_sensor_axes
from ..motion.sampling import first_sample_ns, grid_size, period_ns
from ..motion.simulate import PreparedAxis
from ..motion.trajectory import ContactEvent
from ..names import ROOT, qualify
from ..names import namespace as normalized
from ..readout import sigma_delta
from ..readout.chain import Readings, Readout
from ..sensor.offline import Commands, Sensor, front_end
from .bags import (
    CUSTOM_PARAMETERS,
    CUSTOM_REPLAY,
    CUSTOM_SCENARIO,
    BagError,
    BagReader,
    BagWriter,
    Compression,
    Storage,
    deserialize,
)
from .messages import (
    ACCELERATION_TOPICS,
    COMMAND_TYPES,
    MAX_STAMP_NS,
    OutputEncoder,
    output_types,
    read_command,
)
from .scenarios import Scenario

CHUNK: Final = 65_536
#: Output samples a replay writes unless told otherwise (``--max-samples``): about 5.7 GB of
#: bag, 2 to 6 minutes on this 2-core machine (8e4 samples/s idle, 3e4 loaded); peak RSS is
#: flat in the count (measured: 189 MB at 2e6 samples, 199 MB at 2e7).
MAX_SAMPLES: Final = 10_000_000
#: Bytes of output bag per sample (three messages, empty frame_id): 570 measured with mcap,
#: 552 with sqlite3; for the size a refused replay would have had.
BYTES_PER_SAMPLE: Final = 570
#: Contact events kept per axis in the output bag's replay info (the count is always whole);
#: the force-feedback loop keeps as many (:data:`~mems_accel.readout.sigma_delta.MAX_EVENTS`).
MAX_EVENTS: Final = sigma_delta.MAX_EVENTS


@dataclass(frozen=True)
class CommandLog:
    """The commands of a bag, keyed by the node's relative topic name (``accel_cmd``).

    ``streams``: per topic, stamps [int ns] (the header stamp, or the bag time where it is
    zero), strictly increasing, and values (N, 3): the messages sorted by stamp (stably), and
    of several with one stamp the one later in the bag wins, as the node and
    :func:`~mems_accel.motion.inputs.hold_commands` take them. ``raw``: (topic, bag time [int ns],
    CDR bytes) in bag order, every message; ``namespace``: where the bag's topics were found.
    """

    streams: dict[str, tuple[IntArray, np.ndarray]]
    raw: list[tuple[str, int, bytes]]
    start_ns: int
    end_ns: int
    scenario: object
    namespace: str = ROOT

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


def read_commands(path: str | Path, *, namespace: str = ROOT) -> CommandLog:
    """Every command in a bag under ``namespace``, with its header stamp.

    Raises
    ------
    BagError
        No command topic under the namespace, a command topic of another type, or a corrupt
        bag.
    """
    with BagReader(path) as reader:
        return commands_of(reader, namespace=namespace)


def commands_of(reader: BagReader, *, namespace: str = ROOT) -> CommandLog:
    """The commands of an open bag under ``namespace`` (see :func:`read_commands`).

    Raises
    ------
    BagError
        No command topic, or none that holds a message; a command topic of another type; a
        corrupt message, a non-finite value or a stamp before the epoch; a source scenario
        (custom data) that is not a JSON object.
    """
    path = reader.path
    namespace = normalized(namespace)
    topics = reader.topics
    present = reader.match(COMMAND_TYPES, namespace=namespace)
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
    )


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
) -> int:
    """The number of output samples a replay of ``log`` at ``rate_hz`` writes, when allowed.

    ``on_input``: one sample per input stamp (``output_mode: on_input``), not the grid.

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
        size_gb = count * BYTES_PER_SAMPLE / 1e9
        raise MemsAccelError(
            f'{path}: {count} output samples ({span_s:.6g} s at {rate_hz:g} Hz, about '
            f'{size_gb:.3g} GB of bag) is more than --max-samples {max_samples}: raise it, '
            'lower --rate, or replay a shorter bag'
        )
    return count


def prepare(
    sensor: Sensor, log: CommandLog, *, mount_rpy_rad: Sequence[float] = IDENTITY_RPY
) -> dict[str, PreparedAxis]:
    """Every axis of ``sensor`` under the commands of ``log``, from rest at its start.

    The acceleration inputs are rotated into the sensor axes by ``mount_rpy_rad``
    (:meth:`CommandLog.acceleration`); ``force_cmd`` acts in the sensor axes as given.
    """
    accel, force = _commands(log, mount_rpy_rad)
    return sensor.prepare(
        accel_mps2=accel, force_n=force, start_ns=log.start_ns, end_ns=log.end_ns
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
    force: bool = False,
    progress: Callable[[float], None] | None = None,
    namespace: str = ROOT,
    max_samples: int = MAX_SAMPLES,
) -> ReplaySummary:
    """Replay the commands of ``in_path`` through the model into ``out_path``.

    The commands are found under ``namespace`` and every topic is written fully qualified under
    it (``/accel_cmd``, ``/imu1/displacement``), as the node there would publish it. The output
    grid is made, evaluated and written ``CHUNK`` samples at a time (memory does not grow
    with the count); more than ``max_samples`` samples are refused before the model is built.
    MCAP is written by the compiled writer (chunks compressed with ``compression``, default
    :data:`~mems_accel.io.bags.DEFAULT_COMPRESSION`) unless ``compiled`` is False (rosbags'
    writer, uncompressed: the benchmark's reference); the output can be made again, so it
    takes no checkpoints.

    With ``settings.output_mode`` ``on_input`` the samples are at the input bag's stamps (each
    stamp of any input topic once), not on the grid; the rate then only sets the readout's
    noise band. The acceleration inputs are rotated by ``settings.mount_rpy_rad``.

    Raises
    ------
    BagError
        The input bag is unreadable or has no usable commands (:func:`commands_of`); the
        output cannot be written.
    MemsAccelError
        More output samples than ``max_samples``, or none (:func:`check_size`).
    """
    log = read_commands(in_path, namespace=namespace)
    rate = rate_hz or settings.output_rate_hz
    on_input = settings.output_mode == 'on_input'
    count = check_size(log, in_path, rate_hz=rate, max_samples=max_samples, on_input=on_input)
    sensor = Sensor(params)
    loop = force_feedback(sensor, log, rate_hz=rate, mount_rpy_rad=settings.mount_rpy_rad)
    if loop is not None:
        loop.settings.check_output_mode(settings.output_mode)
    # the open-loop motion only without the loop, which has its own (and its own contacts)
    prepared = prepare(sensor, log, mount_rpy_rad=settings.mount_rpy_rad) if loop is None else {}
    readout = sensor.readout(rate_hz=rate)
    info: dict[str, Any] = {
        'source': str(in_path),
        'rate_hz': rate,
        'output_mode': settings.output_mode,
        'mount_rpy_rad': list(settings.mount_rpy_rad),
        'start_ns': log.start_ns,
        'end_ns': log.end_ns,
        **contact_record(prepared, loop),
    }
    custom: dict[str, object] = {
        CUSTOM_PARAMETERS: {**params.to_values(), 'frame_id': settings.frame_id},
        CUSTOM_REPLAY: info,
    }
    if log.scenario is not None:
        custom[CUSTOM_SCENARIO] = log.scenario
    commands = sorted(log.raw, key=lambda item: item[1])
    next_command = 0
    with BagWriter(
        out_path,
        storage=storage,
        force=force,
        custom=custom,
        compiled=compiled,
        compression=compression,
    ) as bag:
        outputs = output_types(params.sense_topology)  # capacitance_opposite: differential
        name = {t: qualify(t, namespace) for t in (*outputs, *log.streams)}
        for topic, kind in {**outputs, **{t: COMMAND_TYPES[t] for t in log.streams}}.items():
            bag.add_topic(name[topic], kind)
        done = 0
        chunks = (
            _pieces(log.input_stamps(), CHUNK)
            if on_input
            else grid_chunks(log.start_ns, log.end_ns, rate, chunk=CHUNK)
        )
        for chunk in chunks:
            while next_command < len(commands) and commands[next_command][1] <= chunk[-1]:
                topic, stamp, data = commands[next_command]
                bag.write(name[topic], stamp, data)
                next_command += 1
            if loop is None:
                _write_outputs(
                    bag,
                    readout,
                    prepared,
                    chunk,
                    settings.frame_id,
                    name,
                    sense_topology=params.sense_topology,
                )
            else:
                _write_loop_outputs(bag, loop, chunk, settings.frame_id, name)
            done += chunk.size
            if progress is not None:
                progress(done / count)
        for topic, stamp, data in commands[next_command:]:
            bag.write(name[topic], stamp, data)
        if loop is not None:  # the loop's contacts are known now that it has run
            bag.set_custom(CUSTOM_REPLAY, {**info, **contact_record({}, loop)})
    contacts = contact_record(prepared, loop)['contacts']
    return ReplaySummary(count, log.start_ns, log.end_ns, contacts)


def contact_record(
    prepared: dict[str, PreparedAxis], loop: sigma_delta.ForceFeedback | None
) -> dict[str, dict[str, Any]]:
    """The replay record's ``contacts`` (count per axis) and ``contact_events`` (the first
    :data:`MAX_EVENTS` per axis, :func:`event_record`): of the force-feedback loop so far when
    there is one, else of the prepared open-loop motion."""
    if loop is not None:
        counts = loop.contacts
        events = loop.contact_events
    else:
        counts = {axis: len(p.contacts) for axis, p in prepared.items()}
        events = {axis: p.contacts for axis, p in prepared.items()}
    return {
        'contacts': counts,
        'contact_events': {
            axis: [event_record(e) for e in found[:MAX_EVENTS]] for axis, found in events.items()
        },
    }


def evaluate(readout: Readout, prepared: dict[str, PreparedAxis], stamps: IntArray) -> Readings:
    """What the node publishes at ``stamps`` [int ns] (one chunk of the grid, in order).

    The prepared axes give the displacement, the readout chain (its noise state carried from
    the previous chunk) the readings: :func:`replay` writes these, a campaign analyses them.
    """
    x = np.column_stack([prepared[axis].evaluate(stamps)[0] for axis in AXES])
    return readout.block(stamps, x, front_end(prepared, stamps))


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


def _write_outputs(
    bag: BagWriter,
    readout: Readout,
    prepared: dict[str, PreparedAxis],
    stamps: IntArray,
    frame_id: str,
    name: dict[str, str],
    *,
    sense_topology: SenseTopology,
) -> None:
    out = evaluate(readout, prepared, stamps)
    encoder = OutputEncoder(frame_id, readout.covariance, sense_topology=sense_topology)
    payloads = encoder.encode_many(stamps, out)
    for topic, (blob, size) in payloads.items():
        bag.write_block(name[topic], stamps, blob, size)


def force_feedback(
    sensor: Sensor,
    log: CommandLog,
    *,
    rate_hz: float,
    mount_rpy_rad: Sequence[float] = IDENTITY_RPY,
) -> sigma_delta.ForceFeedback | None:
    """The sigma-delta loop of ``readout_mode: force_feedback`` from the log's start, or None.

    The acceleration inputs are rotated into the sensor axes by ``mount_rpy_rad``.
    """
    if sensor.params.readout_mode != 'force_feedback':
        return None
    accel, force = _commands(log, mount_rpy_rad)
    segments = sensor.input_segments(accel_mps2=accel, force_n=force)
    settings = sigma_delta.LoopSettings.of(sensor.params)
    return sigma_delta.ForceFeedback(
        sensor.axes,
        settings,
        segments,
        start_ns=log.start_ns,
        output_rate_hz=rate_hz,
        readout=sensor.readout(rate_hz=rate_hz),
    )


def _write_loop_outputs(
    bag: BagWriter,
    loop: sigma_delta.ForceFeedback,
    stamps: IntArray,
    frame_id: str,
    name: dict[str, str],
) -> None:
    """One chunk of the force-feedback loop's outputs (covariance unknown: zeros); the loop
    runs on two plates (``sense_topology: differential``), both published."""
    out, _ = loop.block(stamps)
    encoder = OutputEncoder(frame_id, (0.0,) * 9, sense_topology='differential')
    payloads = encoder.encode_many(stamps, out)
    for topic, (blob, size) in payloads.items():
        bag.write_block(name[topic], stamps, blob, size)


def event_record(event: ContactEvent) -> dict[str, float | int | bool]:
    """One contact as JSON: when [int ns], which stop (+1 electrode, -1 opposite), how fast,
    and whether the nonlinear electrostatic pull took it there (dynamic pull-in)."""
    return {
        't_ns': event.base_ns + round(event.offset_s * NS_PER_S),
        'side': event.side,
        'impact_speed_m_per_s': event.impact_speed_m_per_s,
        'pull_in': event.pull_in,
    }


def terminal_progress(label: str) -> Callable[[float], None] | None:
    """A one-line progress bar on stderr when it is a terminal, else None."""
    if not sys.stderr.isatty():
        return None

    def show(fraction: float) -> None:
        filled = int(30 * fraction)
        sys.stderr.write(
            f'\r{label} [{"#" * filled}{"." * (30 - filled)}] {100 * fraction:5.1f} %'
        )
        if fraction >= 1.0:
            sys.stderr.write('\n')
        sys.stderr.flush()

    return show
