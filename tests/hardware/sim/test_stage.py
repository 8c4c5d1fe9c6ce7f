"""Tests of the simulated XY stage: profile, speed limits, step counting, backlash, travel."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from micropush.errors import HardwareError, SafetyViolation
from micropush.hardware.sim.stage import StageAxis, StageAxisParams, StageBlock, XYStage

DT = 1e-4
EXACT = StageAxisParams(resolution_m=0.0, backlash_m=0.0)


def run(stage: XYStage, n: int, block: int = 100) -> StageBlock:
    """Step ``n`` samples in blocks of ``block`` and concatenate."""
    blocks = [stage.step(min(block, n - s), DT) for s in range(0, n, block)]
    return StageBlock(
        commanded=np.concatenate([b.commanded for b in blocks]),
        reported=np.concatenate([b.reported for b in blocks]),
        actual=np.concatenate([b.actual for b in blocks]),
        moving=blocks[-1].moving,
    )


def test_straight_line_at_commanded_speed_ending_on_target() -> None:
    stage = XYStage(EXACT, EXACT, (0.1e-3, -0.2e-3))
    target = (1.1e-3, 0.3e-3)
    stage.move(target, 0.5e-3)
    assert stage.is_moving()
    distance = math.hypot(1.0e-3, 0.5e-3)
    n_expected = math.ceil(distance / (0.5e-3 * DT))
    out = run(stage, n_expected + 50)
    c = out.commanded
    # Collinear with start and target.
    d = np.array(target) - np.array([0.1e-3, -0.2e-3])
    rel = c - np.array([0.1e-3, -0.2e-3])
    assert np.max(np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0])) < 1e-18
    # Constant speed, measured from the start: sample k is at v·k·dt along the path.
    along = np.hypot(rel[:, 0], rel[:, 1])
    k = np.arange(1, c.shape[0] + 1)
    moving = k < n_expected
    assert np.allclose(along[moving], 0.5e-3 * k[moving] * DT, rtol=0, atol=1e-15)
    # Exactly on the target from sample n_expected on, and the move is over.
    assert np.all(c[n_expected - 1 :] == np.array(target))
    assert not np.all(c[n_expected - 2] == np.array(target))
    assert not out.moving and not stage.is_moving()
    assert stage.position_commanded == target
    assert stage.position() == target == stage.position_reported == stage.position_actual


def test_speed_clipped_per_axis_keeps_path_straight() -> None:
    slow_y = StageAxisParams(resolution_m=0.0, backlash_m=0.0, max_speed_m_per_s=0.5e-3)
    stage = XYStage(EXACT, slow_y, (0.0, 0.0))
    stage.move((4e-3, 1e-3), 10e-3)
    distance = math.hypot(4e-3, 1e-3)
    # x limit 2 mm/s allows 2e-3·d/4e-3; y limit 0.5 mm/s allows 0.5e-3·d/1e-3: the same.
    expected = min(2e-3 * distance / 4e-3, 0.5e-3 * distance / 1e-3)
    assert stage.speed_m_per_s == pytest.approx(expected, rel=1e-12)
    c = run(stage, 1000).commanded
    v = np.diff(np.vstack([[0.0, 0.0], c]), axis=0) / DT
    assert np.max(np.abs(v[:, 0])) == pytest.approx(2e-3, rel=1e-9)
    assert np.max(np.abs(v[:, 1])) == pytest.approx(0.5e-3, rel=1e-9)
    assert np.max(np.abs(c[:, 0] * 1e-3 - c[:, 1] * 4e-3)) < 1e-18

    stage = XYStage(EXACT, slow_y, (0.0, 0.0))
    stage.move((0.0, 1e-3), 10e-3)
    assert stage.speed_m_per_s == pytest.approx(0.5e-3)
    stage.move((0.0, 1e-3), 0.1e-3)  # below every limit: untouched
    assert stage.speed_m_per_s == 0.1e-3


def test_reported_position_is_step_counted() -> None:
    res = 0.6e-6
    params = StageAxisParams(resolution_m=res, backlash_m=0.0)
    stage = XYStage(params, params, (-3e-6, 1.8e-6))
    assert stage.position_reported == pytest.approx((-3e-6, 1.8e-6), abs=1e-18)
    stage.move((3e-6, 1.8e-6), 0.1e-3)
    out = run(stage, 100)
    c, r = out.commanded[:, 0], out.reported[:, 0]
    steps = r / res
    assert np.allclose(steps, np.round(steps), rtol=0, atol=1e-6)
    assert np.all(r <= c + 1e-18) and np.all(c - r < res)
    assert np.all(out.reported[:, 1] == out.reported[0, 1])
    # Floor, measured from 0: just below zero counts as the step below.
    axis = StageAxis(params, 0.0)
    assert axis.quantise(np.array([-0.1e-6, 0.0, 0.59e-6, 0.6e-6, 1.3e-6])) == pytest.approx(
        np.array([-0.6e-6, 0.0, 0.0, 0.6e-6, 1.2e-6]), abs=1e-18
    )
    # Distinct reported values step by exactly one resolution.
    uniq = np.unique(r)
    assert np.allclose(np.diff(uniq), res, rtol=1e-9)
    # Resolution 0 reports the command itself.
    exact = XYStage(EXACT, EXACT, (0.0, 0.0))
    exact.move((1e-5, 3e-6), 1e-4)
    out = run(exact, 200)
    assert np.array_equal(out.reported, out.commanded)


@pytest.mark.parametrize("resolution", [0.0, 0.6e-6])
def test_backlash_lost_motion_on_reversal_equals_backlash(resolution: float) -> None:
    b = 7e-6
    params = StageAxisParams(resolution_m=resolution, backlash_m=b)
    stage = XYStage(params, params, (0.0, 0.0))
    a0 = stage.position_actual[0]
    stage.move((30e-6, 0.0), 1e-3)
    out = run(stage, 500)
    # Centred start: the first move loses half the play.
    u_f, y_f = out.reported[-1, 0], out.actual[-1, 0]
    assert (u_f - stage.axes[0].quantise(np.array([0.0]))[0]) - (y_f - a0) == pytest.approx(
        b / 2, abs=1e-12
    )
    stage.move((-12e-6, 0.0), 1e-3)
    out = run(stage, 500)
    u_r, y_r = out.reported[-1, 0], out.actual[-1, 0]
    lost = (u_f - u_r) - (y_f - y_r)
    assert abs(lost - b) < 1e-12
    # The carriage stood still until the play was taken up, then followed the motor.
    travel_motor = u_f - out.reported[:, 0]
    still = travel_motor < b - 1e-12
    assert np.all(out.actual[still, 0] == y_f)
    assert np.allclose(out.actual[~still, 0], out.reported[~still, 0] + b / 2, atol=1e-15)
    # Going on in the same direction loses nothing more.
    stage.move((-20e-6, 0.0), 1e-3)
    out = run(stage, 500)
    assert (u_r - out.reported[-1, 0]) - (y_r - out.actual[-1, 0]) == pytest.approx(0, abs=1e-12)


def test_travel_violation_raises_before_any_motion() -> None:
    stage = XYStage(StageAxisParams(), StageAxisParams(), (0.0, 0.0))
    stage.move((1e-3, 0.0), 1e-3)
    run(stage, 10)
    before = stage.snapshot()
    with pytest.raises(SafetyViolation) as info:
        stage.move((6e-3, 0.0), 1e-3)
    message = str(info.value)
    assert "axis x" in message and "6000.000 um" in message
    assert "[-5000.000, 5000.000] um" in message
    assert stage.snapshot() == before
    with pytest.raises(SafetyViolation, match=r"axis y: target -5000\.001 um"):
        stage.move((0.0, -5.000001e-3), 1e-3)
    with pytest.raises(SafetyViolation):
        stage.move((float("nan"), 0.0), 1e-3)
    with pytest.raises(SafetyViolation):
        XYStage(StageAxisParams(), StageAxisParams(), (0.0, 7e-3))
    with pytest.raises(HardwareError):
        stage.move((1e-3, 0.0), 0.0)
    stage.move((5e-3, -5e-3), 1e-3)  # the limits themselves are allowed


def test_stop_halts_at_the_next_sample() -> None:
    stage = XYStage(EXACT, EXACT, (0.0, 0.0))
    stage.move((1e-3, 0.0), 1e-3)
    out = stage.step(37, DT)
    stage.stop()
    assert not stage.is_moving()
    assert stage.target == tuple(out.commanded[-1])
    after = stage.step(20, DT)
    assert np.all(after.commanded == out.commanded[-1])
    assert not after.moving


def test_dt_change_mid_move_still_ends_on_target() -> None:
    stage = XYStage(EXACT, EXACT, (0.0, 0.0))
    stage.move((1e-4, 2e-4), 1e-3)
    stage.step(50, DT)
    stage.step(20, 2 * DT)
    stage.step(500, 0.5 * DT)
    elapsed = 50 * DT + 20 * 2 * DT + 500 * 0.5 * DT
    assert math.hypot(*stage.position_commanded) == pytest.approx(1e-3 * elapsed, rel=1e-12)
    out = stage.step(5000, 0.5 * DT)
    assert stage.position_commanded == (1e-4, 2e-4)
    assert not out.moving


Script = list[tuple[int, Callable[[XYStage], None]]]


def _script() -> Script:
    """Commands issued at fixed global sample indices: reversals, a replacement, a stop."""
    return [
        (0, lambda s: s.move((100e-6, 40e-6), 1e-3)),
        (700, lambda s: s.move((20e-6, 60e-6), 3e-3)),
        (1100, lambda s: s.stop()),
        (1300, lambda s: s.move((-50e-6, -30e-6), 0.7e-3)),
        (2000, lambda s: s.move((-49e-6, -35e-6), 0.2e-3)),
    ]


def _play(sizes: list[int], n: int) -> tuple[StageBlock, XYStage]:
    params = StageAxisParams()
    stage = XYStage(params, params, (10e-6, -5e-6))
    script = dict(_script())
    blocks: list[StageBlock] = []
    done = 0
    pending = list(sizes)
    while done < n:
        if done in script:
            script.pop(done)(stage)
        size = pending.pop(0) if pending else n - done
        # Cut blocks at command times, so that commands land on the same samples.
        nxt = min([k for k in script if k > done], default=n)
        size = min(size, nxt - done)
        blocks.append(stage.step(size, DT))
        done += size
    return (
        StageBlock(
            commanded=np.concatenate([b.commanded for b in blocks]),
            reported=np.concatenate([b.reported for b in blocks]),
            actual=np.concatenate([b.actual for b in blocks]),
            moving=blocks[-1].moving,
        ),
        stage,
    )


def test_block_partition_is_bit_identical() -> None:
    n = 3000
    whole, _ = _play([n], n)
    for trial in range(5):
        rng = np.random.default_rng(trial)
        sizes = [int(x) for x in rng.integers(0, 250, size=200)]
        parts, _ = _play(sizes, n)
        for name in ("commanded", "reported", "actual"):
            assert np.array_equal(getattr(parts, name), getattr(whole, name)), name
        assert parts.moving == whole.moving


def test_snapshot_restore_reproduces_samples() -> None:
    params = StageAxisParams()
    stage = XYStage(params, params, (0.0, 0.0))
    stage.move((50e-6, 20e-6), 1e-3)
    stage.step(120, DT)
    snap = stage.snapshot()
    first = [stage.step(100, DT) for _ in range(3)]
    stage.move((-40e-6, 0.0), 2e-3)
    stage.step(400, DT)
    stage.restore(snap)
    second = [stage.step(100, DT) for _ in range(3)]
    for a, b in zip(first, second, strict=True):
        assert np.array_equal(a.commanded, b.commanded)
        assert np.array_equal(a.reported, b.reported)
        assert np.array_equal(a.actual, b.actual)
        assert a.moving == b.moving
    assert stage.snapshot() != snap
    stage.restore(snap)
    assert stage.snapshot() == snap
