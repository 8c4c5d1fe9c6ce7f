"""Pieces the drivers' devices share: a named device of a rig, and a force sensor that
states its facts (the detectors' levels follow them)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["ForceFacts", "RigDevice", "StatedForceSensor"]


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


@dataclass(frozen=True)
class ForceFacts:
    """What a force chain states: sample rate (Hz), RMS noise (N), bandwidth (Hz), the
    cantilever's stiffness (N/m) and the zero's drift density (N/sqrt(s))."""

    sample_rate_Hz: float
    noise_rms_N: float
    bandwidth_Hz: float
    stiffness_N_per_m: float
    drift_N_per_sqrt_s: float


class StatedForceSensor(RigDevice):
    """The :class:`~micropush.hardware.protocols.ForceSensor` capability from stated facts."""

    def __init__(self, rig: Any, name: str, facts: ForceFacts, identity: str) -> None:
        super().__init__(rig, name)
        self._facts = facts
        self._identity = identity

    def identify(self) -> str:
        return self._identity

    @property
    def sample_rate_Hz(self) -> float:
        return self._facts.sample_rate_Hz

    @property
    def noise_rms_N(self) -> float:
        return self._facts.noise_rms_N

    @property
    def bandwidth_Hz(self) -> float:
        return self._facts.bandwidth_Hz

    @property
    def stiffness_N_per_m(self) -> float:
        return self._facts.stiffness_N_per_m

    @property
    def drift_N_per_sqrt_s(self) -> float:
        return self._facts.drift_N_per_sqrt_s
