"""Tests of the streaming filters: block invariance, state, step and frequency response."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from scipy import signal

from micropush.errors import ConfigError, MicropushError
from micropush.signals.filters import Butterworth, FilterSnapshot, LowPass1, MovingAverage

RATE_HZ = 10_000.0

Filter = LowPass1 | Butterworth | MovingAverage

FACTORIES: dict[str, Callable[[], Filter]] = {
    "lowpass1": lambda: LowPass1(2.0e-3, RATE_HZ),
    "butter_low_2": lambda: Butterworth(2, 500.0, RATE_HZ),
    "butter_low_5": lambda: Butterworth(5, 120.0, RATE_HZ),
    "butter_high_3": lambda: Butterworth(3, 50.0, RATE_HZ, kind="highpass"),
    "butter_high_8": lambda: Butterworth(8, 1000.0, RATE_HZ, kind="highpass"),
    "moving_1": lambda: MovingAverage(1),
    "moving_2": lambda: MovingAverage(2),
    "moving_33": lambda: MovingAverage(33),
}


def random_partition(n: int, rng: np.random.Generator) -> list[int]:
    """Block sizes summing to ``n``: empty blocks (also first and last), ones, long runs."""
    cuts = np.sort(rng.integers(0, n + 1, size=int(rng.integers(1, 60))))
    edges = np.concatenate(([0, 0], cuts, [n, n]))
    return [int(s) for s in np.diff(edges)]


def stream(filt: Filter, x: np.ndarray, sizes: list[int]) -> np.ndarray:
    assert sum(sizes) == len(x)
    out = []
    start = 0
    for size in sizes:
        y = filt.process(x[start : start + size])
        assert y.shape == (size,)
        out.append(y)
        start += size
    return np.concatenate(out)


def force_like(n: int, rng: np.random.Generator) -> np.ndarray:
    """A pushing-force-like record, N: a few µN with steps, a ramp and noise."""
    t = np.arange(n) / RATE_HZ
    base = 2.2e-6 + 0.8e-6 * np.sin(2 * np.pi * 7.0 * t) + 3.0e-6 * (t > t[n // 3])
    return base + 0.25e-6 * rng.standard_normal(n)


@pytest.mark.parametrize("name", sorted(FACTORIES))
@pytest.mark.parametrize("seed", range(6))
def test_block_partitions_match_one_pass(name: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(3000) if seed % 2 else force_like(3000, rng)
    whole = FACTORIES[name]().process(x)
    streamed = stream(FACTORIES[name](), x, random_partition(len(x), rng))
    # Exact: lfilter and sosfilt advance their state one sample at a time with the same
    # operations whatever the block length, and the moving average sums each window
    # oldest sample first from the carried history, so every output is bit-identical.
    np.testing.assert_array_equal(streamed, whole)


@pytest.mark.parametrize("name", sorted(FACTORIES))
def test_single_sample_blocks_match_one_pass(name: str) -> None:
    x = np.random.default_rng(11).standard_normal(400)
    whole = FACTORIES[name]().process(x)
    np.testing.assert_array_equal(stream(FACTORIES[name](), x, [1] * len(x)), whole)


@pytest.mark.parametrize("name", sorted(FACTORIES))
def test_snapshot_restore_replays_identically(name: str) -> None:
    rng = np.random.default_rng(3)
    filt = FACTORIES[name]()
    filt.process(rng.standard_normal(257))
    snap = filt.snapshot()
    block = rng.standard_normal(501)
    first = filt.process(block)
    filt.process(rng.standard_normal(50))  # wander off
    filt.restore(snap)
    np.testing.assert_array_equal(filt.process(block), first)
    filt.restore(snap)  # the snapshot is not consumed or altered by use
    np.testing.assert_array_equal(filt.process(block), first)
    # and it is not the filter at rest: the state matters for these outputs (a window
    # of one sample has no state)
    fresh = FACTORIES[name]()
    if not (isinstance(fresh, MovingAverage) and fresh.window_samples == 1):
        assert not np.array_equal(fresh.process(block), first)


@pytest.mark.parametrize("name", sorted(FACTORIES))
def test_restore_into_an_equal_filter(name: str) -> None:
    rng = np.random.default_rng(4)
    a, b = FACTORIES[name](), FACTORIES[name]()
    a.process(rng.standard_normal(100))
    b.restore(a.snapshot())
    block = rng.standard_normal(200)
    np.testing.assert_array_equal(b.process(block), a.process(block))


def test_restore_rejects_foreign_snapshots() -> None:
    low = LowPass1(1e-3, RATE_HZ)
    with pytest.raises(TypeError):
        low.restore((0.0,))
    with pytest.raises(ValueError):
        low.restore(MovingAverage(5).snapshot())
    with pytest.raises(ValueError):
        Butterworth(4, 100.0, RATE_HZ).restore(Butterworth(2, 100.0, RATE_HZ).snapshot())
    with pytest.raises(ValueError):
        MovingAverage(4).restore(FilterSnapshot("MovingAverage", (0.0,)))


@pytest.mark.parametrize("name", sorted(FACTORIES))
def test_reset_to_rest_forgets_the_past(name: str) -> None:
    rng = np.random.default_rng(5)
    block = rng.standard_normal(300)
    filt = FACTORIES[name]()
    expected = filt.process(block)
    filt.process(rng.standard_normal(123))
    filt.reset()
    np.testing.assert_array_equal(filt.process(block), expected)


@pytest.mark.parametrize("name", sorted(FACTORIES))
def test_reset_to_steady_state(name: str) -> None:
    x0 = 2.2e-6
    filt = FACTORIES[name]()
    filt.reset(x0)
    y = filt.process(np.full(2000, x0))
    dc_gain = 0.0 if isinstance(filt, Butterworth) and filt.kind == "highpass" else 1.0
    np.testing.assert_allclose(y, dc_gain * x0, rtol=0, atol=1e-12 * x0)
    # from rest the same input is a step, visibly different at first
    filt.reset()
    if not (isinstance(filt, MovingAverage) and filt.window_samples == 1):
        assert abs(filt.process(np.full(1, x0))[0] - dc_gain * x0) > 1e-3 * x0


def test_empty_block_leaves_state_alone() -> None:
    rng = np.random.default_rng(6)
    for name, make in FACTORIES.items():
        filt = make()
        filt.process(rng.standard_normal(64))
        before = filt.snapshot()
        out = filt.process(np.zeros(0))
        assert out.shape == (0,) and out.dtype == np.float64, name
        assert filt.snapshot() == before, name


def test_rejects_non_1d_blocks() -> None:
    for make in FACTORIES.values():
        with pytest.raises(ValueError):
            make().process(np.zeros((3, 2)))


# --- LowPass1 -------------------------------------------------------------------------


@pytest.mark.parametrize("tau_samples", [1, 7, 20, 100, 1234])
def test_lowpass1_step_reaches_one_minus_one_over_e_at_tau(tau_samples: int) -> None:
    tau = tau_samples / RATE_HZ
    filt = LowPass1(tau, RATE_HZ)
    assert filt.tau_s == tau
    y = filt.process(np.ones(3 * tau_samples))
    # The k-th output sample (k from 1) holds the state at t = k dt: t = tau is index
    # tau_samples - 1.
    assert abs(y[tau_samples - 1] - (1.0 - math.exp(-1.0))) < 1e-9
    k = np.arange(1, len(y) + 1)
    np.testing.assert_allclose(y, 1.0 - np.exp(-k / (tau * RATE_HZ)), rtol=0, atol=1e-12)


def test_lowpass1_alpha_and_recurrence() -> None:
    tau, rate = 3.3e-3, 10_000.0
    filt = LowPass1(tau, rate)
    assert filt.alpha == pytest.approx(1.0 - math.exp(-1.0 / (rate * tau)), rel=1e-15)
    assert filt.sample_rate_Hz == rate
    x = np.random.default_rng(7).standard_normal(5000)
    filt.reset(0.4)
    y_filter = filt.process(x)
    # The recurrence as specified, one sample at a time.
    y_ref = np.empty_like(x)
    prev = 0.4
    for i, xi in enumerate(x):
        prev = prev + filt.alpha * (xi - prev)
        y_ref[i] = prev
    np.testing.assert_allclose(y_filter, y_ref, rtol=0, atol=1e-13)


def test_lowpass1_small_step_keeps_precision() -> None:
    # dt / tau = 1e-7: alpha must not lose digits to cancellation in 1 - exp(-dt/tau).
    filt = LowPass1(1000.0, RATE_HZ)
    assert filt.alpha == pytest.approx(1e-7 * (1 - 0.5e-7), rel=1e-12)


# --- Butterworth ----------------------------------------------------------------------


def measured_gain(filt: Butterworth, freqs: np.ndarray, n: int = 1 << 16) -> np.ndarray:
    """|H(f)| of the filter from its own impulse response, run through ``process``."""
    impulse = np.zeros(n)
    impulse[0] = 1.0
    h = filt.process(impulse)
    t = np.arange(n)
    return np.abs(np.exp(-2j * np.pi * np.outer(freqs, t) / filt.sample_rate_Hz) @ h)


def minus_3db_frequency(filt: Butterworth) -> float:
    """Frequency where the measured gain crosses 1/sqrt(2), Hz (log grid, interpolated)."""
    grid = np.geomspace(1.0, 0.499 * filt.sample_rate_Hz, 1500)
    gain = measured_gain(filt, grid)
    below = gain < 1.0 / math.sqrt(2.0)
    change = np.flatnonzero(below[1:] != below[:-1])
    assert len(change) == 1, "the gain must cross -3 dB exactly once"
    i = int(change[0])
    g0, g1 = 20 * np.log10(gain[i : i + 2])
    target = 20 * np.log10(1.0 / math.sqrt(2.0))
    frac = (target - g0) / (g1 - g0)
    return float(np.exp(np.log(grid[i]) + frac * (np.log(grid[i + 1]) - np.log(grid[i]))))


@pytest.mark.parametrize("kind", ["lowpass", "highpass"])
@pytest.mark.parametrize(("order", "cutoff"), [(1, 30.0), (2, 2000.0), (4, 300.0), (8, 750.0)])
def test_butterworth_minus_3db_point_is_the_cutoff(kind: str, order: int, cutoff: float) -> None:
    filt = Butterworth(order, cutoff, RATE_HZ, kind=kind)  # type: ignore[arg-type]
    assert filt.order == order and filt.cutoff_Hz == cutoff and filt.kind == kind
    assert abs(minus_3db_frequency(filt) / cutoff - 1.0) < 0.02


def test_butterworth_passes_and_stops() -> None:
    low = Butterworth(4, 100.0, RATE_HZ)
    high = Butterworth(4, 100.0, RATE_HZ, kind="highpass")
    f = np.array([5.0, 1000.0])
    np.testing.assert_allclose(measured_gain(low, f), [1.0, 0.0], atol=1e-3)
    np.testing.assert_allclose(measured_gain(high, f), [0.0, 1.0], atol=1e-3)


def test_butterworth_is_scipy_sosfilt() -> None:
    x = np.random.default_rng(8).standard_normal(4000)
    sos = signal.butter(3, 250.0, btype="highpass", fs=RATE_HZ, output="sos")
    filt = Butterworth(3, 250.0, RATE_HZ, kind="highpass")
    np.testing.assert_array_equal(filt.sos, sos)
    np.testing.assert_array_equal(filt.process(x), signal.sosfilt(sos, x))


# --- MovingAverage --------------------------------------------------------------------


@pytest.mark.parametrize("window", [1, 2, 5, 64])
def test_moving_average_is_the_mean_of_the_last_samples(window: int) -> None:
    x = np.random.default_rng(9).standard_normal(700)
    y = MovingAverage(window).process(x)
    padded = np.concatenate((np.zeros(window - 1), x))
    expected = np.array([padded[i : i + window].mean() for i in range(len(x))])
    np.testing.assert_allclose(y, expected, rtol=0, atol=1e-14)


def test_moving_average_does_not_drift() -> None:
    # A running sum would accumulate round-off over a long record; each window here is
    # summed afresh, so a constant comes back exactly.
    x = np.full(200_000, 0.1)
    filt = MovingAverage(10)
    filt.reset(0.1)
    y = np.concatenate([filt.process(b) for b in np.split(x, 400)])
    assert np.ptp(y) == 0.0
    assert y[0] == pytest.approx(0.1, rel=1e-15)


# --- configuration errors -------------------------------------------------------------


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: LowPass1(0.0, RATE_HZ), "tau_s"),
        (lambda: LowPass1(-1e-3, RATE_HZ), "tau_s"),
        (lambda: LowPass1(math.nan, RATE_HZ), "tau_s"),
        (lambda: LowPass1(math.inf, RATE_HZ), "tau_s"),
        (lambda: LowPass1(1e-3, 0.0), "sample_rate_Hz"),
        (lambda: LowPass1(1e-3, math.nan), "sample_rate_Hz"),
        (lambda: LowPass1(1e-3, -RATE_HZ), "sample_rate_Hz"),
        (lambda: Butterworth(0, 100.0, RATE_HZ), "order"),
        (lambda: Butterworth(9, 100.0, RATE_HZ), "order"),
        (lambda: Butterworth(2.5, 100.0, RATE_HZ), "order"),
        (lambda: Butterworth(True, 100.0, RATE_HZ), "order"),
        (lambda: Butterworth(2, 0.0, RATE_HZ), "cutoff_Hz"),
        (lambda: Butterworth(2, -5.0, RATE_HZ), "cutoff_Hz"),
        (lambda: Butterworth(2, 5000.0, RATE_HZ), "cutoff_Hz"),
        (lambda: Butterworth(2, 7000.0, RATE_HZ), "cutoff_Hz"),
        (lambda: Butterworth(2, math.nan, RATE_HZ), "cutoff_Hz"),
        (lambda: Butterworth(2, 100.0, math.inf), "sample_rate_Hz"),
        (lambda: Butterworth(2, 100.0, RATE_HZ, kind="bandpass"), "kind"),
        (lambda: MovingAverage(0), "window_samples"),
        (lambda: MovingAverage(-3), "window_samples"),
        (lambda: MovingAverage(2.0), "window_samples"),
        (lambda: MovingAverage(False), "window_samples"),
    ],
)
def test_bad_parameters_raise_config_error(make: Callable[[], object], field: str) -> None:
    with pytest.raises(ConfigError) as info:
        make()
    assert isinstance(info.value, MicropushError)
    assert [issue.field for issue in info.value.issues] == [field]


def test_numpy_integers_are_accepted() -> None:
    assert Butterworth(np.int64(3), 100.0, RATE_HZ).order == 3
    assert MovingAverage(np.int32(4)).window_samples == 4
