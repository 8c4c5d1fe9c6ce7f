"""Stop requests: SIGINT and SIGTERM end a run by the same path as any abort.

A signal handler does nothing but note the request (:class:`StopRequest`); the executor
looks at it after every block it records, stops motion, waits for the stage to report
that it has stopped, and ends the run ``aborted`` with the reason
``interrupted (SIGTERM)``. Nothing is cut off half-written, because no exception is
raised inside a write.

A second signal during that shutdown is kept: it is noted in the run's reason, and the
handlers are put back to what they were, so that a third one acts at once (for SIGINT,
a ``KeyboardInterrupt``). The shutdown itself is bounded by the stage's stop and one
flush of the record.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from types import FrameType

__all__ = ["StopRequest", "catch_signals"]

#: The signals that stop a run: Ctrl-C, and what ``timeout``, schedulers and
#: ``docker stop`` send.
STOP_SIGNALS: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM)


class StopRequest:
    """Whether, and by which signal, the run was asked to stop."""

    def __init__(self) -> None:
        self.signals: list[str] = []

    @property
    def requested(self) -> bool:
        """True once any stop was requested."""
        return bool(self.signals)

    @property
    def reason(self) -> str:
        """``interrupted (SIGTERM)``, plus a note of any later signal."""
        if not self.signals:
            return ""
        text = f"interrupted ({self.signals[0]})"
        if len(self.signals) > 1:
            text += f"; {', '.join(self.signals[1:])} came during the shutdown"
        return text

    @property
    def exit_status(self) -> int:
        """The shell's status for a process ended by the first signal (128 + its number)."""
        if not self.signals:
            return 0
        return 128 + int(signal.Signals[self.signals[0]])

    def request(self, name: str) -> None:
        """Note a stop requested by ``name`` (a signal's name, or any short word)."""
        self.signals.append(name)


@contextmanager
def catch_signals(signals: Sequence[signal.Signals] = STOP_SIGNALS) -> Iterator[StopRequest]:
    """Turn ``signals`` into a :class:`StopRequest` while the block runs; the previous
    handlers come back afterwards, or after the second signal. Outside the main thread
    (where Python cannot set handlers) the request is only ever set by hand."""
    stop = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    previous = {s: signal.getsignal(s) for s in signals}

    def put_back() -> None:
        for s, handler in previous.items():
            signal.signal(s, handler)

    def handler(signum: int, _frame: FrameType | None) -> None:
        stop.request(signal.Signals(signum).name)
        if len(stop.signals) >= 2:
            put_back()

    for s in signals:
        signal.signal(s, handler)
    try:
        yield stop
    finally:
        put_back()
