"""Shared test helpers (imported by the tests; pytest puts this folder on sys.path)."""

from __future__ import annotations

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / 'config' / 'mems_accel.yaml'
#: The venv's python: subprocesses must start with it (the ROS wheels re-exec once).
PYTHON = sys.executable
