"""Campaigns: a width spread on the local cluster, against independent physics and design.

One 16-run campaign (200 kHz, 20 ms steps: 4,001 samples a run) runs once on a local Dask
cluster of 2 processes through the CLI; the other tests read it, re-make one of its cases,
resume it, and send it again through a real ``dask scheduler`` with two ``dask worker``s.
"""

from __future__ import annotations

import ast
import csv
import json
import math
import os
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy import stats
from support import BIN, REPO

from mems_accel.campaign import SpecError, parse_spec, run_campaign, run_case
from mems_accel.cli import campaign as cli
from mems_accel.cli import design, scenario

distributed = pytest.importorskip('distributed')

SPEC = """\
runs: 16
seed: 7
rate_hz: 200000
input: {scenario: step, amplitude: 100, duration: 0.02}
parameters: {damping_n_s_per_m: 1.0e-6}
dispersions:
  beam_width_m: {normal: {sigma: 1.0e-7}}
limits: {x.overshoot_ratio: {max: 0.12}}
"""
WIDTH_SIGMA_M = 1.0e-7
#: The paper's device (REFERENCE.md), written out here, not taken from the package.
E_PA, RHO, T_M, L_M, N_BEAMS, SIDE_M = 70e9, 2700.0, 0.77e-6, 100e-6, 10, 100e-6


def natural_frequency_hz(width_m: float) -> float:
    """f_n = sqrt(k/m) / 2 pi: k = 3 E (t w^3/12) / (n L^3) (eqs. 4, 5, 8), m = rho a^2 t."""
    k = 3.0 * E_PA * (T_M * width_m**3 / 12.0) / (N_BEAMS * L_M**3)
    m = RHO * SIDE_M**2 * T_M
    return math.sqrt(k / m) / (2.0 * math.pi)


def read_rows(folder: Path) -> list[dict[str, str]]:
    with (folder / 'runs.csv').open(newline='') as handle:
        return list(csv.DictReader(handle))


@pytest.fixture(scope='module')
def spec_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp('spec') / 'width.yaml'
    path.write_text(SPEC)
    return path


