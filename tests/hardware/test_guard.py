"""The host guard: the same detector bank as a device guard, over each block the rig
read; an event a move waits for ends it and stops the stage, a safety event stops the
stage at any time."""

from __future__ import annotations

from typing import Any

import numpy as np

from micropush.facts import SensorFacts
from micropush.hardware.block import SampleBlock
from micropush.hardware.guard import HostGuard
from micropush.hardware.moves import MoveEnd, MovePolicy, MoveTracker
from micropush.hardware.status import MoveStatus
from micropush.spec.detectors import ThresholdDetectorSpec
from micropush.spec.profile import BaselineSpec

RATE = 10_000.0
FACTS = SensorFacts(RATE, 0.05e-6, 2000.0, 8.0, 0.0)
LIMIT = 5e-6


class Stage:
    """A stage that records what the guard asks of it."""

    def __init__(self, moves: MoveTracker) -> None:
        self.moves = moves
        self.stops = 0
        self.at = (0.0, 0.0)

    def move(self, target_xy: tuple[float, float], speed: float) -> MoveStatus:
        return self.moves.begin(target_xy, speed, 0, 1.0)

    def stop(self) -> None:
        self.stops += 1

    def position(self) -> tuple[float, float]:
        return self.at


def guarded() -> tuple[HostGuard, Stage, MoveTracker]:
    moves = MoveTracker(MovePolicy(), RATE, lambda _why: None)
    stage = Stage(moves)
    guard = HostGuard(stage, moves, FACTS, 1e-3)
    guard.configure(
        {"contact": ThresholdDetectorSpec(threshold="1 uN")},
        force_limit_N=LIMIT,
        fault_stall_s=0.01,
        baseline=BaselineSpec(track=False),
    )
    guard.tare(0.0, 0.05e-6)
    return guard, stage, moves


def block(first: int, force: Any) -> SampleBlock:
    f = np.asarray(force, dtype=float) + np.random.default_rng(first).normal(0, 1e-9, len(force))
    n = len(f)
    return SampleBlock(first, (first + np.arange(1, n + 1)) / RATE, f, np.zeros((n, 2)))


def test_an_event_the_move_waits_for_ends_it_and_stops_the_stage() -> None:
    guard, stage, moves = guarded()
    status = guard.move((0.0, 1e-3), 1e-4, {"contact"})
    seen = guard.watch(block(0, [0.0] * 50 + [2e-6] * 50))
    assert [e.type for e in seen.events] == ["contact"] and seen.zero is not None
    assert stage.stops == 1 and guard.site == "host"
    moves.ended(MoveEnd("stopped", 110))
    moves.update(120)
    assert status.event is not None and status.event.sample == 50


def test_an_event_the_move_does_not_wait_for_leaves_it_alone() -> None:
    guard, stage, moves = guarded()
    status = guard.move((0.0, 1e-3), 1e-4, set())
    guard.watch(block(0, [0.0] * 50 + [2e-6] * 50))
    assert stage.stops == 0 and moves.running and status.event is None


def test_the_force_limit_stops_the_stage_between_moves() -> None:
    guard, stage, moves = guarded()
    guard.move((0.0, 1e-3), 1e-4, set())
    moves.ended(MoveEnd("arrived", 9))
    moves.update(10)
    assert not moves.running
    seen = guard.watch(block(10, [0.0] * 20 + [6e-6] * 20))
    assert "force_limit" in [e.type for e in seen.events]
    assert stage.stops == 1


def test_an_unconfigured_guard_watches_nothing() -> None:
    moves = MoveTracker(MovePolicy(), RATE, lambda _why: None)
    guard = HostGuard(Stage(moves), moves, FACTS, 1e-3)
    seen = guard.watch(block(0, [9e-6] * 10))
    assert seen.events == () and seen.zero is not None and not seen.zero.any()
