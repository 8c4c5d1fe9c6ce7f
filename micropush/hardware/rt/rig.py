"""The host's side of a realtime target over CAN: the Rig protocol on the message set.

:class:`RtTargetRig` commands the target and listens. Opening it opens the bus (the
profile's python-can interface; a ``socketcand`` server is tried first with a plain TCP
connect, so a refused connection is one clear error rather than python-can's ten-second
retry loop), sends the experiment's physical settings and ``start_run``, and waits for
the target's heartbeat. From then on:

- a listener thread decodes every frame: telemetry samples (numbered; a lost frame is a
  gap the next read reports), events, vision pose estimates, acknowledgements, the end
  of each move, faults and heartbeats;
- a heartbeat thread sends the host's heartbeat every period and watches the target's:
  silent for the profile's timeout, the link is lost and the next read raises, which
  aborts the run (the target stops on its own when it stops hearing the host);
- ``read(n)`` waits for the next ``n`` samples and returns them with the events and
  frames that fell in them; a move's status completes once the sample it ended on has
  been read, so the runtime never sees a move end before its data.

Guarded moves end on the target, ``guard.latency`` after the event; the host's stops and
timeouts go out as ``Stop`` frames.
"""

from __future__ import annotations

import contextlib
import logging
import math
import socket
import sys
import threading
import time
from collections import deque
from collections.abc import Collection, Mapping
from typing import Any, Literal

import can
import numpy as np

from micropush.errors import HardwareError, SafetyViolation
from micropush.events import Event
from micropush.hardware.block import Frame, SampleBlock
from micropush.hardware.device import RigDevice, StatedForceSensor
from micropush.hardware.moves import MoveEnd
from micropush.hardware.rig import RigBase
from micropush.hardware.rt.heartbeat import HeartbeatProcess, start_beating
from micropush.hardware.rt.messages import (
    CanMessageError,
    Control,
    CounterUnwrapper,
    Decoder,
    EventReport,
    Fault,
    GuardedMove,
    GuardedMoveAck,
    HostHeartbeat,
    ParamAck,
    ParamSet,
    RtMessage,
    Setpoint,
    Status,
    Stop,
    StreamMove,
    Tare,
    TareAck,
    TargetHeartbeat,
    TelemetrySample,
    Velocity,
    VisionPose,
    encode,
)
from micropush.hardware.rt.params import guard_params
from micropush.hardware.status import MoveOutcome, MoveStatus
from micropush.hardware.streams import STREAM_ABORTS, MotionStream, StreamCommand, StreamRequest
from micropush.mechanics.geometry import to_world

__all__ = ["SAFETY_FAULTS", "RtTargetRig", "bus_kwargs", "open_bus"]

# python-can's socketcand client warns of every TCP read that ends inside a frame, and
# logs a traceback when the connection breaks: the rig reports a failing bus itself
logging.getLogger("can.interfaces.socketcand.socketcand").setLevel(logging.CRITICAL)

#: The target's faults that are the safety events of its fast loop (the force limit, a
#: sensor fault): each reaches the runtime as that event, on its sample, as a host guard's
#: would; the kind of sensor fault is the event's detail.
SAFETY_FAULTS: dict[str, str] = {
    "force_limit": "",
    "nan": "non-finite sample",
    "sensor_stall": "stalled or silent sensor",
}
#: How long the host waits for an acknowledgement, s.
ACK_TIMEOUT_S = 1.0
#: The interpreter's thread switch interval while a target is open, s: Python's default
#: 5 ms lets a busy runtime keep the heartbeat thread waiting for several periods.
SWITCH_INTERVAL_S = 0.5e-3
#: Heartbeat timeouts without a frame taken, while the heartbeat thread runs on time,
#: after which a receiver that has not reported silence is taken to have stopped.
RECEIVER_STALL_TIMEOUTS = 4


def bus_kwargs(can_spec: Any) -> dict[str, Any]:
    """The arguments of ``can.Bus`` for a profile's ``can`` section (python-can's own
    configuration files ignored)."""
    kwargs: dict[str, Any] = {
        "interface": can_spec.interface,
        "channel": can_spec.channel,
        "ignore_config": True,
    }
    if can_spec.interface == "socketcand":
        # TCP_NODELAY and TCP_QUICKACK: without them Nagle's algorithm holds each small
        # frame back until the last one is acknowledged, tens of ms on loopback
        kwargs |= {"host": can_spec.host, "port": can_spec.port, "tcp_tune": True}
    elif can_spec.interface != "virtual":
        kwargs["bitrate"] = can_spec.bitrate
    return kwargs


