"""The live node over real DDS, launch-free: the node is a subprocess on its own domain."""

from __future__ import annotations

import math
import signal
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped, Vector3Stamped, WrenchStamped
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters, SetParametersAtomically
from rclpy._rclpy_pybind11 import NodeNameNonExistentError
from rclpy.time import Time
from ros_support import Graph, NodeProcess, graph, new_domain
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from support import CONFIG

from mems_accel import Sensor
from mems_accel.analysis.closed_form import step_response_m
from mems_accel.constants import EPSILON_0_F_PER_M
from mems_accel.io.messages import OUTPUTS, MessageFactory, diagnostic_array, output_types
from mems_accel.sensor.health import Status

X = Sensor().axes['x']
K, M = X.stiffness_n_per_m, X.proof_mass_kg
MS = 1_000_000
# DDS on a loaded 2-core machine can take longer than the default 5 ms window; the tests that
# compare against the command's own stamp widen it so that the stamp always counts. The window
# counts from the last sample published: a node that keeps ticking while the command waits (the
# probe between stamping and publishing, or the node's executor, starved) published past it, so
# it is the range's maximum, 1 s (0.5 s is a stall the suite's loaded runs can reach).
WIDE = ['-p', 'max_command_latency_s:=1.0']


def _ns(stamp: object) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec  # type: ignore[attr-defined]


class Recorder:
    """Subscribes to the node's outputs and keeps every message by topic."""

    def __init__(self, probe: Graph) -> None:
        self.messages: dict[str, list[object]] = {
            'displacement': [],
            'capacitance': [],
            'imu/data_raw': [],
            'diagnostics': [],
        }
        node = probe.node
        for topic, kind in (
            ('displacement', Vector3Stamped),
            ('capacitance', Vector3Stamped),
            ('imu/data_raw', Imu),
        ):
            node.create_subscription(kind, topic, self.messages[topic].append, 1000)
        node.create_subscription(
            DiagnosticArray, '/diagnostics', self.messages['diagnostics'].append, 10
        )
        self.accel = node.create_publisher(AccelStamped, 'accel_cmd', 100)
        self.force = node.create_publisher(WrenchStamped, 'force_cmd', 100)

    def count(self, topic: str = 'displacement') -> int:
        return len(self.messages[topic])


def _start(probe: Graph, node: NodeProcess) -> Recorder:
    recorder = Recorder(probe)
    matched = probe.spin_until(
        lambda: (
            recorder.count() > 20
            and recorder.accel.get_subscription_count() > 0
            and recorder.force.get_subscription_count() > 0
        ),
        timeout=60.0,
    )
    if not matched:
        code, _out, err = node.stop()
        pytest.fail(f'node never published/matched (exit {code}): {err[-2000:]}')
    return recorder


def _send_accel(
    probe: Graph, recorder: Recorder, values: tuple[float, float, float], frame: str = ''
) -> int:
    message = AccelStamped()
    stamp = probe.node.get_clock().now()
    message.header.stamp = stamp.to_msg()
    message.header.frame_id = frame
    message.accel.linear.x, message.accel.linear.y, message.accel.linear.z = values
    recorder.accel.publish(message)
    return int(stamp.nanoseconds)


def _status(array: object, name: str) -> tuple[object, dict[str, str]] | None:
    """The status ``name`` of a DiagnosticArray and its values, or None."""
    for status in array.status:  # type: ignore[attr-defined]
        if status.name == name:
            return status, {kv.key: kv.value for kv in status.values}
    return None


def _wait_applied(probe: Graph, recorder: Recorder, count: int, node: str = '/mems_accel') -> int:
    """Wait for the diagnostics to count ``count`` commands taken; returns that report's stamp.

    Every sample stamped after it was computed with those commands in the model, however late
    DDS delivered them: the tests compare those samples, never a guess of the delivery time.
    """
    found: list[int] = []

    def reported() -> bool:
        for array in recorder.messages['diagnostics']:
            entry = _status(array, f'{node}: input')
            if entry is not None and int(entry[1]['applied']) >= count:
                # Within max_command_latency_s every command acted from its own stamp.
                assert entry[1]['late_or_future'] == '0', entry[1]
                found.append(_ns(array.header.stamp))  # type: ignore[attr-defined]
                return True
        return False

    assert probe.spin_until(reported, timeout=60.0), 'the node never reported the commands'
    return found[0]


