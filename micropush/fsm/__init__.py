"""State machines: macro and experiment specs compiled to ``transitions`` machines."""

from micropush.fsm.machine import TERMINAL_STATES, CompiledMachine

__all__ = ["TERMINAL_STATES", "CompiledMachine"]
