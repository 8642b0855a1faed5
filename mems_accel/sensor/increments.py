"""The velocity increments (delta-V) of an open-loop run, offline and live alike.

One :class:`OpenLoopIncrements` follows a run sample after sample and gives, per axis, the
increment over ``(previous stamp, this stamp]`` (the first from the run's start) [m/s]:

- the motion: the exact integral of the calibrated reading ``w_n^2 (x - x_op)``
  (:func:`mems_accel.motion.increments.free_increment_m_per_s`); the scale factor, misalignment
  and cross-axis terms are in it, since they act on the input force. In an interval in which
  the mass meets a stop, or starts or ends on one, the reading at the stamp times the
  interval instead (the impact is instantaneous in the model: no closed form spans it);
- the terms sampled at the stamp and held over the interval (they have no path between
  samples in the model): the Brownian displacement ``w_n^2 x_B``, the constant, turn-on and
  temperature biases, the drifting bias, and the white noise ``n`` (so the increments' white
  level is ``sigma / sqrt(f_s) = rho / sqrt(2)``, the reading's as sampled);
- not the front-end filter, the ADC's clip or its quantization (they shape the reading, the
  increment is the accumulator's).

The offline run (:class:`~mems_accel.sensor.engines.OpenLoopRun`) gives it blocks of
stamps, the live engine (:class:`~mems_accel.sensor.live_engines.OpenLoopLive`) blocks of
one: the same operations on the same values.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..device.model import AxisModel
from ..motion.dynamics import NS_PER_S, FloatArray
from ..motion.increments import free_increment_m_per_s, impulse_n_s, impulse_on_lists
from ..motion.inputs import InputSegments, IntArray
from ..motion.trajectory import AxisState, SegmentLists


class OpenLoopIncrements:
    """The increments of the three axes from ``start_ns``, where they are in ``states``."""

    def __init__(
        self, models: Sequence[AxisModel], *, start_ns: int, states: Sequence[AxisState]
    ) -> None:
        self._tune(models)
        self._t_ns = start_ns
        #: Per axis, the motion at the previous stamp: displacement [m], velocity [m/s], stop
        #: (plain floats: :meth:`sample` reads them one by one).
        self._x = [float(s.x_m) for s in states]
        self._v = [float(s.v_m_per_s) for s in states]
        self._stop = [float(s.stop) for s in states]

    def block(
        self,
        stamps_ns: IntArray,
        *,
        x_m: FloatArray,
        v_m_per_s: FloatArray,
        stop: FloatArray,
        touched: FloatArray,
        segments: Sequence[InputSegments],
        held_mps2: FloatArray,
    ) -> FloatArray:
        """The increments [m/s] at ``stamps_ns`` (in time order, after the previous block's).

        ``x_m``, ``v_m_per_s``, ``stop``: the noise-free motion at the stamps (rows: stamps,
        columns: axes); ``touched``: nonzero where the mass met a stop since the previous
        stamp; ``segments``: each axis's input force, bias included [N]; ``held_mps2``: the
        terms held over the interval (see the module).
        """
        stamps = np.asarray(stamps_ns, dtype=np.int64)
        out = np.zeros((stamps.size, len(self.models)))
        if not stamps.size:
            return out
        begins = np.concatenate([np.array([self._t_ns], dtype=np.int64), stamps[:-1]])
        dt_s = (stamps - begins) / NS_PER_S
        x0 = np.vstack([np.array([self._x], dtype=np.float64), x_m[:-1]])
        v0 = np.vstack([np.array([self._v], dtype=np.float64), v_m_per_s[:-1]])
        stop0 = np.vstack([np.array([self._stop], dtype=np.float64), stop[:-1]])
        for i, model in enumerate(self.models):
            free = free_increment_m_per_s(
                model.oscillator,
                impulse_n_s=impulse_n_s(segments[i], begins, stamps),
                dx_m=x_m[:, i] - x0[:, i],
                dv_m_per_s=v_m_per_s[:, i] - v0[:, i],
                offset_m=model.operating_point.displacement_m,
                dt_s=dt_s,
            )
            held = np.asarray(model.reading_mps2(x_m[:, i]), dtype=np.float64) * dt_s
            contact = (touched[:, i] != 0) | (stop[:, i] != 0) | (stop0[:, i] != 0)
            out[:, i] = np.where(contact, held, free) + held_mps2[:, i] * dt_s
        self._t_ns = int(stamps[-1])
        self._x = np.asarray(x_m[-1], dtype=np.float64).tolist()
        self._v = np.asarray(v_m_per_s[-1], dtype=np.float64).tolist()
        self._stop = np.asarray(stop[-1], dtype=np.float64).tolist()
        return out

    def sample(
        self,
        t_ns: int,
        *,
        x_m: Sequence[float],
        v_m_per_s: Sequence[float],
        stop: Sequence[int],
        touched: Sequence[int],
        segments: Sequence[SegmentLists],
        held_mps2: Sequence[float],
    ) -> tuple[float, float, float]:
        """:meth:`block` of one stamp on plain floats: the same operations in the same order
        (so the same bits), without numpy's cost on one element (the live node's hot path).

        ``segments``: each axis's input as lists (start [int ns], force [N], slope [N/s]), as
        a walker keeps them (:attr:`~mems_accel.motion.trajectory.AxisTrajectory.segment_lists`).
        """
        begin = self._t_ns
        dt_s = (t_ns - begin) / NS_PER_S
        out = []
        for i, (model, mass, two_sigma, w2_offset) in enumerate(self._free):
            if touched[i] or stop[i] or self._stop[i]:
                motion = model.reading_mps2(x_m[i]) * dt_s
            else:
                # block()'s free_increment_m_per_s, its products of constants kept (the same
                # bits: ``2 sigma dx`` is ``(2 sigma) dx``, ``w2 x_op dt`` is ``(w2 x_op) dt``)
                motion = (
                    impulse_on_lists(*segments[i], begin, t_ns) / mass
                    - two_sigma * (x_m[i] - self._x[i])
                    - (v_m_per_s[i] - self._v[i])
                    - w2_offset * dt_s
                )
            out.append(motion + held_mps2[i] * dt_s)
        self._t_ns = t_ns
        self._x = list(map(float, x_m))
        self._v = list(map(float, v_m_per_s))
        self._stop = list(map(float, stop))
        return out[0], out[1], out[2]

    def retune(self, models: Sequence[AxisModel]) -> None:
        """New axis models from the last stamp on (a temperature change)."""
        self._tune(models)

    def _tune(self, models: Sequence[AxisModel]) -> None:
        """The models, and what :meth:`sample` reads of them at every stamp."""
        self.models = list(models)
        #: Per axis ``1 / sensitivity`` (``w_n^2``): the gain of the held Brownian term.
        self.gains = [1.0 / model.sensitivity_m_per_mps2 for model in self.models]
        self._free = []
        for model in self.models:
            osc = model.oscillator
            w2 = osc.stiffness_n_per_m / osc.mass_kg
            offset = model.operating_point.displacement_m
            self._free.append((model, osc.mass_kg, 2.0 * osc.decay_rate_per_s, w2 * offset))
