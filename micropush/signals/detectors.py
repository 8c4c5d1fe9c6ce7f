"""Event detectors on the force signal, streaming over blocks of samples.

Every detector is a small state machine run by a compiled loop over a block: it stops
at the first event and keeps its state as of that sample, so ``process`` on the rest
of the block (or the next block) carries on exactly as one pass over the whole array
would (:meth:`Detector.detect` is that whole-array form). Forces are in N, times in s.

Kinds:

* :class:`RatioDetector` — the pushing paper's adaptive threshold (001, §4.3): a slow
  low-pass tracks the mean force (``tau_slow``, 50 ms), a fast one removes noise
  (``tau_fast``, 2 ms); the event fires when their ratio crosses ``ratio`` (rising:
  contact, obstacle) or ``1/ratio`` (falling: loss of the object). ``floor`` keeps the
  ratio finite where the mean is near zero.
* :class:`EnvelopeDetector` — micropush's obstacle detector: the filtered force against
  an envelope of the push's own slip-confirmed *peaks* (decaying per travel) rather than
  the mean. Stick-slip peaks sit well below the break-away and obstacle levels, so a
  margin over the envelope fires much earlier than a margin over the mean, at any
  friction level.
* :class:`CusumDetector` — a one-sided CUSUM of the relative residual
  ``(fast - slow) / max(slow, floor)`` (Page's test): sustained excursions accumulate,
  single stick-slip peaks do not.
* :class:`LevelDetector` — the beginning of a contact (rising) or its end (falling: loss
  of the object), once per contact.
* :class:`BreakAwayDetector` — once per contact, the first drop of the filtered force
  from its running peak: a stuck part has started to slide.
* :class:`FaultDetector` — non-finite samples, a stalled sensor (the same reading for
  ``stall`` s) or a silent one (a gap of more than ``stall`` s between samples).

The level, envelope and break-away detectors are adaptive: they share one contact
hysteresis (:func:`_touch`) and take their levels and times from a
:class:`~micropush.signals.context.Context` (each tare's measured noise, the rig's stated
sensor, each move's speed and force rate) through :meth:`Detector.adapt`. The ratio and
CUSUM detectors, the pushing paper's and Page's, keep fixed settings: they stay disarmed
for ``arm_after`` s after the force first exceeds ``floor`` (their mean settles faster
meanwhile), since the break-away peak that follows every contact is not an obstacle.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt
from numba import njit
from numpy.typing import ArrayLike

from micropush.errors import ConfigError, Issue
from micropush.events import Event
from micropush.facts import SAMPLE_RATE_HZ
from micropush.signals.context import Context, ema_alpha
from micropush.slots import extends, pack, slots
from micropush.spec.base import SpecModel
from micropush.spec.detectors import (
    BreakAwayDetectorSpec,
    CusumDetectorSpec,
    EnvelopeDetectorSpec,
    LevelDetectorSpec,
    RatioDetectorSpec,
    ThresholdDetectorSpec,
)

#: Kernel codes, one per detector kind (run by :mod:`micropush.signals.bank`).
LEVEL, RATIO, ENVELOPE, CUSUM, BREAK_AWAY, THRESHOLD, FAULT = range(1, 8)


#: The state the contact hysteresis (:func:`_touch`) and its filter (:func:`_filter`)
#: share, at the front of the level, envelope and break-away kernels' states.
TOUCH_STATE = slots("TouchState", "fast in_contact release started")
#: The state of the fast/slow low-passes (:func:`_fast_slow`) of the ratio and CUSUM
#: kernels (``own_*``: a slot of the kernel's own).
FAST_SLOW_STATE = slots("FastSlowState", "fast slow own_2 above own_4 started")


def _check(name: str, field: str, ok: bool, message: str) -> None:
    if not ok:
        raise ConfigError(Issue("<detector>", 0, 0, f"{name}.{field}", message))


def _change_noise(a: float, noise: float) -> float:
    """The mean |change per sample| (N) of white noise of RMS ``noise`` (N, before the
    filter) after a first-order low-pass of coefficient ``a``."""
    return math.sqrt(2.0 / math.pi) * a * noise * math.sqrt(2.0 / (2.0 - a))


@njit(cache=True, inline="always")
def _fast_slow(st, v, a_fast, a_slow, a_pre, arm_n, floor):
    """One sample of the fast and slow low-passes and of the count of samples above
    ``floor`` (:data:`FAST_SLOW_STATE`). While disarmed the mean settles faster
    (``a_pre``), so it is the new level when the detector arms."""
    S = FAST_SLOW_STATE
    if st[S.started] == 0.0:
        st[S.fast] = v
        st[S.slow] = v
        st[S.started] = 1.0
    st[S.fast] += a_fast * (v - st[S.fast])
    st[S.slow] += (a_slow if st[S.above] >= arm_n else a_pre) * (v - st[S.slow])
    if st[S.fast] > floor:
        st[S.above] += 1.0
    else:
        st[S.above] = 0.0


#: The ratio kernel's state and parameters.
RATIO_STATE = extends(
    slots("RatioState", "fast slow armed above refractory started"), FAST_SLOW_STATE
)
RATIO_PARAMS = slots("RatioParams", "a_fast a_slow a_pre ratio floor rising arm_n refr_n rearm")


@njit(cache=True)
def _ratio_run(x, st, p):
    S, P = RATIO_STATE, RATIO_PARAMS
    a_fast, a_slow, a_pre = p[P.a_fast], p[P.a_slow], p[P.a_pre]
    ratio, floor, rising = p[P.ratio], p[P.floor], p[P.rising] != 0.0
    arm_n, refr_n, rearm = p[P.arm_n], p[P.refr_n], p[P.rearm]
    for i in range(x.shape[0]):
        _fast_slow(st, x[i], a_fast, a_slow, a_pre, arm_n, floor)
        ref = max(st[S.slow], floor)
        if st[S.refractory] > 0.0:
            st[S.refractory] -= 1.0
            continue
        if st[S.above] < arm_n:
            continue
        if rising:
            r = st[S.fast] / ref
            if st[S.armed] == 1.0:
                if r > ratio:
                    st[S.armed] = 0.0
                    st[S.refractory] = refr_n
                    return i, r
            elif r < ratio * rearm:
                st[S.armed] = 1.0
        else:
            r = st[S.fast] / ref
            if st[S.armed] == 1.0:
                if r < 1.0 / ratio:
                    st[S.armed] = 0.0
                    st[S.refractory] = refr_n
                    return i, r
            elif r > rearm / ratio:
                st[S.armed] = 1.0
    return -1, 0.0


@njit(cache=True, inline="always")
def _touch(st, f, on, off, hold_n, zk, ic):
    """One sample of the contact state (:data:`TOUCH_STATE`: in contact, 0/1, and the
    release count; slot ``ic`` the samples since the touch). Returns 1 at a touch, -1 at
    a release, 0
    otherwise. The count rises while the force is below ``off``, falls back while it is
    between ``off`` and ``on`` and restarts when it passes ``on``: noise about ``off``
    slows a release down without undoing it. While in contact nothing can track the
    zero's drift, so both levels rise by ``zk`` x sqrt(samples since the touch)."""
    S = TOUCH_STATE
    if st[S.in_contact] == 0.0:
        if f > on:
            st[S.in_contact] = 1.0
            st[S.release] = 0.0
            st[ic] = 0.0
            return 1
        return 0
    st[ic] += 1.0
    grow = zk * math.sqrt(st[ic])
    if f > on + grow:
        st[S.release] = 0.0
    elif f < off + grow:
        st[S.release] += 1.0
        if st[S.release] > hold_n:
            st[S.in_contact] = 0.0
            st[S.release] = 0.0
            return -1
    elif st[S.release] > 0.0:
        st[S.release] -= 1.0
    return 0