@pytest.fixture(scope='module')
def local(spec_file: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The 16-run campaign on a local cluster of 2 worker processes, through the CLI."""
    out = tmp_path_factory.mktemp('local') / 'campaign'
    assert cli.main([str(spec_file), '--out', str(out), '--workers', '2']) == 0
    return out


@pytest.fixture(scope='module')
def client() -> Iterator[object]:
    """An in-process client (threads): cheap, for the tests that need a second campaign."""
    with distributed.Client(
        processes=False, n_workers=1, threads_per_worker=2, dashboard_address='127.0.0.1:0'
    ) as made:
        yield made


def test_rows_and_natural_frequency(local: Path) -> None:
    """16 rows; each row's measured f_n is sqrt(k/m) of its own width to 0.5 %.

    The measurement (first peak and overshoot of the sampled step response, analysis.runs)
    reads 0.15-0.2 % low at 30 samples per period; 0.5 % would miss a width off by 0.35 %.
    """
    rows = read_rows(local)
    assert [int(r['case']) for r in rows] == list(range(16))
    assert {r['status'] for r in rows} == {'ok'}
    assert len({r['seed'] for r in rows}) == 16
    widths = np.array([float(r['beam_width_m']) for r in rows])
    assert np.ptp(widths) > WIDTH_SIGMA_M  # the width was dispersed
    for row, width in zip(rows, widths, strict=True):
        expected = natural_frequency_hz(width)
        measured = float(row['x.measured_natural_frequency_hz'])
        assert measured == pytest.approx(expected, rel=5e-3), row['case']
        assert float(row['x.natural_frequency_hz']) == pytest.approx(expected, rel=1e-9)
    overshoot = np.array([float(r['x.overshoot_ratio']) for r in rows])
    assert 0 < np.count_nonzero(overshoot <= 0.12) < 16  # the limit cuts the population
    saved = json.loads((local / 'campaign.json').read_text())
    assert saved['summary']['yield'] == pytest.approx(np.mean(overshoot <= 0.12), abs=1e-12)
    assert saved['entropy'] == '7'
    assert saved['timings']['ran'] == 16
    summary = (local / 'summary.md').read_text()
    assert '| x.measured_natural_frequency_hz | 16 |' in summary
    for figure in ('ensemble', 'scatter', 'hist_x.measured_natural_frequency_hz'):
        assert (local / 'figures' / f'{figure}.png').stat().st_size > 1000


def test_statistics_match_design_monte_carlo(
    local: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Mean and std of f_n over the 16 runs against ``design --monte-carlo`` (4000 devices).

    Mean: within 3 standard errors of the difference, sqrt(s1^2/16 + s2^2/4000), plus the
    measurement's 0.2 % for the measured f_n. Std: the ratio inside the two-sided 99.8 %
    interval of a chi-square with 15 degrees of freedom.
    """
    assert (
        design.main(
            [
                '--set',
                'damping_n_s_per_m=1e-6',
                '--monte-carlo',
                '4000',
                '--seed',
                '1',
                '--width-sigma-m',
                str(WIDTH_SIGMA_M),
                '--thickness-sigma-m',
                '0',
                '--gap-sigma-m',
                '0',
                '--json',
            ]
        )
        == 0
    )
    reference = json.loads(capsys.readouterr().out)['x']['monte_carlo']['natural_frequency_hz']
    rows = read_rows(local)
    low, high = (math.sqrt(stats.chi2.ppf(q, 15) / 15) for q in (0.001, 0.999))
    for column, bias in (
        ('x.natural_frequency_hz', 0.0),
        ('x.measured_natural_frequency_hz', 2e-3),
    ):
        values = np.array([float(r[column]) for r in rows])
        error = math.sqrt(values.var(ddof=1) / 16 + reference['std'] ** 2 / 4000)
        tolerance = 3.0 * error + bias * reference['mean']
        assert abs(values.mean() - reference['mean']) <= tolerance, column
        assert low <= values.std(ddof=1) / reference['std'] <= high, column


def test_rerun_of_one_case_equals_its_row(local: Path, tmp_path: Path) -> None:
    """``--rerun DIR --case 5 --retain bags``: the same row, every digit, and the run's bag."""
    out = tmp_path / 'again'
    argv = ['--rerun', str(local), '--case', '5', '--out', str(out), '--retain', 'bags']
    assert cli.main(argv) == 0
    (row,) = read_rows(out)
    assert row == read_rows(local)[5]
    assert (out / 'bags' / 'case_00005' / 'metadata.yaml').exists()


def test_resume_runs_only_the_missing_cases(local: Path, tmp_path: Path, client: object) -> None:
    """A copy of the campaign with 3 case files removed: 3 runs, the same table."""
    out = tmp_path / 'resumed'
    subprocess.run(['cp', '-r', str(local), str(out)], check=True)
    for case in (2, 9, 15):
        (out / 'cases' / f'{case:05d}.json').unlink()
    (out / 'runs.csv').unlink()
    plan = parse_spec(yaml.safe_load(SPEC))
    result = run_campaign(plan, out, client=client)  # type: ignore[arg-type]
    assert (result.ran, result.skipped) == (3, 13)
    assert (out / 'runs.csv').read_text() == (local / 'runs.csv').read_text()


def test_a_failing_run_is_a_row_and_the_rest_complete(tmp_path: Path, client: object) -> None:
    """A grid with a width the beam formulas refuse (L/w = 2): those runs are error rows."""
    plan = parse_spec(
        {
            'runs': 2,
            'seed': 3,
            'rate_hz': 200000,
            'input': {'scenario': 'step', 'amplitude': 100, 'duration': 0.01, 'onset_s': 0.002},
            'parameters': {'damping_n_s_per_m': 1e-6},
            'dispersions': {'beam_width_m': {'grid': [3e-6, 5e-5]}},
        }
    )
    result = run_campaign(plan, tmp_path / 'grid', client=client)  # type: ignore[arg-type]
    rows = read_rows(tmp_path / 'grid')
    assert [(r['beam_width_m'], r['status']) for r in rows] == [
        ('3e-06', 'ok'),
        ('3e-06', 'ok'),
        ('5e-05', 'error'),
        ('5e-05', 'error'),
    ]
    assert all('slender' in r['error'] for r in rows[2:])
    assert all(r['x.measured_natural_frequency_hz'] == '' for r in rows[2:])
    expected = natural_frequency_hz(3e-6)
    for row in rows[:2]:
        assert float(row['x.measured_natural_frequency_hz']) == pytest.approx(expected, rel=5e-3)
    assert (result.summary['ok'], result.summary['failed']) == (2, 2)
    summary = (tmp_path / 'grid' / 'summary.md').read_text()
    assert '2 runs: ' not in summary and '4 runs: 2 ok, 2 failed' in summary
    assert f'- case 2: {rows[2]["error"]}' in summary


WIDTH = 'dispersions.beam_width_m'


@pytest.mark.parametrize(
    ('change', 'key'),
    [
        ({'run': 3}, 'run'),
        ({'runs': 0}, 'runs'),
        ({'rate_hz': -1}, 'rate_hz'),
        ({'parameters': {'beam_widht_m': 3e-6}}, 'parameters'),
        (
            {'dispersions': {'beam_widht_m': {'normal': {'sigma': 1e-7}}}},
            'dispersions.beam_widht_m',
        ),
        (
            {'dispersions': {'beam_width_m': {'normal': {}}}},
            'dispersions.beam_width_m.normal.sigma',
        ),
        ({'dispersions': {'beam_width_m': {'gauss': {}}}}, 'dispersions.beam_width_m.gauss'),
        (
            {'dispersions': {'beam_width_m': {'uniform': {'low': 3e-6, 'high': 2e-6}}}},
            'dispersions.beam_width_m.uniform',
        ),
        (
            {'dispersions': {'beam_width_m': {'grid': [3e-6, -1.0]}}},
            'dispersions.beam_width_m.grid',
        ),
        ({'dispersions': {'adc_bits': {'normal': {'sigma': 1}}}}, 'dispersions.adc_bits.normal'),
        ({'input': {'scenario': 'stepp'}}, 'input.scenario'),
        ({'input': {'scenario': 'step', 'amplitud': 1.0}}, 'input.amplitud'),
        ({'input': {'scenario': 'step', 'duration': -1.0}}, 'input.duration'),
        ({'limits': {'overshoot_ratio': {'max': 1}}}, 'limits.overshoot_ratio'),
        ({'max_samples': 10}, 'max_samples'),
    ],
)
def test_a_bad_spec_is_refused_naming_the_key(
    change: dict[str, object], key: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Refused before anything runs: a one-line error naming the key, no folder made."""
    spec = {**yaml.safe_load(SPEC), **change}
    with pytest.raises(SpecError) as caught:
        parse_spec(spec)
    assert caught.value.key == key
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(spec))
    assert cli.main([str(path), '--out', str(tmp_path / 'out')]) == 2
    error = capsys.readouterr().err
    assert error.startswith(f'campaign: error: {key}: ') and error.count('\n') == 1
    assert not (tmp_path / 'out').exists()


def test_only_the_engine_imports_dask() -> None:
    """The node and every other tool run without Dask installed."""
    importers = []
    for path in sorted((REPO / 'mems_accel').rglob('*.py')):
        for node in ast.walk(ast.parse(path.read_text())):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or '']
                if isinstance(node, ast.ImportFrom)
                else []
            )
            if any(n.split('.')[0] in ('dask', 'distributed') for n in names):
                importers.append(path.relative_to(REPO).as_posix())
    assert sorted(set(importers)) == ['mems_accel/campaign/engine.py']


def _start(*args: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [str(BIN / 'dask'), *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )


def test_a_running_scheduler_gives_identical_rows(
    local: Path, spec_file: Path, tmp_path: Path
) -> None:
    """``dask scheduler`` + two ``dask worker`` processes on localhost: the same runs.csv."""
    address_file = tmp_path / 'scheduler.json'
    processes = [
        _start(
            'scheduler',
            '--host',
            '127.0.0.1',
            '--port',
            '0',  # the system picks a free port; the file tells it
            '--no-dashboard',
            '--scheduler-file',
            str(address_file),
        )
    ]
    try:
        deadline = time.monotonic() + 600  # a hang guard: dask's imports take long under load
        while not address_file.exists() or not address_file.read_text().strip():
            assert time.monotonic() < deadline, 'the scheduler never wrote its address'
            assert processes[0].poll() is None, 'the scheduler exited'
            time.sleep(0.1)
        address = json.loads(address_file.read_text())['address']
        for _ in range(2):
            processes.append(
                _start(
                    'worker',
                    address,
                    '--nthreads',
                    '1',
                    '--nworkers',
                    '1',
                    '--no-dashboard',
                    '--local-directory',
                    str(tmp_path),
                )
            )
        with distributed.Client(address, timeout='60s') as probe:
            probe.wait_for_workers(2, timeout=600)  # a hang guard, as above
        out = tmp_path / 'remote'
        assert cli.main([str(spec_file), '--out', str(out), '--scheduler', address]) == 0
        assert (out / 'runs.csv').read_text() == (local / 'runs.csv').read_text()
        saved = json.loads((out / 'campaign.json').read_text())
        assert saved['timings']['scheduler'] == address
        assert saved['timings']['worker_threads'] == 2
    finally:
        for process in reversed(processes):
            process.terminate()
        for process in processes:
            try:
                process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


def test_a_command_bag_input_gives_the_scenario_rows(tmp_path: Path) -> None:
    """The same step as a bag (written by ``scenario``) and as a scenario: identical rows."""
    bag = tmp_path / 'step'
    assert (
        scenario.main(['step', '--out', str(bag), '--amplitude', '100', '--duration', '0.02']) == 0
    )
    spec = yaml.safe_load(SPEC)
    from_bag = parse_spec({**spec, 'input': {'bag': str(bag)}})
    from_scenario = parse_spec(spec)
    for case in (0, 11):
        row = run_case(from_bag, case)['row']
        assert row['status'] == 'ok'
        assert row == run_case(from_scenario, case)['row']


@pytest.mark.parametrize(
    'extra',
    [
        {'input': {'scenario': 'step', 'amplitude': 100, 'duration': 0.02, 'input': 'imu'}},
        {
            'parameters': {
                'damping_n_s_per_m': 1.0e-6,
                'sense_topology': 'differential',
                'readout_mode': 'force_feedback',
            }
        },
    ],
    ids=['imu_truth', 'force_feedback'],
)
def test_in_memory_runs_equal_the_bag_path(extra: dict[str, object], tmp_path: Path) -> None:
    """An Imu-truth input and the force-feedback loop: the row made in memory is the row of
    the output bag ``replay`` writes (``--retain bags``), and the input is seen as a step."""
    plan = parse_spec({**yaml.safe_load(SPEC), **extra})
    memory = run_case(plan, 3)['row']
    kept = run_case(plan, 3, bag_dir=str(tmp_path))['row']
    assert memory['status'] == 'ok', memory['error']
    assert memory == kept
    assert memory['x.input'] == 'step'


def test_force_feedback_runs_report_the_loops_contacts_without_the_open_loop(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A force-feedback case driven past its range (15 FS) onto the stop: the row counts the
    loop's one arrival, in memory and through the bag alike, and the open-loop motion is
    never prepared (it would raise here, and the row would be an error)."""
    from mems_accel.io import replay as replay_module
    from mems_accel.motion.simulate import PreparedAxis

    def refused(*args: object, **kwargs: object) -> None:
        raise AssertionError('the open-loop motion was prepared in force feedback')

    monkeypatch.setattr(PreparedAxis, '__init__', refused)  # every open-loop run makes these
    monkeypatch.setattr(replay_module, 'prepare', refused)
    spec = yaml.safe_load(SPEC)
    spec['input'] = {'scenario': 'step', 'amplitude': 8000, 'duration': 0.02}
    spec['parameters'] = {'sense_topology': 'differential', 'readout_mode': 'force_feedback'}
    plan = parse_spec(spec)
    memory = run_case(plan, 0)['row']
    assert memory['status'] == 'ok', memory['error']
    assert memory['x.contacts'] == 1 and memory['y.contacts'] == 0
    assert memory['x.max_impact_speed_m_per_s'] > 0.05  # the loop's event: (a / w) sin 1.03
    assert memory['x.pull_in_contacts'] == 0
    assert memory == run_case(plan, 0, bag_dir=str(tmp_path))['row']


def test_an_io_failure_is_retried_by_the_next_run(
    local: Path, tmp_path: Path, client: object, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A disk full on 3 runs: rows ``retry`` (not ``error``), redone by the same command again.

    The in-process client runs the tasks in this process, so the patched run sees ENOSPC.
    """
    from mems_accel.campaign import run as run_module

    made = run_module._make

    def full_disk(plan: object, seed: int, values: object, case: int, bag_dir: object) -> object:
        if case in (1, 4, 11):
            raise OSError(28, 'No space left on device', '/full/case')
        return made(plan, seed, values, case, bag_dir)  # type: ignore[arg-type]

    plan = parse_spec(yaml.safe_load(SPEC))
    out = tmp_path / 'full'
    with monkeypatch.context() as patch:
        patch.setattr(run_module, '_make', full_disk)
        first = run_campaign(plan, out, client=client)  # type: ignore[arg-type]
    rows = read_rows(out)
    assert [int(r['case']) for r in rows if r['status'] == 'retry'] == [1, 4, 11]
    assert {r['status'] for r in rows} == {'ok', 'retry'}
    assert 'No space left on device' in rows[4]['error']
    assert (first.summary['ok'], first.summary['failed'], first.summary['retry']) == (13, 3, 3)
    assert (
        '16 runs: 13 ok, 3 failed (3 to retry: I/O failures)' in (out / 'summary.md').read_text()
    )
    again = run_campaign(plan, out, client=client)  # type: ignore[arg-type]
    assert (again.ran, again.skipped) == (3, 13)
    assert not list((out / 'cases').glob('*.retry.json'))
    assert (out / 'runs.csv').read_text() == (local / 'runs.csv').read_text()


def test_a_wrapped_os_error_is_an_io_failure() -> None:
    """An OSError as the cause or the context of the error raised (a BagError ... from None)."""
    from mems_accel.campaign.run import io_failure
    from mems_accel.errors import MemsAccelError

    def wrapped(suppress: bool) -> BaseException:
        try:
            try:
                raise OSError(28, 'No space left on device')
            except OSError as error:
                if suppress:
                    raise MemsAccelError('cannot write') from None
                raise MemsAccelError('cannot write') from error
        except MemsAccelError as outer:
            return outer
        raise AssertionError

    assert io_failure(wrapped(True)) and io_failure(wrapped(False))
    assert io_failure(PermissionError(13, 'Permission denied'))
    assert not io_failure(MemsAccelError('beam too slender'))
    assert not io_failure(ValueError('x'))


def _children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (Linux /proc)."""
    found = []
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / 'stat').read_text().rpartition(')')[2].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            found.append(int(entry.name))
    return found


def _workers(pid: int) -> bool:
    """True when ``pid`` has spawned a multiprocessing child other than the resource tracker."""
    for child in _children(pid):
        try:
            command = Path(f'/proc/{child}/cmdline').read_bytes()
        except OSError:
            continue
        if b'spawn_main' in command:
            return True
    return False


def _wait_for(condition: object, process: subprocess.Popen[str], what: str) -> None:
    """Poll ``condition()`` until it holds; the campaign must still be running meanwhile."""
    deadline = time.monotonic() + 600.0  # a bound on a hang, never an outcome
    while not condition():  # type: ignore[operator]
        assert process.poll() is None, f'the campaign ended before {what}'
        assert time.monotonic() < deadline, f'no {what} in 600 s'
        time.sleep(0.05)


@pytest.mark.parametrize(
    ('stage', 'number', 'code', 'word'),
    [
        ('start', signal.SIGINT, 130, 'SIGINT'),
        ('start', signal.SIGTERM, 143, 'SIGTERM'),
        ('running', signal.SIGINT, 130, 'SIGINT'),
        ('running', signal.SIGTERM, 143, 'SIGTERM'),
    ],
)
def test_a_signal_stops_the_campaign_with_one_line(
    stage: str,
    number: int,
    code: int,
    word: str,
    local: Path,
    spec_file: Path,
    tmp_path: Path,
    client: object,
) -> None:
    """Ctrl-C (SIGINT to the whole process group, as a terminal sends it) while the workers
    start or while runs complete, or SIGTERM to the campaign alone: one line on stderr, no
    worker traceback, exit 130/143; the folder resumes to the uninterrupted table."""
    out = tmp_path / 'stopped'
    process = subprocess.Popen(
        [str(BIN / 'campaign'), str(spec_file), '--out', str(out), '--workers', '2'],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, as a shell job has
    )
    try:
        if stage == 'start':  # a worker process is there: spawned, importing
            _wait_for(lambda: _workers(process.pid), process, 'worker process')
        else:
            _wait_for(lambda: any((out / 'cases').glob('*.json')), process, 'finished run')
        if number == signal.SIGINT:
            os.killpg(process.pid, number)
        else:
            process.send_signal(number)
        stdout, stderr = process.communicate(timeout=600)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    assert (process.returncode, stderr, stdout) == (code, f'campaign: stopped by {word}\n', '')
    if out.exists():
        run_campaign(parse_spec(yaml.safe_load(SPEC)), out, client=client)  # type: ignore[arg-type]
        assert (out / 'runs.csv').read_text() == (local / 'runs.csv').read_text()


#: ``campaign`` with the signal sent as the local cluster starts to close (every run written):
#: a hook, so the moment is certain, not a race with the end of the campaign.
_AT_CLOSE = """\
import os, signal, sys

def close(self, *args, **kwargs):
    if NUMBER == signal.SIGINT:
        os.killpg(os.getpid(), NUMBER)  # Ctrl-C: the whole process group, workers too
    else:
        os.kill(os.getpid(), NUMBER)
    return ORIGINAL(self, *args, **kwargs)

if __name__ == '__main__':  # the spawned workers import this file again
    import distributed
    from mems_accel.cli.campaign import main
    NUMBER = signal.Signals[sys.argv[1]]
    ORIGINAL = distributed.LocalCluster.close
    distributed.LocalCluster.close = close
    sys.exit(main(sys.argv[2:]))
"""


@pytest.mark.parametrize(
    ('number', 'code', 'word'), [(signal.SIGINT, 130, 'SIGINT'), (signal.SIGTERM, 143, 'SIGTERM')]
)
def test_a_signal_while_the_cluster_closes_stops_with_one_line(
    number: int, code: int, word: str, local: Path, spec_file: Path, tmp_path: Path, client: object
) -> None:
    """The cluster closes whole, then the campaign stops: one line, 130/143, no traceback;
    every run is in the folder, and the same campaign again writes the uninterrupted table."""
    out = tmp_path / 'closing'
    script = tmp_path / 'at_close.py'
    script.write_text(_AT_CLOSE)
    done = subprocess.run(
        [str(BIN / 'python'), str(script), word, str(spec_file), '--out', str(out),
         '--workers', '2'],
        capture_output=True,
        text=True,
        timeout=600,  # a bound on a hang, never an outcome
        start_new_session=True,  # its own process group, as a shell job has
    )  # fmt: skip
    assert (done.returncode, done.stderr, done.stdout) == (
        code,
        f'campaign: stopped by {word}\n',
        '',
    )
    assert len(list((out / 'cases').glob('*.json'))) == 16
    assert not (out / 'runs.csv').exists()  # stopped before the table
    again = run_campaign(parse_spec(yaml.safe_load(SPEC)), out, client=client)  # type: ignore[arg-type]
    assert again.ran == 0 and again.skipped == 16
    assert (out / 'runs.csv').read_text() == (local / 'runs.csv').read_text()
