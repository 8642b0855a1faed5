"""JSON that is JSON: non-finite numbers become null, and the caller is told where.

``json.dumps`` writes ``NaN`` and ``Infinity`` for non-finite floats, which no JSON parser
accepts; every JSON output of mems_accel goes through :func:`finite_json` and is then dumped
with ``allow_nan=False`` as a guard.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np


def finite_json(value: Any, path: str = '') -> tuple[Any, list[str]]:
    """``value`` with every non-finite number replaced by None, and where they were.

    Parameters
    ----------
    value
        A JSON-like structure: mappings, lists or tuples, numbers (Python or numpy), strings,
        booleans, None.
    path
        The name of ``value`` itself, for the report (``x.overshoot_ratio``).

    Returns
    -------
    tuple
        The cleaned structure (mappings become dicts, tuples lists, numpy scalars Python
        numbers) and the dotted path and value of each replaced number, e.g.
        ``'overshoot_ratio (nan)'``.
    """
    if isinstance(value, Mapping):
        cleaned: dict[str, Any] = {}
        found: list[str] = []
        for key, item in value.items():
            cleaned[key], inner = finite_json(item, f'{path}.{key}' if path else str(key))
            found += inner
        return cleaned, found
    if isinstance(value, list | tuple):
        items = [finite_json(item, f'{path}[{i}]') for i, item in enumerate(value)]
        return [item for item, _ in items], [where for _, inner in items for where in inner]
    if isinstance(value, bool | np.bool_):
        return bool(value), []
    if isinstance(value, int | np.integer):
        return int(value), []
    if isinstance(value, float | np.floating):
        number = float(value)
        if math.isfinite(number):
            return number, []
        return None, [f'{path or "value"} ({number})']
    return value, []


def with_note(entry: Mapping[str, Any], key: str = 'partial') -> dict[str, Any]:
    """A mapping with its non-finite numbers made None and named in ``entry[key]``.

    The note ``not finite (null here): NAME (nan), ...`` is appended to what ``key`` already
    says (``'; '`` between), or is the whole of it.
    """
    cleaned, found = finite_json(entry)
    if found:
        note = 'not finite (null here): ' + ', '.join(found)
        before = cleaned.get(key)
        cleaned[key] = f'{before}; {note}' if before else note
    return dict(cleaned)
