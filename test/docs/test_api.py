"""The Python API as the README shows it: the example runs and says what it claims."""

from __future__ import annotations

import doctest
import re
import warnings

import numpy as np
import pytest
from support import REPO

import mems_accel.sensor.offline
from mems_accel import CommandError, Commands, Sensor


def test_readme_example_runs(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(REPO)
    readme = (REPO / 'README.md').read_text(encoding='utf-8')
    blocks = re.findall(r'```python\n(.*?)```', readme, flags=re.S)
    assert blocks, 'the README has a python example'
    for block in blocks:
        exec(compile(block, 'README.md', 'exec'), {})


def test_module_doctest() -> None:
    failures, tried = doctest.testmod(mems_accel.sensor.offline)
    assert tried > 0 and failures == 0


def test_force_and_acceleration_add() -> None:
    sensor = Sensor.from_values({'damping_n_s_per_m': 1e-6})
    m = sensor.axes['x'].proof_mass_kg
    stamps = np.arange(0, 2_000_000, 10_000)
    accel = Commands([0], [[100.0, 0.0, 0.0]])
    force = Commands([0], [[100.0 * m, 0.0, 0.0]])
    both = sensor.simulate(stamps, accel_mps2=accel, force_n=force)
    doubled = sensor.simulate(stamps, accel_mps2=Commands([0], [[200.0, 0.0, 0.0]]))
    np.testing.assert_allclose(both.displacement_m, doubled.displacement_m, rtol=1e-12, atol=1e-25)
    model = sensor.axes['x']
    np.testing.assert_allclose(
        both.capacitance_f[:, 0], model.capacitance_f(both.displacement_m[:, 0]), rtol=1e-15
    )


def test_commands_take_effect_at_their_stamp() -> None:
    sensor = Sensor()
    result = sensor.simulate([0, 500, 1_000, 1_001], accel_mps2=Commands([1_000], [[1.0, 0, 0]]))
    assert result.displacement_m[:3, 0].tolist() == [0.0, 0.0, 0.0]
    assert result.displacement_m[3, 0] > 0.0


@pytest.mark.parametrize(
    ('commands', 'message'),
    [
        (Commands([0], [[float('nan'), 0.0, 0.0]]), 'command 0 is nan'),
        (Commands([0.5], [[1.0, 0.0, 0.0]]), 'integer nanoseconds'),
        (Commands([0, 1], [[1.0, 0.0, 0.0]]), 'must be 1-D of one length'),
        (Commands([0], [[1.0, 0.0]]), 'shape (N, 3)'),
    ],
)
def test_bad_commands_are_refused(commands: Commands, message: str) -> None:
    with pytest.raises(CommandError, match=re.escape(message)):
        Sensor().simulate([0, 1], accel_mps2=commands)


@pytest.mark.parametrize(
    ('hold', 'stream', 'values', 'message'),
    [
        # finite commands whose first-order-hold slope overflows (2e308 / 1e-4 s)
        ('foh', 'accel_mps2', [[1e308, 0, 0], [-1e308, 0, 0]], 'accel commands on x'),
        # a finite force whose F / m (what the closed forms use) overflows
        ('zoh', 'force_n', [[0, 0, 1e308], [0, 0, 1e300]], 'force commands on z'),
    ],
)
def test_commands_beyond_the_float_range_are_refused_without_a_numpy_warning(
    hold: str, stream: str, values: list[list[float]], message: str
) -> None:
    """Not NaN samples and a RuntimeWarning: one CommandError naming the stream and axis."""
    sensor = Sensor.from_values({'input_hold': hold})
    commands = Commands([0, 100_000], values)
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        with pytest.raises(CommandError, match=f'{message} give a non-finite input'):
            sensor.simulate(np.arange(0, 1_000_000, 100_000), **{stream: commands})
    # the same commands at 1e-306 of that (100 m/s^2, 100 N) are simulated, finite
    smaller = Commands([0, 100_000], np.asarray(values) * 1e-306)
    result = sensor.simulate(np.arange(0, 1_000_000, 100_000), **{stream: smaller})
    assert np.all(np.isfinite(result.displacement_m))


def test_bad_output_stamps_are_refused() -> None:
    with pytest.raises(CommandError, match='integer nanoseconds'):
        Sensor().simulate([0.0, 1.5])
    with pytest.raises(CommandError, match='before the simulation start'):
        Sensor().simulate([0, 10], accel_mps2=Commands([5], [[1.0, 0, 0]]), start_ns=5)


def test_the_api_honours_the_stops() -> None:
    sensor = Sensor()
    model = sensor.axes['z']
    accel = 1.5 * model.stop_m / model.sensitivity_m_per_mps2  # 1.5x the static travel on z
    stamps = np.arange(0, 3_000_000, 1_000)
    result = sensor.simulate(stamps, accel_mps2=Commands([0], [[0.0, 0.0, accel]]))
    assert result.displacement_m[:, 2].max() == model.stop_m
    assert len(result.contacts['z']) == 1 and result.contacts['x'] == ()
    assert np.all(np.isfinite(result.capacitance_f))
