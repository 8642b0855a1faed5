"""The live sensor's two engines: the mode-specific half of :class:`~.live.LiveSensor`.

:class:`~.live.LiveSensor` keeps what both modes share (the commands and their stamps, the
latency window, the counters, the readout's input matrix) and hands the motion to one
engine, chosen once from its ``loop`` argument:

- :class:`OpenLoopLive`: two walkers per axis over the same input (one follows the samples,
  one trails at the anchor, where late commands may still land) and the readout chain; the
  anchor is the exact state of every axis (and of its readout filter) there;
- :class:`ForceFeedbackLive`: the sigma-delta loop run one sample at a time
  (:class:`~mems_accel.sensor.loop.LiveLoop`); the anchor is one of its checkpoints.

Both answer the same operations (:class:`LiveEngine`): rebuild from the anchor, append a
held command in place (open loop only: :attr:`LiveEngine.appends`), check the state, sample,
move the anchor, hand over to new models, and a frozen :meth:`LiveEngine.snapshot` that a
refused command swaps back.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from typing import ClassVar

import numpy as np

from ..constants import AXES
from ..device.model import AxisModel
from ..motion.increments import impulse_n_s
from ..motion.inputs import InputSegments
from ..motion.trajectory import AxisState, AxisTrajectory, Piece
from ..readout.chain import Readout
from ..readout.sigma_delta import LoopSettings
from .commands import CommandInput
from .increments import OpenLoopIncrements
from .loop import LiveLoop

#: The Imu covariance when it is unknown (REP 145: zeros).
UNKNOWN_COVARIANCE = (0.0,) * 9


@dataclass(frozen=True)
class Sample:
    """The sensor at one instant, per axis (x, y, z)."""

    stamp_ns: int
    displacement_m: tuple[float, float, float]
    velocity_m_per_s: tuple[float, float, float]
    capacitance_f: tuple[float, float, float]
    acceleration_mps2: tuple[float, float, float]
    at_stop: tuple[int, int, int]
    #: Plate 2, ``eps0 A / (d0 + x)`` [F], of a differential device (None: single-sided).
    opposite_capacitance_f: tuple[float, float, float] | None = None
    #: The velocity increment over (previous sample, this one] [m/s] (the first: from the
    #: start), as offline (:mod:`mems_accel.sensor.increments`, the loop's pulses).
    delta_velocity_m_per_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: Force feedback: the net feedback pulses over that interval (None: open loop).
    pulse_count: tuple[float, float, float] | None = None


@dataclass
class Counters:
    """What the diagnostics report; counts since start."""

    applied: int = 0
    late: int = 0
    future: int = 0
    rejected: int = 0
    contacts: int = 0
    last_rejection: str = ''
    last_impact_speed_m_per_s: float = 0.0
    #: Times a non-finite state was found and the model reset to rest (an ERROR: a bug).
    nonfinite_resets: int = 0
    #: Landings on the electrode by dynamic pull-in (a transient passed the barrier), and
    #: the axis of the latest.
    pull_ins: int = 0
    last_pull_in_axis: str = ''


@dataclass(frozen=True)
class Anchor:
    """The open-loop anchor: its instant [int ns], and there each axis's state and readout
    filter state (empty without a filter)."""

    ns: int
    states: dict[str, AxisState]
    filters: dict[str, tuple[float, ...]]
    #: Per axis, the piece of the trailing walk that holds at ``ns`` (its start, the state
    #: and input there): a rebuild walks from its start, so the walkers take the steps an
    #: offline walk of the same input takes (the same bits, not those of a restart at the
    #: anchor). Absent for an axis that carries a readout filter (its state is the anchor's)
    #: or whose piece starts between whole nanoseconds (a contact).
    origins: dict[str, Piece] = field(default_factory=dict)

    @classmethod
    def at_rest(cls, axes: dict[str, AxisModel], readout: Readout, t_ns: int) -> Anchor:
        """Every axis, and its readout filter, at rest at ``t_ns``."""
        states = {axis: axes[axis].rest_state for axis in AXES}
        front = readout.settings.front
        return cls(t_ns, states, {axis: front.rest_state(states[axis].x_m) for axis in AXES})

    @property
    def finite(self) -> bool:
        """Whether every state and filter value is finite."""
        return _all_finite(self.states.values(), self.filters.values())


@dataclass(frozen=True)
class Walkers:
    """The open-loop engine's state: the anchor and two walkers per axis from it (``ahead``
    follows the samples, ``trailing`` stays at the anchor), and ``carry_m_per_s``: per axis,
    the velocity [m/s] the next increment still owes the samples already given (a late
    command's impulse over ``(anchor, last sample]``, see :meth:`OpenLoopLive.rebuild`)."""

    anchor: Anchor
    ahead: dict[str, AxisTrajectory]
    trailing: dict[str, AxisTrajectory]
    carry_m_per_s: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Rebuild:
    """What an engine continues under after a command or a model change.

    Attributes
    ----------
    axes
        The axis models.
    readout
        The readout chain (retuned to ``axes``).
    inputs
        The commands' input, rebuilt for ``axes``: ``inputs.segments`` per axis [N].
    before
        The segments the current motion runs on.
    last_ns
        The last sample [int ns].
    """

    axes: dict[str, AxisModel]
    readout: Readout
    inputs: CommandInput
    before: dict[str, InputSegments]
    last_ns: int


class LiveEngine(ABC):
    """The motion and the reading of the live sensor in one readout mode (see the module)."""

    #: Whether a held command after every other one and every sample can extend the motion
    #: in place (:meth:`append`) instead of a rebuild.
    appends: ClassVar[bool] = False

    @property
    @abstractmethod
    def anchor_ns(self) -> int:
        """The anchor [int ns]: every later command can still act from its stamp."""

    @abstractmethod
    def covariance(self, readout: Readout) -> tuple[float, ...]:
        """The Imu ``linear_acceleration_covariance`` [(m/s^2)^2] of the samples."""

    @abstractmethod
    def clipped(self, readout: Readout) -> int:
        """Readings on the end of the range so far."""

    @abstractmethod
    def reset(self, axes: dict[str, AxisModel], readout: Readout, t_ns: int) -> None:
        """Forget the motion: at rest at ``t_ns`` (the next :meth:`rebuild` starts there)."""

    @abstractmethod
    def rebuild(self, job: Rebuild) -> None:
        """The motion from the anchor under ``job.inputs.segments`` (``job.before``: the
        segments the current motion runs on)."""

    def append(self, stamp_ns: int, forces: dict[str, float]) -> None:
        """A held force [N] per axis from ``stamp_ns`` on, after every breakpoint and sample
        (only where :attr:`appends`)."""
        raise NotImplementedError

    @abstractmethod
    def finite(self, last_ns: int) -> bool:
        """Whether the state at the last sample ``last_ns`` is finite."""

    @abstractmethod
    def sample(self, t_ns: int, readout: Readout, counters: Counters) -> Sample:
        """The sensor at ``t_ns``; the contacts found on the way are counted in ``counters``."""

    def anchor_after_sample(self, window_start_ns: int) -> int | None:
        """Where a sample lets the anchor move (None: it moves with the commands only)."""
        return None

    @abstractmethod
    def advance(self, target_ns: int) -> None:
        """Move the anchor forward towards ``target_ns`` (after the anchor, at most the last
        sample)."""

    @abstractmethod
    def hand_over(self, last_ns: int) -> bool:
        """Before new models: the anchor where they take over; whether its state is finite."""

    @abstractmethod
    def reconfigure(self, job: Rebuild) -> None:
        """Continue under the new models ``job.axes`` (the readout retuned to them) and the
        input rebuilt for them, from the anchor :meth:`hand_over` chose."""

    @abstractmethod
    def snapshot(self) -> object:
        """A frozen value of the engine's state, for :meth:`restore`."""

    @abstractmethod
    def restore(self, saved: object) -> None:
        """Put back the state of a :meth:`snapshot` (a refused command changes nothing)."""


class OpenLoopLive(LiveEngine):
    """``readout_mode: open_loop``: exact walkers per axis read through the readout chain."""

    appends: ClassVar[bool] = True

    def __init__(self, axes: dict[str, AxisModel], readout: Readout, start_ns: int) -> None:
        self.state = Walkers(Anchor.at_rest(axes, readout, start_ns), {}, {})
        self.increments = _increments(axes, start_ns)

    @property
    def anchor_ns(self) -> int:
        return self.state.anchor.ns

    def covariance(self, readout: Readout) -> tuple[float, ...]:
        return readout.covariance

    def clipped(self, readout: Readout) -> int:
        return readout.clipped

    def reset(self, axes: dict[str, AxisModel], readout: Readout, t_ns: int) -> None:
        self.state = Walkers(Anchor.at_rest(axes, readout, t_ns), {}, {})
        self.increments = _increments(axes, t_ns)

    def rebuild(self, job: Rebuild) -> None:
        # Two walkers over the same input: one follows the samples, one trails at the anchor
        # (where late commands may still land) so that moving the anchor costs one step. A
        # readout filter rides on both: its state at the anchor restarts the next rebuild.
        anchor, axes = self.state.anchor, job.axes
        front = job.readout.settings.front
        segments = job.inputs.segments
        origins = {axis: _origin(anchor, axis, segments[axis]) for axis in AXES}
        ahead, trailing = (
            {
                axis: AxisTrajectory(
                    axes[axis].oscillator,
                    axes[axis].stops,
                    origins[axis][2],
                    origins[axis][0],
                    origins[axis][1],
                    observer=front.observer(
                        axes[axis].oscillator,
                        anchor.ns,
                        rest_m=axes[axis].rest_state.x_m,
                        state=anchor.filters[axis],
                    ),
                )
                for axis in AXES
            }
            for _ in range(2)
        )
        if front.dumps:  # the running mean restarts at the last sample, not at the anchor
            for walker in ahead.values():
                state = walker.state_at(job.last_ns)
                assert walker.observer is not None
                walker.observer.output(job.last_ns, state.x_m)
        self.state = Walkers(anchor, ahead, trailing, _carry(self.state, job))

    def append(self, stamp_ns: int, forces: dict[str, float]) -> None:
        for axis, force in forces.items():
            self.state.ahead[axis].append(stamp_ns, force)
            self.state.trailing[axis].append(stamp_ns, force)

    def finite(self, last_ns: int) -> bool:
        states = [self.state.ahead[axis].state_at(last_ns) for axis in AXES]
        return all(math.isfinite(s.x_m) and math.isfinite(s.v_m_per_s) for s in states)

    def sample(self, t_ns: int, readout: Readout, counters: Counters) -> Sample:
        x, v, y, stop, touched = [], [], [], [], []
        inputs = []
        ahead = self.state.ahead
        for axis in AXES:
            trajectory = ahead[axis]
            events = trajectory.contacts
            known = len(events)
            # the input before the walker moves: it forgets breakpoints it passes (compaction),
            # and the increment needs them since the previous sample
            inputs.append(trajectory.segment_lists)
            state = trajectory.state_at(t_ns)
            found = len(events) - known
            touched.append(found)
            observer = trajectory.observer
            if observer is not None:
                y.append(observer.output(t_ns, state.x_m))
            if found:
                for event in events[known:]:
                    counters.last_impact_speed_m_per_s = event.impact_speed_m_per_s
                    if event.pull_in:
                        counters.pull_ins += 1
                        counters.last_pull_in_axis = axis
                counters.contacts += found
            if events:
                events.clear()  # counted: the walker need not keep them
            x.append(state.x_m)
            v.append(state.v_m_per_s)
            stop.append(state.stop)
        front = (y[0], y[1], y[2]) if y else None
        displacement, capacitance, reading = readout.sample(t_ns, (x[0], x[1], x[2]), front)
        terms = readout.last_sample_terms_mps2
        gains = self.increments.gains
        held = [
            terms[0] + (displacement[0] - x[0]) * gains[0],
            terms[1] + (displacement[1] - x[1]) * gains[1],
            terms[2] + (displacement[2] - x[2]) * gains[2],
        ]
        d0, d1, d2 = self.increments.sample(
            t_ns,
            x_m=x,
            v_m_per_s=v,
            stop=stop,
            touched=touched,
            segments=inputs,
            held_mps2=held,
        )
        carry = self.state.carry_m_per_s
        if carry != (0.0, 0.0, 0.0):  # owed since a late command: paid once, then cleared
            d0, d1, d2 = d0 + carry[0], d1 + carry[1], d2 + carry[2]
            self.state = replace(self.state, carry_m_per_s=(0.0, 0.0, 0.0))
        return _open_loop_sample(
            t_ns,
            displacement,
            (v[0], v[1], v[2]),
            capacitance,
            reading,
            (stop[0], stop[1], stop[2]),
            readout.opposite_sample(displacement),
            (d0, d1, d2),
        )

    def advance(self, target_ns: int) -> None:
        trailing = self.state.trailing
        states = {axis: trailing[axis].state_at(target_ns) for axis in AXES}
        for walker in trailing.values():
            walker.contacts.clear()  # the sample walkers count them
        origins = {
            axis: walker.piece
            for axis, walker in trailing.items()
            if walker.observer is None and walker.piece.offset_s == 0.0
        }
        anchor = Anchor(target_ns, states, _filter_states(trailing), origins)
        state = self.state  # once per command: the fields, without replace()'s generic copy
        self.state = Walkers(anchor, state.ahead, state.trailing, state.carry_m_per_s)

    def hand_over(self, last_ns: int) -> bool:
        ahead = self.state.ahead
        states = {axis: ahead[axis].state_at(last_ns) for axis in AXES}
        anchor = Anchor(last_ns, states, _filter_states(ahead))
        self.state = replace(self.state, anchor=anchor)
        return anchor.finite

    def reconfigure(self, job: Rebuild) -> None:
        self.rebuild(job)
        # the new models take over at the last sample (hand_over): whole intervals only
        self.increments.retune([job.axes[axis] for axis in AXES])

    def snapshot(self) -> Walkers:
        return self.state

    def restore(self, saved: object) -> None:
        assert isinstance(saved, Walkers)
        self.state = saved


@dataclass(frozen=True)
class LoopAnchor:
    """The force-feedback engine's state: the anchor [int ns] (a checkpoint of the loop)."""

    ns: int


class ForceFeedbackLive(LiveEngine):
    """``readout_mode: force_feedback``: the sigma-delta loop is the motion and the reading;
    a changed input restarts it from its latest checkpoint at or before the change."""

    def __init__(self, settings: LoopSettings, start_ns: int) -> None:
        self.settings = settings
        self.state = LoopAnchor(start_ns)
        #: The running loop (None until the first rebuild, and after a reset).
        self.loop: LiveLoop | None = None

    @property
    def anchor_ns(self) -> int:
        return self.state.ns

    def covariance(self, readout: Readout) -> tuple[float, ...]:
        return UNKNOWN_COVARIANCE  # the in-band noise is tonal, not white

    def clipped(self, readout: Readout) -> int:
        return 0 if self.loop is None else sum(self.loop.overloads.values())

    def reset(self, axes: dict[str, AxisModel], readout: Readout, t_ns: int) -> None:
        self.state = LoopAnchor(t_ns)
        self.loop = None

    def rebuild(self, job: Rebuild) -> None:
        """Start the loop at the anchor, or restart it where the input changed."""
        segments = job.inputs.segments
        if self.loop is None:
            self.loop = LiveLoop(
                job.axes,
                self.settings,
                segments,
                origin_ns=self.anchor_ns,
                output_rate_hz=job.readout.rate_hz,
                readout=job.readout,
            )
            return
        if not job.inputs.finite(job.axes):
            return  # refused by the caller (its finite check), which puts the old input back
        changes = (
            job.before[axis].first_difference_ns(segments[axis], self.anchor_ns) for axis in AXES
        )
        found = [change for change in changes if change is not None]
        self.loop.update(segments, changed_ns=min(found) if found else None)

    def finite(self, last_ns: int) -> bool:
        return True  # a bounded force on a mass between stops

    def sample(self, t_ns: int, readout: Readout, counters: Counters) -> Sample:
        """The loop's sample at ``t_ns`` (:meth:`LiveLoop.sample`) as the node publishes it."""
        loop = self._running()
        out = loop.sample(t_ns)
        counters.contacts = loop.contacts
        if loop.contacts:
            counters.last_impact_speed_m_per_s = loop.last_impact_speed_m_per_s
        readings = out.readings
        assert readings.delta_velocity_m_per_s is not None and readings.pulse_count is not None
        d0, d1, d2 = readings.delta_velocity_m_per_s[0].tolist()
        n0, n1, n2 = readings.pulse_count[0].tolist()
        x0, x1, x2 = readings.displacement_m[0].tolist()
        c0, c1, c2 = readings.capacitance_f[0].tolist()
        a0, a1, a2 = readings.acceleration_mps2[0].tolist()
        opposite = readings.opposite_capacitance_f
        plate2 = None
        if opposite is not None:
            o0, o1, o2 = opposite[0].tolist()
            plate2 = (o0, o1, o2)
        return Sample(
            t_ns,
            (x0, x1, x2),
            out.velocity_m_per_s,
            (c0, c1, c2),
            (a0, a1, a2),
            out.at_stop,
            opposite_capacitance_f=plate2,
            delta_velocity_m_per_s=(d0, d1, d2),
            pulse_count=(n0, n1, n2),
        )

    def anchor_after_sample(self, window_start_ns: int) -> int | None:
        return window_start_ns  # a checkpoint per sample: forget those past the window

    def advance(self, target_ns: int) -> None:
        # the anchor is the latest checkpoint at or before the target
        self.state = LoopAnchor(max(self.anchor_ns, self._running().forget(target_ns)))

    def hand_over(self, last_ns: int) -> bool:
        return True  # the loop hands over at its edge after the last sample (reconfigure)

    def reconfigure(self, job: Rebuild) -> None:
        resume = self._running().reconfigure(
            job.axes, job.inputs.segments, output_rate_hz=job.readout.rate_hz
        )
        self.state = LoopAnchor(resume)

    def snapshot(self) -> LoopAnchor:
        return self.state

    def restore(self, saved: object) -> None:
        assert isinstance(saved, LoopAnchor)
        self.state = saved

    def _running(self) -> LiveLoop:
        assert self.loop is not None, 'rebuilt at start and after every reset'
        return self.loop


def _open_loop_sample(
    t_ns: int,
    displacement_m: tuple[float, float, float],
    velocity_m_per_s: tuple[float, float, float],
    capacitance_f: tuple[float, float, float],
    acceleration_mps2: tuple[float, float, float],
    at_stop: tuple[int, int, int],
    opposite_capacitance_f: tuple[float, float, float] | None,
    delta_velocity_m_per_s: tuple[float, float, float],
) -> Sample:
    """``Sample(...)`` of an open-loop sample (no pulse count), its fields set directly: the
    same frozen value, without the generic ``__init__``'s ``object.__setattr__`` per field
    (once per sample; a test holds the two equal)."""
    sample: Sample = object.__new__(Sample)
    sample.__dict__.update(
        stamp_ns=t_ns,
        displacement_m=displacement_m,
        velocity_m_per_s=velocity_m_per_s,
        capacitance_f=capacitance_f,
        acceleration_mps2=acceleration_mps2,
        at_stop=at_stop,
        opposite_capacitance_f=opposite_capacitance_f,
        delta_velocity_m_per_s=delta_velocity_m_per_s,
        pulse_count=None,
    )
    return sample


def _increments(axes: dict[str, AxisModel], t_ns: int) -> OpenLoopIncrements:
    """The increments of axes at rest at ``t_ns``."""
    models = [axes[axis] for axis in AXES]
    return OpenLoopIncrements(models, start_ns=t_ns, states=[m.rest_state for m in models])


def _carry(state: Walkers, job: Rebuild) -> tuple[float, float, float]:
    """What the next increment owes after a rebuild from the anchor: per axis
    ``(J_new - J_old) / m`` over ``(anchor, last sample]`` [m/s], added to what was owed.

    The samples in that span were given under the old input, and the increments carry the
    old motion's state at the last sample, so their sum telescopes to ``J_old / m`` there
    plus the rest; the difference of the impulses makes the sums from the next sample on
    offline's (the samples after it are offline's one by one).
    """
    begin, end = state.anchor.ns, job.last_ns
    carry = list(state.carry_m_per_s)
    if end > begin:
        span = (np.array([begin], dtype=np.int64), np.array([end], dtype=np.int64))
        for i, axis in enumerate(AXES):
            new = job.inputs.segments[axis]
            old = job.before.get(axis)
            j_new = float(impulse_n_s(new, *span)[0])
            j_old = 0.0 if old is None else float(impulse_n_s(old, *span)[0])
            if j_new != j_old:
                carry[i] += (j_new - j_old) / job.axes[axis].oscillator.mass_kg
    return carry[0], carry[1], carry[2]


def _origin(
    anchor: Anchor, axis: str, segments: InputSegments
) -> tuple[int, AxisState, InputSegments]:
    """Where a rebuilt walker of ``axis`` starts [int ns], its state there, and its input:
    the anchor's piece (:attr:`Anchor.origins`) before the input from the anchor on, else
    the anchor itself."""
    piece = anchor.origins.get(axis)
    if piece is None or not segments.start_ns.size:
        return anchor.ns, anchor.states[axis], segments
    given = segments.preceded(piece.base_ns, piece.force_n, piece.slope_n_per_s, at_ns=anchor.ns)
    return piece.base_ns, piece.state, given


def _filter_states(walkers: dict[str, AxisTrajectory]) -> dict[str, tuple[float, ...]]:
    """The readout filter state each walker carries (empty without a filter)."""
    return {
        axis: () if walker.observer is None else walker.observer.state
        for axis, walker in walkers.items()
    }


def _all_finite(*groups: Iterable[object]) -> bool:
    """Whether every number in the groups (states, tuples of floats) is finite."""
    for group in groups:
        for item in group:
            if isinstance(item, AxisState):
                values: Iterable[float] = (item.x_m, item.v_m_per_s)
            else:
                values = item  # type: ignore[assignment]
            if not all(math.isfinite(value) for value in values):
                return False
    return True
