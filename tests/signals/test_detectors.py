"""Tests of the force-signal detectors: block streaming, behaviour, state and config.

Expected event samples are computed here by independent code: the closed forms of the
first-order low-passes where they exist, otherwise plain-Python re-implementations of
the recurrences ``y += a * (x - y)`` started at the first sample and of the rules the
detectors document (the contact hysteresis, the peak envelope, the break-away drop).

The adaptive detectors (level, envelope, break-away) take their levels and times from a
:class:`~micropush.signals.context.Context`; their expectations are computed from their
settings (the spec defaults) and that context, never copied from a run.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from micropush.errors import ConfigError
from micropush.events import Event
from micropush.facts import SensorFacts
from micropush.signals.context import Context
from micropush.signals.detectors import (
    BREAK_STATE,
    CUSUM_STATE,
    ENVELOPE_STATE,
    FAST_SLOW_STATE,
    LEVEL_STATE,
    RATIO_STATE,
    TOUCH_STATE,
    BreakAwayDetector,
    CusumDetector,
    Detector,
    EnvelopeDetector,
    FaultDetector,
    LevelDetector,
    RatioDetector,
    ThresholdDetector,
)
from micropush.spec.detectors import (
    BreakAwayDetectorSpec,
    EnvelopeDetectorSpec,
    LevelDetectorSpec,
)

from .streaming import stream

RATE_HZ = 10_000.0
DT = 1.0 / RATE_HZ
UN = 1e-6  # one micronewton

#: A rig's stated force channel: 10 kHz, 0.05 uN noise, 2 kHz bandwidth, 8 N/m, drift.
FACTS = SensorFacts(RATE_HZ, 0.05 * UN, 2000.0, 8.0, 0.01 * UN)
SPEED = 0.2e-3  # m/s
#: A move at 0.2 mm/s against the 8 N/m cantilever, after a tare that measured 0.05 uN.
MOVING = Context(FACTS, 0.05 * UN, rate_N_per_s=8.0 * SPEED, speed_m_per_s=SPEED)
#: The same rig at rest.
RESTING = Context(FACTS, 0.05 * UN)


# --------------------------------------------------------------------------- helpers


def times(n: int) -> np.ndarray:
    return np.arange(n) * DT


def alpha(tau: float) -> float:
    return 1.0 - math.exp(-DT / tau)


def lowpass(x: np.ndarray, a: float) -> np.ndarray:
    """First-order low-pass started at the first sample (plain Python, not compiled)."""
    y = np.empty(len(x))
    acc = float(x[0])
    for i, v in enumerate(x.tolist()):
        acc += a * (v - acc)
        y[i] = acc
    return y


def first_index(mask: np.ndarray) -> int:
    hits = np.flatnonzero(mask)
    assert hits.size, "the expectation itself has no crossing"
    return int(hits[0])


def random_sizes(rng: np.random.Generator, n: int) -> list[int]:
    """A random partition of n samples with many blocks of length 0 and 1."""
    sizes: list[int] = []
    left = n
    while left > 0:
        kind = rng.integers(4)
        size = (0, 1, int(rng.integers(2, 40)), int(rng.integers(40, 3000)))[kind]
        size = min(size, left)
        sizes.append(size)
        left -= size
    sizes.insert(int(rng.integers(len(sizes) + 1)), 0)
    return sizes


def same_events(a: list[Event], b: list[Event]) -> bool:
    """Equal type, time, detector, sample and value (NaN equal to NaN)."""
    if len(a) != len(b):
        return False
    for x, y in zip(a, b, strict=True):
        if (x.type, x.t, x.detector, x.sample) != (y.type, y.t, y.detector, y.sample):
            return False
        if not (x.value == y.value or (math.isnan(x.value) and math.isnan(y.value))):
            return False
    return True


def pushing_signal(seed: int, cycles: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Contacts with a break-away peak, stick-slip sawtooth, an obstacle ramp, steps and
    drops to zero, plus Gaussian noise: every detector below fires several times."""
    rng = np.random.default_rng(seed)
    parts: list[np.ndarray] = []
    for _ in range(cycles):
        parts.append(np.zeros(500))
        k = np.arange(2500)
        saw = 1.5 * UN + 1.0 * UN * ((k % 80) / 80)
        saw[:150] = np.linspace(0.0, 4 * UN, 150)
        saw[150:300] = np.linspace(4 * UN, 1.5 * UN, 150)
        parts += [
            saw,
            np.linspace(2 * UN, 9 * UN, 200),
            np.full(800, 9 * UN),
            np.full(600, 3 * UN),
            np.full(400, 7 * UN),
        ]
    x = np.concatenate(parts)
    x = x + rng.normal(0.0, 0.03 * UN, x.size)
    return times(x.size), x


def fault_signal(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Exact zeros between contacts (stalls), non-finite samples and timestamp gaps."""
    rng = np.random.default_rng(seed)
    block = np.concatenate([np.zeros(450), 2 * UN + rng.normal(0, 0.03 * UN, 1500)])
    x = np.tile(block, 4)
    x[[700, 2600, 2601, 5000]] = [np.nan, np.inf, -np.inf, np.nan]
    t = times(x.size)
    t[3000:] += 0.05
    t[6500:] += 0.02
    return t, x


def adapted(det: Detector, ctx: Context = MOVING) -> Detector:
    """``det`` after it followed ``ctx`` (the tare's noise and the move)."""
    det.adapt(ctx)
    return det


Factory = Callable[[], Detector]

FACTORIES: dict[str, Factory] = {
    "ratio-rising": lambda: RatioDetector("ratio", "obstacle", RATE_HZ, arm_after=0.0),
    "ratio-falling": lambda: RatioDetector(
        "ratio_f", "loss_of_object", RATE_HZ, direction="falling", arm_after=0.0
    ),
    "envelope": lambda: adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ)),
    "envelope-quiet": lambda: EnvelopeDetector("envelope", "obstacle", RATE_HZ),
    "cusum-rising": lambda: CusumDetector("cusum", "obstacle", RATE_HZ, arm_after=30e-3),
    "cusum-falling": lambda: CusumDetector(
        "cusum_f", "loss_of_object", RATE_HZ, direction="falling", arm_after=30e-3
    ),
    "level-rising": lambda: adapted(LevelDetector("level", "contact", RATE_HZ)),
    "level-falling": lambda: adapted(
        LevelDetector("level_f", "loss_of_object", RATE_HZ, direction="falling")
    ),
    "level-falling-resting": lambda: adapted(
        LevelDetector("level_f", "loss_of_object", RATE_HZ, direction="falling"), RESTING
    ),
    "break-away": lambda: adapted(BreakAwayDetector("break", "break_away", RATE_HZ)),
    "break-away-quiet": lambda: BreakAwayDetector("break", "break_away", RATE_HZ),
    "fault": lambda: FaultDetector(stall=10e-3),
}


def signal_for(key: str, seed: int) -> tuple[np.ndarray, np.ndarray]:
    return fault_signal(seed) if key == "fault" else pushing_signal(seed)


# ------------------------------------------------------------ streaming equivalence


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("key", list(FACTORIES))
def test_random_block_streaming_equals_whole_array_detect(key: str, seed: int) -> None:
    t, x = signal_for(key, seed)
    whole = FACTORIES[key]().detect(t, x)
    assert len(whole) >= 2, "the test signal must make the detector fire several times"
    sizes = random_sizes(np.random.default_rng(100 + seed), len(x))
    assert 0 in sizes and 1 in sizes
    streamed = stream(FACTORIES[key](), t, x, sizes)
    assert same_events(streamed, whole), (streamed, whole)


@pytest.mark.parametrize("key", list(FACTORIES))
def test_sample_by_sample_streaming_equals_detect(key: str) -> None:
    t, x = signal_for(key, 7)
    n = min(9000, len(x))
    whole = FACTORIES[key]().detect(t[:n], x[:n])
    assert whole
    assert same_events(stream(FACTORIES[key](), t[:n], x[:n], [1] * n), whole)


@pytest.mark.parametrize("key", list(FACTORIES))
def test_snapshot_process_restore_replays_identically(key: str) -> None:
    t, x = signal_for(key, 3)
    det = FACTORIES[key]()
    total = det.detect(t, x)
    assert len(total) >= 2
    # stop just before the second event so the replayed block contains events
    cut = max(total[1].sample - 400, 1)
    det.reset()
    head = stream(det, t[:cut], x[:cut], [cut])
    snap = det.snapshot()
    rest_t, rest_x = t[cut:], x[cut:]
    first = stream(det, rest_t, rest_x, [len(rest_x)])
    state_after = det.snapshot()
    det.restore(snap)
    second = stream(det, rest_t, rest_x, [len(rest_x)])
    assert first, "the replayed block must contain an event"
    assert same_events(first, second)
    np.testing.assert_array_equal(det.snapshot(), state_after)
    shifted = [Event(e.type, e.t, e.detector, e.value, e.sample + cut) for e in first]
    assert same_events(head + shifted, total)


@pytest.mark.parametrize("key", list(FACTORIES))
def test_reset_forgets_everything(key: str) -> None:
    t, x = signal_for(key, 4)
    det = FACTORIES[key]()
    once = det.detect(t, x)
    det.reset()
    assert same_events(det.detect(t, x), once)


@pytest.mark.parametrize("key", list(FACTORIES))
def test_empty_block_is_no_event_and_keeps_state(key: str) -> None:
    det = FACTORIES[key]()
    t, x = signal_for(key, 5)
    det.process(t[:1234], x[:1234])
    snap = det.snapshot()
    assert det.process(np.empty(0), np.empty(0)) is None
    np.testing.assert_array_equal(det.snapshot(), snap)


