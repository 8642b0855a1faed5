"""SIGINT and SIGTERM as a flag: the ROS executables stop between callbacks, never inside one.

rclpy's own handlers raise KeyboardInterrupt wherever the signal lands (a callback half done:
the EventsExecutor then logs FATAL) or shut the context down under a waiting executor. With
``rclpy.init(..., signal_handler_options=SignalHandlerOptions.NO)`` and ``with StopSignals() as
signals:`` the main loop sees ``signals.stopped``, finishes what it holds (a recorder drains
what it already received) and shuts down in order.
"""

from __future__ import annotations

import signal
from types import FrameType, TracebackType
from typing import Any, Final

_SIGNALS: Final = (signal.SIGINT, signal.SIGTERM)


class StopSignals:
    """Inside the block SIGINT and SIGTERM only record which came; the old handlers after it."""

    def __init__(self) -> None:
        self.received: int | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> StopSignals:
        self._previous = {number: signal.getsignal(number) for number in _SIGNALS}
        for number in _SIGNALS:
            signal.signal(number, self._handle)
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        for number, handler in self._previous.items():
            signal.signal(number, signal.SIG_DFL if handler is None else handler)

    def _handle(self, number: int, frame: FrameType | None) -> None:
        del frame
        self.received = number

    @property
    def stopped(self) -> bool:
        """Whether SIGINT or SIGTERM came."""
        return self.received is not None
