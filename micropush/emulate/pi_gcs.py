"""An emulator of a PI E-727 piezo controller speaking GCS 2.0 over TCP, for tests and demos.

Written from the protocol as PI documents it (see :mod:`micropush.hardware.pi.gcs` for
the framing); it shares no code with the client, so each checks the other. It serves
127.0.0.1 only, one TCP client at a time as a real controller does (a second connection
is served too, sharing the one controller). Run it in-process (:class:`GcsEmulator`, a
context manager) or as a process::

    python -m micropush.emulate.pi_gcs --port 50000 [--travel-um LO HI] [--tau-ms T]

which prints ``pi-gcs emulator listening on 127.0.0.1:PORT`` (port 0 picks a free one)
and serves until SIGTERM or SIGINT.

What it emulates, in the controller's units (µm, µm/s, s):

- two axes ``1`` and ``2``, servo off at power-up; ``*IDN?`` says it is an emulator,
  ``CSV?`` answers ``2.0``;
- closed loop (servo on): a trajectory generator moves the setpoint towards the target at
  the velocity limit ``VEL`` (default 10000 µm/s = 10 mm/s), and the actual position
  follows the setpoint as a first-order lag of time constant tau (default 1 ms). The
  state advances in fixed servo cycles of 0.1 ms (10 kHz), paced by the monotonic clock,
  whenever a command arrives and from a background thread, so motion goes on between
  commands. No noise, no overshoot, no hysteresis: small and honest. Open loop (servo
  off), the axis stays where it is;
- travel limits ``TMN?``/``TMX?`` (default -5000 .. 5000 µm): ``MOV``/``MVR`` outside
  them is error 7 and nothing moves; moving with the servo off is error 5; unknown
  commands 2, bad syntax 1, a bad axis 15, a value out of range 17;
- ``ONT?``: on target once within 0.01 µm of the target for 1 ms; #5 flags the axes in
  closed loop that are not on target; #7 always answers 0xB1 (ready);
- ``STP``, #24 and ``HLT [axes]`` stop at once where the axes are (target := position)
  and set error 10;
- a data recorder of 4 tables (``TNR?``): ``DRC <table> <source> <option>`` with options
  0 (nothing), 1 (commanded position = the servo setpoint, µm), 2 (actual position, µm),
  3 (position error, µm), 81 (analog input channel ``1`` or ``2``, V; 0 V unless a test
  applies a voltage with :meth:`GcsEmulator.apply_input_voltage`). ``RTR <divider>``
  records every divider-th servo cycle (10 kHz / divider). Unlike a real E-727, which
  records on a trigger until its tables are full, the emulator records continuously
  from the moment DRC or RTR was last sent, into a ring of 2**20 points per table:
  ``DRL?`` counts every point since then, ``DRR? <start> <count> [tables]`` (points
  numbered from 1) answers a GCS array, positions with 6 decimals (pm); asking for a
  point already overwritten, or not yet recorded, is error 17, a table outside 1..4
  error 56.

It knows only what a controller knows: its own axes, sensors and inputs. Faults for
tests: :meth:`GcsEmulator.inject` (``silence``, ``error``, ``garbage``, ``disconnect``).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import re
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import FrameType, TracebackType
from typing import Literal, Self

import numpy as np

from micropush.errors import HardwareError

__all__ = [
    "AXES",
    "DEFAULT_TAU_S",
    "DEFAULT_TRAVEL_UM",
    "DEFAULT_VELOCITY_UM_PER_S",
    "IDN",
    "INPUT_CHANNELS",
    "RECORD_CAPACITY",
    "RECORD_TABLES",
    "SERVO_CYCLE_S",
    "SETTLE_TIME_S",
    "SETTLE_WINDOW_UM",
    "SYNTAX_VERSION",
    "FaultKind",
    "GcsEmulator",
    "main",
]

#: The identification string (``*IDN?``).
IDN = "(c)2026 micropush, E-727 emulator, 0, 1.0"
#: The command syntax it speaks (``CSV?``).
SYNTAX_VERSION = "2.0"
#: Axis identifiers, in ``SAI?`` order.
AXES: tuple[str, ...] = ("1", "2")
#: Analog input channels (record option 81).
INPUT_CHANNELS: tuple[str, ...] = ("1", "2")
#: One servo cycle, s.
SERVO_CYCLE_S = 1e-4
#: Default travel range, µm.
DEFAULT_TRAVEL_UM: tuple[float, float] = (-5000.0, 5000.0)
#: Default time constant of the closed loop, s.
DEFAULT_TAU_S = 1e-3
#: Default velocity limit, µm/s (10 mm/s).
DEFAULT_VELOCITY_UM_PER_S = 10_000.0
#: On target within this distance of the target, µm ...
SETTLE_WINDOW_UM = 0.01
#: ... for this long, s.
SETTLE_TIME_S = 1e-3
#: Data recorder tables.
RECORD_TABLES = 4
#: Points each table's ring holds.
RECORD_CAPACITY = 2**20

FaultKind = Literal["silence", "error", "garbage", "disconnect"]

_SETTLE_CYCLES = round(SETTLE_TIME_S / SERVO_CYCLE_S)
_SNAP_UM = 1e-9
_MAX_LINE = 64 * 1024
_MAX_CONNECTIONS = 4
_POLL_S = 0.05
_GARBAGE = b"\x15\xfe\xff=?\x80\x00garbage\n"
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_INTEGER = re.compile(r"[+-]?\d+")
_SPLIT = re.compile(rb"([\x05\x07\x18\n])")
_OPTION_NAMES = {
    0: "Nothing is recorded",
    1: "Commanded Position of axis",
    2: "Actual Position of axis",
    3: "Position Error of axis",
    81: "Analog Input of channel",
}
_AXIS_OPTIONS = frozenset({1, 2, 3})


class _Refused(Exception):
    """A command the controller refuses: it sets ``code`` and answers nothing."""

    def __init__(self, code: int) -> None:
        super().__init__(code)
        self.code = code


@dataclass
class _Axis:
    low_um: float
    high_um: float
    velocity_um_per_s: float
    servo: bool = False
    target_um: float = 0.0
    setpoint_um: float = 0.0
    actual_um: float = 0.0
    settled: int = 0  # consecutive cycles within the settle window

    def at_rest(self) -> bool:
        return not self.servo or (
            self.setpoint_um == self.target_um and self.actual_um == self.target_um
        )

    def on_target(self) -> bool:
        return self.servo and self.settled >= _SETTLE_CYCLES

    def stop_here(self) -> None:
        self.target_um = self.setpoint_um = self.actual_um
        self.settled = 0


def _number(text: str) -> float:
    if not _NUMBER.fullmatch(text):
        raise _Refused(1)
    value = float(text)
    if not math.isfinite(value):
        raise _Refused(1)
    return value


def _integer(text: str) -> int:
    if not _INTEGER.fullmatch(text):
        raise _Refused(1)
    return int(text)


class _Controller:
    """The controller proper: state, servo cycles, command interpreter. No I/O, no lock."""

    def __init__(
        self, travel_um: tuple[float, float], tau_s: float, velocity_um_per_s: float
    ) -> None:
        low, high = travel_um
        self.axes = {a: _Axis(low, high, velocity_um_per_s) for a in AXES}
        self.beta = 1.0 - math.exp(-SERVO_CYCLE_S / tau_s)
        self.cycle = 0
        self.error = 0
        self.inputs_V = dict.fromkeys(INPUT_CHANNELS, 0.0)
        self.tables: list[tuple[str, int]] = [("1", 2), ("2", 2), ("1", 1), ("2", 1)]
        self.divider = 1
        self.ring = np.zeros((RECORD_TABLES, RECORD_CAPACITY))
        self.recorded = 0
        self.record_start = 1
        self.handlers: dict[str, Callable[[list[str]], list[str] | None]] = {
            "*IDN?": self._idn,
            "CSV?": lambda args: self._constant(args, SYNTAX_VERSION),
            "ERR?": self._err,
            "SAI?": self._sai,
            "SVO": self._svo,
            "SVO?": lambda args: self._axis_answer(args, lambda a: int(a.servo)),
            "MOV": lambda args: self._move(args, relative=False),
            "MVR": lambda args: self._move(args, relative=True),
            "MOV?": lambda args: self._axis_answer(args, lambda a: a.target_um),
            "POS?": lambda args: self._axis_answer(args, lambda a: a.actual_um),
            "ONT?": lambda args: self._axis_answer(args, lambda a: int(a.on_target())),
            "VEL": self._vel,
            "VEL?": lambda args: self._axis_answer(args, lambda a: a.velocity_um_per_s),
            "TMN?": lambda args: self._axis_answer(args, lambda a: a.low_um),
            "TMX?": lambda args: self._axis_answer(args, lambda a: a.high_um),
            "STP": self._stp,
            "HLT": self._hlt,
            "DRC": self._drc,
            "DRC?": self._drc_query,
            "RTR": self._rtr,
            "RTR?": self._rtr_query,
            "TNR?": self._tnr,
            "DRL?": self._drl,
            "DRR?": self._drr,
        }

    # -- time

    def advance(self, cycles: int) -> None:
        """Run ``cycles`` servo cycles."""
        while cycles > 0:
            if all(a.at_rest() for a in self.axes.values()):
                self._rest(cycles)
                return
            self._step()
            cycles -= 1

    def _step(self) -> None:
        self.cycle += 1
        for axis in self.axes.values():
            if not axis.servo:
                continue
            gap = axis.target_um - axis.setpoint_um
            step = axis.velocity_um_per_s * SERVO_CYCLE_S
            axis.setpoint_um = (
                axis.target_um if abs(gap) <= step else axis.setpoint_um + math.copysign(step, gap)
            )
            axis.actual_um += (axis.setpoint_um - axis.actual_um) * self.beta
            error = abs(axis.actual_um - axis.target_um)
            if axis.setpoint_um == axis.target_um and error <= _SNAP_UM:
                axis.actual_um = axis.target_um
            axis.settled = axis.settled + 1 if error < SETTLE_WINDOW_UM else 0
        if self.cycle >= self.record_start and (self.cycle - self.record_start) % self.divider == 0:
            self._store(self._sample(), 1)

    def _rest(self, cycles: int) -> None:
        before = self._points_by(self.cycle)
        self.cycle += cycles
        for axis in self.axes.values():
            if axis.servo:
                axis.settled += cycles
        self._store(self._sample(), self._points_by(self.cycle) - before)

    def _points_by(self, cycle: int) -> int:
        if cycle < self.record_start:
            return 0
        return (cycle - self.record_start) // self.divider + 1

    def _sample(self) -> list[float]:
        values = []
        for source, option in self.tables:
            if option == 81:
                values.append(self.inputs_V[source])
            elif option == 1:
                values.append(self.axes[source].setpoint_um)
            elif option == 2:
                values.append(self.axes[source].actual_um)
            elif option == 3:
                axis = self.axes[source]
                values.append(axis.setpoint_um - axis.actual_um)
            else:
                values.append(0.0)
        return values

    def _store(self, values: list[float], points: int) -> None:
        if points <= 0:
            return
        start = self.recorded % RECORD_CAPACITY
        column = np.asarray(values)[:, None]
        if points == 1:
            self.ring[:, start] = values
        elif points >= RECORD_CAPACITY:
            self.ring[:, :] = column
        elif start + points <= RECORD_CAPACITY:
            self.ring[:, start : start + points] = column
        else:
            self.ring[:, start:] = column
            self.ring[:, : start + points - RECORD_CAPACITY] = column
        self.recorded += points

    def restart_recording(self) -> None:
        self.recorded = 0
        self.record_start = self.cycle + 1

    # -- commands

    def execute(self, line: str) -> bytes | None:
        """Carry out one command line; the answer's bytes, or None (no answer)."""
        tokens = line.split()
        if not tokens:
            return None
        handler = self.handlers.get(tokens[0])
        if handler is None:
            self.error = 2
            return None
        try:
            lines = handler(tokens[1:])
        except _Refused as refused:
            self.error = refused.code
            return None
        if lines is None:
            return None
        return (" \n".join(lines) + "\n").encode("ascii")

    def byte_command(self, code: int) -> bytes | None:
        """#5, #7, #24."""
        if code == 5:
            mask = sum(
                1 << i for i, a in enumerate(self.axes.values()) if a.servo and not a.on_target()
            )
            return f"{mask:X}\n".encode("ascii")
        if code == 7:
            return b"\xb1"
        self._stp([])
        return None

    def _axes_of(self, args: list[str]) -> list[str]:
        if not args or args == ["ALL"]:
            return list(self.axes)
        for a in args:
            if a not in self.axes:
                raise _Refused(15)
        return args

    def _pairs(self, args: list[str]) -> list[tuple[_Axis, float]]:
        if not args or len(args) % 2:
            raise _Refused(1)
        pairs = []
        for name, value in zip(args[::2], args[1::2], strict=True):
            if name not in self.axes:
                raise _Refused(15)
            pairs.append((self.axes[name], _number(value)))
        return pairs

    def _axis_answer(self, args: list[str], get: Callable[[_Axis], float]) -> list[str]:
        out = []
        for name in self._axes_of(args):
            value = get(self.axes[name])
            out.append(f"{name}={value}" if isinstance(value, int) else f"{name}={value:.7f}")
        return out

    def _idn(self, args: list[str]) -> list[str]:
        return self._constant(args, IDN)

    def _constant(self, args: list[str], answer: str) -> list[str]:
        if args:
            raise _Refused(1)
        return [answer]

    def _err(self, args: list[str]) -> list[str]:
        code, self.error = self.error, 0
        return [str(code)]

    def _sai(self, args: list[str]) -> list[str]:
        if args not in ([], ["ALL"]):
            raise _Refused(1)
        return list(self.axes)

    def _svo(self, args: list[str]) -> None:
        pairs = self._pairs(args)
        if any(v not in (0.0, 1.0) for _, v in pairs):
            raise _Refused(17)
        for axis, on in pairs:
            if axis.servo != bool(on):
                axis.servo = bool(on)
                axis.stop_here()

    def _move(self, args: list[str], *, relative: bool) -> None:
        pairs = self._pairs(args)
        new = []
        for axis, value in pairs:
            if not axis.servo:
                raise _Refused(5)
            target = axis.target_um + value if relative else value
            if not axis.low_um <= target <= axis.high_um:
                raise _Refused(7)
            new.append((axis, target))
        for axis, target in new:
            axis.target_um = target
            if abs(axis.actual_um - target) >= SETTLE_WINDOW_UM:
                axis.settled = 0  # off target from this cycle on, not from the next

    def _vel(self, args: list[str]) -> None:
        pairs = self._pairs(args)
        if any(v <= 0.0 for _, v in pairs):
            raise _Refused(17)
        for axis, velocity in pairs:
            axis.velocity_um_per_s = velocity

    def _stp(self, args: list[str]) -> None:
        if args:
            raise _Refused(1)
        for axis in self.axes.values():
            axis.stop_here()
        self.error = 10

    def _hlt(self, args: list[str]) -> None:
        for name in self._axes_of(args):
            self.axes[name].stop_here()
        self.error = 10

    def _table(self, text: str) -> int:
        table = _integer(text)
        if not 1 <= table <= RECORD_TABLES:
            raise _Refused(56)
        return table

    def _drc(self, args: list[str]) -> None:
        if len(args) != 3:
            raise _Refused(1)
        table, source, option = self._table(args[0]), args[1], _integer(args[2])
        if option not in _OPTION_NAMES:
            raise _Refused(17)
        if option in _AXIS_OPTIONS and source not in self.axes:
            raise _Refused(15)
        if option == 81 and source not in self.inputs_V:
            raise _Refused(15)
        self.tables[table - 1] = (source, option)
        self.restart_recording()

    def _tables_of(self, args: list[str]) -> list[int]:
        return [self._table(t) for t in args] if args else list(range(1, RECORD_TABLES + 1))

    def _drc_query(self, args: list[str]) -> list[str]:
        return [
            f"{t}={self.tables[t - 1][0]} {self.tables[t - 1][1]}" for t in self._tables_of(args)
        ]

    def _rtr(self, args: list[str]) -> None:
        if len(args) != 1:
            raise _Refused(1)
        divider = _integer(args[0])
        if divider < 1:
            raise _Refused(17)
        self.divider = divider
        self.restart_recording()

    def _rtr_query(self, args: list[str]) -> list[str]:
        if args:
            raise _Refused(1)
        return [str(self.divider)]

    def _tnr(self, args: list[str]) -> list[str]:
        if args:
            raise _Refused(1)
        return [str(RECORD_TABLES)]

    def _drl(self, args: list[str]) -> list[str]:
        return [f"{t}={self.recorded}" for t in self._tables_of(args)]

    def _drr(self, args: list[str]) -> list[str]:
        if len(args) < 2:
            raise _Refused(1)
        start, count = _integer(args[0]), _integer(args[1])
        tables = self._tables_of(args[2:])
        oldest = max(1, self.recorded - RECORD_CAPACITY + 1)
        if count < 1 or start < oldest or start > self.recorded:
            raise _Refused(17)
        n = min(count, self.recorded - start + 1)
        index = (np.arange(start - 1, start - 1 + n) % RECORD_CAPACITY)[None, :]
        rows = self.ring[np.asarray(tables)[:, None] - 1, index].T.tolist()
        header = [
            "# VERSION = 1",
            "# TYPE = 1",
            "# SEPARATOR = 32",
            f"# DIM = {len(tables)}",
            f"# SAMPLE_TIME = {self.divider * SERVO_CYCLE_S:.6f}",
            f"# NDATA = {n}",
        ]
        for i, t in enumerate(tables):
            source, option = self.tables[t - 1]
            header.append(f"# NAME{i} = {_OPTION_NAMES[option]} {source}")
        header.append("# END_HEADER")
        return header + [" ".join(f"{v:.6f}" for v in row) for row in rows]


