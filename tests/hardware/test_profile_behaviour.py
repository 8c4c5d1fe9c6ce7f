"""Behaviour every hardware profile's rig must show, through the Rig protocol only; runs
against each built-in profile: the simulated one as it is, the PI one against the GCS2
emulator, the realtime target against its emulator on a virtual CAN bus (both on
127.0.0.1 or in this process, started and stopped by the fixture)."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from repo_paths import REPO

from micropush.hardware import Device, Guard, Rig, StreamRequest, check_supports, make_rig
from micropush.hardware.registry import backend
from micropush.loader import load_experiment, resolve_profile
from micropush.resources import builtin_names

ROOT = REPO.root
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


def _wait(rig: Any, seconds: float) -> None:
    """Read ``seconds`` of samples, 5 ms at a time (the rig's own rate)."""
    block = max(1, round(0.005 * rig.sample_rate_Hz))
    for _ in range(max(1, round(seconds / 0.005))):
        rig.read(block)


#: How far (s) a rig's samples may run ahead of the host's reads before a stream's end is
#: read: the PI recorder keeps recording while the host is held up (a busy machine).
_BACKLOG_S = 30.0


def _armed(rig: Any) -> Any:
    """``rig`` with its guard configured and tared at rest; its profile."""
    profile = resolve_profile(rig.name)
    rig.guard.configure(
        profile.detectors, force_limit_N=20e-6, fault_stall_s=0.01, baseline=profile.baseline
    )
    tare = rig.read(200).force
    rig.guard.tare(float(np.mean(tare)), float(np.std(tare)))
    return profile


def _zigzag(rig: Any, stream: Any, speed: float, every_s: float, changes: int) -> np.ndarray:
    """Steer ``stream`` at 45 deg and 135 deg in turn (y reverses, x runs on), ``every_s``
    each; the reported positions read meanwhile, 5 ms at a time."""
    stage = []
    block = round(0.005 * rig.sample_rate_Hz)
    for k in range(changes):
        v = speed / math.sqrt(2.0)
        assert stream.velocity((v, (-1) ** k * v)), stream.status.reason
        for _ in range(round(every_s / 0.005)):
            stage.append(rig.read(block).stage)
    return np.concatenate(stage)


def test_a_stream_turns_without_stopping_under_the_armed_guard(rig: Any) -> None:
    assert "streaming" in rig.capabilities
    _armed(rig)
    speed = 0.2e-3
    request = StreamRequest(speed, (100e-6, 100e-6), 5.0, 0.2, {"contact", "obstacle"})
    stream = rig.guard.stream(request)
    every = 0.035  # s a direction
    xy = _zigzag(rig, stream, speed, every, changes=8)
    stream.end()
    run_until_done(rig, stream.status, limit_s=_BACKLOG_S)
    assert stream.status.outcome == "stopped" and stream.status.event is None
    # the stage goes up and down in turn and, once it has started (the host may be
    # behind the samples it commands for), never holds still for 10 ms on the way
    y = xy[:, 1]
    assert np.ptp(y) > 0.5 * speed / math.sqrt(2.0) * every
    started = int(np.argmax(np.any(xy != xy[0], axis=1)))
    window = round(0.010 * rig.sample_rate_Hz)
    windows = np.lib.stride_tricks.sliding_window_view(xy[started:], window, axis=0)
    assert np.all(np.ptp(windows, axis=2).max(axis=1) > 0.0)
    _wait(rig, 0.02)
    held = rig.stage.position()
    _wait(rig, 0.02)
    assert rig.stage.position() == pytest.approx(held, abs=1e-9)


def test_a_stream_ends_at_its_duration(rig: Any) -> None:
    _armed(rig)
    stream = rig.guard.stream(StreamRequest(0.2e-3, (100e-6, 100e-6), 0.3, 0.2))
    for _ in range(40):
        if stream.status.done:
            break
        stream.velocity((0.0, -0.1e-3))
        _wait(rig, 0.01)
    run_until_done(rig, stream.status, limit_s=_BACKLOG_S)
    assert stream.status.outcome == "arrived" and stream.status.reason == "duration"
    took = (stream.status.stop_sample - stream.status.start_sample) / rig.sample_rate_Hz
    assert 0.3 <= took <= 0.3 + 0.05


def test_a_command_beyond_the_bounds_aborts_the_stream_and_stops(rig: Any) -> None:
    _armed(rig)
    stream = rig.guard.stream(StreamRequest(0.2e-3, (50e-6, 50e-6), 5.0, 0.2))
    assert stream.velocity((0.0, -0.2e-3))
    _wait(rig, 0.02)
    assert not stream.velocity((0.0, -0.5e-3))  # beyond the speed bound: not sent
    run_until_done(rig, stream.status, limit_s=_BACKLOG_S)
    assert stream.status.outcome == "aborted" and stream.status.reason == "speed"
    assert not stream.status.success
    _wait(rig, 0.03)
    held = rig.stage.position()
    _wait(rig, 0.03)
    assert rig.stage.position() == pytest.approx(held, abs=1e-9)

    x, y = rig.stage.position()
    stream = rig.guard.stream(StreamRequest(0.2e-3, (50e-6, 50e-6), 5.0, 0.2))
    assert not stream.setpoint((x, y - 80e-6))  # outside the travel box
    run_until_done(rig, stream.status, limit_s=_BACKLOG_S)
    assert stream.status.outcome == "aborted" and stream.status.reason == "travel"


def test_a_stream_reaching_the_edge_of_its_box_is_aborted(rig: Any) -> None:
    _armed(rig)
    _, y0 = rig.stage.position()
    stream = rig.guard.stream(StreamRequest(0.5e-3, (20e-6, 20e-6), 5.0, 0.2))
    for _ in range(30):
        if stream.status.done:
            break
        stream.velocity((0.0, -0.5e-3))
        _wait(rig, 0.01)
    run_until_done(rig, stream.status, limit_s=_BACKLOG_S)
    assert stream.status.outcome == "aborted" and stream.status.reason == "travel"
    _wait(rig, 0.03)
    assert rig.stage.position()[1] >= y0 - 20e-6 - 1e-6


def test_a_silent_host_leaves_the_stage_holding_within_one_timeout(rig: Any) -> None:
    _armed(rig)
    timeout = 0.05
    stream = rig.guard.stream(StreamRequest(0.2e-3, (100e-6, 100e-6), 5.0, timeout))
    stream.velocity((0.0, -0.2e-3))
    _wait(rig, 0.005)
    last = rig.samples  # the host falls silent here
    beat = getattr(rig, "last_heartbeat", None)
    if beat is not None:
        # a target runs ahead of the samples the host has read: its last command arrived
        # by the sample of the target's latest heartbeat at the latest
        last = max(last, beat.sample)
    y_last = rig.stage.position()[1]
    run_until_done(rig, stream.status, limit_s=_BACKLOG_S)
    assert stream.status.outcome == "aborted" and stream.status.reason == "silence"
    _wait(rig, 0.05)
    held = rig.stage.position()
    _wait(rig, 0.03)
    assert rig.stage.position() == pytest.approx(held, abs=1e-9)
    # it ran on for one timeout at most (plus the stop at the stage's deceleration)
    assert y_last - held[1] <= 0.2e-3 * (timeout + 0.005) + 1e-6
    if rig.guard.site == "device":  # the device's own watchdog stopped it
        assert stream.status.stop_sample - last <= round((timeout + 0.01) * rig.sample_rate_Hz)
