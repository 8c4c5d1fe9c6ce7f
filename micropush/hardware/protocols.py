"""The rig as the runtime sees it: a lifecycle, timestamped blocks, and small capabilities.

A rig is a tree of devices. The runtime opens it (every device connects; the failures of
all of them are reported together), reads timestamped blocks of samples from it, and uses
its devices through the capabilities below. A device is whatever object has the members of
the capabilities it claims; nothing has to inherit from anything. The runtime asks for a
capability with :func:`check_supports` and gets a :class:`~micropush.errors.HardwareError`
naming what is missing. Quantities are SI: positions in m, speeds in m/s, times in s,
rates in Hz, forces in N.

Capabilities (:data:`CAPABILITIES`, the names a profile and an experiment use):

``stage``
    :class:`Stage`: straight moves that return a :class:`~micropush.hardware.status.MoveStatus`,
    a stop, the position as the stage reports it.
``force``
    :class:`ForceSensor`: the sampled force, with its stated facts (noise, bandwidth, the
    cantilever's stiffness).
``camera``
    :class:`Camera`: frames with a pose estimate of the part.
``rotation``
    :class:`RotationStage`: a rotation stage under the substrate that turns it, and the
    parts resting on it, about a fixed axis.
``streaming``
    :class:`StreamingGuard`: the rig's guard runs streamed moves (a running move whose
    velocity or setpoint the host changes, under the armed guard; see
    :mod:`micropush.hardware.streams`). A host guard needs a :class:`StreamingStage`.
``device_guard``
    The rig's fast loop can end guarded moves itself, a stated number of samples after
    the event (a realtime target): its :class:`Guard` may run on the device. Without it,
    the guard runs on the host: it learns of an event at the end of the block it arrived
    in and commands the stop.

Every rig has a :class:`Guard`; where it runs is a fact the guard states (``site``).
"""

# Names carry their SI unit (sample_rate_Hz), capitals included.

from __future__ import annotations

import inspect
from collections.abc import Collection, Mapping
from types import TracebackType
from typing import Any, Literal, Protocol, Self, runtime_checkable

import numpy as np
import numpy.typing as npt

from micropush.errors import HardwareError
from micropush.facts import SensorFacts
from micropush.hardware.block import Frame, SampleBlock
from micropush.hardware.status import MoveStatus
from micropush.hardware.streams import MotionStream, StreamRequest

__all__ = [
    "CAPABILITIES",
    "Camera",
    "Device",
    "ForceSensor",
    "ForceSource",
    "Guard",
    "GuardSite",
    "Rig",
    "RotationStage",
    "Stage",
    "StreamingGuard",
    "StreamingStage",
    "check_supports",
    "protocol_members",
]

#: Capability names, in the order they are listed.
CAPABILITIES: tuple[str, ...] = (
    "stage",
    "force",
    "camera",
    "rotation",
    "streaming",
    "device_guard",
)


@runtime_checkable
class Device(Protocol):
    """Any device of a rig: it has a name, connects when the rig opens, and says who it
    is."""

    @property
    def name(self) -> str:
        """The device's name within its rig (``stage``, ``force`` ...)."""
        ...

    def connect(self) -> None:
        """Reach the device and check it answers; raises HardwareError otherwise."""
        ...

    def identify(self) -> str:
        """Who the device is, in a few words (a controller's ``*IDN?``, say)."""
        ...


@runtime_checkable
class Stage(Protocol):
    """A planar positioner."""

    def move(self, target_xy: tuple[float, float], speed_m_per_s: float) -> MoveStatus:
        """Start a straight move to ``target_xy`` (m) at ``speed_m_per_s`` (m/s)."""
        ...

    def stop(self) -> None:
        """Halt as soon as the device can (the move's status completes as ``stopped``)."""
        ...

    def position(self) -> tuple[float, float]:
        """The position as the stage reports it, m."""
        ...


@runtime_checkable
class StreamingStage(Protocol):
    """A stage that runs streamed moves (a host guard streams through it)."""

    def stream(self, request: StreamRequest) -> MotionStream:
        """Start a streamed move from where the stage is (see
        :mod:`micropush.hardware.streams`)."""
        ...


