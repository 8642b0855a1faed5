"""The Python API: a three-axis sensor built from parameters, simulated over arrays.

>>> import numpy as np
>>> from mems_accel import Commands, Sensor
>>> sensor = Sensor.from_values({'damping_n_s_per_m': 0.0})
>>> stamps = np.arange(0, 1_000_000, 1_000)             # 1 ms at 1 MHz [ns]
>>> step = Commands(stamps_ns=[0], values=[[9.80665, 0.0, 0.0]])  # 1 g on x at t = 0
>>> result = sensor.simulate(stamps, accel_mps2=step)
>>> peak = result.displacement_m[:, 0].max()
>>> round(float(peak / sensor.axes['x'].sensitivity_m_per_mps2 / 9.80665), 3)  # 100 % overshoot
2.0
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from ..config.params import InputHold, SensorParams, load_parameter_file, parse_assignments
from ..constants import AXES
from ..device.model import AxisModel, build_axes
from ..errors import CommandError
from ..motion.dynamics import FloatArray
from ..motion.inputs import InputSegments, IntArray, hold_commands
from ..motion.sampling import median_rate_hz
from ..motion.simulate import PreparedAxis
from ..motion.trajectory import AxisState, ContactEvent
from ..readout.chain import IDENTITY, Readout, ReadoutSettings, apply_matrix
from .engines import Engine, engine_for


@dataclass(frozen=True)
class Commands:
    """A command stream: ``values[i]`` (one column per axis x, y, z) from ``stamps_ns[i]``."""

    stamps_ns: ArrayLike
    values: ArrayLike


@dataclass(frozen=True)
class SimulationResult:
    """What the sensor reports at each output stamp, per axis (columns x, y, z).

    Attributes
    ----------
    stamps_ns
        Output stamps [int ns].
    displacement_m
        Proof-mass displacement [m], positive in the direction of the specific force.
    velocity_m_per_s
        Proof-mass velocity [m/s].
    capacitance_f
        Sense capacitance of plate 1 (the electrode x > 0 approaches), ``eps0 A / (d0 - x)`` [F].
    acceleration_mps2
        The statically calibrated reading ``(k / m) x`` [m/s^2] (the Imu value).
    contacts
        Per axis, every time the proof mass reached a stop (in force feedback: at a loop
        edge, the first :data:`~mems_accel.readout.sigma_delta.MAX_EVENTS`).
    overloads
        Per axis, outputs of the force-feedback loop on its end code (beyond ``+-F_fb / m``;
        empty in open loop, where the ADC's clip is the readout's ``clipped``).
    opposite_capacitance_f
        The second plate of a differential device, ``eps0 A / (d0 + x)`` [F]; None
        single-sided.
    delta_velocity_m_per_s
        The velocity increment the sensor measures over (previous stamp, this stamp] [m/s],
        the first from ``start_ns`` (``docs/delta_velocity.md``).
    pulse_count
        Force feedback: the net feedback pulses over the same intervals, in code steps
        (whole numbers); None in open loop.
    """

    stamps_ns: IntArray
    displacement_m: FloatArray
    velocity_m_per_s: FloatArray
    capacitance_f: FloatArray
    acceleration_mps2: FloatArray
    contacts: dict[str, tuple[ContactEvent, ...]]
    overloads: dict[str, int] = field(default_factory=dict)
    opposite_capacitance_f: FloatArray | None = None
    delta_velocity_m_per_s: FloatArray | None = None
    pulse_count: FloatArray | None = None


class Sensor:
    """A three-axis CMOS-MEMS accelerometer: geometry, per-axis models, simulation.

    Parameters
    ----------
    params
        The sensor's parameters; the paper's device when omitted.
    """

    def __init__(self, params: SensorParams | None = None) -> None:
        self.params = params or SensorParams()
        self.axes: dict[str, AxisModel] = build_axes(self.params)

    @cached_property
    def engine(self) -> Engine:
        """The readout engine of ``params.readout_mode`` (:func:`~.engines.engine_for`),
        made on first use: it raises ``ParameterError`` when the mode cannot run on these
        parameters."""
        return engine_for(self.params)

    @classmethod
    def from_values(cls, values: Mapping[str, object]) -> Sensor:
        """Build from flat parameter names (``{'z.rest_gap_m': 3e-6}``) over the defaults."""
        return cls(SensorParams.from_values(values))

    @classmethod
    def from_params_file(cls, path: str | Path, *, overrides: Iterable[str] = ()) -> Sensor:
        """Build from the node's YAML file, with ``NAME=VALUE`` overrides applied on top."""
        values = {**load_parameter_file(path), **parse_assignments(overrides)}
        return cls.from_values(values)

    def input_segments(
        self,
        *,
        accel_mps2: Commands | None = None,
        force_n: Commands | None = None,
        hold: InputHold | None = None,
    ) -> dict[str, InputSegments]:
        """The force on each proof mass, ``u = m M a + F``, as piecewise-linear segments.

        ``M`` (:func:`~mems_accel.readout.chain.input_matrix`): scale factor, misalignment and
        cross-axis sensitivity on the specific force; the identity by default.

        Raises
        ------
        CommandError
            Values not of shape (N, 3), non-finite values, or finite values whose force or
            first-order-hold slope leaves the float range (1e308 then -1e308 m/s^2).
        """
        hold = hold or self.params.input_hold
        matrix = ReadoutSettings.of(self.params).matrix_at(self.params.temperature_k)
        streams = [(accel_mps2, True), (force_n, False)]
        segments = {axis: InputSegments.empty() for axis in AXES}
        for commands, is_accel in streams:
            if commands is None:
                continue
            values = np.asarray(commands.values, dtype=np.float64)
            if values.ndim != 2 or values.shape[1] != len(AXES):
                raise CommandError(f'command values must have shape (N, 3), got {values.shape}')
            if is_accel and matrix != IDENTITY:
                values = apply_matrix(matrix, values)
            for column, axis in enumerate(AXES):
                model = self.axes[axis]
                held = hold_commands(commands.stamps_ns, values[:, column], hold)
                if is_accel:
                    held = held.scaled(model.proof_mass_kg)
                with np.errstate(over='ignore', invalid='ignore'):
                    segments[axis] = segments[axis] + held
                for what in (held, segments[axis]):
                    if not what.finite(model.proof_mass_kg, model.stiffness_n_per_m):
                        kind = 'accel' if is_accel else 'force'
                        message = (
                            f'{kind} commands on {axis} give a non-finite input (a force or '
                            f'a {hold} slope beyond the float range): the model cannot '
                            'integrate it'
                        )
                        raise CommandError(message)
        return segments

    def prepare(
        self,
        *,
        accel_mps2: Commands | None = None,
        force_n: Commands | None = None,
        hold: InputHold | None = None,
        start_ns: int,
        end_ns: int,
        state: Mapping[str, AxisState] | None = None,
        filter_state: Mapping[str, tuple[float, ...] | None] | None = None,
    ) -> dict[str, PreparedAxis]:
        """Every axis under the commands, from its rest state at ``start_ns`` to ``end_ns``.

        The rest state and the constant electrostatic force come from the axis model
        (:attr:`AxisModel.rest_state`, :meth:`AxisModel.with_bias`). ``state``: per axis, the
        exact state at ``start_ns`` instead (where a stretch under other axis models ended:
        :meth:`PreparedAxis.state_at`), and ``filter_state`` the readout filter's there
        (:attr:`PreparedAxis.filter_state`; by default settled on the start displacement).
        """
        segments = self.input_segments(accel_mps2=accel_mps2, force_n=force_n, hold=hold)
        return self.prepare_segments(
            segments, start_ns=start_ns, end_ns=end_ns, state=state, filter_state=filter_state
        )

    def prepare_segments(
        self,
        segments: dict[str, InputSegments],
        *,
        start_ns: int,
        end_ns: int,
        state: Mapping[str, AxisState] | None = None,
        filter_state: Mapping[str, tuple[float, ...] | None] | None = None,
    ) -> dict[str, PreparedAxis]:
        """:meth:`prepare` under input force ``segments`` per axis [N] (bias added here)."""
        front = ReadoutSettings.of(self.params).front
        states = {axis: model.rest_state for axis, model in self.axes.items()}
        states.update(state or {})
        filters = dict(filter_state or {})
        return {
            axis: PreparedAxis(
                model.oscillator,
                model.stops,
                model.with_bias(segments[axis], start_ns),
                start_ns=start_ns,
                end_ns=end_ns,
                state=states[axis],
                observer=front.observer(
                    model.oscillator, start_ns, rest_m=states[axis].x_m, state=filters.get(axis)
                ),
            )
            for axis, model in self.axes.items()
        }

    def readout(self, *, rate_hz: float) -> Readout:
        """A fresh readout chain (noise from its seed) for outputs at ``rate_hz``."""
        return Readout(self.axes, ReadoutSettings.of(self.params), rate_hz=rate_hz)

    def simulate(
        self,
        stamps_ns: ArrayLike,
        *,
        accel_mps2: Commands | None = None,
        force_n: Commands | None = None,
        hold: InputHold | None = None,
        start_ns: int | None = None,
        state: Mapping[str, AxisState] | None = None,
    ) -> SimulationResult:
        """Exact response at ``stamps_ns`` [int ns] to acceleration and/or force commands.

        The proof mass is at rest at ``start_ns`` (default: the first output stamp or
        command, whichever is earlier), or per axis in ``state`` there (open loop only; a
        readout filter then starts settled on its displacement). ``hold`` defaults to
        ``params.input_hold``.
        The proof mass stops at ``+-(rest_gap_m - contact_gap_m)`` (see
        :mod:`mems_accel.motion.trajectory`); ``contacts`` lists when it reached a stop. Noise and
        electronics (:mod:`mems_accel.readout.chain`) apply as configured, with the median stamp
        spacing as the output rate; ``velocity_m_per_s`` is the noise-free velocity.
        """
        stamps = np.asarray(stamps_ns)
        if stamps.ndim != 1 or (stamps.size and not np.issubdtype(stamps.dtype, np.integer)):
            raise CommandError('output stamps must be a 1-D array of integer nanoseconds')
        stamps = stamps.astype(np.int64)
        if stamps.size and np.any(np.diff(stamps) < 0):
            raise CommandError('output stamps must not decrease')
        segments = self.input_segments(accel_mps2=accel_mps2, force_n=force_n, hold=hold)
        if start_ns is None:
            firsts = [int(s.start_ns[0]) for s in segments.values() if s.start_ns.size]
            firsts += [int(stamps.min())] if stamps.size else []
            start_ns = min(firsts, default=0)
        end_ns = int(stamps.max()) if stamps.size else start_ns
        rate = median_rate_hz(stamps, default_hz=1.0e3)
        run = self.engine.run(
            self, segments, start_ns=start_ns, end_ns=end_ns, rate_hz=rate, state=state
        )
        readings, v = run.block(stamps)
        return SimulationResult(
            stamps_ns=stamps,
            displacement_m=readings.displacement_m,
            velocity_m_per_s=v,
            capacitance_f=readings.capacitance_f,
            acceleration_mps2=readings.acceleration_mps2,
            contacts=run.contact_events,
            overloads=run.overloads,
            opposite_capacitance_f=readings.opposite_capacitance_f,
            delta_velocity_m_per_s=readings.delta_velocity_m_per_s,
            pulse_count=readings.pulse_count,
        )
