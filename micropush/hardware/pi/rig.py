"""PI piezo stages over GCS2 as a rig: the host guards, the controller records.

:class:`PiRig` drives two axes of a PI controller (an E-727 class digital piezo
controller) through :class:`~micropush.hardware.pi.gcs.GcsClient`. Opening it connects,
identifies the controller (``*IDN?``), checks it speaks GCS 2 (``CSV?``) and has the
profile's axes (``SAI?``), reads their travel (``TMN?``/``TMX?``), closes the servo
loops, brings the tip to where the scene's simulation starts it, and starts the data
recorder on both axes' actual positions
(``DRC``, ``RTR``) at the profile's sample rate. From then on:

- ``read(n)`` waits until the controller has recorded the next ``n`` points (``DRL?``),
  reads them (``DRR?``) and hands them to the force source, whose readings come back
  with them; sample numbers are the recorder's;
- a move sets each axis' velocity so the path is straight at the asked speed (``VEL``),
  then ``MOV``; it has arrived when both axes are on target (``ONT?``, asked once per
  read), stopped after ``STP``, timed out after the profile's deadline (``HLT``). A
  move's status completes once the sample it ended on has been read;
- guarded moves stop on the host: the runtime finds the event at the end of a block and
  calls :meth:`stop`;
- a streamed move (:mod:`micropush.hardware.streams`) is the controller's own
  trajectory generator retargeted while it runs: a velocity command sets each axis'
  velocity (``VEL``) and a new ``MOV`` target one stream timeout ahead along it
  (clipped to the travel box), renewed on every read while commands keep coming; a
  setpoint is a ``MOV`` to it at the speed bound. So the stage never runs further than
  one timeout past the last command: a host that falls silent leaves it holding
  within one timeout. Its duration, and reaching the edge of its box (``travel``), are
  found in the recorded positions. The controller's errors (``ERR?`` after each command) arrive as
  micropush's: error 7 (out of limits) as a :class:`~micropush.errors.SafetyViolation`.

Force, and camera frames, come from the source the profile's ``force:`` names
(:mod:`micropush.spec.source`, built by :func:`~micropush.hardware.sources.make_source`):
the built-in ``simulated`` one is a cantilever whose tip follows the recorded positions;
a lab plugs in its own DAQ or camera the same way, and this driver imports neither.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from typing import Any

import numpy as np

from micropush.errors import HardwareError, SafetyViolation
from micropush.hardware.block import SampleBlock
from micropush.hardware.device import RigDevice, StatedForceSensor
from micropush.hardware.guard import HostGuard
from micropush.hardware.moves import MoveEnd
from micropush.hardware.pi.gcs import GcsClient
from micropush.hardware.pi.pipython_link import open_pipython_device
from micropush.hardware.rig import RigBase
from micropush.hardware.sources import make_source
from micropush.hardware.status import MoveStatus
from micropush.hardware.streams import MotionStream, StreamCommand, StreamRequest

__all__ = ["PiRig"]

#: Slowest axis velocity set for a move, m/s (an axis that does not move still gets one).
MIN_AXIS_SPEED = 1e-9
#: Speed of the move to the scene's start when the rig opens, m/s.
HOMING_SPEED = 2e-3


class _Device(RigDevice):
    """A device of the host (nothing to reach of its own)."""


class _Stage(_Device):
    """The two axes of the controller."""

    def connect(self) -> None:
        self._rig.connect_controller()

    def identify(self) -> str:
        return self._rig.identity

    def move(self, target_xy: tuple[float, float], speed_m_per_s: float) -> MoveStatus:
        return self._rig.start_move(target_xy, speed_m_per_s)

    def stop(self) -> None:
        self._rig.stop_move("host_request")

    def position(self) -> tuple[float, float]:
        return self._rig.position

    def stream(self, request: StreamRequest) -> MotionStream:
        return self._rig.start_stream(request)


class _PiStream:
    """A streamed move as the PI rig drives it: its bounds and the last command."""

    def __init__(self, request: StreamRequest, box: tuple[float, float, float, float]) -> None:
        self.request = request
        self.box = box
        self.velocity: tuple[float, float] | None = None
        self.commanded_at = 0
        self.end_sample = 0


class _Camera(_Device):
    def identify(self) -> str:
        return f"the camera of {self._rig.source.identify()}"

    @property
    def frame_rate_Hz(self) -> float:
        rate = self._rig.source.frame_rate_Hz
        assert rate is not None
        return rate


class PiRig(RigBase):
    """PI stages with the profile's force source (see the module docstring).

    Args:
        profile: a PI profile.
        experiment: whose scene the simulated force source plays.
        seed: the run's seed (the simulated force source draws from it).
        truth: where the simulated force source's truth goes.
    """

    kind = "pi"

    def __init__(self, profile: Any, experiment: Any, seed: int, truth: Any = None) -> None:
        super().__init__(profile)
        self.connect_timeout_s = max(10.0, 4 * float(profile.controller.timeout))
        self.identity = "not connected"
        self.source = make_source(
            profile.force,
            name=profile.name,
            sample_rate_Hz=self.sample_rate_Hz,
            experiment=experiment,
            seed=seed,
            truth=truth,
        )
        self._axes = (profile.axes.x, profile.axes.y)
        self._client: GcsClient | None = None
        self._lock = threading.Lock()
        start = self.source.start_xy
        self._position = start if start is not None else (math.nan, math.nan)
        self._travel: dict[str, tuple[float, float]] = {}
        self._on_target: int | None = None
        self._inside_since: int | None = None
        self._stream: _PiStream | None = None
        self.stage = _Stage(self, "stage")
        self.force = StatedForceSensor(self, "force", self.source.facts, self.source.identify())
        self.camera = _Camera(self, "camera") if self.source.frame_rate_Hz is not None else None
        self.guard = HostGuard(
            self.stage, self.moves, self.source.facts, float(profile.guard.link_latency)
        )
        self.rotation = None

    # ------------------------------------------------------------------ the Rig protocol

    @property
    def position(self) -> tuple[float, float]:
        """The stage position of the last sample read, m."""
        return self._position

    def devices(self) -> dict[str, Any]:
        found: dict[str, Any] = {"stage": self.stage, "force": self.force, "guard": self.guard}
        if self.camera is not None:
            found["camera"] = self.camera
        return found

    def halt(self) -> None:
        client = self._client
        if client is None:
            return
        try:
            client.stop()
        except HardwareError:
            # the link may be lost while the controller runs on: stop it over a new one
            client.close()
            with contextlib.suppress(HardwareError), self._new_client() as fresh:
                fresh.stop()

    def release(self) -> None:
        client, self._client = self._client, None
        if client is not None:
            client.close()

    def read_samples(self, first_sample: int, n: int) -> SampleBlock:
        """The next ``n`` recorded samples with the force source's readings; waits for
        the controller to record them."""
        client = self._require()
        s0 = first_sample
        wait_until = time.monotonic() + n * self.dt + 4 * float(self.profile.controller.timeout)
        while client.recorded_count(1) < s0 + n:
            if time.monotonic() > wait_until:
                raise HardwareError(
                    f"PI controller: the data recorder did not reach point {s0 + n} in time"
                )
            time.sleep(min(0.01, max(0.001, 0.25 * n * self.dt)))
        # tables 1 and 2 record the axes' actual positions (the rig set them up), in um
        xy = client.read_records(s0 + 1, n, [1, 2]) * 1e-6 if n else np.zeros((0, 2))
        if xy.shape != (n, 2):
            raise HardwareError(f"PI controller: asked for {n} recorded points, got {xy.shape[0]}")
        force, frames = self.source.step(s0, xy)
        if n:
            self._position = (float(xy[-1, 0]), float(xy[-1, 1]))
        if self._stream is not None and self.moves.running:
            self._follow_stream(client, s0, xy)
        else:
            self._track_arrival(s0, xy)
            self._arrival(client)
        t = self.times(s0, n)
        return SampleBlock(first_sample=s0, t=t, force=force, stage=xy, frames=frames)

    # ------------------------------------------------------------------ the controller

    def _require(self) -> GcsClient:
        if self._client is None:
            raise HardwareError(f"rig {self.name!r}: the PI controller is not connected")
        return self._client

    def _new_client(self) -> GcsClient:
        c = self.profile.controller
        timeout = float(c.timeout)
        if c.interface == "tcp":
            return GcsClient.tcp(c.host, c.port, timeout)
        if c.interface == "serial":
            return GcsClient.serial(c.device, c.baudrate, timeout)
        if c.interface == "pipython_tcp":
            return GcsClient(open_pipython_device(c.model, host=c.host, port=c.port), timeout)
        return GcsClient(
            open_pipython_device(c.model, device=c.device, baudrate=c.baudrate), timeout
        )

    def connect_controller(self) -> None:
        """Connect, identify, check the axes, close the servo loops, bring the tip to the
        scene's start and start recording."""
        c = self.profile.controller
        client = self._new_client()
        try:
            self.identity = f"{client.identify()} on {self.profile.link()}"
            syntax = client.syntax_version()
            if syntax.split(".")[0] != "2":
                raise HardwareError(
                    f"PI controller on {self.profile.link()} speaks GCS {syntax}, "
                    "micropush speaks GCS 2"
                )
            have = client.axes()
            missing = [a for a in self._axes if a not in have]
            if missing:
                raise HardwareError(
                    f"PI controller has no axis {', '.join(missing)} (it has {', '.join(have)})"
                )
            self._travel = client.travel(list(self._axes))
            for axis in self._axes:
                client.set_servo(axis, True)
            start = self.source.start_xy
            if start is not None:
                self._home(client, start)
            else:
                here = client.positions(list(self._axes))
                self._position = (here[self._axes[0]], here[self._axes[1]])
            divider = round(float(c.servo_rate) / self.sample_rate_Hz)
            client.configure_recorder(1, self._axes[0], 2)
            client.configure_recorder(2, self._axes[1], 2)
            client.set_record_rate(divider)
        except BaseException:
            client.close()
            raise
        self._client = client

    def _home(self, client: GcsClient, start: tuple[float, float]) -> None:
        """Bring the stage to where the source's scene starts the tip, and let it settle."""
        self._check_travel(start)
        client.set_velocity(dict.fromkeys(self._axes, HOMING_SPEED))
        client.move(dict(zip(self._axes, start, strict=True)))
        here = client.positions(list(self._axes))
        far = max(abs(here[a] - p) for a, p in zip(self._axes, start, strict=True))
        deadline = time.monotonic() + far / HOMING_SPEED + 2.0
        while not all(client.on_target(list(self._axes)).values()):
            if time.monotonic() > deadline:
                raise HardwareError("PI controller: the stage did not settle at the start")
            time.sleep(0.005)

    def _check_travel(self, target: tuple[float, float]) -> None:
        for axis, value in zip(self._axes, target, strict=True):
            lo, hi = self._travel.get(axis, (-math.inf, math.inf))
            if not lo <= value <= hi:
                raise SafetyViolation(
                    f"PI axis {axis}: target {value * 1e6:.3f} um is outside the travel "
                    f"[{lo * 1e6:.3f}, {hi * 1e6:.3f}] um"
                )

    def start_move(self, target_xy: tuple[float, float], speed_m_per_s: float) -> MoveStatus:
        """Start a straight move at ``speed_m_per_s`` (m/s) and return its status."""
        client = self._require()
        target = (float(target_xy[0]), float(target_xy[1]))
        self._check_travel(target)
        if not (math.isfinite(speed_m_per_s) and speed_m_per_s > 0):
            raise HardwareError(f"PI stage: a move needs a speed > 0 m/s, got {speed_m_per_s}")
        # from where the controller holds the stage now: the last target, or where a
        # stop left it (STP and HLT make the position reached the target)
        held = client.targets(list(self._axes))
        here = (held[self._axes[0]], held[self._axes[1]])
        distance = self._path_velocity(here, target, speed_m_per_s)
        # the move starts, and its deadline runs, on the recorder's clock: the host may
        # be behind what the controller has recorded
        start = client.recorded_count(1)
        client.move(dict(zip(self._axes, target, strict=True)))
        planned = distance / speed_m_per_s + self._settling(speed_m_per_s)
        self._on_target = None
        self._inside_since = None
        self._stream = None
        return self.moves.begin(target, speed_m_per_s, start, planned)

    # ------------------------------------------------------------------ streams

    def start_stream(self, request: StreamRequest) -> MotionStream:
        """Start a streamed move from where the controller holds the stage (see the
        module docstring)."""
        client = self._require()
        held = client.targets(list(self._axes))
        start = (held[self._axes[0]], held[self._axes[1]])
        box = request.box(start)
        self._check_travel((box[0], box[2]))
        self._check_travel((box[1], box[3]))
        stream = _PiStream(request, box)
        first = client.recorded_count(1)
        stream.commanded_at = self._samples
        stream.end_sample = first + round(request.duration_s * self.sample_rate_Hz)
        status = self.moves.begin(
            start, request.max_speed_m_per_s, first, request.duration_s, silence_s=request.timeout_s
        )
        self._on_target = None
        self._inside_since = None
        self._stream = stream
        return MotionStream(
            status,
            request,
            start,
            self.moves,
            send=self._stream_command,
            end=lambda: self.stop_move("host_request"),
            clock=lambda: self._samples,
            sample_rate_Hz=self.sample_rate_Hz,
        )

    def _stream_command(self, command: StreamCommand) -> None:
        stream = self._stream
        if stream is None:
            return
        mode, value = command
        stream.commanded_at = self._samples
        if mode == "velocity":
            stream.velocity = value
            self._retarget(stream, stream.request.timeout_s)
        else:
            stream.velocity = None
            here = self._position
            self._drive(here, value, stream.request.max_speed_m_per_s)

    def _retarget(self, stream: _PiStream, ahead_s: float) -> None:
        """Aim the controller ``ahead_s`` (s) along the commanded velocity, inside the box."""
        assert stream.velocity is not None
        vx, vy = stream.velocity
        x, y = self._position
        x0, x1, y0, y1 = stream.box
        target = (
            min(max(x + vx * ahead_s, x0), x1),
            min(max(y + vy * ahead_s, y0), y1),
        )
        self._drive((x, y), target, math.hypot(vx, vy))

    def _path_velocity(
        self, here: tuple[float, float], target: tuple[float, float], speed: float
    ) -> float:
        """Set each axis' velocity so that a move from ``here`` to ``target`` (m) is a
        straight line at ``speed`` (m/s) (``VEL``); returns its length, m."""
        dx, dy = target[0] - here[0], target[1] - here[1]
        distance = math.hypot(dx, dy)
        share = (abs(dx) / distance, abs(dy) / distance) if distance > 0 else (1.0, 1.0)
        self._require().set_velocity(
            {a: max(MIN_AXIS_SPEED, speed * f) for a, f in zip(self._axes, share, strict=True)}
        )
        return distance

    def _drive(self, here: tuple[float, float], target: tuple[float, float], speed: float) -> None:
        """Send the controller to ``target`` (m) along a straight line at ``speed`` (m/s)."""
        self._path_velocity(here, target, speed)
        self._require().move(dict(zip(self._axes, target, strict=True)))

    def _follow_stream(self, client: GcsClient, s0: int, xy: np.ndarray) -> None:
        """After a read in a stream: end it at its duration, abort it at the edge of its
        box, and renew the velocity's target while commands keep coming."""
        stream = self._stream
        assert stream is not None
        last = s0 + len(xy) - 1
        if last >= stream.end_sample:
            client.stop()
            self.moves.ended(MoveEnd("arrived", stream.end_sample, reason="duration"))
            return
        if stream.velocity is not None and len(xy):
            x0, x1, y0, y1 = stream.box
            window = float(self.profile.axes.on_target_window)
            x, y = xy[-1]
            vx, vy = stream.velocity
            at_edge = (
                (vx < 0 and x <= x0 + window)
                or (vx > 0 and x >= x1 - window)
                or (vy < 0 and y <= y0 + window)
                or (vy > 0 and y >= y1 - window)
            )
            if at_edge:
                self.moves.abort("travel")
                return
            age_s = (self._samples - stream.commanded_at) * self.dt
            left = stream.request.timeout_s - age_s
            if left > 0:
                self._retarget(stream, left)

    def _settling(self, speed_m_per_s: float) -> float:
        """How long after the setpoint arrives the axes take to come within the on-target
        window (s): the closed loop's time constant tau lags the setpoint by speed x tau,
        which decays as exp(-t / tau)."""
        tau = float(self.profile.axes.time_constant)
        lag = speed_m_per_s * tau
        window = float(self.profile.axes.on_target_window)
        return tau * math.log(lag / window) if lag > window else 0.0

    def stop_move(self, reason: str) -> None:
        """Stop both axes now: ``STP``, or ``HLT`` when the move outlived its deadline; the
        move ends on the sample the controller has recorded by then."""
        client = self._require()
        if reason == "timeout":
            client.halt(list(self._axes))
        else:
            client.stop()
        status = self.moves.current
        if self.moves.running and self.moves.pending_end() is None and status is not None:
            sample = max(client.recorded_count(1) - 1, status.start_sample)
            self.moves.ended(MoveEnd("stopped", sample))
        self._stream = None

    def _track_arrival(self, s0: int, xy: np.ndarray) -> None:
        """Follow the first sample from which the recorded position has stayed within
        the on-target window of the move's target (None while it is outside)."""
        status = self.moves.current
        if status is None or status.done or not len(xy):
            return
        window = float(self.profile.axes.on_target_window)
        off = xy - np.asarray(status.target)
        inside = np.hypot(off[:, 0], off[:, 1]) <= window
        samples = s0 + np.arange(len(xy))
        inside &= samples >= status.start_sample
        if not inside[-1]:
            self._inside_since = None
            return
        outside = np.nonzero(~inside)[0]
        if outside.size:
            self._inside_since = int(samples[outside[-1] + 1])
        elif self._inside_since is None:
            self._inside_since = int(samples[0])

    def _arrival(self, client: GcsClient) -> None:
        """Whether the running move has arrived: both axes on target (``ONT?``, asked
        once per read) by the sample the controller has recorded then at the latest; the
        recorded data tells when (the first sample from which the stage stayed within the
        on-target window), as far as it has been read."""
        status = self.moves.current
        if not self.moves.running or status is None:
            return
        if (
            self._on_target is None
            and self.moves.pending_end() is None
            and all(client.on_target(list(self._axes)).values())
        ):
            self._on_target = client.recorded_count(1) - 1
        if self._on_target is None:
            return
        sample = self._on_target
        if self._inside_since is not None:
            sample = min(sample, self._inside_since)
        self.moves.ended(MoveEnd("arrived", max(sample, status.start_sample)))
