"""The guard that runs on the host: a detector bank over every block the rig delivers.

A rig whose stages cannot end a guarded move themselves (PI stages over TCP; the
simulator when its profile says ``guard.site: host``) guards on the host. Its
:class:`HostGuard` runs the same detector bank a device guard runs in its fast loop
(:func:`micropush.signals.build.guard_bank`), over each block the rig has read: an event
a running move waits for ends it (the rig's move tracker takes it as the move's event)
and stops the stage, and a safety event (the force limit, a sensor fault) stops the stage
whatever it does, between moves too. It learns of an event at the end of the block the
event arrived in, so a host guard stops later than a device guard; that is a fact it
states (``site``), not a branch anywhere else.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import replace
from typing import Any, Literal

import numpy as np

from micropush.errors import HardwareError
from micropush.events import SAFETY_EVENTS
from micropush.facts import SensorFacts
from micropush.hardware.block import SampleBlock
from micropush.hardware.moves import MoveTracker
from micropush.hardware.protocols import Stage, StreamingStage
from micropush.hardware.status import MoveStatus
from micropush.hardware.streams import MotionStream, StreamRequest
from micropush.signals.bank import DetectorBank, force_rate
from micropush.signals.build import guard_bank

__all__ = ["HostGuard"]


class HostGuard:
    """Guarded moves stopped by the host (see the module docstring).

    Args:
        stage: the rig's stage, which the guard moves and stops.
        moves: the rig's move tracker, which takes the event that ends a move.
        facts: the rig's force chain, which the detectors follow.
        latency_s: from the end of the block an event arrived in to the stop command
            reaching the stage, s (the link's latency).
    """

    site: Literal["host"] = "host"

    def __init__(
        self, stage: Stage, moves: MoveTracker, facts: SensorFacts, latency_s: float
    ) -> None:
        self._stage = stage
        self._moves = moves
        self._facts = facts
        self._latency_s = float(latency_s)
        self._bank: DetectorBank | None = None
        self._until: frozenset[str] = frozenset()

    @property
    def name(self) -> str:
        return "guard"

    def connect(self) -> None:
        """The host guard is the host's: nothing to reach."""

    def identify(self) -> str:
        return f"the host's detector bank, stopping the stage {1e3 * self._latency_s:g} ms late"

    @property
    def latency_s(self) -> float:
        return self._latency_s

    @property
    def bank(self) -> DetectorBank | None:
        """The detector bank, once configured."""
        return self._bank

    def configure(
        self,
        detectors: Mapping[str, Any],
        *,
        force_limit_N: float,
        fault_stall_s: float,
        baseline: Any,
    ) -> None:
        self._bank = guard_bank(
            detectors,
            self._facts.sample_rate_Hz,
            force_limit=force_limit_N,
            fault_stall=fault_stall_s,
            baseline=baseline,
            sensor=self._facts,
        )

    def _require(self) -> DetectorBank:
        if self._bank is None:
            raise HardwareError("the host guard has not been configured")
        return self._bank

    def tare(self, offset_N: float, noise_N: float) -> None:
        self._require().tare(offset_N, noise_N)

    def move(
        self,
        target_xy: tuple[float, float],
        speed_m_per_s: float,
        until: Collection[str],
        max_force_N: float | None = None,
    ) -> MoveStatus:
        bank = self._require()
        start = self._stage.position()
        rate = force_rate(start, target_xy, speed_m_per_s, self._facts.stiffness_N_per_m)
        bank.new_move(rate, speed_m_per_s, max_force_N)
        self._until = frozenset(until) | ({"pressed"} if max_force_N is not None else set())
        return self._stage.move(target_xy, speed_m_per_s)

    def stream(self, request: StreamRequest) -> MotionStream:
        """Start a streamed move on the stage (it must stream) under the host's bank: the
        detectors are armed once, for the fastest force rate the stream can build."""
        bank = self._require()
        stage = self._stage
        if not isinstance(stage, StreamingStage):
            raise HardwareError(f"{stage!r} cannot stream: it has no stream()")
        speed = request.max_speed_m_per_s
        bank.new_move(self._facts.stiffness_N_per_m * speed, speed, request.max_force_N)
        self._until = request.events
        return stage.stream(request)

    def watch(self, block: SampleBlock) -> SampleBlock:
        """Run the bank over ``block``: its events, the zero in use at each sample; an
        event the running move waits for, or a safety event, stops the stage."""
        bank = self._bank
        if bank is None:
            return block if block.zero is not None else replace(block, zero=np.zeros(len(block)))
        rows, zero = bank.scan(block.t, block.force)
        events = tuple(bank.event(r, block.t, block.first_sample) for r in rows)
        read = block.first_sample + len(block)
        stop = False
        for e in events:
            ends = e.type in self._until or e.type in SAFETY_EVENTS
            if ends and self._moves.fire(e, read):
                stop = True
            if e.type in SAFETY_EVENTS:
                stop = True
        if stop:
            self._stage.stop()
        return replace(block, events=events, zero=zero)