@njit(cache=True, inline="always")
def _filter(st, v, a):
    """One sample of the fast low-pass (:data:`TOUCH_STATE`: fast, and started)."""
    S = TOUCH_STATE
    if st[S.started] == 0.0:
        st[S.fast] = v
        st[S.started] = 1.0
    st[S.fast] += a * (v - st[S.fast])
    return st[S.fast]


#: The envelope kernel's state: the contact (:data:`TOUCH_STATE`); the running peak
#: (while falling from a confirmed slip, the trough); the envelope of confirmed peaks;
#: armed; samples above the reference; samples since the last slip; the mean interval
#: between slips; slips seen; the mean force; samples since the touch (arming); the
#: lagging force; samples in contact; the mean slip peak and the mean squared deviation
#: of the peaks; samples of a calm plateau; the last fast force; the short and long mean
#: change per sample; falling from a confirmed slip; the mean squared deviation of the
#: slip intervals; samples above the stop level since the last slip; the mean slip
#: drop; the last slip peak; the force averaged over a few slip intervals; the
#: plateau's bar.
ENVELOPE_STATE = extends(
    slots(
        "EnvelopeState",
        "fast in_contact release started peak envelope armed above since_slip interval "
        "slips mean since_touch lag contact_n peak_mean peak_var calm_n last change_short "
        "change_long falling interval_var stop_n drop_mean last_peak slow bar",
    ),
    TOUCH_STATE,
)
#: The envelope kernel's parameters (built by :meth:`EnvelopeDetector._params`).
ENVELOPE_PARAMS = slots(
    "EnvelopeParams",
    "a on off hold_n drop drop_min decay a_mean margin offset "
    "fire_n arm_n calm a_lag rise visible zk k_spread sustain_n a_vs "
    "a_vl settle_n k_peak stop_intervals stop_cv stop_min_n stop_level stop_slips "
    "stick_intervals stick_margin stop_drop stick_n peak_noise plateau_intervals "
    "plateau_margin plateau_k plateau_slips noise_var plateau_min_n",
)
#: The slots a touch starts afresh at 0 (the peak, mean, lag, last force, slow average
#: and bar start at the force instead).
_ENVELOPE_CLEARED_AT_TOUCH = tuple(
    getattr(ENVELOPE_STATE, name)
    for name in (
        "envelope",
        "armed",
        "above",
        "since_slip",
        "interval",
        "slips",
        "since_touch",
        "peak_mean",
        "peak_var",
        "calm_n",
        "change_short",
        "change_long",
        "falling",
        "interval_var",
        "stop_n",
        "drop_mean",
        "last_peak",
    )
)


