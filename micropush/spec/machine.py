"""State machines: named states, each an action or a nested macro, and their edges.

A state either performs one ``action`` or runs another macro (``use:`` with
parameter values in ``with:``). ``on`` maps event names to the next state or to
a terminal outcome (``succeeded``, ``failed``, ``aborted``).
"""

from __future__ import annotations

from typing import Annotated, Self

from pydantic import Field, ValidationError, model_validator
from pydantic_core import InitErrorDetails, PydanticCustomError

from micropush.spec.actions import TERMINALS, ActionSpec, EventName
from micropush.spec.base import SpecModel
from micropush.spec.quantities import Scalar

#: Most states a machine may have (a generated grid of moves fits; a hostile file does
#: not grow without bound).
MAX_STATES = 1000

__all__ = ["MachineSpec", "StateSpec", "check_machine"]


class StateSpec(SpecModel):
    """One state: exactly one of ``action`` or ``use`` (+ ``with``), and its edges."""

    action: ActionSpec | None = None
    use: str | None = None
    with_: dict[str, Scalar] = Field(default_factory=dict, alias="with")
    on: dict[EventName, str] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _action_or_use(self) -> Self:
        if (self.action is None) == (self.use is None):
            raise PydanticCustomError("state", "expected exactly one of: action, use")
        if self.use is None and self.with_:
            raise PydanticCustomError("state", "'with' is only allowed together with 'use'")
        return self


def check_machine(title: str, initial: str, states: dict[str, StateSpec]) -> None:
    """Check that ``initial`` and every ``on`` target name a state or a terminal.

    Raises a ``ValidationError`` located at each offending value.
    """
    errors: list[InitErrorDetails] = []
    names = ", ".join(states)
    if initial not in states:
        errors.append(
            {
                "type": PydanticCustomError(
                    "state_name",
                    "no state {name}; states are: {names}",
                    {"name": repr(initial), "names": names},
                ),
                "loc": ("initial",),
                "input": initial,
            }
        )
    for name, state in states.items():
        for event, target in state.on.items():
            if target not in states and target not in TERMINALS:
                errors.append(
                    {
                        "type": PydanticCustomError(
                            "state_name",
                            "no state {name}; expected a state ({names}) or one of: {terms}",
                            {"name": repr(target), "names": names, "terms": ", ".join(TERMINALS)},
                        ),
                        "loc": ("states", name, "on", event),
                        "input": target,
                    }
                )
    if errors:
        raise ValidationError.from_exception_data(title, errors)


class MachineSpec(SpecModel):
    """A state machine: the ``initial`` state's name and the ``states`` by name."""

    initial: str
    states: Annotated[dict[str, StateSpec], Field(min_length=1, max_length=MAX_STATES)]

    @model_validator(mode="after")
    def _targets_exist(self) -> Self:
        check_machine(type(self).__name__, self.initial, self.states)
        return self

    def macro_names(self) -> list[tuple[str, str]]:
        """``(state, macro)`` for every state that runs a macro, in file order."""
        return [(n, s.use) for n, s in self.states.items() if s.use is not None]
