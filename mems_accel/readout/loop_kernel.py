"""The force-feedback loop's sequential part, compiled: the comparator recurrence in numba.

One call runs the recurrence of :func:`mems_accel.readout.sigma_delta.run_loop` over ``n``
loop periods, on plain float64 arrays and scalars, in the same order of operations as the
pure-Python loop it replaces, so the bits and states are the same to the last bit (the tests
hold them equal to a pure-Python reference over a grid of inputs, with stops and noise). Per
edge ``n``, with the motion ``(x, v)`` at the edge:

1. if ``|x| >= stop`` the mass is on a stop: ``x = copysign(stop, x)``, ``v = 0`` (pinned,
   inelastic); an edge on the stop whose previous edge was free is an arrival, recorded with
   its impact speed ``|v|`` taken before pinning;
2. ``e = x - offset``, ``total += e``, ``y = e - lead prev + k_i total``, ``prev = e``; with
   2 levels the comparator ``b = +1`` if ``y >= 0`` else ``-1``, ``u = noise[n] - b F_fb``;
   with ``L > 2`` levels the uniform quantizer of full scale ``y_fs``:
   ``k = clip(floor((y / y_fs + 1) (L - 1) / 2 + 1/2), 0, L - 1)``, the code
   ``b = 2 k - (L - 1)`` (odd integers for even L, even ones with a zero for odd L) and
   ``u = noise[n] - (b / (L - 1)) F_fb``;
3. one exact step: ``(x, v) = A (x, v) + g u + (drive_x[n], drive_v[n])``, the held force's
   ZOH step plus the input's own share of the period
   (:func:`mems_accel.motion.simulate.period_responses`).

numba is imported on the first call, not with the module (importing it costs about 0.3 s,
which the open-loop paths and the command-line tools do not need; measurements in
``docs/benchmarks.md``). The compiled code is cached on disk (``cache=True``): in
``NUMBA_CACHE_DIR`` if set, else the package's ``__pycache__`` when that is writable, else
numba's user-wide cache (``~/.cache/numba``), so only the first process compiles (about
0.45 s; once for int8 bits, once for the int16 codes of a multi-level quantizer) and later
ones load it (about 0.12 s); with no writable place at all it compiles in memory in every
process (:func:`kernel`). Processes that compile at once each write complete files, replaced
atomically: the last one wins, and every one of them is right.
"""

from __future__ import annotations

import functools
import math
import warnings
from typing import Any

import numpy as np
from numpy.typing import NDArray

#: The recurrence's carried state: ``(x, v, previous, total, on_stop)``.
State = tuple[float, float, float, float, bool]


def _comparator_loop(
    drive_x: NDArray[np.float64],
    drive_v: NDArray[np.float64],
    noise: NDArray[np.float64],
    matrix: tuple[float, float, float, float],
    gain: tuple[float, float],
    force_n: float,
    lead: float,
    integral_gain: float,
    stop_m: float,
    offset_m: float,
    levels: int,
    full_scale_m: float,
    x: float,
    v: float,
    previous: float,
    total: float,
    on_stop: bool,
    bits: NDArray[np.signedinteger[Any]],
    seen: NDArray[np.float64],
    seen_v: NDArray[np.float64],
    arrivals: NDArray[np.int64],
    speeds: NDArray[np.float64],
) -> tuple[float, float, float, float, bool, int, int]:
    """The recurrence (compiled by :func:`kernel`; numpydoc of :func:`comparator_loop`)."""
    a11, a12, a21, a22 = matrix
    g1, g2 = gain
    capacity = arrivals.size
    steps = levels - 1
    half = 0.5 * steps
    pinned = 0
    count = 0
    for n in range(drive_x.size):
        if abs(x) >= stop_m:  # pinned on the stop (inelastic)
            pinned += 1
            if not on_stop:
                if count < capacity:
                    arrivals[count] = n
                    speeds[count] = abs(v)
                count += 1
            on_stop = True
            x = math.copysign(stop_m, x)
            v = 0.0
        else:
            on_stop = False
        seen[n] = x
        seen_v[n] = v
        e = x - offset_m
        total += e
        y = e - lead * previous + integral_gain * total
        if levels == 2:  # the comparator
            if y >= 0.0:
                bits[n] = 1
                u = noise[n] - force_n
            else:
                bits[n] = -1
                u = noise[n] + force_n
        else:
            k = min(max(math.floor((y / full_scale_m + 1.0) * half + 0.5), 0), steps)
            code = 2 * k - steps
            bits[n] = code
            u = noise[n] - (code / steps) * force_n
        previous = e
        x, v = a11 * x + a12 * v + g1 * u + drive_x[n], a21 * x + a22 * v + g2 * u + drive_v[n]
    return x, v, previous, total, on_stop, pinned, count


