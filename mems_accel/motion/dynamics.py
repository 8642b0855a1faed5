"""Exact solution of the spring-proof-mass equation m x'' + b x' + k x = u(t).

Over an interval where the force is linear in time, ``u(t0 + tau) = u0 + u1 tau`` (constant
for a zero-order hold, a ramp for a first-order hold), the solution is known in closed form
for every b >= 0. :func:`propagate` evaluates it directly from the interval's start, at any
number of offsets tau at once. Nothing here steps a recurrence with fixed coefficients, so
there is no frequency error from rounded coefficients and no drift: the only error is the
rounding of ``w tau`` itself (about 1e-16 of the phase).

Notation: ``w_n^2 = k / m``, ``sigma = b / (2 m)``, ``w_d^2 = w_n^2 - sigma^2`` (negative when
overdamped). The free response is written with the two functions
``hc = e^(-sigma tau) c(tau)`` and ``hs = e^(-sigma tau) s(tau)``, where ``c = cos(w_d tau)`` and
``s = sin(w_d tau) / w_d`` (underdamped), ``c = 1`` and ``s = tau`` (critical),
``c = cosh(g tau)`` and ``s = sinh(g tau) / g`` with ``g^2 = -w_d^2`` (overdamped); ``hs / m``
is the impulse response. The forced responses to a constant and a linear force are its first
and second integrals (:func:`forced_modes`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
Regime = Literal['undamped', 'underdamped', 'critical', 'overdamped']

#: Nanoseconds per second; time is integer nanoseconds everywhere, seconds only for tau.
NS_PER_S = 1_000_000_000

#: Below this many time constants (|fastest pole| tau) the forced responses are summed as
#: power series: their closed forms lose (|p| tau)^-2 of precision to cancellation there.
SERIES_LIMIT = 1.0
_SERIES_TERMS = 28


@dataclass(frozen=True, kw_only=True)
class Oscillator:
    """A damped harmonic oscillator m x'' + b x' + k x = u, SI units.

    Attributes
    ----------
    stiffness_n_per_m
        k > 0 [N/m].
    mass_kg
        m > 0 [kg].
    damping_n_s_per_m
        b >= 0 [N s/m].
    """

    stiffness_n_per_m: float
    mass_kg: float
    damping_n_s_per_m: float = 0.0

    @cached_property
    def natural_frequency_rad_per_s(self) -> float:
        """``w_n = sqrt(k / m)`` [rad/s]."""
        return math.sqrt(self.stiffness_n_per_m / self.mass_kg)

    @property
    def natural_frequency_hz(self) -> float:
        """``f_n = w_n / (2 pi)`` [Hz]."""
        return self.natural_frequency_rad_per_s / (2.0 * math.pi)

    @cached_property
    def decay_rate_per_s(self) -> float:
        """``sigma = b / (2 m)`` [1/s]."""
        return self.damping_n_s_per_m / (2.0 * self.mass_kg)

    @property
    def damping_ratio(self) -> float:
        """``zeta = b / (2 sqrt(k m))`` [-]."""
        return self.damping_n_s_per_m / (2.0 * math.sqrt(self.stiffness_n_per_m * self.mass_kg))

    @property
    def quality_factor(self) -> float | None:
        """``Q = sqrt(k m) / b = 1 / (2 zeta)``, None when undamped."""
        if self.damping_n_s_per_m == 0.0:
            return None
        return math.sqrt(self.stiffness_n_per_m * self.mass_kg) / self.damping_n_s_per_m

    @cached_property
    def damped_frequency_squared(self) -> float:
        """``w_d^2 = w_n^2 - sigma^2`` [rad^2/s^2], as ``(w_n - sigma)(w_n + sigma)``."""
        wn = self.natural_frequency_rad_per_s
        sigma = self.decay_rate_per_s
        return (wn - sigma) * (wn + sigma)

    @cached_property
    def damped_frequency_rad_per_s(self) -> float | None:
        """``w_d`` [rad/s]; None unless underdamped (or undamped)."""
        wd2 = self.damped_frequency_squared
        return math.sqrt(wd2) if wd2 > 0.0 else None

    @property
    def regime(self) -> Regime:
        """Which closed form applies."""
        if self.damping_n_s_per_m == 0.0:
            return 'undamped'
        wd2 = self.damped_frequency_squared
        if wd2 > 0.0:
            return 'underdamped'
        return 'critical' if wd2 == 0.0 else 'overdamped'

    @cached_property
    def poles_per_s(self) -> tuple[complex, complex]:
        """The roots of ``m s^2 + b s + k`` [1/s]."""
        sigma = self.decay_rate_per_s
        wd2 = self.damped_frequency_squared
        if wd2 >= 0.0:
            wd = math.sqrt(wd2)
            return complex(-sigma, wd), complex(-sigma, -wd)
        gamma = math.sqrt(-wd2)
        return complex(-(self.natural_frequency_rad_per_s**2) / (sigma + gamma)), complex(
            -sigma - gamma
        )

    @cached_property
    def overdamped_rates_per_s(self) -> tuple[float, float]:
        """The decay rates ``(s, f)``, ``s < f``, of an overdamped axis [1/s].

        ``s = w_n^2 / (sigma + g)`` and ``f = sigma + g`` (``s f = w_n^2``). The step
        response ``j1 = (1 - hc - sigma hs) / w_n^2`` is then summed as
        ``((1 - e^(-s tau)) / s - (1 - e^(-f tau)) / f) / (f - s)``: the difference form
        cancels to ``eps / (s tau)`` of the static value when ``f >> s`` (heavy damping,
        where ``x`` creeps at the slow rate).
        """
        sigma = self.decay_rate_per_s
        gamma = math.sqrt(-self.damped_frequency_squared)
        return self.natural_frequency_rad_per_s**2 / (sigma + gamma), sigma + gamma

    @cached_property
    def fastest_pole_per_s(self) -> float:
        """The largest pole magnitude [1/s]: ``w_n`` unless overdamped."""
        return max(abs(pole) for pole in self.poles_per_s)

    @cached_property
    def series_coefficients(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Taylor coefficients of ``j1 / tau^2``, ``j2 / tau^3`` in ``z = p tau``, highest first.

        ``p`` is :attr:`fastest_pole_per_s`. ``hs = sum a_n tau^n / n!`` with ``a_0 = 0,
        a_1 = 1``, ``a_(n+2) = -2 sigma a_(n+1) - w_n^2 a_n``; ``j1 = sum a_n tau^(n+1) / (n+1)!``,
        ``j2 = sum a_n tau^(n+2) / (n+2)!``. The coefficients are those of the scaled
        ``b_n = a_n / p^(n-1)`` (``b_(n+2) = -(2 sigma / p) b_(n+1) - (w_n / p)^2 b_n``, both
        factors at most 2): ``a_n`` itself grows as ``(2 sigma)^n`` and overflows (inf, then
        NaN in the sums) for the heavily overdamped axes the parameter ranges allow.
        """
        p = self.fastest_pole_per_s
        ratio_sigma = 2.0 * self.decay_rate_per_s / p
        ratio_wn2 = (self.natural_frequency_rad_per_s / p) ** 2
        b = [0.0, 1.0]
        for _ in range(_SERIES_TERMS):
            b.append(-ratio_sigma * b[-1] - ratio_wn2 * b[-2])
        top = range(_SERIES_TERMS, 0, -1)
        return (
            tuple(b[n] / math.factorial(n + 1) for n in top),
            tuple(b[n] / math.factorial(n + 2) for n in top),
        )


