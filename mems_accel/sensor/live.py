"""The live sensor: commands arriving in real time, samples evaluated on the clock.

:class:`LiveSensor` holds no ROS types (the node feeds it integer-nanosecond times and plain
values), so its behaviour is tested without a graph. It keeps:

- an *anchor*: the exact state of every axis at ``anchor_ns``, no later than
  ``max_command_latency`` before the last sample, and the commands from there on;
- a trajectory per axis from the anchor, evaluated forward at each sample.

The commands and the input force segments they make are a :class:`CommandInput`
(:mod:`mems_accel.sensor.commands`); this module propagates the state and makes the samples.

A command acts from its header stamp. When it arrives after samples past its stamp were
published, the trajectories are rebuilt from the anchor with the command in place
("re-propagated from the stamp"): what was published stays published, and every later sample
is what the model gives with the command acting from its stamp. A stamp older than the window
or in the future acts on arrival instead and is counted. A zero stamp means "now".

The motion is one engine's (:mod:`mems_accel.sensor.live_engines`), chosen once from
``loop``: :class:`~.live_engines.OpenLoopLive` (the trajectories and the open-loop readout)
or, in ``readout_mode: force_feedback``, :class:`~.live_engines.ForceFeedbackLive` (the
sigma-delta loop of :mod:`mems_accel.readout.sigma_delta` run live: its checkpoints, one per
sample, are where a changed input restarts it, and the anchor is one of them). A refused
command swaps back one frozen :class:`Snapshot`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..config.params import InputHold
from ..constants import AXES
from ..device.model import AxisModel
from ..motion.dynamics import NS_PER_S
from ..motion.trajectory import AxisState
from ..readout.chain import IDENTITY, Readout, apply_matrix
from ..readout.sigma_delta import LoopSettings
from .commands import CommandInput, CommandKind, Triple
from .live_engines import (
    Counters,
    ForceFeedbackLive,
    LiveEngine,
    OpenLoopLive,
    Rebuild,
    Sample,
)
from .loop import LiveLoop

__all__ = ['Counters', 'LiveSensor', 'Outcome', 'Sample', 'Snapshot', 'seconds_to_ns']

Outcome = Literal['applied', 'late', 'future', 'rejected']


@dataclass(frozen=True)
class Snapshot:
    """What a command may change before it is refused: the commands (a copy) and the
    engine's frozen state (its anchor and motion), put back as one value."""

    input: CommandInput
    engine: object


