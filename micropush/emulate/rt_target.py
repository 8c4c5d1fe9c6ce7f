"""An emulated realtime target: the simulated world at the sample rate, behind a CAN bus.

:class:`TargetEmulator` plays the target a realtime-target profile describes. Its fast
loop is the simulated rig's (servo, sensor, the device guard's detectors, the force
limit and the end of guarded moves), paced to the wall clock at the profile's sample
rate; the host reaches it only through the message set of :mod:`.messages`:

- ``Control start_run`` builds a fresh world from the scene it was given (seed ``seed``,
  then ``seed + 1`` for the next run ...) and starts streaming; ``end_run`` stops it.
  Physical settings (``ParamSet tip_friction``) are taken before ``start_run``.
- ``ParamSet`` loads the guard's settings (:mod:`.params`), ``Tare`` the zero,
  ``GuardedMoveTarget`` + ``GuardedMoveGo`` start a move (answered by ``GuardedMoveAck``),
  ``StreamBounds`` + ``StreamGo`` a streamed move (state ``tracking``) that ``Velocity``
  and ``Setpoint`` then steer, its silence watched in the fast loop; ``Stop`` halts at
  the next sample.
- Every sample goes out as telemetry (force, both stage positions, the zero's drift);
  events as ``Event``, the force limit and sensor faults as ``Fault``, the end of a move
  as ``Status``; the vision system's pose estimates as ``VisionPose``; a heartbeat every
  period.
- No host heartbeat for the profile's ``heartbeat.timeout``: motion stops at the next
  sample and the target faults (``Fault heartbeat_lost``) until ``reset_fault`` or a new
  run. Silence is what the target's receive side found: beats that came but wait
  unread behind an emulator thread that is itself held up are not silence (a real
  target reads its receive buffer at once; :attr:`TargetEmulator.host_watch_deferred`
  counts the looks put off that way).

The link's duties (heartbeats both ways) run in a thread of their own, beside the fast
loop, as a real target's are never held up by the world it measures. The emulated world
is not free, though: a sample that takes longer than the sample period to compute (a
part creeping under a load near its friction limit costs a dozen of them) holds up the
fast loop, and behind by more than ``heartbeat.timeout`` the loop does not race to catch
up: its clock is stretched instead, the telemetry arrives late but whole and in order,
and :attr:`TargetEmulator.stretched_s` says by how much in all.

The target knows the world only through its devices: the scene is the emulator's own
truth, as a real target's part is the lab's.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import logging
import math
import queue
import signal
import sys
import threading
import time
from collections.abc import Sequence
from types import FrameType, TracebackType
from typing import Any, Self

import can

from micropush.emulate.socketcand import ServerEndpoint
from micropush.errors import HardwareError, MicropushError, SafetyViolation
from micropush.events import MOVE_EVENTS, SIGNAL_EVENTS
from micropush.hardware.rt.messages import (
    CanMessageError,
    Control,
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
from micropush.hardware.rt.params import GuardParams
from micropush.hardware.rt.priority import raise_priority
from micropush.hardware.sim.rig import SimulatedRig
from micropush.hardware.status import MoveStatus
from micropush.hardware.streams import STREAM_ABORTS, MotionStream, StreamRequest
from micropush.resources import DEFAULT_EXPERIMENT, DEFAULT_PROFILE
from micropush.spec.profile import RtProfileSpec, SimulatedProfileSpec

log = logging.getLogger(__name__)

__all__ = ["TargetEmulator", "main", "target_physics"]

#: The socketcand server's usual port, where the built-in profile looks for the target.
DEFAULT_PORT = 29536
#: Heartbeat timeouts the target's own reader may be behind before a host whose beats
#: it has not read is lost all the same.
RECEIVER_BEHIND_TIMEOUTS = 4

_REPORTED = frozenset(SIGNAL_EVENTS + MOVE_EVENTS)
#: A streamed move's ends that the Status frame names.
_STREAM_OUTCOMES = frozenset(("duration", *STREAM_ABORTS))


class _HostLost:
    """The link thread's word to the fast loop: the host's heartbeat is gone."""


_HOST_LOST = _HostLost()


def target_physics(profile: RtProfileSpec, base: SimulatedProfileSpec) -> SimulatedProfileSpec:
    """The simulated devices an emulated target plays: ``base``'s physics at the target's
    sample rate, its sensor and cantilever as the target profile states them, its guard
    on the device with the profile's latency (a host stop takes effect at the next
    sample), the vision system's frame rate, and no move deadlines of its own (the host
    times moves out)."""
    data = base.model_dump()
    data["name"] = profile.name
    data["sample_rate"] = profile.sample_rate
    data["guard"] = {"site": "device", "latency": profile.guard.latency, "link_latency": 0.0}
    data["sensor"] |= {
        "noise_rms": profile.sensor.noise_rms,
        "bandwidth": profile.sensor.bandwidth,
        "offset_drift": profile.sensor.offset_drift,
    }
    data["pusher"]["stiffness"] = profile.sensor.stiffness
    data["runtime"] |= {"move_timeout_factor": 1e6, "move_timeout_margin": 1e6}
    if profile.vision is None:
        data["camera"] = None
    else:
        camera = data["camera"] or {"pixel_size": 2e-6, "pixel_noise": 0.3}
        data["camera"] = camera | {"frame_rate": profile.vision.frame_rate}
    data["faults"] = []
    return SimulatedProfileSpec.model_validate(data, context={"si": True})


class TargetEmulator:
    """The realtime target of ``profile`` on ``bus`` (see the module docstring).

    Args:
        bus: the CAN bus the host is on (the emulator does not own it).
        profile: the realtime-target profile it plays (rate, latency, heartbeats, sensor).
        experiment: whose ``scene`` the world is built from.
        seed: the first run's seed.
        physics: the simulated profile of its devices (default: the built-in one).
    """

    def __init__(
        self,
        bus: can.BusABC,
        profile: RtProfileSpec,
        experiment: Any,
        *,
        seed: int = 0,
        physics: SimulatedProfileSpec | None = None,
    ) -> None:
        if physics is None:
            from micropush.loader import resolve_profile

            base = resolve_profile(DEFAULT_PROFILE)
            assert isinstance(base, SimulatedProfileSpec)
            physics = base
        self.bus = bus
        self.profile = profile
        self.experiment = experiment
        self.seed = seed
        self.physics = target_physics(profile, physics)
        self.dt = 1.0 / profile.sample_rate
        self.runs = 0
        self.faults: list[Fault] = []
        self.overruns = 0
        self.stretched_s = 0.0
        #: Looks at the host's heartbeat put off because the target's own reader was
        #: behind (the beats it had not yet read might be there).
        self.host_watch_deferred = 0
        self._rx: queue.Queue[RtMessage | _HostLost] = queue.Queue()
        self._halt = threading.Event()
        self._threads: list[threading.Thread] = []
        self._rig: SimulatedRig | None = None
        self._params = GuardParams()
        self._settings: dict[str, float] = {}
        self._state = "boot"
        self._move_id = 0
        self._status: MoveStatus | None = None
        self._stream: MotionStream | None = None
        self._reported = True
        self._pending_target: tuple[int, tuple[float, float]] | None = None
        self._tare_offset = 0.0
        self._t0 = 0.0
        self._host_seen = 0.0
        self._host_lost = False
        self._beat = 0
        beat = encode(HostHeartbeat(0))[0]
        self._host_beat_frame = (beat.arbitration_id, len(beat.data))
        if isinstance(bus, ServerEndpoint):
            bus.tap = self._tap  # the host's beats are heard as they arrive

    # ------------------------------------------------------------------ lifecycle

    def start(self) -> Self:
        """Load the fast loop's compiled kernels (a first run would otherwise stall the
        loop for a while), then start listening and running in threads."""
        if self._threads:
            return self
        warm = SimulatedRig(self.physics, self.experiment, self.seed)
        with warm:
            # every path of the fast loop a run takes: the guard's bank, a tare, a
            # guarded move with a force cap (a first call would hold the loop ~0.1 s)
            warm.guard.configure(
                self.profile.detectors,
                force_limit_N=float(self.profile.limits.force),
                fault_stall_s=float(self.profile.runtime.fault_stall),
                baseline=self.profile.baseline,
            )
            warm.read(20)
            warm.guard.tare(float(self.profile.sensor.noise_rms), 1e-7)
            x, y = warm.stage.position()
            warm.guard.move((x, y + 1e-6), 1e-4, {"contact"}, 5e-6)
            warm.read(20)
        self._halt.clear()
        threads = (
            ("rt-target-rx", self._receive),
            ("rt-target-link", self._link),
            ("rt-target-loop", self._loop),
        )
        for name, target in threads:
            thread = threading.Thread(target=target, name=name, daemon=True)
            thread.start()
            self._threads.append(thread)
        return self

    def stop(self) -> None:
        """Stop the loop and the listener and release the world; safe to call twice."""
        self._halt.set()
        for thread in self._threads:
            thread.join(5.0)
        self._threads = []
        self._end_run()

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    @property
    def state(self) -> str:
        """``boot`` (no run), ``idle``, ``guarded_move`` or ``fault``."""
        return self._state

    # ------------------------------------------------------------------ threads

    def _receive(self) -> None:
        decoder = Decoder()
        while not self._halt.is_set():
            try:
                frame = self.bus.recv(0.05)
            except can.CanError:
                continue
            if frame is None:
                continue
            try:
                msg = decoder.decode(frame)
            except CanMessageError:
                self._rx.put(Fault("bad_frame", self._sample()))
                continue
            if isinstance(msg, HostHeartbeat):
                self._hear(msg)  # the link's own business, not the fast loop's
            elif msg is not None:
                self._rx.put(msg)

    def _loop(self) -> None:
        behind_max = max(1, int(float(self.profile.heartbeat.timeout) / self.dt))
        while not self._halt.is_set():
            now = time.monotonic()
            rig = self._rig
            if rig is not None:
                due = int((now - self._t0) / self.dt) - rig.samples
                if due > behind_max:
                    # the world took longer than real time: stretch the clock, not race
                    self.overruns += 1
                    self.stretched_s += (due - behind_max) * self.dt
                    self._t0 += (due - behind_max) * self.dt
                    due = behind_max
                if due > 0:
                    self._step(due)
            wait = 0.005
            if rig is not None:
                wait = max(0.0, self._t0 + (rig.samples + 1) * self.dt - time.monotonic())
            try:
                msg = self._rx.get(timeout=min(wait, self.profile.heartbeat.period))
            except queue.Empty:
                continue
            self._handle(msg)
            while True:
                try:
                    self._handle(self._rx.get_nowait())
                except queue.Empty:
                    break

    def _link(self) -> None:
        """Every heartbeat period: the target's heartbeat, and a look at the host's. A
        link thread that was itself held up judges the host only once it is on time."""
        period = float(self.profile.heartbeat.period)
        due = time.monotonic()
        while not self._halt.wait(max(0.0, due - time.monotonic())):
            now = time.monotonic()
            on_time = now - due < 0.5 * float(self.profile.heartbeat.timeout)
            due = max(due + period, now)
            if on_time:
                self._watch_host(now)
            self._heartbeat(now)

    # ------------------------------------------------------------------ the fast loop

    def _sample(self) -> int:
        return self._rig.samples if self._rig is not None else 0

    def _send(self, msg: RtMessage) -> None:
        for frame in encode(msg):
            with contextlib.suppress(can.CanError):
                self.bus.send(frame)

    def _step(self, n: int) -> None:
        rig = self._rig
        assert rig is not None
        blk = rig.read(n)
        s0 = blk.first_sample
        frames = {round(f.t * rig.sample_rate_Hz) - 1: f for f in blk.frames}
        zero = blk.zero
        for k in range(len(blk)):
            drift = 0.0 if zero is None else float(zero[k]) - self._tare_offset
            drift = max(-3.2e-6, min(3.2e-6, drift))
            s = s0 + k
            self._send(
                TelemetrySample(
                    s & 0xFFFF,
                    float(blk.force[k]),
                    (float(blk.stage[k, 0]), float(blk.stage[k, 1])),
                    drift,
                )
            )
            frame = frames.get(s)
            if frame is not None:
                self._send(VisionPose(s & 0xFF, tuple(map(float, frame.pose_estimate))))  # type: ignore[arg-type]  # a pose estimate is three floats
        for ev in blk.events:
            if ev.type in _REPORTED:
                value = max(-5.24e-4, min(5.24e-4, ev.value))
                self._send(EventReport(ev.type, ev.sample, value, self._move_id))
            elif ev.type == "force_limit":
                self._fault("force_limit", ev.sample)
            elif ev.type == "fault":
                self._fault(
                    "nan" if ev.detail == "non-finite sample" else "sensor_stall", ev.sample
                )
        status = self._status
        if status is not None and status.done and not self._reported:
            self._reported = True
            if self._state in ("guarded_move", "tracking"):
                self._state = "idle"
            outcome = "done" if status.outcome == "arrived" else "stopped"
            if status.reason in _STREAM_OUTCOMES:
                outcome = status.reason
            if status.event is not None and status.event.type in _REPORTED:
                outcome = status.event.type
            sample = status.stop_sample if status.stop_sample is not None else rig.samples - 1
            self._send(Status(self._state, self._move_id, outcome, sample))

    def _fault(self, code: str, sample: int) -> None:
        fault = Fault(code, sample, self._move_id)
        self.faults.append(fault)
        self._state = "fault"
        if self._rig is not None:
            self._rig.stage.stop()
        self._send(fault)

    def _hear(self, msg: HostHeartbeat) -> None:
        self._host_seen = time.monotonic()

    def _tap(self, frame: can.Message) -> bool:
        """A well-formed host heartbeat, heard in the reader thread of the client that
        sent it (one thread less between the socket and the host watch)."""
        if (frame.arbitration_id, len(frame.data)) != self._host_beat_frame:
            return False
        if frame.is_extended_id or frame.is_remote_frame or frame.is_error_frame:
            return False
        self._host_seen = time.monotonic()
        return True

    def _watch_host(self, now: float) -> None:
        """The host is lost when no beat came for ``heartbeat.timeout``: judged on what
        the target's receive side has taken in, so that a reader of the emulator's own
        that is behind (beats waiting unread) does not count as a silent host; behind for
        ``RECEIVER_BEHIND_TIMEOUTS`` timeouts, the host is lost all the same."""
        if self._rig is None or self._state == "fault" or self._host_lost:
            return
        timeout = float(self.profile.heartbeat.timeout)
        if now - self._host_seen <= timeout:
            return
        heard = self.bus.heard_through() if isinstance(self.bus, ServerEndpoint) else now
        seen = self._host_seen  # after heard_through: any beat read before it is in
        if heard - seen <= timeout and now - seen <= RECEIVER_BEHIND_TIMEOUTS * timeout:
            self.host_watch_deferred += 1
            return
        log.warning(
            "realtime target: no host heartbeat for %.1f ms (all it sent read up to %.1f ms "
            "ago): stopping",
            1e3 * (now - seen),
            1e3 * max(0.0, now - heard),
        )
        # the fast loop owns the world: it stops the stage at its next sample
        self._host_lost = True
        self._rx.put(_HOST_LOST)

    def _heartbeat(self, now: float) -> None:
        self._beat = (self._beat + 1) & 0xFF
        self._send(TargetHeartbeat(self._beat, self._state, self._sample() & 0xFFFFFFFF))

    # ------------------------------------------------------------------ commands

    def _handle(self, msg: RtMessage | _HostLost) -> None:
        match msg:
            case _HostLost():
                if self._rig is not None and self._state != "fault":
                    self._fault("heartbeat_lost", self._sample())
            case Control(command="start_run"):
                self._start_run()
            case Control(command="end_run"):
                self._end_run()
                self._state = "boot"
            case Control(command="reset_fault"):
                self._host_lost = False
                if self._state == "fault":
                    self._state = "idle" if self._rig is not None else "boot"
            case ParamSet():
                self._send(self._param(msg))
            case Tare():
                self._send(self._tare(msg))
            case GuardedMove():
                self._send(self._move(msg))
            case StreamMove():
                self._send(self._stream_move(msg))
            case Velocity():
                if self._stream is not None and self._state == "tracking":
                    self._stream.velocity(msg.velocity_xy_m_per_s)
            case Setpoint():
                if self._stream is not None and self._state == "tracking":
                    self._stream.setpoint(msg.target_xy_m)
            case Stop():
                if self._rig is not None:
                    self._rig.stage.stop()
            case Fault():
                # a frame the receiver could not decode: a fault like any other, so the
                # target stops and holds, as its Fault frame tells the host it has
                self._fault(msg.code, msg.sample)
            case _:
                pass

    def _param(self, msg: ParamSet) -> ParamAck:
        if msg.param == "tip_friction":
            if self._rig is not None:
                return ParamAck(msg.param, msg.slot, "busy", msg.value)
            lo, hi = self.profile.settable().get("tip_friction", (0.0, -1.0))
            if not lo <= msg.value <= hi:
                return ParamAck(msg.param, msg.slot, "out_of_range", msg.value)
            self._settings["tip_friction"] = msg.value
            return ParamAck(msg.param, msg.slot, "applied", msg.value)
        if self._state in ("guarded_move", "tracking"):
            return ParamAck(msg.param, msg.slot, "busy", msg.value)
        return self._params.apply(msg)

    def _configure(self) -> bool:
        """Load changed guard settings into the fast loop; False if they are invalid."""
        if not self._params.changed:
            return True
        assert self._rig is not None
        try:
            s = self._params.settings()
            # the specs check each value alone; the detectors built from them check how
            # values go together (and may refuse them): the fast loop must live on
            self._rig.guard.configure(
                s.detectors,
                force_limit_N=s.force_limit_N,
                fault_stall_s=s.fault_stall_s,
                baseline=s.baseline,
            )
        except (ValueError, MicropushError):
            return False
        return True

    def _tare(self, msg: Tare) -> TareAck:
        if self._rig is None:
            return TareAck("fault", 0)
        if self._state in ("guarded_move", "tracking"):
            return TareAck("busy", self._rig.samples)
        if not self._configure():
            return TareAck("fault", self._rig.samples)
        try:
            self._rig.guard.tare(msg.offset_N, msg.noise_N)
        except HardwareError:
            return TareAck("fault", self._rig.samples)
        self._tare_offset = msg.offset_N
        return TareAck("accepted", self._rig.samples)

    def _move(self, msg: GuardedMove) -> GuardedMoveAck:
        rig = self._rig
        if rig is None:
            return GuardedMoveAck(msg.move_id, "not_running", 0)
        if self._state == "fault":
            return GuardedMoveAck(msg.move_id, "fault", rig.samples)
        if not self._configure():
            return GuardedMoveAck(msg.move_id, "fault", rig.samples)
        try:
            status = rig.guard.move(msg.target_xy_m, msg.speed_m_per_s, msg.until, msg.max_force_N)
        except SafetyViolation:
            return GuardedMoveAck(msg.move_id, "out_of_travel", rig.samples)
        except HardwareError:
            return GuardedMoveAck(msg.move_id, "fault", rig.samples)
        self._move_id = msg.move_id
        self._status = status
        self._stream = None
        self._reported = False
        self._state = "guarded_move"
        planned = min(65.535, math.ceil(status.planned_s * 1e3) / 1e3)
        return GuardedMoveAck(msg.move_id, "accepted", status.start_sample, planned)

    def _stream_move(self, msg: StreamMove) -> GuardedMoveAck:
        rig = self._rig
        if rig is None:
            return GuardedMoveAck(msg.move_id, "not_running", 0)
        if self._state == "fault":
            return GuardedMoveAck(msg.move_id, "fault", rig.samples)
        if not self._configure():
            return GuardedMoveAck(msg.move_id, "fault", rig.samples)
        try:
            request = StreamRequest(
                max_speed_m_per_s=msg.max_speed_m_per_s,
                reach_xy_m=msg.reach_xy_m,
                duration_s=msg.duration_s,
                timeout_s=msg.timeout_s,
                until=msg.until,
                max_force_N=msg.max_force_N,
            )
            stream = rig.guard.stream(request)
        except SafetyViolation:
            return GuardedMoveAck(msg.move_id, "out_of_travel", rig.samples)
        except HardwareError:
            return GuardedMoveAck(msg.move_id, "bad_speed", rig.samples)
        self._move_id = msg.move_id
        self._status = stream.status
        self._stream = stream
        self._reported = False
        self._state = "tracking"
        planned = min(65.535, math.ceil(request.duration_s * 1e3) / 1e3)
        return GuardedMoveAck(msg.move_id, "accepted", stream.status.start_sample, planned)

    def _start_run(self) -> None:
        self._end_run()
        physics = self.physics
        if self._settings:
            physics = physics.with_settings(dict(self._settings))
        rig = SimulatedRig(physics, self.experiment, self.seed + self.runs)
        rig.open()
        self.runs += 1
        self._params = GuardParams(dict(self._params.values), changed=bool(self._params.values))
        self._rig = rig
        self._status = None
        self._stream = None
        self._reported = True
        self._move_id = 0
        self._tare_offset = 0.0
        self._state = "idle"
        self._host_lost = False
        self._t0 = self._host_seen = time.monotonic()

    def _end_run(self) -> None:
        rig, self._rig = self._rig, None
        if rig is not None:
            rig.close()
        self._settings = {}


# ---------------------------------------------------------------------- as a process


def main(argv: Sequence[str] | None = None) -> int:
    """``micropush emulate rt-target``: serve an emulated target until SIGINT or SIGTERM."""
    parser = argparse.ArgumentParser(prog="micropush emulate rt-target", description=main.__doc__)
    add_arguments(parser)
    return run(parser.parse_args(argv))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The emulator's command-line options."""
    parser.add_argument(
        "--port", type=int, default=DEFAULT_PORT, help="socketcand port on 127.0.0.1 (0: any free)"
    )
    parser.add_argument(
        "--profile", default="rt_target_can", help="the realtime-target profile it plays"
    )
    parser.add_argument(
        "--scene",
        metavar="EXPERIMENT",
        default=DEFAULT_EXPERIMENT,
        help="experiment (built-in name or file) whose scene the world is built from",
    )
    parser.add_argument("--seed", type=int, default=0, help="the first run's seed")