@njit(cache=True)
def _envelope_run(x, st, p):
    S, P = ENVELOPE_STATE, ENVELOPE_PARAMS
    a = p[P.a]
    on = p[P.on]
    off = p[P.off]
    hold_n = p[P.hold_n]
    drop = p[P.drop]
    drop_min = p[P.drop_min]
    decay = p[P.decay]
    a_mean = p[P.a_mean]
    margin = p[P.margin]
    offset = p[P.offset]
    fire_n = p[P.fire_n]
    arm_n = p[P.arm_n]
    calm = p[P.calm]
    a_lag = p[P.a_lag]
    rise = p[P.rise]
    visible = p[P.visible]
    zk = p[P.zk]
    k_spread = p[P.k_spread]
    sustain_n = p[P.sustain_n]
    a_vs = p[P.a_vs]
    a_vl = p[P.a_vl]
    settle_n = p[P.settle_n]
    k_peak = p[P.k_peak]
    stop_intervals = p[P.stop_intervals]
    stop_cv = p[P.stop_cv]
    stop_min_n = p[P.stop_min_n]
    stop_level = p[P.stop_level]
    stop_slips = p[P.stop_slips]
    stick_intervals = p[P.stick_intervals]
    stick_margin = p[P.stick_margin]
    stop_drop = p[P.stop_drop]
    stick_n = p[P.stick_n]
    peak_noise = p[P.peak_noise]
    plateau_intervals = p[P.plateau_intervals]
    plateau_margin = p[P.plateau_margin]
    plateau_k = p[P.plateau_k]
    plateau_slips = p[P.plateau_slips]
    noise_var = p[P.noise_var]
    plateau_min_n = p[P.plateau_min_n]
    for i in range(x.shape[0]):
        f = _filter(st, x[i], a)
        change = _touch(st, f, on, off, hold_n, zk, S.contact_n)
        if change == 1:
            st[S.peak] = f
            st[S.mean] = f
            st[S.lag] = f
            for j in _ENVELOPE_CLEARED_AT_TOUCH:
                st[j] = 0.0
            st[S.last] = f
            st[S.slow] = f
            st[S.bar] = math.inf
        if st[S.in_contact] == 0.0:
            continue
        st[S.envelope] *= decay
        st[S.since_slip] += 1.0
        st[S.since_touch] += 1.0
        st[S.mean] += a_mean * (f - st[S.mean])
        st[S.lag] += a_lag * (f - st[S.lag])
        change = abs(f - st[S.last])
        st[S.last] = f
        st[S.change_short] += a_vs * (change - st[S.change_short])
        if st[S.change_short] >= calm * st[S.change_long]:
            st[S.change_long] += a_vl * (change - st[S.change_long])
        if st[S.falling] != 0.0:
            # one slip is one drop: follow it down until the force rises out of the noise
            if f < st[S.peak]:
                st[S.peak] = f
            elif f - st[S.peak] > drop_min:
                st[S.falling] = 0.0
                st[S.drop_mean] += max(0.05, 1.0 / max(st[S.slips], 1.0)) * (
                    st[S.last_peak] - st[S.peak] - st[S.drop_mean]
                )
                st[S.peak] = f
        elif f > st[S.peak]:
            st[S.peak] = f
        elif st[S.peak] - f > max(drop * st[S.peak], drop_min):
            st[S.falling] = 1.0
            st[S.last_peak] = st[S.peak]
            if st[S.peak] > st[S.envelope]:
                st[S.envelope] = st[S.peak]
            st[S.armed] = 1.0
            st[S.slips] += 1.0
            if st[S.slips] > 1.0:
                w = max(0.05, 1.0 / (st[S.slips] - 1.0))
                gap = st[S.since_slip] - st[S.interval]
                st[S.interval] += w * gap
                st[S.interval_var] = (
                    0.0
                    if st[S.slips] == 2.0
                    else st[S.interval_var] + w * (gap * gap - st[S.interval_var])
                )
                if st[S.slips] == 2.0:
                    st[S.peak_mean] = st[S.peak]
                else:
                    dev = st[S.peak] - st[S.peak_mean]
                    st[S.peak_mean] += w * dev
                    st[S.peak_var] += w * (dev * dev - st[S.peak_var])
            st[S.since_slip] = 0.0
            st[S.stop_n] = 0.0
            st[S.peak] = f
        a_slow = 0.0
        if plateau_intervals > 0.0 and st[S.interval] > 0.0:
            a_slow = 1.0 / (1.0 + plateau_intervals * st[S.interval])
            st[S.slow] += a_slow * (f - st[S.slow])
            # the bar (and whether the sensor shows stick-slip at all) as the stick-slip
            # left them, while the average is at or below the usual peak: a plateau's
            # own slips (the noise confirms some) and mean do not move it
            if st[S.slow] <= st[S.peak_mean]:
                shows = (
                    st[S.slips] >= plateau_slips
                    and st[S.interval] >= max(plateau_min_n, 1.0)
                    and st[S.drop_mean] >= stop_drop * st[S.peak_mean]
                    and st[S.peak_mean] - st[S.mean] >= 0.25 * st[S.drop_mean]
                )
                st[S.bar] = (
                    max(st[S.envelope], st[S.peak_mean] + 2.0 * math.sqrt(st[S.peak_var]))
                    if shows
                    else math.inf
                )
        else:
            st[S.slow] = f
            st[S.bar] = math.inf
        # since_touch counts the touch sample itself: since_touch - 1 samples of travel
        if st[S.armed] == 0.0 and st[S.since_touch] - 1.0 >= arm_n:
            st[S.armed] = 1.0
        if st[S.armed] == 0.0 or st[S.since_touch] - 1.0 < settle_n:
            st[S.above] = 0.0
            st[S.calm_n] = 0.0
            continue
        # stopped stick-slip: the force's sample-to-sample variability has collapsed to
        # below ``calm`` of its usual while the force stands above every recent slip peak
        # and the mean; only where the usual variability was well above the noise's
        # (``visible``), i.e. where the sensor shows the stick-slip at all
        if (
            calm > 0.0
            and st[S.change_short] < calm * st[S.change_long]
            and st[S.change_long] > visible
        ):
            if f > max(st[S.envelope], st[S.mean]) + offset:
                st[S.calm_n] += 1.0
                if st[S.calm_n] > sustain_n:
                    st[S.armed] = 0.0
                    st[S.above] = 0.0
                    st[S.calm_n] = 0.0
                    st[S.since_touch] = -1e300
                    return i, f / max(st[S.envelope], st[S.mean], 1e-300)
            else:
                st[S.calm_n] = 0.0
        else:
            st[S.calm_n] = 0.0
        # regular stick-slip the sensor shows: enough slips, even intervals that the
        # bandwidth resolves, drops well out of the peaks' level
        regular = (
            st[S.slips] >= stop_slips
            and st[S.interval] >= stop_min_n
            and st[S.interval_var] < (stop_cv * st[S.interval]) ** 2
            and st[S.drop_mean] >= stop_drop * st[S.peak_mean]
        )
        # stopped stick-slip: no slip for stop_intervals mean intervals with the force
        # near the slip peaks (the pushed part met a movable one and both slide on)
        if stop_intervals > 0.0 and regular:
            if f > st[S.mean] + stop_level * (st[S.peak_mean] - st[S.mean]):
                st[S.stop_n] += 1.0
                if st[S.stop_n] > stop_intervals * st[S.interval]:
                    st[S.armed] = 0.0
                    st[S.above] = 0.0
                    st[S.stop_n] = 0.0
                    st[S.since_touch] = -1e300
                    return i, f / max(st[S.peak_mean], 1e-300)
            else:
                st[S.stop_n] = 0.0
        # a plateau: averaged over a few slip intervals, the force stands above every
        # confirmed slip peak by more than that average's noise (the pair of parts slides
        # on at the sum of their friction; no margin over the fast force sees it in
        # noise)
        if st[S.bar] < math.inf:
            top = st[S.bar]
            slow_noise = math.sqrt(noise_var * a_slow / (2.0 - a_slow))
            if st[S.slow] > plateau_margin * top + plateau_k * slow_noise:
                st[S.armed] = 0.0
                st[S.above] = 0.0
                st[S.since_touch] = -1e300
                return i, st[S.slow] / max(top, 1e-300)
        # the peaks' own spread: the noise's share of it is in the offset already
        spread = math.sqrt(max(0.0, st[S.peak_var] - peak_noise))
        above = max((margin - 1.0) * st[S.envelope], k_spread * spread)
        usual = st[S.peak_mean] + k_peak * spread if st[S.slips] >= 3.0 else 0.0
        ref = max(st[S.envelope] + above, margin * st[S.mean], usual) + offset
        # within a stick of the last slip the force may still slip: a higher bar
        in_stick = st[S.since_slip] <= min(stick_intervals * st[S.interval], stick_n)
        early = regular and in_stick and f < stick_margin * ref
        if f > ref and f - st[S.lag] >= rise and not early:
            st[S.above] += 1.0
            if st[S.above] > fire_n:
                st[S.armed] = 0.0
                st[S.above] = 0.0
                st[S.since_touch] = -1e300
                return i, f / max(ref - offset, 1e-300)
        else:
            st[S.above] = 0.0
    return -1, 0.0


#: The CUSUM kernel's state and parameters.
CUSUM_STATE = extends(
    slots("CusumState", "fast slow sum above refractory started"), FAST_SLOW_STATE
)
CUSUM_PARAMS = slots("CusumParams", "a_fast a_slow a_pre drift limit floor sign arm_n refr_n")


