"""The figures the docs quote are what the code computes: a registry of quoted figures.

Each entry names a document and a function that computes, from the code, the sentence the
document quotes (its numbers formatted as the document rounds them). The test looks for that
sentence in the document with its whitespace normalised (the docs wrap lines anywhere). A
figure that changes must change its document in the same commit, or this fails and shows
the sentence as it is now.

Rounding: ``sig2`` is 2 significant digits in scientific notation (``8.7e-4``), ``g3`` 3
significant digits (``0.0418``); a bound ("within X") is the measured largest error over the
stated inputs to 2 significant digits.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import doc_figures
import numpy as np
import pytest
from support import REPO

from mems_accel import Commands, Sensor
from mems_accel.analysis import closed_form
from mems_accel.analysis.design import (
    axis_figures,
    design_figures,
    kalibr_yaml,
    loop_figures,
    monte_carlo,
    topology_figures,
)
from mems_accel.analysis.runs import LOOP_SETTLED, MATCH_TOLERANCE
from mems_accel.config.params import MAX_OUTPUT_RATE_HZ, MAX_WAKE_RATE_HZ, SensorParams
from mems_accel.constants import STANDARD_GRAVITY_MPS2
from mems_accel.device import gas, geometry
from mems_accel.device.model import AxisModel
from mems_accel.readout import sigma_delta as sd
from mems_accel.sensor.grid import MAX_CATCH_UP_S
from mems_accel.sensor.health import LINEARIZATION_LIMIT

LOOP = {'sense_topology': 'differential', 'readout_mode': 'force_feedback'}
MS = 1_000_000
STEP = 'pull_in_step_acceleration_mps2'
STATIC = 'pull_in_acceleration_mps2'


def sig2(value: float) -> str:
    """``8.7e-4``: 2 significant digits, the exponent without padding."""
    mantissa, exponent = f'{value:.1e}'.split('e')
    return f'{mantissa}e{int(exponent)}'


def g3(value: float) -> str:
    return f'{value:.3g}'


def _figure(values: dict[str, object], axis: str, key: str) -> float:
    figure = _axis(axis, **values)[key]
    assert isinstance(figure, float), (key, figure)
    return figure


def plate_factor() -> str:
    return f'`b = {gas.plate_shape_factor(1.0):.5f} mu_eff A^2 / g^3`'


def squeeze_numbers() -> str:
    def sigma(**values: object) -> float:
        return _figure({'damping_model': 'squeeze_film', **values}, 'z', 'squeeze_number_at_f_n')

    atm, kpa = sigma(), sigma(ambient_pressure_pa=1000.0)
    narrow = sigma(rest_gap_m=1.5e-7)
    return (
        f'On z it is {atm:.2g} at 1 atm and {g3(kpa)} at 1 kPa: the film damps. '
        f'Near 1 and above it would also spring, which is not modelled: above 1 `design` '
        f'notes `outside the model` (z is at {g3(narrow)} with `rest_gap_m=1.5e-7`).'
    )


def single_pull_in() -> str:
    def steps(damping: float) -> str:
        base = {'damping_n_s_per_m': damping}
        v_pi = Sensor.from_values(base).axes['x'].operating_point.pull_in_voltage_v
        return '/'.join(
            f'{_figure({**base, "sense_voltage_v": r * v_pi}, "x", STEP):.0f}'
            for r in (0.1, 0.5, 0.9)
        )

    return (
        f'On the x axis at 0.1/0.5/0.9 V_PI it is {steps(0.0)} m/s^2 undamped and '
        f'{steps(1e-6)} m/s^2 at b = 1e-6.'
    )


def pair_pull_in_table() -> tuple[str, ...]:
    pair = {'sense_topology': 'differential'}
    v_c = Sensor.from_values(pair).axes['x'].operating_point.pull_in_voltage_v
    rows = []
    for ratio in (0.2, 0.5, 0.8):
        cells = [
            _figure(
                {**pair, 'damping_n_s_per_m': b, 'sense_voltage_v': ratio * v_c},
                'x',
                STEP,
            )
            for b in (0.0, 1e-7, 1e-6)
        ]
        static = _figure(
            {**pair, 'sense_voltage_v': ratio * v_c}, 'x', 'pull_in_acceleration_mps2'
        )
        cells.append(static)
        rows.append(f'| {ratio:g} | ' + ' | '.join(f'{c:.0f}' for c in cells) + ' |')
    return (f'(V_c = {v_c:.3f} V)', *rows)


def kalibr_density() -> str:
    values = {'brownian_noise': True, 'damping_n_s_per_m': 1e-6, 'output_rate_hz': 200.0}
    sensor = Sensor.from_values(values)
    (written,) = re.findall(
        r'^accelerometer_noise_density: (\S+)$', kalibr_yaml(sensor, rate_hz=200.0), re.M
    )
    in_band = max(m.brownian_noise_mps2_per_rthz for m in sensor.axes.values()) / math.sqrt(2)
    return (
        f'output_rate_hz=200` writes {g3(float(written))}, '
        f'{float(written) / in_band:.2g} times the in-band {g3(in_band)}.'
    )


def _dc_errors(fractions: tuple[float, ...]) -> tuple[float, float]:
    """The largest |mean of 50 outputs - input| and |output - input| over the fractions of
    full scale (x, -y, z at once), in full scale: from rest, 1 kHz, outputs 10 to 59."""
    sensor = Sensor.from_values(LOOP)
    full = sd.LoopSettings.of(sensor.params).range_mps2(sensor.axes['x'])
    stamps = np.arange(0, 60 * MS, MS)
    means, singles = [], []
    for fraction in fractions:
        a = np.array([fraction, -fraction, fraction]) * full
        commands = Commands(stamps_ns=[0], values=[a])
        settled = sensor.simulate(stamps, accel_mps2=commands).acceleration_mps2[10:]
        means.append(float(np.abs(settled.mean(axis=0) - a).max()) / full)
        singles.append(float(np.abs(settled - a).max()) / full)
    return max(means), max(singles)


def dc_transfer() -> str:
    mean_03, single_03 = _dc_errors((0.3,))
    mean_mid, single_mid = _dc_errors((0.2, 0.3, 0.5, 0.7, 0.95))
    mean_low, single_low = _dc_errors((0.001, 0.003, 0.01, 0.03))
    return (
        f'At 0.3 of full scale the mean of 50 outputs is the input within {sig2(mean_03)} of '
        f'full scale, every output within {sig2(single_03)}; over 0.2-0.95 of full scale '
        f'within {sig2(mean_mid)} and {sig2(single_mid)}. Small inputs settle into patterns '
        f'longer than the sinc^3: at 0.001-0.03 of full scale the mean is within '
        f'{sig2(mean_low)} and every output within {sig2(single_low)}.'
    )


def loop_quantization_noise() -> str:
    def noise(levels: int) -> tuple[str, str]:
        figures = design_figures(Sensor.from_values({**LOOP, 'loop_quantizer_levels': levels}))
        key = 'loop_quantization_noise_mps2_per_rthz'
        return sig2(float(figures['x'][key])), sig2(float(figures['z'][key]))  # type: ignore[arg-type]

    (x2, z2), (x17, z17) = noise(2), noise(17)
    return (
        f'At 1 MHz and a 1 kHz output it is {x2} m/s^2/rtHz on x and {z2} on z undamped '
        f'(with L = 17: {x17} and {z17};'
    )


def loop_in_band_noise() -> str:
    """physics.md's in-band noise of the bit stream against the quantizer's levels (x, 1 MHz,
    the Welch spectrum up to 500 Hz of in_band_noise_mps2_per_rthz's busy input)."""
    from mems_accel.analysis.loop_noise import in_band_noise_mps2_per_rthz

    def noise(levels: int) -> str:
        sensor = Sensor.from_values({**LOOP, 'loop_quantizer_levels': levels})
        settings = sd.LoopSettings.of(sensor.params)
        return sig2(in_band_noise_mps2_per_rthz(sensor.axes['x'], settings, output_rate_hz=1e3))

    return (
        f'{noise(2)} m/s^2/rtHz at L = 2, {noise(17)} at 17, {noise(65)} at 65, '
        f'{noise(255)} at 255'
    )


def loop_step_100() -> tuple[Quote, ...]:
    """physics.md's 100 m/s^2 step on x at 2 ms (an output instant) from rest, 10 ms: the
    loop's three outputs after it and the mass's largest |x| (every 10 us); the open loop's
    1 kHz reading over the 8 outputs after the step."""
    onset, end = 2 * MS, 10 * MS
    step = Commands(stamps_ns=[onset], values=[[100.0, 0.0, 0.0]])
    outputs = np.arange(0, end + 1, MS)
    loop = Sensor.from_values(LOOP)
    reading = loop.simulate(outputs, accel_mps2=step).acceleration_mps2[:, 0]
    after = reading[outputs > onset]
    fine = np.arange(0, end + 1, 10_000)
    held = float(np.abs(loop.simulate(fine, accel_mps2=step).displacement_m[:, 0]).max())
    opened = Sensor.from_values({'sense_topology': 'differential'}).simulate(
        outputs, accel_mps2=step
    )
    open_after = opened.acceleration_mps2[outputs > onset, 0]
    return (
        Near(f'{after[0]:.1f}, {after[1]:.1f}, {after[2]:.2f} m/s^2', 'three outputs after it'),
        Near(f'within {held * 1e9:.2g} nm', 'mass held'),
        Near(
            f'between {open_after.min():.0f} and {open_after.max():.0f} m/s^2 over the '
            f'{open_after.size} outputs',
            '1 kHz reading',
        ),
    )


def plate_rectification() -> tuple[Quote, ...]:
    """delta_velocity.md's one-plate shift against the second-order prediction: the suite's
    own solve_ivp run (test/core/test_rectification.py's helper, 0.8 V_PI, 3 % of the gap)."""
    import importlib.util

    from mems_accel.device.rectification import vre_coefficient_per_mps2, vre_displacement_m

    path = REPO / 'test/core/test_rectification.py'
    spec = importlib.util.spec_from_file_location('rectification_run', path)
    assert spec is not None and spec.loader is not None
    run = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(run)
    model = run._axis('single')
    shift, mean_square, vibration = run._rectified(model)
    above = shift / vre_displacement_m(model, mean_square) - 1.0
    k, m = model.effective_stiffness_n_per_m, model.proof_mass_kg
    reading = k / m * shift / (vre_coefficient_per_mps2(model) * vibration) - 1.0
    return (
        Near(f'{100 * above:.1f} % above the prediction', 'One plate'),
        Near(f'{100 * reading:.1f} % above', 'coefficient times the'),
    )


@dataclass(frozen=True)
class Near:
    """A figure the document quotes beside some words: ``figure`` as written, each of
    ``words`` within :data:`WINDOW` characters of it (case-insensitive, whitespace
    normalised). Sturdier than a sentence when the prose around the figure is reworded."""

    figure: str
    words: tuple[str, ...]

    def __init__(self, figure: str, *words: str) -> None:
        object.__setattr__(self, 'figure', figure)
        object.__setattr__(self, 'words', words)

    def found_in(self, text: str) -> bool:
        low = text.lower()
        figure = _normalised(self.figure).lower()
        for match in re.finditer(re.escape(figure), low):
            around = low[max(0, match.start() - WINDOW) : match.end() + WINDOW]
            if _bounded(low, match.start(), match.end()) and all(
                _normalised(word).lower() in around for word in self.words
            ):
                return True
        return False


#: How far from a figure [characters] the words that identify it may be.
WINDOW = 160
Quote = str | Near


def _bounded(text: str, start: int, end: int) -> bool:
    """Not part of a longer number: ``10 nm`` is not inside ``110 nm`` or ``0.10 nm``."""
    before = text[start - 1] if start else ' '
    after = text[end] if end < len(text) else ' '
    return not (before.isdigit() or before == '.') and not (
        after.isalnum() or (after == '.' and end + 1 < len(text) and text[end + 1].isdigit())
    )


def sci(value: float, digits: int = 1) -> str:
    """``1e-3``, ``2.9e-9``: ``digits`` significant digits, the exponent without padding."""
    mantissa, exponent = f'{value:.{digits - 1}e}'.split('e')
    return f'{mantissa}e{int(exponent)}'


def _axis(axis: str, **values: object) -> dict[str, float]:
    """``design --json``'s figures of one axis (only that axis computed: the dynamic pull-in
    figures cost a search each)."""
    sensor = Sensor.from_values(values)
    model = sensor.axes[axis]
    figures = {
        **axis_figures(sensor.params, model),
        **loop_figures(sensor.params, model, rate_hz=1000.0),
    }
    return cast('dict[str, float]', figures)  # the tests read only the numeric ones


def _x(**values: object) -> dict[str, float]:
    return _axis('x', **values)


def _z(**values: object) -> dict[str, float]:
    return _axis('z', **values)


def _loop_range_mps2() -> float:
    """The loop's range ``F_fb / m`` on x with the default loop (design's
    ``loop_range_mps2``, without the loop's noise estimate that design also runs)."""
    sensor = Sensor.from_values(LOOP)
    return sd.LoopSettings.of(sensor.params).range_mps2(sensor.axes['x'])


def _khz(hz: float) -> str:
    return f'{hz / 1e3:.3g} kHz'


def readme_device() -> tuple[Quote, ...]:
    x = design_figures(Sensor.from_values({}))['x']
    air = design_figures(Sensor.from_values({'damping_n_s_per_m': 1e-6}))['x']
    f_n = float(x['natural_frequency_hz'])  # type: ignore[arg-type]
    overshoot = closed_form.step_overshoot_ratio(0.0)
    return (
        f'k = {g3(x["stiffness_n_per_m"])} N/m, m = {x["proof_mass_kg"]:.3g} kg, '  # type: ignore[arg-type]
        f'f_n = {x["natural_frequency_hz"]:.0f} Hz, zeta = {x["damping_ratio"]:g}',
        f'in air: zeta = {air["damping_ratio"]:.3f}, Q = {air["quality_factor"]:.3f}',
        f'(range +-{_loop_range_mps2():.0f} m/s^2)',
        f'oscillation at {x["natural_frequency_hz"]:.0f} Hz',
        Near(f'{100 * overshoot:.0f} %', 'permanent', 'oscillation'),
        Near(_khz(f_n), 'oscillation'),
        Near(f'+{STANDARD_GRAVITY_MPS2:.2f} m/s^2', 'level die'),
        Near(sci(MATCH_TOLERANCE), "analyze's own tolerance", 'static deflection'),
    )


@pytest.fixture(scope='module')
def loop_step(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    """The README's closed-loop tour, in process: the default step scenario replayed in
    force feedback and analysed (about 1 s of model time at 1 MHz)."""
    from mems_accel.analysis.runs import analyze, load_run
    from mems_accel.cli import replay, scenario

    root = tmp_path_factory.mktemp('loop_step')
    step, bag = root / 'step', root / 'step_ff'
    assert scenario.main(['step', '--out', str(step)]) == 0
    flags = ['--set', 'sense_topology=differential', '--set', 'readout_mode=force_feedback']
    assert replay.main([str(step), '--out', str(bag), *flags]) == 0
    return dict(analyze(load_run(bag))['x'])


def readme_loop_step(found: dict[str, object]) -> tuple[Quote, ...]:
    held, peak = found['loop_held_displacement_m'], found['open_loop_peak_closed_form_m']
    settling = found['reading_settling_time_s']
    assert isinstance(held, float) and isinstance(peak, float) and isinstance(settling, float)
    return (
        Near(f'{held * 1e9:.2g} nm', 'holds the mass'),
        Near(f'{peak * 1e9:.0f} nm', 'open loop peaks'),
        Near(f'{settling * 1e3:.2g} ms', 'after the step'),
        Near(sci(LOOP_SETTLED), "loop's range"),
    )


def physics_loop_verdict(found: dict[str, object]) -> tuple[Quote, ...]:
    held, peak = found['loop_held_displacement_m'], found['open_loop_peak_closed_form_m']
    settling, error = found['reading_settling_time_s'], found['reading_error_settled_mps2']
    full, sampled = found['loop_range_mps2'], found['max_abs_displacement_m']
    assert isinstance(sampled, float)
    assert isinstance(held, float) and isinstance(peak, float) and isinstance(error, float)
    assert isinstance(settling, float) and isinstance(full, float)
    return (
        f'holds the mass within {held:.3g} m (open loop: peak {peak:.3g} m); from '
        f'{1e3 * settling:.3g} ms after the step the reading matches the command to '
        f'{error:.2g} m/s^2, within {sci(LOOP_SETTLED)} of the range F_fb/m {full:.0f} m/s^2',
        Near(f'({sci(sampled, 2)} m', '1 kHz outputs'),
    )


def physics_device() -> tuple[Quote, ...]:
    """The paper's model table and the figures around it (default parameters, axis x)."""
    params = SensorParams.from_values({})
    x, z = _x(), _z()
    second = geometry.second_moment_m4(
        width_m=params.beam_width_m, thickness_m=params.layer_thickness_m, bending='in-plane'
    )
    beam = geometry.beam_stiffness_n_per_m(
        youngs_modulus_pa=params.youngs_modulus_pa,
        second_moment=second,
        length_m=params.beam_length_m,
    )
    air = _x(damping_n_s_per_m=1e-6)
    stop = x['stop_displacement_m']
    pair = Sensor.from_values({'sense_topology': 'differential'}).axes['z']
    pair_z = pair.operating_point.pull_in_voltage_v
    full = _loop_range_mps2()
    return (
        f'| {second:.5g} m^4 |',
        f'| {beam:.3g} N/m |',
        f'(eq. 5) | {x["spring_stiffness_n_per_m"]:.3g} N/m |',
        f'(eq. 16) | {x["proof_mass_kg"]:.4g} kg |',
        f'| {x["natural_frequency_hz"]:.1f} Hz |',
        f'| {x["sensitivity_m_per_mps2"]:.4g} m per m/s^2 |',
        f'| {x["rest_capacitance_f"] * 1e15:.2f} fF |',
        f'{sci(air["brownian_noise_mps2_per_rthz"], 3)} m/s^2/rtHz at b = 1e-6',
        f'{x["stiffness_n_per_m"] / z["stiffness_n_per_m"]:.1f} times softer',
        f'step of {x["step_contact_acceleration_mps2"]:.0f} m/s^2 '
        f'({stop / 2 * 1e6:.3f} um static)',
        f'= {stop * 1e6:.2f} um',
        f'{z["step_contact_acceleration_mps2"]:.0f} m/s^2 on the softer z',
        Near(f'{x["pull_in_voltage_v"]:.3f} V on x', 'Pull-in at'),
        Near(f'{z["pull_in_voltage_v"]:.3f} V on z', 'paper device'),
        Near(f'{x["electrode_hold_voltage_v"] * 1e3:.1f} mV', 'beats the spring'),
        Near(f'{_x(temperature_k=250.0)["natural_frequency_hz"]:.1f} Hz at', '250 K'),
        Near(f'{_x(temperature_k=400.0)["natural_frequency_hz"]:.1f} Hz at', '400 K'),
        Near(f'{x["natural_frequency_tc_ppm_per_k"]:.0f} ppm/K', 'natural_frequency_tc'),
        Near(f'{air["thermal_displacement_rms_m"] * 1e9:.2f} nm rms', 'b = 1e-6'),
        Near(f'{sci(air["brownian_noise_mps2_per_rthz"], 2)}', '630 ug'),
        Near(f'{air["thermal_reading_rms_mps2"]:.2g} m/s^2 rms', 'full band'),
        Near(f'{_khz(x["natural_frequency_hz"])} ringing aliases', '342 Hz'),
        Near(
            f'{closed_form.aliased_frequency_hz(x["natural_frequency_hz"], 1e3):.0f} Hz at 1 kHz'
        ),
        Near(f'{100 * _x(readout_filter="integrate_dump")["readout_gain_at_f_n"]:.2g} %', 'alias'),
        Near(f'the {x["natural_frequency_hz"]:.0f} Hz ringing', '342 Hz'),
        Near(f'z ({_khz(z["natural_frequency_hz"])})', 'on x'),
        Near(f'{pair_z:.3f} V on z', 'V on x and y'),
        Near(
            f'+-{full:.0f} m/s^2 ({full / STANDARD_GRAVITY_MPS2:.0f} g)',
            'Range',
        ),
    )


def physics_settling_and_gas() -> tuple[Quote, ...]:
    """Settling times against the rule of thumb (axis x's w_n), and the gas films."""
    air = _x(damping_n_s_per_m=1e-6)
    w_n = air['natural_frequency_rad_per_s']

    def settle(zeta: float) -> str:
        exact = closed_form.settling_time_2pct_s(w_n, zeta)
        assert exact is not None
        return f'{exact * 1e6:.1f} us' if exact < 1e-3 else f'{exact * 1e3:.2f} ms'

    def rule(zeta: float) -> str:
        return f'{4.0 / (zeta * w_n) * 1e6:.3g} us'

    def plate(pressure_pa: float) -> dict[str, float]:
        return _z(damping_model='squeeze_film', ambient_pressure_pa=pressure_pa)

    atm, kpa, hundred = plate(101325.0), plate(1000.0), plate(100.0)
    films = _x(damping_model='squeeze_film')
    zeta = air['damping_ratio']
    return (
        f'At b = 1e-6 (zeta {zeta:.3f}) it is {settle(zeta)}, where the rule of thumb',
        Near(f'says {rule(zeta)}', 'rule of thumb'),
        f'At zeta 1.35 it is {settle(1.35)} (the rule says {rule(1.35)})',
        f'at zeta 47 it is {settle(47.0)} (the rule says {rule(47.0)})',
        f'b = {sci(atm["damping_n_s_per_m"], 2)} N s/m at 1 atm (zeta {atm["damping_ratio"]:.0f} '
        'on the soft z)',
        f'{sci(kpa["damping_n_s_per_m"], 2)} at 1 kPa, {sci(hundred["damping_n_s_per_m"], 2)} '
        'at 100 Pa',
        f'{sci(films["slide_film_damping_n_s_per_m"], 3)} + '
        f'{sci(films["finger_damping_n_s_per_m"], 3)} = '
        f'{sci(films["damping_n_s_per_m"], 3)} N s/m (zeta {films["damping_ratio"]:.2g})',
    )


def physics_more() -> tuple[Quote, ...]:
    """Gas films against pressure, bias and height; electrostatics; the loop; noise."""
    from scipy.optimize import brentq

    def axis(name: str, **values: object) -> AxisModel:
        return Sensor.from_values(values).axes[name]

    def plate_b(pressure_pa: float, **values: object) -> float:
        film = {'damping_model': 'squeeze_film', 'ambient_pressure_pa': pressure_pa}
        return axis('z', **film, **values).damping_n_s_per_m

    v_z = axis('z').operating_point.pull_in_voltage_v
    biased = axis('z', sense_voltage_v=0.9 * v_z)
    gap = 1.0 - biased.operating_point.displacement_m / biased.rest_gap_m
    atm, kpa = (plate_b(p, sense_voltage_v=0.9 * v_z) / plate_b(p) for p in (101325.0, 1e3))
    air_pa = brentq(lambda p: plate_b(p) - 1e-6, 10.0, 1e5)
    film = {'damping_model': 'squeeze_film'}
    height_m = brentq(
        lambda h: axis('x', **film, finger_height_m=h).damping_n_s_per_m - 1e-6, 1e-7, 5e-5
    )
    knudsen = _z(**film)['knudsen_number']
    fit_pa = 101325.0 * knudsen / gas.VEIJOLA_MAX_KNUDSEN  # Kn goes as 1 / p
    v_x = axis('x').operating_point.pull_in_voltage_v
    soft = axis('x', sense_voltage_v=0.7 * v_x).oscillator.natural_frequency_hz
    pair = Sensor.from_values({'sense_topology': 'differential', 'sense_voltage_v': 0.5})
    static = topology_figures(pair.params, pair.axes['x'])['pull_in_acceleration_mps2']
    loop = Sensor.from_values(LOOP)
    settings = sd.LoopSettings.of(loop.params)
    delay_s = settings.cic_order * (settings.ratio(1e3) - 1) / 2.0 / settings.rate_hz
    x = _x()
    flicker = design_figures(Sensor.from_values({'bias_instability_mps2': 1e-3}))['x']
    air = _x(damping_n_s_per_m=1e-6)
    folded = air['thermal_reading_rms_mps2'] / math.sqrt(500.0)  # the whole band in 0-500 Hz
    assert isinstance(static, float)
    return (
        Near(f'about {float(f"{air_pa:.2g}"):.0f} Pa', "paper's air value"),
        f'operating gap is {gap:.3f} d0 and b is {atm:.2f}x the rest-gap value at 1 atm, '
        f'{kpa:.2f}x at 1 kPa',
        Near(f'about {height_m * 1e6:.1f} um tall', 'fingers'),
        Near(f'p >= {fit_pa:.2g} Pa', 'Kn <='),
        Near(f'f_n = {soft:.0f} Hz', '0.7 V_PI'),
        Near(f'{static:.0f} m/s^2 on x at 0.5 V', 'static pull-in of the biased pair'),
        Near(f'1 V: {sci(settings.feedback_force_n(loop.axes["x"]), 4)} N', 'F_fb'),
        Near(f'group delay {delay_s * 1e3:.2g} ms', 'sinc^3'),
        Near(f'{2 * 100.0 * x["sensitivity_m_per_mps2"] * 1e9:.0f} nm forever', 'rings'),
        Near(f'{_z(**film)["brownian_noise_mps2_per_rthz"]:.2g} m/s^2/rtHz', 'Brownian floor'),
        Near(
            f'{flicker["flicker_band_low_s"]:.2g} s to {flicker["flicker_band_high_s"]:.0f} s',  # type: ignore[str-format]
            'design` prints the band',
        ),
        Near(f'({folded:.2g} m/s^2/rtHz', 'folds into'),
        Near(f'{folded / air["brownian_noise_mps2_per_rthz"]:.0f}x the physics', 'folds into'),
    )


def tools_more() -> tuple[Quote, ...]:
    undamped = closed_form.step_overshoot_ratio(0.0)
    return (
        Near(f'lag {_x()["ramp_lag_s"] * 1e6:.1f} us undamped', 'ramps'),
        Near(f'between 0 and {1.0 + undamped:.0f}x the command', 'Imu reading'),
    )


@pytest.fixture(scope='module')
def burns(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    """tools.md's burns: a 0.5 s thruster_pulses scenario replayed at 1e4 Hz, analysed."""
    from mems_accel.analysis.runs import analyze, load_run
    from mems_accel.cli import replay, scenario

    root = tmp_path_factory.mktemp('burns')
    pulses, bag = root / 'pulses', root / 'pulses_1e4'
    assert scenario.main(['thruster_pulses', '--out', str(pulses), '--duration', '0.5']) == 0
    assert replay.main([str(pulses), '--out', str(bag), '--rate', '1e4']) == 0
    return dict(analyze(load_run(bag))['x'])


def tools_burns(found: dict[str, object]) -> tuple[Quote, ...]:
    commanded = found['burn_delta_v_commanded_mean_m_per_s']
    error = found['burn_delta_v_max_abs_error_m_per_s']
    assert isinstance(commanded, float) and isinstance(error, float)
    return (
        f'has {found["burns"]} burns of {commanded:.4g} m/s commanded each, and the largest '
        f'error is {sci(error, 2)} m/s',
    )


@pytest.fixture(scope='module')
def vibration(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    """tools.md's VRE row: a 1 s launch_vibration scenario at 5000 Hz, replayed at its rate
    with b = 1e-6 and 0.8 V, analysed (test_analyze_increments' run)."""
    from mems_accel.analysis.runs import analyze, load_run
    from mems_accel.cli import replay, scenario

    root = tmp_path_factory.mktemp('vibration')
    shaken, bag = root / 'vibration', root / 'out'
    made = ['launch_vibration', '--out', str(shaken), '--duration', '1', '--rate-hz', '5000']
    assert scenario.main(made) == 0
    settings = ['--set', 'damping_n_s_per_m=1e-6', '--set', 'sense_voltage_v=0.8']
    assert replay.main([str(shaken), '--out', str(bag), '--rate', '5000', *settings]) == 0
    return dict(analyze(load_run(bag))['x'])


def tools_vre(found: dict[str, object]) -> tuple[Quote, ...]:
    vre, error = found['vre_mps2'], found['vre_standard_error_mps2']
    predicted = found['vre_predicted_mps2']
    assert isinstance(vre, float) and isinstance(error, float) and isinstance(predicted, float)
    return (
        f'at 5000 Hz replayed at its rate: {vre:.1g} +- {error:.2g} m/s^2), and the prediction '
        f'({predicted:.2g} m/s^2 there)',
    )


def node_gravity() -> tuple[Quote, ...]:
    x, z = _x(), _z()
    sag = z['proof_mass_kg'] * STANDARD_GRAVITY_MPS2 / z['stiffness_n_per_m']
    return (
        Near(f'+{STANDARD_GRAVITY_MPS2:.2f} m/s^2', 'at rest reads'),
        Near(f'{sag * 1e9:.0f} nm', 'sags'),
        Near(f'{z["stop_displacement_m"] * 1e6:.2f} um', 'travel'),
        Near(f'{z["natural_frequency_hz"]:.0f} Hz', 'rings'),
        Near(f'{x["stiffness_n_per_m"] / z["stiffness_n_per_m"]:.0f}x', 'softer'),
        Near(f'{z["natural_frequency_hz"]:.0f} Hz', 'against'),
        Near(f'{x["natural_frequency_hz"]:.0f} Hz', 'against'),
        Near(f'{100 * LINEARIZATION_LIMIT:.0f} %', 'linearization error'),
    )


def node_wakes() -> tuple[Quote, ...]:
    """node.md's wake limit, catch-up bound and output rate range, from the constants."""
    return (
        f'but at most `max_wake_rate_hz` times a second\n  (default {MAX_WAKE_RATE_HZ:.0f})',
        f'More than {MAX_CATCH_UP_S:g} s behind, the grid restarts at now',
        f'`output_rate_hz` stops at {MAX_OUTPUT_RATE_HZ / 1e3:g} kHz.',
    )


def simulators_rings() -> tuple[Quote, ...]:
    x, z = _x(), _z()
    return (
        Near(f'{x["natural_frequency_hz"]:.0f} Hz', 'rings', '(x, y)'),
        Near(f'{z["natural_frequency_hz"]:.0f} Hz', 'rings', '(z)'),
    )


def delta_velocity_sums() -> tuple[Quote, ...]:
    values = {**LOOP, 'loop_rate_hz': 2.5e5}
    stamps = np.arange(0, 300 * MS + 1, MS, dtype=np.int64)
    step = Commands([10 * MS], [(0.0, 0.0, 100.0)])
    totals = []
    for levels in (2, 3):
        sensor = Sensor.from_values({**values, 'loop_quantizer_levels': levels})
        dv = sensor.simulate(stamps, accel_mps2=step, start_ns=0).delta_velocity_m_per_s
        assert dv is not None
        totals.append(float(dv[:, 2].sum()))
    (two, three), exact = totals, 100.0 * 0.29
    f_n = _x(damping_n_s_per_m=1e-6)['natural_frequency_hz']
    return (
        Near(f'{two:.5f} m/s', 'sums to'),
        Near(f'{sci(two - exact, 2)} m/s', 'above'),
        Near(sci((two - exact) / exact, 2), 'of it'),
        Near(f'{three:.4f} m/s', 'sums to'),
        Near(f'{sci(exact - three, 2)} m/s', 'below'),
        Near(f'({sci((exact - three) / exact, 2)})', 'below'),
        Near(f'f_n {_khz(f_n)}', 'zeta'),
    )


def tools_design() -> tuple[Quote, ...]:
    sensor = Sensor.from_values(LOOP)
    quantum = sd.LoopSettings.of(sensor.params).quantum_m_per_s(sensor.axes['x'])
    spread = monte_carlo(
        SensorParams.from_values({}),
        samples=1000,
        seed=0,
        width_sigma_m=0.1e-6,
        thickness_sigma_m=0.02e-6,
        gap_sigma_m=0.1e-6,
    )
    kx, fx = spread['x']['stiffness_n_per_m'], spread['x']['natural_frequency_hz']
    fz = spread['z']['natural_frequency_hz']
    return (
        Near(f'{quantum:.8f} m/s', 'quantum'),
        f'x k = {kx["mean"]:.3g} +- {kx["std"]:.2g} N/m, f_n = {fx["mean"]:.0f} +- '
        f'{fx["std"]:.0f} Hz',
        f'z f_n = {fz["mean"]:.0f} +- {fz["std"]:.0f} Hz',
    )


def tools_analyze() -> tuple[Quote, ...]:
    x = _x()
    air = _x(damping_n_s_per_m=1e-6)
    f_n, w_n = x['natural_frequency_hz'], x['natural_frequency_rad_per_s']
    static = x['sensitivity_m_per_mps2'] * 500.0
    alias = closed_form.aliased_frequency_hz(f_n, 1000.0)
    slope = 2.0e4  # the ramp scenario's default [m/s^2 per s]
    settle = closed_form.settling_time_2pct_s(
        air['natural_frequency_rad_per_s'], air['damping_ratio']
    )
    assert settle is not None
    grid_s = 1.0 / 200e3  # the demo's replay rate: the first sample after the last exit
    sampled = math.ceil(settle / grid_s) * grid_s

    def front(kind: str) -> str:
        gain = _x(readout_filter=kind)['readout_gain_at_f_n']
        return f'{100 * gain:.2g} %'

    return (
        Near(f'({static:.3g} m', "tour's 500 m/s^2"),
        Near(f'{alias:.0f} Hz at 1 kHz', 'folds'),
        Near(f'{100 * closed_form.step_overshoot_ratio(0.0):.0f} %', 'oscillation at'),
        Near(f'{f_n:.0f} Hz', 'permanent'),
        Near(f'{100 * air["step_overshoot_ratio"]:.1f} % overshoot', 'damped step'),
        Near(f'{sampled * 1e6:.0f} us', 'settled within'),
        Near(f'{sci(slope / w_n**3, 3)} m', 'oscillatory error'),
        Near(f'lag {air["ramp_lag_s"] * 1e6:.1f} us damped', 'ramps'),
        Near(f'{alias:.0f} Hz', 'f_n shows up'),
        Near(f'({f_n:.0f} Hz)', 'where f_n itself is'),
        Near(f'{alias:.0f} Hz', 'order-zero divider'),
        Near(front('lowpass2'), 'Butterworth leaves'),
        Near(front('integrate_dump'), 'integrate-and-dump'),
        Near(sci(LOOP_SETTLED), "loop's range"),
        Near(sci(LOOP_SETTLED), 'range of the command'),
        Near(sci(MATCH_TOLERANCE), 'largest error'),
        Near(_khz(f_n), "undamped step's onset"),
        Near(f'V_PI {_z()["pull_in_voltage_v"]:.2g} V', 'pulled in'),
    )


def benchmarks_damping_range() -> tuple[Quote, ...]:
    """benchmarks.md's damping range for the contact costs: the plate film's b at 1 atm on
    x, and Q = 1e-9, as damping ratios (the costs themselves are measured)."""
    plate = _z(damping_model='squeeze_film')['damping_n_s_per_m']
    on_x = _x(damping_n_s_per_m=plate)['damping_ratio']
    return (
        Near(f'(zeta {on_x:.0f})', 'squeeze film', '1 atm'),
        Near(f'(zeta {sci(1.0 / (2.0 * 1e-9))})', 'Q = 1e-9'),
    )


#: (document, what it quotes): every figure here is computed, none typed in. An entry that
#: takes an argument takes the module fixture :data:`FIXTURES` names.
QUOTES: dict[str, tuple[str, Callable[..., Quote | tuple[Quote, ...]]]] = {
    'readme_device': ('README.md', readme_device),
    'readme_loop_step': ('README.md', readme_loop_step),
    'physics_loop_verdict': ('docs/physics.md', physics_loop_verdict),
    'node_gravity': ('docs/node.md', node_gravity),
    'node_wakes': ('docs/node.md', node_wakes),
    'simulators_rings': ('docs/simulators.md', simulators_rings),
    'delta_velocity_sums': ('docs/delta_velocity.md', delta_velocity_sums),
    'plate_rectification': ('docs/delta_velocity.md', plate_rectification),
    'tools_design': ('docs/tools.md', tools_design),
    'tools_analyze': ('docs/tools.md', tools_analyze),
    'tools_more': ('docs/tools.md', tools_more),
    'tools_burns': ('docs/tools.md', tools_burns),
    'tools_vre': ('docs/tools.md', tools_vre),
    'physics_device': ('docs/physics.md', physics_device),
    'benchmarks_damping_range': ('docs/benchmarks.md', benchmarks_damping_range),
    'physics_settling_and_gas': ('docs/physics.md', physics_settling_and_gas),
    'physics_more': ('docs/physics.md', physics_more),
    'plate_factor': ('docs/physics.md', plate_factor),
    'squeeze_numbers': ('docs/physics.md', squeeze_numbers),
    'single_pull_in': ('docs/physics.md', single_pull_in),
    'pair_pull_in_table': ('docs/physics.md', pair_pull_in_table),
    'kalibr_density': ('docs/physics.md', kalibr_density),
    'dc_transfer': ('docs/physics.md', dc_transfer),
    'loop_quantization_noise': ('docs/physics.md', loop_quantization_noise),
    'loop_in_band_noise': ('docs/physics.md', loop_in_band_noise),
    'loop_step_100': ('docs/physics.md', loop_step_100),
}
#: The entries that take a module fixture: its name.
FIXTURES = {
    'readme_loop_step': 'loop_step',
    'physics_loop_verdict': 'loop_step',
    'tools_burns': 'burns',
    'tools_vre': 'vibration',
}


def _normalised(text: str) -> str:
    return ' '.join(text.split())


_CACHE: dict[str, tuple[Quote, ...]] = {}


def _quotes(name: str, request: pytest.FixtureRequest) -> tuple[Quote, ...]:
    """What entry ``name`` quotes, computed once per module."""
    if name not in _CACHE:
        _, compute = QUOTES[name]
        args = [request.getfixturevalue(FIXTURES[name])] if name in FIXTURES else []
        quoted = compute(*args)
        _CACHE[name] = (quoted,) if isinstance(quoted, str | Near) else quoted
    return _CACHE[name]


def _found(part: Quote, text: str) -> bool:
    return part.found_in(text) if isinstance(part, Near) else _normalised(part) in text


@pytest.mark.parametrize('name', QUOTES)
def test_the_docs_quote_what_the_code_computes(name: str, request: pytest.FixtureRequest) -> None:
    document, _ = QUOTES[name]
    text = _normalised((REPO / document).read_text(encoding='utf-8'))
    for part in _quotes(name, request):
        said = part if isinstance(part, str) else f'{part.figure} (near {part.words})'
        assert _found(part, text), f'{document} should say: {said}'


def test_physics_and_tools_tell_replay_and_a_temperature_topic_alike() -> None:
    """A claim, not a figure: both documents say replay replays a recorded temperature topic
    and refuses one in force feedback (the behaviour: test/io/test_replay_temperature.py),
    and no document says replay ignores it."""
    physics = _normalised((REPO / 'docs/physics.md').read_text(encoding='utf-8'))
    tools = _normalised((REPO / 'docs/tools.md').read_text(encoding='utf-8'))
    assert Near(
        '`replay` replays a recorded temperature topic', 'force feedback', 'refused'
    ).found_in(physics)
    assert Near('It is replayed as the node takes it', 'temperature_k = celsius').found_in(tools)
    assert Near('a bag with a temperature topic is refused', 'force_feedback').found_in(tools)
    for document in doc_figures.DOCUMENTS:
        text = _normalised((REPO / document).read_text(encoding='utf-8')).lower()
        assert not re.search(r'ignor\w*[^.]{0,40}temperature (topic|message)', text), document


def test_a_changed_figure_fails() -> None:
    """The registry can fail: a figure one digit off is not found."""
    text = _normalised((REPO / 'docs/physics.md').read_text(encoding='utf-8'))
    assert _normalised(plate_factor()) in text
    assert _normalised(plate_factor().replace('0.42173', '0.42174')) not in text
    near = Near('85 nm', 'sags')
    node = _normalised((REPO / 'docs/node.md').read_text(encoding='utf-8'))
    assert near.found_in(node)
    assert not Near('86 nm', 'sags').found_in(node)
    assert not Near('85 nm', 'sags', 'no such words').found_in(node)
    assert not Near('5 nm', 'sags').found_in(node)  # not the tail of 85 nm


# The guard: every figure in the README and docs/*.md is in the registry above or in the
# list of figures not checked by value (test/docs/figures_not_checked.txt).

NOT_CHECKED = Path(__file__).with_name('figures_not_checked.txt')
CLASSES = {
    'measured': 'a measurement (time, memory, load, a run): its condition is stated beside it',
    'input': 'an input, a parameter value, a default or a range: not a result',
    'bound': "a stated tolerance or a test's bound: the test named beside it asserts it",
    'residual': 'a rounding residual a named test measured: platform-dependent, bounded there',
    'pending': 'computed by the model, not yet in the registry',
}


@dataclass(frozen=True)
class NotChecked:
    document: str
    kind: str
    figures: tuple[str, ...]  # ('*',): every figure in the document
    reason: str


def not_checked(path: Path = NOT_CHECKED) -> list[NotChecked]:
    """The list: ``document | class | figure; figure; ... | reason`` per line."""
    rows = []
    for number, line in enumerate(path.read_text(encoding='utf-8').splitlines(), 1):
        if not line.strip() or line.startswith('#'):
            continue
        fields = [field.strip() for field in line.split('|')]
        assert len(fields) == 4 and all(fields), f'{path.name}:{number}: four fields: {line}'
        document, kind, figures, reason = fields
        assert kind in CLASSES, f'{path.name}:{number}: class {kind!r} not in {sorted(CLASSES)}'
        rows.append(
            NotChecked(document, kind, tuple(f.strip() for f in figures.split(';')), reason)
        )
    return rows


def _registered(request: pytest.FixtureRequest) -> set[tuple[str, str]]:
    """(document, figure text) for every figure some registry entry computes."""
    found = set()
    for name, (document, _) in QUOTES.items():
        for part in _quotes(name, request):
            text = part.figure if isinstance(part, Near) else part
            found |= {(document, f.text) for f in doc_figures.figures_in(document, text)}
            found |= {
                (document, f.text) for f in doc_figures.figures_in(document, text.replace('`', ''))
            }
    return found


def unchecked(
    registered: set[tuple[str, str]], *, root: Path = REPO, listed: list[NotChecked] | None = None
) -> tuple[list[doc_figures.Figure], set[tuple[str, str]]]:
    """The figures in the docs under ``root`` neither registered nor listed, and the listed
    figures no document has any more."""
    rows = not_checked() if listed is None else listed
    whole = {row.document for row in rows if row.figures == ('*',)}
    listed_figures = {(row.document, f) for row in rows for f in row.figures if f != '*'}
    found = doc_figures.inventory(root)
    missing = [
        f
        for f in found
        if f.document not in whole
        and (f.document, f.text) not in registered
        and (f.document, f.text) not in listed_figures
    ]
    present = {(f.document, f.text) for f in found}
    return missing, listed_figures - present


def test_every_figure_in_the_docs_is_registered_or_listed_with_a_reason(
    request: pytest.FixtureRequest,
) -> None:
    missing, stale = unchecked(_registered(request))
    assert not missing, 'figures neither in the registry nor in figures_not_checked.txt:\n' + (
        '\n'.join(f'{f.document}:{f.line}: {f.text!r} ... {f.context}' for f in missing)
    )
    assert not stale, f'figures_not_checked.txt lists figures no document has: {sorted(stale)}'
    listed = {(row.document, f) for row in not_checked() for f in row.figures}
    both = listed & _registered(request)
    assert not both, f'registered, so not to be listed in figures_not_checked.txt: {sorted(both)}'


def test_an_unregistered_figure_in_a_doc_fails_the_guard(
    tmp_path: Path, request: pytest.FixtureRequest
) -> None:
    """The guard can fail: a copy of the docs with one new figure, and one changed."""
    (tmp_path / 'docs').mkdir()
    for document in doc_figures.DOCUMENTS:
        (tmp_path / document).write_text((REPO / document).read_text(encoding='utf-8'))
    registered = _registered(request)
    assert unchecked(registered, root=tmp_path) == ([], set())
    node = tmp_path / 'docs/node.md'
    text = node.read_text(encoding='utf-8')
    node.write_text(
        text.replace('sags by', 'sags (settling in 7.5 ms) by').replace('85 nm', '86 nm'),
        encoding='utf-8',
    )
    missing, stale = unchecked(registered, root=tmp_path)
    assert {(f.document, f.text) for f in missing} == {
        ('docs/node.md', '7.5 ms'),
        ('docs/node.md', '86 nm'),
    }
    assert stale == set()  # 85 nm is registered, not listed
    assert '```' in text  # and a figure inside a fence is the example tests' business
    fenced = text + '\n```sh\n.venv/bin/design  # 7.5 ms\n```\n'
    node.write_text(fenced, encoding='utf-8')
    assert unchecked(registered, root=tmp_path) == ([], set())


def test_a_listed_figure_no_document_has_is_reported(request: pytest.FixtureRequest) -> None:
    row = NotChecked('docs/node.md', 'input', ('123.4 Hz',), 'no such figure')
    missing, stale = unchecked(_registered(request), listed=[*not_checked(), row])
    assert missing == [] and stale == {('docs/node.md', '123.4 Hz')}


def test_every_listed_figure_has_a_class_and_a_reason() -> None:
    rows = not_checked()
    assert rows and all(row.reason and row.kind in CLASSES for row in rows)
    documents = set(doc_figures.DOCUMENTS)
    assert {row.document for row in rows} <= documents


@pytest.mark.parametrize('document', ['docs/benchmarks.md', 'docs/reliability.md'])
def test_a_measured_document_states_its_conditions(document: str) -> None:
    """A document listed whole as measured says on what machine, and at what load or on
    what date, before its first section."""
    rows = [r for r in not_checked() if r.document == document]
    assert [r.figures for r in rows] == [('*',)] and rows[0].kind == 'measured'
    head = (REPO / document).read_text(encoding='utf-8').split('\n## ')[0:2]
    said = ' '.join(head).lower()
    assert 'machine' in said and ('load' in said or 'date' in said), head
