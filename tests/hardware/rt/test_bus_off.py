"""CAN bus-off: the host's controller leaves the bus (python-can raises on every send).

The run ends ``aborted`` with its record intact and a reason naming the bus, and the
target, which no longer hears the host, stops its stage and faults.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import can
import pytest

from micropush.emulate.rt_target import TargetEmulator
from micropush.hardware.rt import rig as rt_rig
from micropush.loader import resolve_macro
from micropush.record import read_summary
from micropush.runtime.session import run_experiment
from micropush.spec.profile import RtProfileSpec

pytestmark = pytest.mark.timing


def test_a_host_bus_off_aborts_the_run_and_stops_the_target(
    rt_profile: RtProfileSpec,
    push_once: Any,
    emulate: Any,
    tmp_path: Path,
    monkeypatch: Any,
) -> None:
    emulator: TargetEmulator = emulate(rt_profile, push_once)
    opened = rt_rig.open_bus
    buses: list[can.BusABC] = []

    def spy(spec: Any, timeout_s: float) -> can.BusABC:
        bus = opened(spec, timeout_s)
        buses.append(bus)
        return bus

    monkeypatch.setattr(rt_rig, "open_bus", spy)
    sent_at: list[float] = []
    handle = TargetEmulator._handle

    def record(self: TargetEmulator, msg: Any) -> None:
        if type(msg).__name__ == "GuardedMove":
            sent_at.append(time.monotonic())

            # the first move of the run: from now on the host's controller is bus-off
            def bus_off(frame: can.Message, timeout: float | None = None) -> None:
                raise can.CanOperationError("bus-off: the controller left the bus")

            buses[0].send = bus_off  # type: ignore[method-assign]
        handle(self, msg)

    monkeypatch.setattr(TargetEmulator, "_handle", record)
    result = run_experiment(push_once, rt_profile, resolve_macro, out_dir=tmp_path / "run")
    summary = read_summary(tmp_path / "run")
    assert result.summary.status == "aborted" == summary.status
    assert "the bus failed: bus-off" in summary.reason
    assert (tmp_path / "run" / "events.jsonl").is_file()
    deadline = time.monotonic() + 1.0
    while emulator.state != "fault" and time.monotonic() < deadline:
        time.sleep(0.01)
    assert [f.code for f in emulator.faults] == ["heartbeat_lost"]
    assert emulator.state == "fault"