@pytest.mark.parametrize("key", list(FACTORIES))
def test_million_samples_detect_equals_500_sample_blocks(key: str) -> None:
    n = 1_000_000
    t, x = signal_for(key, 11)
    reps = -(-n // len(x))
    x = np.tile(x, reps)[:n]
    if key == "fault":
        steps = np.diff(t, prepend=t[0] - DT)
        t = np.cumsum(np.tile(steps, reps)[:n])
    else:
        t = times(n)
    whole = FACTORIES[key]().detect(t, x)
    assert len(whole) >= 10
    streamed = stream(FACTORIES[key](), t, x, [500] * (n // 500))
    assert same_events(streamed, whole)


# ------------------------------------------------------------------ RatioDetector


def test_ratio_rising_fires_where_the_closed_forms_cross_the_ratio() -> None:
    low, high, k_step, n = 2 * UN, 8 * UN, 1000, 2000
    x = np.full(n, low)
    x[k_step:] = high
    det = RatioDetector("ratio", "obstacle", RATE_HZ, ratio=2.0, arm_after=0.0)
    events = det.detect(times(n), x)
    # after the step, each filter approaches `high` as 1 - (1 - a)^m, m samples at high
    m = np.arange(1, n - k_step + 1)
    fast = high - (high - low) * (1 - alpha(2e-3)) ** m
    slow = high - (high - low) * (1 - alpha(50e-3)) ** m
    r = fast / np.maximum(slow, 0.3 * UN)
    k = first_index(r > 2.0)
    assert abs(r[k] - 2.0) > 1e-9 and abs(r[k - 1] - 2.0) > 1e-9  # not a marginal case
    assert len(events) == 1
    assert events[0].sample == k_step + k
    assert events[0].t == pytest.approx((k_step + k) * DT)
    assert events[0].value == pytest.approx(r[k], rel=1e-9)
    assert events[0].type == "obstacle" and events[0].detector == "ratio"


def test_ratio_falling_fires_on_a_drop_to_zero_at_the_closed_form_sample() -> None:
    level, k_drop, n = 5 * UN, 1000, 3000
    x = np.zeros(n)
    x[:k_drop] = level
    det = RatioDetector(
        "ratio", "loss_of_object", RATE_HZ, ratio=2.0, direction="falling", arm_after=0.0
    )
    events = det.detect(times(n), x)
    # fast / slow = ((1 - a_fast) / (1 - a_slow))^m while slow is above the floor
    q = (1 - alpha(2e-3)) / (1 - alpha(50e-3))
    m = math.floor(math.log(0.5) / math.log(q)) + 1
    assert level * (1 - alpha(50e-3)) ** m > 0.3 * UN
    assert events, "no loss-of-object event on a drop to zero"
    assert events[0].sample == k_drop + m - 1
    assert events[0].value < 0.5


def test_ratio_slow_ramp_below_the_ratio_does_not_fire() -> None:
    n = 15_000
    x = np.full(n, 2 * UN)
    x[2000:12_000] = np.linspace(2 * UN, 10 * UN, 10_000)
    x[12_000:] = 10 * UN
    r = lowpass(x, alpha(2e-3)) / np.maximum(lowpass(x, alpha(50e-3)), 0.3 * UN)
    assert r.max() < 1.2
    assert (
        RatioDetector("ratio", "obstacle", RATE_HZ, ratio=2.0, arm_after=0.0).detect(times(n), x)
        == []
    )
    # the same rise as a fast ramp does fire: the test can tell the two apart
    x_fast = np.full(n, 10 * UN)
    x_fast[:2000] = 2 * UN
    x_fast[2000:2020] = np.linspace(2 * UN, 10 * UN, 20)
    assert (
        len(RatioDetector("ratio", "obstacle", RATE_HZ, arm_after=0.0).detect(times(n), x_fast))
        == 1
    )


def test_ratio_arm_after_suppresses_events_in_the_first_arm_after_seconds() -> None:
    n, k_contact = 6000, 500
    x = np.zeros(n)
    x[k_contact:] = 3 * UN
    x[k_contact + 100 :] = 8 * UN  # 10 ms after contact: inside the arming window
    x[k_contact + 2000 :] = 24 * UN  # 200 ms after contact: armed by then
    arm = 30e-3
    k_above = first_index(lowpass(x, alpha(2e-3)) > 0.3 * UN)
    unarmed = RatioDetector("ratio", "obstacle", RATE_HZ, arm_after=0.0).detect(times(n), x)
    assert any(k_above <= e.sample < k_above + 300 for e in unarmed)
    armed = RatioDetector("ratio", "obstacle", RATE_HZ, arm_after=arm).detect(times(n), x)
    assert [e for e in armed if e.sample < k_above + round(arm * RATE_HZ) - 1] == []
    assert len(armed) == 1 and armed[0].sample > k_contact + 2000


def test_ratio_refractory_gives_one_event_for_one_step() -> None:
    # a step from 2 to 6 uN that rings (150 Hz, 20 ms decay) as the contact settles
    rng = np.random.default_rng(5)
    n, k_step = 4000, 1000
    after = np.arange(n - k_step) * DT
    x = np.full(n, 2 * UN)
    x[k_step:] = 6 * UN + 6 * UN * np.exp(-after / 20e-3) * np.sin(2 * np.pi * 150 * after)
    x = x + rng.normal(0, 0.05 * UN, n)
    chatter = RatioDetector("ratio", "obstacle", RATE_HZ, refractory=0.0, arm_after=0.0).detect(
        times(n), x
    )
    assert len(chatter) > 1  # without a refractory time the ringing re-fires
    assert all(e.sample < chatter[0].sample + 500 for e in chatter)
    events = RatioDetector("ratio", "obstacle", RATE_HZ, refractory=50e-3, arm_after=0.0).detect(
        times(n), x
    )
    assert [e.sample for e in events] == [chatter[0].sample]
    assert k_step <= events[0].sample < k_step + 50


# ------------------------------------------------- adaptive detectors: the contact

LEVEL = LevelDetectorSpec()
ENVELOPE = EnvelopeDetectorSpec()
BREAK = BreakAwayDetectorSpec()


def noise_gain(tau: float) -> float:
    """RMS out over RMS in of the first-order low-pass on white noise: sqrt(a / (2 - a))."""
    a = alpha(tau)
    return math.sqrt(a / (2.0 - a))


def zero_growth(facts: SensorFacts, k_zero: float = LEVEL.k_zero) -> float:
    """How far both contact levels rise per sqrt(sample in contact): k_zero times the
    stated drift over one sample."""
    return k_zero * facts.drift_N_per_sqrt_s * math.sqrt(DT)


class Contact:
    """The contact hysteresis the adaptive detectors document, re-implemented: a touch
    when the filtered force passes ``on``; a release once it has stayed below ``off``
    for ``hold_n`` samples after the first sample below, the count rising below ``off``,
    falling back between ``off`` and ``on`` and restarting above ``on``; in contact both
    levels rise by ``zk`` x sqrt(samples since the touch)."""

    def __init__(self, on: float, off: float, hold_n: float, zk: float = 0.0) -> None:
        self.on, self.off, self.hold_n, self.zk = on, off, hold_n, zk
        self.inside = False
        self.count = 0
        self.since = 0

    def step(self, f: float) -> int:
        if not self.inside:
            if f > self.on:
                self.inside, self.count, self.since = True, 0, 0
                return 1
            return 0
        self.since += 1
        grow = self.zk * math.sqrt(self.since)
        if f > self.on + grow:
            self.count = 0
        elif f < self.off + grow:
            self.count += 1
            if self.count > self.hold_n:
                self.inside, self.count = False, 0
                return -1
        elif self.count > 0:
            self.count -= 1
        return 0


def contact_of(det: Detector, ctx: Context) -> tuple[float, Contact]:
    """The detector's filter coefficient (checked against its time constant) and a fresh
    :class:`Contact` with its levels and hold in ``ctx``."""
    a, tau, on, off, hold_n = det.touch(ctx)
    assert a == pytest.approx(alpha(tau), rel=1e-12)
    return a, Contact(on, off, hold_n, zero_growth(ctx.facts, det.settings["k_zero"]))


def contact_changes(x: np.ndarray, det: Detector, ctx: Context) -> list[tuple[int, int]]:
    """Every (sample, +1 touch / -1 release) of ``x`` as the detector sees it in ``ctx``."""
    a, c = contact_of(det, ctx)
    out = []
    for k, f in enumerate(lowpass(x, a).tolist()):
        change = c.step(f)
        if change:
            out.append((k, change))
    return out


def moving_at(speed: float, facts: SensorFacts = FACTS, noise: float = 0.05 * UN) -> Context:
    """A move at ``speed`` (m/s) against the blocked part: force rate stiffness x speed."""
    return Context(facts, noise, facts.stiffness_N_per_m * speed, speed)


@pytest.mark.parametrize("ctx", [RESTING, MOVING], ids=["resting", "moving"])
def test_touch_level_is_k_sigma_times_the_filtered_noise_and_never_below_the_floor(
    ctx: Context,
) -> None:
    det = LevelDetector("level", "contact", RATE_HZ)
    noises = [0.0, 0.001 * UN, 0.01 * UN, 0.05 * UN, 0.15 * UN, 0.5 * UN]
    levels = []
    for noise in noises:
        a, tau, on, off, _ = det.touch(ctx.with_noise(noise))
        assert LEVEL.tau_min <= tau <= LEVEL.tau_max
        assert a == pytest.approx(alpha(tau), rel=1e-12)
        assert on == pytest.approx(max(LEVEL.floor, LEVEL.k_sigma * noise * noise_gain(tau)))
        assert on >= LEVEL.floor
        assert off == pytest.approx(LEVEL.release * on, rel=1e-12)
        levels.append(on)
    assert levels[0] == LEVEL.floor  # no noise: the floor
    assert levels[1] == LEVEL.floor  # 6 x the filtered 1 nN is below the floor
    assert all(b >= a for a, b in itertools.pairwise(levels))
    assert levels[-1] > 10 * LEVEL.floor


def test_three_times_the_noise_is_three_times_the_touch_level_above_the_floor() -> None:
    det = LevelDetector("level", "contact", RATE_HZ)
    _, tau1, on1, _, _ = det.touch(RESTING.with_noise(0.05 * UN))
    _, tau3, on3, _, _ = det.touch(RESTING.with_noise(0.15 * UN))
    assert on1 > LEVEL.floor
    assert tau1 == tau3  # at rest the filter does not depend on the noise
    assert on3 / on1 == pytest.approx(3.0, rel=1e-12)
    # in a move the noisier tare picks a slower filter, which passes less of the noise
    _, tau1, on1, _, _ = det.touch(MOVING.with_noise(0.05 * UN))
    _, tau3, on3, _, _ = det.touch(MOVING.with_noise(0.15 * UN))
    assert tau3 >= tau1
    assert 1.0 < on3 / on1 <= 3.0 * (1 + 1e-12)
    # with the filter pinned (tau_min = tau_max) the level is exactly proportional again
    pinned = LevelDetector("level", "contact", RATE_HZ, tau_min=0.2e-3, tau_max=0.2e-3)
    _, _, on1, _, _ = pinned.touch(MOVING.with_noise(0.05 * UN))
    _, _, on3, _, _ = pinned.touch(MOVING.with_noise(0.15 * UN))
    assert on1 > LEVEL.floor
    assert on3 / on1 == pytest.approx(3.0, rel=1e-12)


def test_touch_level_adds_k_zero_times_the_zero_error() -> None:
    det = LevelDetector("level", "contact", RATE_HZ)
    _, tau, on, _, _ = det.touch(RESTING)
    later = RESTING.with_zero_horizon(100.0)
    _, tau_later, on_later, _, _ = det.touch(later)
    assert later.zero_noise_N == pytest.approx(FACTS.drift_N_per_sqrt_s * 10.0)
    assert tau_later == tau
    assert on_later - on == pytest.approx(LEVEL.k_zero * FACTS.drift_N_per_sqrt_s * 10.0)


def ramp_delay(ctx: Context, tau: np.ndarray, spec: Any = LEVEL) -> np.ndarray:
    """The filter's lag plus the time a ramp at the move's force rate takes to reach the
    touch level behind a filter of ``tau`` (s)."""
    a = 1.0 - np.exp(-DT / tau)
    level = np.maximum(spec.floor, spec.k_sigma * ctx.noise_N * np.sqrt(a / (2.0 - a)))
    return tau + level / ctx.rate_N_per_s


def test_ramp_tau_lies_in_its_range_is_tau_max_at_rest_and_shrinks_with_the_rate() -> None:
    s = LEVEL
    rates = [0.0, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1.6e-3, 1e-2, 1e-1]
    taus = []
    for rate in rates:
        ctx = MOVING.with_move(rate, SPEED)
        tau = ctx.ramp_tau(s.k_sigma, s.tau_min, s.tau_max, s.floor, s.k_zero)
        assert s.tau_min <= tau <= s.tau_max
        taus.append(tau)
        if rate > 0:
            # the chosen filter sees the ramp (about) as soon as the best of any filter
            grid = np.geomspace(s.tau_min, s.tau_max, 5000)
            best = float(ramp_delay(ctx, grid).min())
            assert float(ramp_delay(ctx, np.array([tau]))[0]) <= best * 1.01
    assert taus[0] == s.tau_max
    assert all(b <= a for a, b in itertools.pairwise(taus))
    assert taus[-1] < taus[2] < taus[0]
    assert taus[-1] == pytest.approx(s.tau_min)  # a fast ramp: the fastest filter
    # with no noise any filter reaches the floor in the same time, plus its lag
    assert MOVING.with_noise(0.0).ramp_tau(
        s.k_sigma, s.tau_min, s.tau_max, s.floor
    ) == pytest.approx(s.tau_min)


def test_filter_is_never_faster_than_the_sensor_nor_slower_than_half_the_hold() -> None:
    det = LevelDetector("level", "contact", RATE_HZ)
    slow_sensor = SensorFacts(RATE_HZ, 0.05 * UN, 50.0, 8.0)  # its own tau: 3.2 ms
    ctx = moving_at(1e-3, slow_sensor)  # a fast move: it wants the fastest filter
    sensor_tau = 1.0 / (2 * math.pi * 50.0)
    assert ctx.sensor_tau == pytest.approx(sensor_tau)
    assert ctx.ramp_tau(LEVEL.k_sigma, LEVEL.tau_min, LEVEL.tau_max) >= sensor_tau
    _, tau, _, _, _ = det.touch(ctx)
    assert tau >= sensor_tau * (1 - 1e-12)
    # at rest (no ramp to see) the filter is as slow as half the release hold allows
    _, tau, _, _, hold_n = det.touch(RESTING)
    assert hold_n == round(LEVEL.hold * RATE_HZ)
    assert LEVEL.hold / 2 < LEVEL.tau_max
    assert tau == pytest.approx(max(LEVEL.tau_min, RESTING.sensor_tau, LEVEL.hold / 2))


@pytest.mark.parametrize("speed", [0.05e-3, 0.1e-3, 0.2e-3, 0.3e-3, 10e-3])
def test_release_hold_is_hold_travel_at_the_move_speed_and_at_least_hold(speed: float) -> None:
    det = LevelDetector("level", "loss_of_object", RATE_HZ, direction="falling")
    hold_n = det.touch(moving_at(speed))[4]
    assert hold_n == round(max(LEVEL.hold, LEVEL.hold_travel / speed) * RATE_HZ)
    assert det.touch(moving_at(speed / 2))[4] >= hold_n
    if LEVEL.hold_travel / speed > 2 * LEVEL.hold:
        assert det.touch(moving_at(speed / 2))[4] == pytest.approx(2 * hold_n, abs=1)


def test_adapt_recomputes_the_kernel_parameters_of_a_new_context() -> None:
    for cls in (LevelDetector, EnvelopeDetector, BreakAwayDetector):
        det = cls("det", "e", RATE_HZ)
        quiet = det.params
        assert det.context == Context.quiet(RATE_HZ)
        det.adapt(MOVING)
        assert det.context == MOVING
        assert not np.array_equal(det.params, quiet)
        assert np.array_equal(det.params, cls("det", "e", RATE_HZ, context=MOVING).params)
        on = det.params[det.param_slots.on]
        assert on == pytest.approx(det.touch(MOVING)[2])  # the touch level
        det.adapt(Context.quiet(RATE_HZ))
        assert np.array_equal(det.params, quiet)


def test_adaptive_settings_are_the_spec_defaults_with_the_given_on_top() -> None:
    for cls, spec in (
        (LevelDetector, LEVEL),
        (EnvelopeDetector, ENVELOPE),
        (BreakAwayDetector, BREAK),
    ):
        defaults = spec.model_dump(exclude={"kind", "event"})
        assert cls("det", "e", RATE_HZ).settings == defaults
        assert cls("det", "e", RATE_HZ, k_sigma=3.0).settings == defaults | {"k_sigma": 3.0}


@pytest.mark.parametrize(
    ("cls", "old"),
    [
        (LevelDetector, "level"),
        (LevelDetector, "tau_fast"),
        (LevelDetector, "rearm"),
        (EnvelopeDetector, "tau_fast"),
        (EnvelopeDetector, "tau_envelope"),
        (EnvelopeDetector, "delay"),
        (EnvelopeDetector, "arm_after"),
        (EnvelopeDetector, "calm_until"),
        (EnvelopeDetector, "calm_drops"),
        (BreakAwayDetector, "arm_level"),
        (BreakAwayDetector, "tau_fast"),
    ],
)
def test_unknown_or_retired_settings_are_refused_by_name(cls: type[Detector], old: str) -> None:
    with pytest.raises(TypeError, match=old):
        cls("det", "e", RATE_HZ, **{old: 1e-3})


# --------------------------------------------------------------- EnvelopeDetector

#: The force rate of the move against a blocked part, per sample (N).
BLOCKED = MOVING.rate_N_per_s * DT


def slide(
    n_saw: int = 3000,
    low: float = 1.5 * UN,
    high: float = 2 * UN,
    period: int = 100,
    peak: float | None = None,
    lead: int = 200,
) -> np.ndarray:
    """No contact for ``lead`` samples, a touch that rises to a break-away ``peak``
    (default ``high``) in 30 samples and slips to ``low``, then stick-slip: linear sticks
    from ``low`` to ``high`` of ``period`` samples, each ending in an instant slip. It
    ends after a slip.

    The default slips (25 %) are small enough that the filtered force falls past the
    drop in one sample only, so each slip confirms one peak and the peaks are regular.
    """
    assert n_saw % period == 0
    k = np.arange(n_saw)
    return np.concatenate(
        [
            np.zeros(lead),
            np.linspace(0.0, high if peak is None else peak, 31)[1:],
            low + (high - low) * (k % period) / (period - 1),
        ]
    )


def ramp(start: float, slope: float, n: int) -> np.ndarray:
    return start + slope * np.arange(1, n + 1)


def envelope_expected(
    x: np.ndarray, det: EnvelopeDetector, ctx: Context
) -> list[tuple[int, float]]:
    """(sample, reference) of the envelope rule in each contact, re-implemented from its
    documentation: slip-confirmed peaks, their envelope decaying by e over
    ``envelope_travel`` and never below the mean over ``mean_travel``; armed at the first
    slip or after ``arm_travel``, blind for ``settle_travel``; fires once the force has
    been above margin x the reference plus the offset for ``fire_hold``. The rise rule
    is left out (each test checks it holds, or turns it off) and so is the spread of the
    slip peaks (each test's peaks are regular)."""
    p = det.settings
    a, c = contact_of(det, ctx)
    noise = ctx.noise_N * noise_gain(det.touch(ctx)[1])
    v = ctx.speed_m_per_s
    decay = math.exp(-DT * v / p["envelope_travel"])
    a_mean = 1.0 - math.exp(-DT * v / p["mean_travel"])
    arm_n = p["arm_travel"] / v * RATE_HZ if v > 0 else math.inf
    settle_n = p["settle_travel"] / v * RATE_HZ if v > 0 else 0.0
    drop_min = p["drop_k_sigma"] * noise
    offset = max(p["offset"], p["offset_k_sigma"] * noise)
    fire_n = round(p["fire_hold"] * RATE_HZ)
    out: list[tuple[int, float]] = []
    peak = mean = env = 0.0
    n = above = 0
    armed = fired = falling = False
    for k, f in enumerate(lowpass(x, a).tolist()):
        if c.step(f) == 1:
            peak = mean = f
            env, n, above, armed, fired, falling = 0.0, 0, 0, False, False, False
        if not c.inside:
            continue
        env *= decay
        n += 1  # the touch sample is the first: n - 1 samples of travel since it
        mean += a_mean * (f - mean)
        if falling:  # one slip is one drop: down to its trough, then out of the noise
            if f < peak:
                peak = f
            elif f - peak > drop_min:
                falling, peak = False, f
        elif f > peak:
            peak = f
        elif peak - f > max(p["drop"] * peak, drop_min):
            env, armed, peak, falling = max(env, peak), True, f, True
        armed = armed or n - 1 >= arm_n
        if fired or not armed or n - 1 < settle_n:
            above = 0
            continue
        ref = p["margin"] * max(env, mean)
        if f > ref + offset:
            above += 1
            if above > fire_n:
                out.append((k, ref))
                fired = True
        else:
            above = 0
    return out


def rise_over_rate(x: np.ndarray, det: EnvelopeDetector, ctx: Context, k: int) -> float:
    """How far the filtered force at ``k`` leads a copy of itself lagging by the rate
    rule's time constant, in units of rate x the blocked force rate x that time."""
    p = det.settings
    a, tau, on, _, _ = det.touch(ctx)
    fast = lowpass(x, a)
    k_touch = first_index(fast > on)
    r = p["rate"] * ctx.rate_N_per_s
    tau_rate = min(p["tau_rate_max"], max(tau, p["rate_k_sigma"] * ctx.filtered_noise(tau) / r))
    lag = lowpass(fast[k_touch:], alpha(tau_rate))
    return float((fast[k] - lag[k - k_touch]) / (r * tau_rate))


def test_envelope_fires_when_a_ramp_rises_past_margin_times_the_slip_peaks() -> None:
    x = slide()
    k_ramp = len(x)
    x = np.concatenate([x, ramp(1.5 * UN, BLOCKED, 300)])
    det = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ))
    expected = envelope_expected(x, det, MOVING)
    assert len(expected) == 1
    k, reference = expected[0]
    assert k_ramp < k < k_ramp + 30
    # the reference is margin x the stick-slip peaks, decayed a little since the last
    assert ENVELOPE.margin * 2 * UN * 0.99 < reference < ENVELOPE.margin * 2 * UN
    assert rise_over_rate(x, det, MOVING, k) > 1.0  # the rate rule holds, comfortably
    events = det.detect(times(len(x)), x)
    assert [e.sample for e in events] == [k]
    fast = lowpass(x, det.touch(MOVING)[0])
    assert events[0].value == pytest.approx(fast[k] / reference, rel=1e-9)
    assert events[0].type == "obstacle" and events[0].detector == "envelope"


def test_envelope_without_slips_the_mean_over_mean_travel_is_the_reference() -> None:
    # a slide whose stick-slip the sensor does not show: a steady noisy 3 uN, no slip
    rng = np.random.default_rng(6)
    x = np.concatenate([np.zeros(200), np.linspace(0.0, 3 * UN, 31)[1:], np.full(3000, 3 * UN)])
    k_ramp = len(x)
    x = np.concatenate([x, ramp(3 * UN, 0.5 * BLOCKED, 200)])
    x = x + rng.normal(0.0, MOVING.noise_N, x.size)
    # armed by 40 um of travel (2000 samples), when the mean has almost reached 3 uN
    det = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ, arm_travel=40e-6))
    expected = envelope_expected(x, det, MOVING)
    assert len(expected) == 1
    k, reference = expected[0]
    # the reference is margin x the mean
    assert ENVELOPE.margin * 2.95 * UN < reference < ENVELOPE.margin * 3.01 * UN
    assert k_ramp < k < k_ramp + 40
    assert rise_over_rate(x, det, MOVING, k) > 1.0
    events = det.detect(times(len(x)), x)
    assert [e.sample for e in events] == [k]
    assert events[0].value == pytest.approx(lowpass(x, det.touch(MOVING)[0])[k] / reference)


