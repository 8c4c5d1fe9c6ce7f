"""Streamed motion: a guarded move whose velocity, or setpoint, changes while it runs.

A point-to-point move starts from rest and ends at its target. A push steered frame by
frame, or a teleoperated slave, needs a move that keeps going while the host changes
where it goes, under the same guard: the detectors stay armed (they are not re-armed by
a new command), and the force limit and the faults end it as they end any move. A
:class:`StreamRequest` states the move's bounds; the rig's guard starts it
(``guard.stream``) and returns a :class:`MotionStream`, through which the host sends
commands:

- :meth:`MotionStream.velocity` (m/s): move at this velocity from now on;
- :meth:`MotionStream.setpoint` (m): go to this point, as fast as the speed bound allows,
  and hold it.

The stage changes velocity at its own acceleration, never faster than ``max_speed``. The
move ends

- on the first event named in ``until`` (or ``pressed``, with ``max_force_N``), on the
  force limit or a fault, as a guarded move does;
- when the host ends it (:meth:`MotionStream.end`): ``stopped``;
- when its ``duration`` has passed: ``arrived``, reason ``duration``;
- ``aborted``, motion stopped, when it breaks a bound: a command beyond ``max_speed``
  (``speed``), a setpoint outside the travel box or the stage leaving it (``travel``), or
  no command for longer than ``timeout`` (``silence``: the host fell silent, and the stage
  holds still within one timeout).

The travel box is centred on where the stream starts, ``reach_xy_m`` to each side. The
detectors' times follow the fastest force rate the stream can build: the stiffness times
``max_speed``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection
from dataclasses import dataclass, field

from micropush.errors import HardwareError
from micropush.hardware.moves import MoveTracker
from micropush.hardware.status import MoveStatus

__all__ = ["STREAM_ABORTS", "MotionStream", "StreamCommand", "StreamRequest"]

#: Why a streamed move may end ``aborted``.
STREAM_ABORTS: tuple[str, ...] = ("travel", "speed", "silence")

#: A command of a stream: ``("velocity", (vx, vy))`` in m/s or ``("setpoint", (x, y))`` in m.
StreamCommand = tuple[str, tuple[float, float]]

# How far beyond max_speed a setpoint's implied speed may be before it is refused: the
# host's clock and the stage's are sampled at block ends, not at the command.
_SPEED_SLACK = 1.05


@dataclass(frozen=True)
class StreamRequest:
    """The bounds of a streamed move (see the module docstring), all SI.

    Attributes:
        max_speed_m_per_s: the highest speed the stream may command, m/s.
        reach_xy_m: half-widths of the travel box around the start, m.
        duration_s: the longest the stream runs, s.
        timeout_s: the longest the stream may go without a command, s.
        until: events that end it.
        max_force_N: the zeroed force at which it is ``pressed``, N (None: none).
    """

    max_speed_m_per_s: float
    reach_xy_m: tuple[float, float]
    duration_s: float
    timeout_s: float
    until: frozenset[str] = field(default_factory=frozenset)
    max_force_N: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "until", frozenset(self.until))
        rx, ry = (float(v) for v in self.reach_xy_m)
        object.__setattr__(self, "reach_xy_m", (rx, ry))
        checks = {
            "max_speed_m_per_s": self.max_speed_m_per_s,
            "duration_s": self.duration_s,
            "timeout_s": self.timeout_s,
        }
        for name, value in checks.items():
            if not (math.isfinite(value) and value > 0.0):
                raise HardwareError(f"stream: {name} must be finite and > 0, got {value}")
        if not all(math.isfinite(r) and r >= 0.0 for r in (rx, ry)):
            raise HardwareError(f"stream: reach_xy_m must be finite and >= 0 m, got {(rx, ry)}")

    def box(self, start_xy: tuple[float, float]) -> tuple[float, float, float, float]:
        """The travel box around ``start_xy`` (m): (x min, x max, y min, y max), m."""
        x, y = start_xy
        rx, ry = self.reach_xy_m
        return (x - rx, x + rx, y - ry, y + ry)

    @property
    def events(self) -> frozenset[str]:
        """The events that end the stream (``pressed`` included with ``max_force_N``)."""
        return self.until | ({"pressed"} if self.max_force_N is not None else set())


class MotionStream:
    """A streamed move under way: its status, and the commands the host sends it.

    The host checks each command against the request's bounds before it goes out: one
    that breaks them aborts the stream (the stage is stopped) and is not sent.

    Args:
        status: the move's status (from the rig's move tracker).
        request: its bounds.
        start_xy: where the stream started, m (the travel box is around it).
        moves: the rig's move tracker (it aborts and times the stream).
        send: the backend's hook that sends a checked command to the stage.
        end: the backend's hook that ends the stream (slow to rest).
        clock: the run-wide sample number the rig has read up to (commands are timed by it).
        sample_rate_Hz: the rig's sample rate, Hz.
    """

    def __init__(
        self,
        status: MoveStatus,
        request: StreamRequest,
        start_xy: tuple[float, float],
        moves: MoveTracker,
        send: Callable[[StreamCommand], None],
        end: Callable[[], None],
        clock: Callable[[], int],
        sample_rate_Hz: float,
    ) -> None:
        self.status = status
        self.request = request
        self.box = request.box(start_xy)
        self._moves = moves
        self._send = send
        self._end = end
        self._clock = clock
        self._dt = 1.0 / sample_rate_Hz
        self._last: tuple[tuple[float, float], int] = (start_xy, status.start_sample)
        #: Commands sent, in order: (run-wide sample before which it was sent, command).
        self.sent: list[tuple[int, StreamCommand]] = []

    @property
    def running(self) -> bool:
        """Whether the stream still runs (its status not yet complete)."""
        return not self.status.done and self._moves.current is self.status

    def velocity(self, velocity_xy: Collection[float]) -> bool:
        """Move at ``velocity_xy`` (m/s) from now on. Returns whether the stream runs on:
        a speed beyond the bound aborts it (``speed``)."""
        vx, vy = (float(v) for v in velocity_xy)
        if not (math.isfinite(vx) and math.isfinite(vy)):
            return self._refuse("speed")
        if math.hypot(vx, vy) > self.request.max_speed_m_per_s * (1.0 + 1e-9):
            return self._refuse("speed")
        return self._command(("velocity", (vx, vy)))

    def setpoint(self, xy: Collection[float]) -> bool:
        """Go to ``xy`` (m) and hold it. Returns whether the stream runs on: a point
        outside the travel box aborts it (``travel``), as does one further from the last
        setpoint than the speed bound covers since then (``speed``)."""
        x, y = (float(v) for v in xy)
        x0, x1, y0, y1 = self.box
        if not (math.isfinite(x) and math.isfinite(y) and x0 <= x <= x1 and y0 <= y <= y1):
            return self._refuse("travel")
        (lx, ly), since = self._last
        elapsed = max(self._clock() - since, 1) * self._dt
        if math.hypot(x - lx, y - ly) > _SPEED_SLACK * self.request.max_speed_m_per_s * elapsed:
            return self._refuse("speed")
        ok = self._command(("setpoint", (x, y)))
        if ok:
            self._last = ((x, y), self._clock())
        return ok

    def end(self) -> None:
        """End the stream: the stage slows to rest and the move ends ``stopped``."""
        if self.running:
            self._end()

    def _command(self, command: StreamCommand) -> bool:
        if not self.running:
            return False
        now = self._clock()
        self._send(command)
        self._moves.commanded(now)
        self.sent.append((now, command))
        return True

    def _refuse(self, reason: str) -> bool:
        if self.running:
            self._moves.abort(reason)
        return False
