"""The move lifecycle every rig shares (:class:`MoveTracker`): the deadline, a new move
ending the last, completion on the read that reaches the end, and the guard's event."""

from __future__ import annotations

import pytest

from micropush.events import Event
from micropush.hardware.moves import MoveEnd, MovePolicy, MoveTracker

RATE = 1000.0  # samples per second: sample k at (k + 1) ms


def tracker(stops: list[str]) -> MoveTracker:
    return MoveTracker(MovePolicy(factor=2.0, margin=0.1), RATE, stops.append)


def contact(sample: int) -> Event:
    return Event("contact", (sample + 1) / RATE, "contact", 1e-6, sample)


def test_the_deadline_stops_the_move_once_and_it_ends_as_timeout() -> None:
    stops: list[str] = []
    moves = tracker(stops)
    status = moves.begin((0.0, 1e-3), 1e-3, start_sample=100, planned_s=0.2)
    assert status.deadline_s == pytest.approx(0.1 + 2.0 * 0.2 + 0.1)
    moves.update(600)  # run time 0.6 s: not past it
    assert stops == [] and not status.done
    moves.update(601)
    moves.update(650)
    assert stops == ["timeout"]  # once
    moves.ended(MoveEnd("stopped", 655))
    moves.update(655)  # the end is not read yet
    assert not status.done
    moves.update(656)
    assert (status.outcome, status.stop_sample, status.success) == ("timeout", 655, False)


def test_a_move_completes_only_on_the_read_that_reaches_its_end() -> None:
    moves = tracker([])
    status = moves.begin((0.0, 1e-3), 1e-3, 0, 1.0)
    moves.ended(MoveEnd("arrived", 120))
    moves.update(120)
    assert not status.done and moves.pending_end() == 120
    moves.update(121)
    assert (status.outcome, status.stop_sample) == ("arrived", 120)
    assert not moves.running and moves.pending_end() is None


def test_a_new_move_ends_the_last_as_stopped_on_the_sample_before() -> None:
    moves = tracker([])
    first = moves.begin((0.0, 1e-3), 1e-3, 10, 1.0)
    second = moves.begin((0.0, 2e-3), 1e-3, 50, 1.0)
    assert (first.outcome, first.stop_sample) == ("stopped", 49)
    assert moves.current is second and moves.running


def test_only_the_first_end_counts_but_the_same_end_may_move_earlier() -> None:
    moves = tracker([])
    status = moves.begin((0.0, 1e-3), 1e-3, 0, 1.0)
    moves.ended(MoveEnd("arrived", 90))
    moves.ended(MoveEnd("stopped", 80))  # another end: ignored
    moves.ended(MoveEnd("arrived", 85))  # the data told it more precisely
    moves.update(200)
    assert (status.outcome, status.stop_sample) == ("arrived", 85)


def test_the_guards_event_ends_the_move_it_falls_in_and_no_other() -> None:
    moves = tracker([])
    status = moves.begin((0.0, 1e-3), 1e-3, 100, 1.0)
    assert not moves.fire(contact(99), 150)  # before the move began
    assert moves.fire(contact(120), 150)
    assert not moves.fire(contact(130), 150)  # the move's event is the first
    moves.ended(MoveEnd("stopped", 160))
    moves.update(170)
    assert status.event == contact(120)
    # after a move ended (and its end was read) an event is not the move's
    late = moves.begin((0.0, 2e-3), 1e-3, 200, 1.0)
    moves.ended(MoveEnd("arrived", 220))
    assert not moves.fire(contact(230), 240)
    assert moves.fire(contact(215), 240)
    moves.update(240)
    assert late.event == contact(215) and late.outcome == "arrived"


def test_a_device_guards_event_comes_with_the_end() -> None:
    moves = tracker([])
    status = moves.begin((0.0, 1e-3), 1e-3, 0, 1.0)
    moves.ended(MoveEnd("stopped", 42, contact(40)))
    moves.update(50)
    assert status.event == contact(40) and status.outcome == "stopped"
