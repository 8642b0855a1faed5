"""One YAML reader for every file: a size limit, no aliases, numbers as YAML 1.2 and rcl read them.

The alias bomb here (10 levels of 10 aliases: 10**10 leaves once expanded) is refused at its
first ``*``: the tests show that nothing is built (the constructor, and for a bag rosbags'
reader, are never reached), so the refusal takes the parse of two lines whatever the machine.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml
from ros_support import NodeProcess, new_domain
from support import call

from mems_accel.campaign.spec import SpecError, load_spec, read_spec
from mems_accel.config.params import load_parameter_file
from mems_accel.config.yaml_files import (
    MAX_YAML_BYTES,
    YamlFileError,
    check_yaml,
    load_yaml,
)
from mems_accel.errors import MemsAccelError
from mems_accel.io import bags
from mems_accel.io.bags import reader as bag_reader

LEVELS = 10


def _bomb(top: str = '') -> str:
    """``a0`` a list of 10 items, each ``aN`` a list of 10 ``*aN-1``: 10**10 leaves."""
    lines = [f'a0: &a0 [{", ".join(["x"] * 10)}]']
    for level in range(1, LEVELS + 1):
        lines.append(f'a{level}: &a{level} [{", ".join([f"*a{level - 1}"] * 10)}]')
    body = '\n'.join(lines) + '\n'
    if not top:
        return body
    return f'{top}:\n' + ''.join(f'  {line}\n' for line in body.splitlines())


@pytest.fixture
def no_building(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail the test if PyYAML builds any value (the bomb must stop before)."""

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError('a value was built from a file with an alias')

    monkeypatch.setattr(yaml.constructor.BaseConstructor, 'construct_document', refuse)


def test_an_alias_is_refused_at_the_first_one_before_anything_is_built(
    tmp_path: Path, no_building: None
) -> None:
    path = tmp_path / 'bomb.yaml'
    path.write_text(_bomb())
    for read in (load_yaml, check_yaml):
        with pytest.raises(YamlFileError) as caught:
            read(path)
        assert str(caught.value) == (
            f'{path}: line 2: Will not support aliasing (*a0), as rcl: write the value out'
        )


def test_an_anchor_without_an_alias_is_taken_as_rcl_takes_it(tmp_path: Path) -> None:
    path = tmp_path / 'anchor.yaml'
    path.write_text('a: &name 1.5\nb: 2\n')
    assert load_yaml(path) == {'a': 1.5, 'b': 2}


def test_a_merge_key_is_an_alias(tmp_path: Path) -> None:
    path = tmp_path / 'merge.yaml'
    path.write_text('base: &b {x: 1}\nmore:\n  <<: *b\n  y: 2\n')
    with pytest.raises(YamlFileError, match='line 3: Will not support aliasing'):
        load_yaml(path)


def test_the_size_limit(tmp_path: Path) -> None:
    path = tmp_path / 'big.yaml'
    tail = 'a: 1\n'
    line = '#' * 99 + '\n'  # comments: the parser skips them quickly
    count, rest = divmod(MAX_YAML_BYTES - len(tail), len(line))
    path.write_text(line * count + '#' * (rest - 1) + '\n' + tail)
    assert path.stat().st_size == MAX_YAML_BYTES
    assert load_yaml(path) == {'a': 1}
    check_yaml(path)
    with path.open('a') as file:
        file.write('\n')
    for read in (load_yaml, check_yaml):
        with pytest.raises(YamlFileError) as caught:
            read(path)
        assert str(caught.value) == (
            f'{path}: larger than {MAX_YAML_BYTES} bytes, the most a YAML file may have here'
        )
    assert MAX_YAML_BYTES == 1024 * 1024


def test_an_endless_file_is_read_only_up_to_the_limit() -> None:
    with pytest.raises(YamlFileError, match='larger than'):
        load_yaml('/dev/zero')