def _wait_stamp(probe: Graph, recorder: Recorder, stamp_ns: int) -> None:
    """Spin until a displacement stamped at or after ``stamp_ns`` has arrived."""

    def arrived() -> bool:
        messages = recorder.messages['displacement']
        return bool(messages) and _ns(messages[-1].header.stamp) >= stamp_ns  # type: ignore[attr-defined]

    assert probe.spin_until(arrived, timeout=60.0), f'no sample stamped {stamp_ns} arrived'


def _wait_common(probe: Graph, recorder: Recorder, after_ns: int, count: int) -> None:
    """Spin until ``count`` stamps after ``after_ns`` arrived on all three outputs.

    A subscriber more than the keep-last depth behind loses messages on a loaded machine, each
    topic others: waiting for the stamps the topics share (an event), not for a span of time.
    """
    topics = ('displacement', 'capacitance', 'imu/data_raw')
    seen = dict.fromkeys(topics, 0)  # messages looked at per topic: each once (a fast check)
    topics_at: dict[int, int] = {}
    common = [0]

    def arrived() -> bool:
        for topic in topics:
            messages = recorder.messages[topic]
            for message in messages[seen[topic] :]:
                stamp = _ns(message.header.stamp)  # type: ignore[attr-defined]
                if stamp >= after_ns:
                    topics_at[stamp] = topics_at.get(stamp, 0) + 1
                    common[0] += topics_at[stamp] == len(topics)
            seen[topic] = len(messages)
        return common[0] >= count

    assert probe.spin_until(arrived, timeout=600.0), f'{count} common samples never arrived'


def _series(recorder: Recorder, topic: str, after_ns: int) -> tuple[np.ndarray, np.ndarray]:
    """Stamps (int64: ROS time in ns is beyond float64's integers) and (x, y, z) rows."""
    stamps, rows = [], []
    for message in recorder.messages[topic]:
        stamp = _ns(message.header.stamp)  # type: ignore[attr-defined]
        if stamp >= after_ns:
            vector = (
                message.linear_acceleration
                if topic == 'imu/data_raw'  # type: ignore[attr-defined]
                else message.vector
            )  # type: ignore[attr-defined]
            stamps.append(stamp)
            rows.append((vector.x, vector.y, vector.z))
    return np.array(stamps, dtype=np.int64), np.array(rows)


@pytest.fixture
def domain() -> int:
    return new_domain()


def test_undamped_step_over_dds(domain: int) -> None:
    node = NodeProcess(domain, ['--params-file', str(CONFIG), *WIDE])
    try:
        with graph(domain) as probe:
            recorder = _start(probe, node)
            accel = 100.0
            t_cmd = _send_accel(probe, recorder, (accel, 0.0, 0.0))
            t_in = _wait_applied(probe, recorder, 1)
            _wait_common(probe, recorder, t_in, 100)
            # Samples computed once the command was in follow eq. 14 from its own stamp.
            stamps, x = _series(recorder, 'displacement', t_in)
            expected = step_response_m(
                (stamps - t_cmd) / 1e9, force_n=M * accel, stiffness_n_per_m=K, mass_kg=M
            )
            static = M * accel / K
            assert np.max(np.abs(x[:, 0] - expected)) < 1e-9 * static
            assert np.all(x[:, 1:] == 0.0)
            assert x[:, 0].max() > 1.9 * static  # the permanent 100 % oscillation shows
            # Every sample of the three topics carries one stamp, on the 1 kHz grid. (A
            # subscriber more than the keep-last depth behind can lose a message on a loaded
            # machine, so the topics are matched by stamp; that the node publishes every grid
            # instant is held by test_node_sim_time.)
            c_stamps, capacitance = _series(recorder, 'capacitance', t_in)
            i_stamps, reading = _series(recorder, 'imu/data_raw', t_in)
            assert np.all(stamps % MS == 0) and np.all(np.diff(stamps) % MS == 0)
            assert np.all(np.diff(stamps) > 0)
            common, at_x, at_c = np.intersect1d(stamps, c_stamps, return_indices=True)
            assert common.size >= 100
            gap, area = X.rest_gap_m, X.electrode_area_m2
            np.testing.assert_allclose(
                capacitance[at_c, 0], EPSILON_0_F_PER_M * area / (gap - x[at_x, 0]), rtol=1e-12
            )
            common, at_x, at_i = np.intersect1d(stamps, i_stamps, return_indices=True)
            assert common.size >= 100
            np.testing.assert_allclose(reading[at_i, 0], K / M * x[at_x, 0], rtol=1e-12)
            imu = recorder.messages['imu/data_raw'][-1]
            assert imu.orientation_covariance[0] == -1.0  # type: ignore[attr-defined]
            assert imu.angular_velocity_covariance[0] == -1.0  # type: ignore[attr-defined]
            assert imu.header.frame_id == 'imu_link'  # type: ignore[attr-defined]
    finally:
        code, _, err = node.stop(signal.SIGINT)
    assert code == 0, err


