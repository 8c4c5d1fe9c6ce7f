"""Hardware profiles (``hardware_profiles/*.yaml``): which rig, its devices, its limits.

A profile names the driver family that runs an experiment (``kind``) and describes the
rig. What every kind shares is in :class:`ProfileSpec`: rates, where guarded moves stop
(``guard``), the run policy, the default limits, the zero's drift tracking and the event
detectors. Each kind adds its own fields and nothing else: a simulated profile its
physics, a PI profile its controller's address and axes, a realtime-target profile its
CAN interface. SI units after validation.

The list of kinds is the backend registry (:mod:`micropush.hardware.registry`); a
profile is validated against the spec model of its kind.
"""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal, Self

from pydantic import (
    Field,
    PrivateAttr,
    ValidationError,
    ValidatorFunctionWrapHandler,
    WrapValidator,
    model_validator,
)
from pydantic_core import InitErrorDetails, PydanticCustomError

from micropush.errors import ConfigError, Issue
from micropush.facts import SAMPLE_RATE_HZ, SensorFacts
from micropush.spec.base import SpecModel, written
from micropush.spec.detectors import DetectorSpec, default_detectors
from micropush.spec.limits import LimitsSpec
from micropush.spec.quantities import NonNegativeLength, Point2, PositiveLength, Range
from micropush.spec.source import SourceSpec, source_kind, source_kinds
from micropush.units import (
    Acceleration,
    Angle,
    Force,
    ForceNoiseDensity,
    Frequency,
    Sensitivity,
    Stiffness,
    Time,
    Velocity,
    Voltage,
)

__all__ = [
    "BaselineSpec",
    "CameraSpec",
    "CanSpec",
    "ContactsSpec",
    "FaultSpec",
    "GuardSpec",
    "HeartbeatSpec",
    "PiControllerSpec",
    "PiProfileSpec",
    "ProfileSpec",
    "PusherSpec",
    "RotationStageSpec",
    "RtProfileSpec",
    "RtSensorSpec",
    "RtVisionSpec",
    "RunPolicySpec",
    "SensorSpec",
    "SimulatedProfileSpec",
    "SimulatedSourceSpec",
    "StageAxisSpec",
    "StagesSpec",
]

PositiveFrequency = Annotated[Frequency, Field(gt=0)]
PositiveStiffness = Annotated[Stiffness, Field(gt=0)]
PositiveTime = Annotated[Time, Field(gt=0)]
NonNegativeTime = Annotated[Time, Field(ge=0)]
PositiveVelocity = Annotated[Velocity, Field(gt=0)]


# ------------------------------------------------------------------ shared by every kind


class GuardSpec(SpecModel):
    """Where a guarded move stops, and how late.

    ``site: device``: the rig's fast loop stops the stage itself, ``latency`` (s, a
    whole number of samples) after the sample the event fell on. ``site: host``: the
    host learns of the event at the end of the block it arrived in, and its stop command
    reaches the stage ``link_latency`` (s) later. Either way the stage then slows down at
    its own deceleration.
    """

    site: Literal["device", "host"] = "device"
    latency: NonNegativeTime = written("0.1 ms")
    link_latency: NonNegativeTime = written("1 ms")


class RunPolicySpec(SpecModel):
    """How the runtime carries out actions.

    ``approach_tare`` (s): the tares an approach takes before positioning and at the
    standoff; ``positioning_speed`` (m/s): the least speed of the move to an approach's
    start; a move that has not ended ``move_timeout_factor`` x its planned duration plus
    ``move_timeout_margin`` (s) after it started times out; ``fault_stall`` (s): a force
    reading unchanged (or no sample) for this long is a sensor fault; a tare whose noise
    is more than ``noise_warning`` times the sensor's stated noise is reported
    (``noise_warning`` event).
    """

    approach_tare: PositiveTime = written("20 ms")
    positioning_speed: PositiveVelocity = written("1 mm/s")
    move_timeout_factor: Annotated[float, Field(ge=1, allow_inf_nan=False)] = 2.0
    move_timeout_margin: NonNegativeTime = written("1 s")
    fault_stall: PositiveTime = written("10 ms")
    noise_warning: Annotated[float, Field(gt=1, allow_inf_nan=False)] = 3.0


