"""Shared test helpers (imported by the tests; pytest puts this folder on sys.path)."""

from __future__ import annotations

import functools
import importlib.metadata
import subprocess
import sys
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import pytest

if TYPE_CHECKING:
    import numpy as np

    from mems_accel import Sensor

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / 'config' / 'mems_accel.yaml'
#: The venv's python: subprocesses must start with it (the ROS wheels re-exec once).
PYTHON = sys.executable
#: The venv's console scripts (scenario, replay, analyze, ...).
BIN = Path(sys.executable).parent


def run_tool(tool: str, *args: object, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    """Run one of the executables as a process; its exit code and output, whatever they are."""
    return subprocess.run(
        [str(BIN / tool), *map(str, args)], capture_output=True, text=True, timeout=timeout
    )


# In-process calls of the executables -------------------------------------------------------
#
# A subprocess costs 1-2 s on a loaded 2-core machine (about 0.5 s of CPU importing numpy,
# scipy and rosbags); the tests of what a tool answers call its entry point in this process
# instead. test_executables and one case per tool elsewhere still run the console scripts as
# a user does.

#: A fresh interpreter's warning filters (``python -W`` and PYTHONWARNINGS unset): a warning
#: that a tool's subprocess would print on stderr is printed on its captured stderr here.
_FRESH_FILTERS = (
    ('default', DeprecationWarning, '__main__'),
    ('ignore', DeprecationWarning, ''),
    ('ignore', PendingDeprecationWarning, ''),
    ('ignore', ImportWarning, ''),
    ('ignore', ResourceWarning, ''),
)


@dataclass(frozen=True)
class Done:
    """What an in-process call of an executable gave: as a CompletedProcess has it."""

    returncode: int
    stdout: str
    stderr: str


@functools.cache
def entry_point(tool: str) -> Callable[[list[str]], int]:
    """The function the console script ``tool`` calls (from the installed entry points)."""
    (found,) = [
        point
        for point in importlib.metadata.entry_points(group='console_scripts', name=tool)
        if point.value.startswith('mems_accel.')
    ]
    main: Callable[[list[str]], int] = found.load()
    return main


def _print_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: object = None,
    line: str | None = None,
) -> None:
    sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def _exit_code(tool: str, *args: object) -> int:
    """``sys.exit(main(argv))`` of the console script, in this process.

    Warnings are printed on stderr with a fresh interpreter's filters (pytest would record
    them apart, and a stray one would slip past a one-line check). The tools keep BLAS on one
    thread for their process (``cli.common.single_threaded_blas``): after the first call that
    holds for this test process too, as the in-process calls of test_bad_files already made it.
    """
    main = entry_point(tool)
    with warnings.catch_warnings():
        warnings.resetwarnings()
        for action, category, module in reversed(_FRESH_FILTERS):
            warnings.filterwarnings(action, category=category, module=module)
        warnings.showwarning = _print_warning
        try:
            code: object = main([str(arg) for arg in args])
        except SystemExit as stop:  # what sys.exit makes of it
            code = stop.code
        if code is None or isinstance(code, int):
            return code or 0
        print(code, file=sys.stderr)
        return 1


def call(capture: pytest.CaptureFixture[str], tool: str, *args: object) -> Done:
    """Run executable ``tool`` in this process; its exit code, stdout and stderr.

    ``capture`` is ``capfd`` (file descriptors too, as a subprocess's pipes) or ``capsys``.
    """
    capture.readouterr()
    code = _exit_code(tool, *args)
    out, err = capture.readouterr()
    return Done(code, out, err)


def call_ok(capture: pytest.CaptureFixture[str], tool: str, *args: object) -> str:
    """Run executable ``tool`` in this process, which must succeed; its stdout."""
    done = call(capture, tool, *args)
    assert done.returncode == 0, done.stderr
    return done.stdout


def make(tool: str, *args: object) -> None:
    """Run executable ``tool`` in this process, which must succeed (for fixtures: the output
    goes to pytest's capture of the test, shown if it fails)."""
    code = _exit_code(tool, *args)
    assert code == 0, f'{tool} exited {code}'


def assert_live_pull_in(
    sensor: Sensor, force_n: float, stamps: np.ndarray, x_m: np.ndarray
) -> None:
    """The live sensor under a force step on x at 0 samples ``x_m`` (offline's) at ``stamps``,
    with one contact, a dynamic pull-in on x."""
    import numpy as np  # here: most users of this module need neither

    from mems_accel.sensor.live import LiveSensor

    live = LiveSensor(sensor.axes, start_ns=0)
    live.command('force', 0, (force_n, 0.0, 0.0), now_ns=0)
    samples = np.array([live.sample(int(t)).displacement_m[0] for t in stamps])
    np.testing.assert_allclose(samples, x_m, rtol=1e-12, atol=0)
    assert live.counters.contacts == 1
    assert (live.counters.pull_ins, live.counters.last_pull_in_axis) == (1, 'x')
