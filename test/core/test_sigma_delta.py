"""Force feedback: the 1-bit electromechanical sigma-delta loop against theory."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import welch
from support import call, make

from mems_accel import Commands, Sensor
from mems_accel.analysis.loop_noise import in_band_noise_mps2_per_rthz
from mems_accel.constants import EPSILON_0_F_PER_M
from mems_accel.errors import ParameterError
from mems_accel.motion.dynamics import Oscillator, propagate_scalar
from mems_accel.motion.inputs import InputSegments, hold_commands
from mems_accel.motion.simulate import period_responses
from mems_accel.readout import sigma_delta as sd

LOOP = {'sense_topology': 'differential', 'readout_mode': 'force_feedback'}
SENSOR = Sensor.from_values(LOOP)
SETTINGS = sd.LoopSettings.of(SENSOR.params)
MODEL = SENSOR.axes['x']
FULL = SETTINGS.range_mps2(MODEL)
MS = 1_000_000


def test_feedback_force_and_range_by_hand() -> None:
    # eps0 A V^2 / (2 d0^2) = 8.854e-12 * 1e-8 * 1 / 8e-12 = 1.1068e-8 N; / 2.079e-11 kg
    assert SETTINGS.feedback_force_n(MODEL) == pytest.approx(
        EPSILON_0_F_PER_M * 1e-8 / (2 * 4e-12), rel=1e-12
    )
    assert pytest.approx(532.36, rel=1e-4) == FULL


def test_force_feedback_needs_two_electrodes() -> None:
    with pytest.raises(ParameterError, match='readout_mode'):
        sd.LoopSettings.of(Sensor.from_values({'readout_mode': 'force_feedback'}).params)


@pytest.mark.parametrize(
    ('name', 'value'),
    [('adc_bits', 12), ('readout_filter', 'lowpass2'), ('readout_bias_mps2', 0.1)],
)
def test_open_loop_electronics_are_refused_in_force_feedback(name: str, value: object) -> None:
    values = {**LOOP, name: value}
    if name == 'adc_bits':
        values['adc_full_scale_mps2'] = 100.0
    with pytest.raises(ParameterError, match=name):
        sd.LoopSettings.of(Sensor.from_values(values).params)
    with pytest.raises(ParameterError, match='loop_rate_hz'):  # 1/3 MHz: not whole ns
        sd.LoopSettings.of(Sensor.from_values({**LOOP, 'loop_rate_hz': 3e6}).params)


def test_cic_is_the_boxcar_applied_n_times() -> None:
    rng = np.random.default_rng(3)
    bits = np.where(rng.random(6000) < 0.7, 1, -1).astype(np.int8)
    ratio, order = 40, 3
    kernel = np.ones(1)
    for _ in range(order):
        kernel = np.convolve(kernel, np.ones(ratio))
    direct = np.convolve(bits.astype(float), kernel)[: bits.size] / ratio**order
    indices = np.arange(bits.size)
    got = sd.cic_density(bits, indices, ratio=ratio, order=order)
    np.testing.assert_array_equal(got, direct)  # integers below 2^53: both exact
    # int64 wrap-around of the integrators is harmless: far past 2^63 / R^N the same values
    # (4000 outputs: the integrator path; one output: the impulse-response path)
    long = np.ones(3_000_000, dtype=np.int8)
    tail = np.arange(long.size - 4000, long.size)
    np.testing.assert_array_equal(sd.cic_density(long, tail, ratio=1000, order=6), 1.0)
    assert sd.cic_density(long, tail[-1:], ratio=1000, order=6)[0] == 1.0


@pytest.mark.parametrize(('ratio', 'order', 'levels'), [(40, 1, 2), (40, 3, 2), (7, 6, 16)])
def test_cic_by_impulse_response_is_the_integrators_bit_for_bit(
    ratio: int, order: int, levels: int
) -> None:
    """One output at a time (live) and a block (replay) take different paths: same bits."""
    rng = np.random.default_rng(ratio + order)
    codes = rng.integers(0, levels, 3000) * 2 - (levels - 1)
    bits = codes.astype(np.int16 if levels > 2 else np.int8)
    indices = np.arange(bits.size)
    block = sd.cic_density(bits, indices, ratio=ratio, order=order, levels=levels)
    one = [sd.cic_density(bits, np.array([n]), ratio=ratio, order=order, levels=levels)[0]
           for n in (0, 1, ratio - 1, ratio * order - 2, 1500, bits.size - 1)]  # fmt: skip
    assert one == [block[n] for n in (0, 1, ratio - 1, ratio * order - 2, 1500, bits.size - 1)]
    assert sd.cic_weights(ratio, order).sum() == ratio**order
    # a 1 MHz loop read at 10 Hz: 3e5 taps by running sums (by repeated convolution: 12 s)
    assert sd.cic_weights(100_000, 3).sum() == 100_000**3


def test_each_loop_period_is_an_exact_zoh_step() -> None:
    osc = MODEL.oscillator
    count, h = 3000, SETTINGS.period_ns
    a = 0.4 * FULL
    segments = InputSegments.constant(0, MODEL.proof_mass_kg * a)
    drive = period_responses(osc, segments, 0, h, count)
    force = SETTINGS.feedback_force_n(MODEL)
    run = sd.run_loop(
        osc, h, *drive, force_n=force, lead=0.8, integral_gain=1e-3, stop_m=MODEL.stop_m
    )
    x = v = 0.0  # the whole axis, period by period, force m a - b F_fb held
    expected = []
    for bit in run.bits.tolist():
        expected.append(x)
        x, v = propagate_scalar(osc, x, v, MODEL.proof_mass_kg * a - bit * force, 0.0, h * 1e-9)
    # the free step plus two forced parts against one propagate: rounding of the nm motion
    np.testing.assert_allclose(run.displacement_m, expected, rtol=0, atol=1e-22)
    assert run.contacts == 0


def test_period_responses_by_hand_and_with_breakpoints_inside() -> None:
    """The input's share of a period from rest: one propagate where one piece holds; pieces
    walked where a command falls inside a period; a repeated held value is no breakpoint."""
    osc = MODEL.oscillator
    h = SETTINGS.period_ns
    m = MODEL.proof_mass_kg
    stamps = [0, 2 * h + 300, 3 * h + 500, 5 * h + 1]  # the 2.0 repeated off the grid
    values = [1.0, 2.0, 2.0, -1.0]
    segments = hold_commands(stamps, [m * value for value in values], 'zoh')
    x, v = period_responses(osc, segments, 0, h, 7)
    for n in range(7):  # each period from rest, piece by piece at 1 ns resolution of stamps
        lo, hi = n * h, (n + 1) * h
        cuts = sorted({lo, hi, *(t for t in stamps if lo < t < hi)})
        px = pv = 0.0
        for begin, end in itertools.pairwise(cuts):
            force = m * values[max(i for i, t in enumerate(stamps) if t <= begin)]
            px, pv = propagate_scalar(osc, px, pv, force, 0.0, (end - begin) * 1e-9)
        assert (x[n], v[n]) == pytest.approx((px, pv), rel=1e-12, abs=1e-30)
    # the repeat inside period 3 is no breakpoint: the very numbers of period 4, which has none
    assert (x[3], v[3]) == (x[4], v[4])
    # the loop's state after the 7 periods with no feedback equals one propagate per piece
    free = sd.run_loop(osc, h, x, v, force_n=0.0, lead=0.0, integral_gain=0.0, stop_m=1.0)
    px, pv = 0.0, 0.0
    for begin, end, value in [(0, 2 * h + 300, 1.0), (2 * h + 300, 5 * h + 1, 2.0),
                              (5 * h + 1, 7 * h, -1.0)]:  # fmt: skip
        px, pv = propagate_scalar(osc, px, pv, m * value, 0.0, (end - begin) * 1e-9)
    assert (free.state.x_m, free.state.v_m_per_s) == pytest.approx((px, pv), rel=1e-12)


def _reference_loop(
    osc: Oscillator,
    h: int,
    x_in: np.ndarray,
    v_in: np.ndarray,
    *,
    force_n: float,
    lead: float,
    integral_gain: float,
    stop_m: float,
    offset_m: float,
    noise: np.ndarray | None,
    state: sd.LoopState,
    levels: int = 2,
    full_scale_m: float = 0.0,
):
    """The recurrence in pure Python, written from the module's docstring (the loop as it was
    before it was compiled): bits, x, v at each edge, the state, the edges on a stop, and the
    arrivals (edge, |v| before pinning). ``x_in``, ``v_in``: the input's share of each
    period."""
    from mems_accel.motion.dynamics import discretize

    step = discretize(osc, h)
    (a11, a12), (a21, a22) = step.state_matrix.tolist()
    g1, g2 = step.input_now.tolist()
    extra = [0.0] * x_in.size if noise is None else noise.tolist()
    x, v, previous, total = state.x_m, state.v_m_per_s, state.previous_m, state.integral_m
    on_stop = state.on_stop
    bits, seen, seen_v, pinned, arrivals = [], [], [], 0, []
    for n, (xin, vin, f) in enumerate(zip(x_in.tolist(), v_in.tolist(), extra, strict=True)):
        if abs(x) >= stop_m:
            pinned += 1
            if not on_stop:
                arrivals.append((n, abs(v)))
            on_stop = True
            x, v = math.copysign(stop_m, x), 0.0
        else:
            on_stop = False
        seen.append(x)
        seen_v.append(v)
        e = x - offset_m
        total += e
        y = e - lead * previous + integral_gain * total
        if levels == 2:
            bit = 1 if y >= 0.0 else -1
            u = f - bit * force_n
        else:
            k = math.floor((y / full_scale_m + 1.0) * (0.5 * (levels - 1)) + 0.5)
            bit = 2 * min(max(k, 0), levels - 1) - (levels - 1)
            u = f - (bit / (levels - 1)) * force_n
        previous = e
        bits.append(bit)
        x, v = a11 * x + a12 * v + g1 * u + xin, a21 * x + a22 * v + g2 * u + vin
    return bits, seen, seen_v, (x, v, previous, total, on_stop), pinned, arrivals


@pytest.mark.parametrize('fraction', [0.3, -0.9, 1.6, -12.0])
@pytest.mark.parametrize('noisy', [False, True])
@pytest.mark.parametrize('tight', [False, True])
@pytest.mark.parametrize('levels', [2, 6, 255])
def test_compiled_kernel_is_the_pure_python_loop_bit_for_bit(
    fraction: float, noisy: bool, tight: bool, levels: int
) -> None:
    """Bits, motion and state equal to the last bit, over inputs inside and beyond the range
    (the mass on the stops), with and without force noise, from rest and from a state, for
    the comparator and two multi-level quantizers."""
    osc = MODEL.oscillator
    h = SETTINGS.period_ns
    count = 4000
    force = SETTINGS.feedback_force_n(MODEL)
    # held from 0 and stepped by 1 % at 1.5 periods (off the grid)
    values = MODEL.proof_mass_kg * fraction * FULL * np.array([1.0, 1.01])
    segments = hold_commands([0, 3 * h // 2], values, 'zoh')
    x_in, v_in = period_responses(osc, segments, 0, h, count)
    rng = np.random.default_rng(11)
    noise = 0.7 * force * rng.standard_normal(count) if noisy else None
    stop = 2e-9 if tight else MODEL.stop_m  # tight: on and off the stops many times
    start = sd.LoopState(3e-10, 1e-5, 2e-10, -4e-8, noisy) if noisy else sd.LoopState(1e-9, -2e-4)
    kwargs = {
        'force_n': force,
        'lead': 0.8,
        'integral_gain': 1e-3,
        'stop_m': stop,
        'offset_m': 1e-10 if tight else 0.0,
        'levels': levels,
        'full_scale_m': SETTINGS.quantizer_full_scale_m(MODEL),
    }
    run = sd.run_loop(osc, h, x_in, v_in, noise_force_n=noise, state=start, max_events=7, **kwargs)
    bits, seen, seen_v, state, pinned, arrivals = _reference_loop(
        osc, h, x_in, v_in, noise=noise, state=start, **kwargs
    )
    np.testing.assert_array_equal(run.bits, bits)
    assert run.bits.dtype == (np.int8 if levels == 2 else np.int16)
    if levels > 2 and abs(fraction) < 1.0 and not noisy:  # inside the range: inner levels
        assert np.unique(run.bits).size > 2
    np.testing.assert_array_equal(run.displacement_m, seen)
    np.testing.assert_array_equal(run.velocity_m_per_s, seen_v)
    assert (
        run.state.x_m,
        run.state.v_m_per_s,
        run.state.previous_m,
        run.state.integral_m,
        run.state.on_stop,
    ) == state
    assert run.pinned_edges == pinned
    assert run.contacts == len(arrivals)  # all counted, the first 7 kept
    assert run.arrival_edges.tolist() == [n for n, _ in arrivals[:7]]
    assert run.impact_speeds_m_per_s.tolist() == [v for _, v in arrivals[:7]]
    sides = [1 if seen[n] > 0 else -1 for n, _ in arrivals[:7]]
    assert run.arrival_sides.tolist() == sides
    # 12 FS: m a beyond k stop (6.5 FS), onto the stop; a 2 nm stop: inside the 1-bit limit
    # cycle, and reached by the noise (a many-level loop holds the mass closer without it)
    if fraction == -12.0 or (tight and (noisy or levels == 2)):
        assert pinned > 0 and arrivals
    if tight and noisy and fraction > -12.0:  # -12 FS holds the mass on its stop
        assert len(arrivals) > 7  # on and off the stops, past the cap
    if abs(fraction) < 1.0 and not tight:
        assert pinned == 0


def _settled(model_values: dict[str, object], axis: str, fraction: float, periods: int):
    sensor = Sensor.from_values({**LOOP, **model_values})
    settings = sd.LoopSettings.of(sensor.params)
    model = sensor.axes[axis]
    full = settings.range_mps2(model)
    segments = InputSegments.constant(0, model.proof_mass_kg * fraction * full)
    stamps = np.arange(0, periods * settings.period_ns, MS)
    out = sd.simulate_axis(
        model, segments, settings, stamps, start_ns=0, output_rate_hz=1e3, axis_index=0
    )
    late = out.run.bits[periods // 2 :]
    return out, float(late.mean()) - fraction, np.abs(out.run.displacement_m[periods // 2 :])


@pytest.mark.parametrize(('rate', 'tolerance'), [(1.0e6, 2e-4), (2.5e5, 1e-3)])
@pytest.mark.parametrize('axis', ['x', 'z'])
@pytest.mark.parametrize('quality', [0.0, 5.0])
def test_default_compensator_is_stable_over_a_grid(
    rate: float, tolerance: float, axis: str, quality: float
) -> None:
    """The stated criterion: from rest, for inputs 0, +-0.5 and 0.95 F_fb / m, over the second
    half of 0.1 s the mass stays within 25 times the distance one feedback period moves it,
    ``F_fb h^2 / (2 m)`` (a bounded limit cycle: measured at most 13 at 1 MHz, 19 at 250 kHz),
    and the bit density equals the input within ``tolerance`` of full scale (measured at most
    3e-5 at 1 MHz, 6e-4 at 250 kHz, where 0.95 FS is still settling)."""
    periods = int(0.1 * rate)
    for fraction in (0.0, 0.5, -0.5, 0.95):
        out, error, held = _settled(
            {'loop_rate_hz': rate, 'quality_factor': quality}, axis, fraction, periods
        )
        step_m = FULL / rate**2 / 2
        assert held.max() < 25 * step_m, (fraction, held.max() / step_m)
        assert abs(error) < tolerance, fraction
        assert out.overloads == 0


def test_dc_transfer_is_the_commanded_acceleration() -> None:
    a = 0.3 * FULL
    stamps = np.arange(0, 60 * MS, MS)
    result = SENSOR.simulate(stamps, accel_mps2=Commands(stamps_ns=[0], values=[[a, -a, a]]))
    settled = result.acceleration_mps2[10:]  # sinc^3 of R = 1000: 3 ms to fill, 6 ms margin
    # mean over 50 outputs: the density of 50 000 bits; measured 4e-10 FS
    np.testing.assert_allclose(settled.mean(axis=0), [a, -a, a], rtol=0, atol=1e-6 * FULL)
    # each output (sinc^3, R = 1000: notches at multiples of 1 kHz, -3 dB at 0.26 kHz):
    # a DC input settles into a periodic bit pattern; measured at most 5e-8 FS
    assert np.abs(settled - [a, -a, a]).max() < 1e-4 * FULL
    assert result.overloads == {'x': 0, 'y': 0, 'z': 0}


def test_a_step_settles_with_the_mass_held_at_the_centre() -> None:
    a = 0.5 * FULL
    stamps = np.arange(0, 20 * MS, 10_000)
    commands = Commands(stamps_ns=[2 * MS], values=[[a, 0.0, 0.0]])
    closed = SENSOR.simulate(stamps, accel_mps2=commands)  # x every 10 us (R = 10)
    opened = Sensor.from_values({'sense_topology': 'differential'}).simulate(
        stamps, accel_mps2=commands
    )
    static = MODEL.proof_mass_kg * a / MODEL.stiffness_n_per_m
    # undamped open loop: rings between 0 and 2 m a / k, forever
    assert np.abs(opened.displacement_m[:, 0]).max() == pytest.approx(2 * static, rel=1e-3)
    held = np.abs(closed.displacement_m[:, 0]).max()
    # measured 0.0188: the transient while the integrator catches up, 1/106 of the open
    # loop's peak; settled, the mass dithers within 25 F_fb h^2 / (2 m) (stability test)
    assert held < 0.025 * static, held / static
    settled = np.abs(closed.displacement_m[stamps >= 8 * MS, 0]).max()
    assert settled < 25 * FULL / 1e12 / 2, settled
    outputs = np.arange(0, 20 * MS, MS)  # the reading at 1 kHz (R = 1000)
    reading = SENSOR.simulate(outputs, accel_mps2=commands).acceleration_mps2[:, 0]
    assert np.all(np.abs(reading[:2]) < 1e-3 * FULL)  # before the step
    np.testing.assert_allclose(reading[outputs >= 8 * MS], a, rtol=0, atol=1e-3 * FULL)


@pytest.mark.parametrize('axis', ['x', 'z'])
def test_quantization_noise_is_second_order_shaped_above_f_n(axis: str) -> None:
    """Above f_n the mass is a double integrator: NTF ~ f^2, +40 dB/decade."""
    model = SENSOR.axes[axis]
    full = SETTINGS.range_mps2(model)
    periods = 2**17
    t_ns = np.arange(0, periods * 1000, 2000)
    f0 = 1e6 / 2**14 * 3
    values = 0.2 * full + 0.3 * full * np.sin(2 * np.pi * f0 * t_ns * 1e-9)
    segments = hold_commands(t_ns, values, 'foh').scaled(model.proof_mass_kg)
    out = sd.simulate_axis(
        model, segments, SETTINGS, np.array([0]), start_ns=0, output_rate_hz=1e3, axis_index=0
    )
    run = sd.run_loop(
        model.oscillator,
        1000,
        *period_responses(model.oscillator, segments, 0, 1000, periods),
        force_n=SETTINGS.feedback_force_n(model),
        lead=SETTINGS.lead,
        integral_gain=SETTINGS.integral_gain,
        stop_m=model.stop_m,
    )
    np.testing.assert_array_equal(run.bits[: out.run.bits.size], out.run.bits)
    freqs, psd = welch(run.bits[periods // 4 :] * full, fs=1e6, nperseg=2**13)
    band = (freqs >= 15e3) & (freqs <= 60e3)
    slope = np.polyfit(np.log10(freqs[band]), 10 * np.log10(psd[band]), 1)[0]
    assert slope == pytest.approx(40.0, abs=8.0)  # measured 39.5 (x), 37.6 (z)


def test_overload_beyond_the_range_is_counted() -> None:
    stamps = np.arange(0, 30 * MS, MS)
    result = SENSOR.simulate(
        stamps, accel_mps2=Commands(stamps_ns=[0], values=[[1.2 * FULL, -1.5 * FULL, 0.9 * FULL]])
    )
    # beyond F_fb / m every bit agrees once the integrator has wound up: end code, counted
    assert result.overloads['x'] >= 25
    assert result.overloads['y'] >= 25
    assert result.overloads['z'] == 0  # inside the range (z's F_fb / m is the same)
    np.testing.assert_allclose(result.acceleration_mps2[10:, 0], FULL, rtol=1e-12)
    np.testing.assert_allclose(result.acceleration_mps2[10:, 1], -FULL, rtol=1e-12)
    assert math.isfinite(float(result.displacement_m.max()))


def test_chunks_give_the_numbers_of_one_run() -> None:
    """Replay advances the loop chunk by chunk: bitwise the same as one call."""
    sensor = Sensor.from_values({**LOOP, 'brownian_noise': True, 'quality_factor': 20.0})
    settings = sd.LoopSettings.of(sensor.params)
    model = sensor.axes['y']
    segments = hold_commands([0, 3 * MS, 7 * MS], [0.2 * FULL, -0.6 * FULL, 0.1 * FULL], 'zoh')
    segments = segments.scaled(model.proof_mass_kg)
    grid = np.arange(0, 12 * MS, MS // 4)
    stamps = np.sort(np.concatenate([grid, grid[5:9] + 300]))  # two stamps in one period
    kwargs = {'start_ns': 0, 'output_rate_hz': 4e3, 'axis_index': 1}
    whole = sd.AxisLoop(model, segments, settings, **kwargs).advance(stamps)
    pieces = sd.AxisLoop(model, segments, settings, **kwargs)
    parts = [pieces.advance(chunk) for chunk in np.array_split(stamps, [1, 2, 6, 8, 11, 20, 33])]
    for got, expected in zip(zip(*parts, strict=True), whole, strict=True):
        np.testing.assert_array_equal(np.concatenate(got), expected)
    assert pieces.bits.size == settings.cic_order * pieces.ratio + 1  # only the CIC's memory
    assert np.std(whole[2][8:]) > 0.0


def test_replay_in_force_feedback_is_the_offline_loop(
    tmp_path, capfd: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """replay writes the loop's readings, chunk by chunk (chunks of 7 here), as simulate."""
    from support import call_ok, outputs

    from mems_accel.io import replay as replay_module
    from mems_accel.io.replay import read_commands

    monkeypatch.setattr(replay_module, 'CHUNK', 7)
    step = tmp_path / 'step'
    call_ok(capfd, 'scenario', 'step', '--out', step, '--duration', '0.03', '--amplitude', '200')
    out = tmp_path / 'out'
    flags = ['--set', 'sense_topology=differential', '--set', 'readout_mode=force_feedback']
    call_ok(capfd, 'replay', step, '--out', out, *flags)
    stamps, reading = outputs(out, '/imu/data_raw')
    log = read_commands(step)
    accel = Commands(*log.streams['accel_cmd'])
    offline = SENSOR.simulate(stamps, accel_mps2=accel, start_ns=log.start_ns)
    np.testing.assert_array_equal(reading, offline.acceleration_mps2)
    _, x = outputs(out)
    np.testing.assert_array_equal(x, offline.displacement_m)
    assert abs(reading[-1, 0] - 200.0) < 1e-3 * FULL  # the step, held and read


