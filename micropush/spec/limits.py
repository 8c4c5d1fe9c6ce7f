"""Safety limits that are always in force: maximum force (N) and stage travel (m)."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from micropush.spec.base import SpecModel, written
from micropush.spec.quantities import Range
from micropush.units import Force

__all__ = ["LimitsSpec", "TravelSpec"]


class TravelSpec(SpecModel):
    """Allowed pusher positions per axis, ``[min, max]`` in metres."""

    x: Range = written(("-5 mm", "5 mm"))
    y: Range = written(("-5 mm", "5 mm"))


class LimitsSpec(SpecModel):
    """The force limit (N) and travel box that no macro can override."""

    force: Annotated[Force, Field(gt=0)] = written("20 uN")
    travel: TravelSpec = Field(default_factory=TravelSpec)
