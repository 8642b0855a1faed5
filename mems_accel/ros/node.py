"""``sensor_node``: the live ROS 2 node (name ``mems_accel``).

Subscribes ``accel_cmd`` (AccelStamped), ``force_cmd`` (WrenchStamped) and ``imu_truth``
(sensor_msgs/Imu: a simulator's ideal IMU, the same input as ``accel_cmd``); publishes
``displacement``, ``capacitance`` (plate 1), with ``sense_topology: differential``
``capacitance_opposite`` (plate 2), and ``imu/data_raw`` on a grid of stamps at
``output_rate_hz`` of the node's clock (ROS time, or /clock with ``use_sim_time``), or with
``output_mode: on_input`` at the stamp of every input taken, and ``/diagnostics`` at about
1 Hz. Acceleration inputs are rotated into the sensor axes by ``mount_rpy_rad``. The physics
is :class:`mems_accel.sensor.live.LiveSensor`.

Timing: a timer wakes the node once per sample period, at most ``max_wake_rate_hz`` times a
second (default 1000, :data:`~mems_accel.config.params.MAX_WAKE_RATE_HZ`); each wake publishes
every grid instant up to the clock's now (a faster grid's a block of them through
:class:`~mems_accel.io.outputs.OutputStream`: the same samples, stamps and order as one
wake per sample), so a late wake (rcl timers drop late ticks) delays messages but never
changes or loses them. A clock that jumps back (a sim-time bag restarting) or a switch of
``use_sim_time`` at runtime resets the model (counted as a clock reset); one that jumps far
ahead starts the grid again at now (counted as skipped).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType, ROSClock
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message

from ..cli.common import ArgumentParser, one_line_warnings, single_threaded_blas
from ..config.params import NODE_NAME, warn_executable_sections
from ..constants import CELSIUS_ZERO_K
from ..device.model import build_axes
from ..errors import MemsAccelError
from ..io.messages import (
    ACCELERATION_TOPICS,
    COMMAND_TYPES,
    DIAGNOSTICS_TOPIC,
    TEMPERATURE_TOPIC,
    TEMPERATURE_TYPE,
    MessageFactory,
    OutputEncoder,
    diagnostic_array,
    output_types,
    read_command,
    stamp_to_ns,
)
from ..io.outputs import OutputStream
from ..motion.mounting import vector_to_sensor_axes
from ..readout.chain import Readout, ReadoutSettings
from ..sensor.commands import CommandKind
from ..sensor.engines import engine_for
from ..sensor.grid import MAX_CATCH_UP_S, SampleGrid, wake_period_ns
from ..sensor.health import HealthState, diagnose, softened
from ..sensor.inbox import COMMAND_BUDGET, INBOX_COMMANDS, CommandInbox
from ..sensor.live import LiveSensor, Sample, seconds_to_ns
from .inputs import frame_refusal
from .managed import ManagedNode
from .overrides import check_overrides, overrides_of, params_files, report_unused_qos_overrides
from .parameter_bridge import ParameterBridge, owned
from .qos import OVERRIDABLE, STATUS_DEPTH, sensor_qos
from .shutdown import StopSignals
from .startup import init_rclpy, own_arguments

__all__ = ['COMMAND_BUDGET', 'INBOX_COMMANDS', 'MAX_CATCH_UP_S', 'SensorNode', 'main']

#: Diagnostics period [s, wall clock]; a changed count (late, future, rejected or dropped
#: commands, contacts, pull-ins, clipped or skipped samples) is reported within
#: REPORT_PROMPT_S [s, wall clock] instead, so that a recorder hears it before the run ends.
REPORT_PERIOD_S = 1.0
REPORT_PROMPT_S = 0.05


class SensorNode(ManagedNode):
    """The virtual CMOS-MEMS accelerometer on the ROS graph (a managed node: :mod:`.managed`)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        overrides = overrides_of(self)
        check_overrides(overrides)  # an unknown name: exit 2 before anything is built
        self._bridge = ParameterBridge(self)
        self._params, self._settings = self._bridge.read()
        self._axes = build_axes(self._params)
        #: The readout engine, chosen once (readout_mode is read-only).
        self._engine = engine_for(self._params)
        self._engine.check(output_mode=self._settings.output_mode)
        self._engine.warm_up(self._axes)  # e.g. the compiled loop kernel, before any callback
        self._factory = MessageFactory.for_rclpy()
        encoder = self._output_encoder(self._settings.frame_id)
        #: Whether a sense voltage softens a free axis (its linearization is then watched).
        self._softened = softened(self._axes)
        self._live: LiveSensor | None = None
        #: Worst electrostatic linearization error seen since the last report, per axis.
        self._worst_linearization = dict.fromkeys(self._axes, 0.0)
        #: Which stamps to sample next (and the late and skipped samples).
        self.grid = SampleGrid(
            rate_hz=self._settings.output_rate_hz,
            wake_rate_hz=self._settings.max_wake_rate_hz,
        )
        self._clock_resets = 0
        self._wrong_frame = 0
        #: The acceleration topics seen (a warning when both feed the one input).
        self._acceleration_sources: set[str] = set()
        #: What the last diagnostics report read (None before the first).
        self._reported: HealthState | None = None
        self._reported_counts: tuple[int, ...] = ()
        self._sim_time = self._ros_time_active()
        self._outputs = {
            topic: self.create_publisher(
                self._factory.type(kind), topic, sensor_qos(), qos_overriding_options=OVERRIDABLE
            )
            # sense_topology is read-only: the set of output topics is fixed at start
            for topic, kind in output_types(
                self._params.sense_topology, readout_mode=self._params.readout_mode
            ).items()
        }
        #: The samples of each wake, encoded and published through the publishers' handles.
        self._stream = OutputStream(
            encoder, [self._outputs[topic].handle for topic in encoder.topics]
        )
        self._diagnostics = self.create_publisher(
            self._factory.type('diagnostic_msgs/msg/DiagnosticArray'),
            DIAGNOSTICS_TOPIC,
            STATUS_DEPTH,
            qos_overriding_options=OVERRIDABLE,
        )
        #: Commands and temperatures not yet applied (the subscriptions take raw bytes: a
        #: flood costs no decoding of what is dropped).
        self.inbox: CommandInbox[tuple[CommandKind, Sequence[float]]] = CommandInbox(
            budget_s=self._command_budget_s()
        )
        self._command_types = {t: self._factory.type(k) for t, k in COMMAND_TYPES.items()}
        self._command_subscriptions = {
            topic: self.create_subscription(
                self._factory.type(kind),
                topic,
                self._command_callback(topic),
                sensor_qos(),
                raw=True,
                qos_overriding_options=OVERRIDABLE,
            )
            for topic, kind in COMMAND_TYPES.items()
        }
        #: sensor_msgs/Temperature of the die (degrees Celsius): sets temperature_k.
        self._temperature_subscription = self.create_subscription(
            self._factory.type(TEMPERATURE_TYPE),
            TEMPERATURE_TOPIC,
            self._on_temperature,
            sensor_qos(),
            qos_overriding_options=OVERRIDABLE,
        )
        report_unused_qos_overrides(self, overrides)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self._tick_timer = self.create_timer(self._period_s(), self._on_tick)
        # Diagnostics follow the wall clock (steady), whatever clock the samples follow: a
        # paused or slow /clock is reported too, and a count that changes (a late, dropped or
        # rejected command, a contact, a skipped sample) is reported within REPORT_PROMPT_S.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._report_timer = self.create_timer(REPORT_PERIOD_S, self._report, clock=steady)
        self._prompt_timer = self.create_timer(REPORT_PROMPT_S, self._report_changes, clock=steady)
        x = self._axes['x'].oscillator
        output = (
            f'one sample per input (waking at {1e9 / self.grid.wake_ns:g} Hz)'
            if self._settings.output_mode == 'on_input'
            else f'{self._settings.output_rate_hz:g} Hz output'
        )
        self.get_logger().info(
            f'mems_accel up: x f_n = {x.natural_frequency_hz:.1f} Hz, zeta = '
            f'{x.damping_ratio:.3g}, {output}, {self._params.input_hold} input hold'
        )
        self.start_managed(autostart=self._settings.autostart)

    # -- lifecycle (mems_accel.ros.managed) -----------------------------------------------

    def _configure(self) -> None:
        self._live = None
        self._ensure_started(self._now_ns())  # at rest now (on sim time: at the first /clock)

    def _activate(self) -> None:
        live = self._live
        if live is not None:  # the grid goes on from now: the inactive span is not "skipped"
            self.grid.resume(self._now_ns(), live.last_sample_ns)

    def _cleanup(self) -> None:
        self._live = None
        self.inbox.arrivals.clear()
        self.inbox.temperatures.clear()

    @property
    def live(self) -> LiveSensor | None:
        """The live model (None before the clock starts, or after a cleanup)."""
        return self._live

    # -- parameters -------------------------------------------------------------------------

    def _output_encoder(
        self, frame_id: str, covariance: Sequence[float] = (0.0,) * 9
    ) -> OutputEncoder:
        """The encoder of this device's output topics (:func:`output_types`)."""
        return OutputEncoder(
            frame_id,
            covariance,
            sense_topology=self._params.sense_topology,
            readout_mode=self._params.readout_mode,
        )

    def _period_s(self) -> float:
        """The wake period [s]: one sample period, at least 1 / max_wake_rate_hz
        (:func:`wake_period_ns`)."""
        settings = self._settings
        return wake_period_ns(settings.output_rate_hz, settings.max_wake_rate_hz) / 1e9

    def _command_budget_s(self) -> float:
        return COMMAND_BUDGET * self._period_s()

    def _validate_parameters(self, changes: list[Parameter]) -> SetParametersResult:
        """Validate the parameter set as a whole (:meth:`ParameterBridge.validate`)."""
        return self._bridge.validate(changes)

    def _apply_parameters(self, changes: list[Parameter]) -> None:
        """Apply an accepted set atomically, with no jump in the state."""
        if any(change.name == 'use_sim_time' for change in changes):
            # The clock changed source: timers made on the old one are made again, so that
            # the EventsExecutor schedules them on the new one.
            self.destroy_timer(self._tick_timer)
            self._tick_timer = self.create_timer(self._period_s(), self._on_tick)
        changes = owned(changes)
        if not changes:
            return
        params, settings = self._bridge.read()
        if params != self._params or settings.output_rate_hz != self._settings.output_rate_hz:
            self._params = params
            self._axes = build_axes(params)
            self._softened = softened(self._axes)
            if self._live is not None:
                self._live.reconfigure(
                    self._axes, params.input_hold, rate_hz=settings.output_rate_hz
                )
                self._stream.encoder = self._output_encoder(
                    settings.frame_id, self._live.covariance
                )
        old = self._settings
        if (settings.output_rate_hz, settings.max_wake_rate_hz) != (
            old.output_rate_hz,
            old.max_wake_rate_hz,
        ):
            self._settings = settings
            self.inbox.budget_s = self._command_budget_s()
            self.destroy_timer(self._tick_timer)
            self._tick_timer = self.create_timer(self._period_s(), self._on_tick)
            live = self._live
            self.grid.retime(
                settings.output_rate_hz,
                None if live is None else live.last_sample_ns,
                wake_rate_hz=settings.max_wake_rate_hz,
            )
        self._settings = settings
        if self._live is not None:
            self._live.max_command_latency_ns = seconds_to_ns(settings.max_command_latency_s)
        names = ', '.join(change.name for change in changes)
        self.get_logger().info(f'parameters applied: {names}')

    @property
    def _published(self) -> int:
        """Samples published so far."""
        return self._stream.published

    def _track_linearization(self, sample: Sample) -> None:
        """After a sample: the worst linearization error per axis (only when softened)."""
        if not self._softened:
            return
        for (name, axis), x in zip(self._axes.items(), sample.displacement_m, strict=True):
            error = axis.linearization_error(x)
            if error > self._worst_linearization[name]:
                self._worst_linearization[name] = error

    # -- time -------------------------------------------------------------------------------

    def _now_ns(self) -> int:
        return int(self.get_clock().now().nanoseconds)

    def _ros_time_active(self) -> bool:
        clock = self.get_clock()
        return isinstance(clock, ROSClock) and clock.ros_time_is_active

    def _ensure_started(self, now: int) -> LiveSensor | None:
        sim_time = self._ros_time_active()
        if sim_time != self._sim_time:
            # use_sim_time switched: a new time line (possibly years away), not a jump of
            # this one. The model restarts at rest on the new clock's grid.
            self._sim_time = sim_time
            if self._live is not None:
                self._clock_resets += 1
                source = '/clock' if sim_time else 'system time'
                self.get_logger().info(f'clock now follows {source}: model reset to rest')
                self._live = None
        if now <= 0:
            return None  # sim time before the first /clock
        live = self._live
        if live is not None and now < live.last_sample_ns:
            self._clock_resets += 1
            self.get_logger().warn(
                'clock went back: model reset to rest', throttle_duration_sec=1.0
            )
            live = None
        if live is None:
            readout = Readout(
                self._axes,
                ReadoutSettings.of(self._params),
                rate_hz=self._settings.output_rate_hz,
            )
            live = self._live = LiveSensor(
                self._axes,
                start_ns=now,
                hold=self._params.input_hold,
                max_command_latency_ns=seconds_to_ns(self._settings.max_command_latency_s),
                readout=readout,
                loop=self._engine.loop_settings,
            )
            self._stream.encoder = self._output_encoder(self._settings.frame_id, live.covariance)
            self.grid.start(now)
            self.inbox.temperatures.clear()
        return live

    def _on_tick(self) -> None:
        if not self.active:
            return
        clock = self._now_ns()
        live = self._ensure_started(clock)
        if self._sim_time:
            self._take_waiting_inputs(live)
            self._release_held(live, clock)
        else:
            self._drain_commands(live)
        now = clock - seconds_to_ns(self._settings.output_delay_s)  # publishable up to here
        if self._settings.output_mode == 'on_input':
            if live is not None:
                self._publish_inputs(live, now)
            return
        if live is None:
            return
        self._publish(live, self.grid.due(now))

    def _publish(self, live: LiveSensor, stamps_ns: Sequence[int]) -> None:
        """Evaluate and publish the samples at ``stamps_ns`` in order (not before the last)."""
        if not stamps_ns:
            return
        # The temperatures act in place (the model is reconfigured, not new), each before the
        # first sample after its instant.
        before = self._apply_temperatures if self.inbox.temperatures else None
        watch = self._track_linearization if self._softened or before else None
        self._stream.publish(live, stamps_ns, before=before, watch=watch)
        self.grid.published(self._stream.last_stamp_ns)

    def _publish_inputs(self, live: LiveSensor, until_ns: int) -> None:
        """output_mode on_input: publish the sample of every pending input stamp up to
        ``until_ns`` (now minus output_delay_s), in stamp order."""
        self._publish(live, self.grid.inputs_due(until_ns))

    def _on_temperature(self, message: Any) -> None:
        """A die temperature (sensor_msgs/Temperature: degrees Celsius) sets ``temperature_k``
        from the first sample after its stamp minus ``output_delay_s``.

        The stamp is the header's (zero: the arrival); on the wall clock one further ahead than
        ``max_command_latency_s`` counts from its arrival, as a future command does. A stamp
        whose samples are already out acts from the next sample. So on sim time, where every
        input stamped up to an instant is in before the node samples past it, the change acts
        after the same sample as in ``replay`` however late the node runs. With ``output_mode:
        on_input`` it acts at once. Applied through the parameter path, so it is validated like
        ``ros2 param set`` (bias, scale and Brownian kB T follow; a refused value is logged).
        """
        if not self.active:
            return
        celsius = float(message.temperature)
        now = self._now_ns()
        stamp = stamp_to_ns(message.header.stamp)
        window = seconds_to_ns(self._settings.max_command_latency_s)
        if stamp == 0 or (not self._sim_time and stamp - now > window):
            stamp = now
        if self._settings.output_mode == 'on_input':
            self._set_temperature(celsius)
            return
        delay = seconds_to_ns(self._settings.output_delay_s)
        self.inbox.take_temperature(stamp - delay, celsius)

    def _apply_temperatures(self, stamp_ns: int) -> None:
        """Before the sample at ``stamp_ns``: the temperatures whose instant lies before it."""
        for celsius in self.inbox.temperatures_before(stamp_ns):
            self._set_temperature(celsius)

    def _set_temperature(self, celsius: float) -> None:
        kelvin = celsius + CELSIUS_ZERO_K
        if kelvin == self._params.temperature_k:
            return
        if not math.isfinite(kelvin):
            self.get_logger().warning(f'temperature {celsius} is not finite: ignored')
            return
        result = self.set_parameters([Parameter('temperature_k', Parameter.Type.DOUBLE, kelvin)])
        if not result[0].successful:
            self.get_logger().warning(
                f'temperature {celsius} C refused: {result[0].reason}',
                throttle_duration_sec=5.0,
            )

    # -- commands ---------------------------------------------------------------------------

    def _command_callback(self, topic: str) -> Callable[[Any], None]:
        """The subscription's callback: apply the command now, or hold it for the next tick.

        The physics of a command costs far more than its arrival (a late one re-propagates the
        state from its stamp). Commands are applied on arrival while the time spent on them
        since the last tick is within COMMAND_BUDGET of a period; beyond it (a flood) they wait
        in the inbox, the tick applies them in arrival order within the same budget, and a full
        inbox drops its oldest (counted). So no flood starves the sample grid.

        With output_mode on_input there is no grid to starve (every sample is an input's) and
        on sim time the next tick waits for the next /clock: every input is applied on arrival.
        """
        inbox = self.inbox
        on_input = self._settings.output_mode == 'on_input'  # read only: fixed for the node

        def arrived(topic: str, arrival_ns: int, data: bytes) -> None:
            self._on_command(topic, data, arrival_ns, self._ensure_started(arrival_ns))

        def callback(data: bytes) -> None:
            if self.active:
                inbox.offer(topic, self._now_ns(), data, arrived, now=on_input)

        return callback

    def _applier(self, live: LiveSensor | None) -> Callable[[str, int, bytes], None]:
        """Apply a waiting arrival to ``live`` (the model of this tick)."""

        def apply(topic: str, arrival_ns: int, data: bytes) -> None:
            self._on_command(topic, data, arrival_ns, live)

        return apply

    def _drain_commands(self, live: LiveSensor | None) -> None:
        """A new period: apply waiting commands within the budget (at least a few)."""
        self.inbox.drain(self._applier(live))

    def _take_waiting_inputs(self, live: LiveSensor | None) -> None:
        """On sim time, before sampling: every input the node holds, whatever it costs.

        The inbox first (the oldest), then what the subscriptions hold and the executor has
        not handed over yet: a player that advances /clock past a stamp only once its readers
        have acknowledged the message (``play --clock``) thereby has it applied before any
        sample past that stamp, under any load and with either executor. The executor later
        finds those messages taken and calls nothing.
        """
        self.inbox.drain_all(self._applier(live))
        for topic, subscription in self._command_subscriptions.items():
            while (data := _take(subscription)) is not None:
                self._on_command(topic, data, self._now_ns(), live)
        while (message := _take(self._temperature_subscription)) is not None:
            self._on_temperature(message)

    def _on_command(
        self, topic: str, data: bytes, arrival_ns: int, live: LiveSensor | None
    ) -> None:
        """Apply one command as received (CDR bytes) at ``arrival_ns``; refusals are counted."""
        try:
            message = deserialize_message(data, self._command_types[topic])  # only now: used
            command = read_command(topic, message)
            refusal = frame_refusal(topic, command.frame_id, self._settings)
            if refusal is not None:
                self._wrong_frame += 1
                self._warn(refusal)
                return
            if live is None:
                self._warn(f'{topic}: no clock yet (use_sim_time without /clock): ignored')
                return
            values = command.values
            if topic in ACCELERATION_TOPICS:
                values = vector_to_sensor_axes(values, self._settings.mount_rpy_rad)
                self._note_source(topic)
            on_input = self._settings.output_mode == 'on_input'
            if self._sim_time and not on_input and command.stamp_ns > arrival_ns:
                # Ahead of the node's clock (a loaded node reads /clock late): held until the
                # clock reaches its stamp, then applied before any sample past it.
                self.inbox.hold(command.stamp_ns, topic, (command.kind, values))
                return
            self._apply(live, topic, command.kind, command.stamp_ns, values, arrival_ns)
            if on_input:
                self.grid.take_input(command.stamp_ns or arrival_ns, live.last_sample_ns)
                delay = seconds_to_ns(self._settings.output_delay_s)
                self._publish_inputs(live, arrival_ns - delay)
        except MemsAccelError as error:
            if self._live is not None:
                self._live.counters.rejected += 1
                self._live.counters.last_rejection = str(error)
            self._warn(str(error))
        except Exception as error:
            self.get_logger().error(
                f'{topic}: unexpected {type(error).__name__}: {error}', throttle_duration_sec=1.0
            )

    def _apply(
        self,
        live: LiveSensor,
        topic: str,
        kind: CommandKind,
        stamp_ns: int,
        values: Sequence[float],
        arrival_ns: int,
    ) -> None:
        """Hand one decoded command (sensor axes) to the model; say when it was not on time."""
        last_ns = live.last_sample_ns
        taken_ns = self._taken_at(stamp_ns, arrival_ns)
        outcome = live.command(kind, stamp_ns, values, now_ns=taken_ns)
        if outcome == 'rejected':
            self._warn(f'{topic}: {live.counters.last_rejection}')
        elif outcome == 'late':
            self._warn(
                f'{topic}: stamp {(last_ns - stamp_ns) / 1e6:.1f} ms before the last sample '
                'published, more than max_command_latency_s: applied on arrival'
            )
        elif outcome == 'future':
            self._warn(
                f'{topic}: stamp {(stamp_ns - taken_ns) / 1e6:.1f} ms ahead of the clock: '
                'applied on arrival'
            )

    def _release_held(self, live: LiveSensor | None, now_ns: int) -> None:
        """On sim time: the held commands whose stamp the clock has reached, in stamp order."""
        if live is None:
            self.inbox.held.clear()  # the model restarted: they belonged to the time line before
            return
        for stamp, held in self.inbox.release(now_ns):
            kind, values = held.command
            self._apply(live, held.topic, kind, stamp, values, now_ns)

    def _taken_at(self, stamp_ns: int, arrival_ns: int) -> int:
        """The instant a command counts as received [int ns]: its arrival, or with output_mode
        on_input its stamp when that is ahead of the clock by at most max_command_latency_s.

        On sim time a simulator's step may deliver its Imu before its /clock: the stamp is the
        simulator's now, so the input acts from it (not from the node's older now, as a
        "future" stamp otherwise does). A stamp further ahead is still counted as future.
        """
        ahead = stamp_ns - arrival_ns
        window = seconds_to_ns(self._settings.max_command_latency_s)
        if self._settings.output_mode == 'on_input' and 0 < ahead <= window:
            return stamp_ns
        return arrival_ns

    def _note_source(self, topic: str) -> None:
        """Warn once when accel_cmd and imu_truth both feed the one acceleration input."""
        sources = self._acceleration_sources
        if topic in sources:
            return
        sources.add(topic)
        if len(sources) > 1:
            self.get_logger().warn(
                'accel_cmd and imu_truth both publish: they are one input, each message '
                'holding its value from its stamp (use one at a time)'
            )

    def _warn(self, text: str) -> None:
        self.get_logger().warn(text, throttle_duration_sec=1.0)

    # -- diagnostics ------------------------------------------------------------------------

    def _counts(self) -> tuple[int, ...]:
        """The counts whose change is reported promptly (see :data:`REPORT_PROMPT_S`)."""
        live = self._live
        model = (
            (0,) * 7
            if live is None
            else (
                live.counters.late,
                live.counters.future,
                live.counters.rejected,
                live.counters.contacts,
                live.counters.pull_ins,
                live.counters.nonfinite_resets,
                live.clipped,
            )
        )
        return (
            *model,
            self.inbox.dropped,
            self._wrong_frame,
            self.grid.skipped,
            self._clock_resets,
        )

    def _report_changes(self) -> None:
        """Report at once when a count changed since the last report."""
        if self._reported is not None and self._counts() != self._reported_counts:
            self._report()

    def _report(self) -> None:
        """Publish the diagnostics (:func:`mems_accel.sensor.health.diagnose`) of now."""
        if not self.active:
            return
        self._reported_counts = self._counts()
        live = self._live
        state = HealthState(
            stamp_ns=self._now_ns(),
            output_rate_hz=self._settings.output_rate_hz,
            sense_voltage_v=self._params.sense_voltage_v,
            published=self._published,
            late_samples=self.grid.late,
            skipped_samples=self.grid.skipped,
            clock_resets=self._clock_resets,
            wrong_frame=self._wrong_frame,
            dropped_commands=self.inbox.dropped,
            counters=None if live is None else replace(live.counters),
            at_stop=(0, 0, 0) if live is None else live.at_stop,
            clipped=0 if live is None else live.clipped,
            force_feedback=self._engine.loop_settings is not None,
            worst_linearization=self._worst_linearization,
        )
        statuses = diagnose(self._axes, state, self._reported)
        self._reported = state
        self._worst_linearization = dict.fromkeys(self._axes, 0.0)
        self._diagnostics.publish(
            diagnostic_array(
                self._factory,
                max(state.stamp_ns, 0),
                statuses,
                node=self.get_fully_qualified_name(),
            )
        )