@pytest.mark.parametrize(
    ('text', 'value'),
    [
        ('9.0e4', 9.0e4),
        ('1e-6', 1e-6),
        ('.5', 0.5),
        ('1E3', 1000.0),
        ('-2.5E+2', -250.0),
        ('1.', 1.0),
        ('.inf', math.inf),
        ('-.Inf', -math.inf),
        ('7', 7),
        ('010', 10),  # 1.2: decimal (1.1: octal 8)
        ('0o10', 8),
        ('0x1f', 31),
        ('true', True),
        ('False', False),
        ('yes', 'yes'),  # 1.1: a bool
        ('on', 'on'),
        ('2001-12-14', '2001-12-14'),  # 1.1: a date
        ('1_000', '1_000'),
        ('~', None),
        ('null', None),
        ("'1e-6'", '1e-6'),
    ],
)
def test_scalars_follow_the_yaml_1_2_core_schema(tmp_path: Path, text: str, value: object) -> None:
    path = tmp_path / 'scalar.yaml'
    path.write_text(f'v: {text}\n')
    found = load_yaml(path)['v']
    assert type(found) is type(value)
    assert found == value
    if text in ('9.0e4', '1e-6'):  # what PyYAML's own loader (YAML 1.1) makes of them
        assert yaml.safe_load(f'v: {text}')['v'] == text


def test_a_nan(tmp_path: Path) -> None:
    path = tmp_path / 'nan.yaml'
    path.write_text('v: .NaN\n')
    assert math.isnan(load_yaml(path)['v'])


def test_errors_are_one_line(tmp_path: Path) -> None:
    path = tmp_path / 'bad.yaml'
    path.write_text('a: [1, 2\n')
    with pytest.raises(YamlFileError) as caught:
        load_yaml(path)
    assert '\n' not in str(caught.value)
    assert str(caught.value).startswith(f'{path}: not valid YAML: while parsing a flow sequence')
    path.write_bytes(b'a: \xff\n')
    with pytest.raises(YamlFileError, match=r'not UTF-8 text \(byte 3\): not YAML'):
        load_yaml(path)
    with pytest.raises(YamlFileError, match='cannot read: No such file'):
        load_yaml(tmp_path / 'missing.yaml')
    assert issubclass(YamlFileError, MemsAccelError)


# Where the package reads YAML: a parameter file, a campaign spec, a bag's metadata.yaml.

_NUMBERS = (
    'ambient_pressure_pa: 9.0e4\n'
    'damping_n_s_per_m: 1e-6\n'
    'contact_restitution: .5\n'
    'readout_cutoff_hz: 1E3\n'
)


def test_a_parameter_file_reads_yaml_1_2_numbers_as_doubles(tmp_path: Path) -> None:
    path = tmp_path / 'numbers.yaml'
    body = ''.join(f'    {line}\n' for line in _NUMBERS.splitlines())
    path.write_text(f'mems_accel:\n  ros__parameters:\n{body}')
    assert load_parameter_file(path) == {
        'ambient_pressure_pa': 9.0e4,
        'damping_n_s_per_m': 1e-6,
        'contact_restitution': 0.5,
        'readout_cutoff_hz': 1000.0,
    }


def test_a_campaign_spec_reads_yaml_1_2_numbers_as_floats(tmp_path: Path) -> None:
    spec = tmp_path / 'spec.yaml'
    parameters = ''.join(f'  {line}\n' for line in _NUMBERS.splitlines())
    spec.write_text(
        'runs: 2\nseed: 1\nrate_hz: 2.0e4\n'
        f'parameters:\n{parameters}'
        'input: {scenario: step, amplitude: 1e2, duration: .02, onset_s: 5E-3}\n'
        'dispersions:\n'
        '  beam_width_m: {normal: {sigma: 1.0e-7}}\n'
        '  sense_voltage_v: {uniform: {low: 0.0, high: 1E-1}}\n'
    )
    plan = load_spec(spec)
    assert plan.rate_hz == 2.0e4
    assert plan.base['ambient_pressure_pa'] == 9.0e4
    assert plan.base['damping_n_s_per_m'] == 1e-6
    assert plan.base['contact_restitution'] == 0.5
    assert plan.base['readout_cutoff_hz'] == 1000.0
    assert plan.scenario is not None
    assert plan.scenario[1]['amplitude'] == 100.0
    assert plan.scenario[1]['duration_s'] == 0.02
    assert plan.scenario[1]['onset_s'] == 0.005
    (width, voltage) = plan.dispersions
    assert (width.a, width.b) == (3.0e-6, 1.0e-7)
    assert (voltage.a, voltage.b) == (0.0, 0.1)
    assert read_spec(spec)['dispersions']['sense_voltage_v'] == {
        'uniform': {'low': 0.0, 'high': 0.1}
    }


