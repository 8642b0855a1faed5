"""Thermomechanical (Brownian) noise of a proof mass, exact at any sampling.

The gas or the structure that damps the mass also shakes it (fluctuation-dissipation): a
white force of one-sided density ``S_F = 4 kB T b`` [N^2/Hz]. Driven by it, the state
``s = (x, v)`` of ``m x'' + b x' + k x = F`` is a stationary Gauss-Markov process with the
equipartition covariance ``P = diag(kB T / k, kB T / m)``. Over any interval ``tau`` it moves
exactly as

    s(t + tau) = Phi(tau) s(t) + w,   w ~ N(0, Q(tau)),   Q(tau) = P - Phi(tau) P Phi(tau)^T,

with ``Phi`` the oscillator's free transition (:func:`mems_accel.dynamics.discretize`). So the
samples have the continuous process's statistics whatever the stamps are: the variance is
``kB T / k`` at 1 kHz and at 1 MHz, and the PSD of ``x`` is ``S_F / |k - m w^2 + j b w|^2``.
Because the model is linear, the noise adds to the deterministic response (superposition).
With ``b = 0`` there is no coupling to the bath: the mass keeps the thermal amplitude it was
drawn with at the start (``Q = 0``), as an undamped mode in equilibrium does.
"""

from __future__ import annotations

import math

import numpy as np

from .constants import BOLTZMANN_J_PER_K
from .dynamics import Oscillator, discretize

Matrix2 = tuple[float, float, float, float]
_BLOCK = 4096


class Normals:
    """Standard normal draws from a seeded generator, handed out one at a time.

    Drawn in blocks: the sequence is the same whatever the block size, so a live node that
    takes two per sample and an offline replay that takes thousands see the same numbers.
    """

    def __init__(self, seed: np.random.SeedSequence) -> None:
        self._rng = np.random.Generator(np.random.PCG64(seed))
        self._block: list[float] = []
        self._next = 0

    def draw(self) -> float:
        """The next standard normal."""
        if self._next == len(self._block):
            self._block = self._rng.standard_normal(_BLOCK).tolist()
            self._next = 0
        value = self._block[self._next]
        self._next += 1
        return value


def transition(osc: Oscillator, temperature_k: float, step_ns: int) -> tuple[Matrix2, Matrix2]:
    """``Phi`` and a lower Cholesky factor ``L`` of ``Q`` over ``step_ns``, row-major.

    ``Q = P - Phi P Phi^T``; its tiny negative rounding (b = 0 keeps P exactly) is clipped.
    """
    phi = discretize(osc, step_ns).state_matrix
    if osc.damping_n_s_per_m == 0.0:
        return (float(phi[0, 0]), float(phi[0, 1]), float(phi[1, 0]), float(phi[1, 1])), (
            0.0,
            0.0,
            0.0,
            0.0,
        )
    kt = BOLTZMANN_J_PER_K * temperature_k
    p = np.diag([kt / osc.stiffness_n_per_m, kt / osc.mass_kg])
    q = p - phi @ p @ phi.T
    l11 = math.sqrt(max(float(q[0, 0]), 0.0))
    l21 = float(q[1, 0]) / l11 if l11 > 0.0 else 0.0
    l22 = math.sqrt(max(float(q[1, 1]) - l21 * l21, 0.0))
    return (float(phi[0, 0]), float(phi[0, 1]), float(phi[1, 0]), float(phi[1, 1])), (
        l11,
        0.0,
        l21,
        l22,
    )


class ThermalNoise:
    """The Brownian state of one axis, advanced exactly from stamp to stamp.

    Parameters
    ----------
    osc
        The axis's (k, m, b) as the dynamics see them.
    temperature_k
        Temperature T [K].
    seed
        The axis's own seed sequence; the first draw is the equilibrium state at the first
        stamp asked.
    """

    def __init__(self, osc: Oscillator, temperature_k: float, seed: np.random.SeedSequence):
        self._normals = Normals(seed)
        self._last_ns: int | None = None
        self._x = self._v = 0.0
        self.retune(osc, temperature_k)

    def retune(self, osc: Oscillator, temperature_k: float) -> None:
        """Continue from the current state with another oscillator or temperature."""
        self.osc = osc
        self.temperature_k = temperature_k
        self._steps: dict[int, tuple[Matrix2, Matrix2]] = {}

    @property
    def displacement_variance_m2(self) -> float:
        """``kB T / k`` [m^2]: the stationary variance of the noise displacement."""
        return BOLTZMANN_J_PER_K * self.temperature_k / self.osc.stiffness_n_per_m

    def at(self, stamp_ns: int) -> float:
        """The noise displacement at ``stamp_ns`` [m] (stamps must not go back)."""
        if self._last_ns is None:
            kt = BOLTZMANN_J_PER_K * self.temperature_k
            self._x = math.sqrt(kt / self.osc.stiffness_n_per_m) * self._normals.draw()
            self._v = math.sqrt(kt / self.osc.mass_kg) * self._normals.draw()
            self._last_ns = stamp_ns
            return self._x
        step = stamp_ns - self._last_ns
        if step <= 0:
            return self._x
        known = self._steps.get(step)
        if known is None:
            if len(self._steps) > 64:
                self._steps.clear()
            known = self._steps[step] = transition(self.osc, self.temperature_k, step)
        (a, b, c, d), (l11, _, l21, l22) = known
        e1, e2 = self._normals.draw(), self._normals.draw()
        x, v = self._x, self._v
        self._x = a * x + b * v + l11 * e1
        self._v = c * x + d * v + l21 * e1 + l22 * e2
        self._last_ns = stamp_ns
        return self._x


def white_sigma(density_per_rthz: float, rate_hz: float) -> float:
    """RMS of white noise of one-sided density ``rho`` sampled at ``f_s``: ``rho sqrt(f_s/2)``."""
    return density_per_rthz * math.sqrt(rate_hz / 2.0)
