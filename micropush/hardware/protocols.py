"""Device capabilities as small runtime-checkable protocols.

A device is whatever object has the members of the capabilities it claims; nothing has to
inherit from anything. The runtime asks for a capability with :func:`check_supports` and
gets a :class:`~micropush.errors.HardwareError` naming what is missing. Quantities are SI:
positions in m, speeds in m/s, times in s, rates in Hz.
"""

# Names carry their SI unit (sample_rate_Hz), capitals included.

from __future__ import annotations

import inspect
from typing import Protocol, runtime_checkable

from micropush.errors import HardwareError

__all__ = [
    "Clock",
    "ForceReadable",
    "FrameSource",
    "Movable",
    "Stoppable",
    "check_supports",
    "protocol_members",
]


@runtime_checkable
class Clock(Protocol):
    """A source of time."""

    def now(self) -> float:
        """Current time, s (virtual time in simulation, monotonic on hardware)."""
        ...


@runtime_checkable
class ForceReadable(Protocol):
    """A force sensor delivering samples at a fixed rate (how blocks are read is up to the
    runtime and the driver)."""

    @property
    def sample_rate_Hz(self) -> float:
        """Sample rate, Hz."""
        ...


@runtime_checkable
class Stoppable(Protocol):
    """Something that can be halted."""

    def stop(self) -> None:
        """Halt as soon as the device can."""
        ...


@runtime_checkable
class Movable(Protocol):
    """A planar positioner."""

    def move(self, target_xy: tuple[float, float], speed_m_per_s: float) -> None:
        """Start a straight-line move to ``target_xy`` (m) at ``speed_m_per_s`` (m/s)."""
        ...

    def stop(self) -> None:
        """Halt as soon as the device can."""
        ...

    def position(self) -> tuple[float, float]:
        """Current position as the device reports it, m."""
        ...

    def is_moving(self) -> bool:
        """Whether a move is under way."""
        ...


@runtime_checkable
class FrameSource(Protocol):
    """A camera."""

    @property
    def frame_rate_Hz(self) -> float:
        """Frame rate, Hz."""
        ...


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
        declared = getattr(protocol, name, None)
        if callable(declared) and not callable(getattr(obj, name)):
            missing.append(name)
    if missing:
        raise HardwareError(
            f"{obj!r} does not support {protocol.__name__}: missing {', '.join(missing)}"
        )
