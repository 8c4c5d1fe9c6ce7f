"""Events: what detectors report and the state machines react to."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

EVENT_TYPES = (
    "contact",
    "loss_of_object",
    "obstacle",
    "break_away",
    "force_limit",
    "done",
    "distance",
    "timeout",
    "fault",
)


@dataclass(frozen=True)
class Event:
    """One event: its type, time (s), the detector that fired, its value (SI) and sample.

    ``sample`` is the index of the sample the event fell on within the block the
    detector was given; the runtime turns it into a run-wide sample number.
    """

    type: str
    t: float
    detector: str
    value: float
    sample: int

    def as_record(self) -> dict[str, Any]:
        return asdict(self)