@njit(cache=True)
def _cusum_run(x, st, p):
    S, P = CUSUM_STATE, CUSUM_PARAMS
    a_fast, a_slow, a_pre = p[P.a_fast], p[P.a_slow], p[P.a_pre]
    drift, limit, floor, sign = p[P.drift], p[P.limit], p[P.floor], p[P.sign]
    arm_n, refr_n = p[P.arm_n], p[P.refr_n]
    for i in range(x.shape[0]):
        _fast_slow(st, x[i], a_fast, a_slow, a_pre, arm_n, floor)
        if st[S.refractory] > 0.0:
            st[S.refractory] -= 1.0
            st[S.sum] = 0.0
            continue
        if st[S.above] < arm_n:
            st[S.sum] = 0.0
            continue
        r = sign * (st[S.fast] - st[S.slow]) / max(st[S.slow], floor)
        st[S.sum] = max(0.0, st[S.sum] + r - drift)
        if st[S.sum] > limit:
            s = st[S.sum]
            st[S.sum] = 0.0
            st[S.refractory] = refr_n
            return i, s
    return -1, 0.0


#: The level kernel's state and parameters.
LEVEL_STATE = extends(slots("LevelState", "fast in_contact release started contact_n"), TOUCH_STATE)
LEVEL_PARAMS = slots("LevelParams", "a on off hold_n rising zk")


@njit(cache=True)
def _level_run(x, st, p):
    S, P = LEVEL_STATE, LEVEL_PARAMS
    a, on, off, hold_n = p[P.a], p[P.on], p[P.off], p[P.hold_n]
    rising, zk = p[P.rising] != 0.0, p[P.zk]
    for i in range(x.shape[0]):
        f = _filter(st, x[i], a)
        change = _touch(st, f, on, off, hold_n, zk, S.contact_n)
        if change == 1 and rising:
            return i, f
        if change == -1 and not rising:
            return i, f
    return -1, 0.0


#: The break-away kernel's state and parameters.
BREAK_STATE = extends(
    slots("BreakState", "fast in_contact release started peak done contact_n"), TOUCH_STATE
)
BREAK_PARAMS = slots("BreakParams", "a on off hold_n drop drop_min zk")


@njit(cache=True)
def _break_run(x, st, p):
    S, P = BREAK_STATE, BREAK_PARAMS
    a, on, off, hold_n = p[P.a], p[P.on], p[P.off], p[P.hold_n]
    drop, drop_min, zk = p[P.drop], p[P.drop_min], p[P.zk]
    for i in range(x.shape[0]):
        f = _filter(st, x[i], a)
        if _touch(st, f, on, off, hold_n, zk, S.contact_n) == 1:
            st[S.peak] = f
            st[S.done] = 0.0
        if st[S.in_contact] == 0.0 or st[S.done] == 1.0:
            continue
        if f > st[S.peak]:
            st[S.peak] = f
        elif st[S.peak] - f > max(drop * st[S.peak], drop_min):
            st[S.done] = 1.0
            return i, st[S.peak]
    return -1, 0.0


#: The fault kernel's state and parameters.
FAULT_STATE = slots("FaultState", "last repeats last_t started")
FAULT_PARAMS = slots("FaultParams", "stall_n stall_s")


@njit(cache=True)
def _fault_run(t, x, st, p):
    S, P = FAULT_STATE, FAULT_PARAMS
    stall_n, stall_s = int(p[P.stall_n]), p[P.stall_s]
    for i in range(x.shape[0]):
        v = x[i]
        gap = t[i] - st[S.last_t]
        started = st[S.started] == 1.0
        st[S.last_t] = t[i]
        st[S.started] = 1.0
        if not math.isfinite(v):
            st[S.repeats] = 0.0
            return i, v, 0
        if started and gap > stall_s:
            st[S.last] = v
            st[S.repeats] = 0.0
            return i, gap, 1
        if started and v == st[S.last]:
            st[S.repeats] += 1.0
            if st[S.repeats] >= stall_n:
                st[S.repeats] = 0.0
                return i, v, 2
        else:
            st[S.repeats] = 0.0
        st[S.last] = v
    return -1, 0.0, 0


def detect_all(
    process: Callable[[np.ndarray, np.ndarray], Event | None], t: ArrayLike, force: ArrayLike
) -> list[Event]:
    """Every event of a streaming ``process`` over whole arrays, samples numbered from 0:
    after each event, carry on with the samples after it."""
    tt = np.asarray(t, dtype=float)
    x = np.asarray(force, dtype=float)
    out: list[Event] = []
    start = 0
    while start < len(x):
        ev = process(tt[start:], x[start:])
        if ev is None:
            break
        out.append(Event(ev.type, ev.t, ev.detector, ev.value, start + ev.sample))
        start += ev.sample + 1
    return out


def settings(kind: str, name: str, given: dict[str, Any]) -> dict[str, Any]:
    """A detector kind's settings (SI): the defaults of its YAML spec, ``given`` on top.

    The defaults exist once, in the spec model of each kind (:data:`DETECTOR_KINDS`).
    """
    defaults = DETECTOR_KINDS[kind].spec().model_dump(exclude={"kind", "event"})
    unknown = sorted(set(given) - set(defaults))
    if unknown:
        raise TypeError(f"{name}: unknown {kind} detector setting(s): {', '.join(unknown)}")
    return defaults | given


