"""The target emulator and the host rig in one process, over a python-can ``virtual`` bus.

Emulator and host share the interpreter here, so these tests use the one-process heartbeat
timeout of 200 ms (``ONE_PROCESS_HEARTBEAT`` in ``conftest.py`` says why), except the test
of a lost host heartbeat, which keeps the built-in 15 ms: it runs with the garbage
collector held off (a full collection stalls both sides at once) and judges only the
target, whose loop does not judge the host after a stall of its own.
"""

from __future__ import annotations

import contextlib
import gc
import json
import math
import queue
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import can
import numpy as np
import pytest

from micropush.emulate.rt_target import RECEIVER_BEHIND_TIMEOUTS, TargetEmulator, target_physics
from micropush.emulate.socketcand import SocketcandServer
from micropush.errors import HardwareError, SafetyViolation
from micropush.hardware.block import SampleBlock
from micropush.hardware.rt.messages import (
    Control,
    Decoder,
    Fault,
    GuardedMove,
    HostHeartbeat,
    ParamAck,
    ParamSet,
    RtMessage,
    TelemetrySample,
    encode,
)
from micropush.hardware.rt.params import MAX_DETECTORS
from micropush.hardware.rt.rig import RtTargetRig
from micropush.hardware.status import MoveStatus
from micropush.loader import resolve_macro, resolve_profile
from micropush.record import read_signals, read_summary
from micropush.runtime.session import run_experiment
from micropush.signals.detectors import DETECTOR_KINDS
from micropush.spec.profile import HeartbeatSpec, RtProfileSpec, SimulatedProfileSpec

from .conftest import ROOT

pytestmark = pytest.mark.timing

Emulate = Callable[..., TargetEmulator]

#: Speed of the guarded and plain moves, m/s.
SPEED = 0.2e-3


# ---------------------------------------------------------------------- helpers


def read_until_done(rig: RtTargetRig, status: MoveStatus, *, limit_s: float = 5.0) -> SampleBlock:
    """Read blocks until ``status`` completes (at most ``limit_s`` of samples); all the
    samples read, as one block."""
    blocks = []
    last = rig.samples + round(limit_s * rig.sample_rate_Hz)
    while not status.done:
        assert rig.samples < last, f"{status} did not end within {limit_s} s"
        blocks.append(rig.read(50))
    return join(blocks)


def wait_for(predicate: Callable[[], bool], timeout_s: float = 1.0) -> bool:
    """Whether ``predicate`` came true within ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.002)
    return True


def join(blocks: Sequence[SampleBlock]) -> SampleBlock:
    """Contiguous blocks as one."""
    return SampleBlock(
        first_sample=blocks[0].first_sample,
        t=np.concatenate([b.t for b in blocks]),
        force=np.concatenate([b.force for b in blocks]),
        stage=np.concatenate([b.stage for b in blocks]),
        frames=tuple(f for b in blocks for f in b.frames),
        events=tuple(e for b in blocks for e in b.events),
        zero=np.concatenate([b.zero for b in blocks if b.zero is not None]),
    )


def tap(emulator: TargetEmulator, kind: str) -> list[tuple[float, RtMessage]]:
    """Every message the emulator sends (``kind="sent"``), handles (``"handled"``) or
    hears from the host's heartbeat (``"heard"``) from now on, with the emulator's
    monotonic time of it."""
    seen: list[tuple[float, RtMessage]] = []
    name = {"sent": "_send", "handled": "_handle", "heard": "_hear"}[kind]
    original = getattr(emulator, name)

    def wrapped(msg: RtMessage) -> Any:
        seen.append((time.monotonic(), msg))
        return original(msg)

    setattr(emulator, name, wrapped)
    return seen


@contextlib.contextmanager
def no_garbage_collection() -> Iterator[None]:
    """No automatic garbage collection in the block. A full collection of this process's
    heap holds every thread, the emulator's fast loop with them, for 0.1 s and more: a
    one-process artefact (a target is a process of its own), which would make the target's
    stop late."""
    gc.collect()
    gc.disable()
    try:
        yield
    finally:
        gc.enable()


def target_stages(profile: RtProfileSpec) -> Any:
    """The stages the emulated target of ``profile`` plays."""
    base = resolve_profile("simulated")
    assert isinstance(base, SimulatedProfileSpec)
    return target_physics(profile, base).stages


def guard_settings(profile: RtProfileSpec) -> dict[str, Any]:
    """The guard's settings a run of ``profile`` loads, apart from the detectors."""
    return {
        "force_limit_N": profile.limits.force,
        "fault_stall_s": profile.runtime.fault_stall,
        "baseline": profile.baseline,
    }


