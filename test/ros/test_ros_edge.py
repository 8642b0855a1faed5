"""The ROS edge as a user meets it: the README's live recipe, namespaces, failures said aloud.

Each test runs its own graph (own ROS_DOMAIN_ID, localhost discovery) with the executables as
subprocesses, exactly as a user starts them (in the README recipe all of them; elsewhere the
offline tools around a graph, scenario, replay and analyze, are called in-process). Nothing
waits a fixed time: ``play`` waits for its subscribers, ``record`` for the node's parameter
service and (``--until-ns``) for the end of the run; asserted values never depend on timing
(the node runs on sim time).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from live_chain import wait_for_lines
from ros_support import graph, isolated_env, new_domain
from support import call, make

from mems_accel.io.bags import CUSTOM_PARAMETERS, BagReader
from mems_accel.io.replay import grid, read_commands

BIN = Path(sys.executable).parent
TIMEOUT_S = 600  # a guard against a hang: at load 25 a start-up took over 2 min
#: record's --wait for the node's parameters, counted from record's own start: the node starts
#: beside it, and record's default (30 s) would end first where a node's start-up takes
#: longer (then no parameters, and a test waiting for them never sees them stored).
WAIT = ('--wait', str(TIMEOUT_S))


def tool(name: str, *args: object, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(BIN / name), *map(str, args)],
        env=env,
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        check=False,
    )


def start(name: str, *args: object, env: dict[str, str]) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [str(BIN / name), *map(str, args)],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def stop(process: subprocess.Popen[str], sig: int = signal.SIGINT) -> tuple[int, str, str]:
    if process.poll() is None:
        process.send_signal(sig)
    try:
        out, err = process.communicate(timeout=300)
    except subprocess.TimeoutExpired:
        process.kill()
        out, err = process.communicate()
    return process.returncode, out, err


@pytest.fixture(scope='module')
def step(tmp_path_factory: pytest.TempPathFactory) -> Path:
    bag = tmp_path_factory.mktemp('commands') / 'step'
    make('scenario', 'step', '--out', bag, '--duration', '0.1')
    return bag


def _record_a_played_step(
    step: Path,
    live: Path,
    env: dict[str, str],
    *,
    ros_args: tuple[str, ...],
    node_args: tuple[str, ...] = (),
    record_args: tuple[str, ...] = (),
    target: str = '/mems_accel',
) -> str:
    """The node on sim time, record --until-ns the step's last sample and play --clock, all
    with ``ros_args``; both exit 0. record's stderr."""
    log = read_commands(step)
    last = int(grid(log.start_ns, log.end_ns, 1000.0)[-1])
    node = start('sensor_node', *ros_args, '-p', 'use_sim_time:=true', *node_args, env=env)
    record = start(
        'record', '--out', live, '--until-ns', last, *WAIT, *record_args, *ros_args, env=env
    )
    try:
        wait_for_lines(record, {f'record: parameters of {target} stored'}, TIMEOUT_S)
        played = tool(  # play waits for the node's displacement: it hears it as remapped too
            'play', step, '--clock', '--subscribers', '2', '--tail', '0.01', *ros_args, env=env
        )
        assert played.returncode == 0, played.stderr
        record.wait(timeout=TIMEOUT_S)  # ends by itself at --until-ns
    finally:
        code, _, err = stop(record)
        node_code, _, node_err = stop(node)
    assert code == 0, err
    assert node_code == 0, node_err
    return err


