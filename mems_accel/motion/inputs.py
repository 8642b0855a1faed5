"""Commands to a piecewise-linear force: the input every simulation path integrates.

A command stream is a list of stamps (int ns) and values. A zero-order hold keeps each value
until the next stamp; a first-order hold interpolates linearly to the next value and keeps
the last value after the last stamp (the next sample is unknown). Before the first stamp the
input is zero. Either way the input is piecewise linear, described by its breakpoints:
:class:`InputSegments`. Several streams (acceleration times mass, plus force) add up.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..config.params import InputHold
from ..errors import CommandError
from .dynamics import NS_PER_S, FloatArray

IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class InputSegments:
    """A piecewise-linear force on one axis.

    ``u(t) = force_n[i] + slope_n_per_s[i] * (t - start_ns[i]) / 1e9`` for
    ``start_ns[i] <= t < start_ns[i + 1]``, the last segment open-ended; ``u = 0`` before
    ``start_ns[0]``. ``start_ns`` is strictly increasing int64 nanoseconds.
    """

    start_ns: IntArray
    force_n: FloatArray
    slope_n_per_s: FloatArray

    @classmethod
    def empty(cls) -> InputSegments:
        """No input at all (u = 0 at every time)."""
        return cls(np.zeros(0, np.int64), np.zeros(0), np.zeros(0))

    @classmethod
    def constant(cls, start_ns: int, force_n: float) -> InputSegments:
        """``force_n`` [N] from ``start_ns`` on (zero before)."""
        return cls(np.array([start_ns], np.int64), np.array([force_n]), np.zeros(1))

    def at(self, stamps_ns: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Force [N] and slope [N/s] just after each stamp (right limits)."""
        stamps = np.asarray(stamps_ns, dtype=np.int64)
        if self.start_ns.size == 0:
            return np.zeros(stamps.shape), np.zeros(stamps.shape)
        index = np.searchsorted(self.start_ns, stamps, side='right') - 1
        active = index >= 0
        safe = np.where(active, index, 0)
        tau = (stamps - self.start_ns[safe]) / NS_PER_S
        force = np.where(active, self.force_n[safe] + self.slope_n_per_s[safe] * tau, 0.0)
        slope = np.where(active, self.slope_n_per_s[safe], 0.0)
        return force, slope

    def finite(self, proof_mass_kg: float, stiffness_n_per_m: float) -> bool:
        """Whether every force [N] and slope [N/s], and their ratios to m [kg] and k [N/m]
        (what the closed forms divide by), are finite: the input a model can integrate."""
        with np.errstate(over='ignore', invalid='ignore'):
            terms = (
                self.force_n,
                self.slope_n_per_s,
                self.force_n / proof_mass_kg,
                self.slope_n_per_s / proof_mass_kg,
                self.force_n / stiffness_n_per_m,
            )
            return all(bool(np.all(np.isfinite(term))) for term in terms)

    def appended(self, start_ns: int, force_n: float, slope_n_per_s: float = 0.0) -> InputSegments:
        """This input with one more segment from ``start_ns`` (after every breakpoint)."""
        return InputSegments(
            _appended(self.start_ns, start_ns),
            _appended(self.force_n, force_n),
            _appended(self.slope_n_per_s, slope_n_per_s),
        )

    def scaled(self, factor: float) -> InputSegments:
        """The same input times ``factor`` (acceleration [m/s^2] times mass [kg])."""
        return InputSegments(self.start_ns, self.force_n * factor, self.slope_n_per_s * factor)

    def __add__(self, other: InputSegments) -> InputSegments:
        """The sum of two inputs, with breakpoints at the union of theirs."""
        stamps = np.union1d(self.start_ns, other.start_ns)
        force_a, slope_a = self.at(stamps)
        force_b, slope_b = other.at(stamps)
        return InputSegments(stamps, force_a + force_b, slope_a + slope_b)

    def first_difference_ns(self, other: InputSegments, since_ns: int) -> int | None:
        """The first instant at or after ``since_ns`` from which ``other`` is another input.

        Two piecewise-linear inputs agree on ``[since, inf)`` exactly when force and slope
        agree at ``since`` and at every breakpoint of either after it; the first one where
        they do not is returned [int ns], None when they are the same input.
        """
        stamps = np.union1d(self.start_ns, other.start_ns)
        stamps = np.concatenate([[np.int64(since_ns)], stamps[stamps > since_ns]])
        force_a, slope_a = self.at(stamps)
        force_b, slope_b = other.at(stamps)
        differ = np.flatnonzero((force_a != force_b) | (slope_a != slope_b))
        return int(stamps[differ[0]]) if differ.size else None

    def preceded(
        self, start_ns: int, force_n: float, slope_n_per_s: float, *, at_ns: int
    ) -> InputSegments:
        """This input from ``at_ns`` on, after the segment ``force_n + slope_n_per_s tau``
        [N] from ``start_ns <= at_ns`` (a walker's piece, with the bits it holds).

        The breakpoint at ``at_ns`` goes when the input there continues that segment (the
        same slope, and the force ``force_n + slope_n_per_s (at - start)``): a walk from
        ``start_ns`` then takes the steps a walk of the whole input takes.
        """
        seen = self.from_time(at_ns)
        held = force_n + slope_n_per_s * ((at_ns - start_ns) / NS_PER_S)
        same = bool(seen.force_n[0] == held and seen.slope_n_per_s[0] == slope_n_per_s)
        skip = 1 if same else 0
        return InputSegments(
            np.concatenate([np.array([start_ns], dtype=np.int64), seen.start_ns[skip:]]),
            np.concatenate([[force_n], seen.force_n[skip:]]),
            np.concatenate([[slope_n_per_s], seen.slope_n_per_s[skip:]]),
        )

    def from_time(self, start_ns: int) -> InputSegments:
        """The input seen from ``start_ns`` on: a breakpoint at ``start_ns``, none before.

        Consecutive held segments with the same force are merged: the simulation then
        evaluates a long constant input from its own start, as one closed form.
        """
        if self.start_ns.size and self.start_ns[0] == start_ns:
            # a breakpoint at start_ns already (a command at the run's start): merged too, or
            # held commands repeated on the sample grid split the closed form where the live
            # walker (which adds no breakpoint for the held force again) does not
            stamps, force, slope = self.start_ns, self.force_n, self.slope_n_per_s
        else:
            later = self.start_ns > start_ns
            stamps = np.concatenate([[np.int64(start_ns)], self.start_ns[later]])
            force, slope = self.at(stamps)
        keep = np.ones(stamps.size, dtype=bool)
        keep[1:] = ~((slope[1:] == 0.0) & (slope[:-1] == 0.0) & (force[1:] == force[:-1]))
        if keep.all() and stamps is self.start_ns:
            return self  # already seen from there, merged (from_time's own output, say)
        return InputSegments(stamps[keep], force[keep], slope[keep])


