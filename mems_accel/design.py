"""Derived design figures of a sensor: what ``design`` prints, per axis, with units in keys."""

from __future__ import annotations

import math

from . import closed_form
from .constants import AXES, STANDARD_GRAVITY_MPS2
from .model import AxisModel, spring_stiffness_n_per_m
from .params import SensorParams
from .sensor import Sensor

Figure = float | int | str | None


def axis_figures(params: SensorParams, model: AxisModel) -> dict[str, Figure]:
    """The design figures of one axis (keys carry units; None where undefined)."""
    osc = model.oscillator
    zeta = osc.damping_ratio
    wn = osc.natural_frequency_rad_per_s
    wd = osc.damped_frequency_rad_per_s
    geometric = model.stiffness_source == 'geometry'
    return {
        'stiffness_n_per_m': model.stiffness_n_per_m,
        'stiffness_source': model.stiffness_source,
        'beam_bending': model.bending,
        'spring_stiffness_n_per_m': (
            spring_stiffness_n_per_m(params, model.bending) if geometric else None
        ),
        'proof_mass_kg': model.proof_mass_kg,
        'mass_source': model.mass_source,
        'damping_n_s_per_m': model.damping_n_s_per_m,
        'natural_frequency_rad_per_s': wn,
        'natural_frequency_hz': osc.natural_frequency_hz,
        'period_s': 1.0 / osc.natural_frequency_hz,
        'damping_ratio': zeta,
        'quality_factor': osc.quality_factor,
        'regime': osc.regime,
        'damped_frequency_hz': None if wd is None else wd / (2.0 * math.pi),
        'sensitivity_m_per_mps2': model.sensitivity_m_per_mps2,
        'sensitivity_m_per_g': model.sensitivity_m_per_mps2 * STANDARD_GRAVITY_MPS2,
        'step_overshoot_ratio': closed_form.step_overshoot_ratio(zeta),
        'step_peak_time_s': closed_form.step_peak_time_s(wn, zeta),
        'settling_time_2pct_s': closed_form.settling_time_2pct_s(wn, zeta),
        'ramp_lag_s': model.damping_n_s_per_m / model.stiffness_n_per_m,
        'stop_displacement_m': model.stop_m,
        'force_to_stop_n': model.stiffness_n_per_m * model.stop_m,
        'static_contact_acceleration_mps2': model.stop_m / model.sensitivity_m_per_mps2,
        'step_contact_acceleration_mps2': (
            model.stop_m
            / model.sensitivity_m_per_mps2
            / (1.0 + closed_form.step_overshoot_ratio(zeta))
        ),
        'rest_gap_m': model.rest_gap_m,
        'electrode_area_m2': model.electrode_area_m2,
        'rest_capacitance_f': model.rest_capacitance_f,
        'capacitance_sensitivity_f_per_m': model.capacitance_sensitivity_f_per_m,
        'brownian_noise_mps2_per_rthz': model.brownian_noise_mps2_per_rthz,
    }


def design_figures(sensor: Sensor) -> dict[str, dict[str, Figure]]:
    """``{'x': {...}, 'y': {...}, 'z': {...}}``: the JSON of ``design --json``."""
    return {axis: axis_figures(sensor.params, sensor.axes[axis]) for axis in AXES}


def modelling_notes(params: SensorParams) -> list[str]:
    """The modelling choices that move the answer, in words."""
    boundary = {
        'cantilever': 'beams as fixed-free cantilevers, k_beam = 3 E I / L^3 (paper eq. 4); '
        'fixed-guided would be 4x stiffer',
        'guided': "beams fixed-guided, k_beam = 12 E I / L^3 (4x the paper's eq. 4)",
    }[params.beam_boundary]
    topology = {
        'series_of_pairs': 'four springs as two parallel pairs in series (eq. 8): '
        'k = k_spring; all four in parallel would give 4 k_spring',
        'parallel': "four springs in parallel: k = 4 k_spring (the paper's eq. 8 gives k_spring)",
    }[params.spring_topology]
    return [
        boundary,
        topology,
        f'{params.beams_per_spring} beams in series per spring (eq. 5), joints neglected',
        'x, y bend the beams in-plane (I = t w^3/12); z out of plane (I = w t^3/12)',
        'electrode: parallel plate, no fringing; '
        + (
            'area = proof-mass face a^2'
            if params.electrode_area_m2 == 0.0
            else 'area from electrode_area_m2'
        ),
    ]
