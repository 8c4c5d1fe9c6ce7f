"""The one base class of every spec model.

Specs are plain data describing the YAML contract. Unknown keys are errors (a typo
must never be silently ignored), defaults are validated like input, so a default
written as ``"500 um"`` is stored as ``0.0005`` (metres) like any value, and no plain
number may be infinite or NaN (``.inf`` in YAML): no setting of a lab is.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["SpecModel", "written"]


def written(value: object) -> Any:
    """A field's default as a YAML file would write it (``written("500 um")``): the model
    validates it like any given value, into the field's type (here 0.0005, metres). As
    pydantic's own ``Field``, it is typed ``Any`` for the type checker, which cannot know
    that a quantity's text becomes its SI float."""
    return Field(default=value)


class SpecModel(BaseModel):
    """Base of all spec models: no unknown keys, validated defaults, finite numbers,
    aliases on output."""

    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,
        validate_default=True,
        validate_by_name=True,
        validate_by_alias=True,
        serialize_by_alias=True,
    )