@functools.cache
def kernel() -> Any:
    """The compiled recurrence (numba's dispatcher; ``.py_func`` is the pure-Python one).

    Cached on disk where numba finds a writable place; where it finds none (a read-only
    package and no writable ``NUMBA_CACHE_DIR`` or home), compiled in memory in each process,
    with one warning.
    """
    import numba

    try:
        return numba.njit(cache=True, nogil=True)(_comparator_loop)
    except RuntimeError as error:  # numba: "cannot cache function ...: no locator available"
        warnings.warn(
            f'mems_accel: the loop kernel is compiled per process ({error})',
            RuntimeWarning,
            stacklevel=2,
        )
        return numba.njit(cache=False, nogil=True)(_comparator_loop)


def comparator_loop(
    drive_x: NDArray[np.float64],
    drive_v: NDArray[np.float64],
    noise: NDArray[np.float64],
    matrix: tuple[float, float, float, float],
    gain: tuple[float, float],
    *,
    force_n: float,
    lead: float,
    integral_gain: float,
    stop_m: float,
    offset_m: float,
    levels: int = 2,
    full_scale_m: float = 1.0,
    state: State,
    bits: NDArray[np.signedinteger[Any]],
    seen: NDArray[np.float64],
    seen_v: NDArray[np.float64],
    arrivals: NDArray[np.int64],
    speeds: NDArray[np.float64],
) -> tuple[State, int, int]:
    """Run the compiled recurrence over ``n = drive_x.size`` edges, filling the output arrays.

    Parameters
    ----------
    drive_x, drive_v
        The input's share of each period: the displacement [m] and velocity [m/s] it gives
        at the period's end from rest at its start (float64, C-contiguous, size n).
    noise
        Force added to the feedback over each period [N] (size n).
    matrix, gain
        The ZOH step ``(a11, a12, a21, a22)`` and ``(g1, g2)`` of one loop period.
    force_n, lead, integral_gain, stop_m, offset_m
        ``F_fb`` [N], the lead zero, ``k_i``, the travel to a stop [m], the operating point
        the pick-off measures from [m].
    levels, full_scale_m
        The quantizer's levels L (2: the comparator) and, for L > 2, its full scale
        ``y_fs`` [m] (the compensator output at the top level).
    state
        ``(x, v, previous, total, on_stop)`` where the previous call ended: the motion at
        the first edge, the compensator's memory, whether the last edge was on a stop.
    bits, seen, seen_v
        Out (size n): the decisions (codes ``b``, int8 for 2 levels, int16 beyond), the
        displacement and velocity at each edge (after pinning).
    arrivals, speeds
        Out: the edge indices and impact speeds [m/s] of the first ``arrivals.size``
        arrivals on a stop.

    Returns
    -------
    state, pinned, arrived
        The state after the last period, the edges on a stop, and the arrivals (all of them,
        also beyond the capacity of ``arrivals``).
    """
    x, v, previous, total, on_stop, pinned, arrived = kernel()(
        drive_x,
        drive_v,
        noise,
        matrix,
        gain,
        force_n,
        lead,
        integral_gain,
        stop_m,
        offset_m,
        levels,
        full_scale_m,
        *state,
        bits,
        seen,
        seen_v,
        arrivals,
        speeds,
    )
    return (x, v, previous, total, bool(on_stop)), int(pinned), int(arrived)
