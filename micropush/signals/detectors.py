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
from typing import Any, ClassVar

import numpy as np
from numba import njit
from numpy.typing import ArrayLike

from micropush.errors import ConfigError, Issue
from micropush.events import Event
from micropush.facts import SAMPLE_RATE_HZ
from micropush.signals.context import Context, ema_alpha
from micropush.spec.detectors import DETECTOR_SPECS

#: Kernel codes, one per detector kind (run by :mod:`micropush.signals.bank`).
LEVEL, RATIO, ENVELOPE, CUSUM, BREAK_AWAY, THRESHOLD, FAULT = range(1, 8)


def _check(name: str, field: str, ok: bool, message: str) -> None:
    if not ok:
        raise ConfigError(Issue("<detector>", 0, 0, f"{name}.{field}", message))


def _change_noise(a: float, noise: float) -> float:
    """The mean |change per sample| (N) of white noise of RMS ``noise`` (N, before the
    filter) after a first-order low-pass of coefficient ``a``."""
    return math.sqrt(2.0 / math.pi) * a * noise * math.sqrt(2.0 / (2.0 - a))


@njit(cache=True, inline="always")
def _fast_slow(st, v, a_fast, a_slow, a_pre, arm_n, floor):
    """One sample of the fast and slow low-passes (st[0], st[1]) and of the count of
    samples above ``floor`` (st[3]); st[5] marks a started filter. While disarmed the
    mean settles faster (``a_pre``), so it is the new level when the detector arms."""
    if st[5] == 0.0:
        st[0] = v
        st[1] = v
        st[5] = 1.0
    st[0] += a_fast * (v - st[0])
    st[1] += (a_slow if st[3] >= arm_n else a_pre) * (v - st[1])
    if st[0] > floor:
        st[3] += 1.0
    else:
        st[3] = 0.0


@njit(cache=True)
def _ratio_run(x, st, a_fast, a_slow, a_pre, ratio, floor, rising, arm_n, refr_n, rearm):
    # st: fast, slow, armed(0/1), above_floor_count, refractory_left, started(0/1)
    for i in range(x.shape[0]):
        _fast_slow(st, x[i], a_fast, a_slow, a_pre, arm_n, floor)
        ref = max(st[1], floor)
        if st[4] > 0.0:
            st[4] -= 1.0
            continue
        if st[3] < arm_n:
            continue
        if rising:
            r = st[0] / ref
            if st[2] == 1.0:
                if r > ratio:
                    st[2] = 0.0
                    st[4] = refr_n
                    return i, r
            elif r < ratio * rearm:
                st[2] = 1.0
        else:
            r = st[0] / ref
            if st[2] == 1.0:
                if r < 1.0 / ratio:
                    st[2] = 0.0
                    st[4] = refr_n
                    return i, r
            elif r > rearm / ratio:
                st[2] = 1.0
    return -1, 0.0


@njit(cache=True, inline="always")
def _touch(st, f, on, off, hold_n, zk, ic):
    """One sample of the contact state: st[1] in contact (0/1), st[2] the release count,
    st[ic] the samples since the touch. Returns 1 at a touch, -1 at a release, 0
    otherwise. The count rises while the force is below ``off``, falls back while it is
    between ``off`` and ``on`` and restarts when it passes ``on``: noise about ``off``
    slows a release down without undoing it. While in contact nothing can track the
    zero's drift, so both levels rise by ``zk`` x sqrt(samples since the touch)."""
    if st[1] == 0.0:
        if f > on:
            st[1] = 1.0
            st[2] = 0.0
            st[ic] = 0.0
            return 1
        return 0
    st[ic] += 1.0
    grow = zk * math.sqrt(st[ic])
    if f > on + grow:
        st[2] = 0.0
    elif f < off + grow:
        st[2] += 1.0
        if st[2] > hold_n:
            st[1] = 0.0
            st[2] = 0.0
            return -1
    elif st[2] > 0.0:
        st[2] -= 1.0
    return 0


@njit(cache=True, inline="always")
def _filter(st, v, a):
    """One sample of the fast low-pass (st[0]); st[3] marks a started filter."""
    if st[3] == 0.0:
        st[0] = v
        st[3] = 1.0
    st[0] += a * (v - st[0])
    return st[0]


