"""The profile kinds and their backends, imported only when a rig is built.

Like python-can's interface registry: a kind maps to two ``"module:attribute"`` names,
the spec model of its profiles and the rig class that drives it. Built-in kinds are
listed in :data:`BUILTIN`; a lab ships its own driver as a package that registers an
entry point in the group ``micropush.backends``: the entry's name is the kind, its
value an object (or a module) with ``profile_spec`` (a subclass of
:class:`micropush.spec.profile.ProfileSpec` whose ``kind`` is that name) and ``rig`` (the
rig class, called as ``rig(profile, experiment, seed, truth=sink)``).

A kind is *known* when it is listed here or by an entry point, and *installed* when its
driver module can be found. ``micropush validate`` and ``micropush run`` ask the same
questions, so they agree: a known kind whose driver is missing is refused by both.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import importlib.util
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING, Any

from micropush.errors import HardwareError
from micropush.hardware.protocols import (
    Camera,
    ForceSensor,
    Guard,
    Rig,
    RotationStage,
    Stage,
    StreamingGuard,
    protocol_members,
)

if TYPE_CHECKING:
    from micropush.spec.profile import ProfileSpec

__all__ = [
    "BUILTIN",
    "ENTRY_POINT_GROUP",
    "Backend",
    "backend",
    "backends",
    "check_rig",
    "kinds",
    "make_rig",
]

#: The entry-point group third-party backends register in.
ENTRY_POINT_GROUP = "micropush.backends"


@dataclass(frozen=True)
class Backend:
    """One kind: where its profile spec and its rig class live.

    ``spec`` and ``driver`` are ``"module:attribute"`` names, or the objects themselves
    (an entry point's backend).
    """

    kind: str
    spec: str | type
    driver: str | Callable[..., Any]
    origin: str = "micropush"

    def _load(self, what: str | Any) -> Any:
        if not isinstance(what, str):
            return what
        module, _, attr = what.partition(":")
        return getattr(importlib.import_module(module), attr)

    def profile_spec(self) -> type[ProfileSpec]:
        """The spec model of this kind's profiles."""
        spec: type[ProfileSpec] = self._load(self.spec)
        return spec

    @property
    def driver_module(self) -> str | None:
        """The driver's module name, when it is given by name."""
        return self.driver.partition(":")[0] if isinstance(self.driver, str) else None

    def installed(self) -> bool:
        """Whether the driver can be imported (found without importing it)."""
        module = self.driver_module
        if module is None:
            return True
        try:
            return importlib.util.find_spec(module) is not None
        except ModuleNotFoundError:
            return False

    def rig_class(self) -> Callable[..., Any]:
        """The rig class; raises HardwareError if the driver is not installed."""
        if not self.installed():
            raise HardwareError(
                f"no backend for profile kind {self.kind!r} is installed "
                f"(its driver {self.driver_module} is missing)"
            )
        return self._load(self.driver)


#: The kinds micropush itself knows.
BUILTIN: dict[str, Backend] = {
    "simulated": Backend(
        "simulated",
        "micropush.spec.profile:SimulatedProfileSpec",
        "micropush.hardware.sim.rig:SimulatedRig",
    ),
    "pi": Backend("pi", "micropush.spec.profile:PiProfileSpec", "micropush.hardware.pi.rig:PiRig"),
    "rt": Backend(
        "rt", "micropush.spec.profile:RtProfileSpec", "micropush.hardware.rt.rig:RtTargetRig"
    ),
}


def _from_entry_point(ep: importlib.metadata.EntryPoint) -> Backend:
    obj = ep.load()
    spec = getattr(obj, "profile_spec", None)
    rig = getattr(obj, "rig", None)
    if spec is None or rig is None:
        raise HardwareError(
            f"entry point {ep.name!r} = {ep.value!r} in group {ENTRY_POINT_GROUP!r}: "
            "a backend needs 'profile_spec' and 'rig'"
        )
    return Backend(ep.name, spec, rig, origin=ep.value)


@cache
def backends() -> dict[str, Backend]:
    """Every known kind: the built-ins, then those of installed entry points (which may
    not replace a built-in kind)."""
    found = dict(BUILTIN)
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        if ep.name not in found:
            found[ep.name] = _from_entry_point(ep)
    return found


def kinds() -> list[str]:
    """The known kinds, sorted."""
    return sorted(backends())


def backend(kind: str) -> Backend | None:
    """The backend of ``kind``, or None if the kind is unknown."""
    return backends().get(kind)


#: The device each capability names, with the protocol it must meet.
_CAPABILITY_DEVICES: dict[str, tuple[str, type]] = {
    "stage": ("stage", Stage),
    "force": ("force", ForceSensor),
    "camera": ("camera", Camera),
    "rotation": ("rotation", RotationStage),
    "streaming": ("guard", StreamingGuard),
}


def check_rig(rig: object, kind: str) -> Rig:
    """``rig`` as the :class:`~micropush.hardware.protocols.Rig` it claims to be: every
    member of the protocol, a guard that meets
    :class:`~micropush.hardware.protocols.Guard`, and a device meeting its protocol for
    each capability the rig states.

    Raises:
        HardwareError: one line naming the kind and everything the rig lacks.
    """
    lacks: list[str] = []
    members = sorted(protocol_members(Rig))
    lacks += [m for m in members if not hasattr(rig, m)]
    if not lacks:
        checked: Rig = rig  # type: ignore[assignment]  # members checked just above
        parts: list[tuple[str, object, type]] = [("guard", checked.guard, Guard)]
        parts += [
            (name, getattr(checked, name), proto)
            for cap, (name, proto) in _CAPABILITY_DEVICES.items()
            if cap in checked.capabilities
        ]
        for name, part, proto in parts:
            if part is None:
                lacks.append(f"{name} (None, though the rig states {name!r})")
                continue
            lacks += [
                f"{name}.{m}" for m in sorted(protocol_members(proto)) if not hasattr(part, m)
            ]
    if lacks:
        raise HardwareError(
            f"the rig of profile kind {kind!r} ({type(rig).__module__}.{type(rig).__name__}) "
            f"does not meet the Rig protocol: it lacks {', '.join(lacks)}"
        )
    return rig  # type: ignore[return-value]  # every member checked above


def make_rig(profile: Any, experiment: Any, seed: int, truth: Any = None) -> Rig:
    """The (not yet opened) rig for ``profile``, checked against the Rig protocol;
    ``truth`` receives the simulator's truth.

    Raises:
        HardwareError: the kind is unknown, its driver is not installed, or what it built
            does not meet the protocol (one line naming what it lacks).
    """
    entry = backend(profile.kind)
    if entry is None:
        raise HardwareError(
            f"profile {profile.name!r}: unknown kind {profile.kind!r} (kinds: {', '.join(kinds())})"
        )
    return check_rig(entry.rig_class()(profile, experiment, seed, truth=truth), profile.kind)
