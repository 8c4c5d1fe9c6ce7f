"""Tests of frame averaging (sample rate → vision rate): boundaries, streaming, state."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from micropush.errors import ConfigError
from micropush.signals.resample import FrameAverager, FrameAveragerSnapshot, frame_means

RATE_HZ = 10_000.0
FRAME_HZ = 30.0


def random_partition(n: int, rng: np.random.Generator) -> list[int]:
    """Block sizes summing to ``n``: empty blocks (also first and last), ones, long runs."""
    cuts = np.sort(rng.integers(0, n + 1, size=int(rng.integers(1, 80))))
    edges = np.concatenate(([0, 0], cuts, [n, n]))
    return [int(s) for s in np.diff(edges)]


def stream(
    averager: FrameAverager, x: np.ndarray, sizes: list[int]
) -> tuple[np.ndarray, np.ndarray]:
    assert sum(sizes) == len(x)
    frames, means = [], []
    start = 0
    for size in sizes:
        k, m = averager.process(x[start : start + size])
        assert k.dtype == np.int64 and m.dtype == np.float64 and k.shape == m.shape
        frames.append(k)
        means.append(m)
        start += size
    k, m = averager.flush()
    frames.append(k)
    means.append(m)
    return np.concatenate(frames), np.concatenate(means)


def test_frame_boundaries_at_10kHz_and_30Hz_are_exact() -> None:
    avg = FrameAverager(RATE_HZ, FRAME_HZ)
    assert avg.frames_per_sample == Fraction(3, 1000)
    starts = [avg.frame_start(k) for k in range(7)]
    assert starts == [0, 334, 667, 1000, 1334, 1667, 2000]
    # one second holds exactly 30 frames, an hour exactly 108 000, no drift
    assert avg.frame_start(30) == 10_000
    assert avg.frame_start(108_000) == 36_000_000
    # the definition: frame k holds the samples i with floor(i * fr / fs) == k
    i = np.arange(20_000)
    k = (i * 3) // 1000
    for frame in range(60):
        members = np.flatnonzero(k == frame)
        assert members[0] == avg.frame_start(frame)
        assert members[-1] == avg.frame_start(frame + 1) - 1
        assert avg.frame_of(int(members[0])) == avg.frame_of(int(members[-1])) == frame


def test_ramp_gives_the_analytic_frame_means() -> None:
    # x[i] = 3 + i/4 is exact in binary and the mean of frame k is 3 + (s + e) / 8 for its
    # first and last samples s, e: a multiple of 1/8, so the (correctly rounded) mean
    # must equal it exactly.
    n = 10_000
    x = 3.0 + np.arange(n) / 4.0
    frames, means = frame_means(x, RATE_HZ, FRAME_HZ)
    np.testing.assert_array_equal(frames, np.arange(30))
    s = np.ceil(np.arange(30) * 1000 / 3).astype(np.int64)
    e = np.ceil(np.arange(1, 31) * 1000 / 3).astype(np.int64) - 1
    np.testing.assert_array_equal(means, 3.0 + (s + e) / 8.0)
    # frame lengths 334, 333, 333, … show in the means: the ramp's midpoint per frame
    assert list(e[:3] - s[:3] + 1) == [334, 333, 333]


def test_force_ramp_in_time_gives_the_mean_force_over_each_frame() -> None:
    # F(t) = F0 + r t sampled at t_i = i / fs: the mean over frame k is F at the mean time
    # of its samples.
    f0, r = 0.8e-6, 2.0e-6  # N, N/s
    t = np.arange(30_000) / RATE_HZ
    frames, means = frame_means(f0 + r * t, RATE_HZ, FRAME_HZ)
    assert len(frames) == 90
    avg = FrameAverager(RATE_HZ, FRAME_HZ)
    starts = np.array([avg.frame_start(int(k)) for k in frames])
    ends = np.array([avg.frame_start(int(k) + 1) - 1 for k in frames])
    expected = f0 + r * (starts + ends) / 2.0 / RATE_HZ
    np.testing.assert_allclose(means, expected, rtol=1e-14, atol=0)


@pytest.mark.parametrize(
    ("rate", "frame_rate"),
    [(RATE_HZ, FRAME_HZ), (RATE_HZ, 29.97), (1000.0, 1000.0), (7.0, 3.0), (10_000.0, 2_500.0)],
)
@pytest.mark.parametrize("seed", range(5))
def test_block_partitions_match_one_pass(rate: float, frame_rate: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    x = 2.2e-6 + 0.5e-6 * rng.standard_normal(7_777)
    whole = frame_means(x, rate, frame_rate, include_partial=True)
    streamed = stream(FrameAverager(rate, frame_rate), x, random_partition(len(x), rng))
    # Exact: each mean is math.fsum (correctly rounded, order-free) of the same samples
    # divided by the same count, however the samples arrived.
    np.testing.assert_array_equal(streamed[0], whole[0])
    np.testing.assert_array_equal(streamed[1], whole[1])
    # and every frame appears once, in order, from frame 0
    np.testing.assert_array_equal(whole[0], np.arange(len(whole[0])))


def test_single_sample_blocks_match_one_pass() -> None:
    x = np.random.default_rng(1).standard_normal(1500)
    whole = frame_means(x, RATE_HZ, FRAME_HZ, include_partial=True)
    streamed = stream(FrameAverager(RATE_HZ, FRAME_HZ), x, [1] * len(x))
    np.testing.assert_array_equal(streamed[0], whole[0])
    np.testing.assert_array_equal(streamed[1], whole[1])


def test_means_match_a_direct_computation() -> None:
    x = np.random.default_rng(2).standard_normal(5000)
    frames, means = frame_means(x, RATE_HZ, FRAME_HZ)
    i = np.arange(len(x))
    k = (i * 3) // 1000
    for frame, mean in zip(frames, means, strict=True):
        assert mean == pytest.approx(x[k == frame].mean(), rel=0, abs=1e-15)
    # 5000 samples: frames 0…14 are complete, frame 15 (samples 5000… ) has not begun
    assert list(frames) == list(range(15))


def test_frame_sums_are_correctly_rounded() -> None:
    # math.fsum: no cancellation error even when large samples cancel within a frame
    x = np.zeros(1000)
    x[:334:2] = 1e16
    x[1:334:2] = -1e16
    x[4] = 1e16 + 2.0  # the frame sums to exactly 2
    _, means = frame_means(x, RATE_HZ, FRAME_HZ)
    assert means[0] == 2.0 / 334


def test_a_frame_completes_on_its_last_sample() -> None:
    avg = FrameAverager(RATE_HZ, FRAME_HZ)
    k, _ = avg.process(np.ones(333))
    assert len(k) == 0
    k, m = avg.process(np.ones(1))  # sample 333, the last of frame 0
    assert list(k) == [0] and list(m) == [1.0]
    k, _ = avg.process(np.ones(332))
    assert len(k) == 0
    assert avg.next_sample == 666


def test_flush_returns_the_partial_frame() -> None:
    x = np.arange(1000.0)
    avg = FrameAverager(RATE_HZ, FRAME_HZ)
    k, m = avg.process(x[:500])
    assert list(k) == [0] and list(m) == [166.5]
    k, m = avg.flush()
    assert list(k) == [1] and list(m) == [(334 + 499) / 2]
    k, m = avg.flush()  # nothing left
    assert len(k) == 0 and len(m) == 0
    # with nothing open, flush gives nothing
    avg.reset()
    avg.process(x[:334])
    assert len(avg.flush()[0]) == 0
    # batch form: partial last frame only on request
    assert list(frame_means(x[:500], RATE_HZ, FRAME_HZ)[0]) == [0]
    assert list(frame_means(x[:500], RATE_HZ, FRAME_HZ, include_partial=True)[0]) == [0, 1]


def test_snapshot_restore_replays_identically() -> None:
    rng = np.random.default_rng(3)
    avg = FrameAverager(RATE_HZ, FRAME_HZ)
    avg.process(rng.standard_normal(500))  # frame 1 is open
    snap = avg.snapshot()
    assert isinstance(snap, FrameAveragerSnapshot)
    assert snap.next_sample == 500 and len(snap.pending) == 166
    block = rng.standard_normal(1200)
    first = avg.process(block)
    avg.process(rng.standard_normal(77))
    for _ in range(2):  # restoring does not consume the snapshot
        avg.restore(snap)
        again = avg.process(block)
        np.testing.assert_array_equal(again[0], first[0])
        np.testing.assert_array_equal(again[1], first[1])
    # the open frame's samples matter: a fresh averager gives other means
    fresh = FrameAverager(RATE_HZ, FRAME_HZ).process(block)
    assert not np.array_equal(fresh[1], first[1])
    with pytest.raises(TypeError):
        avg.restore((500, ()))


def test_reset_starts_a_new_stream() -> None:
    x = np.random.default_rng(4).standard_normal(2000)
    avg = FrameAverager(RATE_HZ, FRAME_HZ)
    expected = avg.process(x)
    avg.process(x[:123])
    avg.reset()
    assert avg.next_sample == 0
    again = avg.process(x)
    np.testing.assert_array_equal(again[0], expected[0])
    np.testing.assert_array_equal(again[1], expected[1])


def test_equal_rates_pass_samples_through() -> None:
    x = np.random.default_rng(5).standard_normal(100)
    frames, means = frame_means(x, 1000.0, 1000.0)
    np.testing.assert_array_equal(frames, np.arange(100))
    np.testing.assert_array_equal(means, x)


def test_empty_and_bad_blocks() -> None:
    avg = FrameAverager(RATE_HZ, FRAME_HZ)
    k, m = avg.process(np.zeros(0))
    assert k.shape == (0,) and m.shape == (0,) and avg.next_sample == 0
    with pytest.raises(ValueError):
        avg.process(np.zeros((2, 2)))


@pytest.mark.parametrize(
    ("rate", "frame_rate", "field"),
    [
        (0.0, FRAME_HZ, "sample_rate_Hz"),
        (-RATE_HZ, FRAME_HZ, "sample_rate_Hz"),
        (math.nan, FRAME_HZ, "sample_rate_Hz"),
        (math.inf, FRAME_HZ, "sample_rate_Hz"),
        (RATE_HZ, 0.0, "frame_rate_Hz"),
        (RATE_HZ, -30.0, "frame_rate_Hz"),
        (RATE_HZ, math.nan, "frame_rate_Hz"),
        (RATE_HZ, 20_000.0, "frame_rate_Hz"),
    ],
)
def test_bad_rates_raise_config_error(rate: float, frame_rate: float, field: str) -> None:
    with pytest.raises(ConfigError) as info:
        FrameAverager(rate, frame_rate)
    assert [issue.field for issue in info.value.issues] == [field]
    with pytest.raises(ConfigError):
        frame_means(np.zeros(10), rate, frame_rate)