def test_envelope_irregular_slip_peaks_raise_the_margin_by_their_spread() -> None:
    # sticks from 1.5 uN to peaks alternating between 2.0 and 2.2 uN (spread 0.1 uN)
    sticks = [np.zeros(200), np.linspace(0.0, 2 * UN, 31)[1:]]
    for i in range(30):
        top = (2.0, 2.2)[i % 2] * UN
        sticks.append(1.5 * UN + (top - 1.5 * UN) * np.arange(100) / 99)
    base = np.concatenate(sticks)
    x = np.concatenate([base, ramp(1.5 * UN, 0.1 * BLOCKED, 400)])
    fast = lowpass(x, adapted(EnvelopeDetector("e", "obstacle", RATE_HZ)).touch(MOVING)[0])
    found = {}
    for k_spread in (0.0, ENVELOPE.spread_k_sigma, 5.0):
        det = adapted(
            EnvelopeDetector("envelope", "obstacle", RATE_HZ, spread_k_sigma=k_spread, rate=0.0)
        )
        events = det.detect(times(len(x)), x)
        assert len(events) == 1
        found[k_spread] = events[0].sample
    # margin - 1 of the 2.2 uN peaks (0.22 uN) is more than one spread: no change ...
    k, _ = envelope_expected(x, det, MOVING)[0]
    assert found[0.0] == found[ENVELOPE.spread_k_sigma] == k
    # ... five spreads (0.5 uN) are more than the margin
    assert found[5.0] > found[0.0]
    assert fast[found[5.0]] > 2.2 * UN * 0.99 + 5.0 * 0.07 * UN


