"""A command bag through the live node over DDS, recorded: the demo's launcher, also run by tests.

The demo's stand-in for a launch file (there is no ``ros2 launch`` without the ROS CLI).

``sensor_node`` on sim time, ``record`` and ``play --clock`` as subprocesses (the console
scripts next to this Python), on the caller's DDS environment. Nothing waits a fixed time:
``record`` waits for the node's publishers before ``play`` starts, ``play`` waits for its
subscribers, and ``record --until-ns`` stops once the last grid sample of the bag is in.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from mems_accel.config.params import ReadoutMode, SenseTopology
from mems_accel.errors import MemsAccelError
from mems_accel.io.messages import COMMAND_TYPES, output_types
from mems_accel.io.replay import grid, read_commands
from mems_accel.names import qualify

BIN = Path(sys.executable).parent


@dataclass(frozen=True)
class LiveRun:
    """How the processes of a live run ended: exit codes and what they wrote to stderr."""

    node_code: int
    node_stderr: str
    record_code: int
    record_stderr: str


def record_live_run(
    commands: Path,
    recorded: Path,
    *,
    env: Mapping[str, str],
    node_args: Sequence[str] = (),
    sense_topology: SenseTopology = 'single',
    readout_mode: ReadoutMode = 'open_loop',
    rate_hz: float = 1000.0,
    delay_s: float = 0.05,
    timeout_s: float = 600.0,
    play_rate: float = 1.0,
) -> LiveRun:
    """Play ``commands`` into a sim-time node and record its outputs and commands.

    The node publishes each sample ``delay_s`` after its stamp (``output_delay_s``) and lets
    commands act from their stamp up to twice that late (0: the node's defaults; ``play
    --clock`` makes every run exact without a delay, see docs/node.md, sim time);
    ``node_args`` are more ``-p NAME:=VALUE`` arguments. The node's
    ``sense_topology`` is given apart: it decides the outputs waited for (``differential``
    adds ``capacitance_opposite``), and so does ``readout_mode`` (``force_feedback`` adds
    ``pulse_count``; the node gets it in ``node_args``). ``play_rate``: ``play --rate``,
    below 1 for a node whose model costs a good share of a core (sim time runs slower, the
    samples are the same).

    Raises
    ------
    MemsAccelError
        ``record`` never saw the node's publishers, or ``play`` failed.
    """
    log = read_commands(commands)
    last = int(grid(log.start_ns, log.end_ns, rate_hz)[-1])
    node = subprocess.Popen(
        [
            str(BIN / 'sensor_node'),
            '--ros-args',
            *('-p', 'use_sim_time:=true', '-p', f'output_rate_hz:={rate_hz}'),
            *(
                ('-p', f'max_command_latency_s:={2 * delay_s}', '-p', f'output_delay_s:={delay_s}')
                if delay_s
                else ()
            ),
            *('-p', f'sense_topology:={sense_topology}'),
            *node_args,
        ],
        env=dict(env),
        stderr=subprocess.PIPE,
        text=True,
    )
    outputs = output_types(sense_topology, readout_mode=readout_mode)
    topics = [*outputs, *(t for t in COMMAND_TYPES if t in log.streams)]
    record = subprocess.Popen(
        [
            str(BIN / 'record'),
            '--out',
            str(recorded),
            '--until-ns',
            str(last),
            # the node's parameters are waited for as long as the run (record's default
            # 30 s, counted from record's start, can end before a loaded node is up)
            '--wait',
            str(timeout_s),
            '--topics',
            *topics,
        ],
        env=dict(env),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        _wait_for_publishers(record, outputs, timeout_s)
        played = subprocess.run(
            [
                str(BIN / 'play'),
                str(commands),
                *('--clock', '--subscribers', '2', '--tail', str(2 * delay_s)),
                *('--rate', str(play_rate)),
            ],
            env=dict(env),
            capture_output=True,
            text=True,
            timeout=timeout_s,
            check=False,
        )
        if played.returncode:
            raise MemsAccelError(f'play failed: {played.stderr.strip()}')
        record.wait(timeout=timeout_s)
    finally:
        for process in (record, node):
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        _, record_err = record.communicate(timeout=300)
        _, node_err = node.communicate(timeout=300)
    return LiveRun(node.returncode, node_err, record.returncode, record_err)


def _wait_for_publishers(
    record: subprocess.Popen[str], outputs: Iterable[str], timeout_s: float
) -> None:
    """Read ``record``'s lines until each of the node's ``outputs`` has a publisher."""
    wait_for_lines(
        record, {f'record: {qualify(topic)} has a publisher' for topic in outputs}, timeout_s
    )


def wait_for_lines(process: subprocess.Popen[str], wanted: set[str], timeout_s: float) -> None:
    """Read ``process``'s stdout until each of the ``wanted`` lines came.

    The lines are read in a thread, so ``timeout_s`` bounds the wait even when the process
    prints nothing more; on the timeout the process is killed (which ends the read) before
    the error is raised. The lines after the last wanted one are left to the caller in
    ``process.stdout`` (its buffer may hold some: ``communicate`` reads the pipe beneath).

    Raises
    ------
    MemsAccelError
        The process ended, or ``timeout_s`` passed, before all of them came.
    """
    stdout = process.stdout
    assert stdout is not None
    missing = set(wanted)
    done = threading.Event()

    def read() -> None:
        while missing:
            line = stdout.readline()
            if not line:
                break
            missing.discard(line.strip())
        done.set()

    reader = threading.Thread(target=read, name='wait_for_lines', daemon=True)
    reader.start()
    if not done.wait(timeout_s):
        process.kill()
        reader.join()
        lines = ', '.join(sorted(missing))
        raise MemsAccelError(f'never printed within {timeout_s:g} s: {lines}')
    if missing:
        raise MemsAccelError(f'never printed: {", ".join(sorted(missing))}')
