"""Compile a state-machine spec into a ``transitions`` machine.

The machine only knows states and which event leads where; what a state *does* is the
runtime's business. Terminal states are ``succeeded``, ``failed`` and ``aborted``.
Triggers are fired with :meth:`CompiledMachine.fire`, never through the generated
methods (type checkers cannot see those), and no timers run inside ``transitions``:
timeouts are events the runtime feeds in like any other.
"""

from __future__ import annotations

from typing import Any

from transitions import Machine

TERMINAL_STATES = ("succeeded", "failed", "aborted")


class CompiledMachine:
    """A running instance of a machine spec: its current state and its edges."""

    def __init__(self, spec: Any) -> None:
        self.spec = spec
        self.state: str = spec.initial
        edges = [
            {"trigger": event, "source": src, "dest": dst}
            for src, st in spec.states.items()
            for event, dst in st.on.items()
        ]
        self._machine = Machine(
            model=self,
            states=[*spec.states, *TERMINAL_STATES],
            initial=spec.initial,
            transitions=edges,
            auto_transitions=False,
            ignore_invalid_triggers=False,
            model_attribute="state",
        )

    @property
    def finished(self) -> bool:
        return self.state in TERMINAL_STATES

    def current(self) -> Any:
        """The spec of the current (non-terminal) state."""
        return self.spec.states[self.state]

    def accepts(self, event: str) -> bool:
        """Whether the current state has an edge for ``event``."""
        return not self.finished and event in self.spec.states[self.state].on

    def fire(self, event: str) -> str:
        """Take the edge for ``event`` and return the new state."""
        self._machine.events[event].trigger(self)
        return self.state
