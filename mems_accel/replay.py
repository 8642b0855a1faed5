"""Offline replay: the node's model over the commands of a bag, written as the node would.

Deterministic and independent of wall time. The output bag has the node's three output
topics (same types, stamps on the same grid of the output rate, same frame), the commands
that drove them, and custom data with the full parameter set, the replay settings and the
source scenario, so that the bag explains itself. Memory stays bounded: commands are read
once, outputs are evaluated and written in chunks.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np

from .bags import (
    CUSTOM_PARAMETERS,
    CUSTOM_REPLAY,
    CUSTOM_SCENARIO,
    BagError,
    BagReader,
    BagWriter,
    Storage,
    deserialize,
)
from .constants import AXES
from .dynamics import NS_PER_S
from .inputs import IntArray
from .names import ROOT, qualify
from .names import namespace as normalized
from .params import NodeSettings, SensorParams
from .readout import Readout
from .ros.messages import (
    COMMAND_TYPES,
    OUTPUT_TYPES,
    output_payloads,
    read_command,
    split_payloads,
)
from .sensor import Commands, Sensor, front_end
from .simulate import PreparedAxis
from .trajectory import ContactEvent

CHUNK: Final = 65_536
#: Contact events kept per axis in the output bag's replay info (the count is always whole).
MAX_EVENTS: Final = 1000


@dataclass(frozen=True)
class CommandLog:
    """The commands of a bag, keyed by the node's relative topic name (``accel_cmd``).

    ``streams``: per topic, stamps [int ns] and values (N, 3); ``raw``: (topic, bag time
    [int ns], CDR bytes) in bag order; ``namespace``: where the bag's topics were found.
    """

    streams: dict[str, tuple[IntArray, np.ndarray]]
    raw: list[tuple[str, int, bytes]]
    start_ns: int
    end_ns: int
    scenario: object
    namespace: str = ROOT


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
    """The commands of an open bag under ``namespace`` (see :func:`read_commands`)."""
    path = reader.path
    namespace = normalized(namespace)
    topics = reader.topics
    present = reader.match(COMMAND_TYPES, namespace=namespace)
    if not present:
        raise BagError(f'{path}: {reader.describe(COMMAND_TYPES, namespace=namespace)}')
    for name, topic in present.items():
        if topics[topic] != COMMAND_TYPES[name]:
            raise BagError(f'{path}: {topic} is {topics[topic]}, expected {COMMAND_TYPES[name]}')
    names = {topic: name for name, topic in present.items()}
    stamps: dict[str, list[int]] = {name: [] for name in present}
    values: dict[str, list[tuple[float, float, float]]] = {name: [] for name in present}
    raw: list[tuple[str, int, bytes]] = []
    for topic, stamp, data in reader.raw(names):
        name = names[topic]
        try:
            message = deserialize(data, topics[topic])
        except Exception as error:
            raise BagError(f'{path}: corrupt message on {topic}: {error}') from None
        command = read_command(name, message)
        stamps[name].append(command.stamp_ns or stamp)
        values[name].append(command.values)
        raw.append((name, stamp, bytes(data)))
    streams = {
        name: (np.array(stamps[name], dtype=np.int64), np.array(values[name]).reshape(-1, 3))
        for name in present
    }
    first = min(int(s.min()) for s, _ in streams.values())
    last = max(int(s.max()) for s, _ in streams.values())
    return CommandLog(
        streams,
        raw,
        min(first, reader.start_ns),
        max(last, reader.end_ns),
        reader.custom(CUSTOM_SCENARIO),
        namespace,
    )


def grid(start_ns: int, end_ns: int, rate_hz: float) -> IntArray:
    """The node's sample grid: multiples of the rounded period from ``start_ns`` on."""
    period = max(1, round(NS_PER_S / rate_hz))
    first = -(-start_ns // period) * period
    return np.arange(first, end_ns + 1, period, dtype=np.int64)


def prepare(sensor: Sensor, log: CommandLog) -> dict[str, PreparedAxis]:
    """Every axis of ``sensor`` under the commands of ``log``, from rest at its start."""
    accel = log.streams.get('accel_cmd')
    force = log.streams.get('force_cmd')
    return sensor.prepare(
        accel_mps2=None if accel is None else Commands(*accel),
        force_n=None if force is None else Commands(*force),
        start_ns=log.start_ns,
        end_ns=log.end_ns,
    )


def replay(
    in_path: str | Path,
    out_path: str | Path,
    *,
    params: SensorParams,
    settings: NodeSettings,
    rate_hz: float | None = None,
    storage: Storage = 'mcap',
    force: bool = False,
    progress: Callable[[float], None] | None = None,
    namespace: str = ROOT,
) -> ReplaySummary:
    """Replay the commands of ``in_path`` through the model into ``out_path``.

    The commands are found under ``namespace`` and every topic is written fully qualified under
    it (``/accel_cmd``, ``/imu1/displacement``), as the node there would publish it.
    """
    log = read_commands(in_path, namespace=namespace)
    rate = rate_hz or settings.output_rate_hz
    sensor = Sensor(params)
    prepared = prepare(sensor, log)
    stamps = grid(log.start_ns, log.end_ns, rate)
    readout = sensor.readout(rate_hz=rate)
    custom = {
        CUSTOM_PARAMETERS: {**params.to_values(), 'frame_id': settings.frame_id},
        CUSTOM_REPLAY: {
            'source': str(in_path),
            'rate_hz': rate,
            'start_ns': log.start_ns,
            'end_ns': log.end_ns,
            'contacts': {a: len(p.contacts) for a, p in prepared.items()},
            'contact_events': {
                a: [event_record(e) for e in p.contacts[:MAX_EVENTS]] for a, p in prepared.items()
            },
        },
    }
    if log.scenario is not None:
        custom[CUSTOM_SCENARIO] = log.scenario
    commands = sorted(log.raw, key=lambda item: item[1])
    next_command = 0
    with BagWriter(out_path, storage=storage, force=force, custom=custom) as bag:
        name = {t: qualify(t, namespace) for t in (*OUTPUT_TYPES, *log.streams)}
        for topic, kind in {**OUTPUT_TYPES, **{t: COMMAND_TYPES[t] for t in log.streams}}.items():
            bag.add_topic(name[topic], kind)
        for first in range(0, stamps.size, CHUNK):
            chunk = stamps[first : first + CHUNK]
            while next_command < len(commands) and commands[next_command][1] <= chunk[-1]:
                topic, stamp, data = commands[next_command]
                bag.write(name[topic], stamp, data)
                next_command += 1
            _write_outputs(bag, readout, prepared, chunk, settings.frame_id, name)
            if progress is not None:
                progress(min(1.0, (first + chunk.size) / stamps.size))
        for topic, stamp, data in commands[next_command:]:
            bag.write(name[topic], stamp, data)
    return ReplaySummary(
        int(stamps.size),
        log.start_ns,
        log.end_ns,
        {axis: len(p.contacts) for axis, p in prepared.items()},
    )


def _write_outputs(
    bag: BagWriter,
    readout: Readout,
    prepared: dict[str, PreparedAxis],
    stamps: IntArray,
    frame_id: str,
    name: dict[str, str],
) -> None:
    x = np.column_stack([prepared[axis].evaluate(stamps)[0] for axis in AXES])
    out = readout.block(stamps, x, front_end(prepared, stamps))
    payloads = output_payloads(
        stamps,
        frame_id,
        out.displacement_m,
        out.capacitance_f,
        out.acceleration_mps2,
        readout.covariance,
    )
    stamp_list = stamps.tolist()
    for topic, (blob, size) in payloads.items():
        bag.write_many(name[topic], stamp_list, split_payloads(blob, size))


def event_record(event: ContactEvent) -> dict[str, float | int]:
    """One contact as JSON: when [int ns], which stop (+1 electrode, -1 opposite), how fast."""
    return {
        't_ns': event.base_ns + round(event.offset_s * NS_PER_S),
        'side': event.side,
        'impact_speed_m_per_s': event.impact_speed_m_per_s,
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