def test_envelope_the_noise_in_the_slip_peaks_is_not_counted_twice() -> None:
    # the irregular peaks above (spread 0.1 uN), noise-free, told apart only by the noise
    # the detector is told of: the noise's share of the peaks' spread is left out of the
    # spread term (the offset covers the noise), so the same force fires sooner, though
    # every other level would rise with the noise (here pinned: filter, drop, offset)
    sticks = [np.zeros(200), np.linspace(0.0, 2 * UN, 31)[1:]]
    for i in range(30):
        top = (2.0, 2.2)[i % 2] * UN
        sticks.append(1.5 * UN + (top - 1.5 * UN) * np.arange(100) / 99)
    x = np.concatenate([*sticks, ramp(1.5 * UN, 0.1 * BLOCKED, 400)])
    pinned = dict(spread_k_sigma=5.0, rate=0.0, tau_min=0.5e-3, tau_max=0.5e-3, drop_k_sigma=0.0)
    pinned.update(offset_k_sigma=0.0, k_sigma=0.0, k_zero=0.0, stop_intervals=0.0)
    found = []
    for noise in (0.0, 0.25 * UN):
        det = EnvelopeDetector("envelope", "obstacle", RATE_HZ, **pinned)
        ctx = MOVING.with_noise(noise)
        det.adapt(ctx)
        events = det.detect(times(len(x)), x)
        assert len(events) == 1
        found.append(events[0].sample)
    assert 0.07 * UN < MOVING.with_noise(0.25 * UN).filtered_noise(0.5e-3) < 0.09 * UN
    assert found[1] < found[0]


def test_envelope_a_rise_without_slips_keeps_its_reference_one_with_slips_lifts_it() -> None:
    det = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ, rate=0.0))
    base = slide()
    # (a) the force rises steadily to four times the stick-slip peaks: an obstacle
    steady = np.concatenate([base, ramp(1.5 * UN, 0.01 * UN, 700)])
    expected = envelope_expected(steady, det, MOVING)
    assert len(expected) == 1
    k, reference = expected[0]
    assert reference < ENVELOPE.margin * 2 * UN  # the ramp never entered the envelope
    assert [e.sample for e in det.detect(times(len(steady)), steady)] == [k]
    # (b) the same rise, in sticks each 5 % above the last: each slip confirms its peak,
    # the envelope follows, no peak passes margin x the last one
    sticks = [base]
    high = 2 * UN
    while high < 8 * UN:
        high *= 1.05
        sticks.append(0.75 * high + 0.25 * high * np.arange(100) / 99)
    grown = np.concatenate(sticks)
    assert grown[len(base) :].max() > 3.5 * 2 * UN
    assert envelope_expected(grown, det, MOVING) == []
    det.reset()
    assert det.detect(times(len(grown)), grown) == []


@pytest.mark.parametrize("rate", [ENVELOPE.rate, 0.0])
def test_envelope_regular_noisy_stick_slip_does_not_fire(rate: float) -> None:
    rng = np.random.default_rng(4)
    x = slide(n_saw=30_000)  # 3 s: 600 um of travel, ten envelope_travel
    x = x + rng.normal(0.0, MOVING.noise_N, x.size)
    det = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ, rate=rate))
    assert det.detect(times(len(x)), x) == []
    # control: the detector is live, an obstacle at the end of the same slide fires
    k_ramp = len(x)
    y = np.concatenate([x, ramp(1.5 * UN, BLOCKED, 100) + rng.normal(0.0, MOVING.noise_N, 100)])
    det.reset()
    events = det.detect(times(len(y)), y)
    assert len(events) == 1 and k_ramp < events[0].sample < k_ramp + 30


@pytest.mark.parametrize(
    ("low", "high", "slips"),
    [(0.38 * UN, 0.5 * UN, False), (0.75 * UN, 1.0 * UN, True)],
    ids=["falls-within-the-noise", "falls-past-the-noise"],
)
def test_envelope_a_fall_within_the_noise_is_no_slip(low: float, high: float, slips: bool) -> None:
    det = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ))
    noise = MOVING.filtered_noise(det.touch(MOVING)[1])
    drop_min = ENVELOPE.drop_k_sigma * noise
    # both fall by far more than drop (10 %) of their peak; only one by more than 4 sigma
    assert high - low > 2 * ENVELOPE.drop * high
    assert (high - low < drop_min) != slips
    x = slide(n_saw=400, low=low, high=high, peak=high)
    x = np.concatenate([x, ramp(low, BLOCKED, 100)])  # well before the arm travel
    expected = envelope_expected(x, det, MOVING)
    assert len(expected) == int(slips)
    assert [e.sample for e in det.detect(times(len(x)), x)] == [k for k, _ in expected]


def test_envelope_waits_for_arm_travel_when_no_slip_arms_it() -> None:
    # the force rises from the touch on, without a slip (a part stuck from the start)
    x = np.concatenate([np.zeros(200), ramp(0.0, 0.5 * BLOCKED, 2000)])
    samples = []
    for arm_travel in (20e-6, 10e-6):
        det = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ, arm_travel=arm_travel))
        a, _, on, _, _ = det.touch(MOVING)
        k_touch = first_index(lowpass(x, a) > on)
        arm_n = round(arm_travel / SPEED * RATE_HZ)
        expected = envelope_expected(x, det, MOVING)
        events = det.detect(times(len(x)), x)
        assert [e.sample for e in events] == [k for k, _ in expected]
        assert len(events) == 1
        assert k_touch + arm_n - 1 <= events[0].sample <= k_touch + arm_n + 1
        assert rise_over_rate(x, det, MOVING, events[0].sample) > 1.0
        samples.append(events[0].sample)
    assert samples[0] - samples[1] == round(10e-6 / SPEED * RATE_HZ)
    # at rest no travel arms it: the same rise without a slip never fires
    resting = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ, rate=0.0), RESTING)
    assert resting.detect(times(len(x)), x) == []


def test_envelope_arms_at_the_first_slip_after_the_touch() -> None:
    held = np.full(300, 2.2 * UN)
    rise = ramp(2.2 * UN, 0.5 * BLOCKED, 200)
    with_slip = np.concatenate([np.zeros(200), np.linspace(0.0, 3 * UN, 31)[1:], held, rise])
    without = np.concatenate([np.zeros(200), np.linspace(0.0, 2.2 * UN, 31)[1:], held, rise])
    det = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ))
    expected = envelope_expected(with_slip, det, MOVING)
    assert len(expected) == 1
    k, reference = expected[0]
    # the break-away peak (3 uN, decaying over the travel since) is the reference, not
    # the 2.2 uN the force was held at
    assert ENVELOPE.margin * 2.2 * UN < reference < ENVELOPE.margin * 3 * UN
    assert k > len(with_slip) - len(rise)
    assert rise_over_rate(with_slip, det, MOVING, k) > 1.0
    assert [e.sample for e in det.detect(times(len(with_slip)), with_slip)] == [k]
    # without the slip the same rise, much higher, waits for the arm travel (1000 samples)
    det.reset()
    assert det.detect(times(len(without)), without) == []


def test_envelope_ignores_the_settle_travel_after_the_touch() -> None:
    # a slip 20 samples after the touch arms it, and the force goes far past the peak
    x = np.concatenate(
        [
            np.zeros(200),
            np.linspace(0.0, 3 * UN, 21)[1:],
            np.linspace(3 * UN, 1.5 * UN, 4)[1:],
            np.linspace(1.5 * UN, 10 * UN, 21)[1:],
            np.full(600, 10 * UN),
        ]
    )
    found = {}
    for settle in (0.0, 2e-6, 4e-6):
        det = adapted(
            EnvelopeDetector("envelope", "obstacle", RATE_HZ, settle_travel=settle, rate=0.0)
        )
        a, _, on, _, _ = det.touch(MOVING)
        k_touch = first_index(lowpass(x, a) > on)
        expected = envelope_expected(x, det, MOVING)
        events = det.detect(times(len(x)), x)
        assert [e.sample for e in events] == [k for k, _ in expected]
        assert len(events) == 1
        settle_n = round(settle / SPEED * RATE_HZ)
        assert events[0].sample >= k_touch + settle_n - 1
        found[settle] = events[0].sample
    assert found[0.0] < 200 + 60  # without it: as soon as the force passes the peak
    assert found[2e-6] > found[0.0]
    assert found[4e-6] - found[2e-6] == round(2e-6 / SPEED * RATE_HZ)