def test_the_readme_live_recipe(tmp_path: Path, step: Path) -> None:
    """node on sim time &, record --out bags/live &, play --clock, stop record, analyze."""
    env = isolated_env(new_domain())
    live = tmp_path / 'live'
    node = start('sensor_node', '--ros-args', '-p', 'use_sim_time:=true', env=env)
    record = start('record', '--out', live, *WAIT, env=env)
    try:
        wait_for_lines(record, {'record: parameters of /mems_accel stored'}, TIMEOUT_S)
        played = tool('play', step, '--clock', '--subscribers', '2', env=env)
        assert played.returncode == 0, played.stderr
    finally:
        code, _, err = stop(record)
        node_code, _, node_err = stop(node)
    assert code == 0, err
    assert 'record: warning: /force_cmd never had a publisher' in err  # said, not fatal
    assert 'capacitance_opposite' not in err  # a single-sided node has no plate 2: not missed
    assert node_code == 0, node_err
    with BagReader(live) as reader:
        assert {'/displacement', '/capacitance', '/imu/data_raw', '/accel_cmd'} <= set(
            reader.topics
        )
        assert '/force_cmd' not in reader.topics  # recorded empty: absent to every reader
        assert '/capacitance_opposite' not in reader.topics  # subscribed, never in the bag
        assert reader.custom(CUSTOM_PARAMETERS)['damping_n_s_per_m'] == 0.0
    analyzed = tool('analyze', live, '--json', env=env)
    assert analyzed.returncode == 0, analyzed.stderr
    x = json.loads(analyzed.stdout)['axes']['x']
    assert x['input'] == 'step'
    assert x['natural_frequency_hz'] == pytest.approx(6658, abs=1)


@pytest.mark.parametrize('topology', ['single', 'differential'])
def test_a_namespaced_node_recorded_and_played(
    tmp_path: Path, step: Path, capfd: pytest.CaptureFixture[str], topology: str
) -> None:
    env = isolated_env(new_domain())
    log = read_commands(step)
    last = int(grid(log.start_ns, log.end_ns, 1000.0)[-1])
    live = tmp_path / 'live'
    err = _record_a_played_step(
        step,
        live,
        env,
        ros_args=('--ros-args', '-r', '__ns:=/imu1'),
        node_args=('-p', f'sense_topology:={topology}'),
        record_args=('--node', '/imu1/mems_accel'),
        target='/imu1/mems_accel',
    )
    with BagReader(live) as reader:
        topics = set(reader.topics)
        assert {'/imu1/displacement', '/imu1/imu/data_raw', '/imu1/accel_cmd'} <= topics
        stamps = {t: [s for _, s, _ in reader.raw([t])] for t in topics}
        plates = {
            t: {s: (m.vector.x, m.vector.y, m.vector.z) for _, s, m in reader.messages([t])}
            for t in ('/imu1/displacement', '/imu1/capacitance_opposite')
            if t in topics
        }
    assert all(max(s) <= last for s in stamps.values())  # every topic cut at the same stamp
    assert max(stamps['/imu1/displacement']) == last
    # default topics: plate 2 recorded when the node has it, absent (and not missed) otherwise
    assert ('/imu1/capacitance_opposite' in topics) == (topology == 'differential')
    assert 'capacitance_opposite' not in err
    if topology == 'differential':
        from mems_accel import Sensor
        from mems_accel.constants import EPSILON_0_F_PER_M

        assert max(stamps['/imu1/capacitance_opposite']) == last  # gated like the others
        model = Sensor.from_values({'sense_topology': 'differential'}).axes['x']
        x = plates['/imu1/displacement']
        c2 = plates['/imu1/capacitance_opposite']
        assert len(c2) > 50 and max(abs(x[s][0]) for s in c2) > 1e-9
        for stamp, values in c2.items():
            expected = (
                EPSILON_0_F_PER_M * model.electrode_area_m2 / (model.rest_gap_m + x[stamp][0])
            )
            assert values[0] == pytest.approx(expected, rel=1e-12)
    refused = call(capfd, 'analyze', live)
    assert refused.returncode == 2 and 'try --namespace /imu1' in refused.stderr
    analyzed = call(capfd, 'analyze', live, '--namespace', '/imu1', '--json')
    assert analyzed.returncode == 0, analyzed.stderr
    assert json.loads(analyzed.stdout)['axes']['x']['input'] == 'step'


