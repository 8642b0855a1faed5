"""Overrides the node does not declare: an unknown name stops it (exit 2, one line with a
did-you-mean, the line the offline tools give); rclpy's own names start it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from ros_support import NodeProcess, graph, isolated_env, new_domain

from mems_accel.config.params import load_parameter_file
from mems_accel.errors import ParameterError


def _refused(ros_args: list[str]) -> str:
    """The node's stderr when it refuses to start (asserting exit 2 and one line)."""
    node = subprocess.run(
        [str(Path(sys.executable).with_name('sensor_node')), '--ros-args', *ros_args],
        env=isolated_env(new_domain()),
        capture_output=True,
        text=True,
        timeout=600,  # it exits by itself; a hang guard (a start-up took over 2 min at load 25)
    )
    assert node.returncode == 2, node.stderr
    lines = node.stderr.strip().splitlines()
    assert len(lines) == 1, node.stderr
    return lines[0]


def _file(tmp_path: Path, body: str, name: str = 'p.yaml') -> Path:
    path = tmp_path / name
    path.write_text(body)
    return path


def test_an_unknown_dash_p_is_refused() -> None:
    assert _refused(['-p', 'bogus:=1.0']) == 'sensor_node: error: bogus: unknown parameter'
    assert _refused(['-p', 'dampng_n_s_per_m:=1e-6']) == (
        'sensor_node: error: dampng_n_s_per_m: unknown parameter (did you mean damping_n_s_per_m?)'
    )


def test_a_misspelled_file_key_is_refused_as_the_offline_tools_refuse_it(tmp_path: Path) -> None:
    path = _file(
        tmp_path, 'mems_accel:\n  ros__parameters:\n    x:\n      dampng_n_s_per_m: 0.5\n'
    )
    line = _refused(['--params-file', str(path)])
    with pytest.raises(ParameterError) as offline:
        load_parameter_file(path)
    assert line == f'sensor_node: error: {offline.value}'
    assert line == (
        'sensor_node: error: x.dampng_n_s_per_m: unknown parameter '
        '(did you mean x.damping_n_s_per_m?)'
    )
    design = subprocess.run(
        [str(Path(sys.executable).with_name('design')), '--params-file', str(path)],
        capture_output=True,
        text=True,
        timeout=600,  # a hang guard
    )
    assert design.returncode == 2
    assert design.stderr.strip() == f'design: error: {offline.value}'


def test_a_bad_qos_override_value_is_one_line() -> None:
    name = 'qos_overrides./accel_cmd.subscription.reliability'
    assert _refused(['-p', f'{name}:=sometimes']) == (
        f"sensor_node: error: {name}: 'sometimes' is not one of reliable, best_effort, "
        'system_default, best_available'
    )
    depth = 'qos_overrides./accel_cmd.subscription.depth'
    assert _refused(['-p', f'{depth}:=-3']) == (
        f'sensor_node: error: {depth}: -3 is not an integer >= 0'
    )


def test_rclpy_own_parameters_start_the_node_and_an_executable_section_is_reported(
    tmp_path: Path,
) -> None:
    path = _file(
        tmp_path,
        '/**:\n  ros__parameters:\n    use_sim_time: false\n'
        '    start_type_description_service: true\n'
        '    qos_overrides:\n      /accel_cmd:\n        subscription:\n          depth: 50\n'
        '/sensor_node:\n  ros__parameters:\n    noise_seed: 3\n',
    )
    domain = new_domain()
    node = NodeProcess(
        domain,
        ['--params-file', str(path), '-p', 'qos_overrides./displacement.publisher.depth:=20'],
    )
    try:
        with graph(domain) as probe:
            assert probe.spin_until(
                lambda: (
                    node.process.poll() is None
                    and bool(probe.node.get_publishers_info_by_topic('/displacement'))
                ),
                timeout=60.0,
            ), node.stop()
    finally:
        code, _, err = node.stop()
    assert code == 0, err
    assert (
        f'sensor_node: warning: {path}: section /sensor_node is ignored: sensor_node is the '
        'executable, the node is named mems_accel (use mems_accel or /**)'
    ) in err.splitlines()
