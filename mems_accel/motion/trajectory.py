"""Exact motion of one axis with the end stops: contact with the electrode, and release.

The proof mass moves freely between two stops at ``+gap`` (the sense electrode: x > 0 closes
the gap) and ``-gap`` (a stop of the same clearance on the other side). When it reaches a
stop it rebounds with ``restitution`` times its impact speed (:class:`Stops`). When that is
slower than the sticking speed (always so with restitution 0: a perfectly inelastic contact),
or on the electrode when the sense voltage latches it, the mass stays on the stop with zero
velocity for as long as the applied force pushes it into the stop; it leaves, from rest, when
the force falls below ``k * gap``. Between events the motion is the closed form of
:mod:`mems_accel.motion.dynamics`, evaluated from the start of its piece, so the stops add no
drift.

Contacts are found without stepping the dynamics: a cheap bound on ``|x|`` over the interval
rules most intervals out; otherwise the interval is scanned at a fraction of the oscillation
period, extrema are located where the velocity changes sign, and the crossing time is refined
with Brent's method. An overdamped axis (fast pole at least ``_BRACKET_RATIO`` times the slow
one) is not scanned: its closed form is two exponentials plus a line, with at most one
inflection and one extremum on each side of it, so the crossing is bracketed exactly from a
handful of evaluations, whatever the damping (a scan at the fast time constant took
terabytes at b = 1 N s/m).

Three classes share the work: :class:`ContactSearch` finds where a free piece first reaches a
stop, :class:`AxisTrajectory` walks the input from piece to piece (contacts, bounces,
releases, breakpoints), and :class:`ObserverFeed` carries a readout filter (an
:class:`Observer`) over the pieces the walker passes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from ..scipy_lazy import brentq
from .dynamics import NS_PER_S, FloatArray, Oscillator, propagate, propagate_scalar
from .inputs import InputSegments

Real = float | FloatArray
#: A piecewise-linear input as lists: start [int ns], force [N], slope [N/s] per segment.
SegmentLists = tuple[list[int], list[float], list[float]]

#: A displacement beyond ``gap * (1 + CONTACT_TOLERANCE)`` counts as reaching the stop.
CONTACT_TOLERANCE = 1e-12
_SCAN_CHUNK = 65_536
_SPLIT = 16
#: A walker drops the breakpoints it has passed once there are more than this many.
_COMPACT = 64
#: A held free piece whose contact bound is below the stop by this fraction stays free: its
#: bound can only fall as the piece goes on (:attr:`ContactSearch.clear_m`).
_CLEAR_MARGIN = 1e-9
#: Overdamped with the fast pole at least this many times the slow one: contacts are bracketed
#: from the closed form (:meth:`ContactSearch._overdamped`), not scanned.
_BRACKET_RATIO = 3.0


class ElectrodeBarrier(Protocol):
    """The nonlinear electrostatic pull the linear model leaves out: dynamic pull-in.

    The device layer implements it (:class:`mems_accel.device.model.ElectrodePull`); the
    walker asks it once per piece of the motion whether the real (nonlinear) mass would land
    on an electrode before the linear one does, and on which: +1 (x > 0) or, with two
    plates, -1.
    """

    def landing(
        self, x_m: float, v_m_per_s: float, force_n: float, *, duration_s: float
    ) -> tuple[float, float, int] | None:
        """``(offset_s, impact_speed, side)`` of a landing on an electrode, or None.

        From ``(x, v)`` under the linear model's input ``force_n`` [N] held for
        ``duration_s`` [s] (inf: until further notice).
        """


@dataclass(frozen=True)
class Stops:
    """The end stops of one axis: travel to either stop [m], restitution, sticking speed.

    ``latch``: the sense voltage's pull on the electrode stop (at the contact gap) exceeds the
    spring there, so a mass that reaches the electrode (x > 0) stays on it, without a bounce.
    ``opposite_electrode``: the stop at ``-travel`` is an electrode too (two plates, both
    biased), which the latch holds as well. ``barrier``: with a sense voltage, where the
    nonlinear pull lands the mass on an electrode before the linear motion reaches it
    (dynamic pull-in), asked at the start of every free piece of the motion from its state
    and input.
    """

    travel_m: float
    restitution: float = 0.0
    sticking_speed_m_per_s: float = 1.0e-3
    latch: bool = False
    barrier: ElectrodeBarrier | None = None
    opposite_electrode: bool = False

    def holds(self, side: int) -> bool:
        """Whether the sense voltage keeps a mass that reached the stop on ``side`` there."""
        return self.latch and (side > 0 or self.opposite_electrode)

    @classmethod
    def of(cls, stops: Stops | float) -> Stops:
        """``stops`` itself, or inelastic stops at that travel [m]."""
        return stops if isinstance(stops, Stops) else cls(stops)


@dataclass(frozen=True)
class AxisState:
    """Displacement [m], velocity [m/s] and stop (-1, 0 free, +1 at the electrode)."""

    x_m: float
    v_m_per_s: float
    stop: int = 0


@dataclass(frozen=True)
class ContactEvent:
    """The proof mass reached a stop at ``base_ns + offset_s`` with ``impact_speed``.

    ``pull_in``: the nonlinear electrostatic pull took it there (dynamic pull-in), before
    the linear motion would have arrived.
    """

    base_ns: int
    offset_s: float
    side: int
    impact_speed_m_per_s: float
    pull_in: bool = False


class Observer(Protocol):
    """What rides on a walker: fed every stretch of the motion, read at sample instants.

    The readout's front-end filter (:class:`~mems_accel.readout.filters.FilterObserver`) is
    one; the motion layer only needs this shape, so it does not import the readout.
    """

    state: tuple[float, ...]

    def advance(
        self,
        x_m: float,
        v_m_per_s: float,
        force_n: float,
        slope_n_per_s: float,
        tau_s: float,
        *,
        pinned: bool,
    ) -> None:
        """Move over ``tau_s`` [s] of a piece that starts at ``x_m``, ``v_m_per_s``, input."""

    def output(self, t_ns: int, x_m: float) -> float:
        """The observed value at ``t_ns`` [m], with the mass at ``x_m``."""


@dataclass(frozen=True)
class Piece:
    """Motion from ``base_ns + offset_s`` under ``u = force_n + slope_n_per_s * tau``."""

    base_ns: int
    offset_s: float
    state: AxisState
    force_n: float
    slope_n_per_s: float


def _scan_step_s(osc: Oscillator) -> float:
    """A step short enough that no two velocity zeros fall in one scan interval."""
    wd = osc.damped_frequency_rad_per_s
    if wd is not None:
        return 0.25 * math.pi / wd
    return 0.25 / max(abs(pole) for pole in osc.poles_per_s)


def _homogeneous_bound(osc: Oscillator) -> tuple[float, float]:
    """Upper bounds of ``|hc|`` and ``|hs|`` over tau >= 0 (undamped or critical)."""
    sigma = osc.decay_rate_per_s
    wd = osc.damped_frequency_rad_per_s
    if sigma == 0.0:
        assert wd is not None
        return 1.0, 1.0 / wd
    envelope = 1.0 / (math.e * sigma)  # e^(-sigma tau) tau <= 1 / (e sigma)
    if wd is not None:
        return 1.0, min(1.0 / wd, envelope)
    slow = min(abs(pole) for pole in osc.poles_per_s)
    return 1.0, max(envelope, 1.0 / (math.e * slow))


def contact_bound(
    osc: Oscillator,
    x0_m: Real,
    v0_m_per_s: Real,
    force_n: Real,
    slope_n_per_s: Real,
    tau_a_s: Real,
    tau_b_s: Real,
) -> FloatArray:
    """An upper bound of ``|x|`` over ``[tau_a, tau_b]`` of a free piece [m] (broadcasts).

    ``x = x_p(tau) + e0 hc + (e0' + sigma e0) hs`` (see
    :func:`~mems_accel.motion.dynamics.propagate`), with the linear particular part bounded at
    the ends and ``|hc|, |hs|`` by their maxima.
    """
    k = osc.stiffness_n_per_m
    x_start = (force_n - osc.damping_n_s_per_m * slope_n_per_s / k) / k
    v_part = slope_n_per_s / k
    e0 = x0_m - x_start
    de0 = v0_m_per_s - v_part
    ends = np.maximum(np.abs(x_start + v_part * tau_a_s), np.abs(x_start + v_part * tau_b_s))
    sigma = osc.decay_rate_per_s
    wd = osc.damped_frequency_rad_per_s
    if wd is not None:  # e0 hc + c1 hs = A e^(-sigma tau) cos(w_d tau - phi)
        amplitude = np.hypot(e0, (de0 + sigma * e0) / wd) * np.exp(-sigma * tau_a_s)
        return np.asarray(ends + amplitude, dtype=np.float64)
    if osc.damped_frequency_squared < 0.0:
        # hc = (e^(-s tau) + e^(-f tau)) / 2 <= e^(-s tau_a), and
        # hs = (e^(-s tau) - e^(-f tau)) / (f - s) <= min(e^(-s tau_a) / (f - s), 1 / (e s))
        # (the second from hs <= tau e^(-s tau)); the first is the tight one when f >> s.
        slow, fast = osc.overdamped_rates_per_s
        decay = np.exp(-slow * np.asarray(tau_a_s, dtype=np.float64))
        bound_s = np.minimum(decay / (fast - slow), 1.0 / (math.e * slow))
        homogeneous = np.abs(e0) * decay + np.abs(de0 + sigma * e0) * bound_s
        return np.asarray(ends + homogeneous, dtype=np.float64)
    bound_c, bound_s_critical = _homogeneous_bound(osc)
    homogeneous = np.abs(e0) * bound_c + np.abs(de0 + sigma * e0) * bound_s_critical
    return np.asarray(ends + homogeneous, dtype=np.float64)


def contact_bound_scalar(
    osc: Oscillator,
    x0_m: float,
    v0_m_per_s: float,
    force_n: float,
    slope_n_per_s: float,
    tau_a_s: float,
    tau_b_s: float,
) -> float:
    """:func:`contact_bound` of one interval in plain floats (every walker step asks it)."""
    k = osc.stiffness_n_per_m
    x_start = (force_n - osc.damping_n_s_per_m * slope_n_per_s / k) / k
    v_part = slope_n_per_s / k
    e0 = x0_m - x_start
    de0 = v0_m_per_s - v_part
    ends = max(abs(x_start + v_part * tau_a_s), abs(x_start + v_part * tau_b_s))
    sigma = osc.decay_rate_per_s
    wd = osc.damped_frequency_rad_per_s
    if wd is not None:
        return ends + math.hypot(e0, (de0 + sigma * e0) / wd) * math.exp(-sigma * tau_a_s)
    if osc.damped_frequency_squared < 0.0:
        slow, fast = osc.overdamped_rates_per_s
        decay = math.exp(-slow * tau_a_s)
        bound_s = min(decay / (fast - slow), 1.0 / (math.e * slow))
        return ends + abs(e0) * decay + abs(de0 + sigma * e0) * bound_s
    bound_c, bound_s_critical = _homogeneous_bound(osc)
    return ends + abs(e0) * bound_c + abs(de0 + sigma * e0) * bound_s_critical


def _x(osc: Oscillator, piece: Piece, tau: float) -> tuple[float, float]:
    """Displacement [m] and velocity [m/s] of a free piece at ``tau`` [s] after its start."""
    state = piece.state
    return propagate_scalar(
        osc, state.x_m, state.v_m_per_s, piece.force_n, piece.slope_n_per_s, tau
    )


class ContactSearch:
    """Where a free piece first reaches one of the stops at ``+-gap_m`` (see the module).

    Parameters
    ----------
    osc
        The axis's k, m, b.
    gap_m
        The travel to either stop [m].
    """

    def __init__(self, osc: Oscillator, gap_m: float) -> None:
        self.osc = osc
        self.gap_m = gap_m
        #: A displacement beyond this reaches a stop [m].
        self.limit_m = gap_m * (1.0 + CONTACT_TOLERANCE)
        #: A held piece (zero slope) whose bound is at most this never reaches a stop [m].
        #: Its bound is the same over every later interval but for the decay factor
        #: ``e^(-rate tau_a)``, which does not grow with ``tau_a``: the rounding of a later
        #: bound is a few ulp (1e-15) above this one at most, far inside the margin.
        self.clear_m = self.limit_m * (1.0 - _CLEAR_MARGIN)
        #: The bound :meth:`first` last computed [m] (inf: none).
        self.bound_m = math.inf

    def first(self, piece: Piece, tau_a: float, tau_b: float) -> tuple[float, int] | None:
        """The first tau in (tau_a, tau_b] at which the free piece reaches a stop."""
        if tau_b <= tau_a:
            self.bound_m = math.inf
            return None
        osc = self.osc
        state = piece.state
        bound = self.bound_m = contact_bound_scalar(
            osc, state.x_m, state.v_m_per_s, piece.force_n, piece.slope_n_per_s, tau_a, tau_b
        )
        limit = self.limit_m
        if bound <= limit:
            return None
        if osc.damped_frequency_squared < 0.0:
            slow, fast = osc.overdamped_rates_per_s
            if fast >= _BRACKET_RATIO * slow:
                return self._overdamped(piece, tau_a, tau_b, limit)
        return self._scan_range(piece, tau_a, tau_b, limit, bound)

    def _scan_range(
        self, piece: Piece, tau_a: float, tau_b: float, limit: float, bound: float
    ) -> tuple[float, int] | None:
        """:meth:`first` by a scan at a fraction of the period, ``|x| <= bound``.

        An interval longer than ``_SCAN_CHUNK`` scan steps is cut into ``_SPLIT`` parts, and
        only the parts whose own :func:`contact_bound` reaches the stop are searched, in time
        order: the cost grows with the log of the interval over the period, not with the
        interval (a 1 ms sample at w_n = 1e12 rad/s, the stiffest and lightest axis the
        ranges allow, would be 1e9 scan points).
        """
        osc = self.osc
        step = _scan_step_s(osc)
        count = max(2, math.ceil((tau_b - tau_a) / step) + 1)
        if count > _SCAN_CHUNK + 1:
            state = piece.state
            edges = np.linspace(tau_a, tau_b, _SPLIT + 1)
            bounds = contact_bound(
                osc,
                state.x_m,
                state.v_m_per_s,
                piece.force_n,
                piece.slope_n_per_s,
                edges[:-1],
                edges[1:],
            )
            for i in np.flatnonzero(bounds > limit).tolist():
                lo, hi = float(edges[i]), float(edges[i + 1])
                hit = self._scan_range(piece, lo, hi, limit, float(bounds[i]))
                if hit is not None:
                    return hit
            return None
        grid = np.linspace(tau_a, tau_b, count)
        # Between two scan points an extremum rises above the sampled values by at most
        # A (1 - cos(w_d h)) (oscillation) plus |x_p'| h (ramp); only intervals whose samples
        # come that close to the stop are refined.
        wd = osc.damped_frequency_rad_per_s
        if wd is None:
            margin = math.inf
        else:
            h = (tau_b - tau_a) / (count - 1)
            margin = (
                bound * (1.0 - math.cos(min(wd * h, math.pi)))
                + abs(piece.slope_n_per_s / osc.stiffness_n_per_m) * h
            )
        return self._scan(piece, grid, limit, margin)

    def _overdamped(
        self, piece: Piece, tau_a: float, tau_b: float, limit: float
    ) -> tuple[float, int] | None:
        """:meth:`first` of an overdamped axis, from the shape of its closed form.

        Over a piece ``x = c0 + c1 tau + A e^(-s tau) + B e^(-f tau)``, so
        ``x'' = P e^(-s tau) + Q e^(-f tau)`` changes sign at most once, at
        ``tau* = ln(-Q / P) / (f - s)``. On each side of it x is convex or concave and
        ``x'`` monotone: x has at most one extremum there, which the tangents at the two
        ends bound (a concave x lies below both). Only a stretch whose ends or tangent bound
        pass the stop needs a root: Brent's method on a bracket where x is monotone, so the
        cost is a few dozen evaluations whatever the damping (no grid at the fast time
        constant ``1 / f``, which is below 1e-13 s at b = 1 N s/m for the paper's device).
        """
        osc = self.osc
        slow, fast = osc.overdamped_rates_per_s
        state = piece.state
        x0, v0 = state.x_m, state.v_m_per_s
        u0 = piece.force_n / osc.mass_kg
        u1 = piece.slope_n_per_s / osc.mass_kg
        # x''(0) = P + Q and x'''(0) = -s P - f Q, written without the large b / m terms.
        p_slow = (u1 - slow * u0 + slow * slow * (v0 + fast * x0)) / (fast - slow)
        q_fast = (fast * u0 - fast * fast * (v0 + slow * x0) - u1) / (fast - slow)
        breaks = [tau_a]
        if p_slow * q_fast < 0.0 and abs(q_fast) > abs(p_slow):
            inflection = math.log(-q_fast / p_slow) / (fast - slow)
            if tau_a < inflection < tau_b:
                breaks.append(inflection)
        breaks.append(tau_b)
        lo = tau_a
        x_lo, v_lo = self._x(piece, lo)
        for hi in breaks[1:]:
            x_hi, v_hi = self._x(piece, hi)
            hit = self._contact_on_stretch(piece, (lo, x_lo, v_lo), (hi, x_hi, v_hi), limit)
            if hit is not None:
                return hit
            lo, x_lo, v_lo = hi, x_hi, v_hi
        return None

    def _contact_on_stretch(
        self,
        piece: Piece,
        start: tuple[float, float, float],
        end: tuple[float, float, float],
        limit: float,
    ) -> tuple[float, int] | None:
        """The first contact on a stretch where x is convex or concave (``(tau, x, v)`` ends)."""
        lo, x_lo, v_lo = start
        hi, x_hi, v_hi = end
        turn = None
        if v_lo * v_hi < 0.0:  # one extremum inside; the tangents at the two ends bound it
            cross = (x_hi - x_lo + v_lo * lo - v_hi * hi) / (v_lo - v_hi)
            tangent = x_lo + v_lo * (cross - lo)
            side = 1 if v_lo > 0.0 else -1  # rising to a maximum, or falling to a minimum
            if side * tangent > limit or abs(x_hi) > limit:
                turn = float(brentq(lambda t: self._x(piece, t)[1], lo, hi, xtol=1e-18))
                if side * self._x(piece, turn)[0] > limit:
                    return self._crossing(piece, lo, turn, side)
        if abs(x_hi) <= limit:
            return None
        side = 1 if x_hi > 0.0 else -1
        return self._crossing(piece, lo if turn is None else turn, hi, side)

    def _crossing(self, piece: Piece, lo: float, hi: float, side: int) -> tuple[float, int]:
        """Where x, monotone on ``[lo, hi]``, reaches the stop on ``side`` (past it at hi)."""
        target = self.gap_m
        start = side * self._x(piece, lo)[0]
        if start >= target:  # at the stop already (just released): the limit decides
            target = self.gap_m * (1.0 + CONTACT_TOLERANCE)
            if start >= target:
                return hi, side
        tau = brentq(lambda t: side * self._x(piece, t)[0] - target, lo, hi, xtol=1e-18)
        return float(tau), side

    def _x(self, piece: Piece, tau: float) -> tuple[float, float]:
        return _x(self.osc, piece, tau)

    def _scan(
        self, piece: Piece, grid: np.ndarray, limit: float, margin: float
    ) -> tuple[float, int] | None:
        x, v = propagate(
            self.osc,
            piece.state.x_m,
            piece.state.v_m_per_s,
            piece.force_n,
            piece.slope_n_per_s,
            grid,
        )
        outside = np.abs(x[1:]) > limit
        near = np.maximum(np.abs(x[:-1]), np.abs(x[1:])) + margin > limit
        turns = (v[:-1] * v[1:] < 0.0) & near
        for i in np.flatnonzero(outside | turns):
            lo, hi = float(grid[i]), float(grid[i + 1])
            if turns[i]:
                peak = brentq(lambda t: self._x(piece, t)[1], lo, hi, xtol=1e-18)
                x_peak = self._x(piece, peak)[0]
                if abs(x_peak) > limit:
                    hi = peak
                elif not outside[i]:
                    continue
            side = 1 if self._x(piece, hi)[0] > 0 else -1
            inside = self._inside_after(piece, lo, hi, side)
            if inside is None:  # it never leaves the stop measurably: contact at once
                return hi, side
            tau = brentq(
                lambda t, s=side: s * self._x(piece, t)[0] - self.gap_m, inside, hi, xtol=1e-18
            )
            return float(tau), side
        return None

    def _inside_after(self, piece: Piece, lo: float, hi: float, side: int) -> float | None:
        """``lo`` if the mass is inside the gap there, else the first probe after it that is.

        A piece that starts at a stop (just released) is exactly at the gap at ``lo``; the
        crossing sought is the return, so the bracket must start where it has left.
        """
        if side * self._x(piece, lo)[0] < self.gap_m:
            return lo
        for fraction in np.geomspace(1e-12, 1.0, 121)[:-1]:
            probe = lo + (hi - lo) * float(fraction)
            if side * self._x(piece, probe)[0] < self.gap_m:
                return probe
        return None


class ObserverFeed:
    """Carries an :class:`Observer` over the pieces of a walker, up to the last instant asked.

    The walker calls :meth:`begin` when a piece starts (the feed then finishes the previous
    one) and :meth:`reach` when a state is asked within the current piece.
    """

    def __init__(self, observer: Observer, osc: Oscillator) -> None:
        self.observer = observer
        self.osc = osc
        self._piece: Piece | None = None
        self._fed_s = 0.0  # tau of the current piece up to which the observer has it
        self._fed_ns: int | None = None  # the same instant when it is a whole nanosecond
        self._fed_state = (0.0, 0.0)  # (x, v) there: where the next stretch starts

    def begin(self, piece: Piece) -> None:
        """A new piece starts: feed the previous one to its end, then start on ``piece``."""
        old = self._piece
        whole_ns = piece.base_ns if piece.offset_s == 0.0 else None
        if old is not None:
            end = (piece.base_ns - old.base_ns) / NS_PER_S + piece.offset_s - old.offset_s
            self.reach(end, whole_ns)
        self._piece = piece
        self._fed_s = 0.0
        self._fed_ns = whole_ns
        self._fed_state = (piece.state.x_m, piece.state.v_m_per_s)

    def reach(
        self, tau_end: float, end_ns: int | None, end_state: AxisState | None = None
    ) -> None:
        """Give the observer the current piece from where it stopped to ``tau_end`` [s].

        Between whole-nanosecond instants the length is taken from their integer difference,
        so equal sample periods give equal lengths (and reuse one transition). ``end_state``
        (the state at ``tau_end``, when the caller has it) starts the next stretch.
        """
        piece = self._piece
        assert piece is not None
        tau_a = self._fed_s
        if tau_end <= tau_a:
            return
        if end_ns is not None and self._fed_ns is not None:
            length = (end_ns - self._fed_ns) / NS_PER_S
        else:
            length = tau_end - tau_a
        x, v = self._fed_state
        force = piece.force_n + piece.slope_n_per_s * tau_a
        pinned = piece.state.stop != 0
        self.observer.advance(x, v, force, piece.slope_n_per_s, length, pinned=pinned)
        self._fed_s = tau_end
        self._fed_ns = end_ns
        if end_state is None:
            self._fed_state = (x, v) if pinned else _x(self.osc, piece, tau_end)
        else:
            self._fed_state = (end_state.x_m, end_state.v_m_per_s)


class AxisTrajectory:
    """The exact motion of one axis under a piecewise-linear input, evaluated forward.

    Parameters
    ----------
    osc
        The axis's k, m, b.
    stops
        The stops (:class:`Stops`), or just the travel to each stop [m] (inelastic).
    segments
        The force on the proof mass (:class:`~mems_accel.motion.inputs.InputSegments`).
    start_ns
        When ``state`` holds [int ns].
    state
        The state at ``start_ns`` (at rest, free, by default).
    record
        Keep every piece (for vectorized evaluation of many samples afterwards).
    observer
        A readout filter (:class:`Observer`, e.g.
        :class:`~mems_accel.readout.filters.FilterObserver`) fed, by an :class:`ObserverFeed`,
        with every stretch of the motion the walker passes, up to the last instant asked.

    At a stop the proof mass rebounds with ``restitution`` times its impact speed, unless the
    rebound would be slower than ``sticking_speed_m_per_s`` (always so with restitution 0):
    then it stays on the stop. A bounce loses ``1 - e^2`` of the impact's kinetic energy.
    """

    def __init__(
        self,
        osc: Oscillator,
        stops: Stops | float,
        segments: InputSegments,
        start_ns: int,
        state: AxisState | None = None,
        *,
        record: bool = False,
        observer: Observer | None = None,
    ) -> None:
        self.osc = osc
        self._feed = None if observer is None else ObserverFeed(observer, osc)
        self._piece: Piece
        stops = Stops.of(stops)
        self._search = ContactSearch(osc, stops.travel_m)
        self.gap_m = stops.travel_m
        self.restitution = stops.restitution
        self.sticking_speed_m_per_s = stops.sticking_speed_m_per_s
        self._holds = stops.holds
        self._barrier = stops.barrier
        self._landing: tuple[float, float, int] | None = None  # the current piece's pull-in
        seen = segments.from_time(start_ns)
        #: The input as plain lists (start [int ns], force [N], slope [N/s]): the walk reads
        #: one breakpoint at a time, and a live walker gains one per command. Appends extend
        #: them in place, a compaction makes new ones.
        self._lists: SegmentLists = (
            seen.start_ns.tolist(),
            seen.force_n.tolist(),
            seen.slope_n_per_s.tolist(),
        )
        self._segments: InputSegments | None = seen  # the lists as arrays, made when asked
        self._next = 1  # index of the next breakpoint in self._lists
        self.contacts: list[ContactEvent] = []
        self.pieces: list[Piece] = []
        self._record = record
        force, slope = self._lists[1][0], self._lists[2][0]
        self._start(Piece(start_ns, 0.0, state or AxisState(0.0, 0.0), force, slope))

    @property
    def segments(self) -> InputSegments:
        """The input force it walks [N], seen from its start."""
        if self._segments is None:
            starts, forces, slopes = self._lists
            self._segments = InputSegments(
                np.array(starts, dtype=np.int64),
                np.array(forces, dtype=np.float64),
                np.array(slopes, dtype=np.float64),
            )
        return self._segments

    @property
    def segment_lists(self) -> SegmentLists:
        """:attr:`segments` as lists (start [int ns], force [N], slope [N/s]); read them, never
        write. A later :meth:`append` extends them; a compaction leaves them as they are and
        walks new ones."""
        return self._lists

    @property
    def piece(self) -> Piece:
        """The piece of the motion it is on: where it last started (a breakpoint, a contact,
        a release, or its own start), with the state and input there."""
        return self._piece

    @property
    def observer(self) -> Observer | None:
        """The readout filter that rides on this walker (None: none)."""
        return None if self._feed is None else self._feed.observer

    # -- the current piece ------------------------------------------------------------------

    def _start(self, piece: Piece) -> None:
        x = piece.state.x_m
        if piece.state.stop == 0 and abs(x) > self.gap_m * (1.0 + CONTACT_TOLERANCE):
            side = 1 if x > 0 else -1  # started beyond a stop: it is at the stop
            piece = Piece(
                piece.base_ns,
                piece.offset_s,
                AxisState(side * self.gap_m, 0.0, side),
                piece.force_n,
                piece.slope_n_per_s,
            )
        if self._feed is not None:
            self._feed.begin(piece)
        self._piece = piece
        self._scanned_s = 0.0  # tau up to which the free piece is known to be contact-free
        self._landing = self._pull_in(piece) if self._barrier is not None else None
        #: The piece is free, held, with no pull-in, and its contact bound stays below the
        #: stops (:attr:`ContactSearch.clear_m`): :meth:`state_at` needs no contact search.
        self._clear = False
        if self._record:
            self.pieces.append(piece)

    def _pull_in(self, piece: Piece) -> tuple[float, float, int] | None:
        """Where the nonlinear pull lands the free piece on an electrode (tau, speed, side)."""
        assert self._barrier is not None
        if piece.state.stop:
            return None
        starts = self._lists[0]
        duration = math.inf
        if self._next < len(starts):
            duration = (starts[self._next] - piece.base_ns) / NS_PER_S - piece.offset_s
        # A ramp is judged by its force at the end of the piece (its start when open-ended).
        end = duration if math.isfinite(duration) else 0.0
        force = piece.force_n + piece.slope_n_per_s * end
        state = piece.state
        return self._barrier.landing(state.x_m, state.v_m_per_s, force, duration_s=duration)

    def _tau(self, t_ns: int) -> float:
        return (t_ns - self._piece.base_ns) / NS_PER_S - self._piece.offset_s

    def _evaluate(self, tau: float) -> AxisState:
        piece = self._piece
        if piece.state.stop:
            return piece.state
        x, v = _x(self.osc, piece, tau)
        limit = self.gap_m
        return AxisState(min(max(x, -limit), limit), v)

    def _continue_at(self, tau: float, state: AxisState) -> None:
        piece = self._piece
        offset = piece.offset_s + tau
        whole = math.floor(offset * NS_PER_S)
        self._start(
            Piece(
                piece.base_ns + whole,
                offset - whole / NS_PER_S,
                state,
                piece.force_n + piece.slope_n_per_s * tau,
                piece.slope_n_per_s,
            )
        )

    def _run_until(self, end_ns: int) -> None:
        """Handle every contact and release up to ``end_ns`` (pieces change on the way)."""
        if self._clear:  # no contact on this piece: the search would find none
            tau_end = self._tau(end_ns)
            if tau_end > self._scanned_s:
                self._scanned_s = tau_end
            return
        while True:
            piece = self._piece
            tau_end = self._tau(end_ns)
            side = piece.state.stop
            if side:
                release = self._release_tau(piece, side)
                if release is None or release > tau_end:
                    return
                self._continue_at(release, AxisState(side * self.gap_m, 0.0, 0))
                continue
            hit = self._search.first(piece, self._scanned_s, tau_end)
            landing = self._landing
            if (
                landing is not None
                and landing[0] <= tau_end
                and (hit is None or landing[0] < hit[0])
            ):
                tau, speed, side = landing  # dynamic pull-in: the nonlinear pull got there first
                event = ContactEvent(
                    piece.base_ns, piece.offset_s + tau, side, speed, pull_in=True
                )
                self._land(tau, side, event)
                continue
            if hit is None:
                self._scanned_s = max(self._scanned_s, tau_end)
                self._clear = (
                    landing is None
                    and piece.slope_n_per_s == 0.0
                    and self._search.bound_m <= self._search.clear_m
                )
                return
            tau, side = hit
            _, v = _x(self.osc, piece, tau)
            self._land(tau, side, ContactEvent(piece.base_ns, piece.offset_s + tau, side, abs(v)))

    def _land(self, tau: float, side: int, event: ContactEvent) -> None:
        """The mass reaches a stop at ``tau``: held, bounced or resting there."""
        self.contacts.append(event)
        rebound = self.restitution * event.impact_speed_m_per_s
        if self._holds(side):  # held on the electrode by the sense voltage
            self._continue_at(tau, AxisState(side * self.gap_m, 0.0, side))
        elif rebound > self.sticking_speed_m_per_s:  # a bounce: leaves the stop at once
            self._continue_at(tau, AxisState(side * self.gap_m, -side * rebound, 0))
        else:
            self._continue_at(tau, AxisState(side * self.gap_m, 0.0, side))

    def _release_tau(self, piece: Piece, side: int) -> float | None:
        """When the force stops pushing into the stop (tau, or None: never)."""
        if self._holds(side):
            return None
        hold = self.osc.stiffness_n_per_m * self.gap_m  # spring force at the stop
        push = side * piece.force_n - hold
        if push < 0.0:
            return 0.0
        rate = side * piece.slope_n_per_s
        if rate >= 0.0:
            return None
        return push / -rate

    # -- public -----------------------------------------------------------------------------

    def append(self, start_ns: int, force_n: float, slope_n_per_s: float = 0.0) -> None:
        """Add a segment from ``start_ns``: after every breakpoint and every state asked.

        A held force equal to the held one before it adds no breakpoint: the input is the
        same, and it stays the one :meth:`InputSegments.from_time` gives (which merges such
        segments), so the pieces, and their bits, are those of an offline walk.
        """
        starts, forces, slopes = self._lists
        if slope_n_per_s == 0.0 and slopes[-1] == 0.0 and forces[-1] == force_n:
            return
        starts.append(int(start_ns))
        forces.append(float(force_n))
        slopes.append(float(slope_n_per_s))
        self._segments = None

    def _compact(self) -> None:
        """Forget the breakpoints already passed (a live walker takes commands forever)."""
        keep = self._next - 1  # the current segment stays first
        starts, forces, slopes = self._lists
        self._lists = (starts[keep:], forces[keep:], slopes[keep:])
        self._segments = None
        self._next = 1

    def state_at(self, t_ns: int) -> AxisState:
        """The state at ``t_ns``; calls must not go back in time."""
        starts = self._lists[0]
        if self._next < len(starts) and starts[self._next] <= t_ns:
            self._pass_breakpoints(t_ns)
        if self._next > _COMPACT:
            self._compact()
        if self._clear:  # the common case, in one place: no contact search, no pull-in
            piece = self._piece
            tau = (t_ns - piece.base_ns) / NS_PER_S - piece.offset_s
            if tau > self._scanned_s:  # max(), as _run_until keeps it
                self._scanned_s = tau
            start = piece.state
            x, v = propagate_scalar(
                self.osc, start.x_m, start.v_m_per_s, piece.force_n, piece.slope_n_per_s, tau
            )
            limit = self.gap_m
            state = AxisState(min(max(x, -limit), limit), v)
        else:
            self._run_until(t_ns)
            tau = self._tau(t_ns)
            state = self._evaluate(tau)
        if self._feed is not None:
            self._feed.reach(tau, t_ns, state)
        return state

    def _pass_breakpoints(self, t_ns: int) -> None:
        """Walk every breakpoint at or before ``t_ns``: a new piece starts at each."""
        starts, forces, slopes = self._lists
        while self._next < len(starts) and starts[self._next] <= t_ns:
            boundary = starts[self._next]
            self._run_until(boundary)
            state = self._evaluate(self._tau(boundary))
            force = forces[self._next]
            slope = slopes[self._next]
            self._next += 1
            self._start(Piece(boundary, 0.0, state, force, slope))