def test_force_command_and_damped_settling(domain: int) -> None:
    node = NodeProcess(domain, ['-p', 'damping_n_s_per_m:=1e-6', '-p', 'frame_id:=sensor', *WIDE])
    try:
        with graph(domain) as probe:
            recorder = _start(probe, node)
            force = 20e-9
            message = WrenchStamped()
            now = probe.node.get_clock().now()
            message.header.stamp = now.to_msg()
            message.header.frame_id = 'sensor'
            message.wrench.force.y = force
            recorder.force.publish(message)
            t_cmd = int(now.nanoseconds)
            t_in = _wait_applied(probe, recorder, 1)
            _wait_stamp(probe, recorder, t_in + 100 * MS)
            stamps, x = _series(recorder, 'displacement', t_in)
            expected = step_response_m(
                (stamps - t_cmd) / 1e9,
                force_n=force,
                stiffness_n_per_m=K,
                mass_kg=M,
                damping_n_s_per_m=1e-6,
            )
            assert np.max(np.abs(x[:, 1] - expected)) < 1e-9 * force / K
            assert x[-1, 1] == pytest.approx(force / K, rel=1e-9)  # settled: the DC gain
            assert recorder.messages['displacement'][-1].header.frame_id == 'sensor'  # type: ignore[attr-defined]
    finally:
        code, _, err = node.stop(signal.SIGTERM)
    assert code == 0, err


def test_bad_commands_never_poison_the_state(domain: int) -> None:
    node = NodeProcess(domain, ['-p', 'input_frame_id:=base_link', *WIDE])
    try:
        with graph(domain) as probe:
            recorder = _start(probe, node)
            _send_accel(probe, recorder, (math.nan, 0.0, 0.0))
            _send_accel(probe, recorder, (0.0, math.inf, 0.0))
            _send_accel(probe, recorder, (5.0, 0.0, 0.0), frame='elsewhere')
            t_ok = _send_accel(probe, recorder, (1.0, 0.0, 0.0))

            def reported() -> bool:
                for array in recorder.messages['diagnostics']:
                    entry = _status(array, '/mems_accel: input')
                    if entry and entry[1]['rejected'] == '2' and entry[1]['wrong_frame'] == '1':
                        return entry[0].level == b'\x01'  # type: ignore[attr-defined]
                return False

            assert probe.spin_until(reported, timeout=60.0)
            t_in = _wait_applied(probe, recorder, 1)
            _wait_stamp(probe, recorder, t_in + 50 * MS)
            stamps, x = _series(recorder, 'displacement', t_in)
            assert np.all(np.isfinite(x))
            expected = step_response_m(
                (stamps - t_ok) / 1e9, force_n=M * 1.0, stiffness_n_per_m=K, mass_kg=M
            )
            assert np.max(np.abs(x[:, 0] - expected)) < 1e-9 * M / K  # only the good one acted
    finally:
        code, _, err = node.stop()
    assert code == 0, err


