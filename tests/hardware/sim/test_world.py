"""Tests of the simulated rig: block-partition invariance, snapshot/restore, stop, seeds."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from micropush.hardware.sim.world import RigBlock, SimulatedRig
from micropush.loader import load_experiment, resolve_profile

ROOT = Path(__file__).resolve().parents[3]
PUSH_ONCE = ROOT / "experiments" / "push_once.yaml"

N = 2000
ARRAYS = (
    "force",
    "stage",
    "stage_actual",
    "force_true",
    "pose_true",
    "contact",
    "obstacle",
    "slipping",
)


@dataclass(frozen=True)
class Scenario:
    """Where the pusher starts (m before the part's near edge) and how fast it moves."""

    gap: float
    speed: float


#: Within N samples (0.2 s) both touch the part and push it: "slow" from 20 um away at
#: the approach speed of push_once, "fast" from push_once's own start at the stages'
#: top speed (2 mm/s), touching after about 1750 samples.
SLOW = Scenario(gap=20e-6, speed=0.2e-3)
FAST = Scenario(gap=350e-6, speed=2e-3)


@pytest.fixture(scope="module")
def base() -> tuple[Any, Any]:
    experiment = load_experiment(PUSH_ONCE)
    return experiment, resolve_profile("simulated")


def new_rig(base: tuple[Any, Any], scenario: Scenario = SLOW, seed: int = 3) -> SimulatedRig:
    experiment, profile = base
    v = experiment.workpiece.shape.vertices()
    x = experiment.scene.pose.x
    start_y = experiment.scene.pose.y + float(np.min(v[:, 1])) - scenario.gap
    scene = experiment.scene.model_copy(update={"pusher_start": (x, start_y)})
    rig = SimulatedRig(profile, experiment.model_copy(update={"scene": scene}), seed)
    rig.move((x, start_y + 2 * scenario.speed * N * rig.dt), scenario.speed)
    return rig


def run_blocks(rig: SimulatedRig, sizes: list[int]) -> tuple[dict[str, np.ndarray], list[Any]]:
    blocks: list[RigBlock] = [rig.step(n) for n in sizes]
    for blk, n in zip(blocks, sizes, strict=True):
        assert len(blk) == n
    arrays = {name: np.concatenate([getattr(b, name) for b in blocks]) for name in ("t", *ARRAYS)}
    frames = [fr for b in blocks for fr in b.frames]
    return arrays, frames


def random_sizes(rng: np.random.Generator, n: int) -> list[int]:
    sizes: list[int] = []
    while sum(sizes) < n:
        sizes.append(int(rng.integers(1, 400)) if rng.random() < 0.8 else int(rng.integers(1, 4)))
    sizes[-1] -= sum(sizes) - n
    return [s for s in sizes if s > 0]


Arrays = tuple[dict[str, np.ndarray], list[Any]]


@pytest.fixture(scope="module")
def one_block(base: tuple[Any, Any]) -> dict[Scenario, Arrays]:
    return {sc: run_blocks(new_rig(base, sc), [N]) for sc in (SLOW, FAST)}


@pytest.mark.parametrize("scenario", [SLOW, FAST], ids=["slow", "fast"])
def test_the_scenarios_touch_and_push_the_part(
    one_block: dict[Scenario, Arrays], scenario: Scenario
) -> None:
    a, _ = one_block[scenario]
    assert a["contact"][0] == 0 and a["contact"].any()
    assert a["force_true"].max() > 1e-6
    moved = a["pose_true"][-1, 1] - a["pose_true"][0, 1]
    assert 2e-6 < moved < scenario.speed * N * 1e-4


@pytest.mark.parametrize("scenario", [SLOW, FAST], ids=["slow", "fast"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_block_sizes_do_not_change_the_samples(
    base: tuple[Any, Any], one_block: dict[Scenario, Arrays], scenario: Scenario, seed: int
) -> None:
    a, frames_a = one_block[scenario]
    sizes = random_sizes(np.random.default_rng(seed), N)
    b, frames_b = run_blocks(new_rig(base, scenario), sizes)
    np.testing.assert_allclose(b["t"], a["t"], rtol=0, atol=1e-12)
    for name in ARRAYS:
        assert b[name].dtype == a[name].dtype, name
        np.testing.assert_array_equal(b[name], a[name], err_msg=f"{name} with blocks {sizes}")
    assert len(frames_b) == len(frames_a) > 0
    for fa, fb in zip(frames_a, frames_b, strict=True):
        assert fb.t == pytest.approx(fa.t, abs=1e-12)
        np.testing.assert_array_equal(fb.vertices_m, fa.vertices_m)


def test_snapshot_restore_reproduces_the_samples(
    base: tuple[Any, Any],
) -> None:
    rig = new_rig(base)
    rig.step(N // 2 + 37)  # in contact by now
    snap = rig.snapshot()
    samples, position = rig.samples, rig.position()
    first, frames_first = run_blocks(rig, [300, 1, 500])
    assert first["contact"].any()
    pose_after = rig.true_pose().copy()
    rig.restore(snap)
    assert rig.samples == samples and rig.time == pytest.approx(samples * rig.dt)
    assert rig.position() == position
    again, frames_again = run_blocks(rig, [300, 1, 500])
    for name in ("t", *ARRAYS):
        np.testing.assert_array_equal(again[name], first[name], err_msg=name)
    assert [f.t for f in frames_again] == [f.t for f in frames_first]
    np.testing.assert_array_equal(rig.true_pose(), pose_after)


def test_restore_then_a_shorter_block_replays_its_start(
    base: tuple[Any, Any],
) -> None:
    # What the executor does when an event fell inside a block.
    rig = new_rig(base)
    rig.step(N // 2)
    snap = rig.snapshot()
    whole, _ = run_blocks(rig, [500])
    rig.restore(snap)
    part, _ = run_blocks(rig, [173])
    for name in ("t", *ARRAYS):
        np.testing.assert_array_equal(part[name], whole[name][:173], err_msg=name)
    np.testing.assert_array_equal(rig.true_pose(), whole["pose_true"][172])


def test_stop_holds_the_stage_from_the_next_sample(
    base: tuple[Any, Any],
) -> None:
    rig = new_rig(base)
    moving, _ = run_blocks(rig, [100])
    assert np.all(np.diff(moving["stage_actual"][:, 1]) > 0)
    assert rig.is_moving()
    rig.stop()
    assert not rig.is_moving()
    held, _ = run_blocks(rig, [200])
    np.testing.assert_array_equal(held["stage"], np.repeat(moving["stage"][-1:], 200, axis=0))
    np.testing.assert_array_equal(
        held["stage_actual"], np.repeat(moving["stage_actual"][-1:], 200, axis=0)
    )


def test_time_and_sample_count(base: tuple[Any, Any]) -> None:
    rig = new_rig(base)
    assert rig.samples == 0 and rig.time == 0.0
    blk = rig.step(250)
    assert rig.samples == 250
    assert rig.time == pytest.approx(250 / rig.sample_rate_Hz)
    np.testing.assert_allclose(np.diff(blk.t), rig.dt, rtol=1e-9)
    assert blk.t[-1] == pytest.approx(rig.time)


def test_same_seed_same_samples_other_seed_other_noise(
    base: tuple[Any, Any],
    one_block: dict[Scenario, Arrays],
) -> None:
    a, _ = one_block[SLOW]
    same, _ = run_blocks(new_rig(base, seed=3), [N])
    other, _ = run_blocks(new_rig(base, seed=4), [N])
    for name in ("t", *ARRAYS):
        np.testing.assert_array_equal(same[name], a[name], err_msg=name)
    assert not np.array_equal(other["force"], a["force"])
