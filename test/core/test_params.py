"""The parameter table: validation messages, YAML loading, defaults kept in one place."""

from __future__ import annotations

import re
from dataclasses import fields
from pathlib import Path

import pytest
from support import CONFIG, REPO

from mems_accel import MemsAccelError, NodeSettings, ParameterError, SensorParams
from mems_accel.config.params import (
    PARAMETERS,
    AxisOverrides,
    check_values,
    default_values,
    load_parameter_file,
    parse_assignments,
)


@pytest.mark.parametrize(
    ('values', 'message'),
    [
        (
            {'beam_lenght_m': 1e-4},
            'beam_lenght_m: unknown parameter (did you mean beam_length_m?)',
        ),
        ({'frame_id': 3}, 'frame_id: expected text, got 3'),
        ({'input_hold': 'cubic'}, "input_hold: 'cubic' is not one of zoh, foh"),
        ({'beam_width_m': 'wide'}, "beam_width_m: expected a number, got 'wide'"),
        ({'beam_width_m': True}, 'beam_width_m: expected a number, got True'),
        ({'beams_per_spring': 2.5}, 'beams_per_spring: expected a whole number, got 2.5'),
        ({'damping_n_s_per_m': float('nan')}, 'damping_n_s_per_m: must be finite, got nan'),
        ({'rest_gap_m': float('inf')}, 'rest_gap_m: must be finite, got inf'),
        ({'beam_length_m': -1e-4}, 'beam_length_m: -0.0001 m is outside [1e-07, 0.01]'),
        ({'beams_per_spring': 0}, 'beams_per_spring: 0 is outside [1, 1000]'),
        (
            {'z.damping_n_s_per_m': -0.5},
            'z.damping_n_s_per_m: -0.5 N s/m is outside [0, 1], -1 = inherit',
        ),
        ({'output_rate_hz': 0.0}, 'output_rate_hz: 0 Hz is outside [1, 10000]'),
    ],
)
def test_every_value_error_names_the_parameter(values: dict[str, object], message: str) -> None:
    with pytest.raises(ParameterError) as caught:
        check_values(values)
    assert str(caught.value) == message
    assert caught.value.name == next(iter(values))


def test_sentinels_mean_inherit() -> None:
    checked = check_values({'x.stiffness_n_per_m': 0.0, 'x.damping_n_s_per_m': -1.0})
    assert SensorParams.from_values(checked).x == AxisOverrides()
    with pytest.raises(ParameterError, match=r'x\.stiffness_n_per_m: 0 means "inherit"'):
        SensorParams(x=AxisOverrides(stiffness_n_per_m=0.0))


def test_dataclass_checks_its_values() -> None:
    with pytest.raises(ParameterError, match='beam_width_m: -3e-06 m is outside'):
        SensorParams(beam_width_m=-3e-6)
    with pytest.raises(ParameterError, match='frame_id: expected text'):
        NodeSettings(frame_id=1)  # type: ignore[arg-type]


def test_assignments() -> None:
    assert parse_assignments(['beams_per_spring=4', 'z.rest_gap_m=3e-6', 'input_hold=foh']) == {
        'beams_per_spring': 4,
        'z.rest_gap_m': 3e-6,
        'input_hold': 'foh',
    }
    with pytest.raises(ParameterError, match='damping_n_s_per_m: expected NAME=VALUE'):
        parse_assignments(['damping_n_s_per_m'])
    with pytest.raises(ParameterError, match='=1: expected NAME=VALUE'):
        parse_assignments(['=1'])


def test_defaults_are_one_table() -> None:
    params = SensorParams()
    values = params.to_values()
    for name, value in values.items():
        assert value == PARAMETERS[name].default, name
    node = NodeSettings()
    for item in fields(node):
        assert getattr(node, item.name) == PARAMETERS[item.name].default
    assert set(values) | {f.name for f in fields(node)} == set(PARAMETERS)


def test_shipped_config_is_the_defaults() -> None:
    assert load_parameter_file(CONFIG) == default_values()


