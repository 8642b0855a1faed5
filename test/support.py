"""Shared test helpers (imported by the tests; pytest puts this folder on sys.path)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / 'config' / 'mems_accel.yaml'
#: The venv's python: subprocesses must start with it (the ROS wheels re-exec once).
PYTHON = sys.executable
#: The venv's console scripts (scenario, replay, analyze, ...).
BIN = Path(sys.executable).parent


def run_tool(tool: str, *args: object, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    """Run one of the executables; its exit code and output, whatever they are."""
    return subprocess.run(
        [str(BIN / tool), *map(str, args)], capture_output=True, text=True, timeout=timeout
    )


def tool_ok(tool: str, *args: object) -> str:
    """Run one of the executables, which must succeed; its stdout."""
    done = run_tool(tool, *args)
    assert done.returncode == 0, done.stderr
    return done.stdout