def test_envelope_fire_hold_needs_the_force_past_the_reference_that_long() -> None:
    base = slide()
    k0 = len(base)
    hold_n = round(2e-3 * RATE_HZ)
    short = np.concatenate([base, np.full(hold_n // 2, 4 * UN), slide(lead=0)[30:1030]])
    sustained = np.concatenate([base, np.full(600, 4 * UN)])
    det = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ, fire_hold=2e-3, rate=0.0))
    assert envelope_expected(short, det, MOVING) == []
    assert det.detect(times(len(short)), short) == []
    expected = envelope_expected(sustained, det, MOVING)
    assert [e.sample for e in det.detect(times(len(sustained)), sustained)] == [
        k for k, _ in expected
    ]
    immediate = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ, rate=0.0))
    first = immediate.detect(times(len(sustained)), sustained)
    assert len(first) == 1 and k0 <= first[0].sample < k0 + 10
    assert expected[0][0] - first[0].sample == hold_n
    # the short excursion does fire without the hold: it is long enough to be seen
    immediate.reset()
    assert len(immediate.detect(times(len(short)), short)) == 1


@pytest.mark.parametrize(
    ("rate", "slope", "fires"),
    [
        (ENVELOPE.rate, 0.4 * ENVELOPE.rate * BLOCKED, False),  # slower than the rule
        (ENVELOPE.rate, BLOCKED, True),  # as fast as a blocked part builds force
        (ENVELOPE.rate, 1.5 * ENVELOPE.rate * BLOCKED, True),
        (0.0, 0.4 * ENVELOPE.rate * BLOCKED, True),  # rate 0: any rise
    ],
)
def test_envelope_fires_only_on_a_rise_at_rate_times_the_blocked_force_rate(
    rate: float, slope: float, fires: bool
) -> None:
    base = slide()
    k0 = len(base)
    x = np.concatenate([base, ramp(1.5 * UN, slope, int(6 * UN / slope)), np.full(500, 7.5 * UN)])
    det = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ, rate=rate))
    events = det.detect(times(len(x)), x)
    expected = envelope_expected(x, det, MOVING)
    assert len(expected) == 1  # past the envelope in every case
    if not fires:
        assert events == []
        return
    if rate > 0:
        assert rise_over_rate(x, det, MOVING, expected[0][0]) > 1.0
    assert [e.sample for e in events] == [expected[0][0]]
    assert events[0].sample > k0


def calm_slide(plateau: float) -> tuple[np.ndarray, int]:
    """Fast stick-slip (2 ms, 1 to 3 uN) that stops at ``plateau``, and where it stops."""
    x = slide(n_saw=2000, low=1 * UN, high=3 * UN, period=20, peak=3 * UN)
    return np.concatenate([x, np.full(500, plateau)]), len(x)


#: The rhythm rules off: only the margin and the calm rule are left.
NO_RHYTHM = {"stop_intervals": 0.0, "plateau_intervals": 0.0}


def test_envelope_calm_zero_never_fires_on_a_stop_below_the_margin() -> None:
    det = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ, **NO_RHYTHM))
    assert ENVELOPE.calm == 0.0  # the default: the calm rule is off
    noise = MOVING.filtered_noise(det.touch(MOVING)[1])
    offset = max(ENVELOPE.offset, ENVELOPE.offset_k_sigma * noise)
    plateau = 3.3 * UN
    assert 3 * UN + offset < plateau < ENVELOPE.margin * 3 * UN + offset
    x, k_stop = calm_slide(plateau)
    assert det.detect(times(len(x)), x) == []
    # the shape rule on: the stick-slip stopped above every slip peak is an obstacle
    a = det.touch(MOVING)[0]
    change = np.abs(np.diff(lowpass(x, a)[1000:k_stop])).mean()
    usual = math.sqrt(2 / math.pi) * a * MOVING.noise_N * math.sqrt(2 / (2 - a))
    assert change > 1.2 * ENVELOPE.visible * usual  # the sensor shows the stick-slip
    calm = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ, calm=0.5, **NO_RHYTHM))
    events = calm.detect(times(len(x)), x)
    assert len(events) == 1 and k_stop < events[0].sample < k_stop + 100


def test_envelope_stopped_stick_slip_near_its_peaks_is_an_obstacle() -> None:
    # regular 2 ms stick-slip from 1 to 3 uN that stops at 2.9 uN: below the peaks and
    # the margin, so only the rhythm tells
    x, k_stop = calm_slide(2.9 * UN)
    det = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ))
    assert 2 * UN + ENVELOPE.stop_level * 1 * UN < 2.9 * UN < 3 * UN
    events = det.detect(times(len(x)), x)
    interval = 20
    assert len(events) == 1
    # stop_intervals of the measured mean interval after the last slip is confirmed
    assert k_stop + (ENVELOPE.stop_intervals - 0.5) * interval <= events[0].sample
    assert events[0].sample < k_stop + (ENVELOPE.stop_intervals + 1) * interval
    # off, the same stop is never seen
    off = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ, stop_intervals=0.0))
    assert off.detect(times(len(x)), x) == []


def test_stopped_stick_slip_at_the_sliding_mean_is_no_obstacle() -> None:
    # the stick-slip dies out into smooth sliding at its mean force
    x, _ = calm_slide(2.0 * UN)
    det = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ))
    assert det.detect(times(len(x)), x) == []


def irregular_slide(plateau: float, seed: int = 3) -> tuple[np.ndarray, int]:
    """Stick-slip from 1 to 3 uN whose intervals vary widely (5 to 60 samples), then a
    plateau, and where it starts."""
    rng = np.random.default_rng(seed)
    parts = [np.zeros(200), np.linspace(0, 3 * UN, 31)[1:]]
    for _ in range(200):
        n = int(rng.integers(5, 60))
        parts.append(np.linspace(1 * UN, 3 * UN, n))
    x = np.concatenate(parts)
    return np.concatenate([x, np.full(500, plateau)]), len(x)


def test_stopped_rule_has_no_opinion_on_irregular_stick_slip() -> None:
    x, _ = irregular_slide(2.9 * UN)
    det = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ))
    assert det.detect(times(len(x)), x) == []
    # trusting any rhythm, the same stop fires
    trusting = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ, stop_cv=10.0))
    assert len(trusting.detect(times(len(x)), x)) == 1


def test_stopped_rule_has_no_opinion_on_stick_slip_faster_than_the_sensor() -> None:
    # 2 ms slips seen by a 500 Hz sensor: fewer than stop_periods of its period apart
    x, _ = calm_slide(2.9 * UN)
    slow_sensor = replace(FACTS, bandwidth_Hz=500.0)
    ctx = replace(MOVING, facts=slow_sensor)
    assert ENVELOPE.stop_periods / 500.0 > 20 * DT
    det = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ), ctx)
    assert det.detect(times(len(x)), x) == []


def test_a_stick_past_the_envelope_must_clear_the_stick_margin() -> None:
    # regular stick-slip from 1 to 3 uN every 20 samples, then one stick on a patch of
    # higher friction that climbs to 3.6 uN (past margin x 3 uN) and slips back
    x, _ = calm_slide(2.0 * UN)
    k = len(x) - 500
    high = np.linspace(1 * UN, 3.6 * UN, 22)
    tail = np.concatenate([np.linspace(1 * UN, 3 * UN, 20) for _ in range(40)])
    x = np.concatenate([x[:k], high, tail])
    noise = MOVING.filtered_noise(
        adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ)).touch(MOVING)[1]
    )
    offset = max(ENVELOPE.offset, ENVELOPE.offset_k_sigma * noise)
    assert ENVELOPE.margin * 3 * UN + offset < 3.6 * UN
    assert ENVELOPE.stick_margin * (ENVELOPE.margin * 3 * UN + offset) > 3.6 * UN
    assert len(high) < min(ENVELOPE.stick_intervals * 20, ENVELOPE.stick_travel / SPEED / DT)
    det = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ))
    assert det.detect(times(len(x)), x) == []
    # without the stick rule the patch is taken for an obstacle
    eager = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ, stick_intervals=0.0))
    events = eager.detect(times(len(x)), x)
    assert len(events) == 1 and k < events[0].sample < k + len(high)


def test_envelope_shape_rule_needs_stick_slip_the_sensor_shows() -> None:
    # slow stick-slip (1.5 to 2 uN in 10 ms) that stops above its peaks
    x = slide(n_saw=2000)
    k_stop = len(x)
    x = np.concatenate([x, np.full(500, 2.2 * UN)])
    det = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ, calm=0.5))
    a, tau, _, _, _ = det.touch(MOVING)
    noise = MOVING.filtered_noise(tau)
    offset = max(ENVELOPE.offset, ENVELOPE.offset_k_sigma * noise)
    assert 2 * UN + offset < 2.2 * UN < ENVELOPE.margin * 1.99 * UN + offset
    change = np.abs(np.diff(lowpass(x, a)[1000:k_stop])).mean()
    usual = math.sqrt(2 / math.pi) * a * MOVING.noise_N * math.sqrt(2 / (2 - a))
    assert change < 0.5 * ENVELOPE.visible * usual  # lost in the noise: no opinion
    assert det.detect(times(len(x)), x) == []
    # asked to trust a variability below the noise's, the same stop fires
    trusting = adapted(
        EnvelopeDetector("envelope", "obstacle", RATE_HZ, calm=0.5, visible=0.1 * change / usual)
    )
    events = trusting.detect(times(len(x)), x)
    assert len(events) == 1 and k_stop < events[0].sample < k_stop + 200


@pytest.mark.parametrize("calm", [0.0, 0.5, 0.9])
def test_envelope_shape_rule_never_fires_below_the_envelope(calm: float) -> None:
    x, _ = calm_slide(2.5 * UN)  # above the mean (2 uN), below the 3 uN slip peaks
    det = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ, calm=calm))
    assert det.detect(times(len(x)), x) == []


def test_envelope_fires_once_per_contact_and_again_after_a_new_contact_or_move() -> None:
    push = np.concatenate([slide(), ramp(1.5 * UN, BLOCKED, 30), np.full(300, 6.3 * UN)])
    second = np.concatenate([slide(lead=0)[30:1030], ramp(1.5 * UN, BLOCKED, 60)])
    one = np.concatenate([push, second])  # a second rise in the same contact
    det = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ))
    events = det.detect(times(len(one)), one)
    assert [e.sample for e in events] == [envelope_expected(push, det, MOVING)[0][0]]
    # a release and a new touch arm it again
    two = np.concatenate([push, np.zeros(500), push])
    expected = envelope_expected(two, det, MOVING)
    assert len(expected) == 2 and expected[1][0] > len(push) + 500
    det.reset()
    assert [e.sample for e in det.detect(times(len(two)), two)] == [k for k, _ in expected]
    # so does a new move, in the same contact, after its next slip
    det.reset()
    t = times(len(one))
    head = stream(det, t[: len(push)], one[: len(push)], [len(push)])
    det.new_move()
    tail = stream(det, t[len(push) :], one[len(push) :], [len(one) - len(push)])
    assert [e.sample for e in head] == [e.sample for e in events]
    assert len(tail) == 1 and tail[0].sample > 1000


# ------------------------------------------------------------------ CusumDetector


