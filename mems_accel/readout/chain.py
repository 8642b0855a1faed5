"""From the proof mass to the published values: Brownian noise, capacitance, electronics, ADC.

Per axis and output stamp:

1. ``x = x_mech + x_brownian`` (:mod:`mems_accel.readout.noise`), kept within the stops; on a
   stop the mass is pinned and the noise does not move it;
2. ``C = eps0 A / (d0 - x)`` (plate 1) and, with two electrodes (``sense_topology:
   differential``), ``C2 = eps0 A / (d0 + x)`` (plate 2, :func:`opposite_capacitance_f`);
3. the front end (:mod:`mems_accel.readout.filters`): ``y = x`` at the sampling instant (the
   paper's order-zero divider), or ``x`` through a low-pass filter or averaged over the period; the
   mechanical part comes exactly from the trajectory walker, the noise part from the joint
   noise process;
4. the Imu reading ``w_n^2 (y - x_op) + bias + b_on + c_T (T - T_ref) + b(t) + n``: the
   constant, turn-on (drawn once) and temperature biases, the drifting bias ``b(t)``
   (flicker or Gauss-Markov plus random walk, :class:`~mems_accel.readout.noise.BiasDrift`)
   and ``n`` white of density ``rho`` over the output Nyquist band
   (``sigma = rho sqrt(f_s / 2)``);
5. the ADC: clipped to ``+-full_scale`` and, with ``bits``, rounded to the step
   ``2 full_scale / 2^bits`` (codes ``-2^(bits-1)`` to ``2^(bits-1) - 1``).

The scale factor, misalignment and cross-axis terms act on the specific force before the
proof masses (:meth:`ReadoutSettings.matrix_at`, applied to the commands by the sensor).
Everything is off in the paper's configuration, where this is just ``C(x)`` and ``(k/m) x``.
The live node (:meth:`Readout.sample`) and the offline paths (:meth:`Readout.block`) share one
code path per term (a sample is a block of one stamp) and the same seeded streams, so they
publish the same numbers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..config.params import SensorParams
from ..constants import AXES
from ..device.model import AxisModel
from ..motion.dynamics import FloatArray
from ..motion.inputs import IntArray
from .filters import FrontEnd
from .noise import BiasDrift, Normals, ThermalNoise, flicker_components, white_sigma

Triple = tuple[float, float, float]
#: The 3 x 3 identity, row-major.
IDENTITY: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


def rotation(angles_rad: tuple[float, ...]) -> FloatArray:
    """``R = exp([theta]x)``, the rotation by the vector ``theta`` (Rodrigues' formula)."""
    theta = np.asarray(angles_rad, dtype=np.float64)
    angle = float(np.linalg.norm(theta))
    skew = np.array(
        [[0.0, -theta[2], theta[1]], [theta[2], 0.0, -theta[0]], [-theta[1], theta[0], 0.0]]
    )
    if angle == 0.0:
        return np.eye(3)
    return np.asarray(
        np.eye(3)
        + math.sin(angle) / angle * skew
        + (1.0 - math.cos(angle)) / angle**2 * (skew @ skew),
        dtype=np.float64,
    )


def apply_matrix(matrix: tuple[float, ...], values: FloatArray) -> FloatArray:
    """``values M^T`` (rows: stamps, columns: axes), written out term by term.

    The one code path for the live commands (one row) and the offline ones, so both round
    the same way (a BLAS product may not).
    """
    v = np.asarray(values, dtype=np.float64)
    m = matrix
    return np.column_stack(
        [m[3 * r] * v[:, 0] + m[3 * r + 1] * v[:, 1] + m[3 * r + 2] * v[:, 2] for r in range(3)]
    )


def alignment_matrix(params: SensorParams) -> tuple[float, ...]:
    """``C R^T``, row-major: cross-axis sensitivity and misalignment, without the scale.

    ``C``: ``cross_axis_sensitivity``; ``R``: the rotation of the die by ``misalignment_rad``
    (a vector fixed in the Imu frame has the die coordinates ``R^T f``).
    """
    cross = np.asarray(params.cross_axis_sensitivity, dtype=np.float64).reshape(3, 3)
    matrix = cross @ rotation(params.misalignment_rad).T
    return IDENTITY if np.array_equal(matrix, np.eye(3)) else tuple(matrix.ravel().tolist())


def input_matrix(params: SensorParams) -> tuple[float, ...]:
    """``M`` at the parameters' temperature (:meth:`ReadoutSettings.matrix_at`)."""
    return ReadoutSettings.of(params).matrix_at(params.temperature_k)


@dataclass(frozen=True, kw_only=True)
class ReadoutSettings:
    """The noise and electronics parameters (see :mod:`mems_accel.config.params`)."""

    brownian: bool = False
    noise_mps2_per_rthz: float = 0.0
    bias_mps2: float = 0.0
    turn_on_bias_sigma_mps2: float = 0.0
    drift: tuple[tuple[float, float], ...] = ()
    random_walk_mps3_per_rthz: float = 0.0
    scale_factor_ppm: float = 0.0
    alignment: tuple[float, ...] = IDENTITY
    reference_temperature_k: float = 300.0
    bias_mps2_per_k: float = 0.0
    scale_ppm_per_k: float = 0.0
    adc_bits: int = 0
    full_scale_mps2: float = 0.0
    seed: int = 0
    front: FrontEnd = field(default_factory=FrontEnd)

    @classmethod
    def of(cls, params: SensorParams) -> ReadoutSettings:
        """The settings of a parameter set."""
        level, tau = params.bias_instability_mps2, params.bias_correlation_time_s
        if not level:
            drift: tuple[tuple[float, float], ...] = ()
        elif params.bias_model == 'gauss_markov':
            drift = ((tau, level**2),)
        else:
            drift = flicker_components(level, tau, params.bias_flicker_decades)
        return cls(
            brownian=params.brownian_noise,
            noise_mps2_per_rthz=params.readout_noise_mps2_per_rthz,
            bias_mps2=params.readout_bias_mps2,
            turn_on_bias_sigma_mps2=params.turn_on_bias_sigma_mps2,
            drift=drift,
            random_walk_mps3_per_rthz=params.random_walk_mps3_per_rthz,
            scale_factor_ppm=params.scale_factor_ppm,
            alignment=alignment_matrix(params),
            reference_temperature_k=params.reference_temperature_k,
            bias_mps2_per_k=params.bias_temperature_coefficient_mps2_per_k,
            scale_ppm_per_k=params.scale_temperature_coefficient_ppm_per_k,
            adc_bits=params.adc_bits,
            full_scale_mps2=params.adc_full_scale_mps2,
            seed=params.noise_seed,
            front=FrontEnd(params.readout_filter, params.readout_cutoff_hz),
        )

    def matrix_at(self, temperature_k: float) -> tuple[float, ...]:
        """``M = (1 + 1e-6 (s + c_s (T - T_ref))) C R^T``, row-major: what the masses see of
        the specific force ``f`` at temperature ``T`` [K] (the identity when all are off)."""
        ppm = self.scale_factor_ppm + self.scale_ppm_per_k * (
            temperature_k - self.reference_temperature_k
        )
        if ppm == 0.0:
            return self.alignment
        return tuple((1.0 + 1e-6 * ppm) * value for value in self.alignment)

    def bias_at(self, temperature_k: float) -> float:
        """``readout_bias + c_T (T - T_ref)`` [m/s^2]: the constant bias at ``T`` [K]."""
        return self.bias_mps2 + self.bias_mps2_per_k * (
            temperature_k - self.reference_temperature_k
        )

    @property
    def step_mps2(self) -> float:
        """The ADC step (LSB) [m/s^2], 0 when not quantising."""
        return 2.0 * self.full_scale_mps2 / 2**self.adc_bits if self.adc_bits else 0.0


@dataclass(frozen=True)
class Readings:
    """Published values per stamp and axis (columns x, y, z).

    ``capacitance_f`` is plate 1's, ``eps0 A / (d0 - x)``; ``opposite_capacitance_f`` plate
    2's, ``eps0 A / (d0 + x)``, of a differential device (None single-sided: no second plate).
    """

    displacement_m: FloatArray
    capacitance_f: FloatArray
    acceleration_mps2: FloatArray
    opposite_capacitance_f: FloatArray | None = None
    #: The velocity increment over (previous stamp, this stamp] [m/s] (the engines fill it
    #: in: :mod:`mems_accel.sensor.increments`).
    delta_velocity_m_per_s: FloatArray | None = None
    #: Force feedback: the net feedback pulses over the same interval, in code steps.
    pulse_count: FloatArray | None = None


def opposite_capacitance_f(
    models: Sequence[AxisModel], displacement_m: FloatArray
) -> FloatArray | None:
    """Plate 2 of each axis, ``C2 = eps0 A / (d0 + x)`` [F] (rows: stamps, columns: axes).

    :meth:`~mems_accel.device.model.AxisModel.opposite_capacitance_f` per column, the one
    computation of the block paths (:meth:`Readout.block`, the force-feedback loop's
    readings); :meth:`Readout.opposite_sample` is its live twin. None when the axes are
    single-sided (every axis has the parameters' one ``sense_topology``).
    """
    if not all(model.differential for model in models):
        return None
    x = np.asarray(displacement_m, dtype=np.float64)
    c = np.empty_like(x)
    for i, model in enumerate(models):
        c[:, i] = model.opposite_capacitance_f(x[:, i])
    return c


class Readout:
    """The per-sample chain of the three axes, with its noise state.

    Parameters
    ----------
    axes
        The axis models.
    settings
        Noise and electronics; all off by default.
    rate_hz
        The output rate: the band of the electronic white noise.
    """

    def __init__(
        self,
        axes: dict[str, AxisModel],
        settings: ReadoutSettings | None = None,
        *,
        rate_hz: float,
    ) -> None:
        self.settings = settings = settings or ReadoutSettings()
        self.clipped = 0
        # the terms of the last readings (:attr:`last_terms_mps2`), or of the last sample
        self._terms: FloatArray | None = np.zeros((0, len(AXES)))
        #: The same terms of the last :meth:`sample` as plain floats, per axis [m/s^2].
        self.last_sample_terms_mps2: list[float] = []
        # Brownian per axis, white per axis, then (appended, so the others keep their
        # numbers) the turn-on bias and the drifting bias per axis.
        seeds = np.random.SeedSequence(settings.seed).spawn(3 * len(AXES) + 1)
        self._brownian = (
            [
                ThermalNoise(
                    axes[axis].oscillator, axes[axis].temperature_k, seeds[i], settings.front
                )
                for i, axis in enumerate(AXES)
            ]
            if settings.brownian
            else None
        )
        self._white = (
            [Normals(seeds[len(AXES) + i]) for i in range(len(AXES))]
            if settings.noise_mps2_per_rthz
            else None
        )
        turn_on = Normals(seeds[2 * len(AXES)]).take(len(AXES))
        #: The turn-on bias per axis, drawn once [m/s^2].
        self.turn_on_bias_mps2 = settings.turn_on_bias_sigma_mps2 * turn_on
        self._drift = (
            BiasDrift(
                settings.drift,
                settings.random_walk_mps3_per_rthz,
                seeds[2 * len(AXES) + 1 :],
            )
            if settings.drift or settings.random_walk_mps3_per_rthz
            else None
        )
        self.retune(axes, rate_hz=rate_hz)

    def retune(self, axes: dict[str, AxisModel], *, rate_hz: float) -> None:
        """New axis models or output rate; the noise continues from its state."""
        self.axes = dict(axes)
        self.rate_hz = rate_hz
        self._models = [self.axes[axis] for axis in AXES]
        self._differential = all(model.differential for model in self._models)
        self._sigma = white_sigma(self.settings.noise_mps2_per_rthz, rate_hz)
        #: The die's temperature [K] (the axis models carry it), and what follows it: the
        #: input matrix and the constant bias.
        self.temperature_k = self._models[0].temperature_k
        self.input_matrix = self.settings.matrix_at(self.temperature_k)
        bias = self.settings.bias_at(self.temperature_k)
        self._offset = bias + self.turn_on_bias_mps2[None, :]
        self._offset_row: list[float] = self._offset[0].tolist()
        if self._brownian is not None:
            for noise, model in zip(self._brownian, self._models, strict=True):
                noise.retune(model.oscillator, model.temperature_k)

    @property
    def last_terms_mps2(self) -> FloatArray:
        """The output-referred terms (biases, drift, white noise) of the last readings, before
        the ADC [m/s^2] (rows: stamps, columns: axes): the velocity increments add them. After
        a :meth:`sample`, its row (made when asked)."""
        if self._terms is None:
            self._terms = np.array([self.last_sample_terms_mps2], dtype=np.float64)
        return self._terms

    @last_terms_mps2.setter
    def last_terms_mps2(self, terms: FloatArray) -> None:
        self._terms = terms

    @property
    def covariance(self) -> tuple[float, ...]:
        """The Imu ``linear_acceleration_covariance`` of the active noise [(m/s^2)^2].

        Diagonal: ``w_n^4`` times the Brownian variance at the front end's output (``kB T / k``
        without a filter), ``sigma^2`` (electronics), ``q^2 / 12`` (quantisation), the turn-on
        bias's ``sigma_on^2`` and the stationary variance of the drifting bias (flicker or
        Gauss-Markov; the random walk is not stationary and is left out) per axis.
        All zero (REP 145: unknown) when no noise is modelled.
        """
        values = [0.0] * 9
        step = self.settings.step_mps2
        biases = self.settings.turn_on_bias_sigma_mps2**2
        biases += sum(variance for _, variance in self.settings.drift)
        for i, model in enumerate(self._models):
            variance = self._sigma**2 + step**2 / 12.0 + biases
            if self._brownian is not None:
                gain = 1.0 / model.sensitivity_m_per_mps2
                variance += gain**2 * self._brownian[i].output_variance_m2(self.rate_hz)
            values[4 * i] = variance
        return tuple(values)

    @property
    def white_density(self) -> Triple:
        """Per axis, the white level ``N`` of the reading as sampled [m/s^2/sqrt(Hz)].

        The two-sided density at 0 Hz of the output samples, which the Allan deviation
        follows as ``N / sqrt(tau)`` past the noise's correlation time (Kalibr's
        ``accelerometer_noise_density``): ``N^2 = w_n^4 N_B^2 + rho^2 / 2 + (q^2 / 12) / f_s``,
        the Brownian part through the front end and the sampling
        (:meth:`~mems_accel.readout.noise.ThermalNoise.output_density_m_per_rthz`: with no
        anti-alias filter the whole thermal band folds in), the electronics' one-sided
        ``rho`` and the ADC's step ``q`` (white while the noise spans several steps). For
        samples that are uncorrelated ``N^2 f_s`` is the :attr:`covariance` without the
        biases.
        """
        values = []
        step = self.settings.step_mps2
        for i, model in enumerate(self._models):
            power = self.settings.noise_mps2_per_rthz**2 / 2.0 + step**2 / 12.0 / self.rate_hz
            if self._brownian is not None:
                gain = 1.0 / model.sensitivity_m_per_mps2
                power += (gain * self._brownian[i].output_density_m_per_rthz(self.rate_hz)) ** 2
            values.append(math.sqrt(power))
        return values[0], values[1], values[2]

    def sample(
        self, stamp_ns: int, displacement_m: Triple, front_m: Triple | None = None
    ) -> tuple[Triple, Triple, Triple]:
        """Displacement [m], capacitance [F] and reading [m/s^2] at one stamp (live path).

        ``front_m``: the front end's output of the noise-free motion (None: no filter). The
        terms are :meth:`block`'s own functions, on plain floats where numpy on one element
        would cost more than the arithmetic (the node's hot path).
        """
        models = self._models
        x: Sequence[float]
        y: Sequence[float]
        if self._brownian is None:
            x = displacement_m
            y = displacement_m if front_m is None else front_m
        else:
            noisy = [
                self._with_noise(i, stamp_ns, value, value if front_m is None else front_m[i])
                for i, value in enumerate(displacement_m)
            ]
            x = [pair[0] for pair in noisy]
            y = [pair[1] for pair in noisy]
        m0, m1, m2 = models
        c = (m0.capacitance_f(x[0]), m1.capacitance_f(x[1]), m2.capacitance_f(x[2]))
        raw = [m0.reading_mps2(y[0]), m1.reading_mps2(y[1]), m2.reading_mps2(y[2])]
        a0, a1, a2 = self._electronics_row(stamp_ns, raw)
        return (x[0], x[1], x[2]), c, (a0, a1, a2)

    def _electronics_row(self, stamp_ns: int, raw: list[float]) -> list[float]:
        """:meth:`_electronics` of one stamp on plain floats: the same operations, element by
        element, in the same order (so the same bits); numpy only for the drift and the
        quantiser. Sets :attr:`last_sample_terms_mps2` and :attr:`last_terms_mps2`."""
        o0, o1, o2 = self._offset_row
        value = [raw[0] + o0, raw[1] + o1, raw[2] + o2]
        if self._drift is not None:
            drift = self._drift.advance(np.array([stamp_ns], dtype=np.int64))[0].tolist()
            value = [v + d for v, d in zip(value, drift, strict=True)]
        if self._white is not None:
            sigma = self._sigma
            draws = [normals.draw() for normals in self._white]
            value = [v + sigma * n for v, n in zip(value, draws, strict=True)]
        terms = [v - r for v, r in zip(value, raw, strict=True)]
        self.last_sample_terms_mps2 = terms
        self._terms = None
        full = self.settings.full_scale_mps2
        if not full:
            return value
        if self.settings.step_mps2:
            quantised: list[float] = self._adc(np.array([value], dtype=np.float64))[0].tolist()
            return quantised
        clipped = 0
        out = []
        for v in value:
            if abs(v) > full:
                clipped += 1
            out.append(min(max(v, -full), full))
        self.clipped += clipped
        return out

    def opposite_sample(self, displacement_m: Triple) -> Triple | None:
        """Plate 2's capacitance [F] at the displacement :meth:`sample` returned (live path).

        :func:`opposite_capacitance_f` on plain floats (the same operations, so the same
        bits); None for single-sided axes.
        """
        if not self._differential:
            return None
        c0, c1, c2 = (
            model.opposite_capacitance_f(value)
            for model, value in zip(self._models, displacement_m, strict=True)
        )
        return c0, c1, c2

    def block(
        self,
        stamps_ns: IntArray,
        displacement_m: FloatArray,
        front_m: FloatArray | None = None,
    ) -> Readings:
        """:meth:`sample` over many stamps (in time order) at once (offline paths)."""
        x = np.array(displacement_m, dtype=np.float64)
        y = x.copy() if front_m is None else np.array(front_m, dtype=np.float64)
        if self._brownian is not None:
            stamps = stamps_ns.tolist()
            for i in range(len(AXES)):
                rows = zip(stamps, x[:, i].tolist(), y[:, i].tolist(), strict=True)
                pairs = [self._with_noise(i, t, value, out) for t, value, out in rows]
                x[:, i] = [pair[0] for pair in pairs]
                y[:, i] = [pair[1] for pair in pairs]
        c = np.empty_like(x)
        a = np.empty_like(x)
        for i, model in enumerate(self._models):
            c[:, i] = model.capacitance_f(x[:, i])
            a[:, i] = model.reading_mps2(y[:, i])
        reading = self._electronics(np.asarray(stamps_ns, dtype=np.int64), a)
        return Readings(x, c, reading, opposite_capacitance_f(self._models, x))

    def output_terms(self, stamps_ns: IntArray, reading_mps2: FloatArray) -> FloatArray:
        """The output-referred terms alone on readings made elsewhere (rows: stamps, columns:
        axes, in time order): the biases, the drift and (when set) white noise and the ADC.

        The force-feedback loop's decimated readings go through here, live and offline; its
        own converter replaces the rest of the chain.
        """
        return self._electronics(np.asarray(stamps_ns, dtype=np.int64), reading_mps2)

    def _electronics(self, stamps_ns: IntArray, reading_mps2: FloatArray) -> FloatArray:
        """Biases, white noise and the ADC of calibrated readings (rows: stamps, columns: axes).

        The one code path of these terms for :meth:`sample` (one row) and :meth:`block`.
        """
        value = reading_mps2 + self._offset
        if self._drift is not None:
            value = value + self._drift.advance(stamps_ns)
        value = self._white_noise(value)
        self.last_terms_mps2 = np.asarray(value - reading_mps2, dtype=np.float64)
        return self._adc(value)

    def _white_noise(self, value: FloatArray) -> FloatArray:
        """``value + sigma n``: each axis's own seeded stream, one draw a stamp, in time order."""
        if self._white is None:
            return value
        draws = np.column_stack([normals.take(len(value)) for normals in self._white])
        return np.asarray(value + self._sigma * draws, dtype=np.float64)

    def _adc(self, value: FloatArray) -> FloatArray:
        """Clipping to ``+-full_scale`` and quantisation to the step; clipped samples counted.

        A quantised sample counts as clipped when it is on an end code and more than half a
        step from its value.
        """
        full = self.settings.full_scale_mps2
        if not full:
            return value
        step = self.settings.step_mps2
        if not step:
            self.clipped += int(np.count_nonzero(np.abs(value) > full))
            return np.minimum(np.maximum(value, -full), full)
        half = 1 << (self.settings.adc_bits - 1)
        code = np.minimum(np.maximum(np.rint(value / step), -half), half - 1)
        quantised = code * step
        edge = (code == -half) | (code == half - 1)
        self.clipped += int(np.count_nonzero(edge & (np.abs(value - quantised) > 0.5 * step)))
        return np.asarray(quantised, dtype=np.float64)

    def _with_noise(
        self, axis: int, stamp_ns: int, mechanical_m: float, front_m: float
    ) -> tuple[float, float]:
        """Displacement and front-end output with the Brownian part added."""
        if self._brownian is None:
            return mechanical_m, front_m
        noise, front_noise = self._brownian[axis].at(stamp_ns)
        travel = self._models[axis].stop_m
        if abs(mechanical_m) >= travel:  # pinned on a stop at this instant
            return mechanical_m, front_m
        return min(max(mechanical_m + noise, -travel), travel), front_m + front_noise
