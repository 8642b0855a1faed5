"""The one module that converts between core values and ROS messages.

It builds and reads messages through a :class:`MessageFactory`, so the same code serves the
live node (rclpy's generated classes) and the bag tools (rosbags' typestore classes): the
field names and layouts are ROS's either way. Time is integer nanoseconds on the core side and
``builtin_interfaces/Time`` (sec, nanosec) on the message side.
"""

from __future__ import annotations

import importlib
import math
import struct
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from ..config.params import ReadoutMode, SenseTopology
from ..errors import CommandError
from ..motion.dynamics import NS_PER_S
from ..readout.chain import Readings
from ..sensor.commands import CommandKind
from ..sensor.health import Status
from ..sensor.live import Sample

#: REP 145: element 0 of a covariance set to -1 marks the quantity as not provided.
_NOT_PROVIDED: Final = (-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class OutputTopic:
    """How one output topic carries a sample: its type and its float64s after the Header.

    Every output message is a ``std_msgs/Header`` followed by float64 only: the constants
    ``before``, the three values (x, y, z) of the sample's attribute ``field`` (of
    :class:`~mems_accel.sensor.live.Sample` and of
    :class:`~mems_accel.readout.chain.Readings` alike), then, with ``covariance``, the nine
    of the readout's covariance. ``topology``: the one ``sense_topology`` whose devices have
    this output (``'differential'``: the second plate), None for every device; ``mode``
    likewise the one ``readout_mode``.
    """

    msgtype: str
    field: str
    before: tuple[float, ...] = ()
    covariance: bool = False
    topology: SenseTopology | None = None
    mode: ReadoutMode | None = None

    def exists_for(self, sense_topology: str, readout_mode: str = 'open_loop') -> bool:
        """Whether a device of this ``sense_topology`` and ``readout_mode`` publishes it."""
        return (self.topology is None or self.topology == sense_topology) and (
            self.mode is None or self.mode == readout_mode
        )


#: The output topics (relative names), in publication order: the one place a topic is added.
OUTPUTS: Final = {
    'displacement': OutputTopic('geometry_msgs/msg/Vector3Stamped', 'displacement_m'),
    # plate 1 (the electrode x > 0 approaches): C1 = eps0 A / (d0 - x)
    'capacitance': OutputTopic('geometry_msgs/msg/Vector3Stamped', 'capacitance_f'),
    # plate 2 of a differential device (the electrode x > 0 leaves): C2 = eps0 A / (d0 + x)
    'capacitance_opposite': OutputTopic(
        'geometry_msgs/msg/Vector3Stamped', 'opposite_capacitance_f', topology='differential'
    ),
    # REP 145 raw IMU: identity orientation and zero angular velocity, both not provided.
    'imu/data_raw': OutputTopic(
        'sensor_msgs/msg/Imu',
        'acceleration_mps2',
        before=(0.0, 0.0, 0.0, 1.0, *_NOT_PROVIDED, 0.0, 0.0, 0.0, *_NOT_PROVIDED),
        covariance=True,
    ),
    # the velocity increment over (previous sample, this sample] [m/s]
    'delta_velocity': OutputTopic('geometry_msgs/msg/Vector3Stamped', 'delta_velocity_m_per_s'),
    # force feedback: the net feedback pulses (code steps) over the same interval, whole
    # numbers in float64 (exact to 2^53): delta_velocity = pulse_count * q
    'pulse_count': OutputTopic(
        'geometry_msgs/msg/Vector3Stamped', 'pulse_count', mode='force_feedback'
    ),
}
#: Topic (relative name) -> message type of every output any device has (the node of one
#: device publishes :func:`output_types` of its topology), for subscriptions and bag checks.
OUTPUT_TYPES: Final = {topic: output.msgtype for topic, output in OUTPUTS.items()}
#: The outputs only some devices have (``capacitance_opposite``: differential only;
#: ``pulse_count``: force feedback only).
OPTIONAL_OUTPUTS: Final = frozenset(
    topic
    for topic, output in OUTPUTS.items()
    if output.topology is not None or output.mode is not None
)


def output_types(sense_topology: str, *, readout_mode: str) -> dict[str, str]:
    """Topic (relative name) -> message type of the outputs a device of ``sense_topology``
    and ``readout_mode`` publishes, in publication order (:data:`OUTPUTS`)."""
    return {
        topic: output.msgtype
        for topic, output in OUTPUTS.items()
        if output.exists_for(sense_topology, readout_mode)
    }


#: The input topics (relative names). ``imu_truth`` is a simulator's ideal Imu: its
#: ``linear_acceleration`` is the specific force of the sensor frame, the same quantity as
#: ``accel_cmd``'s ``accel.linear``, and feeds the same input (the two interleave by stamp).
COMMAND_TYPES: Final = {
    'accel_cmd': 'geometry_msgs/msg/AccelStamped',
    'force_cmd': 'geometry_msgs/msg/WrenchStamped',
    'imu_truth': 'sensor_msgs/msg/Imu',
}
#: The die temperature input (relative name) and its type: degrees Celsius, which set
#: ``temperature_k`` (the node takes it on arrival; replay from its bag time).
TEMPERATURE_TOPIC: Final = 'temperature'
TEMPERATURE_TYPE: Final = 'sensor_msgs/msg/Temperature'
COMMAND_KINDS: Final[dict[str, CommandKind]] = {
    'accel_cmd': 'accel',
    'force_cmd': 'force',
    'imu_truth': 'accel',
}
#: The input topics whose values are an acceleration in the input frame (rotated by
#: ``mount_rpy_rad``); ``force_cmd`` acts on the proof masses, in the sensor axes.
ACCELERATION_TOPICS: Final = ('accel_cmd', 'imu_truth')
#: Doubles of a ``sensor_msgs/Imu`` after its Header: orientation (4) and its covariance (9),
#: angular velocity (3) and its covariance (9), linear acceleration (3) and its covariance (9).
IMU_DOUBLES: Final = 37
#: Where linear_acceleration starts among them.
IMU_ACCELERATION: Final = 25
DIAGNOSTICS_TOPIC: Final = '/diagnostics'
#: Every topic of the node by its relative name (what ``-r FROM:=TO`` may rename): outputs,
#: then inputs.
NODE_TOPICS: Final = (*OUTPUT_TYPES, *COMMAND_TYPES, TEMPERATURE_TOPIC)
#: The last instant a ROS header stamp holds (``builtin_interfaces/Time.sec`` is an int32):
#: 2038-01-19T03:14:07.999999999Z [int ns]; stamps start at 0 (the epoch).
MAX_STAMP_NS: Final = (2**31 - 1) * NS_PER_S + NS_PER_S - 1


@dataclass(frozen=True)
class Command:
    """A command read from a message: stamp [int ns], header frame, values per axis."""

    kind: CommandKind
    stamp_ns: int
    frame_id: str
    values: tuple[float, float, float]


def stamp_to_ns(stamp: Any) -> int:
    """``builtin_interfaces/Time`` to integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


class MessageFactory:
    """Builds messages from core values with one library's message classes.

    Parameters
    ----------
    resolve
        Message type name (``geometry_msgs/msg/Vector3Stamped``) to its class.
    """

    def __init__(self, resolve: Callable[[str], Any]) -> None:
        self._resolve = resolve
        self._cache: dict[str, Any] = {}

    @classmethod
    def for_rclpy(cls) -> MessageFactory:
        """rclpy's generated classes (``geometry_msgs.msg.Vector3Stamped``)."""

        def resolve(name: str) -> Any:
            package, _, kind = name.split('/')
            return getattr(importlib.import_module(f'{package}.msg'), kind)

        return cls(resolve)

    @classmethod
    def for_typestore(cls, typestore: Any) -> MessageFactory:
        """A rosbags typestore's classes."""
        return cls(lambda name: typestore.types[name])

    def type(self, name: str) -> Any:
        """The class of message type ``name``."""
        found = self._cache.get(name)
        if found is None:
            found = self._cache[name] = self._resolve(name)
        return found

    def time(self, stamp_ns: int) -> Any:
        """``builtin_interfaces/Time`` for a non-negative stamp [int ns]."""
        sec, nanosec = divmod(stamp_ns, NS_PER_S)
        return self.type('builtin_interfaces/msg/Time')(sec=sec, nanosec=nanosec)

    def header(self, stamp_ns: int, frame_id: str) -> Any:
        """``std_msgs/Header``."""
        return self.type('std_msgs/msg/Header')(stamp=self.time(stamp_ns), frame_id=frame_id)

    def vector3(self, values: Sequence[float]) -> Any:
        """``geometry_msgs/Vector3`` from (x, y, z)."""
        x, y, z = (float(value) for value in values)
        return self.type('geometry_msgs/msg/Vector3')(x=x, y=y, z=z)

    def vector3_stamped(self, stamp_ns: int, frame_id: str, values: Sequence[float]) -> Any:
        """``geometry_msgs/Vector3Stamped``."""
        return self.type('geometry_msgs/msg/Vector3Stamped')(
            header=self.header(stamp_ns, frame_id), vector=self.vector3(values)
        )

    def imu(
        self,
        stamp_ns: int,
        frame_id: str,
        acceleration_mps2: Sequence[float],
        covariance: Sequence[float] = (0.0,) * 9,
    ) -> Any:
        """``sensor_msgs/Imu`` carrying only linear acceleration (REP 145)."""
        return self.type('sensor_msgs/msg/Imu')(
            header=self.header(stamp_ns, frame_id),
            orientation=self.type('geometry_msgs/msg/Quaternion')(x=0.0, y=0.0, z=0.0, w=1.0),
            orientation_covariance=np.array(_NOT_PROVIDED),
            angular_velocity=self.vector3((0.0, 0.0, 0.0)),
            angular_velocity_covariance=np.array(_NOT_PROVIDED),
            linear_acceleration=self.vector3(acceleration_mps2),
            linear_acceleration_covariance=np.asarray(covariance, dtype=np.float64),
        )

    def command(self, topic: str, stamp_ns: int, frame_id: str, values: Sequence[float]) -> Any:
        """An ``accel_cmd`` (AccelStamped), ``force_cmd`` (WrenchStamped) or ``imu_truth``
        (an ideal Imu: :meth:`imu` with a zero covariance) message."""
        if topic == 'imu_truth':
            return self.imu(stamp_ns, frame_id, values)
        zero = self.vector3((0.0, 0.0, 0.0))
        header = self.header(stamp_ns, frame_id)
        if topic == 'accel_cmd':
            accel = self.type('geometry_msgs/msg/Accel')(linear=self.vector3(values), angular=zero)
            return self.type(COMMAND_TYPES[topic])(header=header, accel=accel)
        wrench = self.type('geometry_msgs/msg/Wrench')(force=self.vector3(values), torque=zero)
        return self.type(COMMAND_TYPES[topic])(header=header, wrench=wrench)


def read_command(topic: str, message: Any) -> Command:
    """The command in an ``accel_cmd``, ``force_cmd`` or ``imu_truth`` message.

    Of an ``imu_truth`` Imu only ``linear_acceleration`` is read (orientation and angular
    velocity are not inputs of an accelerometer).

    Raises
    ------
    CommandError
        A non-finite value, or an Imu whose ``linear_acceleration_covariance[0]`` is -1 (REP
        145: no linear acceleration in it): the message is refused whole.
    """
    if topic == 'imu_truth':
        vector = message.linear_acceleration
        flag = float(message.linear_acceleration_covariance[0])
        if flag == -1.0:
            raise CommandError(
                'imu_truth: linear_acceleration_covariance[0] = -1: the Imu carries no '
                'linear acceleration (REP 145)'
            )
    else:
        vector = message.accel.linear if topic == 'accel_cmd' else message.wrench.force
    values = (float(vector.x), float(vector.y), float(vector.z))
    if not all(math.isfinite(value) for value in values):
        raise CommandError(f'{topic}: non-finite value in {values}')
    header = message.header
    return Command(COMMAND_KINDS[topic], stamp_to_ns(header.stamp), str(header.frame_id), values)


def diagnostic_array(
    factory: MessageFactory,
    stamp_ns: int,
    statuses: Sequence[Status],
    *,
    node: str,
) -> Any:
    """``diagnostic_msgs/DiagnosticArray`` of :class:`~mems_accel.sensor.health.Status` values.

    As diagnostic_updater names them, each status is ``'<node>: <name>'`` with ``node`` the
    node's fully qualified name (``/imu1/mems_accel: model``), which is also the hardware_id:
    two nodes in different namespaces stay apart on ``/diagnostics``.
    """
    status_type = factory.type('diagnostic_msgs/msg/DiagnosticStatus')
    key_value = factory.type('diagnostic_msgs/msg/KeyValue')
    status = [
        status_type(
            level=bytes([entry.level]),
            name=f'{node}: {entry.name}',
            message=entry.message,
            hardware_id=node,
            values=[key_value(key=key, value=value) for key, value in entry.values],
        )
        for entry in statuses
    ]
    return factory.type('diagnostic_msgs/msg/DiagnosticArray')(
        header=factory.header(stamp_ns, ''), status=status
    )


#: The counters of a node report (``CUSTOM_NODE_REPORT``) and the status each is read from.
REPORT_COUNTERS: Final = {
    'input': ('applied', 'late', 'future', 'rejected', 'dropped', 'wrong_frame'),
    'model': ('contacts', 'pull_ins', 'clipped_samples'),
    'timing': ('late_samples', 'skipped_samples', 'clock_resets'),
}


def node_counters(array: Any, node: str) -> dict[str, int] | None:
    """The counters (:data:`REPORT_COUNTERS`) that ``node`` reports in one
    ``diagnostic_msgs/DiagnosticArray`` (:func:`diagnostic_array`), or None when the array
    holds none of its statuses, or not all of them (another node's, or an older release's).
    """
    wanted = {f'{node}: {name}': name for name in REPORT_COUNTERS}
    counters: dict[str, int] = {}
    for status in array.status:
        name = wanted.get(status.name)
        if name is None or status.hardware_id != node:
            continue
        values = {entry.key: entry.value for entry in status.values}
        for key in REPORT_COUNTERS[name]:
            text = values.get(key)
            if text is None or not text.isdigit():
                return None
            counters[key] = int(text)
    if len(counters) != sum(len(keys) for keys in REPORT_COUNTERS.values()):
        return None
    return counters


# -- CDR in bulk ------------------------------------------------------------------------------
# Every message mems_accel writes is a Header followed by float64 only, so for one frame_id
# all messages of a type have one layout: they are built for many samples at once as a numpy
# record array and sliced. Tests hold the bytes equal to rosbags' own serializer.

_CDR_LE: Final = b'\x00\x01\x00\x00'  # encapsulation: CDR, little endian
_PACK_3D: Final = struct.Struct('<3d').pack
#: The encapsulation and the header stamp (sec, nanosec): the first 12 bytes of a message.
_PACK_START: Final = struct.Struct('<4siI').pack


def _data_offset(frame_id: str) -> int:
    """Byte offset of the first float64 after a Header with this frame_id (8-aligned)."""
    return _offset_after_header(len(frame_id.encode()) + 1)


def _offset_after_header(text_bytes: int) -> int:
    """Byte offset of the first float64 after a Header whose frame_id takes ``text_bytes``
    (its CDR length field: the text and its NUL), 8-aligned."""
    start = 12 + text_bytes  # payload: sec, nanosec, length, text and NUL
    return 4 + (start + 7) // 8 * 8


def _cdr_layout(frame_id: str, doubles: int) -> np.dtype[Any]:
    name = frame_id.encode() + b'\x00'
    data = _data_offset(frame_id)
    return np.dtype(
        {
            'names': ['encapsulation', 'sec', 'nanosec', 'length', 'frame', 'data'],
            'formats': ['V4', '<i4', '<u4', '<u4', f'S{len(name)}', ('<f8', (doubles,))],
            'offsets': [0, 4, 8, 12, 16, data],
            'itemsize': data + 8 * doubles,
        }
    )


def encode_stamped(
    stamps_ns: np.ndarray,
    frame_id: str,
    doubles: np.ndarray,
) -> tuple[bytes, int]:
    """CDR of N messages ``Header + doubles[i]``: the bytes and the size of one message."""
    layout = _cdr_layout(frame_id, doubles.shape[1])
    records = np.zeros(stamps_ns.size, dtype=layout)
    sec, nanosec = np.divmod(stamps_ns.astype(np.int64), NS_PER_S)
    records['encapsulation'] = np.void(_CDR_LE)
    records['sec'] = sec
    records['nanosec'] = nanosec
    records['length'] = len(frame_id.encode()) + 1
    records['frame'] = frame_id.encode()
    records['data'] = doubles
    return records.tobytes(), layout.itemsize


def command_payloads(
    stamps_ns: np.ndarray, frame_id: str, values: np.ndarray
) -> tuple[bytes, int]:
    """CDR of N AccelStamped or WrenchStamped commands (same layout: 6 doubles)."""
    doubles = np.zeros((stamps_ns.size, 6))
    doubles[:, :3] = values
    return encode_stamped(stamps_ns, frame_id, doubles)


def input_payloads(
    topic: str, stamps_ns: np.ndarray, frame_id: str, values: np.ndarray
) -> tuple[bytes, int]:
    """CDR of N input messages of ``topic`` (:data:`COMMAND_TYPES`) with ``values`` (N, 3).

    ``imu_truth``: an ideal Imu, ``linear_acceleration`` = the values with a zero (known
    exactly) covariance; identity orientation and zero angular velocity, both marked not
    provided (covariance[0] = -1, REP 145).
    """
    if topic != 'imu_truth':
        return command_payloads(stamps_ns, frame_id, values)
    doubles = np.zeros((stamps_ns.size, IMU_DOUBLES))
    # orientation (identity), its covariance, angular velocity (zero), its covariance
    doubles[:, :16] = (0.0, 0.0, 0.0, 1.0, *_NOT_PROVIDED, 0.0, 0.0, 0.0)
    doubles[:, 16:IMU_ACCELERATION] = _NOT_PROVIDED
    doubles[:, IMU_ACCELERATION : IMU_ACCELERATION + 3] = values
    return encode_stamped(stamps_ns, frame_id, doubles)


#: The Vector3 fields read in bulk (:func:`vectors_from_cdr`): (message type, field) -> (the
#: field's first double among those after the Header, doubles in the message).
_BULK_VECTORS: Final = {
    ('geometry_msgs/msg/Vector3Stamped', 'vector'): (0, 3),
    ('sensor_msgs/msg/Imu', 'linear_acceleration'): (IMU_ACCELERATION, IMU_DOUBLES),
}


def vectors_from_cdr(
    payloads: Sequence[bytes | memoryview], msgtype: str, field: str
) -> np.ndarray | None:
    """The Vector3 ``field`` (x, y, z) of N CDR messages of ``msgtype`` at once, (N, 3).

    For messages of one layout (:func:`encode_stamped`'s: little-endian CDR, one frame_id
    length, a Header then float64 only), whoever wrote them: the doubles are read where the
    layout puts them, bit for bit what a deserializer gives. None when the messages do not
    share that layout (another length, a big-endian message, a type or field not in
    ``_BULK_VECTORS``): the caller then deserializes them one by one.
    """
    where = _BULK_VECTORS.get((msgtype, field))
    if where is None or not payloads:
        return None
    first, doubles = where
    size = len(payloads[0])
    if size < 16 or any(len(payload) != size for payload in payloads):
        return None
    rows = np.frombuffer(b''.join(payloads), dtype=np.uint8).reshape(len(payloads), size)
    if np.any(rows[:, 0] != 0) or np.any(rows[:, 1] != 1):  # CDR, little endian
        return None
    lengths = rows[:, 12:16].copy().view('<u4')[:, 0]
    if np.any(lengths != lengths[0]) or lengths[0] == 0:
        return None
    data = _offset_after_header(int(lengths[0]))
    if size != data + 8 * doubles:
        return None
    start = data + 8 * first
    vectors: np.ndarray = rows[:, start : start + 24].copy().view('<f8').astype(np.float64)
    return vectors


def split_payloads(blob: bytes | memoryview, size: int) -> list[memoryview]:
    """The messages of :func:`encode_stamped` as zero-copy slices."""
    view = memoryview(blob)
    return [view[start : start + size] for start in range(0, len(blob), size)]


def header_stamp_ns(data: bytes | memoryview) -> int:
    """The header stamp of a serialized message that starts with a std_msgs/Header."""
    sec = int.from_bytes(bytes(data[4:8]), 'little', signed=True)
    nanosec = int.from_bytes(bytes(data[8:12]), 'little')
    return sec * NS_PER_S + nanosec


def with_header_stamp(data: bytes, stamp_ns: int) -> bytes:
    """A serialized message that starts with a std_msgs/Header (little-endian CDR), with its
    header stamp set to ``stamp_ns`` [int ns, 0 to MAX_STAMP_NS]; the rest byte for byte."""
    sec, nanosec = divmod(stamp_ns, NS_PER_S)
    return b''.join(
        (
            data[:4],
            sec.to_bytes(4, 'little', signed=True),
            nanosec.to_bytes(4, 'little'),
            data[12:],
        )
    )


class OutputEncoder:
    """CDR of the output topics (:data:`OUTPUTS`) of one device, frame_id and covariance.

    One sample at a time with ``struct`` (:meth:`encode`: the live node's hot path, bytes
    published without building message objects) or many at once as a numpy record array
    (:meth:`encode_many`: replay). Both lay out the same :data:`OUTPUTS` entries, so their
    bytes are equal by construction; tests hold them equal to each other and to rosbags' own
    serializer.

    Parameters
    ----------
    frame_id
        The header's frame.
    covariance
        ``linear_acceleration_covariance`` of the IMU message (row-major 3x3) [(m/s^2)^2].
    sense_topology, readout_mode
        The device's: the topics are :func:`output_types` of them (``differential`` adds
        ``capacitance_opposite``, from the samples' and readings' ``opposite_capacitance_f``;
        ``force_feedback`` adds ``pulse_count``).
    """

    def __init__(
        self,
        frame_id: str,
        covariance: Sequence[float] = (0.0,) * 9,
        *,
        sense_topology: SenseTopology,
        readout_mode: ReadoutMode,
    ) -> None:
        self.frame_id = frame_id
        self.sense_topology = sense_topology
        cov = tuple(float(value) for value in covariance)
        name = frame_id.encode() + b'\x00'
        padding = _data_offset(frame_id) - 16 - len(name)
        self._frame = struct.pack('<I', len(name)) + name + b'\x00' * padding
        #: topic -> (field, constants before it, constants after it)
        self._layout = {
            topic: (output.field, output.before, cov if output.covariance else ())
            for topic, output in OUTPUTS.items()
            if output.exists_for(sense_topology, readout_mode)
        }
        self._packed = [
            (topic, field, _pack(before), _pack(after))
            for topic, (field, before, after) in self._layout.items()
        ]
        #: The topics in publication order (:meth:`encode_row`'s order).
        self.topics = tuple(self._layout)
        #: Per topic: (field, the bytes from the frame_id to the values, those after them).
        self._rows = [
            (field, self._frame + before, after) for _topic, field, before, after in self._packed
        ]
        #: topic -> (one message with zero stamp and values, byte offset of the values): the
        #: constant bytes every message of a block shares, for :meth:`encode_many`.
        self._templates = {
            topic: (
                np.frombuffer(
                    _CDR_LE + bytes(8) + self._frame + before + bytes(24) + after, np.uint8
                ),
                12 + len(self._frame) + len(before),
            )
            for topic, _field, before, after in self._packed
        }

    def encode(self, sample: Sample) -> dict[str, bytes]:
        """topic -> CDR bytes of one sample."""
        sec, nanosec = divmod(sample.stamp_ns, NS_PER_S)
        header = _CDR_LE + struct.pack('<iI', sec, nanosec) + self._frame
        payloads = {}
        for topic, field, before, after in self._packed:
            payloads[topic] = header + before + _PACK_3D(*getattr(sample, field)) + after
        return payloads

    def encode_row(self, sample: Sample) -> list[bytes]:
        """The CDR bytes of one sample per topic, in :attr:`topics` order: :meth:`encode`'s
        bytes (the node's hot path: the constant bytes of every topic are joined once, at
        construction, so a message is the stamp, those bytes, the three values and the
        covariance)."""
        sec, nanosec = divmod(sample.stamp_ns, NS_PER_S)
        start = _PACK_START(_CDR_LE, sec, nanosec)
        return [
            start + head + _PACK_3D(*getattr(sample, field)) + after
            for field, head, after in self._rows
        ]

    def encode_many(
        self, stamps_ns: np.ndarray, readings: Readings
    ) -> dict[str, tuple[memoryview, int]]:
        """CDR of N samples, row i of ``readings`` at ``stamps_ns[i]`` [int ns].

        Whole blocks at once, no loop over messages: each topic's N messages are one
        ``uint8`` array of N rows, filled with the topic's constant bytes (encapsulation,
        frame_id, constants, covariance) and then, as column views, with the stamps' sec and
        nanosec and the three values.

        Returns topic -> (the N messages' bytes, the size of one); :func:`split_payloads`
        cuts them apart. The bytes are a read-only view of the array, not a ``bytes`` copy:
        the copy (into fresh pages of a new object) cost 80 % of the encoding
        (docs/benchmarks.md, Replay).
        """
        sec, nanosec = np.divmod(np.asarray(stamps_ns, dtype=np.int64), NS_PER_S)
        payloads = {}
        for topic, (field, _before, _after) in self._layout.items():
            template, values_at = self._templates[topic]
            rows = np.empty((sec.size, template.size), dtype=np.uint8)
            rows[:] = template
            rows[:, 4:8].view('<i4')[:, 0] = sec
            rows[:, 8:12].view('<u4')[:, 0] = nanosec
            rows[:, values_at : values_at + 24].view('<f8')[:] = getattr(readings, field)
            rows.flags.writeable = False
            payloads[topic] = (rows.reshape(-1).data, template.size)
        return payloads


def _pack(values: Sequence[float]) -> bytes:
    return struct.pack(f'<{len(values)}d', *values)