@runtime_checkable
class ForceSensor(Protocol):
    """The force-sensing cantilever, sampled at a fixed rate."""

    @property
    def facts(self) -> SensorFacts:
        """What the force chain states of itself: sample rate, RMS noise, bandwidth, the
        cantilever's stiffness, the zero's drift (the detectors follow them)."""
        ...


@runtime_checkable
class ForceSource(Protocol):
    """Force readings, and camera frames, for a rig whose stages are real: the source
    takes the stage positions the rig recorded and gives the readings of the same
    samples (a simulated cantilever following the stage, a lab's DAQ). A profile names
    its source (:mod:`micropush.spec.source`); :func:`micropush.hardware.sources.make_source`
    builds it."""

    @property
    def facts(self) -> SensorFacts:
        """What the force chain states of itself (see :class:`ForceSensor`)."""
        ...

    @property
    def frame_rate_Hz(self) -> float | None:
        """The camera's frame rate (Hz), or None when the source gives no frames."""
        ...

    @property
    def start_xy(self) -> tuple[float, float] | None:
        """Where the stage must be when the run starts (m): a simulated scene puts its
        tip there; None for a real sensor, which reads wherever the stage is."""
        ...

    def identify(self) -> str:
        """Who the source is, in a few words."""
        ...

    def step(
        self, first_sample: int, stage_xy_m: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float64], tuple[Frame, ...]]:
        """The force readings (N, not tared) of the samples whose stage positions (m,
        ``(n, 2)``) are given, the first being run-wide sample ``first_sample``, and the
        camera frames that fell among them."""
        ...


@runtime_checkable
class Camera(Protocol):
    """A top-view camera whose frames carry a pose estimate of the part."""

    @property
    def frame_rate_Hz(self) -> float:
        """Frame rate, Hz."""
        ...


@runtime_checkable
class RotationStage(Protocol):
    """A rotation stage under the substrate, turning it about a fixed axis."""

    @property
    def axis_xy(self) -> tuple[float, float]:
        """Where its axis meets the substrate (world, m)."""
        ...

    def angle(self) -> float:
        """The angle it reports, rad (counter-clockwise seen from above)."""
        ...

    def rotate(self, delta_rad: float) -> float:
        """Start turning by ``delta_rad``; returns how long the turn takes, s. Raises
        :class:`~micropush.errors.HardwareError` while the pusher touches a part."""
        ...


#: Where a guard runs: in the rig's fast loop, or on the host at the end of each block.
GuardSite = Literal["device", "host"]


@runtime_checkable
class Guard(Protocol):
    """Guarded moves: "move this way until one of these events, never above this force".

    Every rig has one, and it states where it runs (``site``): on the ``device`` (the
    rig's fast loop runs the detectors and stops the stage a stated latency after the
    event's sample) or on the ``host`` (a detector bank over each block the rig read
    stops the stage after the link's latency). Either way it watches every sample the rig
    delivers (:meth:`watch`, called by the rig's ``read``): the force limit and the sensor
    faults stop the stage at any time, between moves too.
    """

    @property
    def site(self) -> GuardSite:
        """``device`` or ``host``: where the guard runs."""
        ...

    @property
    def latency_s(self) -> float:
        """From an event to the stop command reaching the stage, s: from the event's
        sample on the device, from the end of the block it arrived in on the host."""
        ...

    def configure(
        self,
        detectors: Mapping[str, Any],
        *,
        force_limit_N: float,
        fault_stall_s: float,
        baseline: Any,
    ) -> None:
        """Load the detector settings (specs by name), the force limit and the zero's
        drift tracking."""
        ...

    def tare(self, offset_N: float, noise_N: float) -> None:
        """Take ``offset_N`` as the force zero from the next sample on; ``noise_N`` is the
        RMS noise the host measured over the tare, which the detectors' levels follow."""
        ...

    def move(
        self,
        target_xy: tuple[float, float],
        speed_m_per_s: float,
        until: Collection[str],
        max_force_N: float | None = None,
    ) -> MoveStatus:
        """Move as :meth:`Stage.move` does, and stop on the first event named in
        ``until``, the force limit or a fault; the status then carries that event. The
        detectors' times follow the move's force rate (stiffness x speed along the
        sensitive axis). With ``max_force_N``, the zeroed force reaching it is the move's
        ``pressed`` event."""
        ...

    def watch(self, block: SampleBlock) -> SampleBlock:
        """The block as the guard saw it: its events (in sample order, run-wide sample
        numbers) and the force zero it used at each sample; the rig's ``read`` passes
        every block through it."""
        ...


