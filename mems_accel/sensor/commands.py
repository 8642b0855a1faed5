"""The live sensor's input: the commands it holds and the force segments they make per axis.

:class:`CommandInput` is the half of :class:`~mems_accel.sensor.live.LiveSensor` that knows
commands: the streams of acceleration and force commands (stamp [int ns], values per axis) from
shortly before the anchor on, and the piecewise input force per axis they hold to
(:class:`~mems_accel.motion.inputs.InputSegments`, bias included). The other half, the
trajectories and samples, lives in ``live.py``.
"""

from __future__ import annotations

import bisect
import math
from typing import Literal

import numpy as np

from ..config.params import InputHold
from ..constants import AXES
from ..device.model import AxisModel
from ..motion.inputs import InputSegments, hold_commands

CommandKind = Literal['accel', 'force']
#: Values per axis (x, y, z): acceleration [m/s^2] or force [N].
Triple = tuple[float, float, float]

#: Commands kept before the anchor per stream: enough for a first-order hold's slope.
HISTORY = 2


class CommandInput:
    """The commands per kind, in stamp order, and the input force segments per axis."""

    def __init__(self) -> None:
        self.streams: dict[CommandKind, list[tuple[int, Triple]]] = {'accel': [], 'force': []}
        self._segments: dict[str, InputSegments] = {}
        # While held commands are appended (and the anchor trims), the segments as lists
        # (start [int ns], force [N], slope [N/s]) per axis: made into arrays when read.
        self._lists: dict[str, tuple[list[int], list[float], list[float]]] | None = None

    @property
    def segments(self) -> dict[str, InputSegments]:
        """The input force per axis [N] (bias included); read them, never write."""
        if self._lists is not None:
            self._segments = {
                axis: InputSegments(
                    np.array(starts, dtype=np.int64),
                    np.array(forces, dtype=np.float64),
                    np.array(slopes, dtype=np.float64),
                )
                for axis, (starts, forces, slopes) in self._lists.items()
            }
            self._lists = None
        return self._segments

    @segments.setter
    def segments(self, segments: dict[str, InputSegments]) -> None:
        self._segments = segments
        self._lists = None

    def copy(self) -> CommandInput:
        """An independent copy (to put back when a command is refused)."""
        other = CommandInput()
        other.streams = {kind: list(stream) for kind, stream in self.streams.items()}
        other.segments = dict(self.segments)
        return other

    def clear(self) -> None:
        """No command any more (the segments follow at the next :meth:`rebuild`)."""
        self.streams = {'accel': [], 'force': []}

    def latest_ns(self, default: int) -> int:
        """The newest stamp of any command, ``default`` without one [int ns]."""
        accel, force = self.streams['accel'], self.streams['force']
        if not force:
            return accel[-1][0] if accel else default
        return max(accel[-1][0], force[-1][0]) if accel else force[-1][0]

    def repeats(self, kind: CommandKind, stamp_ns: int, values: Triple) -> bool:
        """Whether ``values`` from ``stamp_ns`` only repeats the newest command of its kind."""
        stream = self.streams[kind]
        return bool(stream) and stream[-1][0] <= stamp_ns and stream[-1][1] == values

    def appended_forces(
        self, axes: dict[str, AxisModel], kind: CommandKind, values: Triple
    ) -> dict[str, float] | None:
        """The input force per axis [N] once a held command ``values`` follows every other.

        Summed as :meth:`rebuild` sums it, ``(m a + F) + bias`` from the held values of each
        stream (not the previous force plus the change): an appended command gives the bits
        a rebuild, and the offline input, give. None when a force, or its ratio to the mass
        or the stiffness, would not be finite.
        """
        held: dict[CommandKind, Triple | None] = {
            name: stream[-1][1] if stream else None for name, stream in self.streams.items()
        }
        held[kind] = values
        accel, given = held['accel'], held['force']
        forces = {}
        for column, axis in enumerate(AXES):
            model = axes[axis]
            force = 0.0
            if accel is not None:
                force = 0.0 + accel[column] * model.proof_mass_kg
            if given is not None:
                force = force + given[column]
            bias = model.operating_point.bias_force_n
            if bias != 0.0:
                force = force + bias
            if not (
                math.isfinite(force)
                and math.isfinite(force / model.proof_mass_kg)
                and math.isfinite(force / model.stiffness_n_per_m)
            ):
                return None
            forces[axis] = force
        return forces

    def append(
        self, kind: CommandKind, stamp_ns: int, values: Triple, forces: dict[str, float]
    ) -> None:
        """A held command after every other: its stream and each axis's segments end with it.

        The segments grow as lists (what :meth:`InputSegments.appended` gives, once made
        into arrays): a node appends one per command and reads them only on a rebuild.
        """
        lists = self._lists
        if lists is None:
            lists = self._lists = {
                axis: (
                    segments.start_ns.tolist(),
                    segments.force_n.tolist(),
                    segments.slope_n_per_s.tolist(),
                )
                for axis, segments in self._segments.items()
            }
        for axis, force in forces.items():
            starts, given, slopes = lists[axis]
            starts.append(int(stamp_ns))
            given.append(float(force))
            slopes.append(0.0)
        self.streams[kind].append((stamp_ns, values))

    def insert(self, kind: CommandKind, stamp_ns: int, values: Triple) -> None:
        """A command anywhere in its stream (the segments follow at :meth:`rebuild`)."""
        stream = self.streams[kind]
        stream.append((stamp_ns, values))
        stream.sort(key=lambda item: item[0])

    def rebuild(self, axes: dict[str, AxisModel], hold: InputHold, anchor_ns: int) -> None:
        """The segments per axis from the commands, held by ``hold``, biased from the anchor."""
        segments = {axis: InputSegments.empty() for axis in AXES}
        for kind, stream in self.streams.items():
            if not stream:
                continue
            stamps = [item[0] for item in stream]
            for column, axis in enumerate(AXES):
                held = hold_commands(
                    stamps, [item[1][column] for item in stream], hold, extrapolate=True
                )
                if kind == 'accel':
                    held = held.scaled(axes[axis].proof_mass_kg)
                with np.errstate(over='ignore', invalid='ignore'):  # refused by finite()
                    segments[axis] = segments[axis] + held
        self.segments = {axis: axes[axis].with_bias(segments[axis], anchor_ns) for axis in AXES}

    def trim(self, anchor_ns: int) -> None:
        """Forget what the anchor has passed.

        Kept: the commands after the anchor and :data:`HISTORY` before it (a first-order
        hold's slope), and the input from the segment that holds at the anchor on.
        """
        for stream in self.streams.values():
            # more than HISTORY at or before the anchor (the stream is in stamp order)
            if len(stream) > HISTORY and stream[HISTORY][0] <= anchor_ns:
                first = bisect.bisect_right(stream, anchor_ns, key=lambda item: item[0])
                del stream[: first - HISTORY]
        if self._lists is not None:
            for starts, forces, slopes in self._lists.values():
                first = bisect.bisect_right(starts, anchor_ns) - 1
                if first > 0:
                    del starts[:first], forces[:first], slopes[:first]
            return
        for axis, segments in self._segments.items():
            first = int(segments.start_ns.searchsorted(anchor_ns, side='right')) - 1
            if first > 0:
                self._segments[axis] = InputSegments(
                    segments.start_ns[first:].copy(),
                    segments.force_n[first:].copy(),
                    segments.slope_n_per_s[first:].copy(),
                )

    def finite(self, axes: dict[str, AxisModel]) -> bool:
        """Whether every axis's segments are an input its model can integrate
        (:meth:`InputSegments.finite`)."""
        return all(
            self.segments[axis].finite(axes[axis].proof_mass_kg, axes[axis].stiffness_n_per_m)
            for axis in AXES
        )