def tare(rig: RtTargetRig, n: int = 100) -> tuple[float, float]:
    """Tare the target on ``n`` samples at rest; the offset and the noise, N."""
    force = rig.read(n).force
    offset, noise = float(np.mean(force)), float(np.std(force))
    rig.guard.tare(offset, noise)
    return offset, noise


def near_the_part(experiment: Any, gap_m: float) -> Any:
    """``experiment`` with the pusher starting ``gap_m`` in front of the part's near edge."""
    vertices = np.asarray(experiment.workpiece.shape.vertices())
    edge = experiment.scene.pose.y + float(vertices[:, 1].min())
    scene = experiment.scene.model_copy(update={"pusher_start": (0.0, edge - gap_m)})
    return experiment.model_copy(update={"scene": scene})


def macros(name: str) -> Any:
    return resolve_macro(name, base_dir=ROOT / "experiments")


def jsonl(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def record_is_intact(run_dir: Path, rate: float) -> dict[str, np.ndarray]:
    """Check a run directory reads in full (summary, signals of one length sampled at
    ``rate``, JSON lines); its signals."""
    summary = read_summary(run_dir)
    signals = read_signals(run_dir)
    assert {"t", "force", "stage", "zero"} <= set(signals)
    lengths = {name: len(v) for name, v in signals.items()}
    assert len(set(lengths.values())) == 1, lengths
    assert summary.samples == lengths["t"] > 0
    np.testing.assert_allclose(np.diff(signals["t"]), 1 / rate, rtol=1e-9)
    jsonl(run_dir / "events.jsonl")
    jsonl(run_dir / "transitions.jsonl")
    return signals


# ---------------------------------------------------------------------- streaming


def test_opening_the_rig_starts_a_run_that_streams_every_sample(
    rt_profile: RtProfileSpec, push_once: Any, emulate: Emulate
) -> None:
    emulator = emulate(rt_profile, push_once)
    assert emulator.state == "boot" and emulator.runs == 0
    rate = rt_profile.sample_rate
    with RtTargetRig(rt_profile, push_once, 0) as rig:
        assert emulator.state == "idle" and emulator.runs == 1
        first, second = rig.read(400), rig.read(350)
        assert (len(first), len(second)) == (400, 350)
        assert (first.first_sample, second.first_sample, rig.samples) == (0, 400, 750)
        blk = join([first, second])
        # contiguous samples at the profile's rate, numbered from the run's start
        np.testing.assert_allclose(blk.t, np.arange(1, 751) / rate, rtol=1e-12)
        # the force: finite, its noise what the target's sensor states
        assert np.all(np.isfinite(blk.force))
        stated = rt_profile.sensor.noise_rms
        assert 0.6 * stated < float(np.std(blk.force)) < 1.5 * stated
        # the stage where the scene puts the pusher, to the axes' resolution
        start = np.array(push_once.scene.pusher_start)
        stages = emulator.physics.stages
        resolution = np.array([stages.x.resolution, stages.y.resolution])
        assert np.all(np.abs(blk.stage - start) <= resolution + 1e-12)
        # the vision system's pose estimates at its frame rate, each on its sample
        assert rig.camera is not None and rt_profile.vision is not None
        frame_rate = rt_profile.vision.frame_rate
        times = np.array([f.t for f in blk.frames])
        assert abs(len(times) - 0.75 * frame_rate) <= 1.5
        assert np.all(np.abs(np.diff(times) - 1 / frame_rate) <= 1 / rate + 1e-9)
        assert np.all(np.isin(np.round(times * rate), np.round(blk.t * rate)))
        pose = np.array([f.pose_estimate for f in blk.frames])
        scene = push_once.scene.pose
        assert np.all(np.abs(pose[:, :2] - (scene.x, scene.y)) < 5e-6)
        assert np.all(np.abs(pose[:, 2] - scene.theta) < math.radians(1))
    assert wait_for(lambda: emulator.state == "boot")  # the host ended the run on close


def test_a_world_slower_than_real_time_stretches_the_clock_and_keeps_the_link(
    rt_profile: RtProfileSpec, push_once: Any, emulate: Emulate
) -> None:
    emulator = emulate(rt_profile, push_once)
    step = emulator._step
    held: list[int] = []

    def slow_step(n: int) -> None:
        rig = emulator._rig
        if not held and rig is not None and rig.samples >= 300:
            held.append(rig.samples)
            time.sleep(0.3)  # a world that takes 0.3 s for a sample, the GIL let go
        step(n)

    emulator._step = slow_step  # type: ignore[method-assign]
    timeout = float(rt_profile.heartbeat.timeout)
    with RtTargetRig(rt_profile, push_once, 0) as rig:
        blk = join([rig.read(250) for _ in range(4)])  # raises on a lost link or sample
        assert held and emulator.faults == [] and emulator.state == "idle"
        np.testing.assert_array_equal(np.round(blk.t * rt_profile.sample_rate), np.arange(1, 1001))
    # behind by the timeout at most, then the clock stretches by the rest of the hold
    assert emulator.overruns >= 1
    assert 0.3 - timeout - 0.05 <= emulator.stretched_s <= 0.3 + 0.05


def test_a_receiver_that_breaks_ends_the_run_in_one_line_instead_of_hanging(
    rt_profile: RtProfileSpec, push_once: Any, emulate: Emulate
) -> None:
    emulate(rt_profile, push_once)
    with RtTargetRig(rt_profile, push_once, 0) as rig:
        rig.read(50)

        def broken(msg: RtMessage, sent: float = 0.0) -> None:
            raise ValueError("a bug")

        rig._dispatch = broken  # type: ignore[method-assign]
        start = time.monotonic()
        with pytest.raises(HardwareError) as caught:
            rig.read(500)
        assert time.monotonic() - start < 0.2
        assert str(caught.value) == "realtime target: the receiver failed: ValueError: a bug"


def test_a_receiver_held_up_while_the_heartbeat_thread_runs_does_not_lose_the_target(
    rt_profile: RtProfileSpec, push_once: Any, emulate: Emulate
) -> None:
    emulate(rt_profile, push_once)
    timeout = float(rt_profile.heartbeat.timeout)
    with RtTargetRig(rt_profile, push_once, 0) as rig:
        rig.read(50)
        dispatch = rig._dispatch
        held: list[float] = []

        def held_up(msg: RtMessage, sent: float = 0.0) -> None:
            if not held:
                held.append(time.monotonic())
                time.sleep(2.5 * timeout)  # this thread only: the heartbeats go on
            dispatch(msg, sent)

        rig._dispatch = held_up  # type: ignore[method-assign]
        blk = join([rig.read(250) for _ in range(4)])  # raises on a lost link
        assert held
        assert len(blk) == 1000 and np.all(np.diff(np.round(blk.t * rt_profile.sample_rate)) == 1)


def test_a_target_without_vision_sends_no_frames(
    rt_profile: RtProfileSpec, push_once: Any, emulate: Emulate
) -> None:
    profile = rt_profile.model_copy(update={"vision": None})
    emulate(profile, push_once)
    with RtTargetRig(profile, push_once, 0) as rig:
        assert rig.camera is None and "camera" not in rig.capabilities
        blk = rig.read(200)
        assert len(blk) == 200 and blk.frames == ()


# ---------------------------------------------------------------------- moves


def test_a_plain_move_arrives_and_a_stop_halts_the_next(
    rt_profile: RtProfileSpec, push_once: Any, emulate: Emulate
) -> None:
    emulator = emulate(rt_profile, push_once)
    y_axis = emulator.physics.stages.y
    with RtTargetRig(rt_profile, push_once, 0) as rig:
        rig.read(20)
        x0, y0 = rig.position
        # away from the part (it lies in +y), 40 um
        target = (x0, y0 - 40e-6)
        status = rig.stage.move(target, SPEED)
        assert not status.done
        moving = read_until_done(rig, status)
        assert status.outcome == "arrived" and status.success
        assert status.start_sample <= status.stop_sample < rig.samples
        assert emulator.state == "idle"
        # at speed on the way, then on the target once the carriage has caught up
        steps = -np.diff(moving.stage[:, 1]) * rig.sample_rate_Hz
        assert np.max(steps) == pytest.approx(SPEED, rel=0.1)
        settled = rig.read(50).stage
        assert np.all(np.abs(settled[-10:, 1] - target[1]) <= 2 * y_axis.resolution + 1e-12)
        assert np.all(settled[:, 0] == x0)

        # a long move, stopped after 0.1 s
        far = (x0, target[1] - 1e-3)
        status = rig.stage.move(far, SPEED)
        rig.read(100)
        asked = rig.samples
        rig.stage.stop()
        stopped = read_until_done(rig, status, limit_s=1.0)
        assert status.outcome == "stopped" and status.success
        # the target is at most a few blocks ahead of the host's reads
        assert asked <= status.stop_sample <= asked + 150
        assert emulator.state == "idle"
        after = np.concatenate([stopped.stage[:, 1], rig.read(100).stage[:, 1]])
        lag = SPEED / (2 * math.pi * y_axis.bandwidth)  # the carriage behind the setpoint
        travel_after = abs(after[-1] - after[status.stop_sample - stopped.first_sample])
        assert travel_after <= lag + 2 * y_axis.resolution
        assert np.ptp(after[-20:]) <= y_axis.resolution + 1e-12
        assert after[-1] > far[1] + 900e-6  # nowhere near the target


def test_a_guarded_move_stops_on_the_target_one_sample_after_contact(
    rt_profile: RtProfileSpec, push_once: Any, emulate: Emulate
) -> None:
    experiment = near_the_part(push_once, 30e-6)
    emulator = emulate(rt_profile, experiment)
    rate = rt_profile.sample_rate
    with RtTargetRig(rt_profile, experiment, 0) as rig:
        rig.guard.configure(rt_profile.detectors, **guard_settings(rt_profile))
        tare(rig)
        x, y = rig.position
        target = (x, y + 100e-6)  # through the part's edge, 30 um ahead
        status = rig.guard.move(target, SPEED, {"contact"})
        blk = read_until_done(rig, status, limit_s=2.0)
        assert status.outcome == "stopped"
        event = status.event
        assert event is not None and event.type == "contact"
        assert event.detector == "contact"  # the host's name of the detector's slot
        contacts = [e for e in blk.events if e.type == "contact"]
        assert contacts and contacts[0].sample == event.sample
        assert event.t == pytest.approx((event.sample + 1) / rate)
        # the guard's latency, then the stage's deceleration from SPEED
        assert status.stop_sample is not None
        latency = round(rt_profile.guard.latency * rate)
        y_axis = emulator.physics.stages.y
        deceleration = math.ceil(SPEED / y_axis.acceleration * rate)
        assert status.start_sample < event.sample < status.stop_sample
        assert status.stop_sample - event.sample <= latency + deceleration
        assert emulator.state == "idle"
        # contact came some 30 um on, at about SPEED, and the stage stayed there
        y_event = blk.stage[event.sample - blk.first_sample, 1]
        assert 20e-6 < y_event - y < 45e-6
        rest = np.concatenate([blk.stage[:, 1], rig.read(100).stage[:, 1]])
        lag = SPEED / (2 * math.pi * y_axis.bandwidth)
        assert rest[-1] - y_event <= lag + SPEED * (latency + deceleration) / rate + 2e-8
        assert np.ptp(rest[-20:]) <= y_axis.resolution + 1e-12


# ---------------------------------------------------------------------- settings


def test_settings_the_target_cannot_take_are_refused_clearly(
    rt_profile: RtProfileSpec, push_once: Any, emulate: Emulate, channel: str
) -> None:
    emulator = emulate(rt_profile, push_once)
    settings = guard_settings(rt_profile)
    contact = rt_profile.detectors["contact"]
    with RtTargetRig(rt_profile, push_once, 0) as rig:
        rig.read(50)
        too_many = {f"contact_{i}": contact for i in range(MAX_DETECTORS + 1)}
        with pytest.raises(HardwareError, match=r"at most 16 detectors, got 17"):
            rig.guard.configure(too_many, **settings)
        # refused before anything is sent
        with pytest.raises(HardwareError, match=r"ParamSet\.value: nan is not finite"):
            rig.guard.configure(rt_profile.detectors, **(settings | {"force_limit_N": math.nan}))
        # refused by the target
        with pytest.raises(
            HardwareError, match=r"refused force_limit \(slot 0\) = -2e-05: out_of_range"
        ):
            rig.guard.configure(rt_profile.detectors, **(settings | {"force_limit_N": -20e-6}))
        with pytest.raises(HardwareError, match=r"refused fault_stall \(slot 0\) = 0: out_of"):
            rig.guard.configure(rt_profile.detectors, **(settings | {"fault_stall_s": 0.0}))
        baseline = rt_profile.baseline.model_copy(update={"tau": -1.0})
        with pytest.raises(HardwareError, match=r"refused baseline_tau .*out_of_range"):
            rig.guard.configure(rt_profile.detectors, **(settings | {"baseline": baseline}))
        # a detector value each frame carries, but no detector takes: the target refuses
        # to arm it (and its loop lives on)
        bad = {"contact": contact.model_copy(update={"k_sigma": -1.0})}
        rig.guard.configure(bad, **settings)
        with pytest.raises(HardwareError, match=r"refused the tare: fault"):
            tare(rig)
        x, y = rig.position
        with pytest.raises(HardwareError, match=r"refused the move: fault"):
            rig.guard.move((x, y - 10e-6), SPEED, {"contact"})
        # a parameter in a slot where it has no place
        with can.Bus(interface="virtual", channel=channel, ignore_config=True) as probe:
            answers = ask(probe, [ParamSet("threshold", 1.0, 0), ParamSet("force_limit", 1.0, 3)])
        assert [a.result for a in answers] == ["unknown_param", "unknown_param"]
        # and then the settings of a run arm it
        rig.guard.configure(rt_profile.detectors, **settings)
        tare(rig)
        status = rig.guard.move((x, y - 10e-6), SPEED, {"contact"})
        read_until_done(rig, status)
        assert status.outcome == "arrived"
        assert emulator.faults == []


def test_a_new_load_replaces_the_detectors_of_the_last(
    rt_profile: RtProfileSpec, push_once: Any, emulate: Emulate
) -> None:
    experiment = near_the_part(push_once, 30e-6)
    emulate(rt_profile, experiment)
    contact = rt_profile.detectors["contact"]
    hair = DETECTOR_KINDS["threshold"].spec.model_validate(
        {"kind": "threshold", "event": "obstacle", "threshold": 1e-6}, context={"si": True}
    )

    def push(detectors: dict[str, Any]) -> list[tuple[str, str]]:
        """A run: load ``detectors``, approach until contact, push 40 um; its events."""
        with RtTargetRig(rt_profile, experiment, 0) as rig:
            rig.guard.configure(detectors, **guard_settings(rt_profile))
            tare(rig)
            x, y = rig.position
            status = rig.guard.move((x, y + 100e-6), SPEED, {"contact"})
            blocks = [read_until_done(rig, status)]
            assert status.outcome == "stopped"
            status = rig.stage.move((x, rig.position[1] + 40e-6), SPEED)
            blocks.append(read_until_done(rig, status))
            assert status.outcome == "arrived"
            assert np.max(blocks[-1].force) > 3e-6  # well past the hair's 1 uN
        return [(e.type, e.detector) for b in blocks for e in b.events]

    assert ("obstacle", "hair") in push({"contact": contact, "hair": hair})
    # the next run loads the contact detector alone: the hair is gone from its slot
    assert set(push({"contact": contact})) == {("contact", "contact")}


def ask(bus: can.BusABC, requests: Sequence[ParamSet]) -> list[ParamAck]:
    """Send ParamSet frames from a bus of its own; the target's answers to them."""
    decoder, answers = Decoder(), []
    for msg in requests:
        for frame in encode(msg):
            bus.send(frame)
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:
            frame = bus.recv(0.1)
            answer = decoder.decode(frame) if frame is not None else None
            if isinstance(answer, ParamAck) and (answer.param, answer.slot) == (
                msg.param,
                msg.slot,
            ):
                answers.append(answer)
                break
        else:
            raise AssertionError(f"no answer to {msg}")
    return answers


# ---------------------------------------------------------------------- runs


def test_a_whole_run_records_the_zero_the_target_used(
    rt_profile: RtProfileSpec, push_once: Any, emulate: Emulate, tmp_path: Path
) -> None:
    emulator = emulate(rt_profile, push_once)
    sent = tap(emulator, "sent")
    result = run_experiment(push_once, rt_profile, macros, out_dir=tmp_path / "run")
    assert result.summary.status == "succeeded", result.summary.reason
    assert result.summary.profile == "rt_target_can"
    signals = record_is_intact(result.run_dir, rt_profile.sample_rate)
    zero = signals["zero"]
    assert np.all(np.isfinite(zero))
    # the target's drift of the zero, sample by sample, as its frames carry it (0.1 nN
    # steps); the run is shorter than the telemetry counter's 65536 samples
    drift = np.full(len(zero), np.nan)
    for _, msg in sent:
        if isinstance(msg, TelemetrySample) and msg.counter < len(zero):
            drift[msg.counter] = round(msg.zero_drift_N * 1e10) / 1e10
    assert not np.any(np.isnan(drift))
    # less the drift, the zero is 0 before the first tare and each tare's offset after it
    tares = [e["value"] for e in jsonl(result.run_dir / "events.jsonl") if e["type"] == "tare"]
    assert len(tares) >= 2
    offset = zero - drift
    steps = np.flatnonzero(np.diff(offset) != 0) + 1
    levels = [offset[0], *offset[steps]]
    assert levels == pytest.approx([0.0, *tares], rel=1e-12, abs=1e-18)
    # a drift the tracker followed, within its limit
    assert 0 < np.max(np.abs(drift)) <= rt_profile.baseline.limit
    assert emulator.faults == []


@pytest.mark.parametrize("silence", ["emulator stopped", "heartbeats stopped"])
def test_a_silent_target_aborts_the_run_with_its_record_intact(
    rt_profile: RtProfileSpec, push_once: Any, emulate: Emulate, tmp_path: Path, silence: str
) -> None:
    emulator = emulate(rt_profile, push_once)
    silenced: list[float] = []

    def on_block(t: float, _state: str) -> None:
        if t >= 0.5 and not silenced:
            silenced.append(t)
            if silence == "emulator stopped":
                emulator.stop()
            else:
                emulator._heartbeat = lambda now: None  # type: ignore[method-assign]

    result = run_experiment(
        push_once, rt_profile, macros, out_dir=tmp_path / "run", on_block=on_block
    )
    summary = result.summary
    assert silenced
    assert summary.status == "aborted"
    timeout_ms = 1e3 * rt_profile.heartbeat.timeout
    how = "no frame of the target's for" if silence == "emulator stopped" else "frames went on"
    assert summary.reason.startswith(
        f"HardwareError: realtime target: no heartbeat for {timeout_ms:g} ms ("
    ), summary.reason
    assert how in summary.reason
    signals = record_is_intact(result.run_dir, rt_profile.sample_rate)
    assert silenced[0] <= signals["t"][-1] < silenced[0] + 1.0
    assert summary.virtual_time_s == pytest.approx(signals["t"][-1])


def test_a_target_that_stops_hearing_the_host_stops_within_20_ms(
    rt_profile_15ms: RtProfileSpec, push_once: Any, emulate: Emulate
) -> None:
    with no_garbage_collection():
        heard, sent = silence_the_host(rt_profile_15ms, push_once, emulate)
    timeout = rt_profile_15ms.heartbeat.timeout
    beats = [t for t, msg in heard if isinstance(msg, HostHeartbeat)]
    last = max(beats)
    # the target faulted once the timeout had passed, and within 20 ms
    faulted = [t for t, msg in sent if isinstance(msg, Fault)]
    assert len(faulted) == 1
    late_ms = 1e3 * (faulted[0] - last)
    assert 1e3 * timeout < late_ms <= 20.0, f"faulted {late_ms:.1f} ms after the last beat"
    # the stage: moving at speed until the timeout, still from 20 ms after the last beat
    samples = [(t, msg.stage_xy_m[1]) for t, msg in sent if isinstance(msg, TelemetrySample)]
    times = np.array([t for t, _ in samples])
    ys = np.array([p for _, p in samples])
    before = ys[(times > last - 0.1) & (times <= last)]
    assert np.ptp(before) == pytest.approx(0.1 * SLOW, rel=0.15)
    after = ys[times >= last + 0.020]
    assert len(after) > 100  # 0.1 s and more of telemetry after the stop
    y_axis = target_stages(rt_profile_15ms).y
    lag = SLOW / (2 * math.pi * y_axis.bandwidth)  # what the carriage had still to go
    assert np.ptp(after) <= lag + y_axis.resolution + 1e-12


#: Speed of the move the host's heartbeat stops, m/s.
SLOW = 50e-6


def silence_the_host(
    profile: RtProfileSpec, experiment: Any, emulate: Emulate
) -> tuple[list[tuple[float, RtMessage]], list[tuple[float, RtMessage]]]:
    """Start a slow move, stop the host's heartbeat, and wait for the target to fault; what
    the host heartbeats the target heard and what it sent meanwhile, timed."""
    emulator = emulate(profile, experiment)
    heard, sent = tap(emulator, "heard"), tap(emulator, "sent")
    with RtTargetRig(profile, experiment, 0) as rig:
        rig.read(20)
        x, y = rig.position
        status = rig.stage.move((x, y - 1e-3), SLOW)  # away from the part, 20 s long
        rig.read(300)
        assert not status.done and emulator.faults == []
        # silence the host's heartbeat (on a virtual bus the rig sends it itself)
        send = rig.send

        def no_heartbeat(msg: RtMessage) -> None:
            if not isinstance(msg, HostHeartbeat):
                send(msg)

        silenced = time.monotonic()
        rig.send = no_heartbeat  # type: ignore[method-assign]
        with pytest.raises(HardwareError, match=r"realtime target faulted: heartbeat_lost"):
            rig.read(1000)
        time.sleep(0.15)  # the target goes on streaming, in state fault
        assert emulator.state == "fault"
    assert [f.code for f in emulator.faults] == ["heartbeat_lost"]
    last = max(t for t, msg in heard if isinstance(msg, HostHeartbeat))
    assert last <= silenced + 0.005  # one may have been on its way
    return heard, sent


# ---------------------------------------------------------------------- bad input


#: Frames of no message of the set, or of one but malformed.
GARBAGE = (
    can.Message(arbitration_id=0x7FF, data=b"\x01\x02", is_extended_id=False),  # unknown id
    can.Message(arbitration_id=0x100, data=b"\x00\x01\x02", is_extended_id=False),  # short
    can.Message(arbitration_id=0x030, data=b"\xff", is_extended_id=False),  # Event, 1 byte
    can.Message(arbitration_id=0x300, data=bytes([200, 0, 99, 0, 0, 0, 0])),  # bad codes
    can.Message(arbitration_id=0x070, data=bytes([1, 17, 0, 0, 0, 0])),  # ParamSet slot 17
    can.Message(arbitration_id=0x041, data=bytes(8)),  # GuardedMoveGo of move 0, alone
    can.Message(arbitration_id=0x12345, data=b"\x00", is_extended_id=True),  # extended id
    can.Message(arbitration_id=0x400, is_remote_frame=True, dlc=1),  # remote frame
)


@pytest.mark.parametrize("heard_by", ["both sides", "the host"])
def test_garbage_on_the_bus_crashes_neither_side(
    rt_profile: RtProfileSpec,
    push_once: Any,
    emulate: Emulate,
    channel: str,
    tmp_path: Path,
    heard_by: str,
) -> None:
    emulator = emulate(rt_profile, push_once)
    sent_in: list[float] = []
    with can.Bus(interface="virtual", channel=channel, ignore_config=True) as third:
        # a virtual bus does not hand a frame back to its sender: frames from the target's
        # own bus reach the host alone
        bus = third if heard_by == "both sides" else emulator.bus

        def on_block(t: float, _state: str) -> None:
            sent_in.append(t)
            for frame in GARBAGE:
                bus.send(frame)

        result = run_experiment(
            push_once, rt_profile, macros, out_dir=tmp_path / "garbage", on_block=on_block
        )
    summary = result.summary
    assert sent_in
    if heard_by == "the host":
        assert len(sent_in) > 20  # all the run long
        assert summary.status == "succeeded", summary.reason
        assert emulator.faults == []
    else:
        # a clean end: the target faults on the first frame it cannot read, and says so
        assert summary.status == "aborted"
        assert summary.reason.startswith("HardwareError: realtime target faulted: bad_frame")
        assert {f.code for f in emulator.faults} == {"bad_frame"}
    record_is_intact(result.run_dir, rt_profile.sample_rate)
    # both sides live on: the same target runs the experiment again
    assert len(emulator._threads) == 3 and all(t.is_alive() for t in emulator._threads)
    again = run_experiment(push_once, rt_profile, macros, out_dir=tmp_path / "again")
    assert again.summary.status == "succeeded", again.summary.reason


def test_a_frame_the_target_cannot_read_stops_it(
    rt_profile: RtProfileSpec, push_once: Any, emulate: Emulate, channel: str
) -> None:
    emulator = emulate(rt_profile, push_once)
    sent = tap(emulator, "sent")
    y_axis = emulator.physics.stages.y
    with (
        RtTargetRig(rt_profile, push_once, 0) as rig,
        can.Bus(interface="virtual", channel=channel, ignore_config=True) as third,
    ):
        rig.read(20)
        x, y = rig.position
        rig.stage.move((x, y - 1e-3), SPEED)
        rig.read(100)
        third.send(GARBAGE[0])
        with pytest.raises(HardwareError, match=r"realtime target faulted: bad_frame at sample"):
            rig.read(1000)
        # the target holds in fault, its stage stopped, as its Fault frame says
        assert emulator.state == "fault"
        time.sleep(0.1)
    (fault,) = emulator.faults
    assert fault.code == "bad_frame" and fault.move_id > 0
    ys = [m.stage_xy_m[1] for _, m in sent if isinstance(m, TelemetrySample)]
    assert len(ys) > fault.sample + 60
    moving, stopped = ys[fault.sample - 50 : fault.sample], ys[fault.sample + 10 :]
    assert np.ptp(moving) == pytest.approx(50 * SPEED / rt_profile.sample_rate, rel=0.1)
    lag = SPEED / (2 * math.pi * y_axis.bandwidth)
    assert np.ptp(stopped) <= lag + y_axis.resolution + 1e-12


def test_a_command_out_of_range_is_refused_before_it_is_sent(
    rt_profile: RtProfileSpec, push_once: Any, emulate: Emulate
) -> None:
    emulator = emulate(rt_profile, push_once)
    handled = tap(emulator, "handled")
    with RtTargetRig(rt_profile, push_once, 0) as rig:
        rig.read(20)
        x, y = rig.position
        with pytest.raises(
            HardwareError,
            match=r"GuardedMoveTarget\.target_y: 0\.009 m is out of range "
            r"\[-0\.008388608, 0\.008388607\] m",
        ):
            rig.stage.move((x, 9e-3), SPEED)
        with pytest.raises(HardwareError, match=r"GuardedMoveGo\.speed: 0\.02 m/s is out of range"):
            rig.stage.move((x, y - 10e-6), 20e-3)
        with pytest.raises(HardwareError, match=r"GuardedMoveGo\.until: teleport cannot end"):
            rig.guard.move((x, y - 10e-6), SPEED, {"teleport"})
        assert not [m for _, m in handled if isinstance(m, GuardedMove)]
        # within the frame's range but past the stage's travel: the target refuses it
        with pytest.raises(SafetyViolation, match=r"outside its travel"):
            rig.stage.move((x, 6e-3), SPEED)
        assert [m.target_xy_m for _, m in handled if isinstance(m, GuardedMove)] == [(x, 6e-3)]
        # and the link goes on
        status = rig.stage.move((x, y - 10e-6), SPEED)
        read_until_done(rig, status)
        assert status.outcome == "arrived"
    assert emulator.faults == []


def test_over_socketcand_the_hosts_beats_are_heard_in_the_servers_reader_thread(
    push_once: Any,
) -> None:
    profile = resolve_profile("rt_target_can")
    assert isinstance(profile, RtProfileSpec)
    server = SocketcandServer(channel=profile.can.channel)
    emulator = TargetEmulator(server.bus, profile, push_once)
    heard_in: list[str] = []
    hear = emulator._tap

    def noting_tap(frame: can.Message) -> bool:
        taken = hear(frame)
        if taken:
            heard_in.append(threading.current_thread().name)
        return taken

    server.bus.tap = noting_tap  # type: ignore[attr-defined]
    with (
        emulator,
        server,
        can.Bus(interface="socketcand", host="127.0.0.1", port=server.port, channel="can0") as host,
    ):
        (beat,) = encode(HostHeartbeat(1))
        host.send(beat)
        assert wait_for(lambda: emulator._host_seen > 0.0)
        assert heard_in and all(name.endswith("-rx") for name in heard_in)
        assert emulator.faults == []
        # a frame with the heartbeat's id but not its length is no heartbeat: the fast
        # loop gets it, cannot read it, and faults as on any bad frame
        host.send(
            can.Message(
                arbitration_id=beat.arbitration_id, data=b"\x01\x02\x03", is_extended_id=False
            )
        )
        assert wait_for(lambda: [f.code for f in emulator.faults] == ["bad_frame"])


def test_over_socketcand_beats_waiting_behind_the_targets_own_reader_are_no_silence(
    push_once: Any,
) -> None:
    # a 100 ms timeout: this process is host and target, and its collections are its own
    beats = HeartbeatSpec.model_validate({"period": "5 ms", "timeout": "100 ms"})
    built_in = resolve_profile("rt_target_can")
    assert isinstance(built_in, RtProfileSpec)
    profile = built_in.model_copy(update={"heartbeat": beats})
    timeout = float(beats.timeout)
    server = SocketcandServer(channel=profile.can.channel)
    emulator = TargetEmulator(server.bus, profile, push_once)
    hear = emulator._tap
    holds: queue.Queue[float] = queue.Queue()

    def holding_tap(frame: can.Message) -> bool:
        with contextlib.suppress(queue.Empty):
            time.sleep(holds.get_nowait())  # the reader, held up with a frame in hand
        return hear(frame)

    server.bus.tap = holding_tap  # type: ignore[attr-defined]
    halt = threading.Event()
    with (
        no_garbage_collection(),
        emulator,
        server,
        can.Bus(interface="socketcand", host="127.0.0.1", port=server.port, channel="can0") as host,
    ):

        def beat() -> None:
            n = 0
            while not halt.wait(float(beats.period)):
                n = (n + 1) & 0xFF
                host.send(encode(HostHeartbeat(n))[0])

        beater = threading.Thread(target=beat)
        beater.start()
        try:
            host.send(encode(Control("start_run"))[0])
            assert wait_for(lambda: emulator.state == "idle", 10.0)
            started = time.monotonic()
            assert wait_for(lambda: emulator._host_seen > started)  # the beats come in
            # held for 2.5 timeouts, while the host beats on: its beats wait, unread
            holds.put(2.5 * timeout)
            time.sleep(4 * timeout)
            assert emulator.faults == [] and emulator.state == "idle"
            assert emulator.host_watch_deferred > 0
            # held past the bound: the host is lost all the same
            holds.put((RECEIVER_BEHIND_TIMEOUTS + 2) * timeout)
            assert wait_for(lambda: emulator.state == "fault", 10 * timeout)
            assert [f.code for f in emulator.faults] == ["heartbeat_lost"]
        finally:
            halt.set()
            beater.join()