class GcsEmulator:
    """A GCS 2.0 E-727 emulator serving TCP on 127.0.0.1 (see the module docstring).

    Args:
        port: the TCP port; 0 picks a free one (:attr:`port` tells which once started).
        travel_um: the travel range (lowest, highest) of both axes, µm.
        tau_s: the closed loop's time constant, s.
        velocity_um_per_s: the initial velocity limit of both axes, µm/s.
    """

    def __init__(
        self,
        port: int = 0,
        *,
        travel_um: tuple[float, float] = DEFAULT_TRAVEL_UM,
        tau_s: float = DEFAULT_TAU_S,
        velocity_um_per_s: float = DEFAULT_VELOCITY_UM_PER_S,
    ) -> None:
        low, high = travel_um
        if not (math.isfinite(low) and math.isfinite(high) and low < high):
            raise ValueError(f"travel_um must be finite with low < high, got {travel_um}")
        if not (tau_s > 0.0 and velocity_um_per_s > 0.0):
            raise ValueError("tau_s and velocity_um_per_s must be > 0")
        self._port = port
        self._controller = _Controller((float(low), float(high)), tau_s, velocity_um_per_s)
        self._lock = threading.Lock()
        self._stopping = threading.Event()
        self._listener: socket.socket | None = None
        self._threads: list[threading.Thread] = []  # the acceptor and the servo loop
        self._clients: list[threading.Thread] = []
        self._connections: set[socket.socket] = set()
        self._t0 = 0.0
        self._silent = False
        self._next_error: int | None = None
        self._garble = False

    @property
    def port(self) -> int:
        """The TCP port it listens on (the requested one before :meth:`start`)."""
        return self._port

    @property
    def connection_count(self) -> int:
        """How many clients are connected."""
        with self._lock:
            return len(self._connections)

    def start(self) -> None:
        """Listen and start serving (in background threads).

        Raises:
            HardwareError: the port could not be bound.
        """
        if self._listener is not None:
            return
        try:
            listener = socket.create_server(("127.0.0.1", self._port))
        except OSError as exc:
            raise HardwareError(
                f"pi-gcs emulator: cannot listen on 127.0.0.1:{self._port}: {exc.strerror or exc}"
            ) from None
        listener.settimeout(_POLL_S)
        self._listener = listener
        self._port = listener.getsockname()[1]
        self._stopping.clear()
        # the servo cycles go on from where they were (a restart does not rewind them)
        self._t0 = time.monotonic() - self._controller.cycle * SERVO_CYCLE_S
        self._threads = [
            self._spawn(self._accept_loop, "pi-gcs-accept"),
            self._spawn(self._servo_loop, "pi-gcs-servo"),
        ]

    def stop(self) -> None:
        """Stop serving, close every connection and join every thread; idempotent."""
        if self._listener is None:
            return
        self._stopping.set()
        for thread in self._threads:
            thread.join(5.0)
        self._threads.clear()
        self._listener.close()
        self._listener = None
        self._drop_connections()
        with self._lock:
            clients, self._clients = self._clients, []
        for thread in clients:
            thread.join(5.0)

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    # -- test hooks

    def inject(self, kind: FaultKind, code: int | None = None) -> None:
        """Inject a fault:

        - ``silence``: stop answering (and carrying out commands) while keeping the
          connection open; motion under way goes on. Lasts until :meth:`clear_faults`.
        - ``error``: the next command line other than ``ERR?`` is not carried out and
          sets error ``code`` instead (a query then answers nothing).
        - ``garbage``: the next answer is replaced by one line of malformed bytes.
        - ``disconnect``: close every client connection now (it may reconnect).
        """
        with self._lock:
            if kind == "silence":
                self._silent = True
            elif kind == "error":
                if code is None:
                    raise ValueError('inject("error") needs the code to set')
                self._next_error = int(code)
            elif kind == "garbage":
                self._garble = True
            elif kind == "disconnect":
                pass
            else:
                raise ValueError(f"unknown fault {kind!r}")
        if kind == "disconnect":
            self._drop_connections()

    def clear_faults(self) -> None:
        """End a silence and forget pending injected errors and garbage."""
        with self._lock:
            self._silent = False
            self._next_error = None
            self._garble = False

    def apply_input_voltage(self, channel: str, value_V: float) -> None:
        """Put ``value_V`` (V) on analog input ``channel`` (what record option 81 reads)."""
        with self._lock:
            if channel not in self._controller.inputs_V:
                raise ValueError(f"no analog input {channel!r}; inputs: {INPUT_CHANNELS}")
            self._controller.inputs_V[channel] = float(value_V)

    # -- serving

    def _spawn(self, target: Callable[..., None], name: str, *args: object) -> threading.Thread:
        thread = threading.Thread(target=target, args=args, name=name, daemon=True)
        thread.start()
        return thread

    def _advance(self) -> None:
        # under the lock: run the servo cycles the monotonic clock says have passed
        due = int((time.monotonic() - self._t0) / SERVO_CYCLE_S)
        self._controller.advance(due - self._controller.cycle)

    def _servo_loop(self) -> None:
        # commands catch up on their own; this bounds the catching up to 5 ms of cycles
        while not self._stopping.wait(0.005):
            with self._lock:
                self._advance()

    def _accept_loop(self) -> None:
        listener = self._listener
        assert listener is not None
        while not self._stopping.is_set():
            try:
                conn, _ = listener.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            with self._lock:
                full = len(self._connections) >= _MAX_CONNECTIONS
                if not full:
                    self._connections.add(conn)
                    self._clients = [t for t in self._clients if t.is_alive()]
                    self._clients.append(self._spawn(self._serve, "pi-gcs-client", conn))
            if full:
                conn.close()

    def _drop_connections(self) -> None:
        with self._lock:
            connections = list(self._connections)
        for conn in connections:
            with contextlib.suppress(OSError):
                conn.shutdown(socket.SHUT_RDWR)

    def _serve(self, conn: socket.socket) -> None:
        conn.settimeout(_POLL_S)
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        pending = bytearray()
        overflow = False
        try:
            while not self._stopping.is_set():
                try:
                    data = conn.recv(65536)
                except TimeoutError:
                    continue
                if not data:
                    return
                for piece in _SPLIT.split(data):
                    if not piece:
                        continue
                    if piece == b"\n":
                        if overflow:
                            overflow = False
                            with self._lock:
                                self._controller.error = 1
                        else:
                            self._answer(conn, self._line(bytes(pending)))
                        pending.clear()
                    elif len(piece) == 1 and piece[0] in (5, 7, 24):
                        self._answer(conn, self._byte(piece[0]))
                    else:
                        pending += piece
                        if len(pending) > _MAX_LINE:
                            pending.clear()
                            overflow = True
        except OSError:
            return
        finally:
            with self._lock:
                self._connections.discard(conn)
            conn.close()

    def _line(self, raw: bytes) -> bytes | None:
        with self._lock:
            if self._silent:
                return None
            self._advance()
            try:
                line = raw.decode("ascii").strip()
            except UnicodeDecodeError:
                self._controller.error = 1
                return None
            if self._next_error is not None and line and line.split()[0] != "ERR?":
                self._controller.error, self._next_error = self._next_error, None
                return None
            return self._garbled(self._controller.execute(line))

    def _byte(self, code: int) -> bytes | None:
        with self._lock:
            if self._silent:
                return None
            self._advance()
            return self._garbled(self._controller.byte_command(code))

    def _garbled(self, answer: bytes | None) -> bytes | None:
        if answer is not None and self._garble:
            self._garble = False
            return _GARBAGE
        return answer

    @staticmethod
    def _answer(conn: socket.socket, answer: bytes | None) -> None:
        if answer is not None:
            conn.settimeout(None)
            try:
                conn.sendall(answer)
            finally:
                conn.settimeout(_POLL_S)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the emulator as a process until SIGTERM or SIGINT; returns the exit status."""
    parser = argparse.ArgumentParser(
        prog="python -m micropush.emulate.pi_gcs",
        description="A PI E-727 GCS 2.0 controller emulator on 127.0.0.1.",
    )
    parser.add_argument("--port", type=int, default=50000, help="TCP port (0: a free one)")
    parser.add_argument(
        "--travel-um",
        type=float,
        nargs=2,
        metavar=("LO", "HI"),
        default=DEFAULT_TRAVEL_UM,
        help="travel range of both axes, µm (default -5000 5000)",
    )
    parser.add_argument(
        "--tau-ms", type=float, default=DEFAULT_TAU_S * 1e3, help="closed-loop time constant, ms"
    )
    args = parser.parse_args(argv)
    low, high = args.travel_um
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        parser.error(f"--travel-um: need LO < HI, got {low:g} {high:g}")
    if not (args.tau_ms > 0.0 and math.isfinite(args.tau_ms)):
        parser.error(f"--tau-ms: need a time > 0, got {args.tau_ms:g}")
    if not 0 <= args.port <= 65535:
        parser.error(f"--port: need 0 .. 65535, got {args.port}")

    done = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        done.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        emulator = GcsEmulator(args.port, travel_um=(low, high), tau_s=args.tau_ms * 1e-3)
        try:
            emulator.start()
        except HardwareError as exc:
            print(exc, file=sys.stderr)
            return 1
        try:
            print(f"pi-gcs emulator listening on 127.0.0.1:{emulator.port}", flush=True)
            while not done.wait(0.2):
                pass
        finally:
            emulator.stop()
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0


if __name__ == "__main__":
    sys.exit(main())
