"""Compile a state-machine spec into a ``transitions`` machine.

The machine only knows states and which event leads where; what a state *does* is the
runtime's business. Terminal states are ``succeeded``, ``failed`` and ``aborted``.
Triggers are fired with :meth:`CompiledMachine.fire`, never through the generated
methods (type checkers cannot see those). A guarded exit (``when:``) is a transition
with a condition, and ``transitions`` takes the first of an event's transitions whose
condition holds, in the order the file lists them. No timers run inside
``transitions``: timeouts are events the runtime feeds in like any other.

A nested macro is its own flat machine, not a state of ``transitions``'
``HierarchicalMachine``: each macro binds its own parameters and variables and ends in
its own ``succeeded``/``failed``/``aborted``, which its caller sees as one event. The
executor keeps one machine per scope on a stack; a hierarchical machine would put every
macro's states in one namespace and leave the executor to map nested terminal states,
scopes and timeouts back onto their callers, which the stack does directly.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from transitions import Machine

from micropush.events import TERMINAL_STATES


class CompiledMachine:
    """A running instance of a machine spec: its current state and its edges.

    ``guard`` evaluates a ``when:`` expression for the exit being considered (the
    runtime gives it the machine's names); without one, a guarded exit never holds.
    """

    def __init__(self, spec: Any, guard: Callable[[str], bool] | None = None) -> None:
        self.spec = spec
        self.state: str = spec.initial
        self._guard = guard or (lambda _: False)
        edges = []
        for src, st in spec.states.items():
            for event, _, dst, when in st.exits():
                edge: dict[str, Any] = {"trigger": event, "source": src, "dest": dst}
                if when is not None:
                    edge["conditions"] = [self._condition(when)]
                edges.append(edge)
        self._machine = Machine(
            model=self,
            states=[*spec.states, *TERMINAL_STATES],
            initial=spec.initial,
            transitions=edges,
            auto_transitions=False,
            ignore_invalid_triggers=False,
            model_attribute="state",
        )

    def _condition(self, when: str) -> Callable[[], bool]:
        return lambda: bool(self._guard(when))

    @property
    def finished(self) -> bool:
        return self.state in TERMINAL_STATES

    def current(self) -> Any:
        """The spec of the current (non-terminal) state."""
        return self.spec.states[self.state]

    def accepts(self, event: str) -> bool:
        """Whether the current state has an edge for ``event``."""
        return not self.finished and event in self.spec.states[self.state].on

    def fire(self, event: str) -> str | None:
        """Take the first edge for ``event`` whose guard holds and return the new state;
        None if no guard held (the state is unchanged)."""
        taken = self._machine.events[event].trigger(self)
        return self.state if taken else None
