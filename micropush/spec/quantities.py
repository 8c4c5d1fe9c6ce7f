"""Composite quantity types shared by the spec models: points, ranges, scalars.

All lengths are in metres after validation (see :mod:`micropush.units`).
"""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import AfterValidator, Field, PlainValidator, ValidationInfo, WithJsonSchema
from pydantic_core import PydanticCustomError

from micropush.units import Length

__all__ = [
    "NonNegativeLength",
    "Point2",
    "PositiveLength",
    "Range",
    "Scalar",
]

#: A point ``[x, y]`` in the plane, e.g. ``["-250 um", "0 um"]``; metres.
Point2 = Annotated[
    tuple[Length, Length], Field(description='A point [x, y], e.g. ["0 um", "-600 um"]')
]

PositiveLength = Annotated[Length, Field(gt=0)]
NonNegativeLength = Annotated[Length, Field(ge=0)]


def _ordered(value: tuple[float, float]) -> tuple[float, float]:
    if not value[0] < value[1]:
        raise PydanticCustomError("range", "expected [min, max] with min < max")
    return value


#: An interval ``[min, max]`` of lengths with min < max; metres.
Range = Annotated[
    tuple[Length, Length],
    AfterValidator(_ordered),
    Field(description='An interval [min, max], e.g. ["-5 mm", "5 mm"]'),
]


def _scalar(value: object, info: ValidationInfo) -> str | float:
    if isinstance(value, str):
        return value
    if isinstance(value, int | float) and not isinstance(value, bool):
        try:
            number = float(value)
        except OverflowError:
            raise PydanticCustomError("scalar", "expected a number of at most 1e308") from None
        if not math.isfinite(number):
            raise PydanticCustomError("scalar", "expected a finite number")
        return number
    raise PydanticCustomError("scalar", "expected a string or a number")


#: A parameter value: a quantity string like ``"300 um"``, a name, or a plain number.
Scalar = Annotated[
    str | float,
    PlainValidator(_scalar),
    WithJsonSchema({"type": ["string", "number"], "description": "A parameter value"}),
]