def run(args: argparse.Namespace) -> int:
    """Serve the target over a socketcand server on 127.0.0.1 until a signal."""
    from micropush.emulate.socketcand import SocketcandServer
    from micropush.hardware.sim.compile_notice import compile_notice
    from micropush.loader import load_experiment, resolve_profile
    from micropush.resources import builtin_file

    profile = resolve_profile(args.profile)
    if not isinstance(profile, RtProfileSpec):
        raise HardwareError(f"profile {profile.name!r} is of kind {profile.kind!r}, not rt")
    source = builtin_file("experiments", args.scene) or args.scene
    experiment = load_experiment(source)
    done = threading.Event()

    def _stop(_sig: int, _frame: FrameType | None) -> None:
        done.set()

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    priority = raise_priority(realtime=False)  # before any thread: all at one priority
    sys.setswitchinterval(0.5e-3)  # the loop must get the interpreter every sample
    # the target is the server's own node: its frames go straight to the host's socket
    server = SocketcandServer(channel=profile.can.channel, port=args.port).bind()
    emulator = TargetEmulator(server.bus, profile, experiment, seed=args.seed)
    try:
        with compile_notice(lambda text: print(f"notice: {text}", file=sys.stderr, flush=True)):
            emulator.start()  # a host that connects meanwhile is refused, not left unanswered
    except BaseException:
        server.stop()
        raise
    # a full collection of the ~200k objects of the imports and the warm-up holds every
    # thread for ~0.1 s, far past the heartbeat timeout: collect them now, before any
    # host is served, and keep them out of later collections
    gc.collect()
    gc.freeze()
    with emulator, server:
        print(
            f"rt-target emulator listening on 127.0.0.1:{server.port} "
            f"(socketcand, channel {profile.can.channel}; {priority} priority)",
            flush=True,
        )
        while not done.wait(0.2):
            pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
