"""A minimal socketcand server: a python-can bus served over TCP on 127.0.0.1.

It speaks the raw mode of socketcand's ASCII protocol, as python-can's ``socketcand``
interface uses it, so tests and the realtime target's emulator can put a CAN bus (an
in-process ``virtual`` one, say) behind a TCP port and reach it from another process::

    server -> client   < hi >                          on connect
    client -> server   < open CHANNEL >                -> < ok >  (or < error ... >, closed)
    client -> server   < rawmode >                     -> < ok >
    server -> client   < frame ID SECONDS.USECONDS DATAHEX >   each frame on the bus
    client -> server   < send ID LEN B0 B1 ... >       a frame onto the bus

IDs are hex, 3 digits for 11-bit and 8 digits for 29-bit identifiers; frame data is
contiguous hex, the bytes of ``send`` one hex number each.

Behaviour worth knowing (from python-can's client):

- The client reads each handshake reply with one ``recv`` and compares it exactly, so
  every reply goes out alone, and no frame reaches a client until ``handshake_grace_s``
  after its ``rawmode`` reply: frames of the bus in the meantime wait in its queue.
- A refused connection makes the client retry for 10 s: :meth:`SocketcandServer.start`
  listens before it returns, so a client started afterwards always finds the port.
- A frame one client sends goes onto the bus and to the other clients in raw mode (as
  SocketCAN's local loopback would show it), not back to the sender.

Limits: classic CAN data frames only (error, remote and CAN FD frames of the bus are not
forwarded); no broadcast-manager mode, no ``echo``, no beacon; malformed input is logged
and ignored, a garbled handshake or an endless line closes that client. A client that
does not read loses frames once ``queue_frames`` are waiting for it (counted in
``stats.dropped``); the bus is never held up for it.
"""

from __future__ import annotations

import contextlib
import logging
import math
import queue
import re
import select
import socket
import statistics
import sys
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from types import TracebackType
from typing import Self

import can

from micropush.errors import HardwareError

__all__ = [
    "HOST",
    "RoundTrip",
    "ServerEndpoint",
    "ServerStats",
    "SocketcandServer",
    "format_frame",
    "measure_round_trip",
    "parse_send",
]

log = logging.getLogger(__name__)

#: The only address the server listens on.
HOST = "127.0.0.1"
# Longest unterminated input kept before the client is closed, characters.
_MAX_LINE = 1024
_HEX_ID = re.compile(r"[0-9A-Fa-f]{1,8}")
_HEX_BYTE = re.compile(r"[0-9A-Fa-f]{1,2}")
_DLC = re.compile(r"[0-9]")


def format_frame(msg: can.Message) -> str:
    """The ``< frame ... >`` line of a data frame; its timestamp (s since the epoch) is the
    frame's own, or now if it has none."""
    ident = f"{msg.arbitration_id:08X}" if msg.is_extended_id else f"{msg.arbitration_id:03X}"
    ts = msg.timestamp if math.isfinite(msg.timestamp) and msg.timestamp > 0 else time.time()
    seconds, micros = divmod(round(ts * 1e6), 1_000_000)
    return f"< frame {ident} {seconds}.{micros:06d} {bytes(msg.data).hex().upper()} >"