def _set(probe: Graph, changes: dict[str, float]) -> tuple[bool, str]:
    """set_parameters_atomically: the whole set is taken or refused."""
    client = probe.node.create_client(
        SetParametersAtomically, '/mems_accel/set_parameters_atomically'
    )
    assert client.wait_for_service(timeout_sec=60.0)
    request = SetParametersAtomically.Request()
    for name, value in changes.items():
        request.parameters.append(
            ParameterMsg(
                name=name,
                value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value),
            )
        )
    result = probe.call(client, request, timeout=60.0).result
    return result.successful, result.reason


def test_parameter_changes_are_validated_and_applied(domain: int) -> None:
    node = NodeProcess(domain, WIDE)
    try:
        with graph(domain) as probe:
            recorder = _start(probe, node)
            refused = [
                ({'damping_n_s_per_m': -1.0}, ''),  # outside the descriptor's range
                ({'beam_length_m': 2e-4}, 'read-only'),
                ({'quality_factor': 10.0, 'damping_n_s_per_m': 1e-6}, 'not both'),
                ({'z.damping_n_s_per_m': -0.5}, 'outside [0, 1], -1 = inherit'),
            ]
            for changes, reason in refused:
                ok, text = _set(probe, changes)
                assert not ok and reason in text, (changes, text)
            assert _set(probe, {'damping_n_s_per_m': 1e-6}) == (True, '')
            _send_accel(probe, recorder, (50.0, 0.0, 0.0))
            t_in = _wait_applied(probe, recorder, 1)
            _wait_stamp(probe, recorder, t_in + 40 * MS)
            _stamps, x = _series(recorder, 'displacement', t_in + 40 * MS)
            assert x[0, 0] == pytest.approx(50.0 * M / K, rel=1e-9)  # damped now: settled
    finally:
        code, _, err = node.stop()
    assert code == 0, err


def test_out_of_range_parameter_file_exits_2(domain: int, tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / 'bad.yaml'
    path.write_text('mems_accel:\n  ros__parameters:\n    z:\n      damping_n_s_per_m: -0.5\n')
    node = NodeProcess(domain, ['--params-file', str(path)])
    # It exits by itself (an event); the timeout only guards against a hang (a start-up took
    # over 30 s at load 8).
    _, err = node.process.communicate(timeout=600.0)
    code = node.process.returncode
    assert code == 2, err
    assert err.strip().splitlines()[-1] == (
        'sensor_node: error: z.damping_n_s_per_m: -0.5 N s/m is outside [0, 1], -1 = inherit'
    )


def test_pull_in_and_noise_reach_the_graph(domain: int) -> None:
    # 0.5 V pulls z in (V_PI = 0.25 V) but not x, y (0.99 V); Brownian noise on with air.
    values = {'sense_voltage_v': 0.5, 'brownian_noise': True, 'damping_n_s_per_m': 1e-6}
    args = ['-p', 'sense_voltage_v:=0.5', '-p', 'brownian_noise:=true']
    node = NodeProcess(domain, [*args, '-p', 'damping_n_s_per_m:=1e-6'])
    sensor = Sensor.from_values(values)
    try:
        with graph(domain) as probe:
            recorder = _start(probe, node)

            def pull_in_error() -> object:
                for array in recorder.messages['diagnostics']:
                    for status in array.status:  # type: ignore[attr-defined]
                        if status.name == '/mems_accel: model' and status.level == b'\x02':
                            return status
                return None

            # imu/data_raw is a stream of its own (its writer is discovered and matched apart
            # from displacement's): its last message is read below, so it is waited for too
            assert probe.spin_until(
                lambda: (
                    pull_in_error() is not None
                    and recorder.count() > 300
                    and recorder.count('imu/data_raw') > 0
                ),
                timeout=60.0,
            )
            status = pull_in_error()
            assert 'pull-in on z' in status.message  # type: ignore[attr-defined]
            _, x = _series(recorder, 'displacement', 0)
            assert np.all(x[:, 2] == sensor.axes['z'].stop_m)  # held on the electrode
            x_op = sensor.axes['x'].rest_state.x_m
            thermal = math.sqrt(
                1.380649e-23 * 300.0 / sensor.axes['x'].oscillator.stiffness_n_per_m
            )
            assert np.mean(x[:, 0]) == pytest.approx(x_op, abs=0.5 * thermal)
            assert np.std(x[:, 0]) == pytest.approx(thermal, rel=0.3)
            imu = recorder.messages['imu/data_raw'][-1]
            expected = sensor.readout(rate_hz=1000.0).covariance
            np.testing.assert_allclose(imu.linear_acceleration_covariance, expected, rtol=1e-12)  # type: ignore[attr-defined]
    finally:
        code, _, err = node.stop(signal.SIGINT)
    assert code == 0, err


def _set_sim_time(probe: Graph, enabled: bool) -> tuple[bool, str]:
    """``use_sim_time`` through the node's set_parameters service (rclpy owns it)."""
    client = probe.node.create_client(SetParameters, '/mems_accel/set_parameters')
    assert client.wait_for_service(timeout_sec=60.0)
    request = SetParameters.Request()
    request.parameters.append(
        ParameterMsg(
            name='use_sim_time',
            value=ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=enabled),
        )
    )
    result = probe.call(client, request, timeout=60.0).results[0]
    probe.node.destroy_client(client)
    return result.successful, result.reason


