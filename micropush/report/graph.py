"""The composed state machine of an experiment or macro, as a Mermaid state diagram.

Every state of the machine is drawn, and every ``use:`` state as a composite state
holding the macro's own machine as bound by its ``with:`` values, down to the last
nested macro. A composite state's outcomes (``succeeded``, ``failed``, ``aborted``) are
drawn inside it and leave it as the edges of its ``on:`` map. Each action state shows
its kind. The text is ``stateDiagram-v2``, which GitHub, GitLab and the Mermaid editor
render as it stands.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from micropush.events import TERMINAL_STATES
from micropush.spec.machine import MachineSpec

__all__ = ["mermaid"]

#: A macro by name, bound to the ``with:`` values of the state that uses it.
BindMacro = Callable[[str, dict[str, object]], MachineSpec]


def _label(text: str) -> str:
    """``text`` as a Mermaid label (entity codes for #, quotes and angle brackets)."""
    for char, code in (("#", "#35;"), ('"', "#quot;"), ("<", "#lt;"), (">", "#gt;")):
        text = text.replace(char, code)
    return text


@dataclass
class _Writer:
    bind: BindMacro
    lines: list[str] = field(default_factory=list)
    count: int = 0

    def new_id(self) -> str:
        self.count += 1
        return f"s{self.count}"

    def machine(self, machine: MachineSpec, depth: int) -> None:
        """Draw ``machine`` at ``depth`` (indent), its states, outcomes and edges."""
        pad = "    " * depth
        ids = {name: self.new_id() for name in machine.states}
        ends: dict[str, str] = {name: self.new_id() for name in TERMINAL_STATES}
        for name, state in machine.states.items():
            sid = ids[name]
            if state.use is not None:
                self.lines.append(f'{pad}state "{_label(name)}: {_label(state.use)}" as {sid}')
                self.lines.append(f"{pad}state {sid} {{")
                self.machine(self.bind(state.use, dict(state.with_)), depth + 1)
                self.lines.append(f"{pad}}}")
            else:
                self.lines.append(f'{pad}state "{_label(name)}" as {sid}')
                assert state.action is not None
                self.lines.append(f"{pad}{sid} : {state.action.kind}")
        used = {t for s in machine.states.values() for t in s.targets() if t in TERMINAL_STATES}
        for name in TERMINAL_STATES:
            if name in used:
                self.lines.append(f'{pad}state "{name}" as {ends[name]}')
        self.lines.append(f"{pad}[*] --> {ids[machine.initial]}")
        for name, state in machine.states.items():
            for event, _, target, when in state.exits():
                dest = ids[target] if target in ids else ends[target]
                label = f"{event} [{_label(when)}]" if when else event
                self.lines.append(f"{pad}{ids[name]} --> {dest} : {label}")


def mermaid(machine: MachineSpec, bind: BindMacro, title: str = "") -> str:
    """``machine`` with every nested macro (``bind(name, with)`` gives each one's
    machine) as Mermaid ``stateDiagram-v2`` text, titled ``title`` if given."""
    writer = _Writer(bind)
    if title:
        writer.lines += ["---", f"title: {_label(title)}", "---"]
    writer.lines.append("stateDiagram-v2")
    writer.machine(machine, 1)
    return "\n".join(writer.lines) + "\n"
