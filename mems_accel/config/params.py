"""Parameter names, units, defaults and ranges: the one table behind YAML, ``--set`` and ROS.

Parameters are flat names with units in them (``beam_length_m``). A per-axis override is
the axis name, a dot and the parameter (``z.rest_gap_m``); in the node's YAML it is a nested
mapping under the axis, which ROS flattens to the same dotted name. A device-wide name
(``damping_n_s_per_m``) sets every axis that has no override of its own.

The node declares exactly these parameters (with these ranges as descriptors), ``design``
and ``replay`` read the same YAML, and bags carry the same flat mapping in their custom data.
"""

from __future__ import annotations

import difflib
import math
import re
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Final, Literal

import yaml

from ..constants import AXES
from ..errors import MemsAccelError, MemsAccelWarning, ParameterError
from .yaml_files import GuardedLoader, load_yaml

#: Three doubles (a ROS double array), e.g. ``mount_rpy_rad``.
Triple = tuple[float, float, float]
Value = float | int | str | bool | tuple[float, ...]
#: How the input is held between two commands.
InputHold = Literal['zoh', 'foh']
#: Where the damping comes from.
DampingModel = Literal['direct', 'squeeze_film']
#: The readout front end (see mems_accel.readout.filters).
ReadoutFilter = Literal['none', 'lowpass1', 'lowpass2', 'integrate_dump']
#: Beam end conditions and how beams combine into a spring (:mod:`mems_accel.device.geometry`).
BeamBoundary = Literal['cantilever', 'guided']
SpringTopology = Literal['series_of_pairs', 'parallel']
#: Sense electrodes and readout (:mod:`mems_accel.device.differential`,
#: :mod:`mems_accel.readout.sigma_delta`).
SenseTopology = Literal['single', 'differential']
ReadoutMode = Literal['open_loop', 'force_feedback']

#: How the node picks the instants it samples (``output_mode``).
OutputMode = Literal['grid', 'on_input']
OUTPUT_MODES: Final = ('grid', 'on_input')
#: The drifting bias of the Imu reading (see mems_accel.readout.noise.BiasDrift).
BiasModel = Literal['flicker', 'gauss_markov']

#: The node name: the key of the YAML parameter file.
NODE_NAME: Final = 'mems_accel'
#: The node's executable (``ros2 run mems_accel sensor_node``), which is not its name.
EXECUTABLE: Final = 'sensor_node'


def _bound(value: float) -> str:
    """A range's bound as short as ``%g`` writes it, or every digit when that would round it
    (2 pi is 6.283185307179586, not 6.28319, which is outside the range)."""
    short = f'{value:g}'
    return short if float(short) == value else repr(value)


@dataclass(frozen=True, kw_only=True)
class ParamSpec:
    """One parameter: its name, default, unit, meaning and allowed values.

    ``minimum``/``maximum`` are inclusive. ``unset`` is the value that, for a per-axis
    override, means "inherit the device-wide value or the geometry" (ROS parameters cannot be
    None). ``runtime`` marks parameters the live node accepts while running.
    """

    name: str
    default: Value
    unit: str
    description: str
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] = ()
    unset: float | None = None
    unset_meaning: str = 'inherit'
    runtime: bool = False

    @property
    def kind(self) -> type:
        """The Python type of the value: float, int, str, bool or tuple (of doubles)."""
        return type(self.default)

    @property
    def length(self) -> int:
        """The number of doubles of an array parameter (0 for a scalar)."""
        return len(self.default) if isinstance(self.default, tuple) else 0

    def describe_range(self) -> str:
        """The allowed values as a short text for READMEs and errors."""
        if self.kind is bool:
            return 'true, false'
        if self.choices:
            return ', '.join(self.choices)
        if self.kind is str:
            return 'any text'
        if self.kind is tuple:
            assert self.minimum is not None and self.maximum is not None
            return (
                f'{self.length} doubles, each in [{_bound(self.minimum)}, {_bound(self.maximum)}]'
            )
        assert self.minimum is not None and self.maximum is not None
        if self.kind is int:
            text = f'[{int(self.minimum)}, {int(self.maximum)}]'
        else:
            text = f'[{_bound(self.minimum)}, {_bound(self.maximum)}]'
        if self.unset is not None:
            text += f', {self.unset:g} = {self.unset_meaning}'
        return text

    def check(self, value: object) -> Value:
        """Return ``value`` converted to this parameter's type, or raise ParameterError."""
        if self.kind is bool:
            if isinstance(value, str) and value.lower() in ('true', 'false'):
                return value.lower() == 'true'
            if not isinstance(value, bool):
                raise ParameterError(self.name, f'expected true or false, got {value!r}')
            return value
        if self.kind is str:
            if not isinstance(value, str):
                raise ParameterError(self.name, f'expected text, got {value!r}')
            if self.choices and value not in self.choices:
                raise ParameterError(
                    self.name, f'{value!r} is not one of {", ".join(self.choices)}'
                )
            return value
        if self.kind is tuple:
            return self._check_array(value)
        if isinstance(value, str):
            value = _parse_number(self.name, value)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(self.name, f'expected a number, got {value!r}')
        if self.kind is int:
            if isinstance(value, float) and not value.is_integer():
                raise ParameterError(self.name, f'expected a whole number, got {value!r}')
            number: float | int = int(value)
        else:
            number = float(value)
            if not math.isfinite(number):
                raise ParameterError(self.name, f'must be finite, got {value!r}')
        if self.unset is not None and number == self.unset:
            return number
        assert self.minimum is not None and self.maximum is not None
        if not self.minimum <= number <= self.maximum:
            unit = f' {self.unit}' if self.unit else ''
            raise ParameterError(self.name, f'{number:g}{unit} is outside {self.describe_range()}')
        return number

    def _check_array(self, value: object) -> tuple[float, ...]:
        """An array parameter: a sequence (or ``[a, b, c]`` / ``a,b,c`` text) of numbers."""
        if isinstance(value, str):
            body = value.strip().removeprefix('[').removesuffix(']')
            items: list[object] = [_parse_number(self.name, part) for part in body.split(',')]
        elif isinstance(value, (str, bytes, Mapping)) or not isinstance(value, Iterable):
            raise ParameterError(self.name, f'expected {self.length} numbers, got {value!r}')
        else:
            items = list(value)
        if len(items) != self.length:
            raise ParameterError(self.name, f'expected {self.length} numbers, got {len(items)}')
        assert self.minimum is not None and self.maximum is not None
        numbers = []
        for item in items:
            if isinstance(item, bool) or not isinstance(item, (int, float)):
                raise ParameterError(self.name, f'expected numbers, got {item!r}')
            number = float(item)
            if not math.isfinite(number) or not self.minimum <= number <= self.maximum:
                raise ParameterError(self.name, f'{item!r} is outside {self.describe_range()}')
            numbers.append(number)
        return tuple(numbers)


