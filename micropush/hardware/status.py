"""The status of a move: it completes when the move ends, fails, or times out.

A stage returns a :class:`MoveStatus` at once when asked to move. The device completes it:
``arrived`` on the target, ``stopped`` when it halted early (a stop command or, for a
guarded move on the device, the guard's event), ``timeout`` when the move outlived the
deadline the device set for it (from distance, speed and acceleration), ``failed`` when
the device reported an error, ``aborted`` when a streamed move broke one of its bounds
(``reason``: ``travel``, ``speed`` or ``silence``, see :mod:`micropush.hardware.streams`) and
motion was stopped. A stop is an expected end, not a failure: ``success`` is true for
``arrived`` and ``stopped``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

from micropush.errors import HardwareError
from micropush.events import Event

__all__ = ["MoveOutcome", "MoveStatus"]

MoveOutcome = Literal["arrived", "stopped", "timeout", "failed", "aborted"]


class MoveStatus:
    """A move under way (see the module docstring).

    Args:
        target: where the move goes, m.
        speed: the speed it was asked for, m/s.
        start_sample: the run-wide sample the move starts with.
        deadline_s: run time (s) by which the device will have ended the move; past it,
            the device stops and completes the status as ``timeout``.
        planned_s: how long the device plans the move to take, s.
    """

    def __init__(
        self,
        target: tuple[float, float],
        speed: float,
        start_sample: int,
        deadline_s: float,
        planned_s: float = 0.0,
    ) -> None:
        self.target = target
        self.speed = speed
        self.start_sample = start_sample
        self.deadline_s = deadline_s
        self.planned_s = planned_s
        self.outcome: MoveOutcome | None = None
        self.stop_sample: int | None = None
        self.event: Event | None = None
        self.error: HardwareError | None = None
        #: Why the move ended, where more is to be said than its outcome: a streamed
        #: move's ``duration``, ``travel``, ``speed`` or ``silence``.
        self.reason: str | None = None
        self._callbacks: list[Callable[[MoveStatus], None]] = []

    @property
    def done(self) -> bool:
        """Whether the move has ended, one way or another."""
        return self.outcome is not None

    @property
    def success(self) -> bool:
        """Whether it ended as asked: on the target, or stopped."""
        return self.outcome in ("arrived", "stopped")

    def add_callback(self, callback: Callable[[MoveStatus], None]) -> None:
        """Call ``callback(status)`` when the move ends (at once if it has)."""
        if self.done:
            callback(self)
        else:
            self._callbacks.append(callback)

    def finish(
        self,
        outcome: MoveOutcome,
        stop_sample: int,
        *,
        event: Event | None = None,
        error: HardwareError | None = None,
        reason: str | None = None,
    ) -> None:
        """Complete the status (for drivers): how, and on which run-wide sample motion
        ended. A second call is ignored: the first end is the one that happened."""
        if self.done:
            return
        self.outcome = outcome
        self.stop_sample = stop_sample
        self.event = event
        self.error = error
        self.reason = reason
        callbacks, self._callbacks = self._callbacks, []
        for cb in callbacks:
            cb(self)

    def __repr__(self) -> str:
        state = self.outcome or "moving"
        return f"MoveStatus(target={self.target}, {state})"
