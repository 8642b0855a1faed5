"""Per-axis lumped models built from the device parameters, and their derived figures.

The sense axes x and y bend the suspension beams in-plane (``I = t w^3 / 12``); z bends them
out of plane (``I = w t^3 / 12``), which for the paper's beams is 15.2 times softer. All three
share the proof mass ``m = rho a^2 t``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Final, TypeVar

from ..config.params import SensorParams
from ..constants import AXES, BOLTZMANN_J_PER_K, EPSILON_0_F_PER_M
from ..errors import ParameterError
from ..motion.dynamics import FloatArray, Oscillator
from ..motion.inputs import InputSegments
from ..motion.trajectory import AxisState, Stops
from . import differential, electrostatics, gas, geometry

FloatOrArray = TypeVar('FloatOrArray', float, FloatArray)

#: Euler-Bernoulli beams: the length must be at least this many widths and thicknesses.
MIN_SLENDERNESS: Final = 10.0

_BENDING: Final[dict[str, geometry.Bending]] = {
    'x': 'in-plane',
    'y': 'in-plane',
    'z': 'out-of-plane',
}


@dataclass(frozen=True, kw_only=True)
class AxisModel:
    """The lumped model of one sense axis: m x'' + b x' + k x = u, and its readout.

    Attributes
    ----------
    axis
        ``'x'``, ``'y'`` or ``'z'``.
    stiffness_n_per_m, proof_mass_kg, damping_n_s_per_m
        k [N/m], m [kg], b [N s/m].
    rest_gap_m, electrode_area_m2
        Sense gap d0 [m] and electrode area A [m^2] of the parallel plate.
    contact_gap_m
        Gap left at contact [m]: the stops are at ``x = +-(d0 - contact_gap_m)``.
    contact_restitution, contact_sticking_speed_m_per_s
        Rebound speed over impact speed at the stops; impacts slower than the sticking speed
        end on the stop.
    temperature_k
        Temperature for the Brownian noise [K].
    sense_voltage_v
        Bias across the sense gap [V] (:mod:`mems_accel.device.electrostatics`).
    stiffness_source
        ``'geometry'`` or ``'override'``; ``bending``: how the beams bend on this axis.
    damping_source
        ``'direct'``, ``'quality_factor'``, ``'squeeze_film'`` (z: the plate over its
        electrode), ``'lateral_film'`` (x, y: slide film and finger squeeze) or ``'override'``.

    ``stiffness_n_per_m`` is the suspension's; with a sense voltage the dynamics use the
    softer ``k - k_e`` (:attr:`oscillator`) around the operating point ``x_op``.
    """

    axis: str
    stiffness_n_per_m: float
    proof_mass_kg: float
    damping_n_s_per_m: float
    rest_gap_m: float
    contact_gap_m: float
    contact_restitution: float
    contact_sticking_speed_m_per_s: float
    electrode_area_m2: float
    temperature_k: float
    sense_voltage_v: float
    stiffness_source: str
    mass_source: str
    damping_source: str
    bending: geometry.Bending
    sense_topology: str = 'single'

    @property
    def differential(self) -> bool:
        """Two sense electrodes (:mod:`mems_accel.device.differential`)."""
        return self.sense_topology == 'differential'

    @cached_property
    def operating_point(self) -> electrostatics.OperatingPoint:
        """Where the sense voltage holds the mass, and the electrostatic stiffness ``k_e``."""
        solve = (
            differential.operating_point if self.differential else electrostatics.operating_point
        )
        return solve(
            stiffness_n_per_m=self.stiffness_n_per_m,
            rest_gap_m=self.rest_gap_m,
            area_m2=self.electrode_area_m2,
            voltage_v=self.sense_voltage_v,
            stop_gap_m=self.contact_gap_m,
        )

    @cached_property
    def effective_stiffness_n_per_m(self) -> float:
        """``k - k_e(x_op)`` [N/m]: the spring the dynamics see (k itself when pulled in)."""
        return self.stiffness_n_per_m - self.operating_point.stiffness_n_per_m

    @cached_property
    def oscillator(self) -> Oscillator:
        """The linear part (k - k_e, m, b) that :mod:`mems_accel.motion.dynamics` integrates."""
        return Oscillator(
            stiffness_n_per_m=self.effective_stiffness_n_per_m,
            mass_kg=self.proof_mass_kg,
            damping_n_s_per_m=self.damping_n_s_per_m,
        )

    @property
    def rest_state(self) -> AxisState:
        """The state before any command: at rest at ``x_op``, or on the electrode stop."""
        if self.operating_point.pulled_in:
            return AxisState(self.stop_m, 0.0, 1)
        return AxisState(self.operating_point.displacement_m, 0.0)

    def linearization_error(self, displacement_m: float) -> float:
        """How far the linearized electrostatic force is off at ``x``, relative to the spring.

        The exact residual :func:`.electrostatics.linearization_residual`,
        ``k_e / (2 (k - k_e)) [(1 - u)^-2 - 1 - 2 u] / u`` with
        ``u = (x - x_op) / (d0 - x_op)`` (its leading term is the Taylor estimate
        ``(3/2) (k_e / (k - k_e)) u``, low by ``u (1/2 + ...)``). 0 without a sense voltage or
        when pulled in; inf at the electrode. Two plates: ``F = k_e x / (1 - xi^2)^2`` exactly
        (``xi = x / d0``), so the residual is ``(k_e / (k - k_e)) ((1 - xi^2)^-2 - 1)``
        (leading term ``2 (k_e / (k - k_e)) xi^2``).
        """
        point = self.operating_point
        if self.differential:
            if point.pulled_in or not point.stiffness_n_per_m:
                return 0.0
            xi2 = (displacement_m / self.rest_gap_m) ** 2
            if xi2 >= 1.0:
                return math.inf
            ratio = point.stiffness_n_per_m / self.effective_stiffness_n_per_m
            return ratio * (1.0 / (1.0 - xi2) ** 2 - 1.0)
        return electrostatics.linearization_residual(
            point=self.operating_point,
            stiffness_n_per_m=self.stiffness_n_per_m,
            rest_gap_m=self.rest_gap_m,
            displacement_m=displacement_m,
        )

    @cached_property
    def nonlinear(self) -> electrostatics.NonlinearAxis:
        """This axis with the full electrostatic force, where dynamic pull-in is decided.

        Two plates: :class:`.differential.NonlinearPair` (a barrier toward each electrode).
        """
        kind = differential.NonlinearPair if self.differential else electrostatics.NonlinearAxis
        return kind(
            stiffness_n_per_m=self.stiffness_n_per_m,
            mass_kg=self.proof_mass_kg,
            damping_n_s_per_m=self.damping_n_s_per_m,
            rest_gap_m=self.rest_gap_m,
            area_m2=self.electrode_area_m2,
            voltage_v=self.sense_voltage_v,
            stop_m=self.stop_m,
        )

    @cached_property
    def pull_in_step_force_n(self) -> float | None:
        """The smallest command force step from rest at ``x_op`` that pulls the mass in [N].

        Dynamic pull-in on the nonlinear axis (:meth:`.NonlinearAxis.pull_in_step_force_n`),
        net of the bias; None without a sense voltage (the linear model's contact applies)
        or when already pulled in. Two plates: toward electrode 1 from the centre; toward
        electrode 2 it is the same force, negated (the pair is symmetric).
        """
        point = self.operating_point
        if point.pulled_in or not self.sense_voltage_v:
            return None
        return self.nonlinear.pull_in_step_force_n(point.displacement_m)

    def linearization_bound(
        self, displacement_m: float, velocity_m_per_s: float, force_n: float
    ) -> float:
        """A true bound of :meth:`linearization_error` over the motion from ``(x, v)``.

        Under a constant command force [N], the nonlinear motion stays between the turning
        points of its undamped energy (:meth:`.NonlinearAxis.turning_points_m`; damping only
        narrows them), and the residual grows with the distance from ``x_op`` on each side:
        the bound is the residual at the worse turning point. inf when the motion would pass
        the barrier (pull-in); 0 without a sense voltage or when pulled in. Two plates: the
        turning points of the two-plate energy (:class:`.differential.NonlinearPair`), inf
        past either barrier.
        """
        point = self.operating_point
        if point.pulled_in or not point.stiffness_n_per_m:
            return 0.0
        turns = self.nonlinear.turning_points_m(displacement_m, velocity_m_per_s, force_n)
        if turns is None:
            return math.inf
        return max(self.linearization_error(x) for x in (*turns, displacement_m))

    def with_bias(self, segments: InputSegments, start_ns: int) -> InputSegments:
        """``segments`` plus the constant electrostatic force from ``start_ns`` on [N]."""
        bias = self.operating_point.bias_force_n
        if bias == 0.0:
            return segments
        return segments + InputSegments.constant(start_ns, bias)

    @property
    def stop_m(self) -> float:
        """Travel to either stop, ``d0 - contact_gap`` [m]."""
        return self.rest_gap_m - self.contact_gap_m

    @property
    def stops(self) -> Stops:
        """The end stops: travel ``d0 - contact_gap``, restitution, sticking speed, whether
        the sense voltage holds a mass that reached an electrode (:attr:`electrode_holds`;
        two plates: on either stop), and with a sense voltage the dynamic pull-in check
        (:class:`ElectrodePull`; two plates: toward either electrode).

        The open loop's: force feedback keeps its own stop handling
        (:mod:`mems_accel.sensor.loop`).
        """
        point = self.operating_point
        biased = bool(self.sense_voltage_v) and not point.pulled_in
        return Stops(
            self.stop_m,
            self.contact_restitution,
            self.contact_sticking_speed_m_per_s,
            latch=self.electrode_holds,
            barrier=ElectrodePull(self.nonlinear, point.bias_force_n) if biased else None,
            opposite_electrode=self.differential,
        )

    @property
    def electrode_hold_voltage_v(self) -> float:
        """Above this sense voltage a mass on the electrode stays there [V].

        ``eps0 A V^2 / (2 g_c^2) = k (d0 - g_c)``: the pull across the contact gap ``g_c``
        equals the spring at the stop.
        """
        return math.sqrt(
            2.0
            * self.stiffness_n_per_m
            * self.stop_m
            * self.contact_gap_m**2
            / (EPSILON_0_F_PER_M * self.electrode_area_m2)
        )

    @property
    def electrode_holds(self) -> bool:
        """Whether the sense voltage is above :attr:`electrode_hold_voltage_v`."""
        return self.sense_voltage_v > self.electrode_hold_voltage_v

    @cached_property
    def sensitivity_m_per_mps2(self) -> float:
        """Static displacement per acceleration, ``m / (k - k_e) = 1 / w_n^2`` [m/(m/s^2)]
        (kept: the live node reads it at every sample)."""
        return self.proof_mass_kg / self.effective_stiffness_n_per_m

    @property
    def rest_capacitance_f(self) -> float:
        """``C0 = eps0 A / d0`` [F] (eq. 1)."""
        return EPSILON_0_F_PER_M * self.electrode_area_m2 / self.rest_gap_m

    @property
    def capacitance_sensitivity_f_per_m(self) -> float:
        """Slope at rest, ``dC/dx = eps0 A / d0^2`` [F/m]."""
        return EPSILON_0_F_PER_M * self.electrode_area_m2 / self.rest_gap_m**2

    def capacitance_f(self, displacement_m: FloatOrArray) -> FloatOrArray:
        """``C = eps0 A / (d0 - x)`` [F]; x > 0 closes the gap. Needs ``x < d0``."""
        return EPSILON_0_F_PER_M * self.electrode_area_m2 / (self.rest_gap_m - displacement_m)

    def opposite_capacitance_f(self, displacement_m: FloatOrArray) -> FloatOrArray:
        """The second plate of a differential axis, ``C2 = eps0 A / (d0 + x)`` [F]."""
        return EPSILON_0_F_PER_M * self.electrode_area_m2 / (self.rest_gap_m + displacement_m)

    def reading_mps2(self, displacement_m: FloatOrArray) -> FloatOrArray:
        """The statically calibrated acceleration ``w_n^2 (x - x_op)`` [m/s^2].

        ``w_n^2 = (k - k_e) / m``; without a sense voltage ``x_op = 0`` and this is ``(k/m) x``.
        """
        offset = self.operating_point.displacement_m
        return (displacement_m - offset) / self.sensitivity_m_per_mps2

    @property
    def brownian_force_noise_n_per_rthz(self) -> float:
        """Thermomechanical force noise density ``sqrt(4 kB T b)`` [N/sqrt(Hz)]."""
        return math.sqrt(4.0 * BOLTZMANN_J_PER_K * self.temperature_k * self.damping_n_s_per_m)

    @property
    def brownian_noise_mps2_per_rthz(self) -> float:
        """Equivalent acceleration noise density ``sqrt(4 kB T b) / m`` [m/s^2/sqrt(Hz)]."""
        return self.brownian_force_noise_n_per_rthz / self.proof_mass_kg


@dataclass(frozen=True)
class ElectrodePull:
    """Dynamic pull-in for the walker (:class:`~mems_accel.motion.trajectory.ElectrodeBarrier`).

    The walker's input is the linear model's, the command plus the constant
    ``bias_force_n = F_e(x_op) - k_e x_op``; the nonlinear axis takes the command alone.
    The decision is made from the walker's (linear) state at the start of each piece: exact
    for a step from rest (the states agree there), an estimate after a large nonlinear
    excursion. A ramp is judged by its force at the end of the piece.
    """

    axis: electrostatics.NonlinearAxis
    bias_force_n: float

    def landing(
        self, x_m: float, v_m_per_s: float, force_n: float, *, duration_s: float
    ) -> tuple[float, float, int] | None:
        """``(offset_s, impact_speed, side)`` of the nonlinear landing on an electrode, or None.

        Two plates (:class:`.differential.NonlinearPair`): side +1 or -1, whichever stop the
        nonlinear mass reaches first.
        """
        found = self.axis.contact(
            x_m, v_m_per_s, force_n - self.bias_force_n, duration_s=duration_s
        )
        if found is None:
            return None
        return found.offset_s, found.impact_speed_m_per_s, found.side


def build_axes(params: SensorParams) -> dict[str, AxisModel]:
    """The three axis models of a parameter set.

    Raises
    ------
    ParameterError
        Beams too stubby for the beam formula (length below ``MIN_SLENDERNESS`` widths or
        thicknesses), or damping given both directly and as a quality factor.
    """
    for other in ('beam_width_m', 'layer_thickness_m'):
        ratio = params.beam_length_m / getattr(params, other)
        if ratio < MIN_SLENDERNESS:
            raise ParameterError(
                'beam_length_m',
                f'only {ratio:.3g} times {other}; the beam formulas need '
                f'at least {MIN_SLENDERNESS:g} (slender beams)',
            )
    if params.quality_factor > 0.0 and params.damping_n_s_per_m > 0.0:
        raise ParameterError(
            'quality_factor', 'set either quality_factor or damping_n_s_per_m, not both'
        )
    if params.damping_model == 'squeeze_film':
        for name in ('quality_factor', 'damping_n_s_per_m'):
            if getattr(params, name) > 0.0:
                raise ParameterError(
                    name, 'damping_model squeeze_film computes b: leave this at 0 or use direct'
                )
    if params.adc_bits and not params.adc_full_scale_mps2:
        raise ParameterError('adc_bits', 'quantising needs adc_full_scale_mps2 > 0')
    if youngs_modulus_at_pa(params) <= 0.0:
        raise ParameterError(
            'youngs_modulus_tc_per_k',
            f'{params.youngs_modulus_tc_per_k:g} 1/K gives E <= 0 at {params.temperature_k:g} K',
        )
    mass = geometry.proof_mass_kg(
        density_kg_per_m3=params.density_kg_per_m3,
        side_m=params.proof_mass_side_m,
        thickness_m=params.layer_thickness_m,
    )
    area = params.electrode_area_m2 or params.proof_mass_side_m**2
    return {axis: _axis(params, axis, mass, area) for axis in AXES}


def _axis(params: SensorParams, axis: str, mass: float, area: float) -> AxisModel:
    override = getattr(params, axis)
    bending = _BENDING[axis]
    k = suspension_stiffness_n_per_m(params, bending)
    k = k if override.stiffness_n_per_m is None else override.stiffness_n_per_m
    m = mass if override.proof_mass_kg is None else override.proof_mass_kg
    gap = override.rest_gap_m or params.rest_gap_m
    electrode = override.electrode_area_m2 or area
    if params.contact_gap_m >= gap:
        name = f'{axis}.rest_gap_m' if override.rest_gap_m else 'rest_gap_m'
        raise ParameterError(
            name, f'{gap:g} m must exceed contact_gap_m = {params.contact_gap_m:g} m'
        )
    if override.damping_n_s_per_m is not None:
        b, source = override.damping_n_s_per_m, 'override'
    elif params.quality_factor > 0.0:
        b, source = math.sqrt(k * m) / params.quality_factor, 'quality_factor'
    elif params.damping_model == 'squeeze_film':
        point = electrostatics.operating_point(
            stiffness_n_per_m=k,
            rest_gap_m=gap,
            area_m2=electrode,
            voltage_v=params.sense_voltage_v,
            stop_gap_m=params.contact_gap_m,
        )
        film = gap - point.displacement_m  # the film at the operating point (rest gap: 0 V)
        if bending == 'out-of-plane':
            b = squeeze_film_damping(params, gap_m=film, area_m2=electrode)
            source = 'squeeze_film'
        else:
            b = lateral_damping(params, finger_gap_m=film, area_m2=electrode).total_n_s_per_m
            source = 'lateral_film'
    else:
        b, source = params.damping_n_s_per_m, 'direct'
    return AxisModel(
        axis=axis,
        stiffness_n_per_m=k,
        proof_mass_kg=m,
        damping_n_s_per_m=b,
        rest_gap_m=gap,
        contact_gap_m=params.contact_gap_m,
        contact_restitution=params.contact_restitution,
        contact_sticking_speed_m_per_s=params.contact_sticking_speed_m_per_s,
        electrode_area_m2=electrode,
        temperature_k=params.temperature_k,
        sense_voltage_v=params.sense_voltage_v,
        stiffness_source='geometry' if override.stiffness_n_per_m is None else 'override',
        mass_source='geometry' if override.proof_mass_kg is None else 'override',
        damping_source=source,
        bending=bending,
        sense_topology=params.sense_topology,
    )


def youngs_modulus_at_pa(params: SensorParams) -> float:
    """``E(T) = E (1 + tc (T - 300 K))`` [Pa]: Young's modulus at ``temperature_k``."""
    delta = params.temperature_k - gas.REFERENCE_TEMPERATURE_K
    return params.youngs_modulus_pa * (1.0 + params.youngs_modulus_tc_per_k * delta)


def gas_viscosity_at_pa_s(params: SensorParams) -> float:
    """The gas viscosity at ``temperature_k`` (Sutherland, :func:`.gas.viscosity_pa_s`) [Pa s]."""
    return gas.viscosity_pa_s(params.gas_viscosity_pa_s, params.temperature_k)


def gas_film(
    params: SensorParams, *, gap_m: float, flow: gas.Flow = 'squeeze'
) -> tuple[float, float]:
    """Knudsen number and slip viscosity [Pa s] of the gas in a gap [m] (:mod:`.gas`).

    The gas is at ``ambient_pressure_pa`` and ``temperature_k``, with Veijola's slip
    correction for a squeeze film or Veijola and Turowski's for a slide film.
    """
    knudsen = gas.knudsen_number(
        mean_free_path_m=params.gas_mean_free_path_m,
        pressure_pa=params.ambient_pressure_pa,
        gap_m=gap_m,
        temperature_k=params.temperature_k,
    )
    mu = gas_viscosity_at_pa_s(params)
    if flow == 'slide':
        return knudsen, gas.couette_viscosity_pa_s(mu, knudsen)
    return knudsen, gas.effective_viscosity_pa_s(mu, knudsen)


def squeeze_film_damping(params: SensorParams, *, gap_m: float, area_m2: float) -> float:
    """Squeeze-film b of a square electrode plate of ``area_m2`` at ``gap_m`` [N s/m]."""
    side = math.sqrt(area_m2)
    return gas.squeeze_film_damping_n_s_per_m(
        viscosity_pa_s=gas_film(params, gap_m=gap_m)[1], width_m=side, length_m=side, gap_m=gap_m
    )


@dataclass(frozen=True)
class LateralDamping:
    """The gas damping of in-plane motion (x, y) and its two parts [N s/m].

    ``slide_n_s_per_m``: the Couette film under the proof mass, ``mu_eff a^2 / h_s``
    (``h_s = substrate_gap_m``); ``fingers_n_s_per_m``: the squeeze films of the sense
    fingers, sidewalls of height ``h_f`` and total overlap length ``A / h_f`` closing the gap
    ``g``, in the long-strip limit ``mu_eff (A / h_f) h_f^3 / g^3`` (beta = 1, high by
    ``0.63 h_f / L_f`` for fingers of length ``L_f``: 1 % at 50 um).
    """

    slide_n_s_per_m: float
    fingers_n_s_per_m: float

    @property
    def total_n_s_per_m(self) -> float:
        """``b = b_slide + b_fingers`` [N s/m]."""
        return self.slide_n_s_per_m + self.fingers_n_s_per_m


def lateral_damping(
    params: SensorParams, *, finger_gap_m: float, area_m2: float
) -> LateralDamping:
    """In-plane gas damping: slide film under the mass plus the fingers' squeeze films.

    ``finger_gap_m`` is the fingers' gap at the operating point, ``area_m2`` their sidewall
    area (the axis's electrode area).
    """
    plate = params.proof_mass_side_m**2
    slide = gas.slide_film_damping_n_s_per_m(
        viscosity_pa_s=gas_film(params, gap_m=params.substrate_gap_m, flow='slide')[1],
        area_m2=plate,
        gap_m=params.substrate_gap_m,
    )
    height = params.finger_height_m or params.layer_thickness_m
    fingers = gas.squeeze_film_damping_n_s_per_m(
        viscosity_pa_s=gas_film(params, gap_m=finger_gap_m)[1],
        width_m=height,
        length_m=max(area_m2 / height, height),
        gap_m=finger_gap_m,
    )
    return LateralDamping(slide, fingers)


def suspension_stiffness_n_per_m(params: SensorParams, bending: geometry.Bending) -> float:
    """Suspension stiffness from geometry for one bending direction [N/m] (eqs. 4-8)."""
    k_spring = spring_stiffness_n_per_m(params, bending)
    return geometry.suspension_stiffness_n_per_m((k_spring,) * 4, params.spring_topology)


def spring_stiffness_n_per_m(params: SensorParams, bending: geometry.Bending) -> float:
    """One spring of ``beams_per_spring`` beams [N/m] (eq. 5)."""
    inertia = geometry.second_moment_m4(
        width_m=params.beam_width_m, thickness_m=params.layer_thickness_m, bending=bending
    )
    k_beam = geometry.beam_stiffness_n_per_m(
        youngs_modulus_pa=youngs_modulus_at_pa(params),
        second_moment=inertia,
        length_m=params.beam_length_m,
        boundary=params.beam_boundary,
    )
    return geometry.spring_stiffness_n_per_m(k_beam, params.beams_per_spring)
