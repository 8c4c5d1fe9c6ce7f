"""Tests of the simulated force sensor: statistics, filter, ADC, drift, block streaming."""

from __future__ import annotations

import numpy as np
import pytest

from micropush.hardware.sim.sensor import ForceSensor, ForceSensorParams, SensorBlock

FS = 10_000.0


def random_partition(n: int, rng: np.random.Generator, max_block: int = 300) -> list[int]:
    """Block sizes (zeros and ones included) that add up to ``n``."""
    sizes: list[int] = []
    while sum(sizes) < n:
        sizes.append(int(min(rng.integers(0, max_block), n - sum(sizes))))
    return sizes


def read_in_blocks(sensor: ForceSensor, force: np.ndarray, sizes: list[int]) -> SensorBlock:
    blocks, start = [], 0
    for size in sizes:
        blocks.append(sensor.read(force[start : start + size]))
        start += size
    return SensorBlock(
        volts=np.concatenate([b.volts for b in blocks]),
        force_N=np.concatenate([b.force_N for b in blocks]),
    )


def force_input(n: int = 20_000) -> np.ndarray:
    t = np.arange(n) / FS
    return 2.2e-6 + 1e-6 * np.sin(2 * np.pi * 7.0 * t) + 3e-6 * (t > 0.8) - 5e-6 * (t > 1.5)


def quiet(**changes: float) -> ForceSensorParams:
    """Parameters without noise, drift or offset unless given."""
    base: dict[str, float] = {"noise_rms_N": 0.0, "offset_drift_N_per_sqrt_s": 0.0, "offset_N": 0.0}
    base.update(changes)
    return ForceSensorParams(**base)  # type: ignore[arg-type]


def test_defaults_are_the_paper_values() -> None:
    p = ForceSensorParams()
    assert p.sensitivity_V_per_N == pytest.approx(0.27e6)
    assert p.bandwidth_Hz == 2000.0
    assert p.sample_rate_Hz == FS
    sensor = ForceSensor(p, np.random.default_rng(0))
    assert sensor.sample_rate_Hz == FS
    assert sensor.lsb_N == pytest.approx(20.0 / 2**16 / 0.27e6)


def test_block_partition_is_bit_identical() -> None:
    force = force_input()
    whole = ForceSensor(ForceSensorParams(), np.random.default_rng(42)).read(force)
    for trial in range(5):
        sizes = random_partition(force.size, np.random.default_rng(100 + trial))
        sensor = ForceSensor(ForceSensorParams(), np.random.default_rng(42))
        parts = read_in_blocks(sensor, force, sizes)
        assert np.array_equal(parts.volts, whole.volts)
        assert np.array_equal(parts.force_N, whole.force_N)
        assert sensor.n_samples == force.size


def test_snapshot_restore_reproduces_samples() -> None:
    force = force_input()
    rng = np.random.default_rng(7)
    sensor = ForceSensor(ForceSensorParams(), rng)
    sensor.read(force[:3000])
    snap = sensor.snapshot()
    first = read_in_blocks(sensor, force[3000:], [100] * 170)
    rng.standard_normal(17)  # disturb the generator as another user would
    sensor.read(force[:555])
    sensor.restore(snap)
    second = read_in_blocks(
        sensor, force[3000:], random_partition(17_000, np.random.default_rng(3))
    )
    assert np.array_equal(first.volts, second.volts)
    assert np.array_equal(first.force_N, second.force_N)
    # The snapshot stays valid after a restore.
    sensor.restore(snap)
    third = sensor.read(force[3000:])
    assert np.array_equal(first.volts, third.volts)


def test_noise_rms_matches_params() -> None:
    p = ForceSensorParams(offset_drift_N_per_sqrt_s=0.0)
    sensor = ForceSensor(p, np.random.default_rng(1))
    reading = sensor.read(np.zeros(100_000)).force_N
    rms = float(np.std(reading))
    print(f"noise RMS {rms * 1e9:.3f} nN (params {p.noise_rms_N * 1e9:.3f} nN)")
    assert rms == pytest.approx(p.noise_rms_N, rel=0.05)
    assert float(np.mean(reading)) == pytest.approx(p.offset_N, abs=1e-9)


def _gain(frequency_Hz: float) -> float:
    """Measured amplitude ratio of the sensor at one frequency (noise-free)."""
    sensor = ForceSensor(quiet(), np.random.default_rng(0))
    n = 20_000
    t = np.arange(n) / FS
    amplitude = 10e-6
    out = sensor.read(amplitude * np.sin(2 * np.pi * frequency_Hz * t)).force_N
    keep = slice(2000, None)  # past the transient
    basis = np.column_stack(
        [np.sin(2 * np.pi * frequency_Hz * t[keep]), np.cos(2 * np.pi * frequency_Hz * t[keep])]
    )
    coef, *_ = np.linalg.lstsq(basis, out[keep], rcond=None)
    return float(np.hypot(*coef) / amplitude)