class Detector:
    """Base: streaming detection of one event type on a force signal.

    ``code`` names the compiled kernel and ``params`` its parameter array (built by name
    through the kernel's slot table, :func:`pack`), so a
    :class:`~micropush.signals.bank.DetectorBank` runs the very same kernel, one sample
    at a time where it must. ``state_slots`` names the slots of its state.
    """

    name: str
    event: str
    code: ClassVar[int] = 0
    state_slots: ClassVar[Any] = FAST_SLOW_STATE
    param_slots: ClassVar[Any] = RATIO_PARAMS
    params: npt.NDArray[np.float64] = np.zeros(0)

    def __init__(self, name: str, event: str, sample_rate_Hz: float) -> None:
        _check(name, "sample_rate", sample_rate_Hz > 0, "must be > 0 Hz")
        self.name = name
        self.event = event
        self.dt = 1.0 / sample_rate_Hz
        self._st = np.zeros(len(self.state_slots))
        self.reset()

    @property
    def state(self) -> np.ndarray:
        """The kernel's state (a view into a bank's row once the bank adopted it)."""
        return self._st

    def adopt_state(self, row: np.ndarray) -> None:
        """Keep the state in ``row`` (of at least :attr:`state` length) from now on."""
        row[: len(self._st)] = self._st
        self._st = row[: len(self._st)]

    def reset(self) -> None:
        """Forget everything: the next sample starts the filters."""
        self._st[:] = 0.0
        self._initial_state()

    def _initial_state(self) -> None:
        """Set the state that differs from zeros at a reset."""

    def tared(self) -> None:
        """A tare took a new zero at rest: start afresh (default: :meth:`reset`)."""
        self.reset()

    def new_move(self) -> None:
        """A new move begins: forget what depends on the stage's motion (default: none)."""

    def adapt(self, context: Context) -> None:
        """Follow what the rig states and measures (:class:`~.context.Context`): the
        noise of the last tare, the sensor's bandwidth and stiffness, the move's speed
        and force rate. Recomputes the kernel parameters that depend on them (default:
        none)."""

    def snapshot(self) -> np.ndarray:
        return self._st.copy()

    def restore(self, snap: np.ndarray) -> None:
        self._st[:] = snap

    def _run(self, t: np.ndarray, x: np.ndarray) -> tuple[int, float]:
        raise NotImplementedError

    def process(self, t: ArrayLike, force: ArrayLike) -> Event | None:
        """The first event in the block; the state afterwards is that at its sample."""
        tt = np.ascontiguousarray(np.asarray(t, dtype=float))
        x = np.ascontiguousarray(np.asarray(force, dtype=float))
        if len(x) == 0:
            return None
        k, value = self._run(tt, x)
        if k < 0:
            return None
        return Event(self.event, float(tt[k]), self.name, float(value), int(k))

    def detect(self, t: ArrayLike, force: ArrayLike) -> list[Event]:
        """Every event over the arrays (the batch form of :meth:`process`)."""
        return detect_all(self.process, t, force)


class RatioDetector(Detector):
    """Paper 001's fast/slow low-pass ratio test (see the module docstring).

    Settings: ``tau_fast``, ``tau_slow``, ``ratio``, ``floor``, ``direction``,
    ``arm_after``, ``refractory`` (:class:`~micropush.spec.detectors.RatioDetectorSpec`).
    """

    state_slots = RATIO_STATE
    param_slots = RATIO_PARAMS

    def __init__(
        self, name: str, event: str, sample_rate_Hz: float, *, rearm: float = 0.8, **given: Any
    ) -> None:
        p = settings("ratio", name, given)
        _check(name, "sample_rate", sample_rate_Hz > 0, "must be > 0 Hz")
        _check(name, "tau_fast", p["tau_fast"] > 0, "must be > 0 s")
        _check(name, "tau_slow", p["tau_slow"] > p["tau_fast"], "must be > tau_fast")
        _check(name, "ratio", p["ratio"] > 1, "must be > 1")
        _check(name, "floor", p["floor"] > 0, "must be > 0 N")
        _check(name, "direction", p["direction"] in ("rising", "falling"), "rising or falling")
        dt = 1 / sample_rate_Hz
        self.params = pack(
            RATIO_PARAMS,
            a_fast=ema_alpha(p["tau_fast"], dt),
            a_slow=ema_alpha(p["tau_slow"], dt),
            a_pre=ema_alpha(min(p["tau_slow"], max(p["arm_after"] / 4, dt)), dt),
            ratio=p["ratio"],
            floor=p["floor"],
            rising=p["direction"] == "rising",
            arm_n=p["arm_after"] * sample_rate_Hz,
            refr_n=p["refractory"] * sample_rate_Hz,
            rearm=rearm,
        )
        super().__init__(name, event, sample_rate_Hz)

    def _initial_state(self) -> None:
        self._st[RATIO_STATE.armed] = 1.0

    def new_move(self) -> None:
        """Wait ``arm_after`` again: a part that rested breaks away with a peak."""
        self._st[RATIO_STATE.above] = 0.0

    def _run(self, t: np.ndarray, x: np.ndarray) -> tuple[int, float]:
        return _ratio_run(x, self._st, self.params)


class _Adaptive(Detector):
    """Base of the adaptive detectors: settings of their spec kind, the contact they
    share (:class:`~micropush.spec.detectors._AdaptiveSpec`) and parameters recomputed
    from each :class:`~.context.Context`."""

    kind: ClassVar[str] = ""

    def __init__(
        self,
        name: str,
        event: str,
        sample_rate_Hz: float,
        *,
        context: Context | None = None,
        **given: Any,
    ) -> None:
        _check(name, "sample_rate", sample_rate_Hz > 0, "must be > 0 Hz")
        p = settings(self.kind, name, given)
        _check(name, "k_sigma", p["k_sigma"] >= 0, "must be >= 0")
        _check(name, "k_zero", p["k_zero"] >= 0, "must be >= 0")
        _check(name, "floor", p["floor"] > 0, "must be > 0 N")
        _check(name, "release", 0 < p["release"] < 1, "must be between 0 and 1")
        _check(name, "hold", p["hold"] >= 0, "must be >= 0 s")
        _check(name, "hold_travel", p["hold_travel"] >= 0, "must be >= 0 m")
        _check(name, "tau_min", p["tau_min"] > 0, "must be > 0 s")
        _check(name, "tau_max", p["tau_max"] >= p["tau_min"], "must be >= tau_min")
        self.settings = p
        self._validate(name, p)
        self.context = context or Context.quiet(sample_rate_Hz)
        self.params = self._params(self.context)
        super().__init__(name, event, sample_rate_Hz)

    def _validate(self, name: str, p: dict[str, Any]) -> None:
        """Check the kind's own settings."""

    def tared(self) -> None:
        """Start afresh with the filter at the new zero: a tare is taken at rest, so the
        force it leaves is 0, and a first raw sample is no filtered force."""
        self.reset()
        self._st[TOUCH_STATE.fast] = 0.0
        self._st[TOUCH_STATE.started] = 1.0

    def adapt(self, context: Context) -> None:
        rate = context.facts.sample_rate_Hz
        _check(
            self.name,
            "sample_rate",
            abs(rate * self.dt - 1.0) < 1e-9,
            f"the context's {rate:g} Hz is not the detector's {1.0 / self.dt:g} Hz",
        )
        self.context = context
        self.params = self._params(context)

    def touch(self, ctx: Context) -> tuple[float, float, float, float, float]:
        """The filter coefficient, time constant (s), touch and release levels (N) and the
        release hold (samples) in ``ctx``. The filter is the one that sees a ramp at the
        move's force rate soonest, but no slower than half the release hold, and never
        faster than the sensor's own time constant (its stated bandwidth)."""
        p = self.settings
        hold = max(p["hold"], ctx.travel_time(p["hold_travel"]))
        tau = min(
            ctx.ramp_tau(p["k_sigma"], p["tau_min"], p["tau_max"], p["floor"], p["k_zero"]),
            max(p["tau_min"], ctx.sensor_tau, hold / 2.0),
        )
        on = ctx.level(p["k_sigma"], p["k_zero"], tau, p["floor"])
        return ema_alpha(tau, ctx.dt), tau, on, p["release"] * on, float(round(ctx.samples(hold)))

    def zero_growth(self, ctx: Context) -> float:
        """How fast the levels rise in contact, where nothing tracks the zero: ``k_zero``
        times the stated drift over one sample (N per sqrt(sample))."""
        return self.settings["k_zero"] * ctx.facts.drift_N_per_sqrt_s * math.sqrt(ctx.dt)

    def _params(self, ctx: Context) -> npt.NDArray[np.float64]:
        raise NotImplementedError


