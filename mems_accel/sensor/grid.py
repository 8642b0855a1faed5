"""The live sensor's sample grid: which stamps to sample next, without ROS.

At a fixed rate the samples lie on the grid ``k * period_ns`` of the node's clock
(:func:`~mems_accel.motion.sampling.first_sample_ns`). The node wakes once per sample period,
but at most ``max_wake_rate_hz`` times a second (default and top of its range
:data:`~mems_accel.config.params.MAX_WAKE_RATE_HZ`; :attr:`SampleGrid.wake_ns`): above it each
wake samples the stamps due since the last one as a block. A wake at ``now_ns`` samples every
grid stamp up to it (:meth:`SampleGrid.due`): a late wake publishes the missed stamps late (a
stamp at least one wake period before now, counted in :attr:`SampleGrid.late`), and one more
than :data:`MAX_CATCH_UP_S` behind starts the grid again at now (the stamps in between counted
in :attr:`SampleGrid.skipped`). With
``output_mode: on_input`` the stamps are the inputs' (:meth:`SampleGrid.take_input`, then
:meth:`SampleGrid.inputs_due`).

>>> grid = SampleGrid(rate_hz=1000.0)
>>> grid.start(2_500_000)
>>> grid.due(5_000_000)
[3000000, 4000000, 5000000]
>>> grid.late
2
>>> fast = SampleGrid(rate_hz=10_000.0)  # 10 samples per wake of 1 ms
>>> fast.wake_ns
1000000
>>> fast.start(1)
>>> len(fast.due(1_000_000)), fast.late
(10, 0)
>>> SampleGrid(rate_hz=1000.0, wake_rate_hz=250.0).wake_ns  # 4 samples per wake
4000000
"""

from __future__ import annotations

import bisect
import math
from typing import Final

from ..config.params import MAX_WAKE_RATE_HZ
from ..motion.sampling import first_sample_ns, period_ns
from .inbox import INBOX_COMMANDS

#: At most this long a stretch of samples is published late in one wake [s]; beyond it the
#: grid restarts at now and the samples in between are counted as skipped.
MAX_CATCH_UP_S: Final = 0.25


def wake_period_ns(rate_hz: float, wake_rate_hz: float = MAX_WAKE_RATE_HZ) -> int:
    """The node's wake period at output rate ``rate_hz`` [Hz], waking at most ``wake_rate_hz``
    [Hz] times a second: one sample period, at least ``1 / wake_rate_hz`` [int ns]."""
    return max(period_ns(rate_hz), period_ns(wake_rate_hz))


class SampleGrid:
    """The stamps the live sensor samples at (see the module).

    Parameters
    ----------
    rate_hz
        The output rate [Hz].
    wake_rate_hz
        The most wakes a second [Hz] (``max_wake_rate_hz``).
    capacity
        ``on_input``: the most input stamps waiting for their sample (beyond it the oldest is
        skipped).
    """

    def __init__(
        self,
        *,
        rate_hz: float,
        wake_rate_hz: float = MAX_WAKE_RATE_HZ,
        capacity: int = INBOX_COMMANDS,
    ) -> None:
        self.rate_hz = rate_hz
        self.wake_rate_hz = wake_rate_hz
        self.period_ns = period_ns(rate_hz)
        #: The wake period (:func:`wake_period_ns`) [int ns].
        self.wake_ns = wake_period_ns(rate_hz, wake_rate_hz)
        self.capacity = capacity
        #: The next grid stamp to sample [int ns].
        self.next_ns = 0
        #: Samples published late: at least a wake period after their stamp (a wake that
        #: came late).
        self.late = 0
        #: Samples never published: the grid restarted past them, or an input stamp before the
        #: last sample (``on_input``), or a full list of waiting input stamps.
        self.skipped = 0
        #: ``on_input``: input stamps waiting for their sample, in order [int ns].
        self.pending: list[int] = []
        #: The stamp of the last sample published [int ns] (-1: none yet).
        self.last_published_ns = -1

    def start(self, now_ns: int) -> None:
        """A new model at ``now_ns``: the grid from the first stamp at or after it."""
        self.next_ns = first_sample_ns(now_ns, self.period_ns)
        self.pending.clear()

    def resume(self, now_ns: int, last_sample_ns: int) -> None:
        """Active again: the grid goes on from now (the inactive span is not skipped)."""
        self.next_ns = first_sample_ns(max(now_ns, last_sample_ns + 1), self.period_ns)

    def retime(
        self, rate_hz: float, last_sample_ns: int | None, *, wake_rate_hz: float | None = None
    ) -> None:
        """A new rate (or wake rate, [Hz]; None: unchanged): the grid from the first stamp of it
        after the last sample (if any)."""
        self.rate_hz = rate_hz
        if wake_rate_hz is not None:
            self.wake_rate_hz = wake_rate_hz
        self.period_ns = period_ns(rate_hz)
        self.wake_ns = wake_period_ns(rate_hz, self.wake_rate_hz)
        if last_sample_ns is not None:
            self.next_ns = first_sample_ns(last_sample_ns + 1, self.period_ns)

    def due(self, now_ns: int) -> list[int]:
        """The grid stamps to sample at ``now_ns`` (the publishable instant), in order; the
        grid then goes on after the last of them."""
        if now_ns < self.next_ns:
            return []
        period = self.period_ns
        count = (now_ns - self.next_ns) // period + 1
        limit = max(1, math.ceil(MAX_CATCH_UP_S / (1.0 / self.rate_hz)))
        if count > limit:
            self.skipped += count - 1
            self.next_ns += (count - 1) * period
            count = 1
        overdue = now_ns - self.wake_ns  # a stamp up to here was due at an earlier wake
        if overdue >= self.next_ns:
            self.late += min(count, (overdue - self.next_ns) // period + 1)
        stamps = [self.next_ns + k * period for k in range(count)]
        self.next_ns += count * period
        return stamps

    def take_input(self, stamp_ns: int, last_sample_ns: int) -> None:
        """``on_input``: hold ``stamp_ns`` for its sample.

        A stamp already sampled is not sampled again (two inputs with one stamp give one
        sample); one before the last sample cannot be (samples go forward): counted as skipped.
        """
        if stamp_ns < last_sample_ns:
            self.skipped += 1
            return
        if stamp_ns == self.last_published_ns:
            return
        pending = self.pending
        at = bisect.bisect_left(pending, stamp_ns)
        if at < len(pending) and pending[at] == stamp_ns:
            return
        if len(pending) >= self.capacity:
            self.skipped += 1
            del pending[0]
            at = max(at - 1, 0)
        pending.insert(at, stamp_ns)

    def inputs_due(self, until_ns: int) -> list[int]:
        """``on_input``: the waiting input stamps up to ``until_ns``, in order (taken)."""
        done = bisect.bisect_right(self.pending, until_ns)
        stamps = self.pending[:done]
        del self.pending[:done]
        return stamps

    def published(self, stamp_ns: int) -> None:
        """The sample at ``stamp_ns`` went out."""
        self.last_published_ns = stamp_ns