@njit(cache=True)
def _envelope_run(
    x,
    st,
    a,
    on,
    off,
    hold_n,
    drop,
    drop_min,
    decay,
    a_mean,
    margin,
    offset,
    fire_n,
    arm_n,
    calm,
    a_lag,
    rise,
    visible,
    zk,
    k_spread,
    sustain_n,
    a_vs,
    a_vl,
    settle_n,
    k_peak,
    stop_intervals,
    stop_cv,
    stop_min_n,
    stop_level,
    stop_slips,
    stick_intervals,
    stick_margin,
    stop_drop,
    stick_n,
    peak_noise,
    plateau_intervals,
    plateau_margin,
    plateau_k,
    plateau_slips,
    noise_var,
    plateau_min_n,
):
    # st: fast, in contact, release count, started, peak, envelope, armed, samples above
    #     the reference, samples since the last slip, mean interval between slips, slips
    #     seen, mean force, samples since the touch (arming), lagging force, samples in
    #     contact, mean slip peak, mean squared deviation of the slip peaks, samples of a
    #     calm plateau, last fast force, short and long mean change per sample, falling
    #     from a confirmed slip (st[4] then follows the trough), mean squared deviation
    #     of the slip intervals, samples above the stop level since the last slip, mean
    #     slip drop, last slip peak, the force averaged over a few slip intervals, the
    #     plateau's bar
    for i in range(x.shape[0]):
        f = _filter(st, x[i], a)
        change = _touch(st, f, on, off, hold_n, zk, 14)
        if change == 1:
            st[4] = f
            st[11] = f
            st[13] = f
            for j in (5, 6, 7, 8, 9, 10, 12, 15, 16, 17, 19, 20, 21, 22, 23, 24, 25):
                st[j] = 0.0
            st[18] = f
            st[26] = f
            st[27] = math.inf
        if st[1] == 0.0:
            continue
        st[5] *= decay
        st[8] += 1.0
        st[12] += 1.0
        st[11] += a_mean * (f - st[11])
        st[13] += a_lag * (f - st[13])
        change = abs(f - st[18])
        st[18] = f
        st[19] += a_vs * (change - st[19])
        if st[19] >= calm * st[20]:
            st[20] += a_vl * (change - st[20])
        if st[21] != 0.0:
            # one slip is one drop: follow it down until the force rises out of the noise
            if f < st[4]:
                st[4] = f
            elif f - st[4] > drop_min:
                st[21] = 0.0
                st[24] += max(0.05, 1.0 / max(st[10], 1.0)) * (st[25] - st[4] - st[24])
                st[4] = f
        elif f > st[4]:
            st[4] = f
        elif st[4] - f > max(drop * st[4], drop_min):
            st[21] = 1.0
            st[25] = st[4]
            if st[4] > st[5]:
                st[5] = st[4]
            st[6] = 1.0
            st[10] += 1.0
            if st[10] > 1.0:
                w = max(0.05, 1.0 / (st[10] - 1.0))
                gap = st[8] - st[9]
                st[9] += w * gap
                st[22] = 0.0 if st[10] == 2.0 else st[22] + w * (gap * gap - st[22])
                if st[10] == 2.0:
                    st[15] = st[4]
                else:
                    dev = st[4] - st[15]
                    st[15] += w * dev
                    st[16] += w * (dev * dev - st[16])
            st[8] = 0.0
            st[23] = 0.0
            st[4] = f
        a_slow = 0.0
        if plateau_intervals > 0.0 and st[9] > 0.0:
            a_slow = 1.0 / (1.0 + plateau_intervals * st[9])
            st[26] += a_slow * (f - st[26])
            # the bar (and whether the sensor shows stick-slip at all) as the stick-slip
            # left them, while the average is at or below the usual peak: a plateau's
            # own slips (the noise confirms some) and mean do not move it
            if st[26] <= st[15]:
                shows = (
                    st[10] >= plateau_slips
                    and st[9] >= max(plateau_min_n, 1.0)
                    and st[24] >= stop_drop * st[15]
                    and st[15] - st[11] >= 0.25 * st[24]
                )
                st[27] = max(st[5], st[15] + 2.0 * math.sqrt(st[16])) if shows else math.inf
        else:
            st[26] = f
            st[27] = math.inf
        # st[12] counts the touch sample itself: st[12] - 1 samples of travel since
        if st[6] == 0.0 and st[12] - 1.0 >= arm_n:
            st[6] = 1.0
        if st[6] == 0.0 or st[12] - 1.0 < settle_n:
            st[7] = 0.0
            st[17] = 0.0
            continue
        # stopped stick-slip: the force's sample-to-sample variability has collapsed to
        # below ``calm`` of its usual while the force stands above every recent slip peak
        # and the mean; only where the usual variability was well above the noise's
        # (``visible``), i.e. where the sensor shows the stick-slip at all
        if calm > 0.0 and st[19] < calm * st[20] and st[20] > visible:
            if f > max(st[5], st[11]) + offset:
                st[17] += 1.0
                if st[17] > sustain_n:
                    st[6] = 0.0
                    st[7] = 0.0
                    st[17] = 0.0
                    st[12] = -1e300
                    return i, f / max(st[5], st[11], 1e-300)
            else:
                st[17] = 0.0
        else:
            st[17] = 0.0
        # regular stick-slip the sensor shows: enough slips, even intervals that the
        # bandwidth resolves, drops well out of the peaks' level
        regular = (
            st[10] >= stop_slips
            and st[9] >= stop_min_n
            and st[22] < (stop_cv * st[9]) ** 2
            and st[24] >= stop_drop * st[15]
        )
        # stopped stick-slip: no slip for stop_intervals mean intervals with the force
        # near the slip peaks (the pushed part met a movable one and both slide on)
        if stop_intervals > 0.0 and regular:
            if f > st[11] + stop_level * (st[15] - st[11]):
                st[23] += 1.0
                if st[23] > stop_intervals * st[9]:
                    st[6] = 0.0
                    st[7] = 0.0
                    st[23] = 0.0
                    st[12] = -1e300
                    return i, f / max(st[15], 1e-300)
            else:
                st[23] = 0.0
        # a plateau: averaged over a few slip intervals, the force stands above every
        # confirmed slip peak by more than that average's noise (the pair of parts slides
        # on at the sum of their friction; no margin over the fast force sees it in
        # noise)
        if st[27] < math.inf:
            top = st[27]
            slow_noise = math.sqrt(noise_var * a_slow / (2.0 - a_slow))
            if st[26] > plateau_margin * top + plateau_k * slow_noise:
                st[6] = 0.0
                st[7] = 0.0
                st[12] = -1e300
                return i, st[26] / max(top, 1e-300)
        # the peaks' own spread: the noise's share of it is in the offset already
        spread = math.sqrt(max(0.0, st[16] - peak_noise))
        above = max((margin - 1.0) * st[5], k_spread * spread)
        usual = st[15] + k_peak * spread if st[10] >= 3.0 else 0.0
        ref = max(st[5] + above, margin * st[11], usual) + offset
        # within a stick of the last slip the force may still slip: a higher bar
        in_stick = st[8] <= min(stick_intervals * st[9], stick_n)
        early = regular and in_stick and f < stick_margin * ref
        if f > ref and f - st[13] >= rise and not early:
            st[7] += 1.0
            if st[7] > fire_n:
                st[6] = 0.0
                st[7] = 0.0
                st[12] = -1e300
                return i, f / max(ref - offset, 1e-300)
        else:
            st[7] = 0.0
    return -1, 0.0


