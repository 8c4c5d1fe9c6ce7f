"""The detector bank: the same events as each detector on its own, by blocks of any size,
with the zero (tare plus tracked drift), the force limit and the fault check."""

from __future__ import annotations

import numpy as np
import pytest

from micropush.signals.bank import DetectorBank
from micropush.signals.baseline import BaselineTracker
from micropush.signals.build import build_detectors, detector_from_spec
from micropush.spec.detectors import default_detectors

from .test_threshold import random_sizes

RATE_HZ = 10_000.0
UN = 1e-6


def pushing(seed: int, n: int = 30_000) -> tuple[np.ndarray, np.ndarray]:
    """Free air, a contact with stick-slip, a rise to an obstacle and a release."""
    rng = np.random.default_rng(seed)
    t = np.arange(1, n + 1) / RATE_HZ
    f = np.zeros(n)
    k0 = n // 5
    saw = 2 * UN + 0.6 * UN * ((np.arange(n - k0) % int(rng.integers(12, 20))) / 15.0)
    f[k0:] = saw
    f[k0 : k0 + 300] += np.linspace(0, 3.5 * UN, 300)
    k1 = 3 * n // 5
    f[k1:] += np.linspace(0, 12 * UN, n - k1)
    f[-n // 10 :] = 0.0
    return t, 0.3 * UN + f + rng.normal(0, 0.05 * UN, n)


def make_bank(limit: float = 10 * UN, track: bool = True) -> DetectorBank:
    base = BaselineTracker(RATE_HZ, tau=0.5, band=0.15 * UN, limit=2 * UN) if track else None
    dets = list(build_detectors(default_detectors(), RATE_HZ).values())
    return DetectorBank(dets, RATE_HZ, force_limit=limit, fault_stall=10e-3, baseline=base)


def scan_blocks(bank: DetectorBank, t: np.ndarray, f: np.ndarray, sizes: list[int]):
    rows, zeros, start = [], [], 0
    for size in sizes:
        r, z = bank.scan(t[start : start + size], f[start : start + size])
        r[:, 0] += start
        rows.append(r)
        zeros.append(z)
        start += size
    return np.concatenate(rows), np.concatenate(zeros)


@pytest.mark.parametrize("seed", range(3))
def test_bank_gives_each_detectors_own_events_whatever_the_blocks(seed: int) -> None:
    t, f = pushing(seed)
    tare = float(np.mean(f[:200]))
    whole = make_bank(track=False)
    whole.tare(tare)
    rows, zero = scan_blocks(whole, t, f, [len(f)])
    np.testing.assert_array_equal(zero, np.full(len(f), tare))
    specs = default_detectors()
    found = 0
    for j, (name, spec) in enumerate(specs.items()):
        own = detector_from_spec(name, spec, RATE_HZ).detect(t, f - tare)
        mine = rows[rows[:, 1] == j]
        assert [e.sample for e in own] == [int(r[0]) for r in mine], name
        assert [e.value for e in own] == [r[2] for r in mine], name
        found += len(own)
    assert found >= 3  # contact, break-away, obstacle at least
    limit = rows[rows[:, 1] == whole.detectors.index(whole.force_limit)]
    assert len(limit) == 1  # the rise to the obstacle passes the force limit once
    assert f[int(limit[0, 0])] - tare >= 10 * UN > f[int(limit[0, 0]) - 1] - tare
    rng = np.random.default_rng(seed)
    for _ in range(3):
        bank = make_bank(track=False)
        bank.tare(tare)
        split, _ = scan_blocks(bank, t, f, random_sizes(rng, len(f), int(rng.choice([1, 37, 900]))))
        np.testing.assert_array_equal(split, rows)


def test_zero_follows_the_drift_like_the_tracker_and_the_limit_sees_the_tare_alone() -> None:
    n = 40_000
    t = np.arange(1, n + 1) / RATE_HZ
    drift = np.linspace(0.0, 0.8 * UN, n)  # 0.2 uN/s: slow enough to be tracked
    f = 0.3 * UN + drift
    bank = make_bank(limit=0.7 * UN)
    assert np.all(bank.scan(t[:100], f[:100])[1] == 0.0)  # no zero before the first tare
    bank.tare(0.3 * UN)
    rows, zero = bank.scan(t[100:], f[100:])
    tracker = BaselineTracker(RATE_HZ, tau=0.5, band=0.15 * UN, limit=2 * UN)
    np.testing.assert_allclose(zero, 0.3 * UN + tracker.process(f[100:] - 0.3 * UN), atol=1e-18)
    events = {bank.detectors[int(r[1])].event for r in rows}
    # the drift never looks like contact, but the force limit (tare alone) sees it
    assert "contact" not in events
    assert "force_limit" in events


def test_faults_and_stop_mask() -> None:
    bank = make_bank()
    t = np.arange(1, 301) / RATE_HZ
    f = np.full(300, 0.3 * UN) + np.random.default_rng(0).normal(0, 0.05 * UN, 300)
    f[120] = np.nan
    rows, _ = bank.scan(t, f)
    fault = [r for r in rows if bank.detectors[int(r[1])].event == "fault"]
    assert len(fault) == 1 and int(fault[0][0]) == 120
    event = bank.event(fault[0], t, first_sample=1000)
    assert (event.type, event.sample, event.detail) == ("fault", 1120, "non-finite sample")
    stops = bank.stops({"contact"})
    assert [d.event for d, s in zip(bank.detectors, stops, strict=True) if s] == [
        "contact",
        "force_limit",
        "fault",
    ]


def stated_bank() -> DetectorBank:
    """The default detectors on a sensor stated at 0.05 uN of noise (2 kHz, 8 N/m)."""
    from micropush.facts import SensorFacts

    return DetectorBank(
        list(build_detectors(default_detectors(), RATE_HZ).values()),
        RATE_HZ,
        force_limit=20 * UN,
        fault_stall=10e-3,
        sensor=SensorFacts(RATE_HZ, 0.05 * UN, 2000.0, 8.0, 0.01 * UN),
    )


def test_after_a_tare_the_filters_start_at_the_zero() -> None:
    # a tare is taken at rest: the first sample after it is filtered like every other,
    # so one sample that the filter takes to 0.9 of the touch level is no contact (taken
    # raw, it would be 0.9 / a times the level)
    bank = stated_bank()
    bank.tare(0.0, 0.05 * UN)
    bank.new_move(1.6e-3, 0.2e-3)
    contact = next(d for d in bank.detectors if d.event == "contact")
    a, level = contact.params[contact.param_slots.a], contact.params[contact.param_slots.on]
    assert a < 0.9  # so that the raw sample would be above the level
    t = np.arange(1, 101) / RATE_HZ
    f = np.zeros(100)
    f[0] = 0.9 * level / a
    rows, _ = bank.scan(t, f)
    assert [bank.detectors[int(r[1])].event for r in rows] == []
    # and a force that stays there is a contact within a few filter time constants
    rows, _ = bank.scan(t + 0.01, np.full(100, 2 * level))
    assert [bank.detectors[int(r[1])].event for r in rows][:1] == ["contact"]


def test_a_tare_raises_the_levels_but_never_lowers_them_past_the_stated_noise() -> None:
    # a tare's MAD over a few hundred samples reads the noise low by chance; a contact
    # level from that reading would sit below its k sigma and fire in free air
    def contact_level(noise: float) -> float:
        bank = stated_bank()
        bank.tare(0.0, noise)
        bank.new_move(1.6e-3, 0.2e-3)
        assert bank.context.noise_N == max(noise, 0.05 * UN)
        contact = next(d for d in bank.detectors if d.event == "contact")
        return float(contact.params[contact.param_slots.on])

    stated = contact_level(0.05 * UN)
    assert contact_level(0.04 * UN) == stated
    assert contact_level(0.0) == stated
    assert contact_level(0.15 * UN) > 1.5 * stated