class LiveSensor:
    """Exact real-time model of the three axes, with late commands and end stops.

    Parameters
    ----------
    axes
        The per-axis models (``Sensor.axes``).
    start_ns
        The first instant [int ns]; the proof mass is at rest there.
    hold
        ``'zoh'`` or ``'foh'``. A live first-order hold cannot know the next command: after
        the newest command it extrapolates the slope of the last two, and when the next one
        arrives the segment between them is re-propagated with the true slope (exact when
        the command period is within ``max_command_latency_ns``).
    max_command_latency_ns
        How far in the past a command's stamp may lie and still act from its stamp.
    readout
        Noise and electronics (:class:`~mems_accel.readout.chain.Readout`); none by default.
        With ``loop``, only its output-referred terms (biases, drift) and input matrix act.
    loop
        The force-feedback loop (``readout_mode: force_feedback``); None: open loop.
    """

    def __init__(
        self,
        axes: dict[str, AxisModel],
        *,
        start_ns: int,
        hold: InputHold = 'zoh',
        max_command_latency_ns: int = 5_000_000,
        readout: Readout | None = None,
        loop: LoopSettings | None = None,
    ) -> None:
        self.axes = dict(axes)
        self.readout = readout or Readout(self.axes, rate_hz=1000.0)
        self.hold: InputHold = hold
        self.max_command_latency_ns = max_command_latency_ns
        self.counters = Counters()
        #: The commands and the input segments they make (:mod:`mems_accel.sensor.commands`).
        self._input = CommandInput()
        self.loop_settings = loop
        #: The one place the readout mode is decided.
        self._engine: LiveEngine = (
            OpenLoopLive(self.axes, self.readout, start_ns)
            if loop is None
            else ForceFeedbackLive(loop, start_ns)
        )
        self._last_ns = start_ns
        self._now_ns = start_ns
        self._at_stop: tuple[int, ...] = (0, 0, 0)
        self._rebuild()

    @property
    def last_sample_ns(self) -> int:
        """The latest instant evaluated."""
        return self._last_ns

    @property
    def _window_start_ns(self) -> int:
        """The oldest stamp a command can still act from [int ns]: the window
        ``max_command_latency_ns`` before the last sample, not before the clock. What counts is
        what has been published: a command that comes before any sample past its stamp is on
        time however far the clock has run (a loaded node on sim time takes it late, but before
        it samples past it)."""
        return self._last_ns - self.max_command_latency_ns

    @property
    def at_stop(self) -> tuple[int, ...]:
        """Per axis, the stop the proof mass rests on at the last sample (-1, 0, +1)."""
        return self._at_stop

    @property
    def clipped(self) -> int:
        """Readings on the end of the range so far: clipped by the ADC (open loop) or on
        the loop's end code (force feedback: an overload)."""
        return self._engine.clipped(self.readout)

    @property
    def covariance(self) -> tuple[float, ...]:
        """The Imu ``linear_acceleration_covariance`` [(m/s^2)^2]: the readout's in open
        loop; unknown (zeros, REP 145) in force feedback, whose in-band noise is tonal."""
        return self._engine.covariance(self.readout)

    @property
    def _anchor_ns(self) -> int:
        return self._engine.anchor_ns

    @property
    def _anchor_states(self) -> dict[str, AxisState]:
        """The open-loop anchor's states (where the tests plant a fault)."""
        assert isinstance(self._engine, OpenLoopLive)
        return self._engine.state.anchor.states

    @property
    def _loop(self) -> LiveLoop | None:
        """The running force-feedback loop (None in open loop)."""
        return self._engine.loop if isinstance(self._engine, ForceFeedbackLive) else None

    # -- commands ---------------------------------------------------------------------------

    def command(
        self,
        kind: CommandKind,
        stamp_ns: int,
        values: Sequence[float],
        *,
        now_ns: int,
    ) -> Outcome:
        """Apply an acceleration [m/s^2] or force [N] command (x, y, z) stamped ``stamp_ns``.

        Returns how it was taken; a rejected command (non-finite values, or one that would
        drive the state non-finite) changes nothing: the :class:`Snapshot` taken before it
        is put back.
        """
        self._now_ns = max(self._now_ns, now_ns)
        now = self._now_ns
        given = tuple(map(float, values))
        if len(given) != len(AXES) or not all(map(math.isfinite, given)):
            return self._reject(f'{kind} command {given} is not three finite numbers')
        matrix = self.readout.input_matrix
        if kind == 'accel' and matrix != IDENTITY:  # scale, misalignment, cross-axis
            given = tuple(apply_matrix(matrix, np.array([given]))[0].tolist())
        triple: Triple = (given[0], given[1], given[2])
        outcome: Outcome = 'applied'
        if stamp_ns == 0:
            stamp_ns = now
        elif stamp_ns > now:
            outcome, stamp_ns = 'future', now
        elif stamp_ns < self._window_start_ns:
            outcome, stamp_ns = 'late', now
        if self.hold == 'zoh' and self._input.repeats(kind, stamp_ns, triple):
            # The held value again, from a later stamp: the input does not change.
            return self._count(outcome)
        if self._append(kind, stamp_ns, triple, now):
            return self._count(outcome)
        saved = self._snapshot()
        self._advance_anchor(min(stamp_ns, self._window_start_ns))
        self._input.insert(kind, max(stamp_ns, self._anchor_ns), triple)
        if not self._rebuild() or not self._engine.finite(self._last_ns):
            self._restore(saved)
            return self._reject(f'{kind} command {triple} would drive the state non-finite')
        return self._count(outcome)

    def _snapshot(self) -> Snapshot:
        return Snapshot(self._input.copy(), self._engine.snapshot())

    def _restore(self, saved: Snapshot) -> None:
        self._input = saved.input
        self._engine.restore(saved.engine)

    def _append(
        self,
        kind: CommandKind,
        stamp_ns: int,
        triple: Triple,
        now: int,
    ) -> bool:
        """The fast path: a held (ZOH) command after every other one and every sample.

        Then the input only gains a breakpoint at its end, and the walkers (which have not
        reached it) take it without a rebuild. Returns False when the general path is needed
        (always where the engine does not append: the loop restarts from a checkpoint).
        """
        latest = self._input.latest_ns(default=self._anchor_ns)
        if not self._engine.appends:
            return False
        if self.hold != 'zoh' or stamp_ns < self._last_ns or stamp_ns <= latest:
            return False
        forces = self._input.appended_forces(self.axes, kind, triple)
        if forces is None:
            return False  # the general path rejects it with its reason
        self._input.append(kind, stamp_ns, triple, forces)
        self._engine.append(stamp_ns, forces)
        self._advance_anchor(min(stamp_ns, self._window_start_ns))
        return True

    def _count(self, outcome: Outcome) -> Outcome:
        self.counters.applied += 1
        if outcome == 'late':
            self.counters.late += 1
        elif outcome == 'future':
            self.counters.future += 1
        return outcome

    def _reject(self, reason: str) -> Outcome:
        self.counters.rejected += 1
        self.counters.last_rejection = reason
        return 'rejected'

    # -- model changes ----------------------------------------------------------------------

    def reconfigure(
        self, axes: dict[str, AxisModel], hold: InputHold, *, rate_hz: float | None = None
    ) -> None:
        """Switch to new axis models and hold at the last sample, with no jump in the state.

        ``rate_hz``: a new output rate for the readout's white noise band. A state that is
        not finite (never expected: see :meth:`sample`) restarts at rest instead. In force
        feedback the new models act from the loop edge after the last sample.
        """
        finite = self._engine.hand_over(self._last_ns)
        self._trim()
        self.axes = dict(axes)
        self.hold = hold
        before = self.readout.input_matrix
        self.readout.retune(self.axes, rate_hz=rate_hz or self.readout.rate_hz)
        self._realign(before, self.readout.input_matrix)
        if not finite:
            self._reset_to_rest()
            return
        segments = self._input.segments
        self._input.rebuild(self.axes, self.hold, self._anchor_ns)
        self._engine.reconfigure(
            Rebuild(self.axes, self.readout, self._input, segments, self._last_ns)
        )
        self._trim()

    def _realign(self, before: tuple[float, ...], after: tuple[float, ...]) -> None:
        """The held acceleration commands as the masses see them under a new input matrix
        (a temperature change moves the scale factor): ``M_after M_before^-1`` of each."""
        stream = self._input.streams['accel']
        if before == after or not stream:
            return
        old = np.asarray(before).reshape(3, 3)
        true = np.linalg.solve(old, np.array([values for _, values in stream]).T).T
        seen = apply_matrix(after, true).tolist()
        self._input.streams['accel'] = [
            (stamp, (row[0], row[1], row[2])) for (stamp, _), row in zip(stream, seen, strict=True)
        ]

    # -- samples ----------------------------------------------------------------------------

    def sample(self, t_ns: int) -> Sample:
        """The sensor at ``t_ns`` (non-decreasing from call to call).

        Every value is finite: the closed forms are written to stay finite over the parameter
        ranges and commands that would leave them are refused, so a non-finite state is a bug.
        As a safety net it is caught here: the model restarts at rest at ``t_ns`` with no
        input (until the next command), and ``counters.nonfinite_resets`` counts it.
        """
        t_ns = max(t_ns, self._last_ns)
        self._last_ns = t_ns
        self._now_ns = max(self._now_ns, t_ns)
        sample = self._sample(t_ns)
        if not _finite_sample(sample):
            self._reset_to_rest()
            sample = self._sample(t_ns)
            if not _finite_sample(sample):  # the readout's own state (noise): a fresh chain
                settings = self.readout.settings
                self.readout = Readout(self.axes, settings, rate_hz=self.readout.rate_hz)
                sample = self._sample(t_ns)
        target = self._engine.anchor_after_sample(self._window_start_ns)
        if target is not None:
            self._advance_anchor(target)
        return sample

    def _sample(self, t_ns: int) -> Sample:
        sample = self._engine.sample(t_ns, self.readout, self.counters)
        self._at_stop = sample.at_stop
        return sample

    def _reset_to_rest(self) -> None:
        """Restart at rest at the last sample, with no command (counted)."""
        self.counters.nonfinite_resets += 1
        self._engine.reset(self.axes, self.readout, self._last_ns)
        self._input.clear()
        self._rebuild()

    # -- internals --------------------------------------------------------------------------

    def _advance_anchor(self, target_ns: int) -> None:
        """Move the anchor forward to ``target_ns`` (never back, never past the samples)."""
        target_ns = min(target_ns, self._last_ns)
        if target_ns <= self._anchor_ns:
            return
        self._engine.advance(target_ns)
        self._trim()

    def _trim(self) -> None:
        """Forget what the anchor has passed: the history stays within the latency window.

        Everything a rebuild or a late command can still need starts at the anchor
        (:meth:`CommandInput.trim`), so memory and the cost per command stay flat however
        long the node runs.
        """
        self._input.trim(self._anchor_ns)

    def _rebuild(self) -> bool:
        """The engine's motion from the anchor under the input rebuilt from the commands.

        False, with the engine untouched, when that input is not one the models can
        integrate (:meth:`CommandInput.finite`: a force or slope beyond the float range). A
        command then also checks the engine's state at the last sample, never later: the
        walkers must not run ahead of the samples still to come.
        """
        before = self._input.segments
        self._input.rebuild(self.axes, self.hold, self._anchor_ns)
        if not self._input.finite(self.axes):
            return False
        self._engine.rebuild(Rebuild(self.axes, self.readout, self._input, before, self._last_ns))
        return True


def _finite_sample(sample: Sample) -> bool:
    """Whether every value of the sample's four triples is finite (once per sample)."""
    isfinite = math.isfinite
    for group in (
        sample.displacement_m,
        sample.velocity_m_per_s,
        sample.capacitance_f,
        sample.acceleration_mps2,
    ):
        for value in group:
            if not isfinite(value):
                return False
    return True


def seconds_to_ns(seconds: float) -> int:
    """Seconds to integer nanoseconds, rounded."""
    return round(seconds * NS_PER_S)
