"""Quantity strings → SI floats, and the pydantic quantity types."""

from __future__ import annotations

import math

import pytest
from pydantic import BaseModel, ValidationError

from micropush.units import (
    SI_CONTEXT,
    Angle,
    Force,
    ForceNoiseDensity,
    Length,
    UnitError,
    parse_quantity,
    to_si,
    ureg,
)


@pytest.mark.parametrize(
    ("text", "dimension", "expected"),
    [
        ("500 um", "length", 500e-6),
        ("100 um", "length", 100e-6),
        ("5 µm", "length", 5e-6),
        ("2.2 uN", "force", 2.2e-6),
        ("30 deg", "angle", math.radians(30)),
        ("0.5 rad", "angle", 0.5),
        ("0.2 mm/s", "velocity", 0.2e-3),
        ("8 N/m", "stiffness", 8.0),
        ("0.27 V/uN", "sensitivity", 0.27e6),
        ("10 kHz", "frequency", 1e4),
        ("0.12 Hz", "frequency", 0.12),
        ("20 ms", "time", 0.02),
        ("10 V", "voltage", 10.0),
        ("0.02 uN/s**0.5", "force_noise_density", 2e-8),
        ("0.02 uN/sqrt(s)", "force_noise_density", 2e-8),
    ],
)
def test_converts_to_si(text: str, dimension: str, expected: float) -> None:
    assert to_si(text, dimension, "f") == pytest.approx(expected, rel=1e-12)  # type: ignore[arg-type]


def test_conversion_noise_is_rounded_away() -> None:
    assert to_si("100 um", "length") == 1e-4


@pytest.mark.parametrize("value", ["500", 500, 500.0, "  "])
def test_bare_number_names_expected_unit(value: object) -> None:
    with pytest.raises(UnitError) as e:
        to_si(value, "length", "workpiece.thickness")
    assert str(e.value) == 'workpiece.thickness: expected a length with a unit, e.g. "500 um"'


def test_wrong_dimension_names_both() -> None:
    with pytest.raises(UnitError) as e:
        to_si("500 um", "force", "weight")
    assert e.value.message == 'expected a force (e.g. "2 uN"), got a length'
    assert e.value.field == "weight"


def test_angle_needs_an_angle_unit() -> None:
    with pytest.raises(UnitError, match="expected an angle"):
        to_si("30", "angle")
    with pytest.raises(UnitError, match="got an angle"):
        to_si("30 deg", "length")


def test_unparseable_and_non_finite() -> None:
    with pytest.raises(UnitError, match='cannot read "lots"'):
        to_si("lots", "length")
    with pytest.raises(UnitError, match="finite"):
        to_si("inf m", "length")


def test_one_registry() -> None:
    assert ureg.Quantity("1 um").to("m").magnitude == pytest.approx(1e-6)


class _M(BaseModel):
    x: Length
    f: Force = "1 uN"
    a: Angle = "0 deg"
    d: ForceNoiseDensity = "0.01 uN/s**0.5"


def test_pydantic_types_validate_to_si() -> None:
    m = _M.model_validate({"x": "2 mm", "a": "90 deg"})
    assert m.x == pytest.approx(2e-3)
    assert m.a == pytest.approx(math.pi / 2)


def test_pydantic_types_reject_bare_numbers_unless_si_context() -> None:
    with pytest.raises(ValidationError) as e:
        _M.model_validate({"x": 0.002})
    assert e.value.errors()[0]["msg"] == 'expected a length with a unit, e.g. "500 um"'
    assert _M.model_validate({"x": 0.002}, context=SI_CONTEXT).x == 0.002


def test_json_round_trip_and_schema() -> None:
    m = _M.model_validate({"x": "2 mm"})
    dumped = m.model_dump(mode="json")
    assert dumped["x"] == "0.002 m"
    assert _M.model_validate(dumped).x == pytest.approx(m.x)
    schema = _M.model_json_schema()["properties"]["x"]
    assert schema["type"] == "string"
    assert schema["examples"] == ["500 um"]
    assert "m" in schema["description"]


@pytest.mark.parametrize("text", ["9**9**9 uN", "2^99999999 uN", "(10)**99999 uN", "3 ** 4 uN"])
def test_a_number_raised_to_a_power_is_refused_at_once(text: str) -> None:
    with pytest.raises(UnitError, match="raises a number to a power"):
        parse_quantity(text, "force")


def test_units_may_still_be_raised_to_powers() -> None:
    assert parse_quantity("2 m/s**2", "acceleration") == 2.0
    assert parse_quantity("0.01 uN/sqrt(s)", "force_noise_density") == pytest.approx(1e-8)


def test_an_overlong_quantity_is_refused() -> None:
    with pytest.raises(UnitError, match="characters"):
        parse_quantity("1" + " " * 200 + "uN", "force")