def test_use_sim_time_switches_at_runtime(domain: int) -> None:
    node = NodeProcess(domain)
    try:
        with graph(domain) as probe:
            recorder = _start(probe, node)
            clock = probe.node.create_publisher(Clock, '/clock', 10)
            assert _set_sim_time(probe, True) == (True, '')
            assert probe.spin_until(lambda: clock.get_subscription_count() > 0, timeout=60.0)
            t0 = 1_000 * 1_000_000_000  # far before the ROS time the node ran on

            def sim_stamps() -> list[int]:
                stamps = (_ns(m.header.stamp) for m in recorder.messages['displacement'])  # type: ignore[attr-defined]
                return [stamp for stamp in stamps if stamp < 10 * t0]

            # /clock steps 1 ms at the node's pace: a step waits (republishing, /clock is best
            # effort for the node) until the node has published the grid instant 2 ms back,
            # which the timer (1 ms on sim time) has surely fired for.
            t_sim = t0
            deadline = time.monotonic() + 120.0
            while not (sim_stamps() and sim_stamps()[-1] >= t0 + 30 * MS):
                assert time.monotonic() < deadline, (
                    f'the node never followed /clock: {len(sim_stamps())} samples on sim time, '
                    f'/clock at t0 + {(t_sim - t0) / MS:g} ms, {recorder.count()} samples in all'
                )
                clock.publish(Clock(clock=Time(nanoseconds=t_sim).to_msg()))
                probe.spin_until(
                    lambda t=t_sim: bool(sim_stamps()) and sim_stamps()[-1] >= t - 2 * MS,
                    timeout=0.05,
                )
                if not sim_stamps() or sim_stamps()[-1] >= t_sim - 2 * MS:
                    t_sim += MS  # the first steps before the node's first sample go on
            stamps = sim_stamps()
            # The model restarted on the /clock grid: every 1 ms instant from its first on,
            # none beyond the clock.
            assert t0 <= stamps[0] and stamps[-1] <= t_sim
            assert stamps == list(range(stamps[0], stamps[-1] + 1, MS))
            assert stamps[0] % MS == 0
            x = np.array([m.vector.x for m in recorder.messages['displacement'][-len(stamps) :]])  # type: ignore[attr-defined]
            assert np.all(x == 0.0)  # at rest: nothing commanded

            # Back on system time: a forward jump of decades restarts the grid at now, counted
            # as a clock reset, with nothing caught up or counted as skipped.
            t_back = probe.node.get_clock().now().nanoseconds
            assert _set_sim_time(probe, False) == (True, '')
            _wait_stamp(probe, recorder, t_back + 50 * MS)
            # The model restarted on system time at the first tick after the switch, its grid
            # from that tick's now on: a report stamped after the first of those samples came
            # after the reset. One stamped after t_back may come before it (the report timer
            # can fire between the parameter change and that tick) and count one reset only.
            restarted = min(
                _ns(m.header.stamp)  # type: ignore[attr-defined]
                for m in recorder.messages['displacement']
                if _ns(m.header.stamp) > t_back  # type: ignore[attr-defined]
            )

            def timing() -> dict[str, str] | None:
                for array in reversed(recorder.messages['diagnostics']):
                    entry = _status(array, '/mems_accel: timing')
                    if entry and _ns(array.header.stamp) > restarted:  # type: ignore[attr-defined]
                        return entry[1]
                return None

            assert probe.spin_until(lambda: timing() is not None, timeout=60.0)
            values = timing()
            assert values is not None
            assert values['clock_resets'] == '2'
            # A catch-up from 1000 s to now would count about 1.8e15 samples at 1 kHz.
            assert int(values['skipped_samples']) < 1_000_000
    finally:
        code, _, err = node.stop()
    assert code == 0, err