def cusum_expectation(x: np.ndarray, drift: float = 0.5, limit: float = 10.0) -> int:
    a_f, a_s, a_pre = alpha(0.5e-3), alpha(50e-3), alpha(7.5e-3)
    fast = slow = float(x[0])
    count = 0
    total = 0.0
    for i, v in enumerate(x.tolist()):
        fast += a_f * (v - fast)
        slow += (a_s if count >= 300 else a_pre) * (v - slow)
        count = count + 1 if fast > 0.3 * UN else 0
        if count < 300:
            total = 0.0
            continue
        total = max(0.0, total + (fast - slow) / max(slow, 0.3 * UN) - drift)
        if total > limit:
            return i
    raise AssertionError("the expectation itself has no event")


def test_cusum_fires_on_a_sustained_relative_excursion() -> None:
    n, k_step = 4000, 2000
    x = np.full(n, 2 * UN)
    x[k_step:] = 4 * UN  # +100 % relative, sustained
    events = CusumDetector("cusum", "obstacle", RATE_HZ, arm_after=30e-3).detect(times(n), x)
    assert len(events) == 1
    assert events[0].sample == cusum_expectation(x)
    assert k_step < events[0].sample < k_step + 100
    assert events[0].value > 10.0


def test_cusum_ignores_isolated_single_sample_spikes_below_the_limit() -> None:
    rng = np.random.default_rng(3)
    n = 20_000
    x = 2 * UN + rng.normal(0, 0.02 * UN, n)
    spikes = np.arange(1000, n, 200)
    x[spikes] += 10 * UN  # relative height 5 < limit 10, one sample each
    assert CusumDetector("cusum", "obstacle", RATE_HZ, arm_after=30e-3).detect(times(n), x) == []
    # control: the same height held for 5 ms does fire
    x[5000:5050] += 10 * UN
    assert (
        len(CusumDetector("cusum", "obstacle", RATE_HZ, arm_after=30e-3).detect(times(n), x)) == 1
    )


# ------------------------------------------------------------------ LevelDetector


def noisy_ramp(
    n: int = 3000,
    k0: int = 300,
    slope: float = 0.01 * UN,
    top: float = 2 * UN,
    noise: float = 0.05 * UN,
    seed: int = 1,
) -> np.ndarray:
    """No contact for ``k0`` samples, then a ramp of ``slope`` per sample up to ``top``,
    with the context's noise."""
    x = np.zeros(n)
    x[k0:] = np.minimum(np.arange(1, n - k0 + 1) * slope, top)
    return x + np.random.default_rng(seed).normal(0.0, noise, n)


@pytest.mark.parametrize(
    ("slope", "noise"), [(0.01 * UN, 0.05 * UN), (3e-5 * UN, 0.0)], ids=["noisy", "slow-clean"]
)
def test_level_rising_fires_at_the_first_filtered_sample_above_the_touch_level(
    slope: float, noise: float
) -> None:
    # the slow clean ramp passes the level by less than 2e-4 of it per sample
    x = noisy_ramp(n=30_000 if noise == 0 else 3000, slope=slope, noise=noise)
    det = adapted(LevelDetector("level", "contact", RATE_HZ))
    a, _, on, _, _ = det.touch(MOVING)
    fast = lowpass(x, a)
    k = first_index(fast > on)
    assert 300 < k < 300 + 2 * on / slope  # on the ramp, not on the noise before it
    events = det.detect(times(len(x)), x)
    assert [e.sample for e in events] == [k]  # once: the contact lasts to the end
    assert events[0].value == pytest.approx(fast[k], rel=1e-12)
    assert events[0].type == "contact" and events[0].detector == "level"
    # after a tare three times as noisy the level is higher and the touch later
    noisier = MOVING.with_noise(0.15 * UN)
    a3, _, on3, _, _ = det.touch(noisier)
    assert on3 > on
    k3 = first_index(lowpass(x, a3) > on3)
    assert k3 > k
    assert [e.sample for e in adapted(det, noisier).detect(times(len(x)), x)] == [k3]


def contact_then(
    n_in: int, after: np.ndarray, level: float = 2 * UN, lead: int = 200
) -> np.ndarray:
    """No contact for ``lead`` samples, a contact at ``level`` for ``n_in``, then ``after``."""
    return np.concatenate([np.zeros(lead), np.full(n_in, level), after])


def first_below_release(fast: np.ndarray, start: int, k_touch: int, off: float, zk: float) -> int:
    """The first sample from ``start`` below the release level, which rises in contact by
    ``zk`` x sqrt(samples since the touch)."""
    k = np.arange(start, len(fast))
    return start + first_index(fast[start:] < off + zk * np.sqrt(k - k_touch))


def test_level_falling_fires_hold_n_samples_after_the_force_fell_below_release() -> None:
    x = contact_then(3000, np.zeros(1000))
    det = adapted(LevelDetector("level", "loss_of_object", RATE_HZ, direction="falling"))
    a, _, on, off, hold_n = det.touch(MOVING)
    assert off == pytest.approx(LEVEL.release * on)
    assert hold_n == round(LEVEL.hold_travel / SPEED * RATE_HZ)
    fast = lowpass(x, a)
    k_touch = first_index(fast > on)
    k_below = first_below_release(fast, 3200, k_touch, off, zero_growth(FACTS))
    assert (fast[k_below:] < off).all()
    events = det.detect(times(len(x)), x)
    assert [e.sample for e in events] == [k_below + hold_n]
    assert events[0].value == pytest.approx(fast[k_below + int(hold_n)], rel=1e-12)
    assert events[0].type == "loss_of_object"


def test_level_falling_hold_doubles_at_half_the_speed() -> None:
    x = contact_then(3000, np.zeros(1000))
    delays = []
    for speed in (SPEED, SPEED / 2):
        ctx = moving_at(speed)
        det = adapted(LevelDetector("level", "loss_of_object", RATE_HZ, direction="falling"), ctx)
        a, _, on, off, hold_n = det.touch(ctx)
        fast = lowpass(x, a)
        k_touch = first_index(fast > on)
        k_below = first_below_release(fast, 3200, k_touch, off, zero_growth(FACTS))
        events = det.detect(times(len(x)), x)
        assert len(events) == 1
        delays.append(events[0].sample - k_below)
        assert delays[-1] == hold_n
    assert delays[1] == 2 * delays[0]


def test_level_falling_a_dip_shorter_than_the_hold_is_part_of_the_contact() -> None:
    det = adapted(LevelDetector("level", "loss_of_object", RATE_HZ, direction="falling"))
    a, _, on, off, hold_n = det.touch(MOVING)
    n_hold = int(hold_n)
    short = contact_then(1000, np.concatenate([np.zeros(n_hold - 5), np.full(2000, 2 * UN)]))
    fast = lowpass(short, a)
    below = fast < off
    assert below[1200:].sum() <= hold_n  # the filtered dip is below the release level ...
    assert below[1200:].sum() > hold_n - 10  # ... for almost the whole hold
    assert det.detect(times(len(short)), short) == []
    # the same dip ten samples longer is a loss, hold_n samples into it
    longer = contact_then(1000, np.concatenate([np.zeros(n_hold + 5), np.full(2000, 2 * UN)]))
    fast = lowpass(longer, a)
    k_touch = first_index(fast > on)
    k_below = first_below_release(fast, 1200, k_touch, off, zero_growth(FACTS))
    det.reset()
    assert [e.sample for e in det.detect(times(len(longer)), longer)] == [k_below + hold_n]


def test_level_falling_a_touch_during_the_hold_restarts_it() -> None:
    det = adapted(LevelDetector("level", "loss_of_object", RATE_HZ, direction="falling"))
    a, _, on, off, hold_n = det.touch(MOVING)
    after = np.zeros(2000)
    spike = int(hold_n) // 2
    after[spike] = 2 * UN  # one sample back above the touch level
    x = contact_then(1000, after)
    fast = lowpass(x, a)
    assert fast[1200 + spike] > on
    k_touch = first_index(fast > on)
    k_below = first_below_release(fast, 1200 + spike, k_touch, off, zero_growth(FACTS))
    events = det.detect(times(len(x)), x)
    assert [e.sample for e in events] == [k_below + hold_n]
    assert events[0].sample > 1200 + hold_n + spike


def test_level_falling_noise_about_the_release_level_slows_the_release_down() -> None:
    det = adapted(LevelDetector("level", "loss_of_object", RATE_HZ, direction="falling"))
    a, _, _, off, hold_n = det.touch(MOVING)
    noise_f = MOVING.filtered_noise(det.touch(MOVING)[1])
    rng = np.random.default_rng(3)
    # the force falls to 0.3 filtered-noise RMS below the release level, then to zero
    after = off - 0.3 * noise_f + rng.normal(0.0, MOVING.noise_N, 1000)
    x = contact_then(1000, np.concatenate([after, np.zeros(500)]))
    fast = lowpass(x, a)
    expected = [k for k, c in contact_changes(x, det, MOVING) if c == -1]
    events = det.detect(times(len(x)), x)
    assert [e.sample for e in events] == expected
    assert len(expected) == 1
    k_below = 1200 + first_index(fast[1200:] < off)
    between = (fast[k_below : expected[0]] >= off).sum()
    assert between > 0  # the noise took the force back above the release level ...
    assert expected[0] > k_below + hold_n  # ... which slowed the release down
    assert expected[0] <= k_below + hold_n + 2 * between  # each such sample undoes one count


def test_level_falling_release_level_rises_with_the_stated_drift_in_contact() -> None:
    drifting = SensorFacts(RATE_HZ, 0.05 * UN, 2000.0, 8.0, 0.1 * UN)
    ctx = moving_at(SPEED, drifting)
    det = adapted(LevelDetector("level", "loss_of_object", RATE_HZ, direction="falling"), ctx)
    a, _, on, off, hold_n = det.touch(ctx)
    zk = zero_growth(drifting)
    assert zk > 0
    # a contact held just above the release level (below the touch level)
    x = contact_then(10, np.full(20_000, off + 0.05 * UN), level=1 * UN)
    fast = lowpass(x, a)
    k_touch = first_index(fast > on)
    assert (fast[k_touch + 20 :] < on).all()
    assert (fast[k_touch:] > off).all()
    k_below = first_below_release(fast, k_touch + 20, k_touch, off, zk)
    # the level has grown by 0.05 uN: (0.05 uN / zk)^2 samples into the contact
    assert k_below - k_touch == pytest.approx((0.05 * UN / zk) ** 2, abs=2)
    events = det.detect(times(len(x)), x)
    assert [e.sample for e in events] == [k_below + hold_n]
    # without drift the same contact lasts
    steady = moving_at(SPEED, SensorFacts(RATE_HZ, 0.05 * UN, 2000.0, 8.0, 0.0))
    assert adapted(det, steady).detect(times(len(x)), x) == []