@njit(cache=True)
def _cusum_run(x, st, a_fast, a_slow, a_pre, drift, limit, floor, sign, arm_n, refr_n):
    # st: fast, slow, sum, above_floor_count, refractory_left, started
    for i in range(x.shape[0]):
        _fast_slow(st, x[i], a_fast, a_slow, a_pre, arm_n, floor)
        if st[4] > 0.0:
            st[4] -= 1.0
            st[2] = 0.0
            continue
        if st[3] < arm_n:
            st[2] = 0.0
            continue
        r = sign * (st[0] - st[1]) / max(st[1], floor)
        st[2] = max(0.0, st[2] + r - drift)
        if st[2] > limit:
            s = st[2]
            st[2] = 0.0
            st[4] = refr_n
            return i, s
    return -1, 0.0


@njit(cache=True)
def _level_run(x, st, a, on, off, hold_n, rising, zk):
    # st: fast, in contact, release count, started, samples in contact
    for i in range(x.shape[0]):
        f = _filter(st, x[i], a)
        change = _touch(st, f, on, off, hold_n, zk, 4)
        if change == 1 and rising:
            return i, f
        if change == -1 and not rising:
            return i, f
    return -1, 0.0


@njit(cache=True)
def _break_run(x, st, a, on, off, hold_n, drop, drop_min, zk):
    # st: fast, in contact, release count, started, peak, done, samples in contact
    for i in range(x.shape[0]):
        f = _filter(st, x[i], a)
        if _touch(st, f, on, off, hold_n, zk, 6) == 1:
            st[4] = f
            st[5] = 0.0
        if st[1] == 0.0 or st[5] == 1.0:
            continue
        if f > st[4]:
            st[4] = f
        elif st[4] - f > max(drop * st[4], drop_min):
            st[5] = 1.0
            return i, st[4]
    return -1, 0.0