@runtime_checkable
class StreamingGuard(Protocol):
    """A guard that runs streamed moves (the ``streaming`` capability)."""

    def stream(self, request: StreamRequest) -> MotionStream:
        """Start a streamed move from where the stage is, ended by the request's events,
        the force limit and faults, as :meth:`Guard.move` is; the detectors are armed
        once, at its start, for the fastest force rate it can build (stiffness x
        ``max_speed``)."""
        ...


@runtime_checkable
class Rig(Protocol):
    """A rig: its devices, its lifecycle and its sample stream.

    ``open`` connects every device and raises one
    :class:`~micropush.errors.ConnectionFailed` naming each device that failed; ``close``
    stops motion and releases the devices, and may be called more than once. ``read(n)``
    returns the next ``n`` samples (waiting for them on hardware, stepping the world in
    simulation), as its guard saw them; ``time`` is the time of the last sample read, s.
    ``devices()`` names every device, each with an ``identify()`` (``micropush
    check-profile`` lists them).
    """

    @property
    def name(self) -> str: ...

    @property
    def sample_rate_Hz(self) -> float: ...

    @property
    def capabilities(self) -> frozenset[str]:
        """What the rig has (names of :data:`CAPABILITIES`)."""
        ...

    @property
    def stage(self) -> Stage: ...

    @property
    def force(self) -> ForceSensor: ...

    @property
    def guard(self) -> Guard: ...

    @property
    def camera(self) -> Camera | None: ...

    @property
    def rotation(self) -> RotationStage | None: ...

    @property
    def samples(self) -> int:
        """Samples read so far."""
        ...

    @property
    def time(self) -> float: ...

    def devices(self) -> Mapping[str, Device]:
        """The rig's devices by name."""
        ...

    def open(self) -> None: ...

    def close(self) -> None: ...

    def read(self, n: int) -> SampleBlock: ...

    def __enter__(self) -> Self: ...

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None: ...


# Names every Protocol class carries that are not capabilities.
_IGNORED = frozenset(
    {"_is_protocol", "_is_runtime_protocol", "__protocol_attrs__", "__non_callable_proto_members__"}
)


def protocol_members(protocol: type) -> frozenset[str]:
    """The member names a protocol class requires (its own and its protocol bases')."""
    if not getattr(protocol, "_is_protocol", False):
        raise TypeError(f"{protocol!r} is not a typing.Protocol class")
    names: set[str] = set()
    for base in protocol.__mro__:
        if base is object or base is Protocol or not getattr(base, "_is_protocol", False):
            continue
        candidates = set(base.__dict__) | set(inspect.get_annotations(base))
        names |= {
            n
            for n in candidates
            if n not in _IGNORED
            and not (n.startswith("__") and n.endswith("__"))
            and not n.startswith("_abc_")
        }
    return frozenset(names)


def check_supports(obj: object, protocol: type) -> None:
    """Check that ``obj`` has every member of ``protocol``; methods must be callable.

    Raises:
        HardwareError: ``"<obj> does not support <Protocol>: missing <names>"``.
        TypeError: ``protocol`` is not a Protocol class.
    """
    missing = []
    for name in sorted(protocol_members(protocol)):
        if not hasattr(obj, name):
            missing.append(name)
            continue
        declared = inspect.getattr_static(protocol, name, None)
        if inspect.isfunction(declared) and not callable(getattr(obj, name)):
            missing.append(name)
    if missing:
        raise HardwareError(
            f"{obj!r} does not support {protocol.__name__}: missing {', '.join(missing)}"
        )
