"""Tests of the drift tracker of the sensor zero (micropush.signals.baseline)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from micropush.errors import ConfigError
from micropush.signals.baseline import BaselineTracker

RATE_HZ = 10_000.0
UN = 1e-6


def reference(x: np.ndarray, tau: float, band: float, gate: float = 5e-3) -> np.ndarray:
    """The tracker re-implemented in plain Python: the zero follows the force while its
    short low-pass (the gate) is within the band of the zero."""
    a = 1.0 - math.exp(-1.0 / (RATE_HZ * tau))
    a_gate = 1.0 - math.exp(-1.0 / (RATE_HZ * gate))
    b, g, out = 0.0, 0.0, np.empty(len(x))
    for i, v in enumerate(x.tolist()):
        g += a_gate * (v - g)
        if abs(g - b) < band:
            b += a * (v - b)
        out[i] = b
    return out


def drifting(n: int, seed: int, density: float = 0.05 * UN) -> tuple[np.ndarray, np.ndarray]:
    """Tared force at rest: a random-walk offset (N/sqrt(s)) plus 0.05 uN of noise."""
    rng = np.random.default_rng(seed)
    walk = np.cumsum(rng.normal(0.0, density / math.sqrt(RATE_HZ), n))
    return walk, walk + rng.normal(0.0, 0.05 * UN, n)


def test_blocks_give_the_reference_exactly() -> None:
    _, x = drifting(30_000, seed=1)
    x[12_000:12_500] += 3 * UN  # a touch in between
    expected = reference(x, 0.5, 0.15 * UN)
    tracker = BaselineTracker(RATE_HZ, tau=0.5, band=0.15 * UN)
    rng = np.random.default_rng(2)
    cuts = np.sort(rng.choice(np.arange(1, len(x)), 40, replace=False))
    got = np.concatenate([tracker.process(part) for part in np.split(x, cuts)])
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-18)
    assert tracker.value == pytest.approx(expected[-1], abs=1e-18)


def test_follows_the_drift_within_its_lag() -> None:
    walk, x = drifting(400_000, seed=3)  # 40 s
    zero = BaselineTracker(RATE_HZ).process(x)
    settled = slice(20_000, None)
    # a 0.5 s low-pass of a 0.05 uN/sqrt(s) walk lags by about 0.025 uN rms
    err = zero[settled] - walk[settled]
    assert float(np.sqrt(np.mean(err**2))) < 0.05 * UN
    assert float(np.ptp(walk)) > 0.3 * UN  # the drift itself is larger than a contact level


def test_a_contact_force_freezes_the_zero() -> None:
    _, x = drifting(20_000, seed=4, density=0.0)
    tracker = BaselineTracker(RATE_HZ)
    tracker.process(x[:10_000])
    before = tracker.value
    push = 2 * UN + 0.05 * UN * np.random.default_rng(5).standard_normal(10_000)
    during = tracker.process(push)
    # only while the gate's 5 ms low-pass climbs to the band (a few samples) does the
    # zero follow, by a trace of the push; then it holds
    assert float(np.max(np.abs(during - before))) < 1e-3 * 2 * UN
    np.testing.assert_array_equal(during[20:], during[20])


def test_noise_inside_the_gate_is_tracked_through() -> None:
    # noise far above the band on single samples, its gate average inside it: tracked
    rng = np.random.default_rng(6)
    x = 0.1 * UN + 0.3 * UN * rng.standard_normal(100_000)
    zero = BaselineTracker(RATE_HZ, band=0.15 * UN).process(x)
    assert float(zero[-1]) == pytest.approx(0.1 * UN, abs=0.03 * UN)


def test_non_finite_samples_leave_the_zero_alone() -> None:
    tracker = BaselineTracker(RATE_HZ)
    tracker.process(np.full(5000, 0.1 * UN))
    before = tracker.value
    out = tracker.process(np.array([math.nan, math.inf, -math.inf]))
    np.testing.assert_array_equal(out, before)


def test_reset_snapshot_and_restore() -> None:
    tracker = BaselineTracker(RATE_HZ)
    tracker.process(np.full(5000, 0.1 * UN))
    snap = tracker.snapshot()
    first = tracker.process(np.full(100, 0.12 * UN))
    tracker.restore(snap)
    np.testing.assert_array_equal(tracker.process(np.full(100, 0.12 * UN)), first)
    tracker.reset()
    assert tracker.value == 0.0


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"tau": 0.0}, "baseline.tau"),
        ({"band": -1e-7}, "baseline.band"),
    ],
)
def test_bad_settings_are_config_errors(kwargs: dict[str, float], field: str) -> None:
    with pytest.raises(ConfigError, match=field):
        BaselineTracker(RATE_HZ, **kwargs)


def test_a_slow_load_is_followed_no_further_than_the_limit() -> None:
    # 0.1 uN/s: slow enough to stay in the band, so the tracker follows it, but only so far
    n = 300_000
    noise = 0.05 * UN * np.random.default_rng(9).standard_normal(n)
    load = 0.1 * UN * np.arange(n) / RATE_HZ + noise
    zero = BaselineTracker(RATE_HZ, limit=0.5 * UN).process(load)
    assert float(np.max(zero)) == pytest.approx(0.5 * UN, rel=1e-12)
    assert float(load[-1] - zero[-1]) > 2.0 * UN  # the rest of the 3 uN load is seen