class EnvelopeDetector(_Adaptive):
    """An obstacle: the force past ``margin`` x the envelope of the push's own peaks
    plus an offset in noise units (see :class:`~micropush.spec.detectors.EnvelopeDetectorSpec`).

    A peak enters the envelope only once a slip has confirmed it (the force fell from it
    by ``drop`` of it and beyond the noise), so a force that keeps rising, against an
    obstacle, never lifts its own reference. The envelope decays over a stretch of
    travel, not of time, since the friction a part meets changes along its path; it
    never drops below the force's mean over ``mean_travel``, so a slide without visible
    slips (stick-slip faster than the sensor) keeps a reference too. Before the first
    slip of a contact the part is held by static friction, and a force rising against it
    looks the same as one rising against an obstacle: the detector waits for the
    break-away (or ``arm_travel``, after which no part could still be stuck).

    Where the sensor shows regular stick-slip, its rhythm is read too: stick-slip that
    stops with the force near the slip peaks for a few mean slip intervals is an
    obstacle (the pushed part met a movable one and both slide on at the sum of their
    friction), and a force that passes the envelope within a stick of the last slip
    must clear a higher bar, since it may still slip (a patch of higher friction).
    Where the stick-slip is faster than the sensor, irregular or lost in the noise,
    neither rule has an opinion. A third, the plateau, needs no regular rhythm: the
    force averaged over a slip interval or so standing above the slip peaks (as the
    stick-slip left them) by more than that average's noise is the pair sliding on,
    which a margin over the fast force would see only once the noise allows.
    """

    kind = "envelope"
    state_slots = ENVELOPE_STATE
    param_slots = ENVELOPE_PARAMS

    def _validate(self, name: str, p: dict[str, Any]) -> None:
        _check(name, "drop", 0 < p["drop"] < 1, "must be between 0 and 1")
        _check(name, "drop_k_sigma", p["drop_k_sigma"] >= 0, "must be >= 0")
        _check(name, "margin", p["margin"] >= 1, "must be >= 1")
        _check(name, "offset_k_sigma", p["offset_k_sigma"] >= 0, "must be >= 0")
        _check(name, "spread_k_sigma", p["spread_k_sigma"] >= 0, "must be >= 0")
        _check(name, "offset", p["offset"] > 0, "must be > 0 N")
        for f in ("envelope_travel", "mean_travel", "arm_travel"):
            _check(name, f, p[f] > 0, "must be > 0 m")
        _check(name, "fire_hold", p["fire_hold"] >= 0, "must be >= 0 s")
        for f in ("settle_travel", "sustain_travel"):
            _check(name, f, p[f] >= 0, "must be >= 0 m")
        _check(name, "rate_k_sigma", p["rate_k_sigma"] >= 0, "must be >= 0")
        _check(name, "peak_k_sigma", p["peak_k_sigma"] >= 0, "must be >= 0")
        _check(name, "tau_rate_max", p["tau_rate_max"] > 0, "must be > 0 s")
        _check(name, "visible", p["visible"] > 0, "must be > 0")
        _check(name, "calm", 0 <= p["calm"] < 1, "must be >= 0 and < 1")
        _check(name, "calm_travel", p["calm_travel"] > 0, "must be > 0 m")
        _check(name, "rate", 0 <= p["rate"] < 1, "must be >= 0 and < 1")
        for f in ("stop_intervals", "stop_level", "stop_periods", "stick_intervals"):
            _check(name, f, p[f] >= 0, "must be >= 0")
        _check(name, "stop_slips", p["stop_slips"] >= 2, "must be >= 2")
        _check(name, "stop_cv", p["stop_cv"] > 0, "must be > 0")
        _check(name, "stop_drop", 0 <= p["stop_drop"] < 1, "must be >= 0 and < 1")
        _check(name, "stick_travel", p["stick_travel"] >= 0, "must be >= 0 m")
        _check(name, "stick_margin", p["stick_margin"] >= 1, "must be >= 1")
        _check(name, "plateau_intervals", p["plateau_intervals"] >= 0, "must be >= 0")
        _check(name, "plateau_margin", p["plateau_margin"] >= 1, "must be >= 1")
        _check(name, "plateau_k_sigma", p["plateau_k_sigma"] >= 0, "must be >= 0")
        _check(name, "plateau_slips", p["plateau_slips"] >= 2, "must be >= 2")
        _check(name, "plateau_periods", p["plateau_periods"] >= 0, "must be >= 0")

    def _params(self, ctx: Context) -> npt.NDArray[np.float64]:
        p = self.settings
        a, tau, on, off, hold_n = self.touch(ctx)
        noise = ctx.filtered_noise(tau)
        v = ctx.speed_m_per_s
        bw = ctx.facts.bandwidth_Hz
        decay = math.exp(-ctx.dt * v / p["envelope_travel"]) if v > 0 else 1.0
        a_mean = 1.0 - math.exp(-ctx.dt * v / p["mean_travel"]) if v > 0 else 0.0
        arm_n = ctx.samples(ctx.travel_time(p["arm_travel"])) if v > 0 else math.inf
        # the rising force must keep up with ``rate`` x the move's force rate: a lagging
        # copy of it, ``tau_rate`` behind, must trail by rate x force rate x tau_rate,
        # which is set ``rate_k_sigma`` noise RMS above the noise
        r = p["rate"] * ctx.rate_N_per_s
        if r > 0:
            tau_rate = min(p["tau_rate_max"], max(tau, p["rate_k_sigma"] * noise / r))
            a_lag, rise = ema_alpha(tau_rate, ctx.dt), r * tau_rate * 0.63
        else:
            a_lag, rise = 0.0, -math.inf
        return pack(
            ENVELOPE_PARAMS,
            a=a,
            on=on,
            off=off,
            hold_n=hold_n,
            drop=p["drop"],
            drop_min=p["drop_k_sigma"] * noise,
            decay=decay,
            a_mean=a_mean,
            margin=p["margin"],
            offset=max(p["offset"], p["offset_k_sigma"] * noise),
            fire_n=float(round(ctx.samples(p["fire_hold"]))),
            arm_n=arm_n,
            calm=p["calm"],
            a_lag=a_lag,
            rise=rise,
            visible=p["visible"] * _change_noise(a, ctx.noise_N),
            zk=self.zero_growth(ctx),
            k_spread=p["spread_k_sigma"],
            sustain_n=ctx.samples(ctx.travel_time(p["sustain_travel"])) if v > 0 else 0.0,
            a_vs=1.0 - math.exp(-ctx.dt * v / p["calm_travel"]) if v > 0 else 0.0,
            a_vl=1.0 - math.exp(-ctx.dt * v / (10.0 * p["calm_travel"])) if v > 0 else 0.0,
            settle_n=ctx.samples(ctx.travel_time(p["settle_travel"])),
            k_peak=p["peak_k_sigma"],
            stop_intervals=p["stop_intervals"],
            stop_cv=p["stop_cv"],
            stop_min_n=ctx.samples(p["stop_periods"] / bw) if bw > 0 else 0.0,
            stop_level=p["stop_level"],
            stop_slips=float(p["stop_slips"]),
            stick_intervals=p["stick_intervals"],
            stick_margin=p["stick_margin"],
            stop_drop=p["stop_drop"],
            stick_n=ctx.samples(ctx.travel_time(p["stick_travel"])) if v > 0 else 0.0,
            peak_noise=noise * noise,
            plateau_intervals=p["plateau_intervals"],
            plateau_margin=p["plateau_margin"],
            plateau_k=p["plateau_k_sigma"],
            plateau_slips=float(p["plateau_slips"]),
            noise_var=ctx.noise_N * ctx.noise_N,
            plateau_min_n=ctx.samples(p["plateau_periods"] / bw) if bw > 0 else 0.0,
        )

    def new_move(self) -> None:
        """A halt between moves is no obstacle and the part rested: wait for its next
        slip (it breaks away with a peak), and count the travel to arming anew."""
        S, st = ENVELOPE_STATE, self._st
        for cleared in (S.armed, S.above, S.since_touch, S.falling, S.stop_n):
            st[cleared] = 0.0
        st[S.peak] = st[S.fast]
        st[S.slow] = st[S.fast]
        st[S.bar] = math.inf

    def _run(self, t: np.ndarray, x: np.ndarray) -> tuple[int, float]:
        return _envelope_run(x, self._st, self.params)