def test_level_rising_fires_once_per_contact_and_again_after_a_release() -> None:
    det = adapted(LevelDetector("level", "contact", RATE_HZ))
    rng = np.random.default_rng(8)
    _, _, on, _, hold_n = det.touch(MOVING)
    # a contact hovering about the touch level: in and out of it, never released
    hover = on + rng.normal(0.0, 1.0 * on, 3000)
    long_gap = np.zeros(3 * int(hold_n))
    short_gap = np.zeros(int(hold_n) // 2)
    x = np.concatenate([np.zeros(200), hover, short_gap, hover, long_gap, hover])
    x = x + rng.normal(0.0, MOVING.noise_N, x.size)
    a, _, _, _, _ = det.touch(MOVING)
    assert (lowpass(x, a)[200:3200] < on).sum() > 100  # it does fall below the level
    changes = contact_changes(x, det, MOVING)
    touches = [k for k, c in changes if c == 1]
    assert len(touches) == 2  # the short gap is no release, the long gap is
    assert touches[1] > 200 + 2 * 3000 + len(short_gap)
    events = det.detect(times(len(x)), x)
    assert [e.sample for e in events] == touches


# -------------------------------------------------------------- BreakAwayDetector


def contacts(n_contacts: int, gap: float, gap_n: int = 200) -> np.ndarray:
    """Contacts: a rise to a 5 UN peak, sliding at 3 UN with a 30 % stick-slip sawtooth,
    then the force falls to ``gap`` for ``gap_n`` samples."""
    rng = np.random.default_rng(9)
    k = np.arange(1500)
    one = 2.5 * UN + 1.0 * UN * (k % 60) / 59
    one[:100] = np.linspace(gap, 5 * UN, 100)
    one[100:130] = np.linspace(5 * UN, 3 * UN, 30)
    x = np.concatenate([np.concatenate([np.full(gap_n, gap), one]) for _ in range(n_contacts)])
    return x + rng.normal(0, 0.02 * UN, x.size)


def break_away_expected(
    x: np.ndarray, det: BreakAwayDetector, ctx: Context
) -> list[tuple[int, float]]:
    """(sample, peak) of the first fall of the filtered force from its running peak by
    more than max(drop x peak, drop_k_sigma x filtered noise) in each contact."""
    a, c = contact_of(det, ctx)
    tau = det.touch(ctx)[1]
    drop = det.settings["drop"]
    drop_min = det.settings["drop_k_sigma"] * ctx.noise_N * noise_gain(tau)
    out: list[tuple[int, float]] = []
    peak, done = 0.0, True
    for k, f in enumerate(lowpass(x, a).tolist()):
        if c.step(f) == 1:
            peak, done = f, False
        if not c.inside or done:
            continue
        if f > peak:
            peak = f
        elif peak - f > max(drop * peak, drop_min):
            out.append((k, peak))
            done = True
    return out


def test_break_away_fires_once_per_contact_at_the_first_drop_from_the_peak() -> None:
    x = contacts(3, gap=0.0)
    det = adapted(BreakAwayDetector("break", "break_away", RATE_HZ))
    expected = break_away_expected(x, det, MOVING)
    assert len(expected) == 3
    for c, (k, peak) in enumerate(expected):
        start = c * 1700 + 200
        assert start + 100 <= k < start + 130  # on the fall from the 5 uN peak
        assert peak == pytest.approx(5 * UN, rel=0.03)
    # the releases between the contacts are what lets it fire again
    assert [c for _, c in contact_changes(x, det, MOVING)] == [1, -1, 1, -1, 1]
    events = det.detect(times(len(x)), x)
    assert [e.sample for e in events] == [k for k, _ in expected]
    for ev, (_, peak) in zip(events, expected, strict=True):
        assert ev.value == pytest.approx(peak, rel=1e-12)
        assert ev.type == "break_away"


@pytest.mark.parametrize(
    ("gap", "gap_n"),
    [(0.6 * UN, 200), (0.0, 40)],
    ids=["force-above-the-touch-level", "gap-shorter-than-the-hold"],
)
def test_break_away_does_not_fire_again_without_a_new_contact(gap: float, gap_n: int) -> None:
    det = adapted(BreakAwayDetector("break", "break_away", RATE_HZ))
    assert gap_n < det.touch(MOVING)[4] or gap > det.touch(MOVING)[2]
    x = contacts(3, gap=gap, gap_n=gap_n)
    assert [c for _, c in contact_changes(x, det, MOVING)] == [1]
    events = det.detect(times(len(x)), x)
    assert [(e.sample, e.value) for e in events] == break_away_expected(x, det, MOVING)
    assert len(events) == 1


def step_down(peak: float, fall: float, n: int = 2000) -> np.ndarray:
    """No contact, a rise to ``peak``, held, then a fall by ``fall`` that is held too."""
    x = np.zeros(n)
    x[200:300] = np.linspace(0.0, peak, 100)
    x[300:1000] = peak
    x[1000:] = peak - fall
    return x


@pytest.mark.parametrize(
    ("peak", "fall", "ctx", "fires"),
    [
        (5 * UN, 0.18 * 5 * UN, MOVING, False),  # less than drop = 20 % of the peak
        (5 * UN, 0.22 * 5 * UN, MOVING, True),
        (0.5 * UN, 0.12 * UN, MOVING, False),  # 24 %, but within 4 x the filtered noise
        (0.5 * UN, 0.16 * UN, MOVING, True),
        (1 * UN, 0.3 * UN, MOVING, True),
        (1 * UN, 0.3 * UN, MOVING.with_noise(0.15 * UN), False),  # noisier: 30 % is noise
    ],
)
def test_break_away_drop_is_the_larger_of_drop_times_peak_and_the_noise(
    peak: float, fall: float, ctx: Context, fires: bool
) -> None:
    det = adapted(BreakAwayDetector("break", "break_away", RATE_HZ), ctx)
    a, tau, on, off, _ = det.touch(ctx)
    threshold = max(BREAK.drop * peak, BREAK.drop_k_sigma * ctx.noise_N * noise_gain(tau))
    assert abs(fall - threshold) > 0.1 * threshold  # not a marginal case
    x = step_down(peak, fall)
    fast = lowpass(x, a)
    assert (fast[200:] > on).any() and (fast[first_index(fast > on) :] > off).all()
    events = det.detect(times(len(x)), x)
    if not fires:
        assert fall < threshold
        assert events == []
        return
    running = np.maximum.accumulate(fast)
    k = first_index((running - fast > threshold) & (np.arange(len(x)) >= 1000))
    assert [e.sample for e in events] == [k]
    assert events[0].value == pytest.approx(running[k], rel=1e-12)


# ------------------------------------------------------------------ FaultDetector


def noisy(n: int, seed: int = 0) -> np.ndarray:
    return 2 * UN + np.random.default_rng(seed).normal(0, 0.05 * UN, n)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_fault_non_finite_sample_is_an_event_at_that_sample(bad: float) -> None:
    x = noisy(5000)
    x[1234] = bad
    det = FaultDetector(stall=10e-3)
    events = det.detect(times(len(x)), x)
    assert [e.sample for e in events] == [1234]
    assert events[0].type == "fault"
    assert events[0].value == bad or (math.isnan(bad) and math.isnan(events[0].value))
    det.reset()
    assert det.process(times(len(x)), x) is not None
    assert det.last_kind == "non-finite sample"


def test_fault_stalled_value_fires_at_the_stall_n_th_repetition() -> None:
    x = noisy(5000)
    k0 = 2000
    x[k0 : k0 + 150] = x[k0]  # first occurrence at k0, then 149 repetitions
    det = FaultDetector(stall=10e-3)
    stall_n = round(10e-3 * RATE_HZ)
    events = det.detect(times(len(x)), x)
    assert [e.sample for e in events] == [k0 + stall_n]
    assert events[0].value == x[k0]
    det.reset()
    det.process(times(len(x)), x)
    assert det.last_kind == "stalled sensor"
    # one repetition fewer is no event
    y = noisy(5000)
    y[k0 : k0 + stall_n] = y[k0]
    assert FaultDetector(stall=10e-3).detect(times(len(y)), y) == []


def test_fault_timestamp_gap_longer_than_stall_is_an_event() -> None:
    x = noisy(5000)
    t = times(len(x))
    t[3000:] += 0.02  # a 20.1 ms gap before sample 3000; stall is 10 ms
    det = FaultDetector(stall=10e-3)
    events = det.detect(t, x)
    assert [e.sample for e in events] == [3000]
    assert events[0].t == t[3000]
    det.reset()
    det.process(t, x)
    assert det.last_kind == "silent sensor"
    # a gap shorter than stall is no event
    t2 = times(len(x))
    t2[3000:] += 0.005
    assert FaultDetector(stall=10e-3).detect(t2, x) == []


def test_fault_timestamp_gap_event_value_is_the_gap() -> None:
    x = noisy(5000)
    t = times(len(x))
    t[3000:] += 0.02
    events = FaultDetector(stall=10e-3).detect(t, x)
    assert len(events) == 1
    assert events[0].value == pytest.approx(t[3000] - t[2999], rel=1e-9)


def test_fault_regular_samples_after_a_stall_event_are_not_a_gap() -> None:
    # stall = 1.5 samples: stall_n = 2, and the regular 0.1 ms spacing is no gap
    x = noisy(100)
    x[50:53] = x[50]
    events = FaultDetector(stall=1.5 * DT).detect(times(len(x)), x)
    assert [e.sample for e in events] == [52]


def test_fault_normal_noisy_signal_has_no_event_over_ten_seconds() -> None:
    n = round(10 * RATE_HZ)
    assert FaultDetector(stall=10e-3).detect(times(n), noisy(n, seed=4)) == []


# ------------------------------------------------------------------------- config


def make(cls: type[Detector], **kwargs: Any) -> Detector:
    if cls is FaultDetector:
        kwargs.setdefault("stall", 10e-3)
        return FaultDetector("fault", "fault", kwargs.pop("sample_rate_Hz", RATE_HZ), **kwargs)
    rate = kwargs.pop("sample_rate_Hz", RATE_HZ)
    return cls("det", "obstacle", rate, **kwargs)


ADAPTIVE = (LevelDetector, EnvelopeDetector, BreakAwayDetector)

#: Settings every adaptive detector shares (its contact): (field, bad value).
CONTACT_BAD: list[tuple[str, Any]] = [
    ("k_sigma", -1.0),
    ("k_sigma", math.nan),
    ("k_zero", -0.5),
    ("floor", 0.0),
    ("floor", -1e-7),
    ("release", 0.0),
    ("release", 1.0),
    ("release", 1.5),
    ("release", -0.2),
    ("hold", -1e-3),
    ("hold_travel", -1e-6),
    ("tau_min", 0.0),
    ("tau_min", -1e-4),
]

BAD: list[tuple[type[Detector], str, Any]] = [
    (RatioDetector, "tau_fast", 0.0),
    (RatioDetector, "tau_fast", -2e-3),
    (RatioDetector, "tau_slow", 0.0),
    (RatioDetector, "tau_slow", 1e-3),  # not above tau_fast
    (RatioDetector, "ratio", 1.0),
    (RatioDetector, "ratio", 0.5),
    (RatioDetector, "floor", -1e-7),
    (RatioDetector, "floor", 0.0),
    (RatioDetector, "direction", "up"),
    *[(cls, field, value) for cls in ADAPTIVE for field, value in CONTACT_BAD],
    (EnvelopeDetector, "margin", 0.5),
    (EnvelopeDetector, "margin", 0.99),
    (EnvelopeDetector, "drop", 0.0),
    (EnvelopeDetector, "drop", 1.0),
    (EnvelopeDetector, "drop_k_sigma", -1.0),
    (EnvelopeDetector, "spread_k_sigma", -1.0),
    (EnvelopeDetector, "offset_k_sigma", -1.0),
    (EnvelopeDetector, "offset", 0.0),
    (EnvelopeDetector, "offset", -1e-7),
    (EnvelopeDetector, "envelope_travel", 0.0),
    (EnvelopeDetector, "mean_travel", 0.0),
    (EnvelopeDetector, "arm_travel", 0.0),
    (EnvelopeDetector, "arm_travel", -1e-6),
    (EnvelopeDetector, "fire_hold", -1e-3),
    (EnvelopeDetector, "calm", 1.2),
    (EnvelopeDetector, "calm", 1.0),
    (EnvelopeDetector, "calm", -0.1),
    (EnvelopeDetector, "calm_travel", 0.0),
    (EnvelopeDetector, "visible", 0.0),
    (EnvelopeDetector, "stop_cv", 0.0),
    (EnvelopeDetector, "stop_slips", 1),
    (EnvelopeDetector, "stop_drop", 1.0),
    (EnvelopeDetector, "stop_intervals", -1.0),
    (EnvelopeDetector, "stick_margin", 0.9),
    (EnvelopeDetector, "stick_travel", -1e-6),
    (EnvelopeDetector, "rate", 1.0),
    (EnvelopeDetector, "rate", -0.1),
    (CusumDetector, "tau_fast", 0.0),
    (CusumDetector, "tau_fast", -1e-3),
    (CusumDetector, "tau_slow", 0.0),
    (CusumDetector, "drift", -0.1),
    (CusumDetector, "limit", 0.0),
    (CusumDetector, "limit", -1.0),
    (CusumDetector, "floor", -1e-7),
    (CusumDetector, "direction", "both"),
    (LevelDetector, "direction", "sideways"),
    (BreakAwayDetector, "drop", 0.0),
    (BreakAwayDetector, "drop", 1.0),
    (BreakAwayDetector, "drop", -0.1),
    (BreakAwayDetector, "drop", 1.5),
    (BreakAwayDetector, "drop_k_sigma", -1.0),
    (FaultDetector, "stall", 0.0),
    (FaultDetector, "stall", -1e-3),
]


@pytest.mark.parametrize(
    ("cls", "field", "value"), BAD, ids=[f"{c.__name__}-{f}={v}" for c, f, v in BAD]
)
def test_bad_parameter_is_a_config_error_naming_the_field(
    cls: type[Detector], field: str, value: Any
) -> None:
    with pytest.raises(ConfigError) as info:
        make(cls, **{field: value})
    assert field in str(info.value)
    assert any(issue.field.endswith(field) for issue in info.value.issues)


@pytest.mark.parametrize("cls", ADAPTIVE, ids=[c.__name__ for c in ADAPTIVE])
def test_tau_max_below_tau_min_is_a_config_error_naming_tau_max(cls: type[Detector]) -> None:
    with pytest.raises(ConfigError) as info:
        make(cls, tau_min=2e-3, tau_max=1e-3)
    assert any(issue.field.endswith("tau_max") for issue in info.value.issues)
    make(cls, tau_min=2e-3, tau_max=2e-3)  # equal: a fixed filter


CLASSES = [
    RatioDetector,
    EnvelopeDetector,
    CusumDetector,
    LevelDetector,
    BreakAwayDetector,
    FaultDetector,
]


@pytest.mark.parametrize("rate", [0.0, -10_000.0])
@pytest.mark.parametrize("cls", CLASSES, ids=[c.__name__ for c in CLASSES])
def test_bad_sample_rate_is_a_config_error(cls: type[Detector], rate: float) -> None:
    with pytest.raises(ConfigError) as info:
        make(cls, sample_rate_Hz=rate)
    assert "sample_rate" in str(info.value)


@pytest.mark.parametrize("cls", CLASSES, ids=[c.__name__ for c in CLASSES])
def test_default_parameters_are_valid(cls: type[Detector]) -> None:
    make(cls)


def test_envelope_counts_one_slip_per_drop_however_deep() -> None:
    # a sawtooth from 1 to 2 uN: each fall is half the peak, far more than ``drop`` of it,
    # and still one slip; its peaks are all alike, so their spread is nil
    sticks = 30
    tooth = np.concatenate([np.linspace(1 * UN, 2 * UN, 96), np.linspace(2 * UN, 1 * UN, 5)[1:]])
    x = np.concatenate([np.zeros(200), np.linspace(0.0, 1 * UN, 20), np.tile(tooth, sticks)])
    det = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ, rate=0.0))
    assert det.detect(times(len(x)), x) == []
    slips, spread = det.state[ENVELOPE_STATE.slips], det.state[ENVELOPE_STATE.peak_var]
    assert slips in (sticks - 1, sticks)  # the last fall may still be under way
    assert spread == pytest.approx(0.0, abs=(0.01 * UN) ** 2)
    # and a ramp past the peaks fires where the documented rule says
    ramp = np.linspace(1 * UN, 6 * UN, 400)
    y = np.concatenate([x, ramp])
    det.reset()
    expected = envelope_expected(y, det, MOVING)
    assert [e.sample for e in det.detect(times(len(y)), y)] == [k for k, _ in expected]
    assert len(expected) == 1