def test_diagnostics_name_the_node_by_its_namespace(domain: int) -> None:
    nodes = [NodeProcess(domain, ['-r', f'__ns:=/{name}']) for name in ('imu1', 'imu2')]
    try:
        with graph(domain) as probe:
            arrays: list[DiagnosticArray] = []
            probe.node.create_subscription(DiagnosticArray, '/diagnostics', arrays.append, 10)
            expected = {
                f'/{name}/mems_accel: {part}'
                for name in ('imu1', 'imu2')
                for part in ('model', 'input', 'timing')
            }

            def names() -> set[str]:
                return {status.name for array in arrays for status in array.status}

            assert probe.spin_until(lambda: expected <= names(), timeout=60.0), names()
            assert names() == expected
            for array in arrays:
                for status in array.status:
                    assert status.hardware_id == status.name.split(': ')[0]
    finally:
        results = [node.stop() for node in nodes]
    for code, _, err in results:
        assert code == 0, err


def test_diagnostic_array_prefixes_the_node() -> None:
    array = diagnostic_array(
        MessageFactory.for_rclpy(),
        5 * 1_000_000_000 + 7,
        [
            Status('model', 1, 'proof mass on a stop', (('contacts', '3'),)),
            Status('input', 0, 'ok', ()),
        ],
        node='/imu1/mems_accel',
    )
    assert [status.name for status in array.status] == [
        '/imu1/mems_accel: model',
        '/imu1/mems_accel: input',
    ]
    assert {status.hardware_id for status in array.status} == {'/imu1/mems_accel'}
    assert array.status[0].level == b'\x01' and array.status[0].message == 'proof mass on a stop'
    assert [(kv.key, kv.value) for kv in array.status[0].values] == [('contacts', '3')]
    assert (array.header.stamp.sec, array.header.stamp.nanosec) == (5, 7)