class BaselineSpec(SpecModel):
    """Tracking of the sensor zero's drift between tares: the tared force is followed
    with a ``tau`` (s) low-pass while its ``gate`` (s) low-pass is within ``band`` (N) of
    the zero (at least four times the gate's noise at the last tare), and never further
    than ``limit`` (N) from the tare (see
    :class:`micropush.signals.baseline.BaselineTracker`)."""

    track: bool = True
    tau: Annotated[Time, Field(gt=0)] = written("0.5 s")
    band: Annotated[Force, Field(gt=0)] = written("0.15 uN")
    limit: Annotated[Force, Field(ge=0)] = written("2 uN")
    gate: Annotated[Time, Field(gt=0)] = written("5 ms")


def _whole_samples(profile: ProfileSpec, field: str, value: float) -> list[str]:
    """Why ``value`` (s) is not a whole number of samples at the profile's rate, if not."""
    n = value * profile.sample_rate
    if abs(n - round(n)) <= 1e-6 * max(1.0, abs(n)):
        return []
    dt_ms = 1e3 / profile.sample_rate
    return [
        f"{value * 1e3:g} ms is {n:g} samples at {profile.sample_rate:g} Hz; "
        f"expected a whole number of samples (multiples of {dt_ms:g} ms)"
    ]


class ProfileSpec(SpecModel):
    """What every hardware profile has (see the module docstring).

    ``sample_rate`` is the force/stage/detector rate, ``block`` the runtime's block
    length (s): on hardware, how much the host reads at a time.
    """

    name: str
    kind: str
    description: str = ""
    sample_rate: PositiveFrequency = written(f"{SAMPLE_RATE_HZ:g} Hz")
    block: PositiveTime = written("50 ms")
    guard: GuardSpec = Field(default_factory=GuardSpec)
    runtime: RunPolicySpec = Field(default_factory=RunPolicySpec)
    limits: LimitsSpec = Field(default_factory=LimitsSpec)
    baseline: BaselineSpec = Field(default_factory=BaselineSpec)
    detectors: dict[str, DetectorSpec] = Field(default_factory=default_detectors)

    #: Capabilities every rig of the kind has; see :meth:`capabilities`.
    KIND_CAPABILITIES: ClassVar[frozenset[str]] = frozenset()

    @model_validator(mode="after")
    def _guard_fits_the_rig(self) -> Self:
        errors: list[InitErrorDetails] = []
        for field in ("latency", "link_latency"):
            value = getattr(self.guard, field)
            for problem in _whole_samples(self, field, value):
                errors.append(
                    {
                        "type": PydanticCustomError("latency", problem),
                        "loc": ("guard", field),
                        "input": value,
                    }
                )
        if self.guard.site == "device" and "device_guard" not in self.capabilities():
            errors.append(
                {
                    "type": PydanticCustomError(
                        "guard_site",
                        "a {kind} rig has no fast loop that stops the stage itself; "
                        "expected site: host",
                        {"kind": self.kind},
                    ),
                    "loc": ("guard", "site"),
                    "input": self.guard.site,
                }
            )
        if errors:
            raise ValidationError.from_exception_data(type(self).__name__, errors)
        return self

    def settable(self) -> dict[str, tuple[float, float]]:
        """The settings an experiment may give (``settings:``), each with its allowed
        range: none on a rig whose profile states no such physics."""
        return {}

    def link(self) -> str:
        """Where the rig is reached, in a few words (``embedded``, ``tcp host:port`` ...)."""
        return "embedded"

    def tip_friction(self) -> float | None:
        """The tip/part friction coefficient µ_c the profile states, if it states one."""
        return None

    def with_settings(self, settings: dict[str, float]) -> Self:
        """This profile with an experiment's ``settings`` (checked by the caller
        against :meth:`settable`) in place."""
        if settings:
            raise ValueError(f"profile {self.name!r} takes no settings: {sorted(settings)}")
        return self

    def capabilities(self) -> frozenset[str]:
        """The capabilities a rig of this profile has (names of
        :data:`micropush.hardware.protocols.CAPABILITIES`)."""
        return frozenset(self.KIND_CAPABILITIES)

    def sensor_facts(self) -> SensorFacts:
        """What the profile states of its force chain, which the detectors' levels and
        times follow: rate, noise, bandwidth, stiffness, drift. A kind whose profiles
        state them says so here; this base states none."""
        raise ConfigError(
            Issue(
                "<profile>",
                1,
                1,
                "kind",
                f"profile {self.name!r} ({self.kind}) states no force chain (noise, "
                "bandwidth, stiffness) for the detectors to follow",
            )
        )

    @property
    def block_samples(self) -> int:
        """Samples per runtime block."""
        return max(1, round(self.block * self.sample_rate))


