"""The simulated rig: stages, cantilever and sensor, camera and the pushing world.

Built from a profile (the devices) and an experiment's scene (the simulation truth), it
runs in deterministic virtual time: the same seed gives the same samples, whatever the
block sizes. A read steps the compiled fast loop (:mod:`.loop`) forward; nothing is ever
re-run. The rig models both places a guard can run (``guard.site`` of the profile):

``device``
    :class:`SimGuard`: the fast loop runs the detector bank on every sample and stops
    the stage ``guard.latency`` after the sample of an event a guarded move waits for,
    or of a safety event at any time, as a realtime target does.
``host``
    A :class:`~micropush.hardware.guard.HostGuard`: the loop runs no detectors; the
    host's bank sees each block the rig read, and its stop command reaches the stage
    ``guard.link_latency`` after the end of that block.

Every stop then slows the stage down at its own deceleration. What a real rig could not
deliver (the true force and poses, contact flags) goes to the ``truth`` sink for the run
record, never into a block.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from typing import Any, Literal, Protocol

import numpy as np

from micropush.errors import HardwareError, MechanicsError
from micropush.events import Event
from micropush.facts import SAMPLE_RATE_HZ, SensorFacts
from micropush.hardware.block import Frame, SampleBlock
from micropush.hardware.guard import HostGuard
from micropush.hardware.moves import MoveEnd
from micropush.hardware.rig import RigBase
from micropush.hardware.sim.camera import Camera, CameraParams
from micropush.hardware.sim.loop import (
    CTL_END_SAMPLE,
    CTL_ENDED,
    CTL_FIRED_ROW,
    CTL_FIRED_SAMPLE,
    CTL_GUARD_ON,
    CTL_LATENCY,
    CTL_STOP_AT,
    GuardArrays,
    LoopOutputs,
    SensorArrays,
    StageArrays,
    run_block,
)
from micropush.hardware.sim.sensor import ForceSensor, ForceSensorParams
from micropush.hardware.sim.stage import (
    ARRIVED,
    WHY_DURATION,
    WHY_SILENCE,
    WHY_TRAVEL,
    StageAxisParams,
    XYStage,
)
from micropush.hardware.sim.world import world_params
from micropush.hardware.status import MoveOutcome, MoveStatus
from micropush.hardware.streams import MotionStream, StreamRequest
from micropush.mechanics._pushing_kernel import make_scratch
from micropush.mechanics.geometry import to_world
from micropush.mechanics.pushing import PushingWorld
from micropush.signals.bank import DetectorBank, force_rate
from micropush.signals.build import guard_bank

__all__ = [
    "SimulatedRig",
    "TruthSink",
    "make_camera",
    "make_sensor",
    "object_names",
    "truth_channels",
]


class TruthSink(Protocol):
    """Where the simulator's truth goes (the run record): channels, then rows."""

    def declare(self, channels: list[tuple[str, str, int, str]]) -> None:
        """The truth channels: (name, SI unit, values per row, numpy dtype name)."""
        ...

    def append(self, rows: Mapping[str, np.ndarray]) -> None:
        """One block of rows of every declared channel."""
        ...


def _axis(spec: Any) -> StageAxisParams:
    return StageAxisParams(
        resolution_m=spec.resolution,
        backlash_m=spec.backlash,
        max_speed_m_per_s=spec.max_speed,
        acceleration_m_per_s2=spec.acceleration,
        bandwidth_Hz=spec.bandwidth,
        readout=spec.readout,
        travel_m=tuple(spec.travel),
    )


def make_sensor(profile: Any, rng: np.random.Generator) -> ForceSensor:
    """The force sensor of a simulated profile (its ``sensor`` at its ``sample_rate``)."""
    s = profile.sensor
    return ForceSensor(
        ForceSensorParams(
            sensitivity_V_per_N=s.sensitivity,
            noise_rms_N=s.noise_rms,
            bandwidth_Hz=s.bandwidth,
            adc_bits=s.adc_bits,
            adc_range_V=s.adc_range,
            offset_N=s.offset,
            offset_drift_N_per_sqrt_s=s.offset_drift,
            sample_rate_Hz=float(profile.sample_rate),
        ),
        rng,
    )


