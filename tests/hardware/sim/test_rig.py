"""The simulated rig: forward only, block sizes do not matter, both guard sites, truth
kept apart, faults, seeds."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest
from repo_paths import REPO

from micropush.errors import ConnectionFailed, HardwareError
from micropush.hardware.block import SampleBlock
from micropush.hardware.sim.rig import SimulatedRig
from micropush.loader import load_experiment, resolve_profile
from micropush.spec.profile import FaultSpec, GuardSpec, RotationStageSpec

ROOT = REPO.root
PUSH_ONCE = ROOT / "experiments" / "push_once.yaml"
N = 3000
GAP = 20e-6
SPEED = 0.2e-3
DEG = math.pi / 180


class Tap:
    """A truth sink that keeps every block of rows."""

    def __init__(self) -> None:
        self.channels: list[tuple[str, str, int, str]] = []
        self.rows: list[dict[str, np.ndarray]] = []

    def declare(self, channels: list[tuple[str, str, int, str]]) -> None:
        self.channels = channels

    def append(self, rows: Any) -> None:
        self.rows.append({k: np.array(v) for k, v in rows.items()})

    def channel(self, name: str) -> np.ndarray:
        return np.concatenate([r[name] for r in self.rows])


@dataclass
class Run:
    blocks: list[SampleBlock] = field(default_factory=list)
    tap: Tap = field(default_factory=Tap)

    def cat(self, name: str) -> np.ndarray:
        return np.concatenate([getattr(b, name) for b in self.blocks])


@pytest.fixture(scope="module")
def base() -> tuple[Any, Any]:
    return load_experiment(PUSH_ONCE), resolve_profile("simulated")


def new_rig(base: tuple[Any, Any], seed: int = 3, tap: Tap | None = None, **profile: Any):
    experiment, prof = base
    v = experiment.workpiece.shape.vertices()
    start = (0.0, experiment.scene.pose.y + float(np.min(v[:, 1])) - GAP)
    scene = experiment.scene.model_copy(update={"pusher_start": start})
    return SimulatedRig(
        prof.model_copy(update=profile),
        experiment.model_copy(update={"scene": scene}),
        seed,
        truth=tap,
    )


def configure(rig: SimulatedRig, limit: float = 20e-6) -> None:
    p = rig.profile
    rig.guard.configure(p.detectors, force_limit_N=limit, fault_stall_s=10e-3, baseline=p.baseline)
    rig.guard.tare(float(p.sensor.offset), float(p.sensor.noise_rms))


def push(
    base: tuple[Any, Any], sizes: list[int], until: set[str] | None, seed: int = 3, **profile: Any
) -> tuple[Run, Any]:
    run = Run()
    rig = new_rig(base, seed, run.tap, **profile)
    with rig:
        configure(rig)
        x, y = rig.stage.position()
        target = (x, y + 2 * SPEED * N / rig.sample_rate_Hz)
        status = (
            rig.guard.move(target, SPEED, until)
            if until is not None
            else rig.stage.move(target, SPEED)
        )
        for n in sizes:
            run.blocks.append(rig.read(n))
    return run, status


def random_sizes(rng: np.random.Generator, n: int) -> list[int]:
    sizes: list[int] = []
    while sum(sizes) < n:
        sizes.append(int(rng.integers(1, 400)) if rng.random() < 0.8 else int(rng.integers(1, 4)))
    sizes[-1] -= sum(sizes) - n
    return [s for s in sizes if s > 0]


def test_blocks_carry_only_what_a_rig_measures(base: tuple[Any, Any]) -> None:
    run, _ = push(base, [N], None)
    blk = run.blocks[0]
    assert set(vars(blk)) == {"first_sample", "t", "force", "stage", "frames", "events", "zero"}
    names = [c[0] for c in run.tap.channels]
    assert names == [
        "force_true",
        "stage_actual",
        "contact",
        "obstacle",
        "slipping",
        "pose_workpiece",
    ]
    assert run.tap.channel("contact").any()  # the scenario touches the part
    assert len(run.tap.channel("force_true")) == N


@pytest.mark.parametrize("seed", [0, 1])
def test_block_sizes_do_not_change_anything_even_a_device_stop(
    base: tuple[Any, Any], seed: int
) -> None:
    whole, st_whole = push(base, [N], {"contact"})
    split, st_split = push(base, random_sizes(np.random.default_rng(seed), N), {"contact"})
    assert st_whole.outcome == st_split.outcome == "stopped"
    assert st_whole.event == st_split.event and st_whole.stop_sample == st_split.stop_sample
    for name in ("t", "force", "stage", "zero"):
        np.testing.assert_array_equal(split.cat(name), whole.cat(name), err_msg=name)
    for name in ("force_true", "stage_actual", "pose_workpiece", "contact"):
        np.testing.assert_array_equal(split.tap.channel(name), whole.tap.channel(name))
    fa = [f for b in whole.blocks for f in b.frames]
    fb = [f for b in split.blocks for f in b.frames]
    assert len(fa) == len(fb) > 0
    assert all(np.array_equal(a.vertices_m, b.vertices_m) for a, b in zip(fa, fb, strict=True))


def test_device_guard_stops_latency_samples_after_the_event(base: tuple[Any, Any]) -> None:
    run, status = push(base, [N], {"contact"})
    ev = status.event
    assert ev is not None and ev.type == "contact"
    # the setpoint slows down from the sample `latency` after the event on: at 0.2 mm/s
    # and 1 m/s**2 it is still at the end of the second slowing sample
    latency = round(base[1].guard.latency * base[1].sample_rate)
    decel = SPEED / base[1].stages.y.acceleration * base[1].sample_rate
    assert status.stop_sample == ev.sample + latency + int(np.ceil(decel)) - 1
    actual = run.tap.channel("stage_actual")[:, 1]
    v = np.diff(actual) * base[1].sample_rate
    assert v[ev.sample - 1] == pytest.approx(SPEED, rel=0.02)  # still at speed at the event
    # the carriage catches up the servo lag (speed / (2 pi bandwidth)) and stays there
    lag = SPEED / (2 * np.pi * base[1].stages.y.bandwidth)
    travel = actual[-1] - actual[ev.sample]
    assert lag < travel < lag + 2 * SPEED * (latency + decel) / base[1].sample_rate + 0.02e-6
    assert np.ptp(actual[-300:]) < 1e-9
    # and the event is the first sample of the detector's own level crossing
    assert ev.sample in [e.sample for b in run.blocks for e in b.events if e.type == "contact"]


def test_host_stop_reaches_the_stage_after_the_link_latency(base: tuple[Any, Any]) -> None:
    host = base[1].guard.model_copy(update={"site": "host"})
    rig = new_rig(base, guard=host)
    with rig:
        x, y = rig.stage.position()
        status = rig.stage.move((x, y + 100e-6), SPEED)
        rig.read(500)
        rig.stage.stop()
        link = round(host.link_latency * rig.sample_rate_Hz)
        rig.read(500)
        assert status.outcome == "stopped"
        assert status.stop_sample == 500 + link + 1  # one sample of deceleration
        # its guard is the host's, and guards nothing before the runtime configures it
        assert rig.guard.site == "host" and rig.guard.latency_s == host.link_latency
        with pytest.raises(HardwareError, match="not been configured"):
            rig.guard.move((x, y), SPEED, {"contact"})


def test_a_move_that_cannot_end_times_out(base: tuple[Any, Any]) -> None:
    policy = base[1].runtime.model_copy(
        update={"move_timeout_factor": 1.0, "move_timeout_margin": 0.01}
    )
    rig = new_rig(base, runtime=policy)
    with rig:
        x, y = rig.stage.position()
        status = rig.stage.move((x, y + 50e-6), SPEED)  # 0.25 s planned
        while not status.done:
            rig.read(500)
    # arrives on time: no timeout
    assert status.outcome == "arrived"
    rig = new_rig(base, runtime=policy)
    with rig:
        x, y = rig.stage.position()
        status = rig.stage.move((x, y + 50e-6), SPEED)
        status.deadline_s = 0.1  # a device that set a deadline shorter than the move
        while not status.done:
            rig.read(500)
    assert status.outcome == "timeout" and not status.success
    assert status.stop_sample < 0.25 * rig.sample_rate_Hz


def test_a_sensor_fault_stops_the_move_on_the_device(base: tuple[Any, Any]) -> None:
    faults = [FaultSpec(device="force", kind="nan", at="0.1 s")]
    run, status = push(base, [N], set(), faults=faults)
    assert status.event is not None and status.event.type == "fault"
    assert status.event.sample == 1000 and status.event.detail == "non-finite sample"
    assert np.all(np.isnan(run.cat("force")[1000:])) and np.all(
        np.isfinite(run.cat("force")[:1000])
    )


def test_connection_failures_are_reported_together(base: tuple[Any, Any]) -> None:
    faults = [
        FaultSpec(device="camera", kind="no_connection"),
        FaultSpec(device="force", kind="no_connection"),
    ]
    rig = new_rig(base, faults=faults)
    with pytest.raises(ConnectionFailed) as info:
        rig.open()
    assert set(info.value.errors) == {"camera", "force"}
    text = str(info.value)
    assert "camera: simulated camera: no answer" in text and "force:" in text
    rig.close()
    rig.close()  # closing twice is harmless


def test_no_camera_means_no_frames_and_no_capability(base: tuple[Any, Any]) -> None:
    rig = new_rig(base, camera=None)
    with rig:
        blk = rig.read(1000)
    assert rig.camera is None and blk.frames == ()
    assert "camera" not in rig.capabilities and {"stage", "force"} <= rig.capabilities


def test_same_seed_same_samples_other_seed_other_noise(base: tuple[Any, Any]) -> None:
    a, _ = push(base, [N], {"contact"}, seed=3)
    b, _ = push(base, [N], {"contact"}, seed=3)
    c, _ = push(base, [N], {"contact"}, seed=4)
    np.testing.assert_array_equal(a.cat("force"), b.cat("force"))
    assert not np.array_equal(a.cat("force"), c.cat("force"))


def test_guard_site_device_without_configuration_is_refused(base: tuple[Any, Any]) -> None:
    rig = new_rig(base, guard=GuardSpec(site="device"))
    with rig, pytest.raises(HardwareError, match="not been configured"):
        rig.guard.tare(0.0, 0.05e-6)


def test_the_rotation_stage_is_off_unless_enabled_and_turns_the_part(
    base: tuple[Any, Any],
) -> None:
    plain = new_rig(base)
    assert plain.rotation is None and "rotation" not in plain.capabilities
    stage = RotationStageSpec.model_validate(
        {"enabled": True, "axis": ["50 um", "0 um"], "resolution": "0.01 deg", "error": "0 deg"}
    )
    tap = Tap()
    rig = new_rig(base, tap=tap, rotation_stage=stage)
    assert "rotation" in rig.capabilities and "rotation" in rig.devices()
    with rig:
        rig.read(10)
        duration = rig.rotation.rotate(3.004 * DEG)  # to its 0.01 deg steps: 3.00 deg
        rig.read(10)
    assert rig.rotation.angle() == pytest.approx(3.0 * DEG)
    assert duration == pytest.approx(3.0 * DEG / stage.speed)
    pose = tap.channel("pose_workpiece")
    before, after = pose[0], pose[-1]
    c, s = math.cos(3.0 * DEG), math.sin(3.0 * DEG)
    axis = np.array([50e-6, 0.0])
    expected = np.array([[c, -s], [s, c]]) @ (before[:2] - axis) + axis
    np.testing.assert_allclose(after[:2], expected, atol=1e-12)
    assert after[2] - before[2] == pytest.approx(3.0 * DEG)


def test_the_rotation_stage_refuses_to_turn_under_a_touching_tip(base: tuple[Any, Any]) -> None:
    rig = new_rig(base, rotation_stage=RotationStageSpec(enabled=True))
    with rig:
        x, y = rig.stage.position()
        rig.stage.move((x, y + 2 * GAP), SPEED)
        rig.read(round(2.5 * GAP / SPEED * rig.sample_rate_Hz))
        with pytest.raises(HardwareError, match=r"rotation stage: .*touches a part"):
            rig.rotation.rotate(0.01)
