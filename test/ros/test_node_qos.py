"""The node's QoS: reliable inputs by default, and the standard ``qos_overrides`` parameters
(rclpy's QoSOverridingOptions) that let a best-effort publisher (SensorDataQoS) drive it."""

from __future__ import annotations

from typing import Any

import pytest
from geometry_msgs.msg import AccelStamped, Vector3Stamped
from rcl_interfaces.srv import GetParameters
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import QoSPolicyKind, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from ros_support import Graph, NodeProcess, graph, new_domain
from sensor_msgs.msg import Temperature

from mems_accel import Sensor

X = Sensor().axes['x']
K, M = X.stiffness_n_per_m, X.proof_mass_kg
INPUTS = ('/accel_cmd', '/force_cmd', '/imu_truth', '/temperature')
BEST_EFFORT_INPUTS = [
    arg
    for topic in INPUTS
    for arg in ('-p', f'qos_overrides.{topic}.subscription.reliability:=best_effort')
]


def _offered_qos(probe: Graph, topic: str, node: NodeProcess, *, side: str) -> QoSProfile:
    """The QoS of the node's one ``side`` ('subscription' or 'publisher') of ``topic``,
    once discovered: discovery reports endpoints one by one, so each is waited for."""
    lookup = {
        'subscription': probe.node.get_subscriptions_info_by_topic,
        'publisher': probe.node.get_publishers_info_by_topic,
    }[side]
    found: list[Any] = []

    def seen() -> bool:
        assert node.process.poll() is None, node.stop()
        found[:] = lookup(topic)
        return len(found) == 1

    assert probe.spin_until(seen, timeout=60.0), f'no {side} of {topic}'
    profile: QoSProfile = found[0].qos_profile
    return profile


def test_inputs_are_reliable_by_default_so_a_best_effort_writer_does_not_match() -> None:
    domain = new_domain()
    node = NodeProcess(domain)
    try:
        with graph(domain) as probe:
            for topic in INPUTS:
                offered = _offered_qos(probe, topic, node, side='subscription')
                assert offered.reliability == ReliabilityPolicy.RELIABLE, topic
            # a SensorDataQoS writer meets the reliable reader: DDS reports the two
            # incompatible on reliability, and they never match
            incompatible: list[Any] = []
            events = PublisherEventCallbacks(incompatible_qos=incompatible.append)
            sensor_data = probe.node.create_publisher(
                AccelStamped, 'accel_cmd', qos_profile_sensor_data, event_callbacks=events
            )
            assert probe.spin_until(lambda: bool(incompatible), timeout=60.0)
            assert incompatible[0].last_policy_kind == QoSPolicyKind.RELIABILITY
            assert sensor_data.get_subscription_count() == 0
            # what play publishes with (reliable) matches, and its writes are acknowledged
            reliable = probe.node.create_publisher(
                AccelStamped,
                'accel_cmd',
                QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE),
            )
            assert probe.spin_until(lambda: reliable.get_subscription_count() == 1, timeout=60.0)
            reliable.publish(AccelStamped())
            assert reliable.wait_for_all_acked(Duration(seconds=60))
    finally:
        code, _, err = node.stop()
    assert code == 0, err


