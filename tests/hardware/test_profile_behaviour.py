"""Behaviour every hardware profile's rig must show; runs against each built-in profile
whose backend is installed (the simulated one always is)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from micropush.hardware import BACKENDS, Movable, check_supports, make_rig
from micropush.loader import load_experiment, resolve_profile
from micropush.resources import builtin_names

ROOT = Path(__file__).resolve().parents[2]
EXPERIMENT = load_experiment(ROOT / "experiments" / "push_once.yaml")
PROFILES = [n for n in builtin_names("hardware_profiles") if resolve_profile(n).kind in BACKENDS]


@pytest.fixture(params=PROFILES)
def rig(request: pytest.FixtureRequest):  # type: ignore[no-untyped-def]
    return make_rig(resolve_profile(request.param), EXPERIMENT, seed=3)


def test_rig_is_movable(rig) -> None:  # type: ignore[no-untyped-def]
    check_supports(rig, Movable)


def test_move_reaches_target_at_speed(rig) -> None:  # type: ignore[no-untyped-def]
    x0, y0 = rig.position()
    target = (x0 + 20e-6, y0 - 30e-6)
    speed = 1e-3
    rig.move(target, speed)
    t0 = rig.time
    while rig.is_moving():
        rig.step(100)
        assert rig.time - t0 < 1.0, "move did not finish"
    x, y = rig.position()
    res = 1e-6
    assert abs(x - target[0]) <= res and abs(y - target[1]) <= res
    expected = np.hypot(20e-6, 30e-6) / speed
    assert rig.time - t0 == pytest.approx(expected, abs=0.011)


def test_stop_halts_motion(rig) -> None:  # type: ignore[no-untyped-def]
    _, y0 = rig.position()
    rig.move((0.0, y0 - 200e-6), 1e-3)
    rig.step(100)
    rig.stop()
    rig.step(1)
    held = rig.position()
    rig.step(500)
    assert not rig.is_moving()
    assert rig.position() == held


def test_blocks_are_time_stamped_and_finite(rig) -> None:  # type: ignore[no-untyped-def]
    blocks = [rig.step(n) for n in (7, 100, 33)]
    t = np.concatenate([b.t for b in blocks])
    assert np.all(np.diff(t) > 0)
    assert np.allclose(np.diff(t), 1.0 / rig.sample_rate_Hz)
    for b in blocks:
        assert np.all(np.isfinite(b.force)) and b.stage.shape == (len(b), 2)


def test_snapshot_restore_repeats_samples(rig) -> None:  # type: ignore[no-untyped-def]
    rig.move((0.0, -200e-6), 0.5e-3)
    snap = rig.snapshot()
    first = rig.step(300)
    rig.restore(snap)
    again = rig.step(300)
    assert np.array_equal(first.force, again.force)
    assert np.array_equal(first.stage, again.stage)