def parse_send(tokens: list[str]) -> can.Message:
    """The frame of a ``< send ID LEN B0 ... >`` command split into words (``send`` first).

    Raises:
        ValueError: saying what is wrong (an id, a length or a byte that is no hex
            number, an id too large for its width, a byte count that is not ``LEN``).
    """
    if len(tokens) < 3 or tokens[0] != "send":
        raise ValueError("expected 'send ID LEN [BYTES]'")
    ident, dlc_text, data_text = tokens[1], tokens[2], tokens[3:]
    if not _HEX_ID.fullmatch(ident):
        raise ValueError(f"id {ident!r} is not 1 to 8 hex digits")
    extended = len(ident) == 8
    arbitration_id = int(ident, 16)
    if arbitration_id > (0x1FFFFFFF if extended else 0x7FF):
        width = "29-bit" if extended else "11-bit"
        raise ValueError(f"id {ident} does not fit an {width} identifier")
    if not _DLC.fullmatch(dlc_text) or int(dlc_text) > 8:
        raise ValueError(f"length {dlc_text!r} is not 0 to 8")
    dlc = int(dlc_text)
    if len(data_text) != dlc:
        raise ValueError(f"length {dlc} but {len(data_text)} data bytes")
    for b in data_text:
        if not _HEX_BYTE.fullmatch(b):
            raise ValueError(f"data byte {b!r} is not 1 or 2 hex digits")
    return can.Message(
        arbitration_id=arbitration_id,
        is_extended_id=extended,
        data=bytes(int(b, 16) for b in data_text),
        dlc=dlc,
        timestamp=time.time(),
    )


@dataclass
class ServerStats:
    """Counts since the server started: frames put on the bus from clients, frames queued
    for clients, frames dropped for clients that did not read, malformed commands, and
    frames the bus refused."""

    to_bus: int = 0
    to_clients: int = 0
    dropped: int = 0
    malformed: int = 0
    bus_errors: int = 0


