"""Pieces the drivers' devices share: a named device of a rig, and a force sensor that
states its facts (the detectors' levels follow them)."""

from __future__ import annotations

from typing import Any

from micropush.facts import SensorFacts

__all__ = ["RigDevice", "StatedForceSensor"]


class RigDevice:
    """A device of ``rig`` called ``name``; connecting it does nothing unless a subclass
    reaches something (a controller, a link)."""

    def __init__(self, rig: Any, name: str) -> None:
        self._rig = rig
        self._name = name

    @property
    def name(self) -> str:
        return self._name

    def connect(self) -> None:
        """Nothing of its own to reach."""

    def identify(self) -> str:
        """The device of its rig, by name (a driver's device that knows more says it)."""
        return f"{self._name} of rig {self._rig.name!r}"


class StatedForceSensor(RigDevice):
    """The :class:`~micropush.hardware.protocols.ForceSensor` capability from stated facts."""

    def __init__(self, rig: Any, name: str, facts: SensorFacts, identity: str) -> None:
        super().__init__(rig, name)
        self._facts = facts
        self._identity = identity

    def identify(self) -> str:
        return self._identity

    @property
    def facts(self) -> SensorFacts:
        return self._facts