@pytest.mark.parametrize(
    ('args', 'name'),
    [
        (['-p', 'readout_mode:=force_feedback'], 'readout_mode'),  # one electrode
        (['-p', 'sense_topology:=differential', '-p', 'readout_mode:=force_feedback',
          '-p', 'output_mode:=on_input'], 'output_mode'),
        (['-p', 'sense_topology:=differential', '-p', 'readout_mode:=force_feedback',
          '-p', 'adc_bits:=12'], 'adc_bits'),
    ],
)  # fmt: skip
def test_the_live_node_refuses_a_loop_it_cannot_run(
    args: list[str], name: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """The node says why in one line, naming the parameter, and exits 2 (nothing published)."""
    from mems_accel.ros import node

    assert node.main(['sensor_node', '--ros-args', *args]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and name in err, err


def test_analyze_draws_the_loop_step_against_open_loop(tmp_path) -> None:
    """analyze of a force-feedback step: the loop's step next to the open loop's ringing."""
    from mems_accel.analysis import figures
    from mems_accel.analysis.runs import load_run
    from mems_accel.cli import analyze, replay, scenario

    step = tmp_path / 'step'
    assert (
        scenario.main(['step', '--out', str(step), '--duration', '0.02', '--amplitude', '200'])
        == 0
    )
    bag = tmp_path / 'ff'
    flags = ['--set', 'sense_topology=differential', '--set', 'readout_mode=force_feedback']
    assert replay.main([str(step), '--out', str(bag), *flags]) == 0
    out = tmp_path / 'report'
    assert analyze.main([str(bag), '--out', str(out)]) == 0
    pngs = sorted(path.name for path in out.glob('*.png'))
    # the open-loop closed form, spectrum, front ends and aliasing describe no held mass
    assert pngs == ['ff_x_loop_step.png']
    from mems_accel.analysis.runs import LOOP_SETTLED, analyze, verdict

    run = load_run(bag)
    found = analyze(run)['x']
    static = MODEL.proof_mass_kg * 200.0 / MODEL.stiffness_n_per_m
    assert found['open_loop_peak_closed_form_m'] == pytest.approx(2 * static, rel=1e-12)
    assert found['loop_held_displacement_m'] < 0.02 * 2 * static
    assert found['loop_displacement_reduction'] > 50.0
    assert 'max_error_vs_closed_form_m' not in found  # no open-loop comparison of the mass
    # sinc^3 at R = 1000: the step is read fully from the third output on (1.5 ms delay)
    assert 0.002 <= found['reading_settling_time_s'] <= 0.004
    assert found['reading_error_settled_mps2'] <= LOOP_SETTLED * FULL
    assert found['loop_overloads'] == 0 and found['loop_range_mps2'] == pytest.approx(FULL)
    said = verdict(run, analyze(run))
    assert 'force feedback holds the mass' in said
    # the reading against the command, within the stated 1e-3 of the range
    assert f'the reading matches the command to {found["reading_error_settled_mps2"]:.2g}' in said
    assert f'within 1e-3 of the range F_fb/m {FULL:.3g} m/s^2' in said
    figure = figures.draw_loop_step(load_run(bag), 0)
    readings, motion, alone = figure.axes
    opened, closed = (np.asarray(line.get_ydata()) for line in motion.lines)
    static_nm = 1e9 * MODEL.proof_mass_kg * 200.0 / MODEL.stiffness_n_per_m
    assert opened.max() == pytest.approx(2 * static_nm, rel=1e-2)  # undamped: rings to 2x
    assert np.abs(closed).max() < 0.02 * opened.max()  # held at the centre
    # the held nm on their own scale, a panel: its y range frames them, 1/10 of the other's
    np.testing.assert_array_equal(alone.lines[0].get_ydata(), closed)
    low, high = alone.get_ylim()
    assert low <= closed.min() and closed.max() <= high
    assert high - low < 0.1 * np.ptp(motion.get_ylim())
    assert np.asarray(readings.lines[1].get_ydata())[-1] == pytest.approx(200.0, abs=0.5)


def test_replay_refuses_force_feedback_on_input_stamps(
    tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    """The decimator needs a fixed output rate: on_input is refused by name, no bag made."""
    bag, out = tmp_path / 'step', tmp_path / 'out'
    make('scenario', 'step', '--out', bag, '--duration', '0.05')
    args = [bag, '--out', out, '--set', 'output_mode=on_input']
    for name, value in LOOP.items():
        args += ['--set', f'{name}={value}']
    done = call(capfd, 'replay', *args)
    assert done.returncode == 2
    assert 'output_mode: on_input cannot go with readout_mode force_feedback' in done.stderr
    assert done.stderr.count('\n') == 1
    assert not out.exists()


_FIRST_CALL = """
import numpy as np
from mems_accel.readout import loop_kernel as lk
n = 300
x = np.linspace(-3e-9, 3e-9, n)
bits = np.empty(n, np.int8)
state, pinned, arrived = lk.comparator_loop(
    x, np.zeros(n), np.zeros(n), (1.0, 1e-6, 0.0, 1.0), (0.0, 1e-6), force_n=1e-3, lead=0.8,
    integral_gain=1e-3, stop_m=2e-9, offset_m=0.0, state=(0.0, 0.0, 0.0, 0.0, False),
    bits=bits, seen=np.empty(n), seen_v=np.empty(n), arrivals=np.zeros(4, np.int64),
    speeds=np.zeros(4),
)
print(sum(lk.kernel().stats.cache_hits.values()), state, pinned, bits.tobytes().hex())
"""


def test_the_compiled_kernel_is_cached_on_disk_also_when_two_compile_at_once(
    tmp_path: Path,
) -> None:
    """Two fresh processes compile at once into an empty cache (as pytest -n 2 does), both
    right; a third loads the kernel from the files they wrote instead of compiling."""
    import os
    import subprocess
    import sys

    env = {**os.environ, 'NUMBA_CACHE_DIR': str(tmp_path)}
    command = [sys.executable, '-c', _FIRST_CALL]
    both = [subprocess.Popen(command, env=env, stdout=subprocess.PIPE, text=True) for _ in '12']
    # a hang guard: two numba compiles at once beside a loaded machine take minutes
    outputs = [process.communicate(timeout=600)[0].split(' ', 1) for process in both]
    assert [process.returncode for process in both] == [0, 0]
    third = subprocess.run(command, env=env, capture_output=True, text=True, check=True)
    hits, result = third.stdout.split(' ', 1)
    assert [hits for hits, _ in outputs] == ['0', '0'] and hits == '1'
    assert {result for _, result in outputs} == {result}
    assert list(tmp_path.rglob('loop_kernel._comparator_loop-*.nbc'))


@pytest.mark.filterwarnings('error::RuntimeWarning')
def test_without_a_writable_cache_the_kernel_compiles_in_memory(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """numba refuses ``cache=True`` when it finds no writable place (a read-only package and
    home): the kernel is then compiled per process, with one warning, and gives the same bits."""
    import numba

    from mems_accel.readout import loop_kernel

    original = numba.njit

    def no_locator(*args: object, **kwargs: object):
        if kwargs.get('cache'):
            raise RuntimeError("cannot cache function '_comparator_loop': no locator available")
        return original(*args, **kwargs)

    cached = loop_kernel.kernel()
    loop_kernel.kernel.cache_clear()
    args = (MODEL.oscillator, SETTINGS.period_ns, np.full(500, 1e-13), np.zeros(500))
    kwargs = {'force_n': 1e-8, 'lead': 0.8, 'integral_gain': 1e-3, 'stop_m': 1e-6}
    try:
        with monkeypatch.context() as patch:
            patch.setattr(numba, 'njit', no_locator)
            with pytest.warns(RuntimeWarning, match='compiled per process'):
                uncached = loop_kernel.kernel()
            assert uncached is not cached
            fresh = sd.run_loop(*args, **kwargs)
    finally:
        loop_kernel.kernel.cache_clear()
    again = sd.run_loop(*args, **kwargs)
    assert loop_kernel.kernel() is not uncached  # the cached one is back
    np.testing.assert_array_equal(fresh.bits, again.bits)
    assert np.any(fresh.bits == 1) and np.any(fresh.bits == -1)


#: 15 FS on x, reversed at 4 ms and again at 8 ms: beyond k stop / m + F_fb / m = 7.5 FS, so
#: the loop cannot hold the mass, each swing pins it on a stop (+, -, +); y and z at rest.
SWINGS = Commands(
    stamps_ns=[0, 4 * MS, 8 * MS], values=[[8000.0, 0, 0], [-8000.0, 0, 0], [8000.0, 0, 0]]
)


def _swinging_loop(output_rate_hz: float) -> sd.ForceFeedback:
    segments = SENSOR.input_segments(accel_mps2=SWINGS)
    return sd.ForceFeedback(
        SENSOR.axes, SETTINGS, segments, start_ns=0, output_rate_hz=output_rate_hz
    )


def _arrivals(x: np.ndarray, stop_m: float) -> np.ndarray:
    """Edges on a stop (|x| >= stop) whose previous edge was free: from the motion alone."""
    on = np.abs(x) >= stop_m
    return np.flatnonzero(on & ~np.concatenate([[False], on[:-1]]))


def test_a_loop_driven_into_the_stops_reports_each_arrival() -> None:
    """Count, edge time and side of every arrival against the run's displacement at every
    edge; the impact speed against one free exact step from the previous edge."""
    stamps = np.arange(0, 12 * MS, SETTINGS.period_ns)  # every loop edge (R = 1)
    result = SENSOR.simulate(stamps, accel_mps2=SWINGS)
    x = result.displacement_m[:, 0]
    edges = _arrivals(x, MODEL.stop_m)
    events = result.contacts['x']
    assert len(events) == edges.size == 3
    assert [e.base_ns for e in events] == stamps[edges].tolist()
    assert [e.offset_s for e in events] == [0.0] * 3
    assert [e.side for e in events] == [1, -1, 1]
    # the first: x(t) = (a - F_fb/m)(1 - cos w t) / w^2 reaches the stop at w t = 1.03 rad,
    # 24.6 us (the loop's bits all +1 from its first edge on)
    w = MODEL.oscillator.natural_frequency_rad_per_s
    drive = 8000.0 - FULL
    expected_ns = math.acos(1 - MODEL.stop_m * w**2 / drive) / w * 1e9
    assert abs(events[0].base_ns - expected_ns) <= SETTINGS.period_ns
    assert result.contacts['y'] == result.contacts['z'] == ()
    # impact speed: the mass free at the edge before, with the force held over the period
    segments = SENSOR.input_segments(accel_mps2=SWINGS)['x']
    out = sd.simulate_axis(
        MODEL, segments, SETTINGS, stamps, start_ns=0, output_rate_hz=1e6, axis_index=0
    )
    assert out.contact_events == events and out.contacts == 3
    np.testing.assert_array_equal(out.run.displacement_m, x)
    h_s = SETTINGS.period_ns * 1e-9
    for event, n in zip(events, edges.tolist(), strict=True):
        accel = 8000.0 * event.side  # the command of that swing
        force = MODEL.proof_mass_kg * accel + MODEL.operating_point.bias_force_n
        force -= out.run.bits[n - 1] * SETTINGS.feedback_force_n(MODEL)
        x_free, v_free = propagate_scalar(
            MODEL.oscillator, x[n - 1], out.run.velocity_m_per_s[n - 1], force, 0.0, h_s
        )
        assert event.side * x_free >= MODEL.stop_m  # it did cross within that period
        assert event.impact_speed_m_per_s == pytest.approx(abs(v_free), rel=1e-9)
        assert 0.05 < event.impact_speed_m_per_s < 1.0  # (a / w) sin(1.03) = 0.15 m/s, first
    # chunk by chunk (boundaries while the mass is pinned): the same arrivals, counted once
    loop = _swinging_loop(1e6)
    for chunk in np.array_split(stamps, [7, 30, 2000, 2001, 5000, 9000]):
        loop.block(chunk)
    assert loop.contact_events == result.contacts
    assert loop.contacts == {'x': 3, 'y': 0, 'z': 0}


def test_loop_events_are_capped_and_the_count_is_whole(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sd, 'MAX_EVENTS', 2)
    stamps = np.arange(0, 12 * MS, 10_000)
    loop = _swinging_loop(1e5)
    for chunk in np.array_split(stamps, [450, 900]):  # the second swing's arrival: chunk 2
        loop.block(chunk)
    assert loop.contacts['x'] == 3
    assert [e.side for e in loop.contact_events['x']] == [1, -1]


def test_replay_reports_the_loops_contacts_without_the_open_loop(
    tmp_path: Path, capfd: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """replay in force feedback: the bag's record and the summary carry the loop's arrivals
    (those of ``Sensor.simulate``), and the open-loop motion is never prepared."""
    from support import call_ok

    from mems_accel.config.params import NodeSettings
    from mems_accel.io import replay as replay_module
    from mems_accel.io.bags import CUSTOM_REPLAY, BagReader
    from mems_accel.motion.simulate import PreparedAxis

    step = tmp_path / 'step'
    call_ok(capfd, 'scenario', 'step', '--out', step, '--duration', '0.03', '--amplitude', '8000')

    def refused(*args: object, **kwargs: object) -> None:
        raise AssertionError('the open-loop motion was prepared in force feedback')

    monkeypatch.setattr(replay_module, 'prepare', refused)
    monkeypatch.setattr(PreparedAxis, '__init__', refused)
    monkeypatch.setattr(replay_module, 'CHUNK', 3)  # the record is the whole run's
    out = tmp_path / 'out'
    summary = replay_module.replay(step, out, params=SENSOR.params, settings=NodeSettings())
    log = replay_module.read_commands(step)
    accel = Commands(*log.streams['accel_cmd'])
    stamps = replay_module.grid(log.start_ns, log.end_ns, 1e3)
    offline = SENSOR.simulate(stamps, accel_mps2=accel, start_ns=log.start_ns)
    assert summary.contacts == {'x': 1, 'y': 0, 'z': 0}
    assert len(offline.contacts['x']) == 1
    with BagReader(out) as reader:
        record = reader.custom(CUSTOM_REPLAY)
    assert record['contacts'] == summary.contacts
    expected = {
        axis: [replay_module.event_record(e) for e in offline.contacts[axis]] for axis in 'xyz'
    }
    assert record['contact_events'] == expected
    assert record['contact_events']['x'][0]['side'] == 1


def _multi_bit(levels: int, **extra: object) -> tuple[Sensor, sd.LoopSettings]:
    sensor = Sensor.from_values({**LOOP, 'loop_quantizer_levels': levels, **extra})
    return sensor, sd.LoopSettings.of(sensor.params)


@pytest.mark.parametrize('levels', [3, 16, 255])
def test_multi_bit_dc_transfer_is_the_commanded_acceleration(levels: int) -> None:
    """The density of L-level codes, sum(b) / (R^N (L - 1)), times F_fb / m: the command;
    the same range (+-F_fb / m, end code beyond it) and the mass held near the centre."""
    sensor, settings = _multi_bit(levels)
    assert settings.range_mps2(sensor.axes['x']) == FULL  # the range does not move
    a = 0.3 * FULL
    stamps = np.arange(0, 60 * MS, MS)
    target = [a, -a, 0.97 * FULL]
    result = sensor.simulate(stamps, accel_mps2=Commands(stamps_ns=[0], values=[target]))
    settled = result.acceleration_mps2[10:]
    # measured at most 3.6e-10 FS (mean) and 1.8e-8 FS (each output), both at L = 3
    np.testing.assert_allclose(settled.mean(axis=0), target, rtol=0, atol=1e-6 * FULL)
    assert np.abs(settled - target).max() < 1e-4 * FULL
    assert result.overloads == {'x': 0, 'y': 0, 'z': 0}
    # settled, the mass stays within 2 feedback steps F_fb h^2 / (2 m) (1-bit: 25; measured
    # 1.27 at L = 3, 0.34 at 16, 0.004 at 255): the quantizer's finer force holds it closer
    held = np.abs(result.displacement_m[30:, 0]).max()
    assert held < 2 * FULL / 1e12 / 2, held
    beyond = sensor.simulate(
        np.arange(0, 30 * MS, MS), accel_mps2=Commands(stamps_ns=[0], values=[[1.2 * FULL, 0, 0]])
    )
    assert beyond.overloads['x'] >= 25
    np.testing.assert_allclose(beyond.acceleration_mps2[10:, 0], FULL, rtol=1e-12)


def _linear_in_band_noise(sensor: Sensor, settings: sd.LoopSettings, levels: int) -> float:
    """The in-band noise of a linear loop with white quantization error: a uniform step
    ``2 / (L - 1)`` of the level, variance ``step^2 / 12``, one-sided density ``2 var / f_loop``,
    shaped by ``NTF = 1 / (1 + C(z) P(z) F_fb / y_fs)``; ``P``: the exact ZOH plant from force to
    x, ``C = 1 - a z^-1 + k_i / (1 - z^-1)``; averaged over the band that
    :func:`in_band_noise_mps2_per_rthz` averages (its Welch bins from the third to 500 Hz)."""
    from mems_accel.motion.dynamics import discretize

    model = sensor.axes['x']
    step = discretize(model.oscillator, settings.period_ns)
    h = 1.0 / settings.rate_hz
    freqs = np.fft.rfftfreq(2**14, h)
    f = freqs[(freqs >= 2.5 * freqs[1]) & (freqs <= 500.0)]
    z = np.exp(2j * np.pi * f * h)
    plant = np.array(
        [np.linalg.solve(w * np.eye(2) - step.state_matrix, step.input_now)[0] for w in z]
    )
    compensator = 1.0 - settings.lead / z + settings.integral_gain / (1.0 - 1.0 / z)
    gain = settings.feedback_force_n(model) / settings.quantizer_full_scale_m(model)
    ntf = 1.0 / (1.0 + compensator * plant * gain)
    variance = (2.0 / (levels - 1)) ** 2 / 12.0
    full = settings.range_mps2(model)
    return float(np.sqrt(np.mean(full**2 * 2.0 * variance * h * np.abs(ntf) ** 2)))


def test_multi_bit_in_band_noise_drops_with_the_levels_as_linear_theory() -> None:
    """More levels, less in-band quantization noise: against the linear loop's prediction
    (white error of step 2 / (L - 1) through the NTF; measured 1.21, 1.02, 1.12 times it at
    L = 17, 65, 255), and far below the 1-bit loop's (which no linear model describes)."""
    noise = {}
    for levels in (2, 17, 65, 255):
        sensor, settings = _multi_bit(levels)
        noise[levels] = in_band_noise_mps2_per_rthz(sensor.axes['x'], settings, output_rate_hz=1e3)
        if levels > 2:
            predicted = _linear_in_band_noise(sensor, settings, levels)
            assert 0.7 < noise[levels] / predicted < 1.6, (levels, noise[levels] / predicted)
    assert noise[2] > 4 * noise[17] > 4 * 2 * noise[65] > 4 * 2 * 2 * noise[255]


def test_quantizer_levels_are_checked_by_name() -> None:
    for bad in (1, 256):
        with pytest.raises(ParameterError, match='loop_quantizer_levels'):
            Sensor.from_values({**LOOP, 'loop_quantizer_levels': bad})
    with pytest.raises(ParameterError, match='loop_quantizer_full_scale'):
        Sensor.from_values({**LOOP, 'loop_quantizer_full_scale': 1.0})
    # two levels: the comparator, whatever the full scale (it has no scale)
    _, wide = _multi_bit(2, loop_quantizer_full_scale=100.0)
    stamps = np.arange(0, 5 * MS, MS)
    segments = InputSegments.constant(0, MODEL.proof_mass_kg * 0.3 * FULL)
    kwargs = {'start_ns': 0, 'output_rate_hz': 1e3, 'axis_index': 0}
    one = sd.simulate_axis(MODEL, segments, wide, stamps, **kwargs)
    other = sd.simulate_axis(MODEL, segments, SETTINGS, stamps, **kwargs)
    np.testing.assert_array_equal(one.run.bits, other.run.bits)
