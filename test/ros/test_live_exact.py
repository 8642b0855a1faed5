"""The live chain exact under load, and honest on the wall clock.

On sim time ``play --clock`` advances /clock past a command's stamp only once every reader has
acknowledged the command, and the node takes every input it holds before it samples: the
README's live block, run as printed beside three busy processes, records the closed form
(eq. 14) at every sample, five times out of five. On the wall clock a command the node
applies late is counted, and the count reaches the bag (``record`` stores the node's last
diagnostics) so that ``analyze`` can say so.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from ros_support import graph, isolated_env, new_domain

from mems_accel.analysis.closed_form import step_response_m
from mems_accel.io.bags import CUSTOM_NODE_REPORT, CUSTOM_PARAMETERS, BagReader
from mems_accel.io.messages import COMMAND_TYPES, REPORT_COUNTERS, MessageFactory, node_counters
from mems_accel.io.replay import read_commands
from mems_accel.sensor.offline import Sensor

REPO = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
#: Closed form against the recorded samples: the exact discretization differs from eq. 14 by
#: rounding only (about 1e-22 m on a 5.7e-7 m response).
EXACT_M = 1e-15
RUNS = 5
BUSY = 3


def _readme_live_block() -> str:
    """The README's live block (the sh block that plays bags/step with --clock), as printed."""
    readme = (REPO / 'README.md').read_text(encoding='utf-8')
    blocks = re.findall(r'```sh\n(.*?)```', readme, flags=re.DOTALL)
    live = [block for block in blocks if 'play bags/step --clock' in block]
    assert len(live) == 1, 'the README has one live block'
    return live[0]


@pytest.fixture
def busy() -> Iterator[None]:
    """Three processes that each keep a core busy for as long as the test runs."""
    spinners = [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(BUSY)]
    try:
        yield
    finally:
        for spinner in spinners:
            spinner.kill()
            spinner.wait()


def _closed_form_error_m(bag: Path, commands: Path) -> tuple[float, int]:
    """Largest |x - eq. 14| over the recorded displacement on x [m], and the sample count."""
    log = read_commands(commands)
    (stamps_in, values), *_ = log.streams.values()
    step_at = int(stamps_in[np.flatnonzero(values[:, 0])[0]])
    accel = float(values[np.flatnonzero(values[:, 0])[0], 0])
    with BagReader(bag) as reader:
        axis = Sensor.from_values(reader.custom(CUSTOM_PARAMETERS)).axes['x']
        stamps, x = [], []
        for _, stamp, message in reader.messages(['/displacement']):
            stamps.append(stamp)
            x.append(message.vector.x)
    t = (np.array(stamps, dtype=np.int64) - step_at) / 1e9
    mass, k = axis.proof_mass_kg, axis.stiffness_n_per_m
    expected = np.where(
        t >= 0,
        step_response_m(np.maximum(t, 0), force_n=mass * accel, stiffness_n_per_m=k, mass_kg=mass),
        0,
    )
    return float(np.max(np.abs(np.array(x) - expected))), len(stamps)


@pytest.mark.load
def test_the_readme_live_block_is_exact_beside_three_busy_processes(
    tmp_path: Path, busy: None
) -> None:
    (tmp_path / '.venv').symlink_to(REPO / '.venv')
    scenario = subprocess.run(
        [str(BIN / 'scenario'), 'step', '--out', 'bags/step'],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=False,
    )
    assert scenario.returncode == 0, scenario.stderr
    block = _readme_live_block()
    for run in range(RUNS):
        env = isolated_env(new_domain())
        done = subprocess.run(
            ['bash', '-e', '-c', block],
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
            timeout=1800,  # a hang guard: at load 25 one run took over 10 min
            check=False,
        )
        assert done.returncode == 0, f'run {run}:\n{done.stdout}\n{done.stderr}'
        assert 'applied on arrival' not in done.stderr, done.stderr  # no command late
        error, count = _closed_form_error_m(tmp_path / 'bags/live', tmp_path / 'bags/step')
        assert count >= 90, f'run {run}: {count} samples'
        assert error <= EXACT_M, f'run {run}: {error:.3g} m off eq. 14'
        assert 'matches the closed form' in done.stdout, done.stdout
        with BagReader(tmp_path / 'bags/live') as reader:
            report = reader.custom(CUSTOM_NODE_REPORT)
        assert report is not None and report['clock'] == 'sim', report
        assert report['counters']['late'] == report['counters']['dropped'] == 0, report
        subprocess.run(['rm', '-rf', str(tmp_path / 'bags/live')], check=True)