def test_round_trip_through_flat_values() -> None:
    params = SensorParams.from_values({'damping_n_s_per_m': 1e-6, 'z.rest_gap_m': 3e-6})
    assert SensorParams.from_values(params.to_values()) == params
    assert params.with_values({'z.rest_gap_m': 0.0}).z == AxisOverrides()


@pytest.mark.parametrize(
    ('text', 'message'),
    [
        ('mems_accel: [1, 2', 'not valid YAML'),
        ('- 1\n- 2\n', 'expected a mapping with the node name at the top'),
        ('other_node:\n  ros__parameters: {}\n', 'no section for /mems_accel: has /other_node'),
        ('mems_accel:\n  ros__parameters:\n    nope: 1\n', 'nope: unknown parameter'),
        (
            'mems_accel:\n  ros__parameters:\n    z:\n      rest_gap_m: -1.0\n',
            'z.rest_gap_m: -1 m is outside',
        ),
    ],
)
def test_bad_parameter_files(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / 'params.yaml'
    path.write_text(text)
    with pytest.raises(MemsAccelError, match=message):
        load_parameter_file(path)


def test_parameter_file_layouts(tmp_path: Path) -> None:
    path = tmp_path / 'params.yaml'
    path.write_text(
        '/**:\n  ros__parameters:\n    youngs_modulus_pa: 70e9\n    z:\n      rest_gap_m: 3.0e-6\n'
    )
    assert load_parameter_file(path) == {'youngs_modulus_pa': 70e9, 'z.rest_gap_m': 3e-6}
    with pytest.raises(MemsAccelError, match='cannot read'):
        load_parameter_file(tmp_path / 'missing.yaml')


def test_docs_document_every_parameter() -> None:
    readme = (REPO / 'docs' / 'node.md').read_text(encoding='utf-8')
    rows = {
        line.split('|')[1].strip().strip('`'): [cell.strip() for cell in line.split('|')]
        for line in readme.splitlines()
        if line.startswith('| `')
    }
    for name, spec in PARAMETERS.items():
        row = rows.get(re.sub(r'^[xyz]\.', 'AXIS.', name))
        assert row is not None, f'{name} is not in the parameter table of docs/node.md'
        _, _, unit, default, allowed, runtime, _, _ = row
        assert runtime == ('yes' if spec.runtime else '-'), name
        assert unit == (spec.unit or '-'), name
        assert allowed == spec.describe_range(), name
        if spec.kind is bool:
            shown: object = default == 'true'
        elif spec.kind is tuple:  # an array: [a, b, c]
            shown = tuple(float(item) for item in default.strip('[]').split(','))
        else:
            shown = default if spec.kind is str else spec.kind(float(default))
        assert shown == spec.default, name


def test_array_parameters_are_stored_as_tuples_of_floats_however_given() -> None:
    """Built directly (the Python API), an array parameter is converted as from_values does:
    a list or an 'a,b,c' text becomes a tuple of floats, equal to and hashed as the same."""
    given = SensorParams(
        misalignment_rad=[0.01, 0, 0], cross_axis_sensitivity='1,0,0,0,1,0,0,0,1.01'
    )
    same = SensorParams.from_values(
        {
            'misalignment_rad': (0.01, 0.0, 0.0),
            'cross_axis_sensitivity': (1, 0, 0, 0, 1, 0, 0, 0, 1.01),
        }
    )
    assert given.misalignment_rad == (0.01, 0.0, 0.0)
    assert all(type(v) is float for v in given.cross_axis_sensitivity)
    assert given == same and hash(given) == hash(same)


def test_the_bounds_a_range_prints_are_accepted() -> None:
    """Each numeric range's printed bounds, typed back, are inside it (2 pi is not 6.28319)."""
    from mems_accel.config.params import PARAMETERS

    checked = 0
    for spec in PARAMETERS.values():
        text = spec.describe_range()
        found = re.search(r'\[([^,\]]+), ([^\]]+)\]', text)
        if spec.kind not in (float, tuple) or found is None:
            continue
        for bound in found.groups():
            value = float(bound)
            spec.check((value,) * spec.length if spec.kind is tuple else value)
            checked += 1
    assert checked > 20
