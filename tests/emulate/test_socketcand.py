"""The socketcand server: its protocol, its handshake, bad input, several clients, a
python-can client in another process, the round-trip measurement, and a clean stop."""

from __future__ import annotations

import math
import os
import select
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import can
import pytest
from can.interfaces.socketcand.socketcand import (
    convert_ascii_message_to_can_message,
    convert_can_message_to_ascii_message,
)

from micropush.emulate.socketcand import (
    HOST,
    SocketcandServer,
    format_frame,
    measure_round_trip,
    parse_send,
)
from micropush.errors import HardwareError
from micropush.hardware.rt import (
    Decoder,
    GuardedMove,
    GuardedMoveAck,
    HostHeartbeat,
    TelemetrySample,
    encode_all,
)

pytestmark = pytest.mark.timing

PEER = Path(__file__).with_name("socketcand_peer.py")


def virtual_bus(channel: str) -> can.BusABC:
    """A python-can virtual bus on ``channel`` that reads no config file or environment."""
    return can.Bus(interface="virtual", channel=channel, ignore_config=True)


TIMEOUT_S = 2.0


@contextmanager
def serving(bus_channel: str, **options: object) -> Iterator[SocketcandServer]:
    """A started server that owns a virtual bus on ``bus_channel``."""
    with SocketcandServer(virtual_bus(bus_channel), owns_bus=True, **options) as server:  # type: ignore[arg-type]
        yield server


@contextmanager
def raw_client(server: SocketcandServer) -> Iterator[socket.socket]:
    sock = socket.create_connection((HOST, server.port), timeout=TIMEOUT_S)
    try:
        yield sock
    finally:
        sock.close()


def handshake(sock: socket.socket, channel: str = "can0") -> None:
    """The handshake as python-can's client does it: one exact recv per reply."""
    assert sock.recv(256) == b"< hi >"
    sock.sendall(f"< open {channel} >".encode())
    assert sock.recv(256) == b"< ok >"
    sock.sendall(b"< rawmode >")
    assert sock.recv(256) == b"< ok >"


def read_messages(sock: socket.socket, n: int) -> list[str]:
    """The next ``n`` ``< ... >`` messages from ``sock`` (fewer if it closes)."""
    buffer, out = b"", []
    while len(out) < n:
        chunk = sock.recv(4096)
        if not chunk:
            break
        buffer += chunk
        while b">" in buffer:
            head, buffer = buffer.split(b">", 1)
            out.append(head.decode("ascii").strip() + " >")
    return out


def frame(ident: int, data: bytes, extended: bool = False) -> can.Message:
    return can.Message(arbitration_id=ident, data=data, is_extended_id=extended)


def receive(bus: can.BusABC) -> can.Message:
    msg = bus.recv(timeout=TIMEOUT_S)
    assert msg is not None, "no frame arrived on the bus"
    return msg


# ------------------------------------------------------------------------ protocol


@pytest.mark.parametrize(
    "msg",
    [
        frame(0x123, bytes(range(8))),
        frame(0x7FF, b"\x0a"),
        frame(0x1ABCDEF0, b"\x00\xff", extended=True),
        frame(0x001, b""),
    ],
)
def test_frames_are_written_as_python_can_reads_them(msg: can.Message) -> None:
    msg.timestamp = 1_700_000_000.000_001
    text = format_frame(msg)
    assert " 1700000000.000001 " in text
    read = convert_ascii_message_to_can_message(text)
    assert read is not None
    assert (read.arbitration_id, read.is_extended_id, bytes(read.data)) == (
        msg.arbitration_id,
        msg.is_extended_id,
        bytes(msg.data),
    )


@pytest.mark.parametrize(
    "msg",
    [
        frame(0x123, bytes([1, 0x0F, 0x10, 0xFF])),
        frame(0x000, b""),
        frame(0x1FFFFFFF, bytes(8), extended=True),
    ],
)
def test_sends_are_read_as_python_can_writes_them(msg: can.Message) -> None:
    text = convert_can_message_to_ascii_message(msg)
    parsed = parse_send(text.strip("<> ").split())
    assert (parsed.arbitration_id, parsed.is_extended_id, bytes(parsed.data)) == (
        msg.arbitration_id,
        msg.is_extended_id,
        bytes(msg.data),
    )