def _appended(array: NDArray[Any], value: float) -> NDArray[Any]:
    """A copy of the 1-d ``array`` with ``value`` after its last element (its dtype): what
    ``np.append`` gives, without its generic ravel and conversions (the live model appends one
    breakpoint per command, per axis, three arrays each)."""
    out = np.empty(array.size + 1, dtype=array.dtype)
    out[:-1] = array
    out[-1] = value
    return out


def hold_commands(
    stamps_ns: ArrayLike,
    values: ArrayLike,
    hold: InputHold,
    *,
    extrapolate: bool = False,
) -> InputSegments:
    """The input that a stream of commands describes, for one axis.

    Parameters
    ----------
    stamps_ns
        When each command takes effect [int ns]; sorted (stably) here, and of several
        commands with one stamp the last one wins.
    values
        The commanded value at each stamp, in the unit of the force it becomes.
    hold
        ``'zoh'``: each value holds until the next stamp. ``'foh'``: linear between
        consecutive commands, held after the last.
    extrapolate
        With ``'foh'``: after the last command, go on with the slope of the last two (the
        live node's prediction while the next command is unknown) instead of holding.

    Raises
    ------
    CommandError
        Non-finite values, non-integer stamps, or mismatched lengths.
    """
    stamps = np.asarray(stamps_ns)
    value = np.asarray(values, dtype=np.float64)
    if stamps.ndim != 1 or stamps.shape != value.shape:
        message = f'stamps {stamps.shape} and values {value.shape} must be 1-D of one length'
        raise CommandError(message)
    if stamps.size and not np.issubdtype(stamps.dtype, np.integer):
        raise CommandError(f'stamps must be integer nanoseconds, got dtype {stamps.dtype}')
    bad = np.flatnonzero(~np.isfinite(value))
    if bad.size:
        raise CommandError(f'command {bad[0]} is {value[bad[0]]}: values must be finite')
    order = np.argsort(stamps, kind='stable')
    stamps = stamps[order].astype(np.int64)
    value = value[order]
    last_of_stamp = np.ones(stamps.size, dtype=bool)
    last_of_stamp[:-1] = stamps[1:] != stamps[:-1]
    stamps, value = stamps[last_of_stamp], value[last_of_stamp]
    slope = np.zeros(value.size)
    if hold == 'foh' and value.size > 1:
        # finite values whose slope overflows give an inf/nan slope, without numpy's warning:
        # every caller refuses a non-finite input (InputSegments.finite)
        with np.errstate(over='ignore', invalid='ignore'):
            slope[:-1] = np.diff(value) / (np.diff(stamps) / NS_PER_S)
        if extrapolate:
            slope[-1] = slope[-2]
    return InputSegments(stamps, value, slope)
