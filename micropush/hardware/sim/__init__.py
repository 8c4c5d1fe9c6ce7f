"""Simulated devices: force sensor, stages and camera (the pushing mechanics live apart)."""

from micropush.hardware.sim.camera import (
    Camera,
    CameraParams,
    CameraSnapshot,
    Frame,
    pose_from_vertices,
)
from micropush.hardware.sim.sensor import (
    ForceSensor,
    ForceSensorParams,
    ForceSensorSnapshot,
    SensorBlock,
)
from micropush.hardware.sim.stage import (
    StageAxis,
    StageAxisParams,
    StageAxisSnapshot,
    StageBlock,
    XYStage,
    XYStageSnapshot,
)

__all__ = [
    "Camera",
    "CameraParams",
    "CameraSnapshot",
    "ForceSensor",
    "ForceSensorParams",
    "ForceSensorSnapshot",
    "Frame",
    "SensorBlock",
    "StageAxis",
    "StageAxisParams",
    "StageAxisSnapshot",
    "StageBlock",
    "XYStage",
    "XYStageSnapshot",
    "pose_from_vertices",
]
