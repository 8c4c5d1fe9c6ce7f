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

from pydantic import Field, ValidationError, model_validator
from pydantic_core import InitErrorDetails, PydanticCustomError

from micropush.spec.base import SpecModel
from micropush.spec.detectors import DetectorSpec, default_detectors
from micropush.spec.limits import LimitsSpec
from micropush.spec.quantities import NonNegativeLength, Point2, PositiveLength, Range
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
    "PiControllerSpec",
    "PiProfileSpec",
    "ProfileSpec",
    "PusherSpec",
    "RotationStageSpec",
    "RtProfileSpec",
    "RunPolicySpec",
    "SensorSpec",
    "SimulatedProfileSpec",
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
    latency: NonNegativeTime = "0.1 ms"
    link_latency: NonNegativeTime = "1 ms"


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

    approach_tare: PositiveTime = "20 ms"
    positioning_speed: PositiveVelocity = "1 mm/s"
    move_timeout_factor: Annotated[float, Field(ge=1, allow_inf_nan=False)] = 2.0
    move_timeout_margin: NonNegativeTime = "1 s"
    fault_stall: PositiveTime = "10 ms"
    noise_warning: Annotated[float, Field(gt=1, allow_inf_nan=False)] = 3.0


class BaselineSpec(SpecModel):
    """Tracking of the sensor zero's drift between tares: the tared force is followed
    with a ``tau`` (s) low-pass while its ``gate`` (s) low-pass is within ``band`` (N) of
    the zero (at least four times the gate's noise at the last tare), and never further
    than ``limit`` (N) from the tare (see
    :class:`micropush.signals.baseline.BaselineTracker`)."""

    track: bool = True
    tau: Annotated[Time, Field(gt=0)] = "0.5 s"
    band: Annotated[Force, Field(gt=0)] = "0.15 uN"
    limit: Annotated[Force, Field(ge=0)] = "2 uN"
    gate: Annotated[Time, Field(gt=0)] = "5 ms"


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
    sample_rate: PositiveFrequency = "10 kHz"
    block: PositiveTime = "50 ms"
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

    @property
    def block_samples(self) -> int:
        """Samples per runtime block."""
        return max(1, round(self.block * self.sample_rate))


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

    stiffness: PositiveStiffness = "8 N/m"
    lateral_stiffness: PositiveStiffness = "80 N/m"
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

    sensitivity: Annotated[Sensitivity, Field(gt=0)] = "0.27 V/uN"
    noise_rms: Annotated[Force, Field(ge=0)] = "0.05 uN"
    bandwidth: PositiveFrequency = "2 kHz"
    adc_bits: Annotated[int, Field(ge=8, le=24)] = 16
    adc_range: Annotated[Voltage, Field(gt=0)] = "10 V"
    offset: Force = "0.3 uN"
    offset_drift: Annotated[ForceNoiseDensity, Field(ge=0)] = "0.01 uN/s**0.5"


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

    frame_rate: PositiveFrequency = "30 Hz"
    pixel_size: PositiveLength = "2 um"
    pixel_noise: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.3


class RotationStageSpec(SpecModel):
    """A rotation stage under the substrate, off unless ``enabled``: it turns the
    substrate, and the parts and walls on it, about ``axis`` (world, m) at ``speed``
    (rad/s; "10 deg/s"), in steps of ``resolution`` (rad), each turn off by a random
    error of RMS ``error`` (rad). The parts turn with the substrate as they rest on it;
    the pusher must touch nothing while it turns."""

    enabled: bool = False
    axis: Point2 = ("0 um", "0 um")
    speed: Annotated[Frequency, Field(gt=0)] = "10 deg/s"
    resolution: Annotated[Angle, Field(ge=0)] = "0.001 deg"
    error: Annotated[Angle, Field(ge=0)] = "0.002 deg"


class ContactsSpec(SpecModel):
    """Contacts between parts and obstacles: stiffness (N/m) and friction coefficient."""

    object_stiffness: PositiveStiffness = "50 N/m"
    object_friction: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.3


class FaultSpec(SpecModel):
    """A fault the simulated rig plays, to rehearse how a run handles it.

    ``no_connection``: the ``device`` does not answer when the rig opens. ``nan`` and
    ``stall`` (``device: force`` only): from run time ``at`` (s) on, every force reading
    is NaN, or the last reading repeated.
    """

    device: Literal["stage", "force", "camera"]
    kind: Literal["no_connection", "nan", "stall"]
    at: NonNegativeTime = "0 s"

    @model_validator(mode="after")
    def _sensor_faults_on_the_sensor(self) -> Self:
        if self.kind in ("nan", "stall") and self.device != "force":
            raise PydanticCustomError(
                "fault",
                "a {kind} fault is a force-sensor fault; expected device: force",
                {"kind": self.kind},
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

    KIND_CAPABILITIES: ClassVar[frozenset[str]] = frozenset({"stage", "force", "device_guard"})

    def capabilities(self) -> frozenset[str]:
        extra = {"camera"} if self.camera is not None else set()
        if self.rotation_stage.enabled:
            extra.add("rotation")
        return self.KIND_CAPABILITIES | extra

    def settable(self) -> dict[str, tuple[float, float]]:
        return {"tip_friction": self.pusher.tip_friction_range}

    def tip_friction(self) -> float | None:
        return self.pusher.tip_friction

    def with_settings(self, settings: dict[str, float]) -> Self:
        if not settings:
            return self
        pusher = self.pusher.model_copy(update=settings)
        return self.model_copy(update={"pusher": pusher})


# ------------------------------------------------------------------------ PI controller


class PiControllerSpec(SpecModel):
    """How to reach a PI GCS2 controller: over ``tcp`` (``host``, ``port``) or ``serial``
    (``device``, ``baudrate``); ``timeout`` (s) for each answer."""

    interface: Literal["tcp", "serial"] = "tcp"
    host: str = "127.0.0.1"
    port: Annotated[int, Field(ge=1, le=65535)] = 50000
    device: str = "/dev/ttyUSB0"
    baudrate: Annotated[int, Field(gt=0)] = 115200
    timeout: PositiveTime = "1 s"


class PiAxesSpec(SpecModel):
    """The controller's axis identifiers that move the pusher along x and y."""

    x: str = "1"
    y: str = "2"


class PiProfileSpec(ProfileSpec):
    """PI piezo stages driven over GCS2; guarded moves stop on the host."""

    kind: Literal["pi"]
    controller: PiControllerSpec = Field(default_factory=PiControllerSpec)
    axes: PiAxesSpec = Field(default_factory=PiAxesSpec)
    guard: GuardSpec = Field(default_factory=lambda: GuardSpec(site="host"))

    KIND_CAPABILITIES: ClassVar[frozenset[str]] = frozenset({"stage", "force"})


# ---------------------------------------------------------------------- realtime target


class CanSpec(SpecModel):
    """The CAN link to a realtime target: python-can ``interface`` and ``channel``,
    ``bitrate`` (bit/s) and the message database (a DBC file)."""

    interface: str = "virtual"
    channel: str = "micropush"
    bitrate: Annotated[int, Field(gt=0, le=8_000_000)] = 1_000_000
    dbc: str = "micropush_rt.dbc"


class RtProfileSpec(ProfileSpec):
    """A dSPACE-like realtime target over CAN; its fast loop runs the guards."""

    kind: Literal["rt"]
    can: CanSpec = Field(default_factory=CanSpec)

    KIND_CAPABILITIES: ClassVar[frozenset[str]] = frozenset({"stage", "force", "device_guard"})