def _failure(e: BaseException) -> str:
    """Why a bus failed, in one line: the OS's words where it gave some (python-can's
    socketcand client raises the OS's error on a send, and puts a traceback into the text
    of its error on a receive)."""
    cause = e if isinstance(e, OSError) else e.__cause__
    if isinstance(cause, OSError) and cause.strerror:
        return cause.strerror
    lines = str(e).split("  Traceback", 1)[0].splitlines()
    return lines[0] if lines else type(e).__name__


def open_bus(can_spec: Any, timeout_s: float) -> can.BusABC:
    """The python-can bus of a profile's ``can`` section; a refused or failing connection
    is a :class:`HardwareError`."""
    if can_spec.interface == "socketcand":
        try:
            with socket.create_connection((can_spec.host, can_spec.port), timeout=timeout_s):
                pass
        except OSError as e:
            reason = e.strerror or type(e).__name__
            raise HardwareError(
                f"socketcand server {can_spec.host}:{can_spec.port}: {reason} "
                "(is the target, or `micropush emulate rt-target`, running?)"
            ) from None
    try:
        return can.Bus(**bus_kwargs(can_spec))
    except (can.CanError, OSError, ValueError, NotImplementedError, TimeoutError) as e:
        raise HardwareError(
            f"CAN interface {can_spec.interface!r} channel {can_spec.channel!r}: {e}"
        ) from None


class _Device(RigDevice):
    """A device of the target: the link connects for every one of them."""


class _Link(_Device):
    """The CAN link to the target: connecting opens the bus and starts a run."""

    def connect(self) -> None:
        self._rig.connect_link()

    def identify(self) -> str:
        beat = self._rig.last_heartbeat
        state = beat.state if beat is not None else "silent"
        text = f"realtime target on {self._rig.profile.link()} (state {state})"
        beater = self._rig.heartbeat_process
        if beater is not None:
            text += f"; host heartbeat process at {beater.priority} priority"
        return text


class _Stage(_Device):
    def move(self, target_xy: tuple[float, float], speed_m_per_s: float) -> MoveStatus:
        return self._rig.start_move(target_xy, speed_m_per_s, (), None)

    def stop(self) -> None:
        self._rig.stop_move("host_request")

    def position(self) -> tuple[float, float]:
        return self._rig.position


class _Camera(_Device):
    @property
    def frame_rate_Hz(self) -> float:
        vision = self._rig.profile.vision
        assert vision is not None
        return float(vision.frame_rate)


class _Guard(_Device):
    site: Literal["device"] = "device"

    @property
    def latency_s(self) -> float:
        return float(self._rig.profile.guard.latency)

    def configure(
        self,
        detectors: Mapping[str, Any],
        *,
        force_limit_N: float,
        fault_stall_s: float,
        baseline: Any,
    ) -> None:
        self._rig.configure(detectors, force_limit_N, fault_stall_s, baseline)

    def tare(self, offset_N: float, noise_N: float) -> None:
        self._rig.tare(offset_N, noise_N)

    def move(
        self,
        target_xy: tuple[float, float],
        speed_m_per_s: float,
        until: Collection[str],
        max_force_N: float | None = None,
    ) -> MoveStatus:
        return self._rig.start_move(target_xy, speed_m_per_s, until, max_force_N)

    def stream(self, request: StreamRequest) -> MotionStream:
        """A streamed move the target's fast loop runs and guards."""
        return self._rig.start_stream(request)

    def watch(self, block: SampleBlock) -> SampleBlock:
        """The target's fast loop found the block's events and used its zero already."""
        return block