class _Client:
    """One connection: a reader thread (handshake, commands) and a writer thread (frames)."""

    def __init__(self, server: SocketcandServer, sock: socket.socket, number: int) -> None:
        self.server = server
        self.sock = sock
        try:
            host, port = sock.getpeername()[:2]
            self.name = f"client {number} ({host}:{port})"
        except OSError:
            self.name = f"client {number}"
        self.outbox: queue.Queue[str] = queue.Queue(server.queue_frames)
        self.raw = threading.Event()
        self._raw_at = 0.0
        self.closed = threading.Event()
        #: Whether this client has sent a frame the endpoint's tap took: from then on
        #: its reader waits in ``select`` before it reads, and :meth:`heard_through`
        #: holds for it (one more hand-over of the interpreter per read, so only here).
        self.tapped = False
        #: True while the reader of a tapped client waits for bytes (set only once it has
        #: carried out all it read; cleared before it reads again).
        self.waiting = False
        self._heard_through = time.monotonic()
        self._send_lock = threading.Lock()
        self.reader = threading.Thread(target=self._read, name=f"socketcand-{number}-rx")
        self.writer = threading.Thread(target=self._write, name=f"socketcand-{number}-tx")
        self.state = "no_bus"

    def start(self) -> None:
        self.writer.start()
        self.reader.start()

    def close(self) -> None:
        """Stop both threads (idempotent); the reader closes the socket."""
        if self.closed.is_set():
            return
        self.closed.set()
        self.raw.set()
        with contextlib.suppress(OSError):
            self.sock.shutdown(socket.SHUT_RDWR)

    def offer(self, text: str) -> None:
        try:
            self.outbox.put_nowait(text)
        except queue.Full:
            dropped = self.server._count("dropped")
            if dropped == 1 or dropped % 1000 == 0:
                log.warning("socketcand: %s does not read; %d frame(s) dropped", self.name, dropped)
        else:
            self.server._count("to_clients")

    def _send(self, text: str) -> None:
        with self._send_lock:
            self.sock.sendall(text.encode("ascii", errors="replace"))

    def _read(self) -> None:
        try:
            self._send("< hi >")
            buffer = ""
            while not self.closed.is_set():
                if self.tapped:
                    self.waiting = True
                    ready, _, _ = select.select([self.sock], [], [], self.server.poll_s)
                    self.waiting = False
                    if not ready:
                        continue
                chunk = self.sock.recv(4096)
                if not chunk:
                    break
                rest = self._handle(buffer + chunk.decode("ascii", errors="replace"))
                if rest is None:
                    break
                buffer = rest
        except OSError as exc:
            if not self.closed.is_set():
                log.info("socketcand: %s: %s", self.name, exc)
        except Exception:
            log.exception("socketcand: %s: unexpected error; closing it", self.name)
        finally:
            self.close()
            self.writer.join()
            self.sock.close()
            self.server._forget(self)

    def heard_through(self) -> float:
        """For a tapped client: a monotonic time, s, before which every byte it sent
        has been read and carried out: now, if nothing waits unread and the reader waits
        for more; otherwise the last time that was so (the reader is behind)."""
        now = time.monotonic()
        try:
            unread = bool(select.select([self.sock], [], [], 0)[0])
        except (OSError, ValueError):
            return self._heard_through
        # looked at in this order, a reader found waiting has carried out whatever it
        # took from the socket before ``now``
        if not unread and self.waiting:
            self._heard_through = now
        return self._heard_through

    def _handle(self, buffer: str) -> str | None:
        """Carry out every complete command in ``buffer``; the unfinished rest, or None to
        close the client."""
        while True:
            start = buffer.find("<")
            if start < 0:
                if buffer.strip():
                    log.warning("socketcand: %s: ignoring %r outside < >", self.name, buffer[:80])
                    self.server._count("malformed")
                return ""
            if buffer[:start].strip():
                log.warning(
                    "socketcand: %s: ignoring %r outside < >", self.name, buffer[:start][:80]
                )
                self.server._count("malformed")
            end = buffer.find(">", start)
            if end < 0:
                if len(buffer) - start > _MAX_LINE:
                    log.warning(
                        "socketcand: %s: no '>' in %d characters; closing", self.name, _MAX_LINE
                    )
                    return None
                return buffer[start:]
            words = buffer[start + 1 : end].split()
            buffer = buffer[end + 1 :]
            if not self._command(words):
                return None

    def _command(self, words: list[str]) -> bool:
        """Carry out one command; False closes the client."""
        if self.state == "no_bus":
            if len(words) == 2 and words[0] == "open":
                wanted = self.server.channel
                if wanted is not None and words[1] != wanted:
                    log.warning(
                        "socketcand: %s asked for channel %r; serving %r",
                        self.name,
                        words[1],
                        wanted,
                    )
                    self._send(f"< error no such channel {words[1]} >")
                    return False
                self._send("< ok >")
                self.state = "bus"
                return True
            log.warning(
                "socketcand: %s: expected '< open CHANNEL >', got %r; closing", self.name, words
            )
            self.server._count("malformed")
            return False
        if words == ["rawmode"] and self.state == "bus":
            # Frames queue from here on, but go out only after the reply and the grace.
            self.state = "raw"
            self._send("< ok >")
            self._raw_at = time.monotonic()
            self.raw.set()
            return True
        if words[:1] == ["send"]:
            try:
                msg = parse_send(words)
            except ValueError as exc:
                log.warning("socketcand: %s: ignoring < %s >: %s", self.name, " ".join(words), exc)
                self.server._count("malformed")
                return True
            self.server._transmit(msg, origin=self)
            return True
        log.warning("socketcand: %s: ignoring unsupported < %s >", self.name, " ".join(words))
        self.server._count("malformed")
        return True

    def _write(self) -> None:
        poll = self.server.poll_s
        try:
            self.raw.wait()
            grace_end = self._raw_at + self.server.handshake_grace_s
            while not self.closed.is_set() and (left := grace_end - time.monotonic()) > 0:
                self.closed.wait(left)
            while not self.closed.is_set():
                try:
                    parts = [self.outbox.get(timeout=poll)]
                except queue.Empty:
                    continue
                while len(parts) < 64:
                    try:
                        parts.append(self.outbox.get_nowait())
                    except queue.Empty:
                        break
                self._send("".join(parts))
        except OSError as exc:
            if not self.closed.is_set():
                log.info("socketcand: %s: %s", self.name, exc)
        finally:
            self.close()


