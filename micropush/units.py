"""Quantities with units: one pint registry, and YAML strings → SI floats.

YAML files write physical quantities as strings with a unit (``"500 um"``,
``"2.2 uN"``, ``"30 deg"``). They are converted once, at load time, to plain
floats in SI units (m, N, s, rad, Hz, V and their products); nothing past the
loader handles units. A bare number where a dimension is expected is refused,
because a silent unit guess (µm or m?) is exactly the error this guards against.

The pydantic types at the bottom (:data:`Length`, :data:`Force`, ...) do the
conversion inside the spec models. Their JSON schema is a string with an example.
Plain floats are accepted only when validation runs with :data:`SI_CONTEXT`
(``Model.model_validate(data, context=SI_CONTEXT)``), for specs built in Python
from values that are already SI, e.g. a re-read ``model_dump()``.
"""

from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass
from typing import Annotated, Any, Literal, cast

import pint
from pydantic import PlainSerializer, PlainValidator, ValidationInfo, WithJsonSchema
from pydantic_core import PydanticCustomError

from micropush.errors import MicropushError

__all__ = [
    "DIMENSIONS",
    "SI_CONTEXT",
    "Acceleration",
    "Angle",
    "Dimension",
    "Force",
    "ForceNoiseDensity",
    "Frequency",
    "Length",
    "Sensitivity",
    "Stiffness",
    "Time",
    "UnitError",
    "Velocity",
    "Voltage",
    "parse_quantity",
    "to_si",
    "ureg",
]

#: The package's one unit registry; quantities from different registries do not mix.
ureg: pint.UnitRegistry = pint.UnitRegistry()

#: Validation context under which plain numbers are taken as already in SI units.
SI_CONTEXT: dict[str, bool] = {"si": True}

Dimension = Literal[
    "length",
    "force",
    "time",
    "frequency",
    "velocity",
    "acceleration",
    "angle",
    "stiffness",
    "sensitivity",
    "voltage",
    "force_noise_density",
]


@dataclass(frozen=True)
class _Kind:
    """What one dimension is called, its SI unit, and an example for messages."""

    noun: str
    si: str
    example: str


DIMENSIONS: dict[str, _Kind] = {
    "length": _Kind("a length", "m", "500 um"),
    "force": _Kind("a force", "N", "2 uN"),
    "time": _Kind("a time", "s", "20 ms"),
    "frequency": _Kind("a frequency", "Hz", "10 kHz"),
    "velocity": _Kind("a velocity", "m/s", "0.2 mm/s"),
    "acceleration": _Kind("an acceleration", "m/s**2", "1 m/s**2"),
    "angle": _Kind("an angle", "rad", "30 deg"),
    "stiffness": _Kind("a stiffness", "N/m", "8 N/m"),
    "sensitivity": _Kind("a sensitivity", "V/N", "0.27 V/uN"),
    "voltage": _Kind("a voltage", "V", "10 V"),
    "force_noise_density": _Kind("a force noise density", "N/s**0.5", "0.01 uN/s**0.5"),
}

#: Base unit names accepted as angles (pint treats angles as dimensionless).
_ANGLE_UNITS = frozenset({"radian", "degree", "arcminute", "arcsecond", "turn", "revolution"})

_SQRT = re.compile(r"sqrt\(\s*([^()]+?)\s*\)")
#: A number (or a parenthesised number) raised to a power: ``9**9**9 uN`` would be
#: evaluated exactly, for ever; units may be raised to powers, numbers may not.
_NUMERIC_POWER = re.compile(r"(\d|\.|\(\s*[-+\d.eE\s*/]*\))\s*(\*\*|\^)")
#: The longest quantity text read: no setting a lab writes comes near it.
MAX_QUANTITY_CHARS = 100


class UnitError(MicropushError, ValueError):
    """A quantity string that is not of the expected dimension, or has no unit."""

    def __init__(self, message: str, field: str = "") -> None:
        self.message = message
        self.field = field
        super().__init__(f"{field}: {message}" if field else message)


def _dimensionality_of(kind: str) -> Any:
    return ureg.Quantity(1, DIMENSIONS[kind].si).dimensionality


def _describe(q: pint.Quantity) -> str:
    """Name the dimension of ``q`` for an error message ("a length", "a time" ...)."""
    if _is_angle(q):
        return DIMENSIONS["angle"].noun
    for kind in DIMENSIONS:
        if kind != "angle" and q.dimensionality == _dimensionality_of(kind):
            return DIMENSIONS[kind].noun
    if q.dimensionless:
        return "a plain number"
    return f'"{q.units:~}"'


def _is_angle(q: pint.Quantity) -> bool:
    names = list(q.unit_items())
    if not names or not q.dimensionless:
        return False
    for name, _power in names:
        _prefix, base, _suffix = ureg.parse_unit_name(name)[0]
        if base not in _ANGLE_UNITS:
            return False
    return True


