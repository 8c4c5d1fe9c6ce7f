"""Event detector configurations, told apart by ``kind``."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from micropush.spec.base import SpecModel
from micropush.units import Force

__all__ = ["DetectorSpec", "ThresholdDetectorSpec"]


class ThresholdDetectorSpec(SpecModel):
    """Fires ``event`` when the measured force rises above ``threshold`` (N)."""

    kind: Literal["threshold"] = "threshold"
    event: str = "contact"
    threshold: Annotated[Force, Field(ge=0)] = "0.5 uN"


#: Any detector configuration; one kind for now, more join the union later.
DetectorSpec = Annotated[ThresholdDetectorSpec, Field(discriminator="kind")]
