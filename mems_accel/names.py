"""ROS names as ROS writes them: namespaces and fully qualified topic names.

Pure string rules (no rclpy): a namespace is ``/`` or ``/tok/tok...``; a relative name under
it becomes ``/ns/name``, an absolute name stays as it is. Bags store fully qualified names
(``/accel_cmd``, ``/imu1/displacement``), as ``ros2 bag record`` does.
"""

from __future__ import annotations

import re
from typing import Final

from .errors import MemsAccelError

ROOT: Final = '/'
_TOKEN: Final = re.compile(r'[A-Za-z_][A-Za-z0-9_]*')


def namespace(text: str | None) -> str:
    """The normalized namespace: ``None``, ``''`` and ``/`` are the root; ``imu1``,
    ``/imu1`` and ``/imu1/`` are ``/imu1``.

    Raises
    ------
    MemsAccelError
        A token is not a valid ROS name token (letters, digits, underscores; no leading digit).
    """
    tokens = [token for token in (text or '').strip('/').split('/') if token]
    bad = [token for token in tokens if not _TOKEN.fullmatch(token)]
    if bad or '//' in (text or '').strip('/'):
        raise MemsAccelError(f'namespace {text!r}: not a valid ROS namespace')
    return ROOT + '/'.join(tokens)


def qualify(name: str, ns: str = ROOT) -> str:
    """The fully qualified name of ``name`` under namespace ``ns`` (absolute names stay)."""
    if name.startswith('/'):
        return name
    base = namespace(ns)
    return f'{base}{name}' if base == ROOT else f'{base}/{name}'


def namespace_of(fully_qualified: str, relative: str) -> str | None:
    """The namespace under which ``fully_qualified`` is ``relative`` (None if it is not)."""
    name = '/' + fully_qualified.lstrip('/')
    suffix = '/' + relative
    if not name.endswith(suffix):
        return None
    return name[: -len(suffix)] or ROOT
