"""Where a rig whose stages are real gets its force readings and camera frames: a source.

A PI profile's ``force:`` section names a source by ``kind`` and is validated by that
kind's spec model. The built-in kind, ``simulated``, is a simulated cantilever (and
camera) whose tip follows the stage positions the controller records
(:class:`micropush.spec.profile.SimulatedSourceSpec`). A lab plugs in its own DAQ or
camera with a package that registers an entry point in the group ``micropush.sources``:
the entry's name is the kind, its value an object (or module) with ``profile_spec`` (a
subclass of :class:`SourceSpec` whose ``kind`` is that name) and ``source`` (called as
``source(spec, sample_rate_Hz=..., experiment=..., seed=..., truth=...)``, it returns an
object with the :class:`~micropush.hardware.protocols.ForceSource` capability).

This is the one table of source kinds: the spec model of each and the name of what
builds it, imported only when asked for (:func:`source_kind`); the hardware layer builds
sources from it (:func:`micropush.hardware.sources.make_source`).
"""

from __future__ import annotations

import importlib
import importlib.metadata
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from typing import Any, Self

from micropush.errors import ConfigError, Issue
from micropush.facts import SensorFacts
from micropush.spec.base import SpecModel

__all__ = [
    "BUILTIN_SOURCES",
    "SOURCE_ENTRY_POINT_GROUP",
    "SourceKind",
    "SourceSpec",
    "source_kind",
    "source_kinds",
]

#: The entry-point group third-party sources register in.
SOURCE_ENTRY_POINT_GROUP = "micropush.sources"


class SourceSpec(SpecModel):
    """What every source's spec has: its ``kind``. A source states its force chain's
    facts (:meth:`sensor_facts`) and says whether it gives camera frames."""

    kind: str

    def sensor_facts(self, sample_rate_Hz: float) -> SensorFacts:
        """The force chain's facts at the rig's ``sample_rate_Hz`` (Hz)."""
        raise ConfigError(
            Issue("<profile>", 1, 1, "force", f"source {self.kind!r} states no force chain")
        )

    def capabilities(self) -> frozenset[str]:
        """What the source gives the rig: ``force``, and ``camera`` with frames."""
        return frozenset({"force"})

    def frame_rate_Hz(self) -> float | None:
        """The camera's frame rate (Hz), or None without a camera."""
        return None

    def settable(self) -> dict[str, tuple[float, float]]:
        """The settings an experiment may give the source, with their ranges."""
        return {}

    def tip_friction(self) -> float | None:
        """The tip/part friction coefficient the source states, if it states one."""
        return None

    def with_settings(self, settings: dict[str, float]) -> Self:
        """This source with an experiment's ``settings`` in place."""
        if settings:
            raise ValueError(f"source {self.kind!r} takes no settings: {sorted(settings)}")
        return self


@dataclass(frozen=True)
class SourceKind:
    """One source kind: its spec model and what builds it, as ``"module:attribute"``
    names or the objects themselves (an entry point's)."""

    kind: str
    spec: str | type[SourceSpec]
    factory: str | Callable[..., Any]
    origin: str = "micropush"

    @staticmethod
    def _load(what: str | Any) -> Any:
        if not isinstance(what, str):
            return what
        module, _, attr = what.partition(":")
        return getattr(importlib.import_module(module), attr)

    def profile_spec(self) -> type[SourceSpec]:
        """The spec model of this kind's ``force:`` sections."""
        model: type[SourceSpec] = self._load(self.spec)
        return model

    def build(self) -> Callable[..., Any]:
        """What builds a source of this kind."""
        factory: Callable[..., Any] = self._load(self.factory)
        return factory


#: The source kinds micropush itself knows.
BUILTIN_SOURCES: dict[str, SourceKind] = {
    "simulated": SourceKind(
        "simulated",
        "micropush.spec.profile:SimulatedSourceSpec",
        "micropush.hardware.sim.follower:FollowingSimulation",
    ),
}


@cache
def source_kinds() -> dict[str, SourceKind]:
    """Every known source kind: the built-ins, then those of installed entry points
    (which may not replace a built-in kind)."""
    found = dict(BUILTIN_SOURCES)
    for ep in importlib.metadata.entry_points(group=SOURCE_ENTRY_POINT_GROUP):
        if ep.name in found:
            continue
        obj = ep.load()
        spec, factory = getattr(obj, "profile_spec", None), getattr(obj, "source", None)
        if spec is None or factory is None:
            raise ConfigError(
                Issue(
                    "<entry point>",
                    1,
                    1,
                    ep.name,
                    f"entry point {ep.name!r} = {ep.value!r} in group "
                    f"{SOURCE_ENTRY_POINT_GROUP!r}: a source needs 'profile_spec' and 'source'",
                )
            )
        found[ep.name] = SourceKind(ep.name, spec, factory, origin=ep.value)
    return found


def source_kind(kind: str) -> SourceKind | None:
    """The source kind called ``kind``, or None if none is known."""
    return source_kinds().get(kind)