def _facts(rate: float, sensor: SensorSpec | RtSensorSpec, stiffness: float) -> SensorFacts:
    """The facts a profile states: its sample rate, a sensor section's noise, bandwidth
    and drift, the cantilever's stiffness."""
    return SensorFacts(
        float(rate),
        float(sensor.noise_rms),
        float(sensor.bandwidth),
        float(stiffness),
        float(sensor.offset_drift),
    )


# ---------------------------------------------------------------------------- simulated


class PusherSpec(SpecModel):
    """The force-sensing cantilever and its point contact with the part.

    ``stiffness`` (N/m) is along the sensitive direction; ``tip_friction`` is the
    tip/part friction coefficient µ_c, and ``tip_friction_range`` the µ_c an experiment
    may set for itself (``settings: tip_friction``: a lab changes tip and part between
    experiments); ``slip_damping`` the damping ratio of the tip's release after a slip
    (a damper along the contact normal on the part's motion relative to the pusher,
    acting only while the part slips).
    """

    stiffness: PositiveStiffness = written("8 N/m")
    lateral_stiffness: PositiveStiffness = written("80 N/m")
    tip_friction: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.25
    tip_friction_range: tuple[
        Annotated[float, Field(ge=0, allow_inf_nan=False)],
        Annotated[float, Field(ge=0, allow_inf_nan=False)],
    ] = (0.1, 2.5)
    slip_damping: Annotated[float, Field(ge=0, le=1)] = 0.15

    @model_validator(mode="after")
    def _range_holds_the_default(self) -> Self:
        lo, hi = self.tip_friction_range
        if not lo <= self.tip_friction <= hi:
            raise PydanticCustomError(
                "tip_friction",
                "tip_friction {mu} is outside tip_friction_range [{lo}, {hi}]",
                {"mu": self.tip_friction, "lo": lo, "hi": hi},
            )
        return self


class SensorSpec(SpecModel):
    """The force measurement chain: gauge, amplifier, anti-alias filter, ADC.

    ``adc_range`` is the ± input range (V); ``offset`` (N) is the initial
    zero error and ``offset_drift`` its random walk (N/√s).
    """

    sensitivity: Annotated[Sensitivity, Field(gt=0)] = written("0.27 V/uN")
    noise_rms: Annotated[Force, Field(ge=0)] = written("0.05 uN")
    bandwidth: PositiveFrequency = written("2 kHz")
    adc_bits: Annotated[int, Field(ge=8, le=24)] = 16
    adc_range: Annotated[Voltage, Field(gt=0)] = written("10 V")
    offset: Force = written("0.3 uN")
    offset_drift: Annotated[ForceNoiseDensity, Field(ge=0)] = written("0.01 uN/s**0.5")


