"""Hardware: device capability protocols, the backend registry, and the drivers.

``sim/`` is the embedded simulated rig; further backends register in
:data:`micropush.hardware.registry.BACKENDS`.
"""

from micropush.hardware.clocks import MonotonicClock, VirtualClock
from micropush.hardware.protocols import (
    Clock,
    ForceReadable,
    FrameSource,
    Movable,
    Stoppable,
    check_supports,
)
from micropush.hardware.registry import BACKENDS, make_rig

__all__ = [
    "BACKENDS",
    "Clock",
    "ForceReadable",
    "FrameSource",
    "MonotonicClock",
    "Movable",
    "Stoppable",
    "VirtualClock",
    "check_supports",
    "make_rig",
]