def _take(subscription: Any) -> Any:
    """The next message a subscription holds (raw bytes for a raw one), or None."""
    with subscription.handle:
        taken = subscription.handle.take_message(subscription.msg_type, subscription.raw)
    return None if taken is None else taken[0]


def _executor_choice(argv: Sequence[str]) -> tuple[str, list[str]]:
    """``--executor single|events`` (before ``--ros-args``); the rest goes to rclpy."""
    parser = ArgumentParser(
        prog='sensor_node',
        description='The mems_accel live sensor node. ROS arguments '
        'follow --ros-args (parameters: -p NAME:=VALUE or --params-file F).',
    )
    parser.add_argument(
        '--executor',
        choices=('events', 'single'),
        default='events',
        help="rclpy's EventsExecutor (default: less CPU per sample) or the SingleThreadedExecutor",
    )
    options = parser.parse_args(own_arguments(argv))
    return options.executor, list(argv)


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``sensor_node``: init, spin until SIGINT/SIGTERM, clean shutdown."""
    argv = list(sys.argv if args is None else args)
    try:
        executor_name, argv = _executor_choice(argv)
    except MemsAccelError as error:
        print(f'sensor_node: error: {error}', file=sys.stderr)
        return 2
    single_threaded_blas()
    # rclpy's own handlers shut the context down from inside the signal (SIGTERM) or raise
    # KeyboardInterrupt in whatever callback runs (SIGINT): the EventsExecutor then logs
    # FATAL for the timer it was in. Instead a signal only asks the loop to stop; the node is
    # destroyed and the context shut down here, between callbacks.
    with StopSignals() as signals:
        try:
            init_rclpy(argv)
        except MemsAccelError as error:
            print(f'sensor_node: error: {error}', file=sys.stderr)
            return 2
        with one_line_warnings('sensor_node'):
            warn_executable_sections(params_files(argv))
        return _spin(executor_name, signals)


def _spin(executor_name: str, signals: StopSignals) -> int:
    """Build the node and spin it until a signal; the exit code."""
    node = None
    executor = None
    try:
        node = SensorNode()
        executor = EventsExecutor() if executor_name == 'events' else SingleThreadedExecutor()
        executor.add_node(node)
        # EventsExecutor.spin() of this rclpy release never returns to fire timers; a loop of
        # spin_once serves both executors the same way (and sees the stop flag within 0.1 s).
        while not signals.stopped and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (MemsAccelError, ParameterException) as error:
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        print(f'sensor_node: error: {reason}', file=sys.stderr)
        return 2
    finally:
        if executor is not None:
            executor.shutdown()  # let go of the node's entities before they are destroyed
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