class StageAxisSpec(SpecModel):
    """One positioning axis (see :mod:`micropush.hardware.sim.stage`).

    ``resolution`` and ``backlash`` (m) apply to the setpoint; the carriage follows it
    through a closed-loop response of ``bandwidth`` (Hz). Moves and stops speed up and
    slow down at ``acceleration`` (m/s²) up to ``max_speed`` (m/s). ``readout`` says
    what the host reads: the motor ``steps`` or a position ``sensor``.
    """

    resolution: NonNegativeLength
    backlash: NonNegativeLength
    max_speed: PositiveVelocity
    acceleration: Annotated[Acceleration, Field(gt=0)]
    bandwidth: PositiveFrequency
    readout: Literal["steps", "sensor"]
    travel: Range


#: Per-axis defaults: a stepper micrometer stage in x, a fine piezo stage in y.
AXIS_DEFAULTS: dict[str, dict[str, Any]] = {
    "x": {
        "resolution": "0.6 um",
        "backlash": "7 um",
        "max_speed": "2 mm/s",
        "acceleration": "20 mm/s**2",
        "bandwidth": "50 Hz",
        "readout": "steps",
        "travel": ["-5 mm", "5 mm"],
    },
    "y": {
        "resolution": "0.01 um",
        "backlash": "0 um",
        "max_speed": "2 mm/s",
        "acceleration": "1 m/s**2",
        "bandwidth": "100 Hz",
        "readout": "sensor",
        "travel": ["-5 mm", "5 mm"],
    },
}