def test_late_commands_on_the_wall_clock_reach_the_bag(tmp_path: Path) -> None:
    """A peer whose clock stands still (stamps 1 s old): every command is late, counted."""
    domain = new_domain()
    env = isolated_env(domain)
    node = subprocess.Popen([str(BIN / 'sensor_node')], env=env, stderr=subprocess.PIPE, text=True)
    record = None
    try:
        with graph(domain) as probe:
            factory = MessageFactory.for_rclpy()
            accel = factory.type(COMMAND_TYPES['accel_cmd'])
            publisher = probe.node.create_publisher(accel, 'accel_cmd', 10)
            heard: list[dict[str, int]] = []

            def on_report(array: object) -> None:
                counters = node_counters(array, '/mems_accel')
                if counters is not None:
                    heard.append(counters)

            probe.node.create_subscription(
                factory.type('diagnostic_msgs/msg/DiagnosticArray'), '/diagnostics', on_report, 10
            )
            # Until the node has applied one command of this publisher, its reader may not have
            # matched it yet and would miss what is sent: a zero command stamped "now" first.
            assert probe.spin_until(lambda: publisher.get_subscription_count() > 0, 300.0)
            while not (heard and heard[-1]['applied']):
                publisher.publish(accel(header=factory.header(0, '')))
                probe.spin_until(lambda: bool(heard and heard[-1]['applied']), 1.0)
            sent = 5
            now = probe.node.get_clock().now().nanoseconds
            for number in range(sent):
                message = accel(header=factory.header(now - 1_000_000_000 + number, ''))
                message.accel.linear.x = 1.0 + number
                publisher.publish(message)
            assert probe.spin_until(lambda: heard[-1]['late'] == sent, 120.0), heard[-1]
            applied = heard[-1]['applied']
            record = subprocess.Popen(
                # --wait: the parameters' and the last report's bound, not record's default 30 s
                [
                    *(str(BIN / 'record'), '--out', str(tmp_path / 'wall'), '--duration', '1'),
                    *('--wait', '600'),
                ],
                env=env,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
            _, err = record.communicate(timeout=300)
        assert record.returncode == 0, err
    finally:
        node.send_signal(2)
        node.communicate(timeout=60)
    with BagReader(tmp_path / 'wall') as reader:
        report = reader.custom(CUSTOM_NODE_REPORT)
    assert report['node'] == '/mems_accel' and report['clock'] == 'wall', report
    counters = report['counters']
    assert set(counters) == {key for keys in REPORT_COUNTERS.values() for key in keys}
    assert counters['late'] == sent and counters['applied'] == applied, counters
    assert counters['dropped'] == counters['rejected'] == 0, counters


def test_a_report_is_read_only_from_its_node() -> None:
    factory = MessageFactory.for_rclpy()
    status = factory.type('diagnostic_msgs/msg/DiagnosticStatus')
    key_value = factory.type('diagnostic_msgs/msg/KeyValue')
    array = factory.type('diagnostic_msgs/msg/DiagnosticArray')
    statuses = [
        status(
            name=f'/imu1/mems_accel: {name}',
            hardware_id='/imu1/mems_accel',
            values=[key_value(key=key, value=str(number)) for number, key in enumerate(keys)],
        )
        for name, keys in REPORT_COUNTERS.items()
    ]
    counters = node_counters(array(status=statuses), '/imu1/mems_accel')
    assert counters == {
        key: number for keys in REPORT_COUNTERS.values() for number, key in enumerate(keys)
    }
    assert node_counters(array(status=statuses), '/mems_accel') is None  # another node's
    assert node_counters(array(status=statuses[:2]), '/imu1/mems_accel') is None  # partial
    statuses[0].values[0].value = '-1'
    assert node_counters(array(status=statuses), '/imu1/mems_accel') is None  # not a count
    assert json.loads(json.dumps(counters)) == counters  # JSON as the bag stores it
