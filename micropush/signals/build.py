"""Detectors and detector banks built from their YAML specs (SI values after loading)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from micropush.facts import SensorFacts
from micropush.signals.bank import DetectorBank
from micropush.signals.baseline import BaselineTracker
from micropush.signals.detectors import DETECTOR_KINDS, Detector, ThresholdDetector

__all__ = ["baseline_tracker", "build_detectors", "detector_from_spec", "guard_bank"]


def detector_from_spec(name: str, spec: Any, sample_rate_Hz: float) -> Detector:
    """The detector a spec of :mod:`micropush.spec.detectors` describes (adaptive ones
    start from a quiet context until a bank adapts them)."""
    settings = spec.model_dump(exclude={"kind", "event"})
    if spec.kind == "threshold":
        return ThresholdDetector(
            name, spec.event, settings["threshold"], sample_rate_Hz=sample_rate_Hz
        )
    return DETECTOR_KINDS[spec.kind].detector(name, spec.event, sample_rate_Hz, **settings)


def build_detectors(specs: Mapping[str, Any], sample_rate_Hz: float) -> dict[str, Detector]:
    """Detectors by name from their specs."""
    return {name: detector_from_spec(name, s, sample_rate_Hz) for name, s in specs.items()}


def baseline_tracker(spec: Any, sample_rate_Hz: float) -> BaselineTracker | None:
    """The drift tracker a ``baseline:`` spec asks for, or None when it is off."""
    if not spec.track:
        return None
    return BaselineTracker(
        sample_rate_Hz, tau=spec.tau, band=spec.band, limit=spec.limit, gate=spec.gate
    )


def guard_bank(
    detectors: Mapping[str, Any],
    sample_rate_Hz: float,
    *,
    force_limit: float,
    fault_stall: float,
    baseline: Any,
    sensor: SensorFacts | None = None,
) -> DetectorBank:
    """The bank a guard runs: the named detectors, the force limit (N), the fault check
    (``fault_stall``, s) and the zero's drift tracking (a ``baseline:`` spec); the
    detectors follow ``sensor`` (the rig's stated force channel) with each tare and move."""
    return DetectorBank(
        list(build_detectors(detectors, sample_rate_Hz).values()),
        sample_rate_Hz,
        force_limit=force_limit,
        fault_stall=fault_stall,
        baseline=baseline_tracker(baseline, sample_rate_Hz),
        sensor=sensor,
    )
