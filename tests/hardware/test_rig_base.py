"""The rig lifecycle: every device connects side by side within the rig's timeout, every
failure is named in one error, and close runs once on every path."""

from __future__ import annotations

import threading
from typing import Any

import pytest

from micropush.errors import ConnectionFailed, HardwareError
from micropush.hardware.rig import RigBase
from micropush.spec.profile import SimulatedProfileSpec


class Device:
    def __init__(self, fail: Exception | None = None, hang: threading.Event | None = None):
        self.fail = fail
        self.hang = hang
        self.connected = False

    def connect(self) -> None:
        if self.hang is not None:
            self.hang.wait(5.0)
        if self.fail is not None:
            raise self.fail
        self.connected = True


class Rig(RigBase):
    connect_timeout_s = 0.2

    def __init__(self, devices: dict[str, Any]) -> None:
        super().__init__(SimulatedProfileSpec(name="bench", kind="simulated"))
        self._devices = devices
        self.halted = 0
        self.released = 0

    def devices(self) -> dict[str, Any]:
        return self._devices

    def halt(self) -> None:
        self.halted += 1

    def release(self) -> None:
        self.released += 1


def test_all_failures_are_reported_together_and_a_hang_times_out() -> None:
    release = threading.Event()
    rig = Rig(
        {
            "stage": Device(HardwareError("refused")),
            "force": Device(ValueError("bad reply")),
            "camera": Device(hang=release),
            "light": Device(),
        }
    )
    with pytest.raises(ConnectionFailed) as info:
        rig.open()
    release.set()
    assert set(info.value.errors) == {"stage", "force", "camera"}
    assert str(info.value) == (
        "rig 'bench': 3 device(s) could not be reached: "
        "camera: no answer within 0.2 s; force: bad reply; stage: refused"
    )
    assert rig.released == 1 and rig.halted == 0 and not rig.is_open


def test_close_halts_once_and_a_closed_rig_cannot_reopen() -> None:
    rig = Rig({"stage": Device()})
    with rig:
        assert rig.is_open and rig.devices()["stage"].connected
    rig.close()
    assert (rig.halted, rig.released) == (1, 1)
    with pytest.raises(HardwareError, match="is closed"):
        rig.open()
    with pytest.raises(RuntimeError), Rig({"stage": Device()}) as other:
        raise RuntimeError("a fault in the run")
    assert (other.halted, other.released) == (1, 1)  # stopped and released on the way out