class ServerEndpoint(can.BusABC):
    """The bus a server without a bus of its own serves: what is sent on it goes to the
    clients, what they send is received from it. One process, one node: no bus between
    them, so no copy of each frame and no thread to carry it."""

    def __init__(self, server: SocketcandServer) -> None:
        self._server = server
        self._inbound: queue.Queue[can.Message] = queue.Queue()
        #: Called with each frame a client sends, in that client's reader thread, before
        #: it is queued for :meth:`recv`; a frame it returns True for is taken there (for
        #: a node that must hear some frames at once, whatever its other threads do).
        self.tap: Callable[[can.Message], bool] | None = None
        super().__init__(channel=server.channel or "socketcand")
        self.channel_info = f"socketcand server endpoint ({server.channel})"

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._server._fan_out(msg, exclude=None)

    def heard_through(self) -> float:
        """A monotonic time, s, before which every frame the clients that sent tapped
        frames sent has been received (tapped or queued): what a node's receive buffer
        being empty tells it of the frames it must hear at once."""
        return self._server.heard_through()

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        try:
            return self._inbound.get(timeout=timeout), False
        except queue.Empty:
            return None, False


class SocketcandServer:
    """Serves ``bus`` (a python-can bus, say ``can.Bus(interface="virtual", channel=...,
    ignore_config=True)``) to socketcand clients on 127.0.0.1, or, without one, its own
    :class:`ServerEndpoint` (:attr:`bus`), for a node in this process to be the bus.

    Args:
        bus: the bus to bridge (None: the server's endpoint). The server reads it from
            its own thread: nothing else should ``recv`` from this bus object.
        channel: the channel name clients must ``open`` (None: any name).
        port: TCP port; 0 picks a free one (see :attr:`port` after :meth:`start`).
        handshake_grace_s: how long after a client's ``rawmode`` reply its first frame
            waits, s, so the reply arrives alone.
        queue_frames: frames kept for a client that is behind before they are dropped.
        max_clients: connections served at once; more are closed at once.
        owns_bus: shut the bus down in :meth:`stop`.
        poll_s: how often idle threads look whether to stop, s.
    """

    def __init__(
        self,
        bus: can.BusABC | None = None,
        *,
        channel: str | None = "can0",
        port: int = 0,
        handshake_grace_s: float = 0.05,
        queue_frames: int = 10_000,
        max_clients: int = 8,
        owns_bus: bool = False,
        poll_s: float = 0.05,
    ) -> None:
        if handshake_grace_s < 0 or poll_s <= 0 or queue_frames < 1 or max_clients < 1:
            raise ValueError(
                "need handshake_grace_s >= 0, poll_s > 0, queue_frames >= 1, max_clients >= 1"
            )
        self.channel = channel
        self._endpoint: ServerEndpoint | None = None
        self.bus: can.BusABC
        if bus is None:
            self._endpoint = ServerEndpoint(self)
            self.bus = self._endpoint
        else:
            self.bus = bus
        self.handshake_grace_s = handshake_grace_s
        self.queue_frames = queue_frames
        self.max_clients = max_clients
        self.owns_bus = owns_bus
        self.poll_s = poll_s
        self.stats = ServerStats()
        self._requested_port = port
        self._listener: socket.socket | None = None
        self._clients: set[_Client] = set()
        self._lock = threading.Lock()
        self._bus_lock = threading.Lock()
        self._stopping = threading.Event()
        self._threads: list[threading.Thread] = []
        self._started = False
        self._numbers = 0

    # ----------------------------------------------------------------- lifecycle

    @property
    def port(self) -> int:
        """The TCP port listened on (after :meth:`bind` or :meth:`start`)."""
        if self._listener is None:
            raise HardwareError("the socketcand server is not started")
        return int(self._listener.getsockname()[1])

    @property
    def clients(self) -> int:
        """Connections open now."""
        with self._lock:
            return len(self._clients)

    def bind(self) -> Self:
        """Take the port now (a port in use fails here) without accepting anyone yet:
        a client that connects before :meth:`start` is refused, not left unanswered."""
        if self._listener is not None:
            return self
        listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            listener.bind((HOST, self._requested_port))
        except OSError as exc:
            listener.close()
            raise HardwareError(
                f"socketcand server cannot listen on {HOST}:{self._requested_port}: {exc}"
            ) from exc
        self._listener = listener
        return self

    def start(self) -> Self:
        """Listen (before returning) and start serving; a server starts once."""
        if self._started:
            raise HardwareError("a socketcand server starts only once")
        self._started = True
        self.bind()
        listener = self._listener
        assert listener is not None
        try:
            listener.listen(self.max_clients)
        except OSError as exc:
            listener.close()
            self._listener = None
            raise HardwareError(
                f"socketcand server cannot listen on {HOST}:{self._requested_port}: {exc}"
            ) from exc
        self._threads = [threading.Thread(target=self._accept, name="socketcand-accept")]
        if self._endpoint is None:
            self._threads.append(threading.Thread(target=self._pump, name="socketcand-bus"))
        for t in self._threads:
            t.start()
        log.info("socketcand server on %s:%d", HOST, self.port)
        return self

    def stop(self, timeout_s: float = 2.0) -> None:
        """Close every connection, end every thread and stop listening (idempotent).
        Shuts the bus down too if the server owns it."""
        if self._stopping.is_set():
            return
        self._stopping.set()
        for t in self._threads:
            t.join(timeout_s)
        with self._lock:
            clients = list(self._clients)
        for c in clients:
            c.close()
        for c in clients:
            c.reader.join(timeout_s)
        if self._listener is not None:
            self._listener.close()
        if self.owns_bus:
            self.bus.shutdown()
        left = [t.name for t in self._threads if t.is_alive()]
        left += [c.reader.name for c in clients if c.reader.is_alive()]
        if left:
            log.error("socketcand server: threads still running after stop: %s", left)

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    def heard_through(self) -> float:
        """A monotonic time, s, before which every byte every client that sent a
        tapped frame sent has been read and carried out (now, with none)."""
        with self._lock:
            clients = [c for c in self._clients if c.tapped and not c.closed.is_set()]
        now = time.monotonic()
        return min((c.heard_through() for c in clients), default=now)

    # ------------------------------------------------------------------- threads

    def _count(self, name: str, n: int = 1) -> int:
        with self._lock:
            value = getattr(self.stats, name) + n
            setattr(self.stats, name, value)
            return value

    def _forget(self, client: _Client) -> None:
        with self._lock:
            self._clients.discard(client)

    def _accept(self) -> None:
        listener = self._listener
        assert listener is not None
        while not self._stopping.is_set():
            try:
                ready, _, _ = select.select([listener], [], [], self.poll_s)
                if not ready:
                    continue
                sock, _ = listener.accept()
            except OSError as exc:
                log.warning("socketcand server: accept failed: %s", exc)
                self._stopping.wait(self.poll_s)
                continue
            with self._lock:
                full = len(self._clients) >= self.max_clients
                if not full and not self._stopping.is_set():
                    self._numbers += 1
                    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                    client = _Client(self, sock, self._numbers)
                    self._clients.add(client)
                    client.start()
                    continue
            log.warning("socketcand server: refusing a connection (%d clients)", self.max_clients)
            sock.close()

    def _pump(self) -> None:
        while not self._stopping.is_set():
            try:
                msg = self.bus.recv(timeout=self.poll_s)
            except can.CanError as exc:
                log.error("socketcand server: the bus failed, no more frames to clients: %s", exc)
                return
            if msg is not None:
                self._fan_out(msg, exclude=None)

    def _fan_out(self, msg: can.Message, exclude: _Client | None) -> None:
        if msg.is_error_frame or msg.is_remote_frame or msg.is_fd or len(msg.data) > 8:
            log.debug("socketcand server: not forwarding %s", msg)
            return
        text = format_frame(msg)
        with self._lock:
            clients = [c for c in self._clients if c is not exclude and c.state == "raw"]
        for c in clients:
            c.offer(text)

    def _transmit(self, msg: can.Message, origin: _Client) -> None:
        if self._endpoint is not None:
            tap = self._endpoint.tap
            if tap is not None and tap(msg):
                origin.tapped = True
            else:
                self._endpoint._inbound.put(msg)
            self._count("to_bus")
            self._fan_out(msg, exclude=origin)
            return
        try:
            with self._bus_lock:
                self.bus.send(msg)
        except can.CanError as exc:
            log.warning("socketcand server: the bus refused %s: %s", msg, exc)
            self._count("bus_errors")
            return
        self._count("to_bus")
        self._fan_out(msg, exclude=origin)


