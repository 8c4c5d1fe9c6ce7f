"""Tests of the device protocols and check_supports."""

from __future__ import annotations

import numpy as np
import pytest

from micropush.errors import HardwareError
from micropush.hardware.protocols import (
    Clock,
    ForceReadable,
    FrameSource,
    Movable,
    Stoppable,
    check_supports,
    protocol_members,
)
from micropush.hardware.sim import (
    Camera,
    CameraParams,
    ForceSensor,
    ForceSensorParams,
    StageAxisParams,
    XYStage,
)


class FixedClock:
    def now(self) -> float:
        return 1.5


class OnlyStops:
    def stop(self) -> None:
        pass


class BadMover:
    move = 3  # not callable

    def stop(self) -> None:
        pass


def test_members() -> None:
    assert protocol_members(Movable) == {"move", "stop", "position", "is_moving"}
    assert protocol_members(Clock) == {"now"}
    assert protocol_members(Stoppable) == {"stop"}
    assert protocol_members(ForceReadable) == {"sample_rate_Hz"}
    assert protocol_members(FrameSource) == {"frame_rate_Hz"}
    with pytest.raises(TypeError):
        protocol_members(int)


def test_simulated_devices_support_their_protocols() -> None:
    stage = XYStage(StageAxisParams(), StageAxisParams(), (0.0, 0.0))
    sensor = ForceSensor(ForceSensorParams(), np.random.default_rng(0))
    camera = Camera(CameraParams(), np.random.default_rng(1))
    for obj, proto in [
        (stage, Movable),
        (stage, Stoppable),
        (sensor, ForceReadable),
        (camera, FrameSource),
        (FixedClock(), Clock),
    ]:
        assert isinstance(obj, proto)
        check_supports(obj, proto)
    assert not isinstance(sensor, Movable)
    assert stage.position() == (0.0, 0.0) and not stage.is_moving()


def test_check_supports_names_what_is_missing() -> None:
    obj = OnlyStops()
    check_supports(obj, Stoppable)
    with pytest.raises(HardwareError) as info:
        check_supports(obj, Movable)
    message = str(info.value)
    assert "does not support Movable: missing is_moving, move, position" in message
    assert "OnlyStops" in message
    with pytest.raises(HardwareError, match=r"missing is_moving, move, position$"):
        check_supports(BadMover(), Movable)
    with pytest.raises(HardwareError, match="FrameSource: missing frame_rate_Hz"):
        check_supports(FixedClock(), FrameSource)