def test_a_remapped_node_recorded_and_analysed(
    tmp_path: Path, step: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    """A node with ``-r``: record (given the same rules) stores the remapped names, and
    ``analyze --remap`` reads them as the node's topics; without the rules it refuses."""
    live = tmp_path / 'live'
    remaps = ('--ros-args', '-r', 'imu/data_raw:=imu/data', '-r', 'displacement:=probe/x')
    _record_a_played_step(step, live, isolated_env(new_domain()), ros_args=remaps)
    with BagReader(live) as reader:
        topics = set(reader.topics)
    assert {'/probe/x', '/imu/data', '/capacitance', '/accel_cmd'} <= topics, topics
    assert not {'/displacement', '/imu/data_raw'} & topics, topics
    refused = call(capfd, 'analyze', live)
    assert refused.returncode == 2 and 'not an output bag' in refused.stderr, refused.stderr
    given = ('--remap', 'displacement:=probe/x', '--remap', 'imu/data_raw:=imu/data')
    analyzed = call(capfd, 'analyze', live, *given, '--json')
    assert analyzed.returncode == 0, analyzed.stderr
    document = json.loads(analyzed.stdout)
    assert document['axes']['x']['input'] == 'step'
    verdict = document['files'][0]['verdict']
    assert 'axis x' in verdict and 'matches the closed form' in verdict, verdict


def test_record_takes_the_commands_only_once_it_hears_the_node(tmp_path: Path) -> None:
    """A player that waits for record on the commands cannot start before record hears the
    node's outputs: record subscribes to its inputs after its readers matched every output the
    node (as its parameters say) publishes. Orders of events, not times."""
    env = isolated_env(new_domain())
    node = start('sensor_node', env=env)
    record = start('record', '--out', tmp_path / 'bag', *WAIT, env=env)
    try:
        assert record.stdout is not None
        lines: list[str] = []
        while not lines or not lines[-1].startswith('record: subscribed to'):
            line = record.stdout.readline()
            assert line, f'record ended first: {lines}'
            lines.append(line.strip())
    finally:
        stop(record)
        stop(node)
    outputs = ('/displacement', '/capacitance', '/imu/data_raw', '/delta_velocity')
    heard = {f'record: {topic} has a publisher' for topic in outputs}
    assert heard <= set(lines), lines  # every output matched before the inputs were taken
    assert 'record: parameters of /mems_accel stored' in lines, lines
    assert lines[-1] == (
        'record: subscribed to /accel_cmd, /force_cmd, /imu_truth, /temperature '
        "(/mems_accel's outputs are matched)"
    ), lines


def test_a_recording_of_nothing_fails_aloud(tmp_path: Path) -> None:
    env = isolated_env(new_domain())
    # --duration counts from the first message, or from --wait when none came by then
    done = tool(
        'record',
        '--out',
        tmp_path / 'empty',
        '--duration',
        '1',
        '--wait',
        '1',
        '--no-params',
        env=env,
    )
    assert done.returncode == 1
    assert 'record: error: recorded no message (no publisher matched /displacement' in done.stderr
    assert not list(tmp_path.iterdir())  # no bag, no debris


def test_missing_parameters_are_said_and_the_bag_kept(tmp_path: Path) -> None:
    domain = new_domain()
    env = isolated_env(domain)
    node = start('sensor_node', '--ros-args', '-r', '__node:=other', env=env)
    try:
        # record's --wait 2 and --duration 4 leave the node 6 s of record's life to publish:
        # the node's start (imports: seconds at load 10) is waited for first, an event
        with graph(domain) as probe:
            assert probe.spin_until(
                lambda: node.poll() is None and probe.node.count_publishers('/displacement') > 0,
                timeout=TIMEOUT_S,
            ), stop(node)
        done = tool('record', '--out', tmp_path / 'bag', '--wait', '2', '--duration', '4', env=env)
    finally:
        stop(node)
    assert done.returncode == 1, done.stderr
    assert 'no answer from /mems_accel/get_parameters within --wait 2 s' in done.stderr
    # no node to hear: the inputs are recorded from then on
    said = 'subscribed to /accel_cmd, /force_cmd, /imu_truth, /temperature (/mems_accel did not'
    assert said in done.stdout, done.stdout
    with BagReader(tmp_path / 'bag') as reader:  # what was received is kept
        assert reader.custom(CUSTOM_PARAMETERS) is None
        assert '/displacement' in reader.topics


def test_play_into_nobody_fails_aloud(step: Path) -> None:
    done = tool('play', step, '--clock', '--wait', '1', env=isolated_env(new_domain()))
    assert done.returncode == 1
    assert 'play: warning: /accel_cmd has 0 of 1 subscribers after --wait 1 s' in done.stderr
    assert 'play: error: nobody subscribed to the commands' in done.stderr


def test_params_file_sections_for_a_namespace(
    tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    """``replay --namespace`` reads the file's section for that node, as the node would."""
    step = tmp_path / 'step'
    done = call(capfd, 'scenario', 'step', '--out', step, '--namespace', 'imu1')
    assert done.returncode == 0, done.stderr
    params = tmp_path / 'p.yaml'
    params.write_text(
        yaml.safe_dump(
            {
                'mems_accel': {'ros__parameters': {'damping_n_s_per_m': 0.0}},
                '/imu1/mems_accel': {'ros__parameters': {'damping_n_s_per_m': 1.0e-6}},
            }
        )
    )
    out = tmp_path / 'out'
    done = call(
        capfd, 'replay', step, '--out', out, '--params-file', params, '--namespace', '/imu1'
    )
    assert done.returncode == 0, done.stderr
    with BagReader(out) as reader:
        assert reader.custom(CUSTOM_PARAMETERS)['damping_n_s_per_m'] == 1.0e-6


def test_an_unanswered_parameter_request_is_sent_again(monkeypatch: pytest.MonkeyPatch) -> None:
    """record asks the node's get_parameters again after RETRY_S without an answer (a reply
    sent before its topic matched is lost), drops the pending one, and takes the next answer."""
    from mems_accel.config.params import PARAMETERS
    from mems_accel.ros import node_parameters

    clock = [0.0]
    monkeypatch.setattr(node_parameters.time, 'monotonic', lambda: clock[0])

    class Future:
        def __init__(self) -> None:
            self.answer: object = None

        def done(self) -> bool:
            return self.answer is not None

        def result(self) -> object:
            return self.answer

    class Client:
        def __init__(self) -> None:
            self.sent: list[Future] = []
            self.removed: list[Future] = []

        def service_is_ready(self) -> bool:
            return True

        def call_async(self, _request: object) -> Future:
            self.sent.append(Future())
            return self.sent[-1]

        def remove_pending_request(self, future: Future) -> None:
            self.removed.append(future)

    client = Client()

    class Node:
        def create_client(self, *_args: object) -> Client:
            return client

    request = node_parameters.ParameterRequest(Node(), '/mems_accel', wait_s=60.0)  # type: ignore[arg-type]
    assert request.poll() is None and len(client.sent) == 1
    clock[0] = request.RETRY_S - 0.1
    assert request.poll() is None and not client.removed  # not yet
    clock[0] = request.RETRY_S + 0.1
    assert request.poll() is None and client.removed == client.sent[:1]
    assert request.poll() is None and len(client.sent) == 2  # asked again
    from rcl_interfaces.msg import ParameterType, ParameterValue

    class Answer:
        values = [ParameterValue(type=ParameterType.PARAMETER_NOT_SET)] * len(PARAMETERS)

    client.sent[1].answer = Answer()
    values = request.poll()
    assert values is not None and set(values) == set(PARAMETERS)