@njit(cache=True)
def _fault_run(t, x, st, stall_n, stall_s):
    # st: last value, repeat count, last time, started
    for i in range(x.shape[0]):
        v = x[i]
        gap = t[i] - st[2]
        started = st[3] == 1.0
        st[2] = t[i]
        st[3] = 1.0
        if not math.isfinite(v):
            st[1] = 0.0
            return i, v, 0
        if started and gap > stall_s:
            st[0] = v
            st[1] = 0.0
            return i, gap, 1
        if started and v == st[0]:
            st[1] += 1.0
            if st[1] >= stall_n:
                st[1] = 0.0
                return i, v, 2
        else:
            st[1] = 0.0
        st[0] = v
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

    The defaults exist once, in the spec model of each kind
    (:data:`micropush.spec.detectors.DETECTOR_SPECS`).
    """
    defaults = DETECTOR_SPECS[kind]().model_dump(exclude={"kind", "event"})
    unknown = sorted(set(given) - set(defaults))
    if unknown:
        raise TypeError(f"{name}: unknown {kind} detector setting(s): {', '.join(unknown)}")
    return defaults | given


class Detector:
    """Base: streaming detection of one event type on a force signal.

    ``code`` names the compiled kernel and ``params`` its arguments after the state, so
    a :class:`~micropush.signals.bank.DetectorBank` runs the very same kernel, one
    sample at a time where it must.
    """

    name: str
    event: str
    code: ClassVar[int] = 0
    params: tuple[Any, ...] = ()
    _state_size = 6

    def __init__(self, name: str, event: str, sample_rate_Hz: float) -> None:
        _check(name, "sample_rate", sample_rate_Hz > 0, "must be > 0 Hz")
        self.name = name
        self.event = event
        self.dt = 1.0 / sample_rate_Hz
        self._st = np.zeros(self._state_size)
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

    code = RATIO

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
        self.params = (
            ema_alpha(p["tau_fast"], dt),
            ema_alpha(p["tau_slow"], dt),
            ema_alpha(min(p["tau_slow"], max(p["arm_after"] / 4, dt)), dt),
            p["ratio"],
            p["floor"],
            p["direction"] == "rising",
            p["arm_after"] * sample_rate_Hz,
            p["refractory"] * sample_rate_Hz,
            rearm,
        )
        super().__init__(name, event, sample_rate_Hz)

    def _initial_state(self) -> None:
        self._st[2] = 1.0

    def new_move(self) -> None:
        """Wait ``arm_after`` again: a part that rested breaks away with a peak."""
        self._st[3] = 0.0

    def _run(self, t: np.ndarray, x: np.ndarray) -> tuple[int, float]:
        return _ratio_run(x, self._st, *self.params)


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
        self._st[0] = 0.0
        self._st[3] = 1.0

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

    def _params(self, ctx: Context) -> tuple[float, ...]:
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

    code = ENVELOPE
    kind = "envelope"
    _state_size = 28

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

    def _params(self, ctx: Context) -> tuple[float, ...]:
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
        return (
            a,
            on,
            off,
            hold_n,
            p["drop"],
            p["drop_k_sigma"] * noise,
            decay,
            a_mean,
            p["margin"],
            max(p["offset"], p["offset_k_sigma"] * noise),
            float(round(ctx.samples(p["fire_hold"]))),
            arm_n,
            p["calm"],
            a_lag,
            rise,
            p["visible"] * _change_noise(a, ctx.noise_N),
            self.zero_growth(ctx),
            p["spread_k_sigma"],
            ctx.samples(ctx.travel_time(p["sustain_travel"])) if v > 0 else 0.0,
            1.0 - math.exp(-ctx.dt * v / p["calm_travel"]) if v > 0 else 0.0,
            1.0 - math.exp(-ctx.dt * v / (10.0 * p["calm_travel"])) if v > 0 else 0.0,
            ctx.samples(ctx.travel_time(p["settle_travel"])),
            p["peak_k_sigma"],
            p["stop_intervals"],
            p["stop_cv"],
            ctx.samples(p["stop_periods"] / bw) if bw > 0 else 0.0,
            p["stop_level"],
            float(p["stop_slips"]),
            p["stick_intervals"],
            p["stick_margin"],
            p["stop_drop"],
            ctx.samples(ctx.travel_time(p["stick_travel"])) if v > 0 else 0.0,
            noise * noise,
            p["plateau_intervals"],
            p["plateau_margin"],
            p["plateau_k_sigma"],
            float(p["plateau_slips"]),
            ctx.noise_N * ctx.noise_N,
            ctx.samples(p["plateau_periods"] / bw) if bw > 0 else 0.0,
        )

    def new_move(self) -> None:
        """A halt between moves is no obstacle and the part rested: wait for its next
        slip (it breaks away with a peak), and count the travel to arming anew."""
        self._st[6] = 0.0
        self._st[7] = 0.0
        self._st[12] = 0.0
        self._st[21] = 0.0
        self._st[23] = 0.0
        self._st[4] = self._st[0]
        self._st[26] = self._st[0]
        self._st[27] = math.inf

    def _run(self, t: np.ndarray, x: np.ndarray) -> tuple[int, float]:
        return _envelope_run(x, self._st, *self.params)


class CusumDetector(Detector):
    """One-sided CUSUM of the relative fast/slow residual (Page's test).

    Settings: :class:`~micropush.spec.detectors.CusumDetectorSpec`.
    """

    code = CUSUM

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
        self.params = (
            ema_alpha(p["tau_fast"], dt),
            ema_alpha(p["tau_slow"], dt),
            ema_alpha(min(p["tau_slow"], max(p["arm_after"] / 4, dt)), dt),
            p["drift"],
            p["limit"],
            p["floor"],
            1.0 if p["direction"] == "rising" else -1.0,
            p["arm_after"] * sample_rate_Hz,
            p["refractory"] * sample_rate_Hz,
        )
        super().__init__(name, event, sample_rate_Hz)

    def new_move(self) -> None:
        """Wait ``arm_after`` again: a part that rested breaks away with a peak."""
        self._st[3] = 0.0

    def _run(self, t: np.ndarray, x: np.ndarray) -> tuple[int, float]:
        return _cusum_run(x, self._st, *self.params)


class LevelDetector(_Adaptive):
    """A contact's beginning (``rising``) or end (``falling``), once per contact: the
    filtered force past ``k_sigma`` times its noise (at least ``floor``), and back below
    ``release`` of that for ``hold_travel`` of travel (at least ``hold``).

    Settings: :class:`~micropush.spec.detectors.LevelDetectorSpec`.
    """

    _state_size = 5
    code = LEVEL
    kind = "level"

    def _validate(self, name: str, p: dict[str, Any]) -> None:
        _check(name, "direction", p["direction"] in ("rising", "falling"), "rising or falling")

    def _params(self, ctx: Context) -> tuple[float, ...]:
        a, _, on, off, hold_n = self.touch(ctx)
        return (a, on, off, hold_n, self.settings["direction"] == "rising", self.zero_growth(ctx))

    def _run(self, t: np.ndarray, x: np.ndarray) -> tuple[int, float]:
        return _level_run(x, self._st, *self.params)


class BreakAwayDetector(_Adaptive):
    """Once per contact, the first fall of the force from its peak by ``drop`` of it and
    by ``drop_k_sigma`` times the noise: the part began to slide.

    Settings: :class:`~micropush.spec.detectors.BreakAwayDetectorSpec`.
    """

    _state_size = 7
    code = BREAK_AWAY
    kind = "break_away"

    def _validate(self, name: str, p: dict[str, Any]) -> None:
        _check(name, "drop", 0 < p["drop"] < 1, "must be between 0 and 1")
        _check(name, "drop_k_sigma", p["drop_k_sigma"] >= 0, "must be >= 0")

    def _params(self, ctx: Context) -> tuple[float, ...]:
        a, tau, on, off, hold_n = self.touch(ctx)
        p = self.settings
        return (
            a,
            on,
            off,
            hold_n,
            p["drop"],
            p["drop_k_sigma"] * ctx.filtered_noise(tau),
            self.zero_growth(ctx),
        )

    def _run(self, t: np.ndarray, x: np.ndarray) -> tuple[int, float]:
        return _break_run(x, self._st, *self.params)


@njit(cache=True)
def _threshold_run(x, st, threshold, rearm):
    # st: armed (1) or waiting for the force to fall below threshold * rearm (0)
    for i in range(x.shape[0]):
        f = abs(x[i])
        if st[0] == 0.0:
            if f < threshold * rearm:
                st[0] = 1.0
            continue
        if f >= threshold:
            st[0] = 0.0
            return i, f
    return -1, 0.0


class ThresholdDetector(Detector):
    """Fires ``event`` when the unfiltered ``|force|`` reaches ``threshold`` (N).

    After firing it re-arms only once the force has fallen below ``threshold * rearm``
    (hysteresis), so one crossing gives one event.
    """

    _state_size = 1
    code = THRESHOLD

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
        self.params = (self.threshold, self.rearm)
        super().__init__(name, event, sample_rate_Hz)

    @property
    def armed(self) -> bool:
        """Whether the next crossing fires."""
        return bool(self._st[0] == 1.0)

    def _initial_state(self) -> None:
        self._st[0] = 1.0

    def _run(self, t: np.ndarray, x: np.ndarray) -> tuple[int, float]:
        return _threshold_run(x, self._st, *self.params)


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
        self.params = (self.threshold, self.rearm)

    def new_move(self) -> None:
        """Every move may press once."""
        self._st[0] = 1.0


class FaultDetector(Detector):
    """Non-finite samples, a stalled (repeating) or silent sensor for ``stall`` s."""

    _state_size = 4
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
        self.params = (float(self.stall_n), float(stall))
        self.last_kind = ""
        super().__init__(name, event, sample_rate_Hz)

    def _run(self, t: np.ndarray, x: np.ndarray) -> tuple[int, float]:
        k, value, kind = _fault_run(t, x, self._st, self.stall_n, self.stall)
        self.last_kind = self.KINDS[kind] if k >= 0 else ""
        return k, value


#: Detector class by the ``kind`` of its YAML spec.
KINDS: dict[str, type[Detector]] = {
    "level": LevelDetector,
    "ratio": RatioDetector,
    "envelope": EnvelopeDetector,
    "cusum": CusumDetector,
    "break_away": BreakAwayDetector,
}


__all__ = [
    "BREAK_AWAY",
    "CUSUM",
    "ENVELOPE",
    "FAULT",
    "KINDS",
    "LEVEL",
    "RATIO",
    "THRESHOLD",
    "BreakAwayDetector",
    "CusumDetector",
    "Detector",
    "EnvelopeDetector",
    "FaultDetector",
    "LevelDetector",
    "PressDetector",
    "RatioDetector",
    "ThresholdDetector",
    "detect_all",
    "settings",
]
