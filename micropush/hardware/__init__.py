"""Hardware: the rig seam (protocols, blocks, move status and lifecycle, the host guard,
the shared rig base), the backend and source registries, and the drivers.

``sim/`` is the embedded simulated rig; further kinds register in
:data:`micropush.hardware.registry.BUILTIN` or through the ``micropush.backends``
entry-point group.

The host guard (which compiles the detectors) and the source registry (which reads the
spec models) are imported when first asked for, so that a process that only speaks to a
rig's link (the realtime target's heartbeat process) starts fast.
"""

from __future__ import annotations

import importlib
from typing import Any

from micropush.hardware.block import Frame, SampleBlock
from micropush.hardware.device import RigDevice, StatedForceSensor
from micropush.hardware.moves import MoveEnd, MovePolicy, MoveTracker
from micropush.hardware.protocols import (
    CAPABILITIES,
    Camera,
    Device,
    ForceSensor,
    ForceSource,
    Guard,
    GuardSite,
    Rig,
    RotationStage,
    Stage,
    StreamingGuard,
    StreamingStage,
    check_supports,
)
from micropush.hardware.registry import ENTRY_POINT_GROUP, Backend, backend, kinds, make_rig
from micropush.hardware.rig import RigBase
from micropush.hardware.status import MoveStatus
from micropush.hardware.streams import STREAM_ABORTS, MotionStream, StreamRequest

__all__ = [
    "CAPABILITIES",
    "ENTRY_POINT_GROUP",
    "STREAM_ABORTS",
    "Backend",
    "Camera",
    "Device",
    "ForceSensor",
    "ForceSource",
    "Frame",
    "Guard",
    "GuardSite",
    "HostGuard",
    "MotionStream",
    "MoveEnd",
    "MovePolicy",
    "MoveStatus",
    "MoveTracker",
    "Rig",
    "RigBase",
    "RigDevice",
    "RotationStage",
    "SampleBlock",
    "Stage",
    "StatedForceSensor",
    "StreamRequest",
    "StreamingGuard",
    "StreamingStage",
    "backend",
    "check_supports",
    "kinds",
    "make_rig",
    "make_source",
]


_LAZY = {"HostGuard": "micropush.hardware.guard", "make_source": "micropush.hardware.sources"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'micropush.hardware' has no attribute {name!r}")
