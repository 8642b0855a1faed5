"""Parameter fuzz through set_parameters, in-process: every bad value is refused with a reason,
nothing changes, and no accepted sequence makes the node publish a non-finite number."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest
from geometry_msgs.msg import AccelStamped
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from ros_support import sensor_node

from mems_accel.config.params import PARAMETERS
from mems_accel.ros.node import SensorNode

NAN, INF = math.nan, math.inf


@pytest.fixture
def node() -> Iterator[SensorNode]:
    with sensor_node() as sensor:
        yield sensor


def values(node: SensorNode) -> dict[str, object]:
    return {name: node.get_parameter(name).value for name in PARAMETERS}


BAD = [
    [('damping_n_s_per_m', NAN)],
    [('damping_n_s_per_m', INF)],
    [('damping_n_s_per_m', -1.0)],
    [('damping_n_s_per_m', 'air')],  # wrong type
    [('damping_n_s_per_m', 1)],  # an integer for a double
    [('quality_factor', -INF)],
    [('quality_factor', 10.0), ('damping_n_s_per_m', 1e-6)],  # both: refused as a set
    [('output_rate_hz', 0.0)],
    [('output_rate_hz', 1e9)],
    [('output_rate_hz', NAN)],
    [('max_command_latency_s', -0.1)],
    [('sense_voltage_v', INF)],
    [('ambient_pressure_pa', -1.0)],
    [('damping_model', 'honey')],
    [('input_hold', 'cubic')],
    [('input_hold', 3)],
    [('beam_length_m', 2e-4)],  # read-only geometry
    [('youngs_modulus_pa', NAN)],
    [('z.damping_n_s_per_m', -0.5)],
    [('x.rest_gap_m', 0.0 - 1.0)],
]


@pytest.mark.parametrize('changes', BAD, ids=lambda c: ','.join(f'{n}={v!r}' for n, v in c))
def test_bad_values_are_refused_and_change_nothing(
    node: SensorNode, changes: list[tuple[str, object]]
) -> None:
    before = values(node)
    result = node.set_parameters_atomically([Parameter(n, value=v) for n, v in changes])
    assert not result.successful
    assert result.reason  # says why
    assert values(node) == before  # (the defaults are finite: == is exact here)


def test_no_accepted_sequence_publishes_a_non_finite_number(
    node: SensorNode, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Random runtime sets at extreme in-range values, with commands and samples between.

    On a clock of its own that moves 2 ms a step: on the wall clock a loaded machine made a
    step last seconds, so the next sample walked seconds of dense contacts (a bouncing mass
    at 1e6 m/s^2 costs more than real time), which made the step after it longer still.
    """
    now_ns = [node._now_ns()]
    monkeypatch.setattr(node, '_now_ns', lambda: now_ns[0])
    callback = node._command_callback('accel_cmd')
    rng = np.random.default_rng(3)
    extremes = {
        'damping_n_s_per_m': [0.0, 1e-9, 1e-6, 1e-2, 1.0],
        'quality_factor': [0.0, 1e-9, 1.0, 1e9],
        'sense_voltage_v': [0.0, 0.1, 0.3, 1000.0],
        'ambient_pressure_pa': [0.0, 1.0, 101325.0, 1e7],
        'damping_model': ['direct', 'squeeze_film'],
        'input_hold': ['zoh', 'foh'],
        'output_rate_hz': [1.0, 1000.0, 10000.0],
        'max_wake_rate_hz': [10.0, 250.0, 1000.0],
        'max_command_latency_s': [0.0, 0.005, 1.0],
    }
    node._on_tick()
    accepted = 0
    for step in range(60):
        name = str(rng.choice(list(extremes)))
        choices = extremes[name]
        value = choices[int(rng.integers(len(choices)))]
        changes = [Parameter(name, value=value)]
        if name == 'quality_factor' and value:
            changes.append(Parameter('damping_n_s_per_m', value=0.0))
        accepted += node.set_parameters_atomically(changes).successful
        message = AccelStamped()
        stamp = node._now_ns() - int(rng.integers(0, 5_000_000))
        message.header.stamp.sec, message.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        message.accel.linear.x = float(rng.normal(0.0, 1e3))
        message.accel.linear.z = float(rng.choice([0.0, 1e6, -1e6]))
        callback(serialize_message(message))
        now_ns[0] += 2_000_000
        node._on_tick()
        live = node.live
        assert live is not None
        sample = live.sample(max(live.last_sample_ns, node._now_ns()))
        for part in (sample.displacement_m, sample.acceleration_mps2):
            assert np.all(np.isfinite(part)), (step, name, value)
        assert live.counters.nonfinite_resets == 0
    assert accepted > 20  # the sequence really changed things