def modes(osc: Oscillator, tau_s: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """The two homogeneous solutions ``(hc, hs)`` at offsets ``tau_s`` [s] (see module doc).

    ``hc(0) = 1, hc'(0) = -sigma`` and ``hs(0) = 0, hs'(0) = 1``. Written without
    cancellation or overflow in every regime: the overdamped pair uses
    ``e^(-sigma tau) sinh(g tau) = e^(-(sigma - g) tau) (1 - e^(-2 g tau)) / 2`` with
    ``sigma - g = w_n^2 / (sigma + g)``.
    """
    tau = np.asarray(tau_s, dtype=np.float64)
    sigma = osc.decay_rate_per_s
    wd2 = osc.damped_frequency_squared
    if wd2 > 0.0:
        wd = math.sqrt(wd2)
        phase = wd * tau
        if sigma == 0.0:
            return np.cos(phase), np.sin(phase) / wd
        decay = np.exp(-sigma * tau)
        return decay * np.cos(phase), decay * np.sin(phase) / wd
    if wd2 == 0.0:
        decay = np.exp(-sigma * tau)
        return decay, decay * tau
    gamma = math.sqrt(-wd2)
    slow = 0.5 * np.exp(-(osc.natural_frequency_rad_per_s**2 / (sigma + gamma)) * tau)
    fast = np.exp(-2.0 * gamma * tau)
    return slow * (1.0 + fast), slow * -np.expm1(-2.0 * gamma * tau) / gamma


def forced_modes(
    osc: Oscillator,
    tau_s: ArrayLike,
    free: tuple[FloatArray, FloatArray] | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Responses ``(j1, j2)`` to a unit force step and a unit force ramp, times m.

    ``m x'' + b x' + k x = m`` from rest gives ``x = j1 = (1 - hc - sigma hs) / w_n^2``;
    a force ``m tau`` gives ``x = j2 = (tau - 2 sigma j1 - hs) / w_n^2`` (``j2' = j1``,
    ``j1' = hs``). Where ``|p| tau < SERIES_LIMIT`` both come from the Taylor series of the
    impulse response ``hs = sum a_n tau^n / n!``, ``a_0 = 0, a_1 = 1``,
    ``a_(n+2) = -2 sigma a_(n+1) - w_n^2 a_n``, integrated term by term (summed in
    ``p tau``, see :attr:`Oscillator.series_coefficients`). Overdamped, ``j1`` is summed
    without cancellation (:attr:`Oscillator.overdamped_rates_per_s`).
    ``free`` is ``modes(osc, tau_s)`` when the caller has it already.
    """
    tau = np.asarray(tau_s, dtype=np.float64)
    sigma = osc.decay_rate_per_s
    wn2 = osc.natural_frequency_rad_per_s**2
    hc, hs = modes(osc, tau) if free is None else free
    if osc.damped_frequency_squared < 0.0:  # see overdamped_rates_per_s
        slow, fast = osc.overdamped_rates_per_s
        j1 = (-np.expm1(-slow * tau) / slow + np.expm1(-fast * tau) / fast) / (fast - slow)
    else:
        j1 = (1.0 - hc - sigma * hs) / wn2
    j2 = (tau - 2.0 * sigma * j1 - hs) / wn2
    small = np.abs(tau) * osc.fastest_pole_per_s < SERIES_LIMIT
    if np.any(small):
        c1, c2 = osc.series_coefficients
        t = tau[small]
        z = t * osc.fastest_pole_per_s
        j1 = np.where(small, 0.0, j1)
        j2 = np.where(small, 0.0, j2)
        j1[small] = t * t * np.polyval(c1, z)
        j2[small] = t * t * t * np.polyval(c2, z)
    return j1, j2


def propagate(
    osc: Oscillator,
    x0_m: ArrayLike,
    v0_m_per_s: ArrayLike,
    force_n: ArrayLike,
    slope_n_per_s: ArrayLike,
    tau_s: ArrayLike,
) -> tuple[FloatArray, FloatArray]:
    """Exact state after ``tau_s`` [s] under ``u = force_n + slope_n_per_s * tau``.

    Every argument broadcasts (one interval, many offsets; or many intervals at once).
    With the modes of :func:`modes` and :func:`forced_modes`:

    ``x = x0 (hc + sigma hs) + v0 hs + (u0 j1 + u1 j2) / m``,
    ``v = -x0 w_n^2 hs + v0 (hc - sigma hs) + (u0 hs + u1 j1) / m``.

    Returns
    -------
    (x, v)
        Displacement [m] and velocity [m/s].
    """
    tau = np.asarray(tau_s, dtype=np.float64)
    x0 = np.asarray(x0_m, dtype=np.float64)
    v0 = np.asarray(v0_m_per_s, dtype=np.float64)
    u0 = np.asarray(force_n, dtype=np.float64) / osc.mass_kg
    u1 = np.asarray(slope_n_per_s, dtype=np.float64) / osc.mass_kg
    sigma = osc.decay_rate_per_s
    hc, hs = modes(osc, tau)
    j1, j2 = forced_modes(osc, tau, (hc, hs))
    x = x0 * (hc + sigma * hs) + v0 * hs + u0 * j1 + u1 * j2
    v = (
        -x0 * (osc.natural_frequency_rad_per_s**2 * hs)
        + v0 * (hc - sigma * hs)
        + (u0 * hs + u1 * j1)
    )
    return x, v


def propagate_scalar(
    osc: Oscillator,
    x0_m: float,
    v0_m_per_s: float,
    force_n: float,
    slope_n_per_s: float,
    tau_s: float,
) -> tuple[float, float]:
    """:func:`propagate` for one instant, in plain floats (the live node's hot path).

    The same formulas as the vectorized functions, term for term; a test holds the two to
    agree within a few ulp over the regimes. The four modes at ``tau_s`` depend on the
    oscillator and ``tau_s`` only, and a live walker asks the same few offsets again and
    again (0 at a breakpoint, one sample period): they are kept per oscillator, so the same
    offset gives the same bits. The cache is keyed by the offset's value, a zero by its sign
    (``-0.0`` and ``0.0`` compare equal but give modes of different signs), at most
    :data:`_MODE_CACHE` offsets (then it starts again empty).
    """
    constants = osc.__dict__.get('_scalar_constants')
    if constants is None:
        constants = _scalar_constants(osc)
    sigma, wn2, mass, cache = constants
    key: float | str = tau_s
    if tau_s == 0.0:
        key = '+0' if math.copysign(1.0, tau_s) > 0.0 else '-0'
    modes_at = cache.get(key)
    if modes_at is None:
        modes_at = _scalar_modes_uncached(osc, tau_s)
        if len(cache) >= _MODE_CACHE:
            cache.clear()
        cache[key] = modes_at
    hc, hs, j1, j2 = modes_at
    u0 = force_n / mass
    u1 = slope_n_per_s / mass
    x = x0_m * (hc + sigma * hs) + v0_m_per_s * hs + u0 * j1 + u1 * j2
    v = -x0_m * (wn2 * hs) + v0_m_per_s * (hc - sigma * hs) + (u0 * hs + u1 * j1)
    return x, v


#: Offsets [s] whose scalar modes one oscillator keeps (:func:`propagate_scalar`).
_MODE_CACHE = 64


_ModeCache = dict[float | str, tuple[float, float, float, float]]


def _scalar_constants(osc: Oscillator) -> tuple[float, float, float, _ModeCache]:
    """``(sigma, w_n^2, m, modes cache)`` of an oscillator, made once and kept on it (the
    values :func:`propagate_scalar` reads at every call, computed as it computed them)."""
    constants: tuple[float, float, float, _ModeCache] = (
        osc.decay_rate_per_s,
        osc.natural_frequency_rad_per_s**2,
        osc.mass_kg,
        {},
    )
    osc.__dict__['_scalar_constants'] = constants
    return constants


def _scalar_modes_uncached(osc: Oscillator, tau_s: float) -> tuple[float, float, float, float]:
    """``(hc, hs, j1, j2)`` at ``tau_s`` [s]: :func:`modes` and :func:`forced_modes` term for
    term, in plain floats."""
    sigma = osc.decay_rate_per_s
    wn2 = osc.natural_frequency_rad_per_s**2
    wd2 = osc.damped_frequency_squared
    if wd2 > 0.0:
        wd = math.sqrt(wd2)
        decay = math.exp(-sigma * tau_s) if sigma else 1.0
        hc = decay * math.cos(wd * tau_s)
        hs = decay * math.sin(wd * tau_s) / wd
    elif wd2 == 0.0:
        hc = math.exp(-sigma * tau_s)
        hs = hc * tau_s
    else:
        gamma = math.sqrt(-wd2)
        slow = 0.5 * math.exp(-(wn2 / (sigma + gamma)) * tau_s)
        hc = slow * (1.0 + math.exp(-2.0 * gamma * tau_s))
        hs = slow * -math.expm1(-2.0 * gamma * tau_s) / gamma
    if abs(tau_s) * osc.fastest_pole_per_s < SERIES_LIMIT:
        c1, c2 = osc.series_coefficients
        z = tau_s * osc.fastest_pole_per_s
        p1 = p2 = 0.0
        for a1, a2 in zip(c1, c2, strict=True):
            p1 = p1 * z + a1
            p2 = p2 * z + a2
        j1 = tau_s * tau_s * p1
        j2 = tau_s * tau_s * tau_s * p2
    else:
        if wd2 < 0.0:
            slow, fast = osc.overdamped_rates_per_s
            j1 = (-math.expm1(-slow * tau_s) / slow + math.expm1(-fast * tau_s) / fast) / (
                fast - slow
            )
        else:
            j1 = (1.0 - hc - sigma * hs) / wn2
        j2 = (tau_s - 2.0 * sigma * j1 - hs) / wn2
    return hc, hs, j1, j2


@dataclass(frozen=True)
class Discretization:
    """The exact discrete-time system of one step h for ``s = [x, v]``.

    ZOH (input held over the step): ``s[n+1] = state_matrix s[n] + input_now u[n]``
    (``input_next`` is zero). FOH (input linear between samples):
    ``s[n+1] = state_matrix s[n] + input_now u[n] + input_next u[n+1]``.
    """

    step_ns: int
    hold: Literal['zoh', 'foh']
    state_matrix: FloatArray
    input_now: FloatArray
    input_next: FloatArray


@functools.lru_cache(maxsize=64)
def discretize(
    osc: Oscillator, step_ns: int, hold: Literal['zoh', 'foh'] = 'zoh'
) -> Discretization:
    """Exact discretization of the oscillator for a step of ``step_ns`` nanoseconds.

    Cached per (oscillator, step, hold): the force-feedback loop asks for the same step at
    every chunk (0.7 ms each, more than the loop's own work at 1 kHz output). The arrays are
    shared between callers: read them, never write.

    The columns come from :func:`propagate` over one step: the free responses to unit
    initial displacement and velocity, the forced response to a unit constant force ``g0``
    and to a unit force slope ``g1``. For FOH, ``u = u[n] + (u[n+1] - u[n]) tau / h`` gives
    ``input_now = g0 - g1 / h`` and ``input_next = g1 / h``.
    """
    h = step_ns / NS_PER_S
    columns = [
        propagate(osc, *basis, h)
        for basis in (
            (1.0, 0.0, 0.0, 0.0),
            (0.0, 1.0, 0.0, 0.0),
            (0.0, 0.0, 1.0, 0.0),
            (0.0, 0.0, 0.0, 1.0),
        )
    ]
    x_free, v_free, g0, g1 = (np.array([float(x), float(v)]) for x, v in columns)
    state_matrix = np.column_stack([x_free, v_free])
    if hold == 'zoh':
        arrays = (state_matrix, g0, np.zeros(2))
    else:
        arrays = (state_matrix, g0 - g1 / h, g1 / h)
    for array in arrays:
        array.flags.writeable = False  # shared through the cache
    return Discretization(step_ns, hold, *arrays)