@pytest.mark.parametrize(
    ("words", "match"),
    [
        (["send", "123"], "expected"),
        (["sned", "123", "0"], "expected"),
        (["send", "0x12", "0"], "not 1 to 8 hex"),
        (["send", "800", "0"], "11-bit"),
        (["send", "3FFFFFFF", "0"], "29-bit"),
        (["send", "123", "9", *["0"] * 9], "not 0 to 8"),
        (["send", "123", "A"], "not 0 to 8"),
        (["send", "123", "2", "01"], "2 but 1 data bytes"),
        (["send", "123", "1", "100"], "not 1 or 2 hex"),
        (["send", "123", "1", "-1"], "not 1 or 2 hex"),
    ],
)
def test_malformed_sends_are_refused(words: list[str], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        parse_send(words)


# ----------------------------------------------------------------------- handshake


def test_the_rawmode_reply_arrives_alone_before_any_frame(channel: str) -> None:
    with (
        serving(channel, handshake_grace_s=0.3) as server,
        virtual_bus(channel) as bus,
        raw_client(server) as sock,
    ):
        assert sock.recv(256) == b"< hi >"
        sock.sendall(b"< open can0 >")
        assert sock.recv(256) == b"< ok >"
        bus.send(frame(0x100, b"\x01"))  # before raw mode: not for this client
        time.sleep(0.1)
        sock.sendall(b"< rawmode >")
        time.sleep(0.02)
        bus.send(frame(0x101, b"\x02"))  # within the grace: waits
        time.sleep(0.1)
        assert sock.recv(256) == b"< ok >"
        (text,) = read_messages(sock, 1)
        assert text.startswith("< frame 101 ") and text.endswith(" 02 >")


def test_a_channel_not_served_is_refused_and_closed(channel: str) -> None:
    with serving(channel) as server, raw_client(server) as sock:
        assert sock.recv(256) == b"< hi >"
        sock.sendall(b"< open vcan7 >")
        assert sock.recv(256).startswith(b"< error ")
        assert sock.recv(256) == b""


def test_any_channel_is_served_when_none_is_named(channel: str) -> None:
    with serving(channel, channel=None) as server, raw_client(server) as sock:
        handshake(sock, "vcan7")


def test_a_garbled_handshake_closes_that_client_only(channel: str) -> None:
    with serving(channel) as server:
        with raw_client(server) as sock:
            assert sock.recv(256) == b"< hi >"
            sock.sendall(b"< hello there >")
            assert sock.recv(256) == b""
        with raw_client(server) as sock:
            handshake(sock)


# ----------------------------------------------------------------------- bad input


def test_malformed_input_is_ignored_and_serving_goes_on(channel: str) -> None:
    with serving(channel) as server, virtual_bus(channel) as bus, raw_client(server) as sock:
        handshake(sock)
        sock.sendall(
            b"garbage < bogus > < send 12 > < send 800 1 00 >\xff\xfe< send 12 2 01 >"
            b"< send 12 1 zz ><><rawmode>< send 123 2 1 ff >"
        )
        msg = receive(bus)
        assert (msg.arbitration_id, bytes(msg.data)) == (0x123, b"\x01\xff")
        assert bus.recv(timeout=0.05) is None
        assert server.stats.malformed >= 7 and server.stats.to_bus == 1
        sock.sendall(b"< send 124 0 >")
        assert receive(bus).arbitration_id == 0x124


def test_an_endless_line_closes_that_client(channel: str) -> None:
    with serving(channel) as server:
        with raw_client(server) as sock:
            handshake(sock)
            sock.sendall(b"< send " + b"1" * 2000)
            assert sock.recv(256) == b""
        with raw_client(server) as sock:
            handshake(sock)


def test_connections_beyond_max_clients_are_closed(channel: str) -> None:
    with serving(channel, max_clients=1) as server, raw_client(server) as first:
        handshake(first)
        with raw_client(server) as second:
            assert second.recv(256) == b""


# -------------------------------------------------------------------- two clients


def test_a_clients_frame_reaches_the_bus_and_the_other_clients(channel: str) -> None:
    with (
        serving(channel, handshake_grace_s=0.0) as server,
        virtual_bus(channel) as bus,
        raw_client(server) as a,
        raw_client(server) as b,
    ):
        handshake(a)
        handshake(b)
        a.sendall(b"< send 321 2 ab c >")
        msg = receive(bus)
        assert (msg.arbitration_id, bytes(msg.data)) == (0x321, b"\xab\x0c")
        (text,) = read_messages(b, 1)
        assert text.startswith("< frame 321 ") and text.endswith(" AB0C >")
        bus.send(frame(0x222, b"\x07"))
        assert read_messages(a, 1)[0].endswith(" 07 >")  # not its own 0x321 first
        assert read_messages(b, 1)[0].endswith(" 07 >")
        assert server.clients == 2


# ------------------------------------------------------------- a second process


def _read_line(proc: subprocess.Popen[bytes], timeout_s: float) -> str:
    """One line of the child's stdout, read byte by byte so nothing stays buffered."""
    assert proc.stdout is not None
    fd = proc.stdout.fileno()
    line = b""
    deadline = time.monotonic() + timeout_s
    while not line.endswith(b"\n"):
        ready, _, _ = select.select([fd], [], [], max(0.0, deadline - time.monotonic()))
        if not ready:
            raise AssertionError(f"no line from the peer within {timeout_s} s (got {line!r})")
        byte = os.read(fd, 1)
        if not byte:
            raise AssertionError(f"the peer closed its output (got {line!r})")
        line += byte
    return line.decode().strip()


def test_a_python_can_client_in_another_process(channel: str) -> None:
    move = GuardedMove(3, (1e-3, -1e-3), 5e-4, frozenset({"obstacle"}), 8e-6)
    beat = HostHeartbeat(200)
    answers = [TelemetrySample(65535, 2e-6, (1e-3, -1e-3), 0.0), GuardedMoveAck(3, "busy", 99)]
    sent = [f"{f.arbitration_id:03X}#{bytes(f.data).hex()}" for f in encode_all([move, beat])]
    answer_frames = encode_all(answers)
    with serving(channel) as server, virtual_bus(channel) as bus:
        proc = subprocess.Popen(
            [sys.executable, str(PEER), str(server.port), str(len(answer_frames)), *sent],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            bufsize=0,
        )
        try:
            assert _read_line(proc, 15.0) == "ready"
            decoder = Decoder()
            got = []
            while len(got) < 2:
                message = decoder.decode(receive(bus))
                if message is not None:
                    got.append(message)
            assert got == [move, beat]
            for f in answer_frames:
                bus.send(f)
            out, err = proc.communicate(timeout=15.0)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
        assert proc.returncode == 0, err.decode(errors="replace")
        lines = out.decode().split("\n")
        assert lines[-2:] == ["done", ""]
        frames = []
        for line in lines[:-2]:
            ident, data = line.removeprefix("frame ").split("#")
            frames.append(frame(int(ident, 16), bytes.fromhex(data)))
        assert Decoder().decode_all(frames) == answers


# -------------------------------------------------------------------- measurement


def test_the_round_trip_measurement_returns_sane_numbers() -> None:
    result = measure_round_trip(20, warmup=2)
    assert result.n == 20
    for value in (result.median_ms, result.p99_ms, result.max_ms):
        assert math.isfinite(value) and value > 0
    assert result.median_ms <= result.p99_ms <= result.max_ms


def test_the_round_trip_measurement_wants_frames() -> None:
    with pytest.raises(ValueError, match="at least 1"):
        measure_round_trip(0)


# ---------------------------------------------------------------------- lifecycle


def test_stop_closes_the_clients(channel: str) -> None:
    server = SocketcandServer(virtual_bus(channel), owns_bus=True)
    with pytest.raises(HardwareError, match="not started"):
        _ = server.port
    server.start()
    with pytest.raises(HardwareError, match="only once"):
        server.start()
    try:
        with raw_client(server) as sock:
            handshake(sock)
            server.stop()
            assert sock.recv(256) == b""
    finally:
        server.stop()
    assert server.clients == 0


def test_a_bus_not_owned_stays_open(channel: str) -> None:
    with virtual_bus(channel) as bus:
        with SocketcandServer(bus):
            pass
        bus.send(frame(0x10, b"\0"))  # still usable


def test_only_loopback_is_listened_on(channel: str) -> None:
    with serving(channel) as server:
        assert server.port > 0
        assert server._listener is not None
        assert server._listener.getsockname()[0] == "127.0.0.1"


def test_a_bound_server_refuses_clients_until_it_starts(channel: str) -> None:
    server = SocketcandServer(virtual_bus(channel), owns_bus=True).bind()
    try:
        port = server.port
        with pytest.raises(ConnectionRefusedError):
            socket.create_connection((HOST, port), timeout=TIMEOUT_S).close()
        server.start()
        assert server.port == port
        with raw_client(server) as sock:
            handshake(sock)
    finally:
        server.stop()


def test_a_port_in_use_fails_at_bind(channel: str) -> None:
    with serving(channel) as first:
        second = SocketcandServer(virtual_bus(channel + "b"), owns_bus=True, port=first.port)
        with pytest.raises(HardwareError, match=f"cannot listen on 127.0.0.1:{first.port}"):
            second.bind()
        second.stop()


def test_an_endpoints_tap_takes_the_frames_it_wants_in_the_reader_thread() -> None:
    server = SocketcandServer(channel="can0")  # no bus: the server's own endpoint
    seen: list[tuple[int, str]] = []

    def tap(msg: can.Message) -> bool:
        seen.append((msg.arbitration_id, threading.current_thread().name))
        return msg.arbitration_id == 0x400

    server.bus.tap = tap  # type: ignore[attr-defined]
    with server, raw_client(server) as sock:
        handshake(sock)
        sock.sendall(b"< send 400 1 07 >< send 123 1 01 >")
        msg = receive(server.bus)
        assert msg.arbitration_id == 0x123 and bytes(msg.data) == b"\x01"
        assert server.bus.recv(timeout=0.1) is None  # the tapped frame was not queued
    assert [ident for ident, _ in seen] == [0x400, 0x123]
    assert all(name.endswith("-rx") for _, name in seen)


def test_the_server_has_heard_through_now_only_once_its_readers_have_caught_up() -> None:
    server = SocketcandServer(channel="can0")
    hold = threading.Event()
    holding = threading.Event()
    held = threading.Event()
    tapped = threading.Event()

    def slow_tap(msg: can.Message) -> bool:
        if msg.arbitration_id != 0x400:
            return False
        if holding.is_set():
            held.set()
            hold.wait(5.0)  # the reader is held up with this frame in hand
        tapped.set()
        return True

    server.bus.tap = slow_tap  # type: ignore[attr-defined]
    with server, raw_client(server) as sock:
        handshake(sock)
        sock.sendall(b"< send 400 1 01 >")  # a tapped frame: this client counts from now on
        assert tapped.wait(2.0)
        assert wait_for_heard(server, time.monotonic())
        holding.set()
        before = time.monotonic()
        sock.sendall(b"< send 400 1 07 >")
        try:
            assert held.wait(2.0)
            assert server.bus.heard_through() < before  # type: ignore[attr-defined]
            sock.sendall(b"< send 123 1 01 >")  # waits in the socket behind the held reader
            time.sleep(0.05)
            assert server.bus.heard_through() < before  # type: ignore[attr-defined]
        finally:
            hold.set()
        assert receive(server.bus).arbitration_id == 0x123
        assert wait_for_heard(server, time.monotonic())
    assert server.heard_through() >= time.monotonic() - 0.01  # no client: now


def wait_for_heard(server: SocketcandServer, since: float, timeout_s: float = 2.0) -> bool:
    """Whether the server says, within ``timeout_s``, it heard all sent before ``since``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if server.heard_through() >= since:
            return True
        time.sleep(0.005)
    return False
