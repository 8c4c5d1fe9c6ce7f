"""State machines: macro and experiment specs compiled to ``transitions`` machines."""

from micropush.fsm.machine import CompiledMachine

__all__ = ["CompiledMachine"]