class CusumDetector(Detector):
    """One-sided CUSUM of the relative fast/slow residual (Page's test).

    Settings: :class:`~micropush.spec.detectors.CusumDetectorSpec`.
    """

    state_slots = CUSUM_STATE
    param_slots = CUSUM_PARAMS

    def __init__(self, name: str, event: str, sample_rate_Hz: float, **given: Any) -> None:
        p = settings("cusum", name, given)
        _check(name, "sample_rate", sample_rate_Hz > 0, "must be > 0 Hz")
        _check(name, "tau_fast", p["tau_fast"] > 0, "must be > 0 s")
        _check(name, "tau_slow", p["tau_slow"] > p["tau_fast"], "must be > tau_fast")
        _check(name, "drift", p["drift"] >= 0, "must be >= 0")
        _check(name, "limit", p["limit"] > 0, "must be > 0")
        _check(name, "floor", p["floor"] > 0, "must be > 0 N")
        _check(name, "direction", p["direction"] in ("rising", "falling"), "rising or falling")
        dt = 1 / sample_rate_Hz
        self.params = pack(
            CUSUM_PARAMS,
            a_fast=ema_alpha(p["tau_fast"], dt),
            a_slow=ema_alpha(p["tau_slow"], dt),
            a_pre=ema_alpha(min(p["tau_slow"], max(p["arm_after"] / 4, dt)), dt),
            drift=p["drift"],
            limit=p["limit"],
            floor=p["floor"],
            sign=1.0 if p["direction"] == "rising" else -1.0,
            arm_n=p["arm_after"] * sample_rate_Hz,
            refr_n=p["refractory"] * sample_rate_Hz,
        )
        super().__init__(name, event, sample_rate_Hz)

    def new_move(self) -> None:
        """Wait ``arm_after`` again: a part that rested breaks away with a peak."""
        self._st[CUSUM_STATE.above] = 0.0

    def _run(self, t: np.ndarray, x: np.ndarray) -> tuple[int, float]:
        return _cusum_run(x, self._st, self.params)


class LevelDetector(_Adaptive):
    """A contact's beginning (``rising``) or end (``falling``), once per contact: the
    filtered force past ``k_sigma`` times its noise (at least ``floor``), and back below
    ``release`` of that for ``hold_travel`` of travel (at least ``hold``).

    Settings: :class:`~micropush.spec.detectors.LevelDetectorSpec`.
    """

    state_slots = LEVEL_STATE
    param_slots = LEVEL_PARAMS
    kind = "level"

    def _validate(self, name: str, p: dict[str, Any]) -> None:
        _check(name, "direction", p["direction"] in ("rising", "falling"), "rising or falling")

    def _params(self, ctx: Context) -> npt.NDArray[np.float64]:
        a, _, on, off, hold_n = self.touch(ctx)
        rising = self.settings["direction"] == "rising"
        return pack(
            LEVEL_PARAMS,
            a=a,
            on=on,
            off=off,
            hold_n=hold_n,
            rising=rising,
            zk=self.zero_growth(ctx),
        )

    def _run(self, t: np.ndarray, x: np.ndarray) -> tuple[int, float]:
        return _level_run(x, self._st, self.params)


class BreakAwayDetector(_Adaptive):
    """Once per contact, the first fall of the force from its peak by ``drop`` of it and
    by ``drop_k_sigma`` times the noise: the part began to slide.

    Settings: :class:`~micropush.spec.detectors.BreakAwayDetectorSpec`.
    """

    state_slots = BREAK_STATE
    param_slots = BREAK_PARAMS
    kind = "break_away"

    def _validate(self, name: str, p: dict[str, Any]) -> None:
        _check(name, "drop", 0 < p["drop"] < 1, "must be between 0 and 1")
        _check(name, "drop_k_sigma", p["drop_k_sigma"] >= 0, "must be >= 0")

    def _params(self, ctx: Context) -> npt.NDArray[np.float64]:
        a, tau, on, off, hold_n = self.touch(ctx)
        p = self.settings
        return pack(
            BREAK_PARAMS,
            a=a,
            on=on,
            off=off,
            hold_n=hold_n,
            drop=p["drop"],
            drop_min=p["drop_k_sigma"] * ctx.filtered_noise(tau),
            zk=self.zero_growth(ctx),
        )

    def _run(self, t: np.ndarray, x: np.ndarray) -> tuple[int, float]:
        return _break_run(x, self._st, self.params)


