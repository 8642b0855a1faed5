"""SIGINT and SIGTERM as a flag: the executables stop between callbacks, never inside one.

rclpy's own handlers raise KeyboardInterrupt wherever the signal lands (a callback half done)
or shut the context down under a waiting executor; with ``rclpy.init(...,
signal_handler_options=SignalHandlerOptions.NO)`` and :class:`StopSignals` the main loop sees
the flag, finishes what it holds (a recorder drains the messages already received) and shuts
down in order.
"""

from __future__ import annotations

import signal
from types import FrameType


class StopSignals:
    """Installs SIGINT and SIGTERM handlers that only record which signal came."""

    def __init__(self) -> None:
        self.received: int | None = None
        for number in (signal.SIGINT, signal.SIGTERM):
            signal.signal(number, self._handle)

    def _handle(self, number: int, frame: FrameType | None) -> None:
        del frame
        self.received = number

    @property
    def stopped(self) -> bool:
        """Whether SIGINT or SIGTERM came."""
        return self.received is not None
