"""Hardware: the rig seam (protocols, blocks, move status, lifecycle), the backend
registry, and the drivers.

``sim/`` is the embedded simulated rig; further kinds register in
:data:`micropush.hardware.registry.BUILTIN` or through the ``micropush.backends``
entry-point group.
"""

from micropush.hardware.block import Frame, SampleBlock
from micropush.hardware.protocols import (
    CAPABILITIES,
    Camera,
    Device,
    DeviceGuard,
    ForceSensor,
    Rig,
    RotationStage,
    Stage,
    check_supports,
)
from micropush.hardware.registry import ENTRY_POINT_GROUP, Backend, backend, kinds, make_rig
from micropush.hardware.rig import RigBase
from micropush.hardware.status import MoveStatus

__all__ = [
    "CAPABILITIES",
    "ENTRY_POINT_GROUP",
    "Backend",
    "Camera",
    "Device",
    "DeviceGuard",
    "ForceSensor",
    "Frame",
    "MoveStatus",
    "Rig",
    "RigBase",
    "RotationStage",
    "SampleBlock",
    "Stage",
    "backend",
    "check_supports",
    "kinds",
    "make_rig",
]
