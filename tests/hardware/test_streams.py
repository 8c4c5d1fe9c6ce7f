"""Streamed moves as the host sees them (:class:`MotionStream`): a command is checked
against the request's bounds before it goes out, one that breaks them aborts the stream,
and the move tracker aborts a stream whose commands stop coming."""

from __future__ import annotations

import pytest

from micropush.errors import HardwareError
from micropush.hardware.moves import MoveEnd, MovePolicy, MoveTracker
from micropush.hardware.streams import MotionStream, StreamRequest

RATE = 1000.0


class Link:
    """A backend's hooks, recorded: the commands sent and the stops asked for."""

    def __init__(self) -> None:
        self.sent: list[tuple[str, tuple[float, float]]] = []
        self.stops: list[str] = []
        self.samples = 100


def stream(link: Link, request: StreamRequest) -> tuple[MotionStream, MoveTracker]:
    moves = MoveTracker(MovePolicy(), RATE, link.stops.append)
    status = moves.begin(
        (0.0, 0.0),
        request.max_speed_m_per_s,
        link.samples,
        request.duration_s,
        silence_s=request.timeout_s,
    )
    s = MotionStream(
        status,
        request,
        (0.0, 0.0),
        moves,
        send=link.sent.append,
        end=lambda: link.stops.append("host_request"),
        clock=lambda: link.samples,
        sample_rate_Hz=RATE,
    )
    return s, moves


REQUEST = StreamRequest(1e-3, (100e-6, 50e-6), 2.0, 0.05, {"contact"}, 5e-6)


def test_the_request_checks_its_bounds_and_names_its_events() -> None:
    assert REQUEST.box((1e-3, 0.0)) == pytest.approx((0.9e-3, 1.1e-3, -50e-6, 50e-6))
    assert REQUEST.events == {"contact", "pressed"}
    for bad in (
        {"max_speed_m_per_s": 0.0},
        {"duration_s": float("inf")},
        {"timeout_s": -1.0},
        {"reach_xy_m": (-1e-6, 0.0)},
    ):
        fields = {
            "max_speed_m_per_s": 1e-3,
            "reach_xy_m": (1e-4, 1e-4),
            "duration_s": 1.0,
            "timeout_s": 0.1,
        } | bad
        with pytest.raises(HardwareError, match=next(iter(bad))):
            StreamRequest(**fields)  # type: ignore[arg-type]  # each field in turn


def test_commands_within_the_bounds_go_out_and_reset_the_silence() -> None:
    link = Link()
    s, moves = stream(link, REQUEST)
    assert s.velocity((0.6e-3, 0.8e-3))  # 1 mm/s, on the bound
    link.samples += 40
    moves.update(link.samples)
    assert s.setpoint((30e-6, -20e-6))  # 36 um in 40 ms: 0.9 mm/s
    assert link.sent == [("velocity", (0.6e-3, 0.8e-3)), ("setpoint", (30e-6, -20e-6))]
    assert [sample for sample, _ in s.sent] == [100, 140]
    link.samples += 45
    moves.update(link.samples)  # 45 ms since the last command: within the 50 ms
    assert s.running and link.stops == []


@pytest.mark.parametrize(
    ("command", "value", "reason"),
    [
        ("velocity", (1.1e-3, 0.0), "speed"),
        ("velocity", (float("nan"), 0.0), "speed"),
        ("setpoint", (0.0, 60e-6), "travel"),
        ("setpoint", (101e-6, 0.0), "travel"),
        ("setpoint", (90e-6, 0.0), "speed"),  # 90 um in 10 ms
    ],
)
def test_a_command_beyond_the_bounds_is_not_sent_and_aborts(
    command: str, value: tuple[float, float], reason: str
) -> None:
    link = Link()
    s, moves = stream(link, REQUEST)
    link.samples += 10
    assert not getattr(s, command)(value)
    assert link.sent == [] and link.stops == ["abort"]
    moves.ended(MoveEnd("stopped", link.samples + 3))
    moves.update(link.samples + 4)
    assert (s.status.outcome, s.status.reason, s.status.success) == ("aborted", reason, False)
    assert not s.velocity((0.0, 0.0))  # an ended stream takes no more commands
    assert link.sent == []


def test_a_stream_whose_commands_stop_coming_is_aborted_for_silence() -> None:
    link = Link()
    s, moves = stream(link, REQUEST)
    assert s.velocity((0.0, 1e-3))
    moves.update(150)  # 50 ms: not yet longer than the timeout
    assert link.stops == []
    moves.update(151)
    assert link.stops == ["abort"]
    moves.ended(MoveEnd("stopped", 153))
    moves.update(154)
    assert (s.status.outcome, s.status.reason) == ("aborted", "silence")


def test_a_device_that_ended_the_stream_itself_says_why() -> None:
    link = Link()
    s, moves = stream(link, REQUEST)
    moves.ended(MoveEnd("arrived", 2099, reason="duration"))
    moves.update(2100)
    assert (s.status.outcome, s.status.reason, s.status.success) == ("arrived", "duration", True)
    link2 = Link()
    s2, moves2 = stream(link2, REQUEST)
    moves2.ended(MoveEnd("aborted", 130, reason="travel"))
    moves2.update(131)
    assert (s2.status.outcome, s2.status.reason) == ("aborted", "travel")


def test_ending_the_stream_slows_the_stage_to_rest_as_stopped() -> None:
    link = Link()
    s, moves = stream(link, REQUEST)
    s.end()
    assert link.stops == ["host_request"]
    moves.ended(MoveEnd("stopped", 105))
    moves.update(106)
    assert (s.status.outcome, s.status.reason, s.status.success) == ("stopped", None, True)