# ----------------------------------------------------------------------- measurement


@dataclass(frozen=True)
class RoundTrip:
    """Round-trip times of ``n`` frames, ms: median, 99th percentile, largest."""

    n: int
    median_ms: float
    p99_ms: float
    max_ms: float


def _echo(bus: can.BusABC, request_id: int, reply_id: int, stop: threading.Event) -> None:
    while not stop.is_set():
        msg = bus.recv(timeout=0.05)
        if msg is not None and msg.arbitration_id == request_id:
            bus.send(can.Message(arbitration_id=reply_id, data=msg.data, is_extended_id=False))


def measure_round_trip(
    n: int = 1000,
    *,
    timeout_s: float = 1.0,
    warmup: int = 10,
    request_id: int = 0x7E0,
    reply_id: int = 0x7E8,
) -> RoundTrip:
    """Round-trip times of ``n`` frames through a socketcand server, ms.

    A python-can ``socketcand`` client sends a frame; the server puts it on a ``virtual``
    bus, where an echo peer answers with ``reply_id``; the server forwards the answer
    back. Each time is from the send to the answer's arrival at the client. Client, server
    and peer share this process (and its GIL), so the figures are an upper bound of the
    server's share. ``warmup`` frames go first, untimed. Raises HardwareError if an
    answer takes longer than ``timeout_s``.
    """
    if n < 1:
        raise ValueError(f"n must be at least 1, got {n}")
    channel = f"micropush-rtt-{uuid.uuid4().hex}"
    server_bus = can.Bus(interface="virtual", channel=channel, ignore_config=True)
    peer_bus = can.Bus(interface="virtual", channel=channel, ignore_config=True)
    stop = threading.Event()
    echo = threading.Thread(
        target=_echo, args=(peer_bus, request_id, reply_id, stop), name="socketcand-echo"
    )
    times_ms: list[float] = []
    try:
        echo.start()
        with SocketcandServer(server_bus, handshake_grace_s=0.0) as server:
            client = can.Bus(
                interface="socketcand",
                host=HOST,
                port=server.port,
                channel="can0",
                tcp_tune=sys.platform.startswith("linux"),
                ignore_config=True,
            )
            try:
                for i in range(warmup + n):
                    payload = i.to_bytes(8, "little")
                    t0 = time.perf_counter()
                    client.send(
                        can.Message(arbitration_id=request_id, data=payload, is_extended_id=False)
                    )
                    deadline = t0 + timeout_s
                    while True:
                        left = deadline - time.perf_counter()
                        answer = client.recv(timeout=max(left, 0.0)) if left > 0 else None
                        if answer is None:
                            raise HardwareError(f"no answer to frame {i} within {timeout_s} s")
                        if answer.arbitration_id == reply_id and bytes(answer.data) == payload:
                            break
                    if i >= warmup:
                        times_ms.append((time.perf_counter() - t0) * 1e3)
            finally:
                client.shutdown()
    finally:
        stop.set()
        echo.join()
        peer_bus.shutdown()
        server_bus.shutdown()
    ordered = sorted(times_ms)
    p99 = ordered[max(0, math.ceil(0.99 * len(ordered)) - 1)]
    return RoundTrip(n=n, median_ms=statistics.median(ordered), p99_ms=p99, max_ms=ordered[-1])
