"""Helpers shared by the realtime-target tests."""

from __future__ import annotations

import can

__all__ = ["virtual_bus"]


def virtual_bus(channel: str) -> can.BusABC:
    """A python-can virtual bus on ``channel`` that reads no config file or environment."""
    return can.Bus(interface="virtual", channel=channel, ignore_config=True)