def test_only_a_differential_node_publishes_the_second_plate(domain: int) -> None:
    # Two nodes on one domain: /two differential, /one single-sided. Only /two has
    # capacitance_opposite: C2 = eps0 A / (d0 + x) of its own displacement, sample by sample
    # (same header stamp and frame_id); /one has no such publisher at all.
    two = ['-r', '__ns:=/two', '-p', 'sense_topology:=differential', '-p', 'frame_id:=plates']
    nodes = [NodeProcess(domain, [*two, *WIDE]), NodeProcess(domain, ['-r', '__ns:=/one'])]
    model = Sensor.from_values({'sense_topology': 'differential'}).axes
    try:
        with graph(domain) as probe:
            got: dict[str, list[Vector3Stamped]] = {
                'displacement': [],
                'capacitance': [],
                'capacitance_opposite': [],
            }
            for topic, messages in got.items():
                probe.node.create_subscription(
                    Vector3Stamped, f'/two/{topic}', messages.append, 1000
                )
            accel = probe.node.create_publisher(AccelStamped, '/two/accel_cmd', 100)
            # /one's publishers as the graph knows them: discovery reports them one by one, in
            # the order the node made them (outputs, then /diagnostics), so once /diagnostics
            # and every single-sided output are known, a plate-2 publisher made among the
            # outputs would be known too: its absence below is then a finding, not an early look
            single = output_types('single', readout_mode='open_loop')
            one_outputs = {f'/one/{topic}' for topic in single}

            def one_publishers() -> set[str]:
                """Empty while the node itself is not discovered yet (rclpy raises then)."""
                try:
                    found = probe.node.get_publisher_names_and_types_by_node('mems_accel', '/one')
                except NodeNameNonExistentError:
                    return set()
                return {name for name, _ in found}

            assert probe.spin_until(
                lambda: (
                    len(got['capacitance_opposite']) > 20
                    and accel.get_subscription_count() > 0
                    and one_outputs | {'/diagnostics'} <= one_publishers()
                ),
                timeout=60.0,
            ), [node.stop()[2][-2000:] for node in nodes]
            assert one_publishers() & {f'/one/{topic}' for topic in OUTPUTS} == one_outputs
            message = AccelStamped()
            message.header.stamp = probe.node.get_clock().now().to_msg()
            message.accel.linear.x, message.accel.linear.y, message.accel.linear.z = (
                300.0,
                -200.0,
                50.0,
            )
            accel.publish(message)

            def moved_on_every_topic() -> bool:
                """100 moved samples whose capacitances have come in too (each topic is
                its own stream: on a loaded machine one may lag the others)."""
                moved = {
                    _ns(m.header.stamp) for m in got['displacement'] if abs(m.vector.x) > 1e-9
                }
                return len(moved) > 100 and all(
                    len(moved.intersection(_ns(m.header.stamp) for m in got[topic])) > 100
                    for topic in ('capacitance', 'capacitance_opposite')
                )

            assert probe.spin_until(moved_on_every_topic, timeout=60.0)
            assert probe.node.count_publishers('/two/capacitance_opposite') == 1
            assert probe.node.count_publishers('/one/capacitance_opposite') == 0
            names = dict(probe.node.get_topic_names_and_types())
            assert names['/two/capacitance_opposite'] == ['geometry_msgs/msg/Vector3Stamped']
            assert '/one/capacitance_opposite' not in names
        series = {topic: _series_of(messages) for topic, messages in got.items()}
        stamps, x = series['displacement']
        c2_stamps, c2 = series['capacitance_opposite']
        c1_stamps, c1 = series['capacitance']
        common, at_x, at_2 = np.intersect1d(stamps, c2_stamps, return_indices=True)
        assert common.size >= 100
        assert np.count_nonzero(np.abs(x[at_x, 0]) > 1e-9) >= 50  # the plates differ
        for column, axis in enumerate('xyz'):
            area, gap = model[axis].electrode_area_m2, model[axis].rest_gap_m
            expected = EPSILON_0_F_PER_M * area / (gap + x[at_x, column])
            np.testing.assert_allclose(c2[at_2, column], expected, rtol=1e-12)
        both, at_1, at_2 = np.intersect1d(c1_stamps, c2_stamps, return_indices=True)
        assert both.size >= 100
        gap_area = 2.0 * model['x'].rest_gap_m / (EPSILON_0_F_PER_M * model['x'].electrode_area_m2)
        np.testing.assert_allclose(1.0 / c1[at_1, 0] + 1.0 / c2[at_2, 0], gap_area, rtol=1e-12)
        frames = {m.header.frame_id for messages in got.values() for m in messages}
        assert frames == {'plates'}
    finally:
        results = [node.stop(signal.SIGINT) for node in nodes]
    for code, _, err in results:
        assert code == 0, err


def _series_of(messages: list[Vector3Stamped]) -> tuple[np.ndarray, np.ndarray]:
    """Stamps [int ns] and (x, y, z) rows of Vector3Stamped messages."""
    stamps = np.array([_ns(m.header.stamp) for m in messages], dtype=np.int64)
    rows = np.array([(m.vector.x, m.vector.y, m.vector.z) for m in messages])
    return stamps, rows