def parse_quantity(value: object, dimension: Dimension) -> float:
    """Convert ``value`` (a string like ``"500 um"``) to a float in SI units.

    Raises :class:`UnitError` (without a field name) with a short message saying
    what was expected. Readings are remembered, refusals too: files repeat the same few
    quantities (a macro is bound again for each use, a parameter's value is tried
    against each dimension), and pint takes about half a millisecond a text.
    """
    if not isinstance(value, str):
        kind = DIMENSIONS[dimension]
        raise UnitError(f'expected {kind.noun} with a unit, e.g. "{kind.example}"')
    result = _convert(value, dimension)
    if isinstance(result, str):
        raise UnitError(result)
    return result


@functools.lru_cache(maxsize=4096)
def _read(value: str) -> pint.Quantity | str:
    """pint's reading of ``value``, or why there is none (to follow "expected ...")."""
    if len(value) > MAX_QUANTITY_CHARS:
        return f"; got {len(value)} characters"
    if _NUMERIC_POWER.search(value):
        return f'; "{value}" raises a number to a power'
    text = _SQRT.sub(r"(\1)**0.5", value.strip().replace("µ", "u").replace("μ", "u"))
    if not text:
        return ""
    try:
        q: pint.Quantity = ureg.Quantity(text)
    except Exception:  # pint raises many unrelated types on bad input
        return f'; cannot read "{value}"'
    if not isinstance(q, pint.Quantity) or q.unitless:
        return ""
    return q


@functools.lru_cache(maxsize=4096)
def _convert(value: str, dimension: Dimension) -> float | str:
    """``value`` in SI units as ``dimension``, or the message refusing it."""
    kind = DIMENSIONS[dimension]
    q = _read(value)
    if isinstance(q, str):
        return f'expected {kind.noun} with a unit, e.g. "{kind.example}"{q}'
    is_angle = _is_angle(q)
    if dimension == "angle" and is_angle:
        ok = True
    else:
        ok = not is_angle and q.dimensionality == _dimensionality_of(dimension)
    if not ok:
        return f'expected {kind.noun} (e.g. "{kind.example}"), got {_describe(q)}'
    magnitude = float(q.to(kind.si).magnitude)
    if not math.isfinite(magnitude):
        return f"expected a finite {kind.noun.split(' ', 1)[1]}"
    # Unit conversion multiplies by inexact factors (100 um -> 9.999999999999999e-05);
    # 15 significant digits drop that noise and keep everything a user can write.
    return float(f"{magnitude:.15g}")


def to_si(text: object, dimension: Dimension, field: str = "") -> float:
    """Convert a quantity string to SI; errors name ``field`` and the expected unit.

    >>> to_si("500 um", "length", "width")
    0.0005
    """
    try:
        return parse_quantity(text, dimension)
    except UnitError as e:
        raise UnitError(e.message, field) from None


def _validator(dimension: Dimension) -> PlainValidator:
    def validate(value: object, info: ValidationInfo) -> float:
        context = info.context or {}
        numeric = isinstance(value, int | float) and not isinstance(value, bool)
        if context.get("si") and numeric:
            return float(cast(float, value))
        if isinstance(value, str) and value.startswith("$"):
            raise PydanticCustomError(
                "parameter", "unknown parameter {name}", {"name": repr(value[1:])}
            )
        try:
            return parse_quantity(value, dimension)
        except UnitError as e:
            raise PydanticCustomError("quantity", e.message) from None

    return PlainValidator(validate)


def _schema(dimension: Dimension, description: str) -> WithJsonSchema:
    kind = DIMENSIONS[dimension]
    return WithJsonSchema(
        {
            "type": "string",
            "description": f"{description}, with a unit (stored in {kind.si})",
            "examples": [kind.example],
        }
    )


def _serializer(dimension: Dimension) -> PlainSerializer:
    si = DIMENSIONS[dimension].si
    return PlainSerializer(lambda v: f"{v!r} {si}", return_type=str, when_used="json")


Length = Annotated[
    float, _validator("length"), _serializer("length"), _schema("length", "A length")
]

Force = Annotated[float, _validator("force"), _serializer("force"), _schema("force", "A force")]

Time = Annotated[float, _validator("time"), _serializer("time"), _schema("time", "A duration")]

Frequency = Annotated[
    float,
    _validator("frequency"),
    _serializer("frequency"),
    _schema("frequency", "A frequency or rate"),
]

Velocity = Annotated[
    float, _validator("velocity"), _serializer("velocity"), _schema("velocity", "A speed")
]

Acceleration = Annotated[
    float,
    _validator("acceleration"),
    _serializer("acceleration"),
    _schema("acceleration", "An acceleration"),
]

Angle = Annotated[
    float, _validator("angle"), _serializer("angle"), _schema("angle", "An angle (deg or rad)")
]

Stiffness = Annotated[
    float, _validator("stiffness"), _serializer("stiffness"), _schema("stiffness", "A stiffness")
]

Sensitivity = Annotated[
    float,
    _validator("sensitivity"),
    _serializer("sensitivity"),
    _schema("sensitivity", "A sensor sensitivity, volts per force"),
]

Voltage = Annotated[
    float, _validator("voltage"), _serializer("voltage"), _schema("voltage", "A voltage")
]

ForceNoiseDensity = Annotated[
    float,
    _validator("force_noise_density"),
    _serializer("force_noise_density"),
    _schema("force_noise_density", "A force random walk, force per square root of time"),
]
