"""The safety supervisor: force and travel limits that hold whatever a macro asks."""

from __future__ import annotations

from dataclasses import dataclass

from micropush.errors import SafetyViolation
from micropush.signals.threshold import ThresholdDetector


@dataclass(frozen=True)
class Limits:
    """Force limit (N) and travel box (m) in force for a run."""

    force: float
    x: tuple[float, float]
    y: tuple[float, float]


class Supervisor:
    """Checks every motion target against the travel box and every block against the
    force limit. A violation stops motion and aborts the run."""

    def __init__(self, limits: Limits) -> None:
        self.limits = limits
        self.force_detector = ThresholdDetector("safety", "force_limit", limits.force, rearm=0.9)

    def check_target(self, target: tuple[float, float]) -> None:
        """Raise :class:`SafetyViolation` if ``target`` (m) lies outside the travel box."""
        for axis, value, (lo, hi) in (
            ("x", target[0], self.limits.x),
            ("y", target[1], self.limits.y),
        ):
            if not lo <= value <= hi:
                raise SafetyViolation(
                    f"travel limit: {axis} target {value * 1e6:.1f} um is outside "
                    f"[{lo * 1e6:.1f}, {hi * 1e6:.1f}] um"
                )
