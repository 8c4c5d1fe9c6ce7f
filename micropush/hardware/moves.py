"""The lifecycle every rig's moves share, written once: :class:`MoveTracker`.

A rig's backend supplies only its hooks: it starts a move on its stage (and says on which
run-wide sample it started and how long it plans to take), it stops the stage when asked,
and it tells, after each read, whether and how the move ended and on which sample (a
trajectory that arrived, a stop, the event of a guard that ran on the device). The
tracker owns the rules, the same on every rig:

- **deadline**: a move that has not ended by ``move_timeout_factor`` x its planned
  duration + ``move_timeout_margin`` (s) after its start is stopped, once, and ends as
  ``timeout`` however the stage then ends it;
- **supersession**: a move started while another runs ends the other as ``stopped`` on
  the sample before the new one starts;
- **completion**: a move's status completes on the read that reaches its end sample,
  never before its data has been read;
- **the guard's event**: a host guard that found the event a move waits for names it
  here, and the status carries it (an event after the move ended is not its event);
- **streams**: a streamed move (:mod:`micropush.hardware.streams`) whose commands stop
  coming for longer than its ``timeout`` is aborted (``silence``), as is one the host
  finds breaking a bound; an aborted move ends ``aborted`` with its reason however the
  stage then stops.

As in ophyd-async's ``StandardMovable``: one move algorithm, a small set of backend hooks.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from micropush.errors import HardwareError
from micropush.events import Event
from micropush.hardware.status import MoveOutcome, MoveStatus

__all__ = ["MoveEnd", "MovePolicy", "MoveTracker"]


@dataclass(frozen=True)
class MoveEnd:
    """How a backend saw its move end: ``arrived`` or ``stopped`` (or ``failed``, with an
    error, or ``aborted``), on run-wide sample ``sample``, with the event that ended it
    where a guard on the device ended it, and the reason a streamed move ended for where
    the device ended it itself (``duration``, ``travel``, ``silence``)."""

    outcome: MoveOutcome
    sample: int
    event: Event | None = None
    error: HardwareError | None = None
    reason: str | None = None


@dataclass(frozen=True)
class MovePolicy:
    """When a move times out: ``factor`` x its planned duration + ``margin`` (s) after it
    started (a profile's ``runtime.move_timeout_factor`` and ``move_timeout_margin``)."""

    factor: float = 2.0
    margin: float = 1.0

    def deadline(self, start_s: float, planned_s: float) -> float:
        """The run time (s) by which a move started at ``start_s`` must have ended."""
        return start_s + self.factor * planned_s + self.margin


class MoveTracker:
    """The moves of one rig (see the module docstring).

    Args:
        policy: when a move times out.
        sample_rate_Hz: the rig's sample rate, Hz (sample k is at run time (k + 1) / rate).
        stop: the backend's hook that stops the stage at once (called with ``"timeout"``
            when a move outlives its deadline).
    """

    def __init__(
        self, policy: MovePolicy, sample_rate_Hz: float, stop: Callable[[str], None]
    ) -> None:
        self.policy = policy
        self.dt = 1.0 / sample_rate_Hz
        self._stop = stop
        self._status: MoveStatus | None = None
        self._end: MoveEnd | None = None
        self._event: Event | None = None
        self._timed_out = False
        self._abort: str | None = None
        self._silence_s: float | None = None
        self._last_command = 0

    @property
    def current(self) -> MoveStatus | None:
        """The last move begun (done or not), or None before the first."""
        return self._status

    @property
    def running(self) -> bool:
        """Whether a move is under way (its status not yet complete)."""
        return self._status is not None and not self._status.done

    def begin(
        self,
        target: tuple[float, float],
        speed: float,
        start_sample: int,
        planned_s: float,
        *,
        silence_s: float | None = None,
    ) -> MoveStatus:
        """A move the backend started on run-wide sample ``start_sample``, planned to take
        ``planned_s`` (s): its status, with its deadline. A move still running ends as
        ``stopped`` on the sample before. A streamed move gives ``silence_s``: the longest
        it may go without a command (s), counted from its start."""
        previous = self._status
        if previous is not None and not previous.done:
            previous.finish("stopped", max(start_sample - 1, previous.start_sample, 0))
        deadline = self.policy.deadline(start_sample * self.dt, planned_s)
        status = MoveStatus(
            (float(target[0]), float(target[1])), speed, start_sample, deadline, planned_s
        )
        self._status = status
        self._end = None
        self._event = None
        self._timed_out = False
        self._abort = None
        self._silence_s = silence_s
        self._last_command = start_sample
        return status

    def commanded(self, sample: int) -> None:
        """The running streamed move took a command before run-wide sample ``sample``."""
        if self.running:
            self._last_command = max(self._last_command, sample)

    def abort(self, reason: str) -> None:
        """End the running move as ``aborted`` for ``reason`` (a bound it broke): the stage
        is stopped at once, and the move ends on the sample it stops on."""
        if not self.running or self._abort is not None:
            return
        self._abort = reason
        self._stop("abort")

    def ended(self, end: MoveEnd) -> None:
        """The backend saw the running move end. The first end it reports counts; a later
        report of the same end on an earlier sample (the backend's data told it more
        precisely) moves it there."""
        if not self.running:
            return
        known = self._end
        if known is None or (end.outcome == known.outcome and end.sample < known.sample):
            self._end = end

    def pending_end(self) -> int | None:
        """The sample the running move ended on, where the backend has seen it end."""
        return self._end.sample if self.running and self._end is not None else None

    def fire(self, event: Event, samples_read: int) -> bool:
        """A host guard found ``event``, which ends the running move if it falls within
        it (from its start to the end the backend saw, if it saw one by the
        ``samples_read``-th sample) and no event has ended it yet. Returns whether it
        did: the guard then stops the stage."""
        status = self._status
        if status is None or status.done or self._event is not None:
            return False
        if event.sample < status.start_sample:
            return False
        end = self._end
        if end is not None and end.sample < samples_read and event.sample > end.sample:
            return False
        self._event = event
        return True

    def update(self, samples_read: int) -> None:
        """After a read of the rig up to run-wide sample ``samples_read`` (exclusive):
        stop a move past its deadline, and complete the status of one whose end has been
        read."""
        status = self._status
        if status is None or status.done:
            return
        end = self._end
        if end is not None and end.sample < samples_read:
            outcome: MoveOutcome = end.outcome
            reason = end.reason
            if self._timed_out:
                outcome = "timeout"
            elif self._abort is not None:
                outcome, reason = "aborted", self._abort
            event = end.event if end.event is not None else self._event
            status.finish(outcome, end.sample, event=event, error=end.error, reason=reason)
            return
        if not self._timed_out and samples_read * self.dt > status.deadline_s:
            self._timed_out = True
            self._stop("timeout")
        elif (
            self._silence_s is not None
            and end is None
            and (samples_read - self._last_command) * self.dt > self._silence_s
        ):
            self.abort("silence")