NOISY_FACTS = replace(FACTS, noise_rms_N=0.5 * UN)
NOISY = Context(NOISY_FACTS, 0.5 * UN, rate_N_per_s=8.0 * SPEED, speed_m_per_s=SPEED)


def ten_times_the_noise(x: np.ndarray, seed: int) -> np.ndarray:
    """``x`` with the 0.5 uN RMS white noise of :data:`NOISY`."""
    return x + np.random.default_rng(seed).normal(0.0, 0.5 * UN, len(x))


@pytest.mark.parametrize("seed", range(5))
def test_a_plateau_above_every_slip_peak_is_an_obstacle_in_noise(seed: int) -> None:
    # stick-slip from 1 to 3 uN every 2 ms in ten times the noise, then the pair slides
    # on at 3.4 uN: within four noise sigma of the fast force over the peaks, so the
    # margin alone does not see it (the rhythm's stop rule is off: the plateau rule is
    # what this row's irregular stick-slip leaves)
    clean, k_stop = calm_slide(3.4 * UN)
    x = ten_times_the_noise(clean, seed)
    margin_only = adapted(
        EnvelopeDetector(
            "envelope", "obstacle", RATE_HZ, stop_intervals=0.0, plateau_intervals=0.0
        ),
        NOISY,
    )
    noise = NOISY.filtered_noise(margin_only.touch(NOISY)[1])
    assert ENVELOPE.margin * 3 * UN + ENVELOPE.offset_k_sigma * noise > 3.4 * UN
    assert margin_only.detect(times(len(x)), x) == []
    det = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ, stop_intervals=0.0), NOISY)
    events = det.detect(times(len(x)), x)
    assert len(events) == 1
    # within a few averaging times (plateau_intervals x the 20-sample slip interval)
    assert k_stop < events[0].sample < k_stop + 12 * ENVELOPE.plateau_intervals * 20


@pytest.mark.parametrize("seed", range(5))
def test_noisy_stick_slip_that_goes_on_is_no_plateau(seed: int) -> None:
    clean = slide(n_saw=6000, low=1 * UN, high=3 * UN, period=20, peak=3 * UN)
    x = ten_times_the_noise(clean, seed)
    det = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ), NOISY)
    assert det.detect(times(len(x)), x) == []


def test_a_plateau_needs_stick_slip_that_peaks_above_its_mean() -> None:
    # smooth sliding at 2 uN with a one-sample dip to 1 uN every 10 ms: the "peaks" the
    # dips confirm are the sliding level itself, so a rise of the level to 2.15 uN
    # (above them, below the margin) is no stopped stick-slip (the stop rule, which
    # reads the dips' rhythm, is off)
    n, period = 6000, 100
    k = np.arange(n)
    sliding = np.where(k % period == period - 1, 1 * UN, 2 * UN)
    lead = np.concatenate([np.zeros(200), np.linspace(0.0, 2 * UN, 31)[1:]])
    x = np.concatenate([lead, sliding, np.full(1000, 2.15 * UN)])
    det = adapted(EnvelopeDetector("envelope", "obstacle", RATE_HZ, stop_intervals=0.0))
    noise = MOVING.filtered_noise(det.touch(MOVING)[1])
    margin_level = ENVELOPE.margin * 2 * UN + max(ENVELOPE.offset, ENVELOPE.offset_k_sigma * noise)
    assert margin_level > 2.15 * UN
    assert det.detect(times(len(x)), x) == []
    # the same rise after stick-slip that peaks at 2 uN above a lower mean is one
    saw = slide(n_saw=6000, low=1 * UN, high=2 * UN, period=20, peak=2 * UN)
    y = np.concatenate([saw, np.full(1000, 2.15 * UN)])
    events = det.detect(times(len(y)), y)
    assert len(events) == 1 and len(saw) < events[0].sample < len(saw) + 200


def test_kernel_parameters_are_built_by_name_through_the_kernels_table() -> None:
    for det in (
        LevelDetector("l", "contact", RATE_HZ),
        EnvelopeDetector("e", "obstacle", RATE_HZ),
        BreakAwayDetector("b", "break_away", RATE_HZ),
        RatioDetector("r", "contact", RATE_HZ),
        CusumDetector("c", "obstacle", RATE_HZ),
        ThresholdDetector("t", "force_limit", 1e-5),
        FaultDetector(stall=0.01),
    ):
        assert len(det.params) == len(det.param_slots._fields)
        assert len(det.state) == len(det.state_slots._fields)


def test_the_shared_helpers_find_their_slots_in_every_kernels_state() -> None:
    for table in (LEVEL_STATE, ENVELOPE_STATE, BREAK_STATE):
        for name in TOUCH_STATE._fields:
            assert getattr(table, name) == getattr(TOUCH_STATE, name)
    for table in (RATIO_STATE, CUSUM_STATE):
        for name in ("fast", "slow", "above", "started"):
            assert getattr(table, name) == getattr(FAST_SLOW_STATE, name)


def test_the_detector_kinds_are_one_table_of_spec_class_and_kernel() -> None:
    from typing import get_args

    from micropush.signals.detectors import DETECTOR_KINDS
    from micropush.spec.detectors import DetectorSpec

    # every spec a profile may give has its kind in the table, and nothing else has
    assert set(get_args(get_args(DetectorSpec)[0])) == {k.spec for k in DETECTOR_KINDS.values()}
    for name, kind in DETECTOR_KINDS.items():
        assert kind.spec.model_fields["kind"].default == name
        assert kind.detector.code == kind.code
    codes = [kind.code for kind in DETECTOR_KINDS.values()]
    assert len(set(codes)) == len(codes)
