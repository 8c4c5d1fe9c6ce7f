"""The rig seam's protocols, check_supports, and the simulated rig meeting them."""

from __future__ import annotations

import pytest
from repo_paths import REPO

from micropush.errors import HardwareError
from micropush.hardware.protocols import (
    CAPABILITIES,
    Camera,
    Device,
    ForceSensor,
    Guard,
    Rig,
    RotationStage,
    Stage,
    check_supports,
    protocol_members,
)
from micropush.hardware.sim.rig import SimulatedRig
from micropush.hardware.status import MoveStatus
from micropush.loader import load_experiment, resolve_profile

ROOT = REPO.root


class OnlyStops:
    def stop(self) -> None:
        pass


class BadMover:
    move = 3  # not callable

    def stop(self) -> None:
        pass

    def position(self) -> tuple[float, float]:
        return (0.0, 0.0)


def test_members() -> None:
    assert protocol_members(Stage) == {"move", "stop", "position"}
    assert protocol_members(ForceSensor) == {"facts"}
    assert protocol_members(Camera) == {"frame_rate_Hz"}
    assert protocol_members(Guard) == {"site", "latency_s", "configure", "tare", "move", "watch"}
    assert protocol_members(Device) == {"name", "connect", "identify"}
    assert protocol_members(RotationStage) == {"axis_xy", "angle", "rotate"}
    # exactly what the runtime and check-profile use
    assert protocol_members(Rig) == {
        "name",
        "sample_rate_Hz",
        "capabilities",
        "stage",
        "force",
        "guard",
        "camera",
        "rotation",
        "samples",
        "time",
        "devices",
        "open",
        "close",
        "read",
    }
    assert CAPABILITIES == ("stage", "force", "camera", "rotation", "streaming", "device_guard")
    with pytest.raises(TypeError):
        protocol_members(int)


def test_the_simulated_rig_and_its_devices_support_their_protocols() -> None:
    experiment = load_experiment(ROOT / "experiments" / "push_once.yaml")
    rig = SimulatedRig(resolve_profile("simulated"), experiment, 0)
    for obj, proto in [
        (rig, Rig),
        (rig.stage, Stage),
        (rig.force, ForceSensor),
        (rig.camera, Camera),
        (rig.guard, Guard),
    ]:
        check_supports(obj, proto)
        assert isinstance(obj, proto)
    for device in rig.devices().values():
        check_supports(device, Device)
    assert not isinstance(rig.force, Stage)
    with rig:
        x, y = rig.stage.position()
        status = rig.stage.move((x, y + 1e-6), 1e-3)
        assert isinstance(status, MoveStatus) and not status.done
        rig.read(100)
    assert status.outcome == "arrived"


def test_check_supports_names_what_is_missing() -> None:
    obj = OnlyStops()
    with pytest.raises(HardwareError) as info:
        check_supports(obj, Stage)
    message = str(info.value)
    assert "does not support Stage: missing move, position" in message
    assert "OnlyStops" in message
    with pytest.raises(HardwareError, match=r"missing move$"):
        check_supports(BadMover(), Stage)
    with pytest.raises(HardwareError, match="Camera: missing frame_rate_Hz"):
        check_supports(obj, Camera)


def test_move_status_completes_once_and_calls_back() -> None:
    status = MoveStatus((0.0, 1e-3), 1e-3, 10, 2.0)
    seen: list[str] = []
    status.add_callback(lambda s: seen.append(str(s.outcome)))
    assert not status.done and not status.success
    status.finish("stopped", 42)
    status.finish("arrived", 50)  # the first end is the one that happened
    assert (status.outcome, status.stop_sample, status.success) == ("stopped", 42, True)
    status.add_callback(lambda s: seen.append("late"))
    assert seen == ["stopped", "late"]
    timed_out = MoveStatus((0.0, 0.0), 1e-3, 0, 1.0)
    timed_out.finish("timeout", 7)
    assert not timed_out.success