#: The threshold kernel's state (armed, 1, or waiting for the force to fall below
#: threshold x rearm, 0) and parameters.
THRESHOLD_STATE = slots("ThresholdState", "armed")
THRESHOLD_PARAMS = slots("ThresholdParams", "threshold rearm")


@njit(cache=True)
def _threshold_run(x, st, p):
    S, P = THRESHOLD_STATE, THRESHOLD_PARAMS
    threshold, rearm = p[P.threshold], p[P.rearm]
    for i in range(x.shape[0]):
        f = abs(x[i])
        if st[S.armed] == 0.0:
            if f < threshold * rearm:
                st[S.armed] = 1.0
            continue
        if f >= threshold:
            st[S.armed] = 0.0
            return i, f
    return -1, 0.0


class ThresholdDetector(Detector):
    """Fires ``event`` when the unfiltered ``|force|`` reaches ``threshold`` (N).

    After firing it re-arms only once the force has fallen below ``threshold * rearm``
    (hysteresis), so one crossing gives one event.
    """

    state_slots = THRESHOLD_STATE
    param_slots = THRESHOLD_PARAMS

    def __init__(
        self,
        name: str,
        event: str,
        threshold: float,
        rearm: float = 0.5,
        sample_rate_Hz: float = SAMPLE_RATE_HZ,
    ) -> None:
        if not (threshold >= 0 and math.isfinite(threshold)):
            raise ConfigError(Issue("<detector>", 0, 0, name, "threshold must be >= 0"))
        self.threshold = float(threshold)
        self.rearm = float(rearm)
        self.params = pack(THRESHOLD_PARAMS, threshold=self.threshold, rearm=self.rearm)
        super().__init__(name, event, sample_rate_Hz)

    @property
    def armed(self) -> bool:
        """Whether the next crossing fires."""
        return bool(self._st[THRESHOLD_STATE.armed] == 1.0)

    def _initial_state(self) -> None:
        self._st[THRESHOLD_STATE.armed] = 1.0

    def _run(self, t: np.ndarray, x: np.ndarray) -> tuple[int, float]:
        return _threshold_run(x, self._st, self.params)


class PressDetector(ThresholdDetector):
    """Fires ``pressed`` when the zeroed ``|force|`` reaches the ``max_force`` (N) of the
    move under way, once per move; a move without one never fires it."""

    NEVER = 1e3

    def __init__(self, sample_rate_Hz: float = SAMPLE_RATE_HZ) -> None:
        super().__init__("move", "pressed", self.NEVER, rearm=0.0, sample_rate_Hz=sample_rate_Hz)

    def press(self, max_force_N: float | None) -> None:
        """The next move's force cap, N (None: none)."""
        if max_force_N is not None and not (max_force_N > 0 and math.isfinite(max_force_N)):
            raise ConfigError(Issue("<detector>", 0, 0, "max_force", "must be > 0 N"))
        self.threshold = self.NEVER if max_force_N is None else float(max_force_N)
        self.params = pack(THRESHOLD_PARAMS, threshold=self.threshold, rearm=self.rearm)

    def new_move(self) -> None:
        """Every move may press once."""
        self._st[THRESHOLD_STATE.armed] = 1.0


class FaultDetector(Detector):
    """Non-finite samples, a stalled (repeating) or silent sensor for ``stall`` s."""

    state_slots = FAULT_STATE
    param_slots = FAULT_PARAMS
    code = FAULT
    KINDS = ("non-finite sample", "silent sensor", "stalled sensor")

    def __init__(
        self,
        name: str = "fault",
        event: str = "fault",
        sample_rate_Hz: float = SAMPLE_RATE_HZ,
        *,
        stall: float,
    ) -> None:
        _check(name, "stall", stall > 0, "must be > 0 s")
        self.stall = stall
        self.stall_n = max(2, round(stall * sample_rate_Hz))
        self.params = pack(FAULT_PARAMS, stall_n=self.stall_n, stall_s=stall)
        self.last_kind = ""
        super().__init__(name, event, sample_rate_Hz)

    def _run(self, t: np.ndarray, x: np.ndarray) -> tuple[int, float]:
        k, value, kind = _fault_run(t, x, self._st, self.params)
        self.last_kind = self.KINDS[kind] if k >= 0 else ""
        return k, value


@dataclass(frozen=True)
class DetectorKind:
    """One kind of detector a profile may name: its YAML spec model (the one place its
    settings and their defaults live), its detector class, and its compiled kernel's
    code (which the bank runs)."""

    spec: type[SpecModel]
    detector: type[Detector]
    code: int


#: Every kind of detector, by the ``kind`` of its YAML spec: the one table of them.
DETECTOR_KINDS: dict[str, DetectorKind] = {
    "threshold": DetectorKind(ThresholdDetectorSpec, ThresholdDetector, THRESHOLD),
    "level": DetectorKind(LevelDetectorSpec, LevelDetector, LEVEL),
    "ratio": DetectorKind(RatioDetectorSpec, RatioDetector, RATIO),
    "envelope": DetectorKind(EnvelopeDetectorSpec, EnvelopeDetector, ENVELOPE),
    "cusum": DetectorKind(CusumDetectorSpec, CusumDetector, CUSUM),
    "break_away": DetectorKind(BreakAwayDetectorSpec, BreakAwayDetector, BREAK_AWAY),
}
for _kind in DETECTOR_KINDS.values():
    _kind.detector.code = _kind.code


__all__ = [
    "BREAK_AWAY",
    "BREAK_PARAMS",
    "BREAK_STATE",
    "CUSUM",
    "CUSUM_PARAMS",
    "CUSUM_STATE",
    "DETECTOR_KINDS",
    "ENVELOPE",
    "ENVELOPE_PARAMS",
    "ENVELOPE_STATE",
    "FAST_SLOW_STATE",
    "FAULT",
    "FAULT_PARAMS",
    "FAULT_STATE",
    "LEVEL",
    "LEVEL_PARAMS",
    "LEVEL_STATE",
    "RATIO",
    "RATIO_PARAMS",
    "RATIO_STATE",
    "THRESHOLD",
    "THRESHOLD_PARAMS",
    "THRESHOLD_STATE",
    "TOUCH_STATE",
    "BreakAwayDetector",
    "CusumDetector",
    "Detector",
    "DetectorKind",
    "EnvelopeDetector",
    "FaultDetector",
    "LevelDetector",
    "PressDetector",
    "RatioDetector",
    "ThresholdDetector",
    "detect_all",
    "settings",
]