def _parse_number(name: str, text: str) -> float | int:
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        raise ParameterError(name, f'expected a number, got {text!r}') from None


_DEVICE: Final = (
    ParamSpec(
        name='youngs_modulus_pa',
        default=70.0e9,
        unit='Pa',
        minimum=1.0e8,
        maximum=1.0e12,
        description="Young's modulus of the structural layer at 300 K (aluminium: 70 GPa)",
    ),
    ParamSpec(
        name='youngs_modulus_tc_per_k',
        default=-5.0e-4,
        unit='1/K',
        minimum=-1.0e-2,
        maximum=1.0e-2,
        description="temperature coefficient of Young's modulus, E(T) = E (1 + tc (T - 300 K)) "
        '(bulk aluminium near room temperature: about -5e-4; silicon: -6e-5)',
    ),
    ParamSpec(
        name='density_kg_per_m3',
        default=2700.0,
        unit='kg/m^3',
        minimum=100.0,
        maximum=25000.0,
        description='density of the structural layer (aluminium)',
    ),
    ParamSpec(
        name='layer_thickness_m',
        default=0.77e-6,
        unit='m',
        minimum=1.0e-8,
        maximum=1.0e-3,
        description='thickness t of beams and proof mass (C5 Metal 3: 0.77 um)',
    ),
    ParamSpec(
        name='beam_length_m',
        default=100.0e-6,
        unit='m',
        minimum=1.0e-7,
        maximum=1.0e-2,
        description='length L of one spring beam',
    ),
    ParamSpec(
        name='beam_width_m',
        default=3.0e-6,
        unit='m',
        minimum=1.0e-8,
        maximum=1.0e-3,
        description='width w of one spring beam',
    ),
    ParamSpec(
        name='beams_per_spring',
        default=10,
        unit='',
        minimum=1,
        maximum=1000,
        description='beams n in series in each of the four springs (eq. 5)',
    ),
    ParamSpec(
        name='proof_mass_side_m',
        default=100.0e-6,
        unit='m',
        minimum=1.0e-7,
        maximum=1.0e-2,
        description='side a of the square proof mass (eq. 16)',
    ),
    ParamSpec(
        name='beam_boundary',
        default='cantilever',
        unit='',
        choices=('cantilever', 'guided'),
        description='beam model: cantilever k = 3EI/L^3 (eq. 4, the paper) or '
        'fixed-guided k = 12EI/L^3',
    ),
    ParamSpec(
        name='spring_topology',
        default='series_of_pairs',
        unit='',
        choices=('series_of_pairs', 'parallel'),
        description='how the four springs combine: series_of_pairs (eq. 8, the '
        'paper: k = k_spring) or parallel (k = 4 k_spring)',
    ),
    ParamSpec(
        name='damping_n_s_per_m',
        default=0.0,
        unit='N s/m',
        minimum=0.0,
        maximum=1.0,
        runtime=True,
        description='viscous damping b of every axis (0: vacuum; '
        'air in CMOS-MEMS gaps: about 1e-6)',
    ),
    ParamSpec(
        name='damping_model',
        default='direct',
        unit='',
        choices=('direct', 'squeeze_film'),
        runtime=True,
        description='where b comes from. direct: damping_n_s_per_m or quality_factor. '
        'squeeze_film: the gas at ambient_pressure_pa and temperature_k, as the squeeze film '
        'of the sense gap at the operating point on z, and as slide film and finger squeeze '
        'on x, y',
    ),
    ParamSpec(
        name='ambient_pressure_pa',
        default=101325.0,
        unit='Pa',
        minimum=0.0,
        maximum=1.0e7,
        runtime=True,
        description='gas pressure around the device, for damping_model squeeze_film (0: vacuum)',
    ),
    ParamSpec(
        name='gas_viscosity_pa_s',
        default=1.85e-5,
        unit='Pa s',
        minimum=1.0e-7,
        maximum=1.0e-2,
        description='dynamic viscosity of the gas (air at 300 K: 1.85e-5)',
    ),
    ParamSpec(
        name='gas_mean_free_path_m',
        default=68.0e-9,
        unit='m',
        minimum=1.0e-10,
        maximum=1.0e-5,
        description='mean free path of the gas molecules at 101325 Pa and 300 K (air: 68 nm); '
        'scales as temperature / pressure',
    ),
    ParamSpec(
        name='substrate_gap_m',
        default=2.0e-6,
        unit='m',
        minimum=1.0e-8,
        maximum=1.0e-3,
        description='gap between the proof mass and the substrate under it: the slide '
        '(Couette) film that damps in-plane motion (x, y) with damping_model squeeze_film',
    ),
    ParamSpec(
        name='finger_height_m',
        default=0.0,
        unit='m',
        minimum=1.0e-8,
        maximum=1.0e-3,
        unset=0.0,
        unset_meaning='layer_thickness_m',
        description='sidewall height of the in-plane sense fingers (x, y): their squeeze film '
        'over the electrode area, with damping_model squeeze_film (0 = layer_thickness_m)',
    ),
    ParamSpec(
        name='quality_factor',
        default=0.0,
        unit='',
        minimum=0.0,
        maximum=1.0e9,
        unset=0.0,
        unset_meaning='not used',
        runtime=True,
        description='alternative to damping_n_s_per_m: b = sqrt(k m) / Q per axis (0 = not used)',
    ),
    ParamSpec(
        name='rest_gap_m',
        default=2.0e-6,
        unit='m',
        minimum=1.0e-9,
        maximum=1.0e-3,
        description='sense gap d0 at rest',
    ),
    ParamSpec(
        name='contact_gap_m',
        default=1.0e-8,
        unit='m',
        minimum=1.0e-10,
        maximum=1.0e-4,
        description='gap left when the proof mass rests on a stop (insulator, dimples): '
        'the stops are at x = +-(d0 - contact_gap_m)',
    ),
    ParamSpec(
        name='contact_restitution',
        default=0.0,
        unit='',
        minimum=0.0,
        maximum=0.99,
        description='coefficient of restitution e at the stops: rebound speed = e x impact '
        'speed (0: the proof mass stays on the stop, inelastic)',
    ),
    ParamSpec(
        name='contact_sticking_speed_m_per_s',
        default=1.0e-3,
        unit='m/s',
        minimum=1.0e-9,
        maximum=10.0,
        description='with e > 0, an impact slower than this sticks (ends the bounces)',
    ),
    ParamSpec(
        name='electrode_area_m2',
        default=0.0,
        unit='m^2',
        minimum=1.0e-14,
        maximum=1.0e-4,
        unset=0.0,
        unset_meaning='proof-mass face',
        description='sense electrode area A (0 = the proof-mass face a^2)',
    ),
    ParamSpec(
        name='temperature_k',
        default=300.0,
        unit='K',
        minimum=0.0,
        maximum=1000.0,
        runtime=True,
        description='temperature of the die and the gas. These follow it: the Brownian noise '
        "density kB T, the gas viscosity (Sutherland) and mean free path, Young's modulus "
        '(youngs_modulus_tc_per_k) and the temperature coefficients. The node also takes it '
        'from its temperature topic',
    ),
    ParamSpec(
        name='sense_voltage_v',
        default=0.0,
        unit='V',
        minimum=0.0,
        maximum=1000.0,
        runtime=True,
        description='bias across each sense gap: pulls the mass toward the electrode with '
        'eps0 A V^2 / (2 (d0 - x)^2) and softens the spring (0: no electrostatic force)',
    ),
    ParamSpec(
        name='brownian_noise',
        default=False,
        unit='',
        description='thermomechanical force noise sqrt(4 kB T b) on each proof mass, '
        'with exact discrete statistics at every output stamp',
    ),
    ParamSpec(
        name='readout_filter',
        default='none',
        unit='',
        choices=('none', 'lowpass1', 'lowpass2', 'integrate_dump'),
        description='front end before the ADC: none (the paper: order-zero, ringing aliases), '
        'a first- or second-order (Butterworth) low-pass at readout_cutoff_hz, or the mean '
        'over each sample period',
    ),
    ParamSpec(
        name='readout_cutoff_hz',
        default=400.0,
        unit='Hz',
        minimum=0.01,
        maximum=1.0e7,
        description='cutoff of the lowpass1 / lowpass2 front end',
    ),
    ParamSpec(
        name='readout_noise_mps2_per_rthz',
        default=0.0,
        unit='m/s^2/sqrt(Hz)',
        minimum=0.0,
        maximum=100.0,
        description='white noise density of the electronics, referred to acceleration, '
        'over the output Nyquist band (0: none)',
    ),
    ParamSpec(
        name='readout_bias_mps2',
        default=0.0,
        unit='m/s^2',
        minimum=-1000.0,
        maximum=1000.0,
        description='constant offset of the electronics, added to the Imu reading',
    ),
    ParamSpec(
        name='turn_on_bias_sigma_mps2',
        default=0.0,
        unit='m/s^2',
        minimum=0.0,
        maximum=1000.0,
        description='turn-on bias: per axis a constant drawn once per run from N(0, sigma^2) '
        '(seeded by noise_seed), added to the Imu reading (0: none)',
    ),
    ParamSpec(
        name='bias_model',
        default='flicker',
        unit='',
        choices=('flicker', 'gauss_markov'),
        description='drifting bias of bias_instability_mps2: flicker (1/f: Allan floor '
        '0.664 B within 5 % for tau from 8 tau_max / 10^bias_flicker_decades to '
        'tau_max / 2.5, tau_max = bias_correlation_time_s) or gauss_markov (one first-order '
        'process of that sigma)',
    ),
    ParamSpec(
        name='bias_instability_mps2',
        default=0.0,
        unit='m/s^2',
        minimum=0.0,
        maximum=1000.0,
        description='flicker: the bias instability B (Allan floor 0.664 B); gauss_markov: '
        'the stationary sigma of the bias (0: none)',
    ),
    ParamSpec(
        name='bias_correlation_time_s',
        default=100.0,
        unit='s',
        minimum=1.0e-3,
        maximum=1.0e7,
        description='gauss_markov: the correlation time tau; flicker: the longest correlation '
        'time of its Gauss-Markov components (the top of the 1/f band)',
    ),
    ParamSpec(
        name='bias_flicker_decades',
        default=4,
        unit='',
        minimum=1,
        maximum=8,
        description='flicker: decades of correlation time its components span, two per '
        'decade (more: a wider 1/f band, more draws per sample)',
    ),
    ParamSpec(
        name='random_walk_mps3_per_rthz',
        default=0.0,
        unit='m/s^3/sqrt(Hz)',
        minimum=0.0,
        maximum=1000.0,
        description="acceleration random walk K (Kalibr's accelerometer_random_walk): the "
        'bias moves by N(0, K^2 dt) per step, from 0 at the first sample (0: none)',
    ),
    ParamSpec(
        name='scale_factor_ppm',
        default=0.0,
        unit='ppm',
        minimum=-1.0e5,
        maximum=1.0e5,
        description='scale factor error of the specific force the proof masses see',
    ),
    ParamSpec(
        name='misalignment_rad',
        default=(0.0, 0.0, 0.0),
        unit='rad',
        minimum=-0.5,
        maximum=0.5,
        description='rotation (about x, y, z) of the die from the Imu frame: the masses see '
        'R^T f, R = exp([theta]x), before cross_axis_sensitivity',
    ),
    ParamSpec(
        name='cross_axis_sensitivity',
        default=(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        unit='',
        minimum=-10.0,
        maximum=10.0,
        description='3 x 3 matrix C, row-major, on the specific force before the proof '
        'masses: f_i = sum_j C_ij f_j (identity: none)',
    ),
    ParamSpec(
        name='reference_temperature_k',
        default=300.0,
        unit='K',
        minimum=0.0,
        maximum=1000.0,
        description='temperature at which the temperature coefficients are zero',
    ),
    ParamSpec(
        name='bias_temperature_coefficient_mps2_per_k',
        default=0.0,
        unit='m/s^2/K',
        minimum=-100.0,
        maximum=100.0,
        description='bias of the Imu reading per kelvin from reference_temperature_k',
    ),
    ParamSpec(
        name='scale_temperature_coefficient_ppm_per_k',
        default=0.0,
        unit='ppm/K',
        minimum=-1.0e4,
        maximum=1.0e4,
        description='scale factor error per kelvin from reference_temperature_k',
    ),
    ParamSpec(
        name='adc_bits',
        default=0,
        unit='',
        minimum=1,
        maximum=32,
        unset=0,
        unset_meaning='ideal, not quantised',
        description='resolution of the ADC over +-adc_full_scale_mps2 (0: ideal)',
    ),
    ParamSpec(
        name='adc_full_scale_mps2',
        default=0.0,
        unit='m/s^2',
        minimum=1.0e-6,
        maximum=1.0e6,
        unset=0.0,
        unset_meaning='no clipping',
        description='the reading clips at +-this value (0: no clipping; needed with adc_bits)',
    ),
    ParamSpec(
        name='noise_seed',
        default=0,
        unit='',
        minimum=0,
        maximum=2147483647,
        description='seed of every noise source (the same seed gives the same samples)',
    ),
    ParamSpec(
        name='input_hold',
        default='zoh',
        unit='',
        choices=('zoh', 'foh'),
        runtime=True,
        description='input between commands: zoh (held, exact for '
        'steps) or foh (linear, exact for ramps)',
    ),
    ParamSpec(
        name='sense_topology',
        default='single',
        unit='',
        choices=('single', 'differential'),
        description='single: one sense electrode per axis (the paper); differential: the mass '
        'between two electrodes at rest_gap_m, both biased at sense_voltage_v (net force zero '
        'at the centre, softening 2 eps0 A V^2 / d0^3, readout (C1 - C2)/(C1 + C2) = x / d0)',
    ),
    ParamSpec(
        name='readout_mode',
        default='open_loop',
        unit='',
        choices=('open_loop', 'force_feedback'),
        description='open_loop: the reading is the calibrated displacement. force_feedback: '
        'an electromechanical sigma-delta loop at loop_rate_hz holds the mass at the centre '
        'with +-F_fb; it is 1-bit, or has loop_quantizer_levels levels. The reading is '
        'F_fb / m times the sinc^N-decimated bit density',
    ),
    ParamSpec(
        name='loop_rate_hz',
        default=1.0e6,
        unit='Hz',
        minimum=1.0e3,
        maximum=1.0e8,
        description='clock of the force-feedback loop (one comparator decision and one held '
        'feedback force per period)',
    ),
    ParamSpec(
        name='feedback_voltage_v',
        default=1.0,
        unit='V',
        minimum=1.0e-3,
        maximum=1000.0,
        description='feedback voltage on one electrode: F_fb = eps0 A V^2 / (2 d0^2), the '
        'force-feedback range is +-F_fb / m',
    ),
    ParamSpec(
        name='loop_lead',
        default=0.8,
        unit='',
        minimum=0.0,
        maximum=0.99,
        description='lead zero a of the loop compensator y[n] = x[n] - a x[n-1] + '
        'loop_integral_gain sum x (per loop period)',
    ),
    ParamSpec(
        name='loop_integral_gain',
        default=1.0e-3,
        unit='',
        minimum=0.0,
        maximum=0.1,
        description='integral gain of the loop compensator per loop period (0: lead only, '
        'which leaves a DC error k x_mean / F_fb)',
    ),
    ParamSpec(
        name='cic_order',
        default=3,
        unit='',
        minimum=1,
        maximum=6,
        description='order N of the sinc^N (CIC) decimator from loop_rate_hz to the output rate',
    ),
    ParamSpec(
        name='loop_quantizer_levels',
        default=2,
        unit='',
        minimum=2,
        maximum=255,
        description='levels L of the loop quantizer: 2 is the 1-bit comparator (+-F_fb); L > 2 '
        'a uniform quantizer of the compensator output to the forces d F_fb, d = -1, '
        '-1 + 2/(L-1), ..., 1 (sqrt(abs(d)) V_fb on the electrode of its sign)',
    ),
    ParamSpec(
        name='loop_quantizer_full_scale',
        default=4.0,
        unit='',
        minimum=1.5,
        maximum=1.0e4,
        description='with loop_quantizer_levels > 2: the compensator output at the top level, '
        'in units of F_fb h^2 / (2 m) (the displacement one full-scale loop period h gives the '
        'free mass); with loop_lead 0.8 the loop is stable above 1.03 and best damped near 4 '
        '(no effect with 2 levels)',
    ),
)

_AXIS: Final = (
    ParamSpec(
        name='stiffness_n_per_m',
        default=0.0,
        unit='N/m',
        minimum=1.0e-9,
        maximum=1.0e6,
        unset=0.0,
        unset_meaning='from geometry',
        description='override of k (0 = from geometry)',
    ),
    ParamSpec(
        name='proof_mass_kg',
        default=0.0,
        unit='kg',
        minimum=1.0e-18,
        maximum=1.0,
        unset=0.0,
        unset_meaning='from geometry',
        description='override of m (0 = from geometry)',
    ),
    ParamSpec(
        name='damping_n_s_per_m',
        default=-1.0,
        unit='N s/m',
        minimum=0.0,
        maximum=1.0,
        unset=-1.0,
        runtime=True,
        description='override of b (-1 = device-wide value)',
    ),
    ParamSpec(
        name='rest_gap_m',
        default=0.0,
        unit='m',
        minimum=1.0e-9,
        maximum=1.0e-3,
        unset=0.0,
        description='override of d0 (0 = device-wide value)',
    ),
    ParamSpec(
        name='electrode_area_m2',
        default=0.0,
        unit='m^2',
        minimum=1.0e-14,
        maximum=1.0e-4,
        unset=0.0,
        description='override of A (0 = device-wide)',
    ),
)

#: The largest decimation ratio ``R = loop_rate_hz / output_rate_hz`` of the force-feedback
#: loop's sinc^N decimator (:mod:`mems_accel.readout.cic`).
MAX_DECIMATION_RATIO: Final = 1_000_000

#: The node's highest output rate [Hz]: what it holds on the 2-core development machine with
#: the events executor and a subscriber beside it (docs/benchmarks.md: 10 kHz at 86 % of a
#: core, nothing skipped). Offline tools take any rate (``replay --rate``).
MAX_OUTPUT_RATE_HZ: Final = 10000.0
#: The node wakes at most this often by default [Hz] (``max_wake_rate_hz``, the range's top):
#: each wake of a faster grid samples its due stamps as one block, so the per-wake cost (the
#: executor's timer and the clock's read) is paid once per 1 ms however high the output rate.
MAX_WAKE_RATE_HZ: Final = 1000.0
#: The lowest ``max_wake_rate_hz`` [Hz]: a wake period stays well inside the grid's catch-up
#: bound (:data:`mems_accel.sensor.grid.MAX_CATCH_UP_S`, 0.25 s).
MIN_WAKE_RATE_HZ: Final = 10.0

_NODE: Final = (
    ParamSpec(
        name='output_rate_hz',
        default=1000.0,
        unit='Hz',
        minimum=1.0,
        maximum=MAX_OUTPUT_RATE_HZ,
        runtime=True,
        description='rate of the displacement, capacitance and Imu samples (at most 10 kHz: '
        'what the node holds on one core; replay --rate takes any rate)',
    ),
    ParamSpec(
        name='max_wake_rate_hz',
        default=MAX_WAKE_RATE_HZ,
        unit='Hz',
        minimum=MIN_WAKE_RATE_HZ,
        maximum=MAX_WAKE_RATE_HZ,
        runtime=True,
        description='the node wakes at most this often; each wake publishes every sample due '
        'since the last, with its own stamp (lower: less CPU per sample, messages up to one '
        'wake period later)',
    ),
    ParamSpec(
        name='frame_id',
        default='imu_link',
        unit='',
        description='frame_id of every published header: the sensor frame, whose axes are '
        "the proof masses' (force_cmd must carry it or none)",
    ),
    ParamSpec(
        name='input_frame_id',
        default='',
        unit='',
        description='frame the acceleration inputs (accel_cmd, imu_truth) must carry (or '
        "none); mount_rpy_rad is the sensor frame's rotation in it (empty: any frame taken)",
    ),
    ParamSpec(
        name='max_command_latency_s',
        default=0.005,
        unit='s',
        minimum=0.0,
        maximum=1.0,
        runtime=True,
        description='a command stamped up to this far '
        'in the past acts from its stamp; older ones act on arrival',
    ),
    ParamSpec(
        name='output_delay_s',
        default=0.0,
        unit='s',
        minimum=0.0,
        maximum=1.0,
        runtime=True,
        description='publish each sample this long after its stamp, so that commands '
        'arriving up to this late are in it (at most max_command_latency_s)',
    ),
    ParamSpec(
        name='output_mode',
        default='grid',
        unit='',
        choices=OUTPUT_MODES,
        description='grid: a sample at every multiple of 1 / output_rate_hz; on_input: one '
        'sample at the stamp of every input message taken (accel_cmd, force_cmd, imu_truth), '
        "output_delay_s after it (replay: the input bag's stamps)",
    ),
    ParamSpec(
        name='mount_rpy_rad',
        default=(0.0, 0.0, 0.0),
        unit='rad',
        minimum=-2.0 * math.pi,
        maximum=2.0 * math.pi,
        description='roll, pitch, yaw of the sensor axes in the frame of the acceleration '
        'inputs (accel_cmd, imu_truth), with R = Rz(yaw) Ry(pitch) Rx(roll). The input is '
        'rotated into the sensor axes before the mechanics: x, y in-plane, z out of plane. '
        'force_cmd is already in sensor axes',
    ),
    ParamSpec(
        name='autostart',
        default=True,
        unit='',
        description='the node configures and activates itself at start (false: it waits '
        'unconfigured for lifecycle transitions, change_state)',
    ),
)


def _axis_specs() -> tuple[ParamSpec, ...]:
    return tuple(replace(spec, name=f'{axis}.{spec.name}') for axis in AXES for spec in _AXIS)


#: Every parameter by flat name, in documentation order.
PARAMETERS: Final[dict[str, ParamSpec]] = {
    spec.name: spec for spec in (*_DEVICE, *_axis_specs(), *_NODE)
}
#: Names of the parameters that describe the sensor (everything but the node's own).
SENSOR_PARAMETERS: Final = tuple(spec.name for spec in (*_DEVICE, *_axis_specs()))
#: Names of the node's own parameters.
NODE_PARAMETERS: Final = tuple(spec.name for spec in _NODE)


def check_values(values: Mapping[str, object]) -> dict[str, Value]:
    """Validate a flat mapping of parameter values, returning them converted.

    Raises
    ------
    ParameterError
        For the first unknown name or bad value, naming it.
    """
    checked: dict[str, Value] = {}
    for name, value in values.items():
        spec = PARAMETERS.get(name)
        if spec is None:
            raise unknown_parameter(name)
        checked[name] = spec.check(value)
    return checked


def did_you_mean(name: str, known: Iterable[str] = PARAMETERS) -> str:
    """`` (did you mean X?)`` for the name of ``known`` closest to ``name``; empty if none is."""
    close = difflib.get_close_matches(name, list(known), n=1)
    return f' (did you mean {close[0]}?)' if close else ''


def unknown_parameter(name: str, known: Iterable[str] = PARAMETERS) -> ParameterError:
    """The error for a parameter ``name`` that is not among ``known`` (the closest one named).

    ``NAME: unknown parameter (did you mean CLOSEST?)``, the same line the offline tools give.
    """
    return ParameterError(name, f'unknown parameter{did_you_mean(name, known)}')


def parse_assignments(assignments: Iterable[str]) -> dict[str, Value]:
    """Parse ``NAME=VALUE`` strings (the ``--set`` option) into checked values."""
    values: dict[str, object] = {}
    for text in assignments:
        name, sep, value = text.partition('=')
        if not sep or not name.strip():
            raise ParameterError(text, 'expected NAME=VALUE')
        values[name.strip()] = value.strip()
    return check_values(values)


def fully_qualified_name(namespace: str = '/') -> str:
    """The node's fully qualified name in ``namespace`` (``imu1``, ``/imu1``, ``/imu1/`` alike).

    Raises
    ------
    MemsAccelError
        The namespace is not a ROS namespace (tokens of letters, digits and underscores).
    """
    body = namespace[1:] if namespace.startswith('/') else namespace
    body = body[:-1] if body.endswith('/') else body
    tokens = body.split('/') if body else []
    for token in tokens:
        if not _NAME_TOKEN.fullmatch(token):
            message = (
                f'namespace {namespace!r}: {token!r} is not a name token '
                '(letters, digits and underscores, not starting with a digit)'
            )
            raise MemsAccelError(message)
    return '/' + '/'.join([*tokens, NODE_NAME])


def load_parameter_file(path: str | Path, *, namespace: str = '/') -> dict[str, Value]:
    """Read one ROS 2 parameter YAML file as the node in ``namespace`` reads it.

    The same as :func:`load_parameter_files` with one file.
    """
    return load_parameter_files([path], namespace=namespace)


def load_parameter_files(paths: Sequence[str | Path], *, namespace: str = '/') -> dict[str, Value]:
    """Read ROS 2 parameter YAML files (``--params-file`` each) as the node reads them.

    Every section whose node name matches the node's fully qualified name applies, as in
    rcl and rclpy: a name without a leading slash is taken from the root (``mems_accel`` is
    ``/mems_accel``), ``/*`` stands for one name token and ``/**`` for any number of them
    (``/**`` alone: every node; ``/**/mems_accel``: a node named mems_accel in any namespace),
    and nested keys above ``ros__parameters`` are namespaces (``/imu1: mems_accel:``).

    The files merge as rcl merges them into one table: a node name (as written) keeps the
    place where it first appears in any file, and a key a later file sets again replaces the
    earlier value there, key by key. The matching sections then apply in that order, a later
    one winning (rclpy's node.cpp): so ``/**`` first and the node's own section after it
    gives the node's section the last word. Mappings under ``ros__parameters`` are flattened
    with dots. Scalars are typed as rcl types them (``0`` is an integer, ``0.0`` and
    ``1e-6`` doubles, ``yes`` a bool, quoted text a string), and a value of the wrong type
    is refused as the node refuses it. The parameters rclpy owns (:data:`ROS_PARAMETERS`)
    are skipped. Every file is read by :func:`mems_accel.config.yaml_files.load_yaml`
    (size limit, no aliases). A section named for the executable (:data:`EXECUTABLE`) is
    ignored by the node; it is reported with a :class:`ParameterFileWarning`.

    Parameters
    ----------
    paths
        The YAML files, in command-line order.
    namespace
        The node's namespace (``-r __ns:=/imu1``); ``/`` is the root.

    Returns
    -------
    dict
        The checked values by flat name, only those the files set.

    Raises
    ------
    MemsAccelError
        A file is missing, too large, not YAML, uses an alias, is not in that layout, or has
        no section for the node.
    ParameterError
        A name is unknown or a value is bad.
    """
    fqn = fully_qualified_name(namespace)
    sections: dict[str, dict[str, object]] = {}  # rcl's one table of every file
    applies: dict[str, bool] = {}
    for item in paths:
        path = Path(item)
        document = load_yaml(path, loader=_RclLoader)
        if not isinstance(document, dict):
            raise MemsAccelError(f'{path}: expected a mapping with the node name at the top')
        own: dict[str, dict[str, object]] = {}
        _collect_sections(path, document, (), own)
        _report_executable_sections(path, own)
        applies.update({name: _section_applies(path, name, fqn) for name in own})
        if not any(applies[name] for name in own):
            names = ', '.join(dict.fromkeys(_absolute(name) for name in own)) or 'none'
            message = f'{path}: no section for {fqn}: has {names}{_executable_hint(own)}'
            raise MemsAccelError(message)
        for name, section in own.items():
            sections.setdefault(name, {}).update(section)
    values: dict[str, object] = {}
    for name, section in sections.items():
        if applies[name]:
            values.update(section)
    own_values = {name: value for name, value in values.items() if not is_ros_parameter(name)}
    for name, value in own_values.items():
        spec = PARAMETERS.get(name)
        if spec is not None and spec.kind is tuple:
            _check_double_array(name, value)
        elif spec is not None and type(value) is not spec.kind:
            hint = ''
            if spec.kind is float and type(value) is int:
                hint = f': write {float(value)!r}'
            elif spec.kind is int and type(value) is float and value.is_integer():
                hint = f': write {int(value)}'
            reason = (
                f'the node reads {value!r} as {_ros_type(type(value))} and refuses it for '
                f'{_ros_type(spec.kind)}{hint}'
            )
            raise ParameterError(name, reason)
    return check_values(own_values)


class ParameterFileWarning(MemsAccelWarning):
    """A parameter file the node takes, with a part the node ignores (one line)."""


def _is_executable_section(name: str) -> bool:
    return _absolute(name).rsplit('/', 1)[-1] == EXECUTABLE


def _executable_hint(sections: Mapping[str, object]) -> str:
    if any(_is_executable_section(name) for name in sections):
        return f' ({EXECUTABLE} is the executable; the node is named {NODE_NAME})'
    return ''


def _report_executable_sections(path: Path, sections: Mapping[str, object]) -> None:
    """Warn of a section for the executable's name: rcl gives it to no node of this package.

    A warning, not an error: a shared file may hold a section for another package's node
    that is really named ``sensor_node``, and the node itself starts with such a file.
    """
    for name in sections:
        if _is_executable_section(name):
            warnings.warn(
                f'{path}: section {_absolute(name)} is ignored: {EXECUTABLE} is the '
                f'executable, the node is named {NODE_NAME} (use {NODE_NAME} or /**)',
                ParameterFileWarning,
                stacklevel=3,
            )


def warn_executable_sections(paths: Iterable[str | Path]) -> None:
    """Warn of each section named for the executable in the parameter files ``paths``.

    The node calls it on its own ``--params-file`` arguments: rcl ignores such a section
    without a word. A :class:`ParameterFileWarning` per section; a file that does not read
    is skipped (rcl has read it, or refused it, already).
    """
    for item in paths:
        path = Path(item)
        sections: dict[str, dict[str, object]] = {}
        try:
            document = load_yaml(path, loader=_RclLoader)
            if isinstance(document, dict):
                _collect_sections(path, document, (), sections)
        except MemsAccelError:
            continue
        _report_executable_sections(path, sections)


#: Parameters rclpy declares on every node itself (``qos_overrides`` with every name under
#: it): a parameter file may set them, the offline tools skip them.
ROS_PARAMETERS: Final = ('use_sim_time', 'start_type_description_service', 'qos_overrides')
_PARAMETERS_KEY: Final = 'ros__parameters'
_NAME_TOKEN: Final = re.compile(r'[A-Za-z_][A-Za-z0-9_]*')


def is_ros_parameter(name: str) -> bool:
    """Whether ``name`` is one of :data:`ROS_PARAMETERS` (or any name under ``qos_overrides``)."""
    return any(name == own or name.startswith(f'{own}.') for own in ROS_PARAMETERS)


def _check_double_array(name: str, value: object) -> None:
    """rcl reads a YAML list of doubles as a double array; anything else is refused."""
    if isinstance(value, list) and value and all(type(item) is float for item in value):
        return
    hint = ''
    if isinstance(value, list) and all(type(item) in (int, float) for item in value):
        hint = ': write every element with a decimal point (0.0, not 0)'
    raise ParameterError(
        name,
        f'the node reads {value!r} as {_ros_type(type(value))} and refuses it for a '
        f'double array{hint}',
    )


def _ros_type(kind: type) -> str:
    names = {bool: 'a bool', int: 'an integer', float: 'a double', str: 'a string'}
    return names.get(kind, 'an array')


def _absolute(name: str) -> str:
    return name if name.startswith('/') else f'/{name}'


def _section_applies(path: Path, name: str, fqn: str) -> bool:
    """rclpy's rule: ``/*`` becomes one ``(/\\w+)`` token, so ``/**`` is ``(/\\w+)*``."""
    pattern = _absolute(name).replace('/*', r'(/\w+)')
    try:
        return re.fullmatch(pattern, fqn, flags=re.ASCII) is not None
    except re.error:
        raise MemsAccelError(f'{path}: {name!r} is not a node name') from None


def _collect_sections(
    path: Path,
    mapping: Mapping[str, object],
    names: tuple[str, ...],
    sections: dict[str, dict[str, object]],
) -> None:
    """Every ``ros__parameters`` mapping by node name (the keys above it joined with ``/``).

    A node name seen again merges into its first place, as rcl keeps one entry per name.
    """
    for key, value in mapping.items():
        if key == _PARAMETERS_KEY and names:
            name = '/'.join(names)
            if not isinstance(value, dict):
                raise MemsAccelError(f'{path}: {name}: {_PARAMETERS_KEY} is not a mapping')
            sections.setdefault(name, {}).update(_flatten(path, value))
        elif isinstance(value, dict):
            _collect_sections(path, value, (*names, key), sections)
        else:
            place = '/'.join((*names, key))
            message = f'{path}: {place}: a value before {_PARAMETERS_KEY}'
            raise MemsAccelError(message)


def _flatten(path: Path, mapping: Mapping[str, object], prefix: str = '') -> dict[str, object]:
    flat: dict[str, object] = {}
    for key, value in mapping.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            flat.update(_flatten(path, value, f'{name}.'))
        elif value is None:
            raise MemsAccelError(f'{path}: {name}: no value')
        else:
            flat[name] = value
    return flat


# Scalars as rcl_yaml_param_parser types them (parse.c, get_value): unquoted text is a bool
# (these words), else an integer (strtol, base 0: hex, octal), else a double (strtod, and
# YAML's .inf / .nan), else a string; quoted text and !!str are strings.
_TRUE: Final = frozenset({'Y', 'y', 'yes', 'Yes', 'YES', 'true', 'True', 'TRUE', 'on', 'On', 'ON'})
_FALSE: Final = frozenset(
    {'N', 'n', 'no', 'No', 'NO', 'false', 'False', 'FALSE', 'off', 'Off', 'OFF'}
)
_SPACE: Final = r'[ \t\n\v\f\r]*'
_INTEGER: Final = re.compile(_SPACE + r'([+-]?)(0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)')
_DECIMAL: Final = re.compile(
    _SPACE
    + r'[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|'
    + _SPACE
    + r'[+-]?(?:inf(?:inity)?|nan)',
    flags=re.IGNORECASE,
)
_HEX_FLOAT: Final = re.compile(
    _SPACE + r'[+-]?0[xX](?:[0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)(?:[pP][+-]?[0-9]+)?'
)
_YAML_FLOATS: Final = {
    **dict.fromkeys(('.nan', '.NaN', '.NAN'), math.nan),
    **dict.fromkeys(('.inf', '.Inf', '.INF', '+.inf', '+.Inf', '+.INF'), math.inf),
    **dict.fromkeys(('-.inf', '-.Inf', '-.INF'), -math.inf),
}
_UNTAGGED: Final = '!mems_accel/untagged'


def _rcl_scalar(text: str) -> Value:
    if text in _TRUE or text in _FALSE:
        return text in _TRUE
    integer = _INTEGER.fullmatch(text)
    if integer:
        digits = integer.group(2)
        base = 16 if digits[:2] in ('0x', '0X') else 8 if digits[0] == '0' else 10
        number = int(digits, base) * (-1 if integer.group(1) == '-' else 1)
        if -(2**63) <= number < 2**63:  # strtol into int64; beyond it strtod takes it
            return number
    if text in _YAML_FLOATS:
        return _YAML_FLOATS[text]
    if _DECIMAL.fullmatch(text) or _HEX_FLOAT.fullmatch(text):
        value = float.fromhex(text) if _HEX_FLOAT.fullmatch(text) else float(text)
        if math.isfinite(value) or 'inf' in text.lower() or 'nan' in text.lower():
            return value  # an overflow sets ERANGE: rcl keeps the text
    return text


class _RclLoader(GuardedLoader):
    """PyYAML with rcl's scalars and rcl's merging of a key given twice."""

    def resolve(self, kind: type, value: str | None, implicit: tuple[bool, bool]) -> str:
        if kind is yaml.ScalarNode and (implicit[0] or implicit[1]):
            return _UNTAGGED
        return str(super().resolve(kind, value, implicit))  # type: ignore[no-untyped-call]


def _construct_untagged(loader: _RclLoader, node: yaml.ScalarNode) -> Value | None:
    text = str(node.value)
    if node.style in ("'", '"'):
        return text
    if not text:
        return None  # rcl: "No value"
    return _rcl_scalar(text)


def _construct_mapping(loader: _RclLoader, node: yaml.MappingNode) -> dict[str, object]:
    mapping: dict[str, object] = {}
    for key_node, value_node in node.value:
        if not isinstance(key_node, yaml.ScalarNode):
            reason = 'a key must be plain text, not a mapping or a list'
            raise yaml.constructor.ConstructorError(None, None, reason, key_node.start_mark)
        key = str(key_node.value)
        value = loader.construct_object(value_node, deep=True)  # type: ignore[no-untyped-call]
        _merge(mapping, key, value)
    return mapping


def _merge(mapping: dict[str, object], key: str, value: object) -> None:
    """A key given twice: mappings merge (the later wins inside), anything else is replaced."""
    old = mapping.get(key)
    if isinstance(old, dict) and isinstance(value, dict):
        for inner, inner_value in value.items():
            _merge(old, inner, inner_value)
    else:
        mapping[key] = value


_RclLoader.add_constructor(_UNTAGGED, _construct_untagged)
_RclLoader.add_constructor('tag:yaml.org,2002:map', _construct_mapping)


@dataclass(frozen=True, kw_only=True)
class AxisOverrides:
    """Per-axis values that replace the geometry or the device-wide value (None: inherit)."""

    stiffness_n_per_m: float | None = None
    proof_mass_kg: float | None = None
    damping_n_s_per_m: float | None = None
    rest_gap_m: float | None = None
    electrode_area_m2: float | None = None


@dataclass(frozen=True, kw_only=True)
class SensorParams:
    """Every parameter that describes the sensor, SI units; defaults are the paper's device.

    Build it with keywords, or from flat parameter names with :meth:`from_values`.
    Values are range-checked there; the physical consistency (slender beams, damping given
    once) is checked when the axis models are built (:func:`mems_accel.device.model.build_axes`).
    """

    youngs_modulus_pa: float = 70.0e9
    youngs_modulus_tc_per_k: float = -5.0e-4
    density_kg_per_m3: float = 2700.0
    layer_thickness_m: float = 0.77e-6
    beam_length_m: float = 100.0e-6
    beam_width_m: float = 3.0e-6
    beams_per_spring: int = 10
    proof_mass_side_m: float = 100.0e-6
    beam_boundary: BeamBoundary = 'cantilever'
    spring_topology: SpringTopology = 'series_of_pairs'
    damping_n_s_per_m: float = 0.0
    damping_model: DampingModel = 'direct'
    ambient_pressure_pa: float = 101325.0
    gas_viscosity_pa_s: float = 1.85e-5
    gas_mean_free_path_m: float = 68.0e-9
    substrate_gap_m: float = 2.0e-6
    finger_height_m: float = 0.0
    quality_factor: float = 0.0
    rest_gap_m: float = 2.0e-6
    contact_gap_m: float = 1.0e-8
    contact_restitution: float = 0.0
    contact_sticking_speed_m_per_s: float = 1.0e-3
    electrode_area_m2: float = 0.0
    temperature_k: float = 300.0
    sense_voltage_v: float = 0.0
    brownian_noise: bool = False
    readout_filter: ReadoutFilter = 'none'
    readout_cutoff_hz: float = 400.0
    readout_noise_mps2_per_rthz: float = 0.0
    readout_bias_mps2: float = 0.0
    turn_on_bias_sigma_mps2: float = 0.0
    bias_model: BiasModel = 'flicker'
    bias_instability_mps2: float = 0.0
    bias_correlation_time_s: float = 100.0
    bias_flicker_decades: int = 4
    random_walk_mps3_per_rthz: float = 0.0
    scale_factor_ppm: float = 0.0
    misalignment_rad: tuple[float, ...] = (0.0, 0.0, 0.0)
    cross_axis_sensitivity: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    reference_temperature_k: float = 300.0
    bias_temperature_coefficient_mps2_per_k: float = 0.0
    scale_temperature_coefficient_ppm_per_k: float = 0.0
    adc_bits: int = 0
    adc_full_scale_mps2: float = 0.0
    noise_seed: int = 0
    input_hold: InputHold = 'zoh'
    sense_topology: SenseTopology = 'single'
    readout_mode: ReadoutMode = 'open_loop'
    loop_rate_hz: float = 1.0e6
    feedback_voltage_v: float = 1.0
    loop_lead: float = 0.8
    loop_integral_gain: float = 1.0e-3
    cic_order: int = 3
    loop_quantizer_levels: int = 2
    loop_quantizer_full_scale: float = 4.0
    x: AxisOverrides = field(default_factory=AxisOverrides)
    y: AxisOverrides = field(default_factory=AxisOverrides)
    z: AxisOverrides = field(default_factory=AxisOverrides)

    def __post_init__(self) -> None:
        for axis in AXES:
            for name, override in asdict(getattr(self, axis)).items():
                flat = f'{axis}.{name}'
                if override is not None and override == PARAMETERS[flat].unset:
                    raise ParameterError(flat, f'{override:g} means "inherit": pass None')
        checked = check_values(self.to_values())
        for spec in PARAMETERS.values():  # arrays as tuples of floats, however they were given
            if spec.kind is tuple and spec.name in checked and hasattr(self, spec.name):
                object.__setattr__(self, spec.name, checked[spec.name])

    @classmethod
    def from_values(cls, values: Mapping[str, object]) -> SensorParams:
        """Build from flat names (YAML, ``--set``, ROS); node-only names are ignored."""
        checked = check_values(values)
        device: dict[str, object] = {}
        axes: dict[str, dict[str, object]] = {axis: {} for axis in AXES}
        for name, value in checked.items():
            if name in NODE_PARAMETERS:
                continue
            axis, dot, short = name.partition('.')
            if dot:
                if value != PARAMETERS[name].unset:
                    assert isinstance(value, (int, float))
                    axes[axis][short] = float(value)
            else:
                device[name] = value
        return cls(**device, **{axis: AxisOverrides(**axes[axis]) for axis in AXES})  # type: ignore[arg-type]

    def with_values(self, values: Mapping[str, object]) -> SensorParams:
        """A copy with some flat-named values replaced."""
        return SensorParams.from_values({**self.to_values(), **values})

    def to_values(self) -> dict[str, Value]:
        """The flat mapping (every sensor parameter, unset overrides as their sentinel)."""
        values: dict[str, Value] = {}
        for item in fields(self):
            value = getattr(self, item.name)
            if isinstance(value, AxisOverrides):
                for name, override in asdict(value).items():
                    flat = f'{item.name}.{name}'
                    unset = PARAMETERS[flat].unset
                    assert unset is not None
                    values[flat] = unset if override is None else override
            else:
                values[item.name] = value
        return values


@dataclass(frozen=True, kw_only=True)
class NodeSettings:
    """The live node's own parameters (not part of the sensor physics)."""

    output_rate_hz: float = 1000.0
    max_wake_rate_hz: float = MAX_WAKE_RATE_HZ
    frame_id: str = 'imu_link'
    input_frame_id: str = ''
    max_command_latency_s: float = 0.005
    output_delay_s: float = 0.0
    output_mode: OutputMode = 'grid'
    mount_rpy_rad: Triple = (0.0, 0.0, 0.0)
    autostart: bool = True

    def __post_init__(self) -> None:
        checked = check_values(asdict(self))
        object.__setattr__(self, 'mount_rpy_rad', checked['mount_rpy_rad'])
        if self.output_delay_s > self.max_command_latency_s:
            raise ParameterError(
                'output_delay_s',
                f'{self.output_delay_s:g} s exceeds max_command_latency_s = '
                f'{self.max_command_latency_s:g} s: later commands would act on arrival',
            )

    @classmethod
    def from_values(cls, values: Mapping[str, object]) -> NodeSettings:
        """Build from flat names; sensor names are ignored, but for one check across both:
        in force feedback the decimation ratio ``round(loop_rate_hz / output_rate_hz)`` is at
        most :data:`MAX_DECIMATION_RATIO` (ParameterError on ``output_rate_hz``)."""
        checked = check_values(values)
        settings = cls(**{name: checked[name] for name in NODE_PARAMETERS if name in checked})  # type: ignore[arg-type]
        if checked.get('readout_mode') == 'force_feedback':
            loop_hz = float(checked.get('loop_rate_hz', PARAMETERS['loop_rate_hz'].default))  # type: ignore[arg-type]
            check_decimation_ratio(loop_hz, settings.output_rate_hz)
        return settings


def check_decimation_ratio(loop_rate_hz: float, output_rate_hz: float) -> int:
    """The force-feedback loop's decimation ratio ``R = round(f_loop / f_out)`` (at least 1).

    Raises
    ------
    ParameterError
        ``R`` above :data:`MAX_DECIMATION_RATIO`: the sinc^N decimator keeps ``N R + 1``
        codes per axis and reads them at every output.
    """
    ratio = max(1, round(loop_rate_hz / output_rate_hz))
    if ratio > MAX_DECIMATION_RATIO:
        raise ParameterError(
            'output_rate_hz',
            f'{output_rate_hz:g} Hz is a decimation ratio loop_rate_hz / output_rate_hz = '
            f'{ratio} above {MAX_DECIMATION_RATIO} (the sinc^N keeps N R + 1 codes per axis '
            f'and reads them at every output): use at least '
            f'{loop_rate_hz / MAX_DECIMATION_RATIO:g} Hz',
        )
    return ratio


def default_values() -> dict[str, Value]:
    """Every parameter at its default, flat."""
    return {name: spec.default for name, spec in PARAMETERS.items()}
