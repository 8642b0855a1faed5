"""Velocity increments (delta-V) of the open-loop axis: the exact integral of its reading.

The reading of an open-loop axis is ``w_n^2 (x - x_op)`` (:meth:`AxisModel.reading_mps2
<mems_accel.device.model.AxisModel.reading_mps2>`, ``w_n^2 = (k - k_e) / m``). Between
contacts the axis obeys ``m x'' + b x' + (k - k_e) x = u(t)`` (``u``: the input force, the
electrostatic bias included), so over any interval ``(t0, t1]`` its integral follows from
the states at the two ends and the impulse of the input alone, with no quadrature:

``dV = J / m - 2 sigma (x1 - x0) - (v1 - v0) - w_n^2 x_op (t1 - t0)``

with ``J`` the integral of ``u`` over the interval (exact for the piecewise-linear input:
:func:`impulse_n_s`) and ``sigma = b / (2 m)``. For an undamped step ``a`` from rest this is
``a t - v(t) = a (t - sin(w_n t) / w_n)``. The identity holds while the mass is free: an
interval in which it meets a stop (or starts or ends on one) is told apart by the callers.
"""

from __future__ import annotations

import bisect
import itertools

import numpy as np

from .dynamics import NS_PER_S, FloatArray, Oscillator
from .inputs import InputSegments, IntArray


def impulse_n_s(segments: InputSegments, begin_ns: IntArray, end_ns: IntArray) -> FloatArray:
    """``J = integral of u dt`` over each ``(begin, end]`` [N s], exactly.

    Inside one segment ``J = (t1 - t0) (f + s (tau0 + tau1) / 2)`` (``tau``: from the
    segment's start); an interval with breakpoints inside is the sum of its pieces, added
    from the left as :func:`impulse_on_lists` adds them (the same bits: the live node's
    increments equal the replay's). Every piece of every interval is evaluated in one
    vectorized pass; the sums run left to right, over the intervals while many are still
    adding, one interval at a time once few are (a long interval over many commands).
    """
    begin = np.asarray(begin_ns, dtype=np.int64)
    end = np.asarray(end_ns, dtype=np.int64)
    starts = segments.start_ns
    if not starts.size or not begin.size:
        return np.zeros(begin.shape)
    first = np.searchsorted(starts, begin, side='right') - 1
    # the last breakpoint strictly before the end: one at the end is not inside
    last = np.searchsorted(starts, end, side='left') - 1
    pieces = np.maximum(last - first, 0) + 1
    offsets = np.concatenate([[0], np.cumsum(pieces)])
    owner = np.repeat(np.arange(begin.size), pieces)  # the interval of each piece
    j = np.arange(int(offsets[-1])) - offsets[owner]  # the piece's place in its interval
    segment = first[owner] + j
    inner = starts[np.clip(segment, 0, starts.size - 1)]
    cut = np.where(j == 0, begin[owner], inner)  # each piece's left end ...
    right = np.where(
        j + 1 < pieces[owner], starts[np.minimum(segment + 1, starts.size - 1)], end[owner]
    )
    index = np.clip(segment, 0, starts.size - 1)
    ta = (cut - starts[index]) / NS_PER_S
    tb = (right - starts[index]) / NS_PER_S
    held = segments.force_n[index] + segments.slope_n_per_s[index] * (0.5 * (ta + tb))
    piece = np.where(segment >= 0, (right - cut) / NS_PER_S * held, 0.0)  # none before the input
    return _sums_from_the_left(piece, offsets)


#: Below this many intervals still adding, the sums go on one interval at a time in Python.
_FEW: int = 16


def _sums_from_the_left(values: FloatArray, offsets: IntArray) -> FloatArray:
    """``0.0 + v0 + v1 + ...`` over each group ``values[offsets[i]:offsets[i + 1]]``, added
    in that order (the bits of a plain running sum; numpy's sum is pairwise)."""
    count = offsets.size - 1
    sizes = np.diff(offsets)
    total = np.zeros(count)
    j = 0
    alive = np.flatnonzero(sizes > 0)
    while alive.size >= _FEW:
        total[alive] += values[offsets[alive] + j]
        j += 1
        alive = alive[sizes[alive] > j]
    for i in alive.tolist():
        running = float(total[i])
        for v in values[offsets[i] + j : offsets[i + 1]].tolist():
            running += v
        total[i] = running
    return total


def impulse_on_lists(
    starts: list[int], forces: list[float], slopes: list[float], begin_ns: int, end_ns: int
) -> float:
    """:func:`impulse_n_s` of one interval on the segments as plain lists (``InputSegments``
    fields' ``tolist()``): the same operations, without numpy per call (the live node's hot
    path)."""
    if starts and starts[-1] <= begin_ns:  # after the last breakpoint (most samples)
        first = last = len(starts) - 1
    else:
        first = bisect.bisect_right(starts, begin_ns) - 1
        last = bisect.bisect_right(starts, end_ns) - 1
    if last == first or (last == first + 1 and starts[last] == end_ns):
        # no breakpoint inside: the one piece of the loop below (most samples)
        if first < 0:
            return 0.0
        base = starts[first]
        ta = (begin_ns - base) / NS_PER_S
        tb = (end_ns - base) / NS_PER_S
        return 0.0 + (end_ns - begin_ns) / NS_PER_S * (
            forces[first] + slopes[first] * (0.5 * (ta + tb))
        )
    cuts = [begin_ns, *starts[first + 1 : last + 1], end_ns]
    if last > first and starts[last] == end_ns:
        cuts.pop(-2)  # a breakpoint at the end is not inside
    total = 0.0
    for a, b in itertools.pairwise(cuts):
        i = bisect.bisect_right(starts, a) - 1
        if i < 0:
            continue  # no input before the first breakpoint
        ta = (a - starts[i]) / NS_PER_S
        tb = (b - starts[i]) / NS_PER_S
        total += (b - a) / NS_PER_S * (forces[i] + slopes[i] * (0.5 * (ta + tb)))
    return total


def free_increment_m_per_s(
    osc: Oscillator,
    *,
    impulse_n_s: FloatArray,
    dx_m: FloatArray,
    dv_m_per_s: FloatArray,
    offset_m: float,
    dt_s: FloatArray,
) -> FloatArray:
    """``dV = J / m - 2 sigma dx - dv - w_n^2 x_op dt`` [m/s]: the exact integral of
    ``w_n^2 (x - x_op)`` over an interval in which the mass stays free (see the module).

    ``dx``, ``dv``: the change of displacement [m] and velocity [m/s] over the interval;
    ``offset_m``: ``x_op``; ``dt_s``: its length [s].
    """
    w2 = osc.stiffness_n_per_m / osc.mass_kg
    return np.asarray(
        impulse_n_s / osc.mass_kg
        - 2.0 * osc.decay_rate_per_s * dx_m
        - dv_m_per_s
        - w2 * offset_m * dt_s,
        dtype=np.float64,
    )
