"""The message set over a python-can ``virtual`` bus, host and target in one process."""

from __future__ import annotations

import can
import pytest

from micropush.hardware.rt import (
    Decoder,
    GuardedMove,
    GuardedMoveAck,
    HostHeartbeat,
    ParamSet,
    RtMessage,
    Stop,
    Tare,
    TelemetrySample,
    encode,
    encode_all,
)

from .helpers import virtual_bus

pytestmark = pytest.mark.timing

TIMEOUT_S = 1.0


def _receive(bus: can.BusABC, decoder: Decoder, n: int) -> list[RtMessage]:
    """The next ``n`` complete messages on ``bus``."""
    out: list[RtMessage] = []
    while len(out) < n:
        frame = bus.recv(timeout=TIMEOUT_S)
        assert frame is not None, f"only {len(out)} of {n} messages arrived"
        message = decoder.decode(frame)
        if message is not None:
            out.append(message)
    return out


def test_commands_and_telemetry_cross_a_virtual_bus(channel: str) -> None:
    commands: list[RtMessage] = [
        ParamSet("force_limit", 2.0**-16),
        Tare(2.5e-7, 4e-8),
        GuardedMove(1, (-1e-3, 2.5e-3), 2e-4, frozenset({"contact", "pressed"}), 3e-6),
        HostHeartbeat(0),
        Stop("host_request", 1),
    ]
    answers: list[RtMessage] = [
        GuardedMoveAck(1, "accepted", 17),
        *(TelemetrySample(c, c / 1e9, (c / 1e9, 0.0), 0.0) for c in range(65534, 65536)),
        TelemetrySample(0, 0.0, (0.0, 0.0), 0.0),
    ]
    with virtual_bus(channel) as host, virtual_bus(channel) as target:
        for frame in encode_all(commands):
            host.send(frame)
        assert _receive(target, Decoder(), len(commands)) == commands
        for frame in encode_all(answers):
            target.send(frame)
        assert _receive(host, Decoder(), len(answers)) == answers
        assert host.recv(timeout=0) is None and target.recv(timeout=0) is None


def test_a_target_interleaving_frames_keeps_them_apart(channel: str) -> None:
    sample = TelemetrySample(5, 1e-6, (1e-6, 2e-6), 1e-9)
    move = GuardedMove(2, (0.0, 1e-3), 1e-4)
    force, position = encode(sample)
    target_half, go = encode(move)
    with virtual_bus(channel) as a, virtual_bus(channel) as b:
        for frame in (target_half, force, go, position):
            a.send(frame)
        decoder = Decoder()
        assert _receive(b, decoder, 2) == [move, sample]
        assert decoder.pending == 0 and decoder.orphans == 0
