"""Live against offline: play --clock -> node on sim time -> record, against replay."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from ros_support import NodeProcess, isolated_env, new_domain

from mems_accel.bags import BagReader

BIN = Path(sys.executable).parent


def _displacement(path: Path) -> dict[int, tuple[float, float, float]]:
    with BagReader(path) as reader:
        return {
            stamp: (m.vector.x, m.vector.y, m.vector.z)
            for _, stamp, m in reader.messages(['displacement'])
        }


def _wait_for_lines(process: subprocess.Popen[str], wanted: set[str], timeout: float) -> None:
    assert process.stdout is not None
    deadline = time.monotonic() + timeout
    while wanted and time.monotonic() < deadline:
        line = process.stdout.readline()
        if not line:
            break
        wanted.discard(line.strip())
    assert not wanted, f'never saw {wanted}'


def test_recorded_live_run_equals_the_replay(tmp_path: Path) -> None:
    commands, recorded, replayed = tmp_path / 'step', tmp_path / 'live', tmp_path / 'offline'
    subprocess.run(
        [str(BIN / 'scenario'), 'step', '--out', str(commands), '--duration', '0.3'],
        check=True,
        capture_output=True,
        timeout=60,
    )
    domain = new_domain()
    env = isolated_env(domain)
    # Samples wait 50 ms for late commands, so each is final when published (loaded CI).
    node = NodeProcess(
        domain,
        [
            '-p',
            'use_sim_time:=true',
            '-p',
            'max_command_latency_s:=0.1',
            '-p',
            'output_delay_s:=0.05',
        ],
    )
    record = subprocess.Popen(
        [
            str(BIN / 'record'),
            '--out',
            str(recorded),
            '--topics',
            'displacement',
            'capacitance',
            'imu/data_raw',
            'accel_cmd',
        ],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        outputs = {
            f'record: {t} has a publisher' for t in ('displacement', 'capacitance', 'imu/data_raw')
        }
        _wait_for_lines(record, outputs, timeout=30.0)
        played = subprocess.run(
            [str(BIN / 'play'), str(commands), '--clock', '--subscribers', '2', '--tail', '0.05'],
            env=env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert played.returncode == 0, played.stderr
        time.sleep(1.0)
    finally:
        record.send_signal(signal.SIGINT)
        _, record_err = record.communicate(timeout=30)
        code, _, node_err = node.stop()
    assert record.returncode == 0, record_err
    assert code == 0, node_err
    assert 'late' not in node_err, node_err  # every command acted from its stamp
    subprocess.run(
        [str(BIN / 'replay'), str(commands), '--out', str(replayed)],
        check=True,
        capture_output=True,
        timeout=120,
    )
    live, offline = _displacement(recorded), _displacement(replayed)
    assert set(live) == set(offline) and len(offline) == 301  # every sample, same stamps
    stamps = sorted(offline)
    a = np.array([live[s] for s in stamps])
    b = np.array([offline[s] for s in stamps])
    # Same core, same grid, same inputs: equal to rounding (measured 5e-19 m).
    assert np.max(np.abs(a - b)) < 1e-12 * np.max(np.abs(b))
    # The analysis of the live bag is that of its replay (parameters asked from the node).
    from mems_accel.analysis import analyze, load_run

    found_live = analyze(load_run(recorded))['x']
    found_replay = analyze(load_run(replayed))['x']
    assert found_live['input'] == found_replay['input'] == 'step'
    assert found_live['steady_state_m'] == pytest.approx(found_replay['steady_state_m'], rel=1e-12)
    assert found_live['max_error_vs_closed_form_m'] < 1e-12 * found_live['steady_state_m']