class StagesSpec(SpecModel):
    """The x and y axes; fields left out of an axis take that axis' defaults."""

    x: StageAxisSpec = Field(default_factory=lambda: StageAxisSpec(**AXIS_DEFAULTS["x"]))
    y: StageAxisSpec = Field(default_factory=lambda: StageAxisSpec(**AXIS_DEFAULTS["y"]))

    @model_validator(mode="before")
    @classmethod
    def _fill_axes(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        out = dict(data)
        for axis, defaults in AXIS_DEFAULTS.items():
            if isinstance(out.get(axis), dict):
                out[axis] = defaults | out[axis]
        return out


class CameraSpec(SpecModel):
    """The top-view camera: frame rate (Hz), pixel size on the substrate (m), noise (px)."""

    frame_rate: PositiveFrequency = written("30 Hz")
    pixel_size: PositiveLength = written("2 um")
    pixel_noise: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.3


class RotationStageSpec(SpecModel):
    """A rotation stage under the substrate, off unless ``enabled``: it turns the
    substrate, and the parts and walls on it, about ``axis`` (world, m) at ``speed``
    (rad/s; "10 deg/s"), in steps of ``resolution`` (rad), each turn off by a random
    error of RMS ``error`` (rad). The parts turn with the substrate as they rest on it;
    the pusher must touch nothing while it turns."""

    enabled: bool = False
    axis: Point2 = written(("0 um", "0 um"))
    speed: Annotated[Frequency, Field(gt=0)] = written("10 deg/s")
    resolution: Annotated[Angle, Field(ge=0)] = written("0.001 deg")
    error: Annotated[Angle, Field(ge=0)] = written("0.002 deg")


class ContactsSpec(SpecModel):
    """Contacts between parts and obstacles: stiffness (N/m) and friction coefficient."""

    object_stiffness: PositiveStiffness = written("50 N/m")
    object_friction: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.3


class FaultSpec(SpecModel):
    """A fault the simulated rig plays, to rehearse how a run handles it.

    ``no_connection``: the ``device`` does not answer when the rig opens. ``nan`` and
    ``stall`` (``device: force`` only): from run time ``at`` (s) on, every force reading
    is NaN, or the last reading repeated. ``command_loss`` (``device: stage`` only): from
    run time ``at`` on, the link loses every command of a streamed move, as when the host
    falls silent mid-stream.
    """

    device: Literal["stage", "force", "camera"]
    kind: Literal["no_connection", "nan", "stall", "command_loss"]
    at: NonNegativeTime = written("0 s")

    @model_validator(mode="after")
    def _sensor_faults_on_the_sensor(self) -> Self:
        if self.kind in ("nan", "stall") and self.device != "force":
            raise PydanticCustomError(
                "fault",
                "a {kind} fault is a force-sensor fault; expected device: force",
                {"kind": self.kind},
            )
        if self.kind == "command_loss" and self.device != "stage":
            raise PydanticCustomError(
                "fault", "a command_loss fault is a stage fault; expected device: stage", {}
            )
        return self


class SimulatedProfileSpec(ProfileSpec):
    """The embedded simulator: every number of its devices and contact model.

    ``pacing`` runs virtual time as fast as it goes or paced to the wall clock;
    ``camera: null`` leaves the camera out.
    """

    kind: Literal["simulated"]
    pacing: Literal["virtual", "wall"] = "virtual"
    pusher: PusherSpec = Field(default_factory=PusherSpec)
    sensor: SensorSpec = Field(default_factory=SensorSpec)
    stages: StagesSpec = Field(default_factory=StagesSpec)
    camera: CameraSpec | None = Field(default_factory=CameraSpec)
    contacts: ContactsSpec = Field(default_factory=ContactsSpec)
    rotation_stage: RotationStageSpec = Field(default_factory=RotationStageSpec)
    faults: Annotated[list[FaultSpec], Field(max_length=16)] = Field(default_factory=list)

    KIND_CAPABILITIES: ClassVar[frozenset[str]] = frozenset(
        {"stage", "force", "streaming", "device_guard"}
    )

    @model_validator(mode="after")
    def _sensor_below_nyquist(self) -> Self:
        nyquist = 0.5 * self.sample_rate
        if not self.sensor.bandwidth < nyquist:
            raise ValidationError.from_exception_data(
                type(self).__name__,
                [
                    {
                        "type": PydanticCustomError(
                            "nyquist",
                            f"{self.sensor.bandwidth:g} Hz is not below half the sample rate "
                            f"({nyquist:g} Hz): the sampled chain cannot have it; expected a "
                            "lower bandwidth or a higher sample_rate",
                        ),
                        "loc": ("sensor", "bandwidth"),
                        "input": self.sensor.bandwidth,
                    }
                ],
            )
        return self

    def capabilities(self) -> frozenset[str]:
        extra = {"camera"} if self.camera is not None else set()
        if self.rotation_stage.enabled:
            extra.add("rotation")
        return self.KIND_CAPABILITIES | extra

    def settable(self) -> dict[str, tuple[float, float]]:
        return {"tip_friction": self.pusher.tip_friction_range}

    def tip_friction(self) -> float | None:
        return self.pusher.tip_friction

    def sensor_facts(self) -> SensorFacts:
        return _facts(self.sample_rate, self.sensor, self.pusher.stiffness)

    def with_settings(self, settings: dict[str, float]) -> Self:
        if not settings:
            return self
        pusher = self.pusher.model_copy(update=settings)
        return self.model_copy(update={"pusher": pusher})


# ------------------------------------------------------------------------ PI controller


class PiControllerSpec(SpecModel):
    """How to reach a PI GCS2 controller: over ``tcp`` (``host``, ``port``) or ``serial``
    (``device``, a port name or a pyserial URL, at ``baudrate``); ``timeout`` (s) for
    each answer. ``servo_rate`` (Hz) is the controller's servo cycle, which its data
    recorder divides down to the profile's ``sample_rate``. ``pipython_tcp`` and
    ``pipython_serial`` reach it the same ways through PI's own pipython, which the lab
    installs itself (``GCSDevice(model)``); micropush still speaks the GCS lines."""

    interface: Literal["tcp", "serial", "pipython_tcp", "pipython_serial"] = "tcp"
    model: str = "E-727"
    host: str = "127.0.0.1"
    port: Annotated[int, Field(ge=1, le=65535)] = 50000
    device: str = "/dev/ttyUSB0"
    baudrate: Annotated[int, Field(gt=0)] = 115200
    timeout: PositiveTime = written("1 s")
    servo_rate: PositiveFrequency = written("10 kHz")


class PiAxesSpec(SpecModel):
    """The controller's axis identifiers that move the pusher along x and y; the closed
    loop's ``time_constant`` (s, what the stage's data sheet or a step response states)
    and the ``on_target_window`` (m) within which a move has arrived."""

    x: str = "1"
    y: str = "2"
    time_constant: PositiveTime = written("1 ms")
    on_target_window: PositiveLength = written("0.1 um")


class SimulatedSourceSpec(SourceSpec):
    """A simulated force sensor for a rig whose stages are real: a cantilever and the
    experiment's scene on the host, its tip following the stage positions the
    controller records (and a camera over the scene). Until a lab's sensor is wired in,
    this is where force comes from; every field means what it means in a simulated
    profile."""

    kind: Literal["simulated"] = "simulated"
    pusher: PusherSpec = Field(default_factory=PusherSpec)
    sensor: SensorSpec = Field(default_factory=SensorSpec)
    contacts: ContactsSpec = Field(default_factory=ContactsSpec)
    camera: CameraSpec | None = Field(default_factory=CameraSpec)

    def sensor_facts(self, sample_rate_Hz: float) -> SensorFacts:
        return _facts(sample_rate_Hz, self.sensor, self.pusher.stiffness)

    def capabilities(self) -> frozenset[str]:
        return frozenset({"force", "camera"} if self.camera is not None else {"force"})

    def frame_rate_Hz(self) -> float | None:
        return None if self.camera is None else float(self.camera.frame_rate)

    def settable(self) -> dict[str, tuple[float, float]]:
        return {"tip_friction": self.pusher.tip_friction_range}

    def tip_friction(self) -> float | None:
        return self.pusher.tip_friction

    def with_settings(self, settings: dict[str, float]) -> Self:
        if not settings:
            return self
        return self.model_copy(update={"pusher": self.pusher.model_copy(update=settings)})

    def simulated_profile(self, name: str, sample_rate_Hz: float) -> SimulatedProfileSpec:
        """The simulated profile the source's world, sensor and camera are built from:
        its cantilever, sensor, contacts and camera at the rig's rate."""
        data = {
            "name": name,
            "kind": "simulated",
            "sample_rate": sample_rate_Hz,
            "guard": {"site": "host", "latency": 0.0, "link_latency": 0.0},
            "pusher": self.pusher.model_dump(),
            "sensor": self.sensor.model_dump(),
            "contacts": self.contacts.model_dump(),
            "camera": None if self.camera is None else self.camera.model_dump(),
        }
        return SimulatedProfileSpec.model_validate(data, context={"si": True})


def _source_of_its_kind(value: Any, handler: ValidatorFunctionWrapHandler) -> SourceSpec:
    """A ``force:`` section validated by the spec model of the source it names."""
    if isinstance(value, dict):
        kind = value.get("kind", "simulated")
        entry = source_kind(kind) if isinstance(kind, str) else None
        if entry is None:
            known = ", ".join(sorted(source_kinds()))
            raise PydanticCustomError(
                "source_kind", f"unknown source kind {kind!r}; expected one of: {known}"
            )
        return entry.profile_spec().model_validate(value)
    validated: SourceSpec = handler(value)
    return validated


class PiProfileSpec(ProfileSpec):
    """PI piezo stages driven over GCS2; guarded moves stop on the host.

    The controller records both axes' actual positions at ``sample_rate`` (its data
    recorder); ``force`` says where the force comes from.
    """

    kind: Literal["pi"]
    controller: PiControllerSpec = Field(default_factory=PiControllerSpec)
    axes: PiAxesSpec = Field(default_factory=PiAxesSpec)
    force: Annotated[SourceSpec, WrapValidator(_source_of_its_kind)] = Field(
        default_factory=SimulatedSourceSpec
    )
    guard: GuardSpec = Field(default_factory=lambda: GuardSpec(site="host"))

    KIND_CAPABILITIES: ClassVar[frozenset[str]] = frozenset({"stage", "force", "streaming"})

    @model_validator(mode="after")
    def _recorder_divides_the_servo_rate(self) -> Self:
        divider = self.controller.servo_rate / self.sample_rate
        nyquist = 0.5 * self.sample_rate
        problems: list[tuple[tuple[str, ...], str, float]] = []
        if abs(divider - round(divider)) > 1e-9 * divider or round(divider) < 1:
            problems.append(
                (
                    ("sample_rate",),
                    f"the data recorder records every n-th servo cycle of "
                    f"{self.controller.servo_rate:g} Hz; expected {self.controller.servo_rate:g} "
                    f"Hz divided by a whole number, got {self.sample_rate:g} Hz",
                    self.sample_rate,
                )
            )
        bandwidth = self.force.sensor_facts(self.sample_rate).bandwidth_Hz
        if not bandwidth < nyquist:
            where = ("force", "sensor", "bandwidth")
            problems.append(
                (
                    where if isinstance(self.force, SimulatedSourceSpec) else ("force",),
                    f"{bandwidth:g} Hz is not below half the sample rate "
                    f"({nyquist:g} Hz): the sampled chain cannot have it; expected a lower "
                    "bandwidth or a higher sample_rate",
                    bandwidth,
                )
            )
        if problems:
            raise ValidationError.from_exception_data(
                type(self).__name__,
                [
                    {"type": PydanticCustomError("recorder", text), "loc": loc, "input": value}
                    for loc, text, value in problems
                ],
            )
        return self

    def capabilities(self) -> frozenset[str]:
        return self.KIND_CAPABILITIES | self.force.capabilities()

    def link(self) -> str:
        c = self.controller
        via = " (pipython)" if c.interface.startswith("pipython") else ""
        if c.interface.endswith("tcp"):
            return f"GCS2 over tcp {c.host}:{c.port}{via}"
        return f"GCS2 over serial {c.device} at {c.baudrate} baud{via}"

    def settable(self) -> dict[str, tuple[float, float]]:
        return self.force.settable()

    def tip_friction(self) -> float | None:
        return self.force.tip_friction()

    def sensor_facts(self) -> SensorFacts:
        return self.force.sensor_facts(self.sample_rate)

    def with_settings(self, settings: dict[str, float]) -> Self:
        if not settings:
            return self
        return self.model_copy(update={"force": self.force.with_settings(settings)})


# ---------------------------------------------------------------------- realtime target


class CanSpec(SpecModel):
    """The CAN link to a realtime target: python-can ``interface`` and ``channel``,
    ``bitrate`` (bit/s) and the message database (a DBC file; the built-in one unless
    a path is given). ``host`` and ``port`` are the server of the ``socketcand``
    interface (CAN over TCP) and are refused for other interfaces, since python-can
    would silently ignore them."""

    interface: str = "virtual"
    channel: str = "micropush"
    bitrate: Annotated[int, Field(gt=0, le=8_000_000)] = 1_000_000
    host: str | None = None
    port: Annotated[int, Field(ge=1, le=65535)] | None = None
    dbc: str = "micropush_rt.dbc"

    @model_validator(mode="after")
    def _server_only_for_socketcand(self) -> Self:
        given = [f for f in ("host", "port") if getattr(self, f) is not None]
        if self.interface == "socketcand":
            missing = [f for f in ("host", "port") if getattr(self, f) is None]
            if missing:
                raise PydanticCustomError(
                    "can",
                    "the socketcand interface needs host and port; missing: {m}",
                    {"m": ", ".join(missing)},
                )
        elif given:
            raise PydanticCustomError(
                "can",
                "{f} is for interface socketcand; interface {i!r} takes none",
                {"f": " and ".join(given), "i": self.interface},
            )
        return self


class HeartbeatSpec(SpecModel):
    """Heartbeats both ways: each side sends one every ``period`` (s); a side that hears
    none for ``timeout`` (s) stops: the target stops motion, the host aborts the run."""

    period: PositiveTime = written("5 ms")
    timeout: PositiveTime = written("15 ms")

    @model_validator(mode="after")
    def _timeout_spans_periods(self) -> Self:
        if not self.timeout >= 2 * self.period:
            raise PydanticCustomError(
                "heartbeat",
                "timeout {t:g} ms is under two periods ({p:g} ms): one late frame would "
                "stop the rig; expected at least {m:g} ms",
                {"t": self.timeout * 1e3, "p": self.period * 1e3, "m": 2e3 * self.period},
            )
        return self


class RtSensorSpec(SpecModel):
    """What the target's force chain states about itself (the detectors' levels and the
    host's checks follow it): RMS noise (N), bandwidth (Hz), the cantilever's stiffness
    (N/m) and the zero's drift density (N/√s)."""

    noise_rms: Annotated[Force, Field(gt=0)] = written("0.05 uN")
    bandwidth: PositiveFrequency = written("400 Hz")
    stiffness: PositiveStiffness = written("8 N/m")
    offset_drift: Annotated[ForceNoiseDensity, Field(ge=0)] = written("0.01 uN/s**0.5")


class RtVisionSpec(SpecModel):
    """A vision system that puts its pose estimates of the part on the same bus, at
    ``frame_rate`` (Hz)."""

    frame_rate: PositiveFrequency = written("30 Hz")


class RtProfileSpec(ProfileSpec):
    """A dSPACE-like realtime target over CAN; its fast loop runs the guards.

    ``experiment_settings`` lists the physical settings (with their ranges) the target
    accepts from an experiment (``settings:``); it refuses any other.
    """

    kind: Literal["rt"]
    sample_rate: PositiveFrequency = written("1 kHz")
    guard: GuardSpec = written({"site": "device", "latency": "1 ms"})
    can: CanSpec = Field(default_factory=CanSpec)
    heartbeat: HeartbeatSpec = Field(default_factory=HeartbeatSpec)
    sensor: RtSensorSpec = Field(default_factory=RtSensorSpec)
    vision: RtVisionSpec | None = None
    connect_timeout: PositiveTime = written("2 s")
    experiment_settings: dict[
        Literal["tip_friction"],
        tuple[
            Annotated[float, Field(ge=0, allow_inf_nan=False)],
            Annotated[float, Field(ge=0, allow_inf_nan=False)],
        ],
    ] = Field(default_factory=dict)

    KIND_CAPABILITIES: ClassVar[frozenset[str]] = frozenset(
        {"stage", "force", "streaming", "device_guard"}
    )

    def capabilities(self) -> frozenset[str]:
        extra = {"camera"} if self.vision is not None else set()
        return self.KIND_CAPABILITIES | extra

    _given: dict[str, float] = PrivateAttr(default_factory=dict)

    def settable(self) -> dict[str, tuple[float, float]]:
        return {str(name): bounds for name, bounds in self.experiment_settings.items()}

    def sensor_facts(self) -> SensorFacts:
        return _facts(self.sample_rate, self.sensor, self.sensor.stiffness)

    def with_settings(self, settings: dict[str, float]) -> Self:
        refused = sorted(set(settings) - set(self.experiment_settings))
        if refused:
            raise ValueError(f"profile {self.name!r} takes no settings: {refused}")
        copy = self.model_copy()
        copy._given = dict(settings)
        return copy

    @property
    def given_settings(self) -> dict[str, float]:
        """The experiment's settings the host sends the target before a run starts."""
        return dict(self._given)

    def link(self) -> str:
        c = self.can
        at = f" {c.host}:{c.port}" if c.host is not None else ""
        return f"CAN over {c.interface}{at} channel {c.channel}"
