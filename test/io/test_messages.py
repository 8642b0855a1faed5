"""The message conversion: bulk and per-sample CDR equal rosbags' own serializer."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pytest

from mems_accel import Sensor
from mems_accel.config.params import ReadoutMode, SenseTopology
from mems_accel.io.bags import TYPESTORE, deserialize, serialize
from mems_accel.io.messages import (
    COMMAND_TYPES,
    OPTIONAL_OUTPUTS,
    OUTPUT_TYPES,
    MessageFactory,
    OutputEncoder,
    header_stamp_ns,
    input_payloads,
    output_types,
    read_command,
    split_payloads,
)
from mems_accel.readout.chain import Readings, Readout
from mems_accel.sensor.live import LiveSensor, Sample

FACTORY = MessageFactory.for_typestore(TYPESTORE)


def reference_outputs(
    sample: Sample, frame: str, covariance: tuple[float, ...] = (0.0,) * 9
) -> dict[str, Any]:
    """The output messages of one sample built as message objects (rosbags' classes)."""
    stamp = sample.stamp_ns
    messages = {
        'displacement': FACTORY.vector3_stamped(stamp, frame, sample.displacement_m),
        'capacitance': FACTORY.vector3_stamped(stamp, frame, sample.capacitance_f),
        'imu/data_raw': FACTORY.imu(stamp, frame, sample.acceleration_mps2, covariance),
        'delta_velocity': FACTORY.vector3_stamped(stamp, frame, sample.delta_velocity_m_per_s),
    }
    if sample.opposite_capacitance_f is not None:  # a differential device's second plate
        messages['capacitance_opposite'] = FACTORY.vector3_stamped(
            stamp, frame, sample.opposite_capacitance_f
        )
    if sample.pulse_count is not None:  # force feedback's pulses
        messages['pulse_count'] = FACTORY.vector3_stamped(stamp, frame, sample.pulse_count)
    return messages


def test_the_second_plate_is_an_output_of_differential_devices_only() -> None:
    # One table: capacitance_opposite exists for sense_topology differential, after plate 1;
    # pulse_count for readout_mode force_feedback, last.
    assert {'capacitance_opposite', 'pulse_count'} == OPTIONAL_OUTPUTS
    assert list(output_types('single', readout_mode='open_loop')) == [
        'displacement',
        'capacitance',
        'imu/data_raw',
        'delta_velocity',
    ]
    assert list(output_types('differential', readout_mode='open_loop')) == [
        'displacement',
        'capacitance',
        'capacitance_opposite',
        'imu/data_raw',
        'delta_velocity',
    ]
    assert output_types('differential', readout_mode='force_feedback') == OUTPUT_TYPES
    assert list(OUTPUT_TYPES)[-1] == 'pulse_count'
    assert OUTPUT_TYPES['delta_velocity'] == 'geometry_msgs/msg/Vector3Stamped'
    assert OUTPUT_TYPES['capacitance_opposite'] == 'geometry_msgs/msg/Vector3Stamped'
    encoder = OutputEncoder('f', sense_topology='single', readout_mode='open_loop')
    assert list(encoder.encode_many(np.zeros(1, np.int64), _readings(1))) == list(
        output_types('single', readout_mode='open_loop')
    )


def _readings(n: int, *, plates: int = 1) -> Readings:
    rng = np.random.default_rng(n)
    x, c, a, c2, dv = (rng.normal(size=(n, 3)) for _ in range(5))
    return Readings(x, c, a, c2 if plates == 2 else None, delta_velocity_m_per_s=dv)


@dataclass(frozen=True)
class Case:
    """Samples (the node's path, ``encode``) and the same as one block (replay's path,
    ``encode_many``), with the encoder's frame and covariance."""

    frame: str
    topology: SenseTopology
    covariance: tuple[float, ...]
    samples: list[Sample]
    block: Readings
    mode: ReadoutMode = 'open_loop'

    @property
    def stamps(self) -> np.ndarray:
        return np.array([sample.stamp_ns for sample in self.samples], dtype=np.int64)

    def encoder(self) -> OutputEncoder:
        return OutputEncoder(
            self.frame, self.covariance, sense_topology=self.topology, readout_mode=self.mode
        )


def synthetic_case(frame: str, topology: SenseTopology, mode: ReadoutMode = 'open_loop') -> Case:
    """Random readings at stamps of every size (one of 19 digits, one of 1); force feedback
    with whole pulse counts."""
    rng = np.random.default_rng(1)
    stamps = [1_700_000_000_123_456_789, 5, 2_000_000_000]
    x, c, a, c2, dv = (rng.normal(size=(3, 3)) for _ in range(5))
    pulses = np.rint(100.0 * rng.normal(size=(3, 3))) if mode == 'force_feedback' else None
    two = topology == 'differential'
    samples = [
        Sample(
            stamp,
            tuple(x[i]),
            (0.0, 0.0, 0.0),
            tuple(c[i]),
            tuple(a[i]),
            (0, 0, 0),
            opposite_capacitance_f=tuple(c2[i]) if two else None,
            delta_velocity_m_per_s=tuple(dv[i]),
            pulse_count=None if pulses is None else tuple(pulses[i]),
        )
        for i, stamp in enumerate(stamps)
    ]
    block = Readings(x, c, a, c2 if two else None, delta_velocity_m_per_s=dv, pulse_count=pulses)
    return Case(frame, topology, (0.0,) * 9, samples, block, mode)


def live_samples(
    topology: SenseTopology, command: list[float]
) -> tuple[dict[str, Any], list[Sample]]:
    """40 samples of the live model, 0.1 ms apart, after one acceleration command."""
    axes = Sensor.from_values({'sense_topology': topology}).axes
    live = LiveSensor(axes, start_ns=1_700_000_000_000_000_000)
    live.command('accel', live.last_sample_ns, command, now_ns=live.last_sample_ns)
    return axes, [live.sample(live.last_sample_ns + 100_000) for _ in range(40)]


def live_case(topology: SenseTopology) -> Case:
    """The live model's samples; single-sided with a covariance and the block built from the
    samples' fields, differential with the block evaluated by ``Readout.block`` (plate 2 in
    numpy there, on plain floats in the live model)."""
    if topology == 'single':
        _, samples = live_samples('single', [3.0, -2.0, 9.81])
        covariance = tuple(np.random.default_rng(2).normal(size=9).tolist())
        block = Readings(
            *(
                np.array([getattr(sample, field) for sample in samples])
                for field in ('displacement_m', 'capacitance_f', 'acceleration_mps2')
            ),
            delta_velocity_m_per_s=np.array([sample.delta_velocity_m_per_s for sample in samples]),
        )
        return Case('imu_link', 'single', covariance, samples, block)
    axes, samples = live_samples('differential', [300.0, -200.0, 2.0])
    x = np.array([sample.displacement_m for sample in samples])
    stamps = np.array([sample.stamp_ns for sample in samples], dtype=np.int64)
    block = replace(  # the increments are the engine's, not the readout's
        Readout(axes, rate_hz=1e4).block(stamps, x),
        delta_velocity_m_per_s=np.array([sample.delta_velocity_m_per_s for sample in samples]),
    )
    return Case('imu_link', 'differential', (0.0,) * 9, samples, block)


FRAMES = ('imu_link', '', 'a', 'abcdefgh', 'seven77')
CASES = {
    **{
        f'synthetic-{topology}-{frame or "empty"}': (synthetic_case, frame, topology)
        for topology in ('single', 'differential')
        for frame in FRAMES
    },
    **{
        f'synthetic-force_feedback-{frame or "empty"}': (
            lambda frame, topology: synthetic_case(frame, topology, 'force_feedback'),
            frame,
            'differential',
        )
        for frame in FRAMES
    },
    'live-single': (live_case, None, 'single'),
    'live-differential': (live_case, None, 'differential'),
}


@pytest.mark.parametrize('name', list(CASES))
def test_sample_and_block_cdr_equal_the_reference_serializer(name: str) -> None:
    # The node publishes OutputEncoder.encode_row(sample) (encode's bytes in topic order),
    # replay writes encode_many over a block: for the same samples every topic's bytes equal
    # rosbags' serializer's of the message built as an object, covariance and the second plate
    # included.
    make_case, frame, topology = CASES[name]
    case = make_case(frame, topology) if frame is not None else make_case(topology)
    encoder = case.encoder()
    bulk = encoder.encode_many(case.stamps, case.block)
    assert list(bulk) == list(output_types(case.topology, readout_mode=case.mode))
    for blob, size in bulk.values():  # a view of the rows, not a copy: read-only, flat
        assert isinstance(blob, memoryview) and blob.readonly and blob.format == 'B'
        assert len(blob) == size * case.stamps.size
    for i, sample in enumerate(case.samples):
        single = encoder.encode(sample)
        assert list(single) == list(bulk) == list(encoder.topics)
        assert encoder.encode_row(sample) == list(single.values())
        references = reference_outputs(sample, case.frame, case.covariance)
        assert list(references) == sorted(bulk, key=list(references).index)
        for topic, message in references.items():
            reference = serialize(message, OUTPUT_TYPES[topic])
            assert bytes(split_payloads(*bulk[topic])[i]) == reference, topic
            assert single[topic] == reference, topic
            assert header_stamp_ns(reference) == sample.stamp_ns


@pytest.mark.parametrize('frame', FRAMES)
def test_command_payloads_equal_the_reference_serializer_and_read_back(frame: str) -> None:
    rng = np.random.default_rng(1)
    stamps = np.array([1_700_000_000_123_456_789, 5, 2_000_000_000], dtype=np.int64)
    x = rng.normal(size=(3, 3))
    for topic, kind in COMMAND_TYPES.items():
        blob, size = input_payloads(topic, stamps, frame, x)
        for i, stamp in enumerate(stamps.tolist()):
            reference = serialize(FACTORY.command(topic, stamp, frame, x[i]), kind)
            assert bytes(split_payloads(blob, size)[i]) == reference
            command = read_command(topic, deserialize(reference, kind))
            assert command.stamp_ns == stamp and command.values == tuple(x[i])


def test_imu_follows_rep_145() -> None:
    sample = Sample(10, (0.0,) * 3, (0.0,) * 3, (0.0,) * 3, (1.0, 2.0, 3.0), (0, 0, 0))
    imu = deserialize(
        OutputEncoder('imu_link', sense_topology='single', readout_mode='open_loop').encode(
            sample
        )['imu/data_raw'],
        'sensor_msgs/msg/Imu',
    )
    assert imu.orientation_covariance[0] == -1.0
    assert imu.angular_velocity_covariance[0] == -1.0
    assert (imu.linear_acceleration.x, imu.linear_acceleration.z) == (1.0, 3.0)


def test_the_live_imu_carries_the_covariance_and_the_command() -> None:
    case = live_case('single')
    single = case.encoder().encode(case.samples[-1])
    imu = deserialize(single['imu/data_raw'], OUTPUT_TYPES['imu/data_raw'])
    assert tuple(imu.linear_acceleration_covariance) == case.covariance
    assert imu.linear_acceleration.z == case.samples[-1].acceleration_mps2[2]
    assert case.samples[-1].acceleration_mps2[2] != 0.0  # the command reached the samples


def test_the_second_plate_is_eps0_a_over_d0_plus_x_of_the_published_x() -> None:
    # A differential device: the block's plate 2 is eps0 A / (d0 + x) of the live samples' x
    # (their bytes equal the samples': test_sample_and_block_cdr_equal_the_reference_serializer).
    from mems_accel.constants import EPSILON_0_F_PER_M

    axes = Sensor.from_values({'sense_topology': 'differential'}).axes
    case = live_case('differential')
    block = case.block
    x = np.array([sample.displacement_m for sample in case.samples])
    assert block.opposite_capacitance_f is not None
    for column, axis in enumerate('xyz'):
        model = axes[axis]
        expected = EPSILON_0_F_PER_M * model.electrode_area_m2 / (model.rest_gap_m + x[:, column])
        np.testing.assert_allclose(block.opposite_capacitance_f[:, column], expected, rtol=1e-15)
        # the two plates: 1/C1 + 1/C2 = 2 d0 / (eps0 A), (C1 - C2) / (C1 + C2) = x / d0
        c1, c2 = block.capacitance_f[:, column], block.opposite_capacitance_f[:, column]
        gap_area = 2.0 * model.rest_gap_m / (EPSILON_0_F_PER_M * model.electrode_area_m2)
        np.testing.assert_allclose(1.0 / c1 + 1.0 / c2, gap_area, rtol=1e-14)
        np.testing.assert_allclose((c1 - c2) / (c1 + c2), x[:, column] / model.rest_gap_m)
    assert np.all(np.abs(x).max(axis=0) > 1e-8)  # every axis moved: the plates differ
    assert np.all(np.abs(x) < 0.5 * axes['z'].stop_m)  # off the stops
    single = case.encoder().encode(case.samples[-1])
    plate2 = deserialize(single['capacitance_opposite'], OUTPUT_TYPES['capacitance_opposite'])
    assert plate2.header.frame_id == 'imu_link'
    assert header_stamp_ns(single['capacitance_opposite']) == case.samples[-1].stamp_ns
    assert plate2.vector.x == block.opposite_capacitance_f[-1, 0]


def test_a_single_sided_sample_has_no_second_plate() -> None:
    live = LiveSensor(Sensor().axes, start_ns=1_000)
    sample = live.sample(2_000)
    assert sample.opposite_capacitance_f is None
    assert 'capacitance_opposite' not in OutputEncoder(
        'f', sense_topology='single', readout_mode='open_loop'
    ).encode(sample)
    x = np.zeros((2, 3))
    assert (
        Readout(Sensor().axes, rate_hz=1e3).block(np.array([0, 1]), x).opposite_capacitance_f
        is None
    )
