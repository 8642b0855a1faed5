"""The live sensor's output stream: the samples of one wake, encoded and published, without ROS.

A wake of the node hands :meth:`OutputStream.publish` the grid stamps due
(:meth:`~mems_accel.sensor.grid.SampleGrid.due`: one, or above
:data:`~mems_accel.sensor.grid.MAX_WAKE_RATE_HZ` a block of them). For each stamp in order it
takes the sample (:meth:`LiveSensor.sample`, the one per-sample path, so a block gives the
bits one wake per sample gives), encodes it (:meth:`OutputEncoder.encode_row`) and publishes
its ready CDR bytes on every topic in publication order. A publisher is anything with the three
methods of rclpy's publisher handle (``rclpy.publisher.Publisher.handle``): a context manager
held around use, and ``publish_raw(bytes)``, what ``Publisher.publish`` calls for bytes. Each
is entered once per block, not once per message.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from typing import Any, Protocol

from ..sensor.live import LiveSensor, Sample
from .messages import OutputEncoder


class RawPublisher(Protocol):
    """What the stream publishes through: rclpy's publisher handle, or a test's recorder."""

    def __enter__(self) -> Any: ...

    def __exit__(self, *exc: object) -> Any: ...

    def publish_raw(self, data: bytes) -> None: ...


class OutputStream:
    """The samples of a wake, encoded and published (see the module).

    Parameters
    ----------
    encoder
        The device's encoder (the node swaps it when the covariance or frame changes).
    publishers
        One per topic, in ``encoder.topics`` order.
    """

    def __init__(self, encoder: OutputEncoder, publishers: Sequence[RawPublisher]) -> None:
        if len(publishers) != len(encoder.topics):
            raise ValueError(f'{len(publishers)} publishers for topics {encoder.topics}')
        self.encoder = encoder
        self.publishers = tuple(publishers)
        #: Samples published so far.
        self.published = 0
        #: The stamp of the last sample published [int ns] (-1: none yet).
        self.last_stamp_ns = -1

    def publish(
        self,
        live: LiveSensor,
        stamps_ns: Sequence[int],
        *,
        before: Callable[[int], None] | None = None,
        watch: Callable[[Sample], None] | None = None,
    ) -> int:
        """Sample ``live`` at each of ``stamps_ns`` in order and publish every topic's bytes;
        how many samples went out.

        ``before(stamp)`` runs before the sample at ``stamp`` (the temperatures acting from
        before it; it may swap :attr:`encoder`), ``watch(sample)`` after it.
        """
        if not stamps_ns:
            return 0
        # Each publisher is held around the block, entered in order and exited in reverse
        # (what an ExitStack does, without its cost per wake); an error exits them with it.
        entered: list[RawPublisher] = []
        try:
            for publisher in self.publishers:
                publisher.__enter__()
                entered.append(publisher)
            publishers = self.publishers
            sample_at = live.sample
            for stamp in stamps_ns:
                if before is not None:
                    before(stamp)
                sample = sample_at(stamp)
                if watch is not None:
                    watch(sample)
                for publisher, payload in zip(
                    publishers, self.encoder.encode_row(sample), strict=True
                ):
                    publisher.publish_raw(payload)
                self.last_stamp_ns = sample.stamp_ns
                self.published += 1
        except BaseException:
            error = sys.exc_info()
            for publisher in reversed(entered):
                publisher.__exit__(*error)
            raise
        for publisher in reversed(entered):
            publisher.__exit__(None, None, None)
        return len(stamps_ns)