def test_the_design_tool_refuses_the_bomb(
    tmp_path: Path, capfd: pytest.CaptureFixture[str], no_building: None
) -> None:
    path = tmp_path / 'bomb.yaml'
    path.write_text('mems_accel:\n  ros__parameters:\n' + _bomb('    x'))
    done = call(capfd, 'design', '--params-file', path, '--json')
    assert done.returncode == 2
    assert done.stderr == (
        f'design: error: {path}: line 5: Will not support aliasing (*a0), as rcl: write the '
        'value out\n'
    )


def test_replay_refuses_a_bomb_as_its_params_file(
    tmp_path: Path, capfd: pytest.CaptureFixture[str], no_building: None
) -> None:
    path = tmp_path / 'bomb.yaml'
    path.write_text('/**:\n  ros__parameters:\n' + _bomb('    y'))
    done = call(
        capfd, 'replay', tmp_path / 'any_bag', '--params-file', path, '--out', tmp_path / 'o'
    )
    assert done.returncode == 2
    assert done.stderr.count('\n') == 1
    assert 'Will not support aliasing (*a0)' in done.stderr, done.stderr
    assert not (tmp_path / 'o').exists()


def test_campaign_refuses_a_bomb_as_its_spec(
    tmp_path: Path, capfd: pytest.CaptureFixture[str], no_building: None
) -> None:
    path = tmp_path / 'spec.yaml'
    path.write_text(_bomb())
    done = call(capfd, 'campaign', path, '--out', tmp_path / 'out')
    assert done.returncode == 2
    assert done.stderr == (
        f'campaign: error: {path}: line 2: Will not support aliasing (*a0), as rcl: write the '
        'value out\n'
    )
    assert not (tmp_path / 'out').exists()
    with pytest.raises(SpecError, match='Will not support aliasing'):
        load_spec(path)


def test_a_bag_whose_metadata_is_a_bomb_is_refused_before_rosbags_reads_it(
    tmp_path: Path, capfd: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    bag = tmp_path / 'bag'
    bag.mkdir()
    (bag / 'metadata.yaml').write_text(_bomb('rosbag2_bagfile_information'))

    def unreachable(*args: object, **kwargs: object) -> None:
        raise AssertionError('rosbags read a metadata.yaml with an alias')

    monkeypatch.setattr(bag_reader, 'Reader', unreachable)
    with pytest.raises(bags.BagError) as caught:
        bags.BagReader(bag)
    assert str(caught.value) == (
        f'{bag}: not a readable bag: {bag}/metadata.yaml: line 3: Will not support aliasing '
        '(*a0), as rcl: write the value out'
    )
    done = call(capfd, 'analyze', bag)
    assert done.returncode == 2
    assert 'Will not support aliasing (*a0)' in done.stderr, done.stderr


def test_a_bag_whose_metadata_is_too_large_is_refused(tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    bag.mkdir()
    with (bag / 'metadata.yaml').open('w') as file:
        file.write('#' * (MAX_YAML_BYTES + 1))
    with pytest.raises(bags.BagError, match=f'larger than {MAX_YAML_BYTES} bytes'):
        bags.BagReader(bag)


def test_the_node_refuses_an_alias_as_the_offline_tools_do(tmp_path: Path) -> None:
    """rcl's own parser on the same file: the node does not start (rcl's message)."""
    path = tmp_path / 'alias.yaml'
    path.write_text(
        'mems_accel:\n  ros__parameters:\n    a: &v 1.0e-6\n    damping_n_s_per_m: *v\n'
    )
    with pytest.raises(MemsAccelError, match='line 4: Will not support aliasing'):
        load_parameter_file(path)
    node = NodeProcess(new_domain(), ['--params-file', str(path)])
    node.process.wait(timeout=600.0)  # it stops by itself: no signal is sent (a hang guard)
    code, _, err = node.stop()
    assert code != 0
    assert 'Will not support aliasing at line 4' in err, err


def test_no_other_yaml_reader_in_the_package() -> None:
    """Every read goes through mems_accel.config.yaml_files (writing YAML is elsewhere)."""
    package = Path(__file__).resolve().parents[2] / 'mems_accel'
    readers = ('yaml.safe_load', 'yaml.load(', 'yaml.full_load', 'yaml.unsafe_load', 'YAML(')
    found = []
    for path in sorted(package.rglob('*.py')):
        if path.name == 'yaml_files.py':
            continue
        text = path.read_text()
        found += [f'{path.name}: {reader}' for reader in readers if reader in text]
    assert found == []
