"""Macros: reusable, parameterised state machines (``macros/*.yaml``).

Inside a macro's states, a value written as the string ``"$name"`` refers to the
parameter ``name``, or to the variable ``name`` (read when the state runs; see
:mod:`micropush.spec.machine`). A macro file is validated with every parameter at its default;
:meth:`MacroSpec.bind` substitutes given values and validates the result.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Annotated, Any, Self

from pydantic import (
    Field,
    ModelWrapValidatorHandler,
    PrivateAttr,
    SerializerFunctionWrapHandler,
    ValidationError,
    model_serializer,
    model_validator,
)
from pydantic_core import ErrorDetails, InitErrorDetails, PydanticCustomError

from micropush.errors import ConfigError, Issue
from micropush.spec.base import SpecModel
from micropush.spec.machine import (
    MachineSpec,
    StateSpec,
    check_machine,
    parameter_refs,
    substitute,
)
from micropush.spec.messages import Path, issues_without_marks
from micropush.spec.quantities import Scalar

__all__ = ["MacroSpec", "ParameterSpec", "parameter_refs", "substitute"]


class ParameterSpec(SpecModel):
    """A macro parameter: its default value, or an example if it has none, and what it
    means.

    A parameter without a ``default`` must be given in every ``with:`` that uses the
    macro; its ``example`` is the value the macro file is checked with at load.
    """

    default: Scalar | None = None
    example: Scalar | None = None
    description: str = ""

    @model_validator(mode="after")
    def _default_or_example(self) -> Self:
        if self.default is None and self.example is None:
            raise PydanticCustomError(
                "parameter",
                "a parameter needs a default, or, if every use must give it, an example "
                "(the value the macro is checked with at load)",
            )
        if self.default is not None and self.example is not None:
            raise PydanticCustomError(
                "parameter",
                "give a parameter a default or an example, not both (an example is for a "
                "parameter every use must give)",
            )
        return self

    @property
    def required(self) -> bool:
        """Whether every use must give the parameter (it has no default)."""
        return self.default is None

    @property
    def check_value(self) -> Scalar:
        """The value the macro is checked with at load: the default, else the example."""
        value = self.default if self.default is not None else self.example
        assert value is not None
        return value


def _as_init_error(err: ErrorDetails) -> InitErrorDetails:
    """Re-raisable form of a reported error, keeping its type, message and context."""
    ctx = err.get("ctx")
    return {
        "type": PydanticCustomError(
            err["type"], err["msg"].replace("{", "(").replace("}", ")"), ctx
        ),
        "loc": err["loc"],
        "input": err["input"],
    }


class MacroSpec(SpecModel):
    """A named, parameterised state machine."""

    name: str
    description: str = ""
    parameters: dict[str, ParameterSpec] = Field(default_factory=dict)
    variables: Annotated[dict[str, Scalar], Field(max_length=64)] = Field(default_factory=dict)
    initial: str
    states: Annotated[dict[str, StateSpec], Field(min_length=1)]

    _template: dict[str, Any] = PrivateAttr(default_factory=dict)

    @model_validator(mode="wrap")
    @classmethod
    def _with_defaults(cls, data: Any, handler: ModelWrapValidatorHandler[Self]) -> Self:
        """Validate the states with every ``$parameter`` at its default value."""
        if not isinstance(data, dict):
            return handler(data)
        template = copy.deepcopy(
            {
                "initial": data.get("initial"),
                "states": data.get("states"),
                "variables": data.get("variables") or {},
            }
        )
        variables = template["variables"] if isinstance(template["variables"], dict) else {}
        params = data.get("parameters")
        params = params if isinstance(params, dict) else {}
        defaults = {
            k: p["default"] if "default" in p else p["example"]
            for k, p in params.items()
            if isinstance(p, dict) and ("default" in p or "example" in p)
        }
        unknown: list[InitErrorDetails] = [
            {
                "type": PydanticCustomError(
                    "parameter",
                    "unknown parameter {name}; declared: {known}",
                    {"name": repr(name), "known": ", ".join(params) or "none"},
                ),
                "loc": ("states", *path),
                "input": f"${name}",
            }
            for path, name in parameter_refs(template["states"])
            if name not in params and name not in variables
        ]
        unvalued = {f"${k}" for k in params if k not in defaults}
        try:
            spec = handler(substitute(data, {**variables, **defaults}))
        except ValidationError as e:
            if not unknown and not unvalued:
                raise

            # "$name" left in place also fails its field; the error about the name says it all.
            def said(err: ErrorDetails) -> bool:
                if isinstance(err["input"], str) and err["input"] in unvalued:
                    return True
                return bool(unknown) and err["type"] == "parameter" and err["loc"][0] == "states"

            others = [_as_init_error(err) for err in e.errors() if not said(err)]
            errors = [*unknown, *others]
            raise ValidationError.from_exception_data(cls.__name__, errors) from None
        if unknown:
            raise ValidationError.from_exception_data(cls.__name__, unknown)
        spec._template = template
        return spec

    @model_serializer(mode="wrap")
    def _dump_template(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        """Dump the states as written, with their ``$parameter`` references."""
        out: dict[str, Any] = handler(self)
        if self._template and "states" in out:
            out["states"] = copy.deepcopy(self._template["states"])
        return out

    @model_validator(mode="after")
    def _targets_exist(self) -> Self:
        defaults = {k: p.check_value for k, p in self.parameters.items()}
        check_machine(
            type(self).__name__,
            self.initial,
            self.states,
            defaults,
            self.variables,
            names_field="parameters",
        )
        return self

    def missing(self, values: Mapping[str, object]) -> list[str]:
        """The parameters without a default that ``values`` does not give."""
        return [k for k, p in self.parameters.items() if p.required and k not in values]

    def bind_data(
        self, values: Mapping[str, object] | None = None
    ) -> tuple[dict[str, Any], dict[Path, str]]:
        """The machine's raw data with ``values`` (defaults for the rest) substituted.

        Returns the data and, for each substituted spot, which parameter filled it.
        Raises :class:`ConfigError` for a value of an undeclared parameter, or for a
        parameter without a default that ``values`` does not give.
        """
        values = dict(values or {})
        unknown = [k for k in values if k not in self.parameters]
        if unknown:
            known = ", ".join(self.parameters) or "none"
            raise ConfigError(
                [
                    Issue(
                        f"<macro {self.name}>",
                        1,
                        1,
                        f"with.{k}",
                        f"unknown parameter of macro {self.name!r}; it takes: {known}",
                    )
                    for k in unknown
                ]
            )
        missing = self.missing(values)
        if missing:
            raise ConfigError(
                Issue(
                    f"<macro {self.name}>",
                    1,
                    1,
                    "with",
                    f"macro {self.name!r} needs with: {', '.join(missing)} (no default)",
                )
            )
        merged: dict[str, object] = {
            k: p.default for k, p in self.parameters.items() if p.default is not None
        }
        merged |= values
        template = self._template or {
            "initial": self.initial,
            "states": self.model_dump(mode="json", include={"states"})["states"],
            "variables": dict(self.variables),
        }
        origins = {path: name for path, name in parameter_refs(template)}
        return substitute(template, merged) | {"values": merged}, origins

    def bind(self, values: Mapping[str, object] | None = None) -> MachineSpec:
        """Substitute parameter ``values`` (defaults for the rest) and validate.

        Raises :class:`ConfigError` for an unknown parameter or an invalid value.
        """
        data, _ = self.bind_data(values)
        try:
            return MachineSpec.model_validate(data)
        except ValidationError as e:
            raise ConfigError(
                issues_without_marks(e, data, f"<macro {self.name}>", MachineSpec)
            ) from None

    def machine(self) -> MachineSpec:
        """The machine with every parameter at its default (its example if it has none)."""
        defaults = {k: p.check_value for k, p in self.parameters.items()}
        return MachineSpec(
            initial=self.initial, states=self.states, variables=self.variables, values=defaults
        )
