"""``design``: the paper from the shipped config, JSON keys, one-line errors."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from support import CONFIG, PYTHON

from mems_accel.cli import design

REQUIRED = (
    'stiffness_n_per_m',
    'proof_mass_kg',
    'damping_n_s_per_m',
    'natural_frequency_hz',
    'damping_ratio',
    'quality_factor',
    'sensitivity_m_per_mps2',
    'rest_gap_m',
    'rest_capacitance_f',
    'capacitance_sensitivity_f_per_m',
    'brownian_noise_mps2_per_rthz',
)


def _design(*args: str) -> subprocess.CompletedProcess[str]:
    script = Path(sys.executable).with_name('design')  # the console script pip installed
    return subprocess.run([str(script), *args], capture_output=True, text=True, timeout=60)


def test_design_json_shows_the_paper() -> None:
    done = _design('--params-file', str(CONFIG), '--json')
    assert done.returncode == 0, done.stderr
    figures = json.loads(done.stdout)
    assert list(figures) == ['x', 'y', 'z']
    for axis in figures.values():
        assert set(REQUIRED) <= set(axis)
    x = figures['x']
    assert x['stiffness_n_per_m'] == pytest.approx(0.0364, rel=5e-4)
    assert x['proof_mass_kg'] == pytest.approx(2.08e-11, rel=5e-4)
    assert x['natural_frequency_hz'] == pytest.approx(6658, abs=0.5)
    assert x['quality_factor'] is None
    assert x['damping_ratio'] == 0.0
    assert x['step_overshoot_ratio'] == 1.0
    assert x['sensitivity_m_per_mps2'] == pytest.approx(
        1 / (2 * math.pi * x['natural_frequency_hz']) ** 2, rel=1e-12
    )


def test_design_damped_case(capsys: pytest.CaptureFixture[str]) -> None:
    assert design.main(['--set', 'damping_n_s_per_m=1e-6', '--json']) == 0
    x = json.loads(capsys.readouterr().out)['x']
    assert x['damping_ratio'] == pytest.approx(0.575, abs=5e-4)
    assert x['quality_factor'] == pytest.approx(0.870, abs=5e-4)
    assert x['step_overshoot_ratio'] == pytest.approx(0.110, abs=5e-4)
    assert x['ramp_lag_s'] == pytest.approx(27.5e-6, rel=1e-3)
    assert x['brownian_noise_mps2_per_rthz'] == pytest.approx(6.19e-3, rel=1e-3)


def test_design_table_states_the_modelling_choices(capsys: pytest.CaptureFixture[str]) -> None:
    assert design.main([]) == 0
    out = capsys.readouterr().out
    assert 'natural frequency f_n' in out and '6657.9' in out
    assert 'eq. 8' in out and 'cantilever' in out and 'out of plane' in out


@pytest.mark.parametrize(
    ('args', 'reason'),
    [
        (['--set', 'nope=1'], 'design: error: nope: unknown parameter'),
        (['--set', 'beam_width_m=-1'], 'design: error: beam_width_m: -1 m is outside'),
        (['--params-file', '/nonexistent.yaml'], 'design: error: /nonexistent.yaml: cannot read'),
        (['--bogus'], 'design: error: unrecognized arguments: --bogus'),
    ],
)
def test_design_bad_input_exits_2_with_one_line(args: list[str], reason: str) -> None:
    done = _design(*args)
    assert done.returncode == 2
    assert done.stdout == ''
    assert done.stderr.startswith(reason)
    assert done.stderr.count('\n') == 1


def test_core_imports_without_rclpy() -> None:
    code = (
        'import sys\n'
        'import mems_accel, mems_accel.sensor, mems_accel.design, mems_accel.closed_form\n'
        'import mems_accel.live, mems_accel.trajectory, mems_accel.scenarios, mems_accel.bags\n'
        'import mems_accel.replay, mems_accel.analysis, mems_accel.ros.messages\n'
        'import mems_accel.cli.design, mems_accel.cli.scenario, mems_accel.cli.replay\n'
        'import mems_accel.cli.analyze\n'
        'assert "rclpy" not in sys.modules, sorted(m for m in sys.modules if "rcl" in m)\n'
    )
    done = subprocess.run([PYTHON, '-c', code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
