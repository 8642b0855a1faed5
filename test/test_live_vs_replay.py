"""Live against offline: play --clock -> node on sim time -> record, against replay."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from live_chain import record_live_run
from ros_support import isolated_env, new_domain
from support import make

from mems_accel.io.bags import BagReader


def _displacement(path: Path) -> dict[int, tuple[float, float, float]]:
    with BagReader(path) as reader:
        return {
            stamp: (m.vector.x, m.vector.y, m.vector.z)
            for _, stamp, m in reader.messages(['/displacement'])
        }


def _readings(path: Path) -> dict[int, tuple[float, float, float]]:
    with BagReader(path) as reader:
        return {
            stamp: (m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z)
            for _, stamp, m in reader.messages(['/imu/data_raw'])
        }


def test_recorded_live_run_equals_the_replay(tmp_path: Path) -> None:
    commands, recorded, replayed = tmp_path / 'step', tmp_path / 'live', tmp_path / 'offline'
    make('scenario', 'step', '--out', commands, '--duration', '0.3')
    # Samples wait 50 ms for late commands, so each is final when published (loaded CI).
    run = record_live_run(commands, recorded, env=isolated_env(new_domain()))
    assert run.record_code == 0, run.record_stderr
    assert run.node_code == 0, run.node_stderr
    assert 'late' not in run.node_stderr, run.node_stderr  # every command acted from its stamp
    make('replay', commands, '--out', replayed)
    live, offline = _displacement(recorded), _displacement(replayed)
    assert set(live) == set(offline) and len(offline) == 301  # every sample, same stamps
    stamps = sorted(offline)
    a = np.array([live[s] for s in stamps])
    b = np.array([offline[s] for s in stamps])
    # Same core, same grid, same inputs: equal to rounding (measured 5e-19 m).
    assert np.max(np.abs(a - b)) < 1e-12 * np.max(np.abs(b))
    # The analysis of the live bag is that of its replay (parameters asked from the node).
    from mems_accel.analysis.runs import analyze, load_run

    found_live = analyze(load_run(recorded))['x']
    found_replay = analyze(load_run(replayed))['x']
    assert found_live['input'] == found_replay['input'] == 'step'
    assert found_live['steady_state_m'] == pytest.approx(found_replay['steady_state_m'], rel=1e-12)
    assert found_live['max_error_vs_closed_form_m'] < 1e-12 * found_live['steady_state_m']


#: Force feedback with Brownian force noise: the loop's bits depend on every noise draw.
LOOP = {
    'sense_topology': 'differential',
    'readout_mode': 'force_feedback',
    'brownian_noise': 'true',
    'damping_n_s_per_m': '1e-6',
    'noise_seed': '3',
    # the bits do not depend on the clock rate being 1 MHz; 250 kHz keeps the node light on
    # a loaded machine (what the node keeps up with is bench_node.py --loop)
    'loop_rate_hz': '2.5e5',
}


def test_force_feedback_live_equals_the_replay(tmp_path: Path) -> None:
    """The live loop (decimated to 1 kHz) is replay's loop: same kernel, same seeded
    noise, same edges from the bag's start, so readings and displacements are equal bit for
    bit."""
    commands, recorded, replayed = tmp_path / 'step', tmp_path / 'live', tmp_path / 'offline'
    make('scenario', 'step', '--out', commands, '--duration', '0.3', '--amplitude', '100')
    node_args = [
        arg
        for name, value in LOOP.items()
        if name != 'sense_topology'
        for arg in ('-p', f'{name}:={value}')
    ]
    run = record_live_run(
        commands,
        recorded,
        env=isolated_env(new_domain()),
        node_args=node_args,
        sense_topology='differential',
        delay_s=0.2,  # samples wait 0.2 s for late commands: final on a loaded machine
    )
    assert run.record_code == 0, run.record_stderr
    assert run.node_code == 0, run.node_stderr
    assert 'late' not in run.node_stderr, run.node_stderr
    make(
        'replay',
        commands,
        '--out',
        replayed,
        *(arg for name, value in LOOP.items() for arg in ('--set', f'{name}={value}')),
    )
    live, offline = _readings(recorded), _readings(replayed)
    assert set(live) == set(offline) and len(offline) == 301
    stamps = sorted(offline)
    a = np.array([live[s] for s in stamps])
    b = np.array([offline[s] for s in stamps])
    np.testing.assert_array_equal(a, b)
    assert abs(b[-100:, 0].mean() - 100.0) < 1.0  # the step, read through the loop
    x_live, x_offline = _displacement(recorded), _displacement(replayed)
    x = np.array([x_live[s] for s in stamps])
    np.testing.assert_array_equal(x, np.array([x_offline[s] for s in stamps]))


def test_a_differential_live_run_records_both_plates_as_the_replay(tmp_path: Path) -> None:
    # The live chain of a differential device: record takes capacitance_opposite too, and
    # both plates equal the replay's on every stamp.
    commands, recorded, replayed = tmp_path / 'step', tmp_path / 'live', tmp_path / 'offline'
    make('scenario', 'step', '--out', commands, '--duration', '0.1')
    run = record_live_run(
        commands, recorded, env=isolated_env(new_domain()), sense_topology='differential'
    )
    assert run.record_code == 0, run.record_stderr
    assert run.node_code == 0, run.node_stderr
    make('replay', commands, '--out', replayed, '--set', 'sense_topology=differential')
    for topic in ('/capacitance', '/capacitance_opposite', '/displacement'):
        with BagReader(recorded) as reader:
            live = {
                s: (m.vector.x, m.vector.y, m.vector.z) for _, s, m in reader.messages([topic])
            }
        with BagReader(replayed) as reader:
            offline = {
                s: (m.vector.x, m.vector.y, m.vector.z) for _, s, m in reader.messages([topic])
            }
        assert set(live) == set(offline) and len(offline) == 101, topic
        stamps = sorted(offline)
        a = np.array([live[s] for s in stamps])
        b = np.array([offline[s] for s in stamps])
        assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b)), topic
    assert np.ptp(b[:, 0]) > 0.0  # the step moved x
