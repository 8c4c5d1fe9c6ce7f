"""State machines: named states, each an action or a nested macro, and their edges.

A state either performs one ``action`` or runs another macro (``use:`` with
parameter values in ``with:``). ``on`` maps event names to the next state or to
a terminal outcome (``succeeded``, ``failed``, ``aborted``), or to a list of guarded
exits (``- {when: EXPR, to: STATE}``, the first whose guard holds is taken; see
:mod:`micropush.spec.expressions`). A machine has ``variables`` (initial values, set by
``set`` actions) and ``values`` (the parameters a macro was bound with, or an inline
machine's named constants), which guards and ``set`` read.

Checked at load: every target exists; every guard and ``set`` value is an expression
over known names that gives the right type; ``set`` assigns declared variables only;
every state is reachable from ``initial``; every loop has a bound (a state of it with
``max_visits``, or a guarded exit); every event a state's action waits for (``until``),
and ``timeout`` for a state with one, has an exit.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Mapping
from typing import Annotated, Any, Self

from pydantic import (
    Field,
    ModelWrapValidatorHandler,
    PrivateAttr,
    TypeAdapter,
    ValidationError,
    model_validator,
)
from pydantic_core import InitErrorDetails, PydanticCustomError

from micropush.events import TERMINAL_STATES
from micropush.spec.actions import ActionSpec, EventName
from micropush.spec.base import SpecModel
from micropush.spec.expressions import (
    BUILTIN_SAMPLES,
    UNITS,
    ExpressionError,
    check_expression,
)
from micropush.spec.messages import Path
from micropush.spec.quantities import Scalar
from micropush.units import DIMENSIONS, SI_CONTEXT, Time, UnitError, parse_quantity

_ACTIONS: TypeAdapter[Any] = TypeAdapter(ActionSpec)

#: Most states a machine may have (a generated grid of moves fits; a hostile file does
#: not grow without bound).
MAX_STATES = 1000

__all__ = [
    "ExitSpec",
    "MachineSpec",
    "StateSpec",
    "check_machine",
    "parameter_refs",
    "si_value",
    "substitute",
]


_REF = re.compile(r"^\$([A-Za-z_][A-Za-z0-9_]*)$")


def parameter_refs(data: object, path: Path = ()) -> list[tuple[Path, str]]:
    """Every ``"$name"`` string in ``data``, as (data path, parameter name)."""
    if isinstance(data, str):
        match = _REF.match(data)
        return [(path, match.group(1))] if match else []
    if isinstance(data, dict):
        return [r for k, v in data.items() for r in parameter_refs(v, (*path, k))]
    if isinstance(data, list):
        return [r for i, v in enumerate(data) for r in parameter_refs(v, (*path, i))]
    return []


def substitute(data: Any, values: Mapping[str, object]) -> Any:
    """A deep copy of ``data`` with each ``"$name"`` with a known name replaced."""
    if isinstance(data, str):
        match = _REF.match(data)
        if match and match.group(1) in values:
            return copy.deepcopy(values[match.group(1)])
        return data
    if isinstance(data, dict):
        return {k: substitute(v, values) for k, v in data.items()}
    if isinstance(data, list):
        return [substitute(v, values) for v in data]
    return data


class ExitSpec(SpecModel):
    """One guarded exit: go ``to`` a state (or terminal) if ``when`` holds (always, if
    it is not given)."""

    to: str
    when: str | None = None


class StateSpec(SpecModel):
    """One state: exactly one of ``action`` or ``use`` (+ ``with``), and its edges.

    ``max_visits`` bounds how often the state may be entered in one run of its machine:
    one more entry fails the machine (a loop's bound). ``timeout`` (s) bounds how long
    the state may take, its nested macro's states included: then motion stops and the
    state ends with the ``timeout`` event.
    """

    action: ActionSpec | None = None
    use: str | None = None
    with_: dict[str, Scalar] = Field(default_factory=dict, alias="with")
    on: dict[EventName, str | Annotated[list[ExitSpec], Field(min_length=1)]] = Field(
        default_factory=dict
    )
    max_visits: Annotated[int, Field(ge=1)] | None = None
    timeout: Annotated[Time, Field(gt=0)] | None = None

    @model_validator(mode="after")
    def _action_or_use(self) -> Self:
        if (self.action is None) == (self.use is None):
            raise PydanticCustomError("state", "expected exactly one of: action, use")
        if self.use is None and self.with_:
            raise PydanticCustomError("state", "'with' is only allowed together with 'use'")
        return self

    def exits(self) -> list[tuple[str, int | None, str, str | None]]:
        """Every edge in order: (event, its index in a guarded list or None, target, guard)."""
        out: list[tuple[str, int | None, str, str | None]] = []
        for event, target in self.on.items():
            if isinstance(target, str):
                out.append((event, None, target, None))
            else:
                out += [(event, i, x.to, x.when) for i, x in enumerate(target)]
        return out

    def targets(self) -> list[str]:
        """Every state or terminal this state may go to."""
        return [target for _, _, target, _ in self.exits()]


def si_value(value: str | float) -> object:
    """A parameter or variable value as an expression sees it: a quantity string in SI
    (``"300 um"`` -> 0.0003), a number as it is, any other string as it is."""
    if not isinstance(value, str):
        return value
    for dimension in DIMENSIONS:
        try:
            return parse_quantity(value, dimension)  # type: ignore[arg-type]  # each of DIMENSIONS is a dimension parse_quantity takes
        except UnitError:
            continue
    return value


def _error(kind: str, text: str, loc: tuple[str | int, ...], value: object) -> InitErrorDetails:
    return {
        "type": PydanticCustomError(kind, text.replace("{", "(").replace("}", ")")),
        "loc": loc,
        "input": value,
    }


def check_machine(
    title: str,
    initial: str,
    states: dict[str, StateSpec],
    names: Mapping[str, str | float] | None = None,
    variables: Mapping[str, str | float] | None = None,
    names_field: str = "values",
) -> None:
    """Check ``initial``, every target, guard, ``set``, reachability, loop bounds and
    awaited events (see the module docstring); ``names`` are the machine's parameters
    and values (``names_field`` says which), ``variables`` its variables. Raises a
    ``ValidationError`` located at each offending value."""
    errors: list[InitErrorDetails] = []
    listed = ", ".join(states)
    variables = dict(variables or {})
    reserved = {*BUILTIN_SAMPLES, *UNITS}
    given_names = {**(names or {}), **variables}
    samples = {k: si_value(v) for k, v in given_names.items() if k not in reserved}
    for where, given in ((names_field, names or {}), ("variables", variables)):
        for name in given:
            if name in reserved:
                text = f"{name!r} is a name expressions have already: {', '.join(sorted(reserved))}"
                errors.append(_error("reserved", text, (where, name), name))
    if initial not in states:
        errors.append(
            _error(
                "state_name", f"no state {initial!r}; states are: {listed}", ("initial",), initial
            )
        )
    for name, state in states.items():
        for event, index, target, when in state.exits():
            at: tuple[str | int, ...] = ("states", name, "on", event)
            if index is not None:
                at = (*at, index)
            if target not in states and target not in TERMINAL_STATES:
                text = (
                    f"no state {target!r}; expected a state ({listed}) or one of: "
                    f"{', '.join(TERMINAL_STATES)}"
                )
                errors.append(
                    _error("state_name", text, (*at, "to") if index is not None else at, target)
                )
            if when is not None:
                try:
                    check_expression(when, samples, "condition")
                except ExpressionError as e:
                    errors.append(_error("expression", e.message, (*at, "when"), when))
        action = state.action
        if action is not None and action.kind == "set":
            for var, expr in action.values.items():
                loc = ("states", name, "action", "values", var)
                if var not in variables:
                    declared = ", ".join(variables) or "none"
                    text = f"not a variable of this machine; declared: {declared}"
                    errors.append(_error("variable", text, loc, var))
                elif isinstance(text_expr := si_value(expr), str):
                    try:
                        check_expression(text_expr, samples, "number")
                    except ExpressionError as e:
                        errors.append(_error("expression", e.message, loc, expr))
        awaited = list(getattr(action, "until", None) or ())
        awaited += ["pressed"] if getattr(action, "max_force", None) is not None else []
        awaited += ["timeout"] if state.timeout is not None else []
        for event in awaited:
            if event not in state.on:
                text = (
                    f"the state waits for {event!r} but has no exit for it"
                    if event == "timeout"
                    else "the action's max_force ends it with 'pressed' but the state has no "
                    "exit for it"
                    if event == "pressed" and event not in (getattr(action, "until", None) or ())
                    else f"the action waits for {event!r} but the state has no exit for it"
                )
                errors.append(_error("unhandled", text, ("states", name, "on"), dict(state.on)))
    if errors or initial not in states:
        raise ValidationError.from_exception_data(title, errors)
    errors += _reachability(initial, states)
    if errors:
        raise ValidationError.from_exception_data(title, errors)


def _reachability(initial: str, states: dict[str, StateSpec]) -> list[InitErrorDetails]:
    """Unreachable states, and loops (strongly connected states) with no bound."""
    seen, todo = {initial}, [initial]
    while todo:
        for target in states[todo.pop()].targets():
            if target in states and target not in seen:
                seen.add(target)
                todo.append(target)
    errors = [
        _error(
            "unreachable", f"no state leads to {name!r} from {initial!r}", ("states", name), name
        )
        for name in states
        if name not in seen
    ]
    for group in _loops(states):
        bounded = any(states[n].max_visits is not None for n in group) or any(
            when is not None and target in group
            for n in group
            for _, _, target, when in states[n].exits()
        )
        if not bounded:
            first = next(n for n in states if n in group)
            text = (
                f"a loop with no bound: {' -> '.join(n for n in states if n in group)}; "
                "give one of its states max_visits, or an exit a guard (when:)"
            )
            errors.append(_error("loop", text, ("states", first), first))
    return errors


def _loops(states: dict[str, StateSpec]) -> list[set[str]]:
    """The machine's cycles: its strongly connected groups of states that hold an edge
    (Tarjan's algorithm, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[set[str]] = []
    counter = 0
    for root in states:
        if root in index:
            continue
        work = [(root, iter([t for t in states[root].targets() if t in states]))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, it = work[-1]
            nxt = next(it, None)
            if nxt is not None:
                if nxt not in index:
                    index[nxt] = low[nxt] = counter
                    counter += 1
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, iter([t for t in states[nxt].targets() if t in states])))
                elif nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                group: set[str] = set()
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    group.add(member)
                    if member == node:
                        break
                if len(group) > 1 or node in states[node].targets():
                    out.append(group)
    return out


class MachineSpec(SpecModel):
    """A state machine: the ``initial`` state's name and the ``states`` by name, with its
    ``variables`` (initial values) and ``values`` (bound parameters, or named constants)."""

    initial: str
    states: Annotated[dict[str, StateSpec], Field(min_length=1, max_length=MAX_STATES)]
    variables: Annotated[dict[str, Scalar], Field(max_length=64)] = Field(default_factory=dict)
    values: Annotated[dict[str, Scalar], Field(max_length=64)] = Field(default_factory=dict)

    _templates: dict[str, Any] = PrivateAttr(default_factory=dict)

    @model_validator(mode="wrap")
    @classmethod
    def _variable_refs(cls, data: Any, handler: ModelWrapValidatorHandler[Self]) -> Self:
        """Validate each action with its ``"$variable"`` references at the variables'
        initial values, and keep it as written for the runtime to fill in."""
        if not isinstance(data, dict):
            return handler(data)
        variables = data.get("variables")
        states = data.get("states")
        templates: dict[str, Any] = {}
        if isinstance(variables, dict) and variables and isinstance(states, dict):
            filled = {}
            for name, state in states.items():
                action = state.get("action") if isinstance(state, dict) else None
                if isinstance(action, dict) and any(
                    ref in variables for _, ref in parameter_refs(action)
                ):
                    templates[name] = copy.deepcopy(action)
                    state = {**state, "action": substitute(action, variables)}
                filled[name] = state
            data = {**data, "states": filled}
        spec = handler(data)
        spec._templates = templates
        return spec

    @model_validator(mode="after")
    def _targets_exist(self) -> Self:
        check_machine(type(self).__name__, self.initial, self.states, self.values, self.variables)
        return self

    def computed_fields(self, state: str) -> set[str]:
        """The fields of ``state``'s action that name a variable (filled in when it runs)."""
        template = self._templates.get(state) or {}
        return {k for k, v in template.items() if parameter_refs(v)}

    def action_of(self, state: str, variables: Mapping[str, object]) -> Any:
        """The action of ``state`` with its ``"$variable"`` references at ``variables``
        (SI values, as a running machine holds them)."""
        template = self._templates.get(state)
        if template is None:
            return self.states[state].action
        return _ACTIONS.validate_python(substitute(template, variables), context=SI_CONTEXT)

    def macro_names(self) -> list[tuple[str, str]]:
        """``(state, macro)`` for every state that runs a macro, in file order."""
        return [(n, s.use) for n, s in self.states.items() if s.use is not None]