def test_qos_overrides_make_the_inputs_best_effort_and_a_sensor_data_writer_drives_them() -> None:
    domain = new_domain()
    node = NodeProcess(
        domain,
        [
            *BEST_EFFORT_INPUTS,
            '-p',
            'qos_overrides./imu/data_raw.publisher.reliability:=best_effort',
            '-p',
            'damping_n_s_per_m:=1e-6',
            '-p',
            'max_command_latency_s:=0.5',
        ],
    )
    try:
        with graph(domain) as probe:
            for topic in INPUTS:
                offered = _offered_qos(probe, topic, node, side='subscription')
                assert offered.reliability == ReliabilityPolicy.BEST_EFFORT, topic
            imu = _offered_qos(probe, '/imu/data_raw', node, side='publisher')
            assert imu.reliability == ReliabilityPolicy.BEST_EFFORT
            displacement = _offered_qos(probe, '/displacement', node, side='publisher')
            assert displacement.reliability == ReliabilityPolicy.RELIABLE

            samples: list[Vector3Stamped] = []
            probe.node.create_subscription(Vector3Stamped, 'displacement', samples.append, 1000)
            accel = probe.node.create_publisher(AccelStamped, 'accel_cmd', qos_profile_sensor_data)
            temperature = probe.node.create_publisher(
                Temperature, 'temperature', qos_profile_sensor_data
            )
            assert probe.spin_until(
                lambda: (
                    accel.get_subscription_count() == 1
                    and temperature.get_subscription_count() == 1
                    and len(samples) > 0
                ),
                timeout=60.0,
            )
            # A best-effort write may be lost (not on this host's loopback, in practice): the
            # command is sent again, the same value, until the mass has moved. Held (zoh),
            # repeats of one value change nothing after the first.
            a = 1.0
            message = AccelStamped()
            message.accel.linear.x = a

            def moved() -> bool:
                message.header.stamp = probe.node.get_clock().now().to_msg()
                accel.publish(message)
                return bool(samples) and samples[-1].vector.x > 0.0

            assert probe.spin_until(moved, timeout=60.0)
            first = len(samples)
            # settled: b = 1e-6 N s/m gives tau = 2 m / b = 42 us; 200 samples later
            # (0.2 s at 1 kHz) the mass sits at the DC gain m a / k
            assert probe.spin_until(lambda: len(samples) > first + 200, timeout=60.0)
            assert samples[-1].vector.x == pytest.approx(M * a / K, rel=1e-9)
            assert samples[-1].vector.y == 0.0 == samples[-1].vector.z

            reading = Temperature(temperature=50.0)
            client = probe.node.create_client(GetParameters, '/mems_accel/get_parameters')
            assert client.wait_for_service(timeout_sec=60.0)

            def heated() -> bool:
                temperature.publish(reading)
                request = GetParameters.Request(names=['temperature_k'])
                (value,) = probe.call(client, request, timeout=60.0).values
                return bool(parameter_value_to_python(value) == 50.0 + 273.15)

            assert probe.spin_until(heated, timeout=60.0)
    finally:
        code, _, err = node.stop()
    assert code == 0, err


def test_a_qos_override_of_no_entity_of_the_node_is_warned_and_the_node_runs() -> None:
    domain = new_domain()
    typo = 'qos_overrides./accel_cmnd.subscription.reliability'
    node = NodeProcess(domain, ['-p', f'{typo}:=best_effort'])
    try:
        with graph(domain) as probe:
            offered = _offered_qos(probe, '/accel_cmd', node, side='subscription')
            assert offered.reliability == ReliabilityPolicy.RELIABLE
    finally:
        code, _, err = node.stop()
    assert code == 0, err
    (line,) = [line for line in err.splitlines() if typo in line]
    assert line.endswith(
        f'{typo}: matches no topic and policy of this node '
        '(did you mean qos_overrides./accel_cmd.subscription.reliability?): not used'
    ), line


def test_an_override_names_the_topic_as_resolved_in_a_namespace_and_after_a_remap() -> None:
    domain = new_domain()
    node = NodeProcess(
        domain,
        [
            '-r',
            '__ns:=/imu1',
            '-r',
            'imu_truth:=/sim/imu',
            '-p',
            'qos_overrides./imu1/accel_cmd.subscription.reliability:=best_effort',
            '-p',
            'qos_overrides./sim/imu.subscription.reliability:=best_effort',
        ],
    )
    try:
        with graph(domain) as probe:
            for topic in ('/imu1/accel_cmd', '/sim/imu'):
                offered = _offered_qos(probe, topic, node, side='subscription')
                assert offered.reliability == ReliabilityPolicy.BEST_EFFORT, topic
            offered = _offered_qos(probe, '/imu1/force_cmd', node, side='subscription')
            assert offered.reliability == ReliabilityPolicy.RELIABLE
    finally:
        code, _, err = node.stop()
    assert code == 0, err
    assert 'matches no topic' not in err, err