def test_minus_3db_point_at_bandwidth() -> None:
    bandwidth = ForceSensorParams().bandwidth_Hz
    freqs = bandwidth * np.linspace(0.8, 1.2, 9)
    gains_db = np.array([20 * np.log10(_gain(f)) for f in freqs])
    assert np.all(np.diff(gains_db) < 0)
    # Linear interpolation of the -3.01 dB crossing.
    target = 20 * np.log10(1 / np.sqrt(2))
    f_3db = float(np.interp(-target, -gains_db, freqs))
    print(f"-3 dB at {f_3db:.1f} Hz (bandwidth {bandwidth:.1f} Hz)")
    assert f_3db == pytest.approx(bandwidth, rel=0.03)
    assert _gain(10.0) == pytest.approx(1.0, abs=1e-3)
    assert _gain(4000.0) < 0.3


def test_filter_starts_at_rest_and_settles_to_input() -> None:
    sensor = ForceSensor(quiet(offset_N=0.3e-6), np.random.default_rng(0))
    out = sensor.read(np.full(200, 5e-6)).force_N
    assert out[0] < 0.5 * (5e-6 + 0.3e-6)  # starts from rest, not from the first input
    assert out[-1] == pytest.approx(5.3e-6, abs=sensor.lsb_N)


def test_quantisation_step_equals_lsb() -> None:
    sensor = ForceSensor(quiet(), np.random.default_rng(0))
    ramp = np.linspace(0.0, 0.5e-6, 50_000)  # about 0.01 LSB per sample
    block = sensor.read(ramp)
    steps = np.diff(block.force_N)
    steps = steps[steps != 0.0]
    print(f"quantisation step {steps.min() * 1e9:.6f} nN, lsb_N {sensor.lsb_N * 1e9:.6f} nN")
    assert steps.size > 100
    assert np.allclose(steps, sensor.lsb_N, rtol=1e-9, atol=0.0)
    codes = block.volts / sensor.lsb_V
    assert np.array_equal(codes, np.rint(codes))


def test_adc_clips_to_range() -> None:
    sensor = ForceSensor(quiet(bandwidth_Hz=4000.0), np.random.default_rng(0))
    p = sensor.params
    block = sensor.read(np.concatenate([np.full(50, 1e-3), np.full(50, -1e-3)]))
    assert block.volts[40] == pytest.approx(p.adc_range_V - sensor.lsb_V, abs=1e-12)
    assert block.volts[-1] == pytest.approx(-p.adc_range_V, abs=1e-12)
    assert sensor.full_scale_N[1] == pytest.approx((p.adc_range_V - sensor.lsb_V) / 0.27e6)


def test_drift_variance_grows_linearly() -> None:
    density = 0.01e-6
    p = quiet(offset_N=0.3e-6, offset_drift_N_per_sqrt_s=density)
    n_sensors, n = 400, 10_000  # 1 s each
    seeds = np.random.SeedSequence(2024).spawn(n_sensors)
    runs = np.empty((n_sensors, n))
    for i, seed in enumerate(seeds):
        sensor = ForceSensor(p, np.random.default_rng(seed))
        runs[i] = sensor.read(np.zeros(n)).force_N - p.offset_N
    t = np.arange(1, n + 1) / FS
    var = runs.var(axis=0)
    picks = [999, 2499, 4999, 9999]  # 0.1, 0.25, 0.5, 1 s
    ratios = var[picks] / (density**2 * t[picks])
    slope = float(np.sum(var * t) / np.sum(t * t))  # fit var = slope * t
    print(
        f"drift var/(D^2 t) at 0.1/0.25/0.5/1 s: {np.round(ratios, 3)}, "
        f"fitted D^2 / expected {slope / density**2:.3f}"
    )
    assert slope == pytest.approx(density**2, rel=0.25)
    assert np.all((ratios > 0.7) & (ratios < 1.4))


def test_rejects_bad_input() -> None:
    sensor = ForceSensor(ForceSensorParams(), np.random.default_rng(0))
    with pytest.raises(ValueError):
        sensor.read(np.zeros((3, 2)))
    with pytest.raises(ValueError):
        ForceSensorParams(bandwidth_Hz=6000.0)
    empty = sensor.read(np.zeros(0))
    assert empty.volts.shape == (0,) and empty.force_N.shape == (0,)
