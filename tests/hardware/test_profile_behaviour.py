"""Behaviour every hardware profile's rig must show, through the Rig protocol only; runs
against each built-in profile: the simulated one as it is, the PI one against the GCS2
emulator, the realtime target against its emulator on a virtual CAN bus (both on
127.0.0.1 or in this process, started and stopped by the fixture)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from micropush.hardware import Device, Guard, Rig, check_supports, make_rig
from micropush.hardware.registry import backend
from micropush.loader import load_experiment, resolve_profile
from micropush.resources import builtin_names

ROOT = Path(__file__).resolve().parents[2]
EXPERIMENT = load_experiment(ROOT / "experiments" / "push_once.yaml")
PROFILES = [
    n
    for n in builtin_names("hardware_profiles")
    if backend(resolve_profile(n).kind) is not None and backend(resolve_profile(n).kind).installed()
]


def test_every_built_in_profile_is_exercised() -> None:
    assert set(PROFILES) == set(builtin_names("hardware_profiles"))
    assert {resolve_profile(n).kind for n in PROFILES} == {"simulated", "pi", "rt"}


@contextlib.contextmanager
def _served(profile: Any) -> Iterator[Any]:
    """``profile`` pointed at an emulator of its controller, for as long as it runs."""
    if profile.kind == "pi":
        from micropush.emulate.pi_gcs import GcsEmulator

        with GcsEmulator(0) as emu:
            c = profile.controller.model_copy(update={"port": emu.port})
            yield profile.model_copy(update={"controller": c})
    elif profile.kind == "rt":
        import can

        from micropush.emulate.rt_target import TargetEmulator

        channel = f"behaviour-{id(profile)}"
        link = profile.can.model_copy(
            update={"interface": "virtual", "channel": channel, "host": None, "port": None}
        )
        # one interpreter runs host and target here: the heartbeat gets room for its GIL
        beat = profile.heartbeat.model_copy(update={"timeout": 0.2})
        local = profile.model_copy(update={"can": link, "heartbeat": beat})
        bus = can.Bus(interface="virtual", channel=channel, ignore_config=True)
        try:
            with TargetEmulator(bus, local, EXPERIMENT, seed=3):
                yield local
        finally:
            bus.shutdown()
    else:
        yield profile


@pytest.fixture(params=PROFILES)
def rig(request: pytest.FixtureRequest) -> Any:
    with _served(resolve_profile(request.param)) as profile:
        rig = make_rig(profile, EXPERIMENT, seed=3)
        with rig:
            yield rig
        assert not rig.is_open


def _stage_acceleration(profile: Any) -> float:
    """The y acceleration of the stage that plays the profile's rig (m/s²)."""
    if profile.kind == "rt":
        from micropush.emulate.rt_target import target_physics

        return float(target_physics(profile, resolve_profile("simulated")).stages.y.acceleration)
    return float(profile.stages.y.acceleration)


def run_until_done(rig: Any, status: Any, limit_s: float = 2.0) -> None:
    t0 = rig.time
    while not status.done:
        rig.read(100)
        assert rig.time - t0 < limit_s, "move did not finish"


def test_rig_meets_the_protocol(rig: Any) -> None:
    check_supports(rig, Rig)
    check_supports(rig.guard, Guard)
    assert {"stage", "force"} <= rig.capabilities
    assert rig.guard.site == resolve_profile(rig.name).guard.site
    assert (rig.guard.site == "device") == ("device_guard" in rig.capabilities)
    for device in rig.devices().values():
        check_supports(device, Device)
        assert device.identify()


def test_move_reaches_target_at_speed(rig: Any) -> None:
    x0, y0 = rig.stage.position()
    target = (x0 + 20e-6, y0 - 30e-6)
    speed = 1e-3
    status = rig.stage.move(target, speed)
    run_until_done(rig, status)
    assert status.outcome == "arrived" and status.success
    for _ in range(3):
        rig.read(100)  # the carriage settles on the setpoint
    x, y = rig.stage.position()
    assert abs(x - target[0]) <= 1e-6 and abs(y - target[1]) <= 1e-6
    took = (status.stop_sample + 1 - status.start_sample) / rig.sample_rate_Hz
    assert status.planned_s >= np.hypot(20e-6, 30e-6) / speed  # no faster than asked
    assert took == pytest.approx(status.planned_s, rel=0.02)


def test_stop_halts_motion_and_the_status_says_stopped(rig: Any) -> None:
    _, y0 = rig.stage.position()
    status = rig.stage.move((0.0, y0 - 200e-6), 1e-3)
    rig.read(100)
    rig.stage.stop()
    run_until_done(rig, status)
    assert status.outcome == "stopped" and status.success
    rig.read(500)  # settles
    held = rig.stage.position()
    rig.read(500)
    assert rig.stage.position() == held
    assert abs(held[1] - y0) < 200e-6


def test_blocks_are_time_stamped_and_finite(rig: Any) -> None:
    start = rig.samples
    blocks = [rig.read(n) for n in (7, 100, 33)]
    assert [b.first_sample for b in blocks] == [start, start + 7, start + 107]
    t = np.concatenate([b.t for b in blocks])
    assert np.all(np.diff(t) > 0)
    assert np.allclose(np.diff(t), 1.0 / rig.sample_rate_Hz)
    assert t[-1] == pytest.approx(rig.time)
    for b in blocks:
        assert np.all(np.isfinite(b.force)) and b.stage.shape == (len(b), 2)


def test_a_guarded_move_ends_on_its_event(rig: Any) -> None:
    profile = resolve_profile(rig.name)
    rig.guard.configure(
        profile.detectors, force_limit_N=20e-6, fault_stall_s=0.01, baseline=profile.baseline
    )
    tare = rig.read(200).force
    rig.guard.tare(float(np.mean(tare)), float(np.std(tare)))
    x, y = rig.stage.position()
    status = rig.guard.move((x, y + 400e-6), 0.2e-3, {"contact"})
    run_until_done(rig, status, limit_s=3.0)
    assert status.outcome == "stopped" and status.event is not None
    assert status.event.type == "contact"
    assert status.stop_sample >= status.event.sample
    if rig.guard.site == "device":
        # within the guard's latency and the stage's deceleration; a host guard stops
        # at the end of the block the event arrived in, as late as the host reads it
        assert status.stop_sample - status.event.sample <= round(
            (profile.guard.latency + 0.2e-3 / _stage_acceleration(profile) + 1e-4)
            * rig.sample_rate_Hz
        )