def make_camera(profile: Any, rng: np.random.Generator) -> Camera | None:
    """The camera of a simulated profile, or None when it has none."""
    c = profile.camera
    if c is None:
        return None
    return Camera(
        CameraParams(
            frame_rate_Hz=c.frame_rate,
            pixel_size_m=c.pixel_size,
            pixel_noise_px=c.pixel_noise,
            sample_rate_Hz=float(profile.sample_rate),
        ),
        rng,
    )


def object_names(experiment: Any) -> list[str]:
    """The names of the truth channels of the scene's parts, the workpiece first."""
    return ["workpiece"] + [
        _channel_name(o.name) for o in experiment.scene.objects if o.kind == "part"
    ]


def truth_channels(names: list[str]) -> list[tuple[str, str, int, str]]:
    """The truth a simulation sends to its sink: (name, unit, width, dtype)."""
    out = [
        ("force_true", "N", 1, "float64"),
        ("stage_actual", "m", 2, "float64"),
        ("contact", "1", 1, "int8"),
        ("obstacle", "1", 1, "int8"),
        ("slipping", "1", 1, "int8"),
    ]
    out += [(f"pose_{name}", "m,m,rad", 3, "float64") for name in names]
    return out


def _channel_name(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


class _SimDevice:
    """A simulated device: it answers at connect unless the profile plays a fault."""

    def __init__(self, rig: SimulatedRig, name: str) -> None:
        self._rig = rig
        self._name = name

    @property
    def name(self) -> str:
        return self._name

    def identify(self) -> str:
        """Who the device is: the simulated device of its profile."""
        return f"simulated {self._name} of profile {self._rig.name!r}"

    def connect(self) -> None:
        if self._name in self._rig.unreachable:
            raise HardwareError(f"simulated {self._name}: no answer (a fault the profile plays)")


class SimStage(_SimDevice):
    """The xy stages: moves return a status the rig completes as the loop runs."""

    def move(self, target_xy: tuple[float, float], speed_m_per_s: float) -> MoveStatus:
        return self._rig.start_move(target_xy, speed_m_per_s, None)

    def stop(self) -> None:
        self._rig.stop_move("host_request")

    def position(self) -> tuple[float, float]:
        return self._rig.xy.position()

    def stream(self, request: StreamRequest) -> MotionStream:
        return self._rig.start_stream(request, guarded=False)


class SimForceSensor(_SimDevice):
    """The cantilever's force sensor, with its stated noise, bandwidth and stiffness."""

    @property
    def facts(self) -> SensorFacts:
        return self._rig.facts


class SimCamera(_SimDevice):
    """The top-view camera."""

    @property
    def frame_rate_Hz(self) -> float:
        assert self._rig.cam is not None
        return self._rig.cam.frame_rate_Hz


class SimRotationStage(_SimDevice):
    """The rotation stage under the substrate: a turn is commanded in steps of its
    resolution, lands off by its random error, and takes ``|delta| / speed``; the parts
    resting on the substrate turn with it (the whole turn is applied at its start, as
    nothing touches them while it lasts)."""

    def __init__(self, rig: SimulatedRig, name: str, rng: np.random.Generator) -> None:
        super().__init__(rig, name)
        self._spec = rig.profile.rotation_stage
        self._rng = rng
        self._angle = 0.0

    @property
    def axis_xy(self) -> tuple[float, float]:
        return (float(self._spec.axis[0]), float(self._spec.axis[1]))

    def angle(self) -> float:
        return self._angle

    def rotate(self, delta_rad: float) -> float:
        step = float(self._spec.resolution)
        commanded = round(delta_rad / step) * step if step > 0 else float(delta_rad)
        actual = commanded + float(self._rng.normal(0.0, float(self._spec.error)))
        try:
            self._rig.world.rotate_substrate(actual, self.axis_xy)
        except MechanicsError as e:
            raise HardwareError(f"rotation stage: {e}") from None
        self._angle += commanded
        return abs(commanded) / float(self._spec.speed)


class SimGuard(_SimDevice):
    """Guarded moves ended by the fast loop, ``guard.latency`` after the event."""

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
        self._rig.load_guard(
            guard_bank(
                detectors,
                self._rig.sample_rate_Hz,
                force_limit=force_limit_N,
                fault_stall=fault_stall_s,
                baseline=baseline,
                sensor=self._rig.facts,
            )
        )

    def tare(self, offset_N: float, noise_N: float) -> None:
        self._rig.require_guard().tare(offset_N, noise_N)

    def move(
        self,
        target_xy: tuple[float, float],
        speed_m_per_s: float,
        until: Collection[str],
        max_force_N: float | None = None,
    ) -> MoveStatus:
        return self._rig.start_move(target_xy, speed_m_per_s, until, max_force_N)

    def stream(self, request: StreamRequest) -> MotionStream:
        """A streamed move the fast loop guards (see :mod:`micropush.hardware.streams`)."""
        return self._rig.start_stream(request, guarded=True)

    def watch(self, block: SampleBlock) -> SampleBlock:
        """The fast loop found the block's events and used its zero already."""
        return block


class SimulatedRig(RigBase):
    """All simulated devices of a profile over one scene (see the module docstring).

    Args:
        profile: a simulated profile.
        experiment: the experiment whose ``scene`` is the truth and ``workpiece`` the part.
        seed: the run's seed; world, sensor and camera each draw from their own stream.
        truth: where the simulator's truth goes (None: nowhere).
    """

    kind = "simulated"

    def __init__(
        self, profile: Any, experiment: Any, seed: int, truth: TruthSink | None = None
    ) -> None:
        super().__init__(profile)
        self.facts = profile.sensor_facts()
        world_seq, sensor_seq, camera_seq, rotation_seq = np.random.SeedSequence(seed).spawn(4)
        self.params = world_params(profile, experiment, seed)
        self.world = PushingWorld(self.params, np.random.default_rng(world_seq))
        self._world_arrays = self.world.state_arrays()
        self._scratch = make_scratch(self.world.n_bodies, len(self.world.sup_i))
        self.sensor = make_sensor(profile, np.random.default_rng(sensor_seq))
        self.cam = make_camera(profile, np.random.default_rng(camera_seq))
        self.xy = XYStage(
            _axis(profile.stages.x),
            _axis(profile.stages.y),
            (float(self.params.pusher_start[0]), float(self.params.pusher_start[1])),
            self.dt,
        )
        self.unreachable = {f.device for f in profile.faults if f.kind == "no_connection"}
        losses = [f.at for f in profile.faults if f.kind == "command_loss"]
        #: Run-wide sample from which the link loses stream commands (None: never).
        self.command_loss_from = round(min(losses) * self.sample_rate_Hz) if losses else None
        for f in profile.faults:
            if f.kind in ("nan", "stall"):
                self.sensor.inject_fault(f.kind, round(f.at * self.sample_rate_Hz))
        self.stage = SimStage(self, "stage")
        self.force = SimForceSensor(self, "force")
        self.camera = SimCamera(self, "camera") if self.cam is not None else None
        self.device_guard = profile.guard.site == "device"
        self.guard: SimGuard | HostGuard = (
            SimGuard(self, "guard")
            if self.device_guard
            else HostGuard(self.stage, self.moves, self.facts, float(profile.guard.link_latency))
        )
        self.rotation = (
            SimRotationStage(self, "rotation", np.random.default_rng(rotation_seq))
            if profile.rotation_stage.enabled
            else None
        )
        self._vertices = self.params.bodies[0].vertices
        self._ctl = np.array([-1.0, 0.0, -1.0, 0.0, 0.0, -1.0, -1.0])
        self._ctl[CTL_LATENCY] = round(profile.guard.latency * self.sample_rate_Hz)
        self._link_n = round(profile.guard.link_latency * self.sample_rate_Hz)
        self._bank: DetectorBank | None = None
        self._stops = np.zeros(0, dtype=np.int8)
        self._fired: Event | None = None
        self._streaming = False
        self._truth = truth
        self._object_names = object_names(experiment)
        if truth is not None:
            truth.declare(self.truth_channels())

    # ------------------------------------------------------------------ the Rig protocol

    def devices(self) -> dict[str, Any]:
        found: dict[str, Any] = {"stage": self.stage, "force": self.force, "guard": self.guard}
        if self.camera is not None:
            found["camera"] = self.camera
        if self.rotation is not None:
            found["rotation"] = self.rotation
        return found

    def halt(self) -> None:
        self.xy.stop(self._samples)

    def read_samples(self, first_sample: int, n: int) -> SampleBlock:
        """Step the fast loop ``n`` samples forward and return what a rig measures."""
        s0 = first_sample
        nb = self.world.n_bodies
        out = LoopOutputs(
            force=np.empty(n),
            stage=np.empty((n, 2)),
            actual=np.empty((n, 2)),
            spring=np.empty(n),
            pose=np.empty((n, nb, 3)),
            contact=np.empty(n, dtype=np.int8),
            obstacle=np.empty(n, dtype=np.int8),
            slipping=np.empty(n, dtype=np.int8),
            zero=np.zeros(n),
        )
        bank = self._bank
        guard_on = bank is not None and self.device_guard
        self._ctl[CTL_GUARD_ON] = 1.0 if guard_on else 0.0
        if bank is None:
            bank = _EMPTY_BANK
        guard = GuardArrays(
            zero_state=bank.zero_state,
            zero_params=bank.zero_params,
            codes=bank.codes,
            params=bank.params,
            states=bank.states,
            signals=bank.signals,
            stops=self._stops if guard_on else _NO_STOPS,
            xs=np.empty(1),
            ts=np.empty(1),
            events=np.empty((n * len(bank.codes) if guard_on else 0, 4)),
        )
        self._ctl[CTL_STOP_AT] = float(self.xy.stop_at)
        sensor = SensorArrays(self.sensor.state, self.sensor.coefficients, self.sensor.draws(n))
        stage_arrays = StageArrays(self.xy.traj, self.xy.ax, self.xy.ap)
        n_ev = run_block(
            n,
            s0,
            self.dt,
            stage_arrays,
            self._ctl,
            self._world_arrays,
            self._scratch,
            sensor,
            guard,
            out,
        )
        ev_out = guard.events
        force, stage, actual, spring = out.force, out.stage, out.actual, out.spring
        poses, contact, obstacle, slipping = out.pose, out.contact, out.obstacle, out.slipping
        zero = out.zero
        self.xy.stop_at = int(self._ctl[CTL_STOP_AT])
        self.xy.samples = s0 + n
        t = self.times(s0, n)
        events = tuple(bank.event(ev_out[r], t, s0) for r in range(n_ev))
        if guard_on and self._ctl[CTL_FIRED_SAMPLE] >= s0:
            self._fired = events[int(self._ctl[CTL_FIRED_ROW])]
        if self._ctl[CTL_ENDED] != 0.0:
            how: MoveOutcome = "arrived" if self._ctl[CTL_ENDED] == ARRIVED else "stopped"
            why = None
            if self._streaming:
                how, why = _STREAM_ENDS.get(self.xy.why, ("stopped", None))
            end = MoveEnd(how, int(self._ctl[CTL_END_SAMPLE]), self._fired, reason=why)
            self.moves.ended(end)
        frames = self._frames(s0, n, poses)
        if self._truth is not None:
            rows: dict[str, np.ndarray] = {
                "force_true": spring,
                "stage_actual": actual,
                "contact": contact,
                "obstacle": obstacle,
                "slipping": slipping,
            }
            for b, name in enumerate(self._object_names):
                rows[f"pose_{name}"] = poses[:, b, :]
            self._truth.append(rows)
        return SampleBlock(
            first_sample=s0,
            t=t,
            force=force,
            stage=stage,
            frames=frames,
            events=events,
            zero=zero if guard_on else None,
        )

    # ------------------------------------------------------------------ for the devices

    def truth_channels(self) -> list[tuple[str, str, int, str]]:
        """The truth the rig sends to its sink: (name, unit, width, dtype)."""
        return truth_channels(self._object_names)

    def load_guard(self, bank: DetectorBank) -> None:
        """Make ``bank`` the fast loop's detector bank."""
        self._bank = bank
        self._stops = bank.stops(())

    def require_guard(self) -> DetectorBank:
        if self._bank is None:
            raise HardwareError("the device guard has not been configured")
        return self._bank

    def start_move(
        self,
        target_xy: tuple[float, float],
        speed_m_per_s: float,
        until: Collection[str] | None,
        max_force_N: float | None = None,
    ) -> MoveStatus:
        """Start a move; with ``until``, one the device guard ends (and ``max_force_N``
        its force cap, N)."""
        if until is not None and not self.device_guard:
            raise HardwareError("this rig guards on the host: use its guard's move")
        start = self.xy.setpoint
        duration = self.xy.move(target_xy, speed_m_per_s)
        speed = self.xy.speed_m_per_s
        rate = force_rate(start, target_xy, speed, self.facts.stiffness_N_per_m)
        self._new_trajectory(rate, speed, max_force_N, until or (), streaming=False)
        status = self.moves.begin(target_xy, speed_m_per_s, self._samples, duration)
        if not self.xy.is_moving():
            self.moves.ended(MoveEnd("arrived", self._samples - 1))
            self.moves.update(self._samples)
        return status

    def start_stream(self, request: StreamRequest, *, guarded: bool) -> MotionStream:
        """Start a streamed move from where the stage is; ``guarded``: one the device
        guard ends (see :mod:`micropush.hardware.streams`)."""
        if guarded and not self.device_guard:
            raise HardwareError("this rig guards on the host: use its guard's stream")
        start = self.xy.setpoint
        self.xy.stream(
            request.max_speed_m_per_s,
            request.box(start),
            request.duration_s,
            request.timeout_s,
        )
        speed = request.max_speed_m_per_s
        rate = self.facts.stiffness_N_per_m * speed
        until = request.events if guarded else frozenset()
        self._new_trajectory(rate, speed, request.max_force_N, until, streaming=True)
        status = self.moves.begin(
            start, speed, self._samples, request.duration_s, silence_s=request.timeout_s
        )
        return MotionStream(
            status,
            request,
            start,
            self.moves,
            send=self._command,
            end=lambda: self.stop_move("host_request"),
            clock=lambda: self._samples,
            sample_rate_Hz=self.sample_rate_Hz,
        )

    def _command(self, command: tuple[str, tuple[float, float]]) -> None:
        lost = self.command_loss_from is not None and self._samples >= self.command_loss_from
        if not lost:
            self.xy.command(*command)

    def _new_trajectory(
        self,
        rate: float,
        speed: float,
        max_force_N: float | None,
        until: Collection[str],
        *,
        streaming: bool,
    ) -> None:
        """A trajectory starts: the device guard's detectors follow its force rate (N/s)
        and speed (m/s) and end it on ``until``; nothing of the last one has fired or
        ended it."""
        if self._bank is not None and self.device_guard:
            self._bank.new_move(rate, speed, max_force_N)
            self._stops = self._bank.stops(until)
        self._ctl[CTL_FIRED_SAMPLE] = -1.0
        self._ctl[CTL_ENDED] = 0.0
        self._fired = None
        self._streaming = streaming

    def stop_move(self, reason: str) -> None:
        """A stop from the host reaches the stage after the link latency; the device's
        own deadline stops it at once."""
        self.xy.stop(self._samples if reason == "timeout" else self._samples + self._link_n)

    # ------------------------------------------------------------------ internals

    def _frames(self, s0: int, n: int, poses: np.ndarray) -> tuple[Frame, ...]:
        if self.cam is None:
            return ()
        t0 = s0 * self.dt
        return tuple(
            self.cam.observe(t0 + (k + 1) * self.dt, to_world(self._vertices, poses[k, 0]))
            for k in self.cam.due(t0, n)
        )


#: How a streamed trajectory's end (``WHY_*`` of the stage) ends its move.
_STREAM_ENDS: dict[int, tuple[MoveOutcome, str | None]] = {
    WHY_DURATION: ("arrived", "duration"),
    WHY_TRAVEL: ("aborted", "travel"),
    WHY_SILENCE: ("aborted", "silence"),
}

_EMPTY_BANK = DetectorBank([], SAMPLE_RATE_HZ, force_limit=1.0, fault_stall=1.0)
_NO_STOPS = np.zeros(2, dtype=np.int8)
