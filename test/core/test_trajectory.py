"""End stops: contact and release against hand results; offline and walker agree."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mems_accel import Sensor
from mems_accel.motion.dynamics import NS_PER_S, Oscillator, propagate, propagate_scalar
from mems_accel.motion.inputs import hold_commands
from mems_accel.motion.simulate import simulate_axis, simulate_axis_with_stops
from mems_accel.motion.trajectory import AxisTrajectory

X = Sensor().axes['x']
OSC = X.oscillator
K, WN, GAP = OSC.stiffness_n_per_m, OSC.natural_frequency_rad_per_s, X.rest_gap_m
STAMPS = np.arange(0, 2_000_000, 50, dtype=np.int64)  # 2 ms at 20 MHz


def test_a_step_beyond_the_gap_stops_at_the_electrode_and_stays() -> None:
    force = 1.2 * K * GAP  # static 1.2 gap: pushes into the stop for good
    run = simulate_axis_with_stops(
        OSC, GAP, hold_commands([0], [force], 'zoh'), STAMPS, start_ns=0
    )
    assert run.x_m.max() == GAP  # never past the stop
    assert len(run.contacts) == 1
    contact = run.contacts[0]
    t_contact = math.acos(1 - GAP * K / force) / WN  # (F/k)(1 - cos w t) = gap
    assert contact.offset_s == pytest.approx(t_contact, rel=1e-12)
    assert contact.side == 1
    speed = force / K * WN * math.sin(WN * t_contact)
    assert contact.impact_speed_m_per_s == pytest.approx(speed, rel=1e-9)
    after = t_contact < STAMPS / NS_PER_S
    assert np.all(run.x_m[after] == GAP) and np.all(run.v_m_per_s[after] == 0.0)


def test_a_step_that_overshoots_into_the_gap_rebounds_from_rest() -> None:
    force = 0.6 * K * GAP  # peak would be 1.2 gap; the net force pulls back off the stop
    run = simulate_axis_with_stops(
        OSC, GAP, hold_commands([0], [force], 'zoh'), STAMPS, start_ns=0
    )
    assert len(run.contacts) == 1  # it then touches the stop only tangentially, at rest
    t_contact = run.contacts[0].offset_s
    after = t_contact < STAMPS / NS_PER_S
    # Released from rest at the gap around x_p = 0.6 gap: swings between gap and 0.2 gap.
    assert run.x_m[after].min() == pytest.approx(0.2 * GAP, rel=1e-5)
    assert run.x_m[after].max() == pytest.approx(GAP, rel=1e-5)
    assert run.x_m.max() <= GAP


def test_release_when_a_falling_force_drops_below_k_gap() -> None:
    force = 2.0 * K * GAP
    slope = -force / 1e-3  # to zero in 1 ms
    segments = hold_commands([0, 1_000_000], [force, 0.0], 'foh')
    trajectory = AxisTrajectory(OSC, GAP, segments, 0, record=True)
    trajectory.state_at(1_000_000)
    stops = [(p.offset_s + p.base_ns / NS_PER_S, p.state.stop) for p in trajectory.pieces]
    release = [t for t, stop in stops if stop == 0 and t > 0]
    assert release, stops
    # At the stop u(t) = k gap releases: 2 k gap (1 - t/1 ms) = k gap -> t = 0.5 ms.
    assert release[0] == pytest.approx(-(force - K * GAP) / slope, rel=1e-12)


def test_the_walker_and_the_offline_path_agree() -> None:
    rng = np.random.default_rng(11)
    command_stamps = np.sort(rng.integers(0, 2_000_000, 40))
    forces = rng.uniform(-1.5, 1.5, 40) * K * GAP
    for hold in ('zoh', 'foh'):
        segments = hold_commands(command_stamps, forces, hold)
        run = simulate_axis_with_stops(OSC, GAP, segments, STAMPS[::20], start_ns=0)
        assert run.contacts, 'the case must exercise the stops'
        walker = AxisTrajectory(OSC, GAP, segments, 0)
        walked = np.array([walker.state_at(int(t)).x_m for t in STAMPS[::20]])
        assert np.max(np.abs(walked - run.x_m)) < 1e-12 * GAP
        assert np.abs(run.x_m).max() <= GAP
        assert len(walker.contacts) == len(run.contacts)


def test_without_contact_the_stops_change_nothing() -> None:
    segments = hold_commands([0, 700_000], [0.3 * K * GAP, -0.2 * K * GAP], 'zoh')
    run = simulate_axis_with_stops(OSC, GAP, segments, STAMPS, start_ns=0)
    x, v = simulate_axis(OSC, segments, STAMPS, start_ns=0)
    assert run.contacts == ()
    np.testing.assert_array_equal(run.x_m, x)
    np.testing.assert_array_equal(run.v_m_per_s, v)


@pytest.mark.parametrize('zeta', [0.0, 0.3, 1.0, 3.0])
def test_scalar_and_vector_propagation_agree(zeta: float) -> None:
    osc = Oscillator(
        stiffness_n_per_m=K,
        mass_kg=OSC.mass_kg,
        damping_n_s_per_m=2 * zeta * math.sqrt(K * OSC.mass_kg),
    )
    taus = np.concatenate([np.geomspace(1e-12, 1e-2, 200), [0.0]])
    args = (2e-7, -3e-3, 4e-9, 5e-6)
    x, v = propagate(osc, *args, taus)
    scalar = np.array([propagate_scalar(osc, *args, float(t)) for t in taus])
    np.testing.assert_allclose(scalar[:, 0], x, rtol=1e-13, atol=1e-25)
    np.testing.assert_allclose(scalar[:, 1], v, rtol=1e-13, atol=1e-20)


@pytest.mark.parametrize('restitution', [0.3, 0.8])
def test_bounces_lose_one_minus_e_squared_of_their_energy(restitution: float) -> None:
    from mems_accel.motion.trajectory import Stops

    stops = Stops(GAP, restitution, 1e-4)
    force = 1.2 * K * GAP  # pushes into the stop: bounces shrink, then it sticks
    trajectory = AxisTrajectory(OSC, stops, hold_commands([0], [force], 'zoh'), 0, record=True)
    trajectory.state_at(5_000_000)
    speeds = [c.impact_speed_m_per_s for c in trajectory.contacts]
    assert len(speeds) >= 3
    rebounds = [
        p.state.v_m_per_s
        for p in trajectory.pieces
        if p.state.stop == 0 and p.state.x_m == GAP and p.state.v_m_per_s != 0.0
    ]
    for impact, rebound in zip(speeds, rebounds, strict=False):
        # Kinetic energy after / before the bounce at the same position: e^2.
        assert (rebound / impact) ** 2 == pytest.approx(restitution**2, rel=1e-12)
    assert speeds[-1] * restitution <= 1e-4  # the last impact sticks
    assert trajectory.state_at(5_000_000).stop == 1
    stamps = np.arange(0, 5_000_000, 1_000, dtype=np.int64)
    run = simulate_axis_with_stops(
        OSC, stops, hold_commands([0], [force], 'zoh'), stamps, start_ns=0
    )
    assert run.x_m.max() <= GAP  # never past the stop
    assert len(run.contacts) == len(speeds)


@pytest.mark.parametrize('zeta', [0.0, 0.3, 1.0, 3.0, 1e4])
def test_the_scalar_contact_bound_is_the_vector_one(zeta: float) -> None:
    from mems_accel.motion.trajectory import contact_bound, contact_bound_scalar

    osc = Oscillator(
        stiffness_n_per_m=K,
        mass_kg=OSC.mass_kg,
        damping_n_s_per_m=2 * zeta * math.sqrt(K * OSC.mass_kg),
    )
    rng = np.random.default_rng(2)
    for _ in range(50):
        args = (*(rng.normal(0.0, 1.0, 4) * [GAP, 1e-3, K * GAP, 1e-3]), *sorted(rng.random(2)))
        vector = float(contact_bound(osc, *args))
        assert contact_bound_scalar(osc, *args) == pytest.approx(vector, rel=1e-14)


def test_a_walker_appended_past_its_compaction_keeps_its_input_as_arrays_and_lists() -> None:
    # appends extend the lists in place; a compaction walks new ones and leaves the old ones
    # whole (the live increments read the input as it was before the walker moved)
    forces = [1e-9 * ((7 * k) % 11) for k in range(200)]
    walker = AxisTrajectory(OSC, GAP, hold_commands([0], [forces[0]], 'zoh'), 0)
    for k in range(1, 200):
        walker.append(1_000 * k, forces[k])
        before = walker.segment_lists
        starts = list(before[0])
        walker.state_at(1_000 * k + 500)
        assert before[0] == starts  # not cut by the walk
        lists = walker.segment_lists
        segments = walker.segments
        assert segments.start_ns.tolist() == lists[0] and segments.force_n.tolist() == lists[1]
        assert lists[0][-1] == 1_000 * k and lists[1][-1] == forces[k]
    assert len(walker.segment_lists[0]) <= 66  # compacted: the current segment and what is ahead
    whole = AxisTrajectory(
        OSC, GAP, hold_commands([1_000 * k for k in range(200)], forces, 'zoh'), 0
    )
    assert whole.state_at(199_500) == walker.state_at(199_500)  # the same bits either way


@pytest.mark.parametrize('zeta', [0.0, 1e-3, 0.5, 3.0], ids=['undamped', 'light', 'half', 'over'])
@pytest.mark.parametrize('peak', [0.5, 0.999, 1.001], ids=['far', 'near', 'past'])
def test_a_clear_piece_gives_the_bits_of_the_contact_search(
    zeta: float, peak: float, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A held piece whose contact bound is below the stop skips the search (ContactSearch.
    # clear_m): the states must be the bits a walk that searches every time gives, and a
    # piece whose bound passes the stop (peak 1.001 of the gap) must still be searched.
    osc = Oscillator(
        stiffness_n_per_m=K,
        mass_kg=OSC.mass_kg,
        damping_n_s_per_m=zeta * 2 * math.sqrt(K * OSC.mass_kg),
    )
    # from rest, a held step F gives the peak 2 F / k undamped (less with damping)
    force = peak * K * GAP / 2.0
    segments = hold_commands([0, 700_000], [force, 0.3 * force], 'zoh')
    stamps = range(10_000, 3_000_000, 10_000)  # 100 kHz for 3 ms: one breakpoint inside

    def walk() -> tuple[list[tuple[float, float, int]], int, int]:
        walker = AxisTrajectory(osc, GAP, segments, 0)
        states, clear = [], 0
        for t in stamps:
            state = walker.state_at(t)
            clear += walker._clear
            states.append((state.x_m, state.v_m_per_s, state.stop))
        return states, clear, len(walker.contacts)

    fast, cleared, contacts = walk()
    with monkeypatch.context() as patch:
        patch.setattr('mems_accel.motion.trajectory._CLEAR_MARGIN', math.inf)  # never clear
        searched, never, searched_contacts = walk()
    assert never == 0
    assert [tuple(map(float.hex, s[:2])) for s in fast] == [
        tuple(map(float.hex, s[:2])) for s in searched
    ]
    assert [s[2] for s in fast] == [s[2] for s in searched] and contacts == searched_contacts
    reaches = zeta == 0.0 and peak > 1.0  # undamped, past the stop: it must land
    assert (contacts > 0) == reaches
    assert cleared > (0 if reaches else len(stamps) // 2)  # the fast path ran


def test_a_ramp_is_searched_at_every_step() -> None:
    # a ramp's contact bound grows with the piece (its particular part moves): it is never
    # taken as clear, and the contact it reaches late is found where a fresh walk finds it
    segments = hold_commands([0, 3_000_000], [0.0, 2.4 * K * GAP], 'foh')
    walker = AxisTrajectory(OSC, GAP, segments, 0)
    for t in range(10_000, 3_000_000, 10_000):
        walker.state_at(t)
        assert not walker._clear
    assert len(walker.contacts) == 1
    fresh = AxisTrajectory(OSC, GAP, segments, 0)
    fresh.state_at(2_990_000)
    assert walker.contacts == fresh.contacts
