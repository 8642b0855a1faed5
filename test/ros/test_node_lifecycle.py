"""The node as a managed (lifecycle) node, driven by an rclpy client of its lifecycle services."""

from __future__ import annotations

from typing import Any

import numpy as np
from geometry_msgs.msg import AccelStamped, Vector3Stamped
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from ros_support import Graph, NodeProcess, graph, new_domain

from mems_accel import Sensor
from mems_accel.analysis.closed_form import step_response_m

X = Sensor().axes['x']
K, M = X.stiffness_n_per_m, X.proof_mass_kg
MS = 1_000_000


def _ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


class Lifecycle:
    """The probe's clients of /mems_accel/get_state and /mems_accel/change_state."""

    def __init__(self, probe: Graph, node: NodeProcess) -> None:
        self.probe = probe
        self.get = probe.node.create_client(GetState, '/mems_accel/get_state')
        self.change = probe.node.create_client(ChangeState, '/mems_accel/change_state')
        for client in (self.get, self.change):
            assert probe.spin_until(
                lambda c=client: c.service_is_ready() or node.process.poll() is not None,
                timeout=120.0,
            )
            assert node.process.poll() is None, node.stop()

    def state(self) -> int:
        return int(self.probe.call(self.get, GetState.Request(), timeout=120.0).current_state.id)

    def go(self, transition: int) -> None:
        request = ChangeState.Request(transition=Transition(id=transition))
        # not asked again: a transition is not idempotent (ros_support's retry is for reads)
        future = self.change.call_async(request)
        assert self.probe.spin_until(future.done, timeout=120.0)
        assert future.result().success, transition


def test_autostart_is_active_as_an_unmanaged_node() -> None:
    domain = new_domain()
    node = NodeProcess(domain)
    try:
        with graph(domain) as probe:
            samples: list[Vector3Stamped] = []
            probe.node.create_subscription(Vector3Stamped, 'displacement', samples.append, 1000)
            assert Lifecycle(probe, node).state() == State.PRIMARY_STATE_ACTIVE
            assert probe.spin_until(lambda: len(samples) > 10, timeout=60.0)
    finally:
        code, _, err = node.stop()
    assert code == 0, err


def test_transitions_configure_activate_deactivate_keep_the_state_and_cleanup() -> None:
    domain = new_domain()
    node = NodeProcess(domain, ['-p', 'autostart:=false', '-p', 'max_command_latency_s:=1.0'])
    try:
        with graph(domain) as probe:
            samples: list[Vector3Stamped] = []
            probe.node.create_subscription(Vector3Stamped, 'displacement', samples.append, 1000)
            accel = probe.node.create_publisher(AccelStamped, 'accel_cmd', 100)
            life = Lifecycle(probe, node)
            assert life.state() == State.PRIMARY_STATE_UNCONFIGURED
            assert probe.spin_until(lambda: accel.get_subscription_count() == 1, timeout=60.0)
            life.go(Transition.TRANSITION_CONFIGURE)
            assert life.state() == State.PRIMARY_STATE_INACTIVE
            assert samples == []  # nothing while unconfigured or inactive

            before_active = probe.node.get_clock().now().nanoseconds
            life.go(Transition.TRANSITION_ACTIVATE)
            assert life.state() == State.PRIMARY_STATE_ACTIVE
            assert probe.spin_until(lambda: len(samples) > 5, timeout=60.0)
            assert _ns(samples[0].header.stamp) >= before_active - MS  # the grid from now
            # a step of 100 m/s^2 on x, undamped: it rings about m a / k forever
            a = 100.0
            command = AccelStamped()
            t_cmd = probe.node.get_clock().now().nanoseconds
            command.header.stamp.sec, command.header.stamp.nanosec = divmod(t_cmd, 10**9)
            command.accel.linear.x = a
            accel.publish(command)
            assert probe.spin_until(lambda: samples[-1].vector.x != 0.0, timeout=60.0)

            life.go(Transition.TRANSITION_DEACTIVATE)
            after_deactivate = probe.node.get_clock().now().nanoseconds
            assert life.state() == State.PRIMARY_STATE_INACTIVE
            before_reactivate = probe.node.get_clock().now().nanoseconds
            life.go(Transition.TRANSITION_ACTIVATE)
            # Samples published before the deactivation may still be on their way (the probe
            # spins only inside its service calls): the samples after it are told by stamp.
            assert probe.spin_until(
                lambda: sum(_ns(m.header.stamp) >= before_reactivate for m in samples) > 50,
                timeout=600.0,
            )
            stamps = np.array([_ns(s.header.stamp) for s in samples])
            # inactive: no sample stamped between the deactivation and the reactivation
            gap = (stamps > after_deactivate) & (stamps < before_reactivate)
            assert not gap.any()
            # the state was kept: after the inactive span the mass is where the undamped step
            # response from the command's stamp puts it (not at rest, not restarted)
            later = stamps >= before_reactivate
            x = np.array([s.vector.x for s in samples])[later]
            expected = step_response_m(
                (stamps[later] - t_cmd) / 1e9, force_n=M * a, stiffness_n_per_m=K, mass_kg=M
            )
            static = M * a / K
            assert np.max(np.abs(x - expected)) < 1e-9 * static
            assert np.ptp(x) > 1.5 * static  # still ringing: the 100 % oscillation

            life.go(Transition.TRANSITION_DEACTIVATE)
            life.go(Transition.TRANSITION_CLEANUP)
            assert life.state() == State.PRIMARY_STATE_UNCONFIGURED
            life.go(Transition.TRANSITION_CONFIGURE)
            after_configure = probe.node.get_clock().now().nanoseconds
            life.go(Transition.TRANSITION_ACTIVATE)
            assert probe.spin_until(
                lambda: sum(_ns(m.header.stamp) > after_configure for m in samples) > 20,
                timeout=600.0,
            )
            fresh = [s.vector.x for s in samples if _ns(s.header.stamp) > after_configure]
            assert fresh and all(value == 0.0 for value in fresh)  # cleaned up: at rest again
    finally:
        code, _, err = node.stop()
    assert code == 0, err