class RtTargetRig(RigBase):
    """A realtime target reached over CAN (see the module docstring).

    Args:
        profile: a realtime-target profile.
        experiment: unused on the host (the scene is the target's business).
        seed: unused on the host.
        truth: unused: a target delivers no simulation truth.
    """

    kind = "rt"

    def __init__(self, profile: Any, experiment: Any, seed: int, truth: Any = None) -> None:
        super().__init__(profile)
        self.connect_timeout_s = float(profile.connect_timeout)
        self.last_heartbeat: TargetHeartbeat | None = None
        self.lost_samples = 0
        self._settings: dict[str, float] = profile.given_settings
        self._bus: can.BusABC | None = None
        self._lock = threading.Condition()
        self._halt = threading.Event()
        self._threads: list[threading.Thread] = []
        self._unwrap = CounterUnwrapper()
        self._telemetry: deque[tuple[int, float, float, float, float]] = deque()
        self._frames: deque[tuple[int, VisionPose]] = deque()
        self._events: deque[EventReport] = deque()
        self._acks: dict[tuple[str, Any], Any] = {}
        self._faults: list[Fault] = []
        self._safety: deque[Fault] = deque()
        self._lost: str | None = None
        self._heard = 0.0
        self._sent_last = 0.0
        self._sent_beat = 0.0
        self._watching = False
        self._switch: float | None = None
        self._beater: HeartbeatProcess | None = None
        self._position = (math.nan, math.nan)
        self._zero: list[tuple[int, float]] = [(0, 0.0)]
        self._move_id = 0
        self._move_end: Status | None = None
        self._command_counter = 0
        self._next_id = 0
        self._names: dict[str, str] = {}
        self._last_event: dict[str, Event] = {}
        self._link = _Link(self, "target")
        self.stage = _Stage(self, "stage")
        self.force = StatedForceSensor(
            self,
            "force",
            profile.sensor_facts(),
            f"the target's force chain, as profile {self.name!r} states it",
        )
        self.guard = _Guard(self, "guard")
        self.camera = _Camera(self, "camera") if profile.vision is not None else None
        self.rotation = None
        self._vertices = np.asarray(experiment.workpiece.shape.vertices(), dtype=float)

    # ------------------------------------------------------------------ the Rig protocol

    @property
    def heartbeat_process(self) -> HeartbeatProcess | None:
        """The process beating for the host while the link is open (None on an
        in-process bus, where a thread of the host beats)."""
        return self._beater

    @property
    def position(self) -> tuple[float, float]:
        """The stage position of the last sample read (before the first read: of the
        first sample the target sent), m."""
        if self.samples == 0:
            with self._lock:
                if self._telemetry:
                    first = self._telemetry[0]
                    return (first[2], first[3])
            deadline = time.monotonic() + self.connect_timeout_s
            with self._lock:
                while not self._telemetry and time.monotonic() < deadline:
                    self._raise_if_broken()
                    self._lock.wait(0.05)
                if self._telemetry:
                    return (self._telemetry[0][2], self._telemetry[0][3])
        return self._position

    def devices(self) -> dict[str, Any]:
        return {"target": self._link, "guard": self.guard}

    def halt(self) -> None:
        if self._bus is not None:
            # a failed link has been reported; the target stops when it stops hearing us
            with contextlib.suppress(HardwareError):
                self.send(Stop("abort"))

    def release(self) -> None:
        """End the target's run, then the heartbeat (a target whose host stopped beating
        within a run would stop it as lost), the threads and the bus."""
        bus, self._bus = self._bus, None
        if bus is not None:
            try:
                for frame in encode(Control("end_run")):
                    bus.send(frame, timeout=0.1)
            except (can.CanError, OSError):
                pass  # a broken link (socketcand raises the OS's error): nobody to tell
        beater, self._beater = self._beater, None
        if beater is not None:
            beater.stop()
        self._halt.set()
        for thread in self._threads:
            thread.join(2.0)
        self._threads = []
        if self._switch is not None:
            sys.setswitchinterval(self._switch)
            self._switch = None
        if bus is not None:
            bus.shutdown()

    def read_samples(self, first_sample: int, n: int) -> SampleBlock:
        """The next ``n`` samples, waiting for them (at most the connect timeout longer
        than they take); raises :class:`HardwareError` when the link is lost, samples
        went missing, or the target faulted."""
        deadline = time.monotonic() + n * self.dt + self.connect_timeout_s
        with self._lock:
            while len(self._telemetry) < n:
                self._raise_if_broken()
                left = deadline - time.monotonic()
                if left <= 0:
                    raise HardwareError(
                        f"realtime target: {n} samples did not arrive within "
                        f"{n * self.dt + self.connect_timeout_s:.3g} s"
                    )
                self._lock.wait(min(left, 0.05))
            rows = [self._telemetry.popleft() for _ in range(n)]
            s0 = first_sample
            end = s0 + n
            events = self._take_events(end)
            frames = self._take_frames(end)
        arr = np.array(rows, dtype=float).reshape(n, 5)
        if n and int(arr[0, 0]) != s0:
            self.lost_samples += int(arr[0, 0]) - s0
            raise HardwareError(
                f"realtime target: telemetry lost from sample {s0} to {int(arr[0, 0]) - 1}"
            )
        if n > 1 and not np.all(np.diff(arr[:, 0]) == 1):
            first = int(arr[np.argmax(np.diff(arr[:, 0]) != 1), 0]) + 1
            raise HardwareError(f"realtime target: telemetry lost after sample {first - 1}")
        if n:
            self._position = (float(arr[-1, 2]), float(arr[-1, 3]))
        zero = np.array([self._zero_at(int(s)) for s in arr[:, 0]]) + arr[:, 4]
        t = (arr[:, 0] + 1.0) * self.dt
        with self._lock:
            safety = self._take_safety(s0, end, arr)
        if safety:
            events = tuple(sorted((*events, *safety), key=lambda e: e.sample))
        self._report_end()
        return SampleBlock(
            first_sample=s0,
            t=t,
            force=arr[:, 1].copy(),
            stage=arr[:, 2:4].copy(),
            frames=frames,
            events=events,
            zero=zero,
        )

    # ------------------------------------------------------------------ commands

    def send(self, msg: RtMessage) -> None:
        """Put ``msg`` on the bus; a failing bus loses the link."""
        bus = self._bus
        if bus is None:
            raise HardwareError("realtime target: the link is not open")
        try:
            for frame in encode(msg):
                bus.send(frame, timeout=0.1)
        except (can.CanError, OSError) as e:
            why = _failure(e)
            self._lose(f"the bus failed: {why}")
            raise HardwareError(f"realtime target: the bus failed: {why}") from None

    def _request(self, msg: RtMessage, key: tuple[str, Any]) -> Any:
        with self._lock:
            self._acks.pop(key, None)
        self.send(msg)
        deadline = time.monotonic() + ACK_TIMEOUT_S
        with self._lock:
            while key not in self._acks:
                self._raise_if_broken()
                left = deadline - time.monotonic()
                if left <= 0:
                    raise HardwareError(
                        f"realtime target: no answer to {type(msg).__name__} "
                        f"within {ACK_TIMEOUT_S:g} s"
                    )
                self._lock.wait(min(left, 0.05))
            return self._acks.pop(key)

    def connect_link(self) -> None:
        """Open the bus, start the threads, send the settings and start a run; wait for
        the target's heartbeat."""
        self._bus = open_bus(self.profile.can, self.connect_timeout_s)
        # the heartbeat thread must get the interpreter within a fraction of its period
        self._switch = sys.getswitchinterval()
        sys.setswitchinterval(min(self._switch, SWITCH_INTERVAL_S))
        self._halt.clear()
        self._heard = time.monotonic()
        if self.profile.can.interface != "virtual":
            self._beater = start_beating(
                bus_kwargs(self.profile.can), float(self.profile.heartbeat.period)
            )
        for name, target in (("rt-host-rx", self._receive), ("rt-host-beat", self._beats)):
            thread = threading.Thread(target=target, name=name, daemon=True)
            thread.start()
            self._threads.append(thread)
        if self._beater is not None and not self._beater.wait_ready(self.connect_timeout_s):
            raise HardwareError("realtime target: the host heartbeat process did not start")
        deadline = time.monotonic() + self.connect_timeout_s
        with self._lock:
            while self.last_heartbeat is None:
                if self._lost is not None:
                    raise HardwareError(f"realtime target: {self._lost}")
                left = deadline - time.monotonic()
                if left <= 0:
                    raise HardwareError(
                        f"realtime target on {self.profile.link()}: no heartbeat within "
                        f"{self.connect_timeout_s:g} s"
                    )
                self._lock.wait(min(left, 0.05))
        for name, value in self._settings.items():
            ack = self._request(ParamSet(name, value, 0), ("param", (name, 0)))
            if not ack.applied:
                raise HardwareError(
                    f"realtime target refused setting {name} = {value:g}: {ack.result}"
                )
        with self._lock:
            self._telemetry.clear()
            self._unwrap = CounterUnwrapper()
            self._watching = False
            self.last_heartbeat = None
        self.send(Control("start_run"))
        deadline = time.monotonic() + self.connect_timeout_s
        with self._lock:
            # the run has begun once the target beats from its new run: in state idle
            while self.last_heartbeat is None or self.last_heartbeat.state != "idle":
                self._raise_if_broken()
                left = deadline - time.monotonic()
                if left <= 0:
                    raise HardwareError(
                        f"realtime target on {self.profile.link()}: the run did not start "
                        f"within {self.connect_timeout_s:g} s"
                    )
                self._lock.wait(min(left, 0.05))
            self._heard = time.monotonic()
            self._watching = True

    def configure(
        self,
        detectors: Mapping[str, Any],
        force_limit_N: float,
        fault_stall_s: float,
        baseline: Any,
    ) -> None:
        """Load the guard's settings: one ``ParamSet`` each, every one acknowledged."""
        try:
            frames = guard_params(
                detectors,
                force_limit_N=force_limit_N,
                fault_stall_s=fault_stall_s,
                baseline=baseline,
            )
        except ValueError as e:
            raise HardwareError(f"realtime target: {e}") from None
        self._names = {}
        for name, spec in detectors.items():
            self._names.setdefault(spec.event, name)
        for msg in frames:
            ack: ParamAck = self._request(msg, ("param", (msg.param, msg.slot)))
            if not ack.applied:
                raise HardwareError(
                    f"realtime target refused {msg.param} (slot {msg.slot}) = "
                    f"{msg.value:g}: {ack.result}"
                )

    def tare(self, offset_N: float, noise_N: float) -> None:
        """Set the target's force zero; it applies from the sample its answer names."""
        ack: TareAck = self._request(Tare(offset_N, min(noise_N, 16e-6)), ("tare", None))
        if not ack.accepted:
            raise HardwareError(f"realtime target refused the tare: {ack.result}")
        with self._lock:
            self._zero.append((ack.sample, offset_N))

    def start_move(
        self,
        target_xy: tuple[float, float],
        speed_m_per_s: float,
        until: Collection[str],
        max_force_N: float | None,
    ) -> MoveStatus:
        """Start a guarded move (no events: a plain move) and return its status."""
        self._next_id = self._next_id % 255 + 1
        move_id = self._next_id
        msg = GuardedMove(
            move_id,
            (float(target_xy[0]), float(target_xy[1])),
            speed_m_per_s,
            frozenset(until),
            max_force_N,
        )
        ack: GuardedMoveAck = self._request(msg, ("move", move_id))
        if ack.result == "out_of_travel":
            raise SafetyViolation(
                f"realtime target: target ({1e6 * target_xy[0]:.3f}, "
                f"{1e6 * target_xy[1]:.3f}) um is outside its travel"
            )
        if not ack.accepted:
            raise HardwareError(f"realtime target refused the move: {ack.result}")
        x0, y0 = self.position
        distance = math.hypot(target_xy[0] - x0, target_xy[1] - y0) if math.isfinite(x0) else 0.0
        # the target's plan (its acceleration) when it gives one, else distance / speed
        planned = max(ack.planned_s, distance / speed_m_per_s)
        status = self.moves.begin(target_xy, speed_m_per_s, ack.start_sample, planned)
        self._move_id = move_id
        self._move_end = None
        return status

    def start_stream(self, request: StreamRequest) -> MotionStream:
        """Start a streamed move on the target (``StreamBounds`` + ``StreamGo``); its
        commands go out as ``Velocity`` and ``Setpoint`` frames."""
        self._next_id = self._next_id % 255 + 1
        move_id = self._next_id
        msg = StreamMove(
            move_id,
            request.reach_xy_m,
            request.timeout_s,
            request.duration_s,
            request.max_speed_m_per_s,
            request.until,
            request.max_force_N,
        )
        ack: GuardedMoveAck = self._request(msg, ("move", move_id))
        if ack.result == "out_of_travel":
            raise SafetyViolation(
                f"realtime target: the stream's box ({1e6 * request.reach_xy_m[0]:.3f}, "
                f"{1e6 * request.reach_xy_m[1]:.3f}) um around the stage is outside its travel"
            )
        if not ack.accepted:
            raise HardwareError(f"realtime target refused the stream: {ack.result}")
        status = self.moves.begin(
            self.position,
            request.max_speed_m_per_s,
            ack.start_sample,
            request.duration_s,
            silence_s=request.timeout_s,
        )
        self._move_id = move_id
        self._move_end = None
        return MotionStream(
            status,
            request,
            self.position,
            self.moves,
            send=self._stream_command,
            end=lambda: self.stop_move("host_request"),
            clock=lambda: self._samples,
            sample_rate_Hz=self.sample_rate_Hz,
        )

    def _stream_command(self, command: StreamCommand) -> None:
        mode, value = command
        self._command_counter = (self._command_counter + 1) & 0xFFFF
        if mode == "velocity":
            self.send(Velocity(self._command_counter, value))
        else:
            self.send(Setpoint(self._command_counter, value))

    # ------------------------------------------------------------------ threads

    def _receive(self) -> None:
        try:
            self._receive_frames()
        except Exception as e:  # a bug here must end the run clearly, not hang it
            self._lose(f"the receiver failed: {type(e).__name__}: {e}")

    def _receive_frames(self) -> None:
        """Take the target's frames as they come. The receiver judges whether the target
        fell silent: only a wait on the bus that ends with nothing, a whole timeout long,
        is silence; a receiver that is itself held up (a busy interpreter) finds the frames
        that came meanwhile waiting, and takes none of that for a silent target."""
        decoder = Decoder()
        bus = self._bus
        assert bus is not None
        timeout = float(self.profile.heartbeat.timeout)
        while not self._halt.is_set():
            try:
                frame = bus.recv(min(0.05, timeout))
            except (can.CanError, OSError) as e:
                self._lose(f"the bus failed: {_failure(e)}")
                return
            if frame is None:
                with self._lock:
                    silent = time.monotonic() - self._heard if self._watching else 0.0
                if silent > timeout:
                    self._lose(
                        f"no heartbeat for {1e3 * timeout:g} ms (no frame of the target's "
                        f"for {1e3 * silent:.1f} ms)"
                    )
                    return
                continue
            try:
                msg = decoder.decode(frame)
            except CanMessageError:
                continue  # a malformed or foreign frame: not the target's
            if msg is not None:
                self._dispatch(msg, frame.timestamp)

    def _dispatch(self, msg: RtMessage, sent: float = 0.0) -> None:
        """Take one of the target's messages; ``sent`` is its frame's timestamp (s, the
        bus's clock: when the target sent it, or the interface received it), 0 if none."""
        with self._lock:
            # the target is heard from by any of its frames; whether it still beats is
            # judged on its frames' own times, so a host that is behind reading them
            # (its own stall) does not take the target for lost
            self._heard = time.monotonic()
            sent = sent if sent > 0.0 and math.isfinite(sent) else time.time()
            self._sent_last = max(self._sent_last, sent)
            match msg:
                case TelemetrySample():
                    sample = self._unwrap.unwrap(msg.counter)
                    x, y = msg.stage_xy_m
                    self._telemetry.append((sample, msg.force_N, x, y, msg.zero_drift_N))
                case VisionPose():
                    self._frames.append((self._unwrap.last or 0, msg))
                case EventReport():
                    self._events.append(msg)
                case TargetHeartbeat():
                    self.last_heartbeat = msg
                    self._sent_beat = max(self._sent_beat, sent)
                case ParamAck():
                    self._acks[("param", (msg.param, msg.slot))] = msg
                case TareAck():
                    self._acks[("tare", None)] = msg
                case GuardedMoveAck():
                    self._acks[("move", msg.move_id)] = msg
                case Status():
                    if msg.move_id == self._move_id and msg.move_id != 0:
                        self._move_end = msg
                case Fault() if msg.code in SAFETY_FAULTS:
                    self._safety.append(msg)
                case Fault():
                    self._faults.append(msg)
                case _:
                    pass
            self._lock.notify_all()

    def _beats(self) -> None:
        """Every period: the host's heartbeat (or a kick of the process that sends it),
        and a look at the target's. The target is lost when the frames it sends span more
        than the timeout since its last heartbeat, on their own clock (a target that
        streams but no longer beats); a silent target (a dead one, a cut link) is the
        receiver's to find (see :meth:`_receive_frames`). A receiver that heard nothing
        for :data:`RECEIVER_STALL_TIMEOUTS` timeouts while this thread ran on time has
        stopped taking frames: that loses the target too. After a stall of the host's
        own, the frames that arrived meanwhile are read first."""
        period = float(self.profile.heartbeat.period)
        timeout = float(self.profile.heartbeat.timeout)
        counter = 0
        due = time.monotonic() + period
        on_time = True
        while not self._halt.wait(max(0.0, due - time.monotonic())):
            now = time.monotonic()
            late = now - due > period
            due = max(due + period, now)
            beater = self._beater
            if beater is not None:
                beater.kick()
                if not beater.alive:
                    self._lose("the host heartbeat process ended")
                    return
            else:
                counter = (counter + 1) & 0xFF
                try:
                    self.send(HostHeartbeat(counter))
                except HardwareError:
                    return
            if self._watching and on_time and not late:
                with self._lock:
                    silent = now - self._heard
                    unbeaten = self._sent_last - self._sent_beat
                if silent > RECEIVER_STALL_TIMEOUTS * timeout:
                    self._lose(
                        f"no heartbeat for {1e3 * timeout:g} ms (no frame of the target's "
                        f"taken for {1e3 * silent:.1f} ms)"
                    )
                    return
                if unbeaten > timeout:
                    self._lose(
                        f"no heartbeat for {1e3 * timeout:g} ms (the target's frames went on "
                        f"for {1e3 * unbeaten:.1f} ms without one)"
                    )
                    return
            on_time = not late

    def _lose(self, why: str) -> None:
        with self._lock:
            if self._lost is None:
                self._lost = why
            self._lock.notify_all()

    # ------------------------------------------------------------------ internals

    def _raise_if_broken(self) -> None:
        if self._lost is not None:
            raise HardwareError(f"realtime target: {self._lost}")
        if self._faults:
            fault = self._faults[0]
            raise HardwareError(f"realtime target faulted: {fault.code} at sample {fault.sample}")

    def _zero_at(self, sample: int) -> float:
        offset = 0.0
        for first, value in self._zero:
            if sample >= first:
                offset = value
        return offset

    def _take_events(self, end: int) -> tuple[Event, ...]:
        out = []
        while self._events and self._events[0].sample < end:
            ev = self._events.popleft()
            detector = self._names.get(ev.type, "target")
            event = Event(ev.type, (ev.sample + 1) * self.dt, detector, ev.value_N, ev.sample)
            self._last_event[ev.type] = event
            out.append(event)
        return tuple(out)

    def _take_safety(self, s0: int, end: int, rows: np.ndarray) -> tuple[Event, ...]:
        """The target's safety faults that fell before ``end`` as the events its fast
        loop found (the force limit on the force less the tare, a sensor fault on the
        reading), valued from the telemetry ``rows`` of samples ``s0`` to ``end``."""
        out = []
        while self._safety and self._safety[0].sample < end:
            fault = self._safety.popleft()
            k = fault.sample - s0
            reading = float(rows[k, 1]) if 0 <= k < len(rows) else math.nan
            t = (fault.sample + 1) * self.dt
            if fault.code == "force_limit":
                value = abs(reading - self._zero_at(fault.sample))
                out.append(Event("force_limit", t, "safety", value, fault.sample))
            else:
                out.append(
                    Event("fault", t, "fault", reading, fault.sample, SAFETY_FAULTS[fault.code])
                )
        return tuple(out)

    def _take_frames(self, end: int) -> tuple[Frame, ...]:
        out = []
        while self._frames and self._frames[0][0] < end:
            sample, pose = self._frames.popleft()
            x, y, theta = pose.pose
            vertices = to_world(self._vertices, np.array([x, y, theta]))
            out.append(Frame((sample + 1) * self.dt, vertices, (x, y, theta)))
        return tuple(out)

    def stop_move(self, reason: str) -> None:
        """A ``Stop`` frame: the target decelerates at its next sample and reports the
        move's end (a timeout names the move it stops)."""
        if reason == "timeout":
            self.send(Stop("timeout", self._move_id))
        elif reason == "abort":
            self.send(Stop("abort", self._move_id))
        else:
            self.send(Stop("host_request"))

    def _report_end(self) -> None:
        """How the target says the running move ended (its ``Status``), with the event
        that ended it."""
        fin = self._move_end
        if fin is None or not self.moves.running:
            return
        event = None
        reason = None
        how: MoveOutcome = "arrived" if fin.outcome == "done" else "stopped"
        if fin.outcome == "duration":
            how, reason = "arrived", "duration"
        elif fin.outcome in STREAM_ABORTS:
            how, reason = "aborted", fin.outcome
        elif fin.outcome not in ("done", "stopped", "running", "none"):
            event = self._last_event.get(fin.outcome)
        self.moves.ended(MoveEnd(how, fin.sample, event, reason=reason))
