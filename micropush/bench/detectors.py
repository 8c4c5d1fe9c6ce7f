"""``micropush bench detectors``: event detectors measured on labelled runs of the runtime.

The traces are real runs (:mod:`micropush.bench.traces`): the runtime pushes the block
on the simulated profile with its force limit in force, and the simulator's truth labels
them. Every detector set runs with one unchanged setting over all of it:

``micropush``
    the profile's own detectors, replayed through a detector bank with the run's marks
    (each tare's offset and noise, each move's force rate), exactly as the runtime ran
    them;
``paper_ratio``, ``fixed_threshold``, ``cusum``, ``page_hinkley``
    baselines over the force as the runtime's detectors saw it (less its zero): the
    pushing paper's fast/slow ratio, fixed levels, Page's CUSUM, and river's
    Page-Hinkley test (when river is installed; see :mod:`micropush.bench.baselines`).

Each event is scored while a runtime would wait for it: contact from the push's start to
0.1 s after the true touch (and over the whole free-air run), the obstacle during the
straight push after the touch, break-away and loss of the object from the touch to the
end of the run. A detection within 2 ms before and 0.1 s after a true event is a hit
(for a loss: from when it became due); every other detection is a false alarm.

The physical bound of an event is how long after the true event the noise-free force
first passes the highest level the same pushing reaches without it: the 99.99th
percentile of the sensor noise for contact, of the pushing force (stick-slip and
break-away peaks) at the same operating point for an obstacle. No detector that compares
the force with a level can be faster at that false-alarm rate; a detector that reads the
force's shape is not bound by it. The local obstacle bound (``obstacle_local``) starts
from the highest force of the last 20 µm of the same push instead: no detector that
compares the force with the push's own recent peaks can fire sooner, with no noise and
no margin at all.

A loss of the object is due from the moment the true force has fallen below the sensor
noise for good, and at the latest when the contact ends; a negative delay is a detection
in that interval. A missed loss, or a false one, that came where the reading was off the
true force by more than the loss detector allows for (``offset_hidden_losses``: the
zero's drift in a long contact, a tip still settling) read as a force no level can tell
from a light push. The release bound (``release_bound``, where the profile's detectors
misjudge a loss) is the fewest pushes any one release rule misjudges, noise-free.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import chi2

from micropush.bench.baselines import (
    page_hinkley_factory,
    page_hinkley_set,
    river_installed,
)
from micropush.bench.traces import (
    CONDITIONS,
    Condition,
    RunTrace,
    free_air_experiment,
    traces_for,
)
from micropush.errors import ConfigError, Issue
from micropush.events import SIGNAL_EVENTS
from micropush.resources import DEFAULT_PROFILE
from micropush.signals.build import guard_bank
from micropush.signals.detectors import CusumDetector, LevelDetector, RatioDetector
from micropush.signals.replay import replay

__all__ = [
    "ALPHAS",
    "DELTAS",
    "EVENTS",
    "SCORING_SEED",
    "TARGETS",
    "THRESHOLDS",
    "TUNING_SEEDS",
    "BankSet",
    "OfflineSet",
    "Score",
    "bench_detectors",
    "detector_sets",
    "false_alarm_upper95",
    "format_page_hinkley",
    "format_report",
    "margin_bound",
    "offset_hidden_losses",
    "physical_bounds",
    "release_bound",
    "score",
    "tune_page_hinkley",
    "window",
]

#: Seed ranges (first, last) the shipped settings were chosen on: every setting on the
#: first, the envelope's stick-slip rhythm and plateau rules on the second, the tare's
#: noise floor and the envelope's spread net of the noise on the second and third; the
#: bench scores from SCORING_SEED on.
TUNING_SEEDS = ((0, 19), (1000, 1039), (2000, 2039))
SCORING_SEED = 4000
PAPER, BEST = "paper_ratio", "micropush"
EVENTS = SIGNAL_EVENTS
BEFORE_S = 2e-3
#: The stretch of push whose highest force the local obstacle bound starts from, m.
LOCAL_TRAVEL = 20e-6
WITHIN_S = 0.1

#: What micropush's detectors must reach in every condition of the grid: detection rate
#: and false alarms per armed minute.
TARGETS: dict[str, tuple[float, float]] = {
    "contact": (0.995, 0.1),
    "obstacle": (0.995, 0.1),
    "loss_of_object": (0.99, 0.2),
    "break_away": (0.99, 0.2),
}


def window(trace: RunTrace, event: str) -> tuple[float, float] | None:
    """When a runtime would wait for ``event`` in this trace (s), or None; a run that a
    safety event ended waits no more after it."""
    span = _window(trace, event)
    if span is None or trace.ended is None:
        return span
    return (span[0], min(span[1], trace.ended)) if trace.ended > span[0] else None


def _window(trace: RunTrace, event: str) -> tuple[float, float] | None:
    if trace.scene == "free_air":
        if event != "contact" or "leg_0" not in trace.windows:
            return None
        return (trace.window_times("leg_0")[0], float(trace.t[-1]))
    push = trace.windows.get("push")
    if push is None:
        return None
    start, end = trace.window_times("push")
    touch = trace.truth["contact"][0] if trace.truth["contact"] else None
    if event == "contact":
        return (start, (touch + WITHIN_S) if touch is not None else end)
    if touch is None:
        return None
    if event == "obstacle":
        return (touch, end)
    return (touch, float(trace.t[-1]))


class BankSet:
    """The profile's own detectors, replayed with each run's marks."""

    def __init__(self, detectors: dict[str, Any], profile: Any) -> None:
        self.detectors = detectors
        self.profile = profile
        self.events = sorted({spec.event for spec in detectors.values()})
        self._cache: dict[int, tuple[RunTrace, list[Any]]] = {}

    def found(self, trace: RunTrace, event: str, lo: float, hi: float) -> list[float]:
        key = id(trace)
        # the trace is kept with its events: an id is unique only while its object lives
        if key not in self._cache or self._cache[key][0] is not trace:
            bank = guard_bank(
                self.detectors,
                float(self.profile.sample_rate),
                force_limit=trace.force_limit,
                fault_stall=self.profile.runtime.fault_stall,
                baseline=self.profile.baseline,
                sensor=trace.facts,
            )
            self._cache[key] = (trace, replay(bank, trace.t, trace.force, trace.marks)[0])
        return [e.t for e in self._cache[key][1] if e.type == event and lo <= e.t <= hi]


class OfflineSet:
    """Baseline detectors, one factory per event, run afresh over each window."""

    def __init__(self, factories: dict[str, Callable[[], Any]]) -> None:
        self.factories = factories
        self.events = list(factories)

    def found(self, trace: RunTrace, event: str, lo: float, hi: float) -> list[float]:
        sel = (trace.t >= lo) & (trace.t <= hi)
        return [e.t for e in self.factories[event]().detect(trace.t[sel], trace.zeroed[sel])]


def detector_sets(profile: Any) -> dict[str, Any]:
    """Each named set with one fixed setting. ``micropush`` is the profile's own."""
    fs = float(profile.sample_rate)
    sets: dict[str, Any] = {
        "paper_ratio": OfflineSet(
            {
                "contact": lambda: RatioDetector(
                    "paper", "contact", fs, ratio=2.0, floor=0.3e-6, arm_after=0.0
                ),
                "obstacle": lambda: RatioDetector(
                    "paper", "obstacle", fs, ratio=2.0, floor=0.3e-6, arm_after=0.15
                ),
                "loss_of_object": lambda: RatioDetector(
                    "paper",
                    "loss_of_object",
                    fs,
                    ratio=4.0,
                    floor=0.3e-6,
                    direction="falling",
                    arm_after=0.15,
                ),
            }
        ),
        "fixed_threshold": OfflineSet(
            {
                "contact": lambda: LevelDetector(
                    "fixed", "contact", fs, k_sigma=0.0, floor=0.5e-6, hold_travel=0.0
                ),
                "obstacle": lambda: LevelDetector(
                    "fixed", "obstacle", fs, k_sigma=0.0, floor=10e-6, hold_travel=0.0
                ),
                "loss_of_object": lambda: LevelDetector(
                    "fixed",
                    "loss_of_object",
                    fs,
                    k_sigma=0.0,
                    floor=0.4e-6,
                    direction="falling",
                    hold=2e-3,
                    hold_travel=0.0,
                ),
            }
        ),
        "cusum": OfflineSet(
            {
                "obstacle": lambda: CusumDetector("cusum", "obstacle", fs, arm_after=0.15),
                "loss_of_object": lambda: CusumDetector(
                    "cusum",
                    "loss_of_object",
                    fs,
                    drift=0.7,
                    limit=5.0,
                    direction="falling",
                    arm_after=0.15,
                ),
            }
        ),
    }
    ph = page_hinkley_set(fs)
    if ph is not None:
        sets["page_hinkley"] = OfflineSet(ph)
    sets["micropush"] = BankSet(dict(profile.detectors), profile)
    return sets


@dataclass
class Score:
    """Counts and delays of one detector on one event type."""

    truths: int = 0
    hits: int = 0
    false_alarms: int = 0
    minutes: float = 0.0
    delays_ms: list[float] = field(default_factory=list)

    def figures(self) -> dict[str, float]:
        d = np.array(self.delays_ms) if self.delays_ms else np.array([math.nan])
        return {
            "detection_rate": self.hits / self.truths if self.truths else math.nan,
            "false_alarms_per_min": self.false_alarms / self.minutes if self.minutes else math.nan,
            "delay_ms_median": float(np.median(d)),
            "delay_ms_p95": float(np.percentile(d, 95)),
        }

    def counts(self) -> dict[str, float]:
        return {
            "truths": self.truths,
            "hits": self.hits,
            "false_alarms": self.false_alarms,
            "armed_minutes": self.minutes,
        }


def score(traces: Iterable[RunTrace], detectors: Any, event: str) -> Score:
    """Hits, misses, false alarms and delays of one set on one event over the traces.

    Detections are taken in order, each a hit of every true event whose interval holds
    it (the delay counted from the earliest), or a false alarm. The first hit ends the
    trace's scoring, as it would end the move that waits for the event: what comes
    after it no runtime would see.
    """
    s = Score()
    for trace in traces:
        _score_trace(trace, detectors, event, s)
    return s


def _score_trace(
    trace: RunTrace, detectors: Any, event: str, s: Score
) -> tuple[list[float], list[float]]:
    """Add one trace's figures to ``s``; returns the true event times it missed and the
    times of its false alarms."""
    win = window(trace, event)
    if win is None:
        return [], []
    lo, hi = win
    found = sorted(detectors.found(trace, event, lo, hi))
    truths = [tt for tt in trace.truth[event] if lo - BEFORE_S <= tt <= hi]
    due = trace.loss_from if event == "loss_of_object" else trace.truth[event]
    due = [e for tt, e in zip(trace.truth[event], due, strict=True) if tt in truths]
    spans = [
        (min(tt - BEFORE_S, te), tt + WITHIN_S, tt) for tt, te in zip(truths, due, strict=True)
    ]
    end = hi
    pending = list(spans)
    unclear = trace.ignore.get(event, [])
    answered: list[float] = []
    false: list[float] = []
    for td in found:
        pending = [sp for sp in pending if sp[1] >= td]
        hit = next((sp for sp in pending if sp[0] <= td <= sp[1]), None)
        if hit is None:
            if not any(lo_ <= td <= hi_ for lo_, hi_ in unclear):
                s.false_alarms += 1
                false.append(td)
            continue
        # every pending true event the detection is within reach of is answered by
        # it: the move ends once; the delay is the earliest's
        answered = [sp[2] for sp in pending if sp[0] <= td <= sp[1]]
        s.hits += len(answered)
        s.delays_ms.append((td - hit[2]) * 1e3)
        end = td
        break
    counted = [sp[2] for sp in spans if sp[0] <= end]
    s.truths += len(counted)
    s.minutes += max(0.0, end - lo) / 60.0
    return [tt for tt in counted if tt not in answered], false


def physical_bounds(traces: Sequence[RunTrace]) -> dict[str, list[float]]:
    """Per-event bounds (ms) from the noise-free force (see the module docstring)."""
    out: dict[str, list[float]] = {"contact": [], "obstacle": [], "obstacle_local": []}
    quiet = [tr.zeroed[: tr.windows["push"][0]] for tr in traces if "push" in tr.windows]
    if not quiet:
        return out
    level_c = float(np.percentile(np.abs(np.concatenate(quiet)), 99.99))
    free = [
        tr.force_true[(tr.t >= tr.truth["contact"][0]) & (tr.t <= tr.window_times("push")[1])]
        for tr in traces
        if tr.scene == "free" and tr.truth["contact"] and "push" in tr.windows
    ]
    level_o = float(np.percentile(np.concatenate(free), 99.99)) if free else math.inf
    for tr in traces:
        for tc in tr.truth["contact"]:
            k = np.flatnonzero((tr.t >= tc) & (tr.force_true >= level_c))
            if len(k):
                out["contact"].append((tr.t[k[0]] - tc) * 1e3)
        for to in tr.truth["obstacle"]:
            k = np.flatnonzero((tr.t >= to) & (tr.force_true >= level_o))
            if len(k):
                out["obstacle"].append((tr.t[k[0]] - to) * 1e3)
            local = _local_bound(tr, to)
            if local is not None:
                out["obstacle_local"].append(local)
    return out


def _local_bound(tr: RunTrace, to: float) -> float | None:
    """How long after ``to`` (ms) the noise-free force first exceeds the highest force of
    the LOCAL_TRAVEL of the same push before it; None if it never does before the run
    ends."""
    i0 = int(np.searchsorted(tr.t, to))
    if i0 >= len(tr.t):
        return None
    before = (tr.travel >= tr.travel[i0] - LOCAL_TRAVEL) & (tr.t < to)
    if not np.any(before):
        return None
    peak = float(np.max(tr.force_true[before]))
    k = np.flatnonzero(tr.force_true[i0:] > peak)
    return float(tr.t[i0 + k[0]] - to) * 1e3 if len(k) else None


def _range_max(x: np.ndarray) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """A query of the maxima of ``x`` over index ranges [lo, hi) (hi > lo), by a sparse
    table."""
    levels = [x]
    while 2 ** len(levels) <= len(x):
        prev, half = levels[-1], 2 ** (len(levels) - 1)
        levels.append(np.maximum(prev[:-half], prev[half:]))

    def query(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        k = np.floor(np.log2(hi - lo)).astype(int)
        out = np.empty(len(lo))
        for lev in np.unique(k):
            sel = k == lev
            tab = levels[lev]
            out[sel] = np.maximum(tab[lo[sel]], tab[hi[sel] - 2**lev])
        return out

    return query


def margin_bound(traces: Sequence[RunTrace]) -> dict[str, float]:
    """The fewest pushes that any one margin over the push's own recent peaks misjudges,
    noise-free.

    The reference at a sample is the highest true force of the LOCAL_TRAVEL of travel
    before the stick under way began (the last fall of the force). A free push whose
    force passes ``m`` x its reference somewhere at least LOCAL_TRAVEL after the touch
    gives a false obstacle at margin ``m``; a push into the reference whose force stays
    within ``m`` x the highest force of the LOCAL_TRAVEL before the obstacle for the
    WITHIN_S after it (or until its run ends) misses it. Returns the fewest errors over
    all margins (``errors``), of how many pushes (``pushes``), and that margin."""
    free: list[float] = []
    blocked: list[float] = []
    for tr in traces:
        if not tr.truth["contact"] or "push" not in tr.windows:
            continue
        f, x = tr.force_true, tr.travel
        i_touch = int(np.searchsorted(tr.t, tr.truth["contact"][0]))
        if tr.scene == "free":
            hi = int(np.searchsorted(tr.t, tr.window_times("push")[1]))
            falls = np.flatnonzero(np.diff(f[: hi + 1]) < -1e-9) + 1
            idx = np.arange(i_touch, hi)
            if len(falls) == 0 or len(idx) == 0:
                continue
            k = np.searchsorted(falls, idx, side="right") - 1
            ok = k >= 0
            start = falls[np.maximum(k, 0)]
            lo = np.searchsorted(x, x[start] - LOCAL_TRAVEL)
            ok &= (lo >= i_touch) & (start > lo)
            if not np.any(ok):
                continue
            ref = _range_max(f)(lo[ok], start[ok])
            free.append(float(np.max(f[idx[ok]] / np.maximum(ref, 1e-12))))
        elif tr.scene == "obstacle":
            for to in tr.truth["obstacle"]:
                i0 = int(np.searchsorted(tr.t, to))
                before = (x >= x[min(i0, len(x) - 1)] - LOCAL_TRAVEL) & (tr.t < to)
                if not np.any(before):
                    continue
                end = min(to + WITHIN_S, tr.ended if tr.ended is not None else tr.t[-1])
                i1 = max(int(np.searchsorted(tr.t, end, side="right")), i0 + 1)
                blocked.append(float(np.max(f[i0:i1]) / np.max(f[before])))
    if not free or not blocked:
        return {"errors": math.nan, "pushes": len(free) + len(blocked), "margin": math.nan}
    e, n = np.sort(free), np.sort(blocked)
    margins = np.concatenate([e, n, [1.0]])
    # margin m: false obstacles where e > m, misses where n <= m
    errors = (len(e) - np.searchsorted(e, margins, side="right")) + np.searchsorted(
        n, margins, side="right"
    )
    best = int(np.argmin(errors))
    return {"errors": int(errors[best]), "pushes": len(e) + len(n), "margin": float(margins[best])}


def offset_hidden_losses(
    traces: Sequence[RunTrace], detectors: Any, k_zero: float
) -> dict[str, float]:
    """How many of the losses of the object that ``detectors`` miss, and of their false
    losses (as :func:`score` counts them), came where the reading was off the true force
    by more than a rig can allow for. In contact nothing can see the zero: a lost part
    reads as the reading's offset (the zero's drift, or a tip still settling after it
    let go), and a light push through a zero that drifted down reads as none. The
    offset (the reading less the true force, over 20 ms: from when a missed loss became
    due, or before a false one) is too far when it exceeds ``k_zero`` times the stated
    drift over the time in contact (a loss detector's allowance at ``k_zero`` sigma; a
    wider one takes the dips of the pushing force for losses) plus twice the stated
    noise of a 20 ms mean: up, for a miss; either way, for a false loss. Returns
    ``missed`` and ``false``, and how many of each came through such an offset
    (``missed_offset``, ``false_offset``), and ``k_zero``."""
    out = {"missed": 0, "missed_offset": 0, "false": 0, "false_offset": 0}
    for tr in traces:
        missed, false = _score_trace(tr, detectors, "loss_of_object", Score())
        n = max(1, round(20e-3 / float(tr.t[1] - tr.t[0])))

        def error(k: int, tr: RunTrace = tr, n: int = n) -> tuple[float, float]:
            """The reading's offset near sample k and what may be allowed for it (N):
            the drift allowance plus twice the noise of an n-sample mean."""
            span = slice(max(0, min(k, len(tr.t) - n)), min(len(tr.t), max(k, 0) + n))
            e = float(np.mean(tr.zeroed[span] - tr.force_true[span]))
            in_contact = max(0.0, float(tr.t[min(k, len(tr.t) - 1)]) - tr.truth["contact"][0])
            drift = k_zero * tr.facts.drift_N_per_sqrt_s * math.sqrt(in_contact)
            return e, drift + 2.0 * tr.facts.noise_rms_N / math.sqrt(n)

        for tt in missed:
            due = tr.loss_from[tr.truth["loss_of_object"].index(tt)]
            e, allowed = error(int(np.searchsorted(tr.t, due)))
            out["missed"] += 1
            out["missed_offset"] += e > allowed
        for td in false:
            e, allowed = error(int(np.searchsorted(tr.t, td)) - n)
            out["false"] += 1
            out["false_offset"] += abs(e) > allowed
    return {**out, "k_zero": k_zero}


def _throughput(profile: Any, n: int = 1_000_000, block: int = 500) -> dict[str, float]:
    """Samples per second of the profile's whole detector bank: over one array, in
    500-sample blocks, and one sample per call."""
    fs = float(profile.sample_rate)

    def bank() -> Any:
        b = guard_bank(
            dict(profile.detectors),
            fs,
            force_limit=20e-6,
            fault_stall=profile.runtime.fault_stall,
            baseline=profile.baseline,
            sensor=profile.sensor_facts(),
        )
        b.tare(0.0, 0.05e-6)
        b.new_move(1.6e-3, 0.2e-3)
        return b

    rng = np.random.default_rng(0)
    t = np.arange(n) * (1 / fs)
    x = 2e-6 + 0.5e-6 * rng.standard_normal(n)
    bank().scan(t[:1000], x[:1000])
    b = bank()
    t0 = time.perf_counter()
    b.scan(t, x)
    whole = n / (time.perf_counter() - t0)
    b = bank()
    t0 = time.perf_counter()
    for s in range(0, n, block):
        b.scan(t[s : s + block], x[s : s + block])
    blocks = n / (time.perf_counter() - t0)
    b = bank()
    m = 20_000
    t0 = time.perf_counter()
    for i in range(m):
        b.scan(t[i : i + 1], x[i : i + 1])
    single = m / (time.perf_counter() - t0)
    return {"array": whole, "blocks": blocks, "per_sample_call": single}


def _evaluate(traces: list[RunTrace], sets: dict[str, Any]) -> dict[str, Any]:
    results: dict[str, dict[str, dict[str, float]]] = {}
    counts: dict[str, dict[str, dict[str, float]]] = {}
    for name, dset in sets.items():
        for event in dset.events:
            s = score(traces, dset, event)
            results.setdefault(name, {})[event] = s.figures()
            counts.setdefault(name, {})[event] = s.counts()
    return {"detectors": results, "counts": counts}


def _miss(event: str, f: dict[str, float]) -> float:
    """How far figures ``f`` fall short of the event's targets (0: they meet them)."""
    target_rate, target_fa = TARGETS[event]
    return max(0.0, target_rate - f["detection_rate"]) * 100 + max(
        0.0, f["false_alarms_per_min"] - target_fa
    )


def _worst(per: dict[str, dict[str, Any]], best: str) -> dict[str, dict[str, Any]]:
    """For each event, the best set's worst figures over the conditions, and the
    condition that misses the targets most (else the one with the lowest rate)."""
    out: dict[str, dict[str, Any]] = {}
    for event in EVENTS:
        rows = [
            (name, r["detectors"][best][event])
            for name, r in per.items()
            if event in r["detectors"].get(best, {})
        ]
        rows = [(n, f) for n, f in rows if not math.isnan(f["detection_rate"])]
        if not rows:
            continue
        worst_name, _ = max(rows, key=lambda it: (_miss(event, it[1]), -it[1]["detection_rate"]))
        out[event] = {
            "detection_rate": min(f["detection_rate"] for _, f in rows),
            "false_alarms_per_min": max(f["false_alarms_per_min"] for _, f in rows),
            "delay_ms_p95": max(f["delay_ms_p95"] for _, f in rows),
            "condition": worst_name,
        }
    return out


def _vs_paper(detectors: dict[str, dict[str, dict[str, float]]]) -> float:
    """micropush's obstacle delay p95 over the paper detector's, where the paper
    detector finds at least 90 % (else NaN)."""
    paper = detectors.get(PAPER, {}).get("obstacle")
    own = detectors.get(BEST, {}).get("obstacle")
    if not paper or not own or not paper["detection_rate"] >= 0.9:
        return math.nan
    return own["delay_ms_p95"] / paper["delay_ms_p95"]


def bench_detectors(
    conditions: Sequence[Condition] | None = None,
    seeds: int = 50,
    first_seed: int = SCORING_SEED,
    free_air_s: float = 600.0,
    profile: Any = None,
    cache: Path | None = None,
    jobs: int = 1,
    throughput: bool = True,
) -> dict[str, Any]:
    """Every detector set over ``conditions`` (default: the default condition alone),
    with ``seeds`` free and obstacle runs each and ``free_air_s`` of free air; returns
    the figures (see the module docstring)."""
    chosen = list(conditions) if conditions is not None else [CONDITIONS["default"]]
    if not chosen:
        raise ConfigError(Issue("command line", 0, 0, "--conditions", "expected at least one"))
    if seeds < 1:
        raise ConfigError(Issue("command line", 0, 0, "--seeds", "expected at least 1 seed"))
    if free_air_s > 0:
        for cond in chosen:
            free_air_experiment(cond, first_seed, free_air_s)
    profile = profile or _default_profile()
    per: dict[str, dict[str, Any]] = {}
    for cond in chosen:
        traces = traces_for(
            profile,
            cond,
            range(first_seed, first_seed + seeds),
            free_air_s=free_air_s,
            cache=cache,
            jobs=jobs,
        )
        sets = detector_sets(profile)
        r = _evaluate(traces, sets)
        bounds = physical_bounds(traces)
        r["bound_ms"] = {
            e: float(np.percentile(v, 95)) if v else math.nan for e, v in bounds.items()
        }
        r["margin_bound"] = margin_bound(traces)
        r["offset_hidden_losses"] = offset_hidden_losses(traces, sets[BEST], _loss_k_zero(profile))
        own = r["counts"][BEST]["loss_of_object"]
        misjudged = own["hits"] < own["truths"] or own["false_alarms"] > 0
        r["release_bound"] = release_bound(traces) if misjudged else None
        r["aborted"] = sum(1 for tr in traces if tr.status == "aborted")
        r["traces"] = len(traces)
        r["truth_events"] = {e: sum(len(tr.truth[e]) for tr in traces) for e in EVENTS}
        r["obstacle_p95_vs_paper"] = _vs_paper(r["detectors"])
        per[cond.name] = r
    out: dict[str, Any] = {
        "paper": PAPER,
        "best": BEST,
        "seeds": [first_seed, first_seed + seeds - 1],
        "tuning_seeds": [list(r) for r in TUNING_SEEDS],
        "conditions": {n: r["detectors"] for n, r in per.items()},
        "counts": {n: r["counts"] for n, r in per.items()},
        "details": {
            n: {
                k: r[k]
                for k in (
                    "bound_ms",
                    "margin_bound",
                    "offset_hidden_losses",
                    "release_bound",
                    "aborted",
                    "traces",
                    "truth_events",
                    "obstacle_p95_vs_paper",
                )
            }
            for n, r in per.items()
        },
        "worst": _worst(per, BEST),
    }
    if not river_installed():
        out["left_out"] = ["page_hinkley: river is not installed (pip install 'micropush[bench]')"]
    if throughput:
        out["throughput_samples_per_s"] = _throughput(profile)
    return out


class _Fires:
    """A detector set that found the given times in each trace (by its id)."""

    def __init__(self, times: dict[int, list[float]]) -> None:
        self.times = times

    def found(self, trace: RunTrace, event: str, lo: float, hi: float) -> list[float]:
        return [t for t in self.times.get(id(trace), []) if lo <= t <= hi]


def _release_fires(
    t: np.ndarray, reading: np.ndarray, level: np.ndarray, travel: np.ndarray, hold: float
) -> list[float]:
    """When a noise-free release rule fires over the samples given (in contact at the
    first): a loss once ``reading`` has stayed below ``level`` for ``hold`` of travel,
    in contact again once it passes twice the level."""
    below = reading < level
    fires: list[float] = []
    i, n = 0, len(t)
    while i < n:
        runs = np.flatnonzero(below[i:])
        if not len(runs):
            break
        start = i + int(runs[0])
        ends = np.flatnonzero(~below[start:])
        end = start + int(ends[0]) if len(ends) else n
        reach = int(np.searchsorted(travel, travel[start] + hold))
        if reach >= end:
            i = end
            continue
        fires.append(float(t[reach]))
        back = np.flatnonzero(reading[reach:] > 2.0 * level[reach:])
        if not len(back):
            break
        i = reach + int(back[0])
    return fires


def release_bound(traces: Sequence[RunTrace]) -> dict[str, float]:
    """The fewest pushes that any one release rule misjudges as :func:`score` judges
    losses of the object, noise-free: a loss when the reading (the true force plus the
    reading's own offset, a 20 ms running median of the reading less the true force:
    the zero's drift, a tip still settling) has stayed below ``level`` + ``k`` x the
    stated drift x sqrt(time in contact) for ``hold`` of travel, and in contact again
    above twice that. Over levels of 0-1 uN (by 0.05 uN), ``k`` of 0-3 and holds of
    0.5-3 um. A
    push is misjudged by a missed loss or any false one. Returns the fewest errors
    (``errors``), of how many pushes (``pushes``), and the rule (``level_uN``, ``k``,
    ``hold_um``)."""
    from scipy.ndimage import median_filter

    prepared = []
    for tr in traces:
        win = window(tr, "loss_of_object")
        if win is None or not tr.truth["contact"]:
            continue
        n = max(1, round(20e-3 / float(tr.t[1] - tr.t[0])))
        offset = median_filter(tr.zeroed - tr.force_true, size=n, mode="nearest")
        sel = np.flatnonzero((tr.t >= win[0]) & (tr.t <= win[1]))
        in_contact = np.sqrt(np.clip(tr.t[sel] - tr.truth["contact"][0], 0.0, None))
        prepared.append((tr, tr.t[sel], (tr.force_true + offset)[sel], tr.travel[sel], in_contact))
    best = {"errors": math.nan, "pushes": len(prepared), "level_uN": math.nan}
    best.update(k=math.nan, hold_um=math.nan)
    for hold in (0.5e-6, 1.5e-6, 3e-6):
        for k in (0.0, 1.0, 2.0, 3.0):
            for level in np.linspace(0.0, 1e-6, 21):
                fires = {}
                for tr, t, reading, travel, root in prepared:
                    lv = level + k * tr.facts.drift_N_per_sqrt_s * root
                    fires[id(tr)] = _release_fires(t, reading, lv, travel, hold)
                found = _Fires(fires)
                errors = 0
                for tr, *_ in prepared:
                    missed, false = _score_trace(tr, found, "loss_of_object", Score())
                    errors += bool(missed or false)
                if math.isnan(best["errors"]) or errors < best["errors"]:
                    best = {"errors": errors, "pushes": len(prepared), "level_uN": level * 1e6}
                    best.update(k=k, hold_um=hold * 1e6)
    return best


def _loss_k_zero(profile: Any) -> float:
    """The drift allowance (sigma) of the profile's loss detector (2 without one)."""
    for spec in profile.detectors.values():
        if spec.event == "loss_of_object" and hasattr(spec, "k_zero"):
            return float(spec.k_zero)
    return 2.0


def _default_profile() -> Any:
    from micropush.loader import resolve_profile

    return resolve_profile(DEFAULT_PROFILE)


def false_alarm_upper95(count: int, minutes: float) -> float:
    """One-sided 95 % upper limit (per min) of a Poisson rate seen ``count`` times."""
    if minutes <= 0:
        return math.nan
    return float(chi2.ppf(0.95, 2 * (count + 1)) / 2.0 / minutes)


def _rows(
    detectors: dict[str, dict[str, dict[str, float]]],
    counts: dict[str, dict[str, dict[str, float]]],
) -> list[str]:
    lines = [
        f"{'detector':<16} {'event':<15} {'rate':>7} {'FA/min':>7} {'FA 95%':>7} "
        f"{'armed':>6} {'med ms':>7} {'p95 ms':>7}"
    ]
    for name, events in detectors.items():
        for event, f in events.items():
            c = counts[name][event]
            upper = false_alarm_upper95(int(c["false_alarms"]), c["armed_minutes"])
            lines.append(
                f"{name:<16} {event:<15} {f['detection_rate']:7.4f} "
                f"{f['false_alarms_per_min']:7.3f} {upper:7.3f} {c['armed_minutes']:6.1f} "
                f"{f['delay_ms_median']:7.2f} {f['delay_ms_p95']:7.2f}"
            )
    return lines


def _margin_line(mb: dict[str, float] | None) -> str:
    if not mb or not math.isfinite(mb["errors"]):
        return ""
    return (
        f"; margin bound: the best one margin over the push's own peaks "
        f"(x{mb['margin']:.3f}) misjudges {mb['errors']} of {mb['pushes']} pushes"
    )


def _hidden_line(h: dict[str, float] | None) -> str:
    if not h or not (h["missed"] or h["false"]):
        return ""
    return (
        f"; read through an offset past {h['k_zero']:g} sigma of the stated drift: "
        f"{h['missed_offset']} of {h['missed']} missed losses, {h['false_offset']} of "
        f"{h['false']} false ones"
    )


def _release_line(rb: dict[str, float] | None) -> str:
    if not rb or not math.isfinite(rb["errors"]):
        return ""
    return (
        f"; release bound: the best one release rule (below {rb['level_uN']:.2f} uN + "
        f"{rb['k']:g} drift sigma for {rb['hold_um']:g} um) misjudges {rb['errors']} of "
        f"{rb['pushes']} pushes"
    )


def format_report(report: dict[str, Any]) -> str:
    """Per condition every set's figures, then micropush's worst over the conditions
    and its bank's throughput."""
    best = report["best"]
    lines = [
        f"seeds {report['seeds'][0]}-{report['seeds'][1]} per condition "
        "(settings chosen on seeds "
        + " and ".join(f"{a}-{b}" for a, b in report["tuning_seeds"])
        + ")"
    ]
    for name, detectors in report["conditions"].items():
        d = report["details"][name]
        ratio = d["obstacle_p95_vs_paper"]
        lines.append(
            f"-- {name}: {d['traces']} runs, {d['aborted']} ended by the force limit; "
            "level bound p95 (ms): "
            + ", ".join(f"{k} {v:.2f}" for k, v in d["bound_ms"].items())
            + (f"; obstacle p95 {ratio:.2f} x the paper's" if math.isfinite(ratio) else "")
            + _margin_line(d.get("margin_bound"))
            + _hidden_line(d.get("offset_hidden_losses"))
            + _release_line(d.get("release_bound"))
        )
        lines += _rows(detectors, report["counts"][name])
    lines.append(
        "FA 95%: one-sided 95 % upper confidence limit of the false-alarm rate (Poisson), "
        "per minute armed; armed: minutes"
    )
    lines.append(f"worst of {best} over the conditions:")
    for event, w in report["worst"].items():
        lines.append(
            f"  {event:<15} rate {w['detection_rate']:.4f}  FA/min "
            f"{w['false_alarms_per_min']:.3f}  p95 {w['delay_ms_p95']:.2f} ms  "
            f"(worst condition: {w['condition']})"
        )
    lines += [f"left out: {why}" for why in report.get("left_out", [])]
    tp = report.get("throughput_samples_per_s")
    if tp:
        lines.append(
            f"{best} bank: {tp['array']:.3g} samples/s over an array, {tp['blocks']:.3g} in "
            f"500-sample blocks, {tp['per_sample_call']:.3g} one sample per call"
        )
    return "\n".join(lines)


#: The grid :func:`tune_page_hinkley` searches: delta and threshold in µN, alpha.
DELTAS = (0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0)
THRESHOLDS = (0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0)
ALPHAS = (0.999, 0.9999)
_MODES = {"contact": "up", "obstacle": "up", "loss_of_object": "down"}


def tune_page_hinkley(traces: Sequence[Any]) -> dict[str, tuple[str, float, float, float]]:
    """The Page-Hinkley settings per event that a lab would pick on ``traces``: the
    fewest errors (misses plus false alarms), then the fewest false alarms, then the
    shortest delay p95."""
    out: dict[str, tuple[str, float, float, float]] = {}
    for event, mode in _MODES.items():
        best: tuple[tuple[float, float, float], tuple[str, float, float, float]] | None = None
        for delta in DELTAS:
            for threshold in THRESHOLDS:
                for alpha in ALPHAS:
                    setting = (mode, delta, threshold, alpha)
                    s = score(
                        traces,
                        OfflineSet({event: page_hinkley_factory(event, setting)}),
                        event,
                    )
                    p95 = s.figures()["delay_ms_p95"]
                    key = (
                        float(s.false_alarms + s.truths - s.hits),
                        float(s.false_alarms),
                        p95 if math.isfinite(p95) else math.inf,
                    )
                    if best is None or key < best[0]:
                        best = (key, setting)
        assert best is not None
        out[event] = best[1]
    return out


def format_page_hinkley(chosen: dict[str, tuple[str, float, float, float]]) -> str:
    """The Page-Hinkley settings :func:`tune_page_hinkley` chose, one line per event."""
    return "\n".join(
        f"{event}: mode {s[0]}, delta {s[1]:g} uN, threshold {s[2]:g} uN, alpha {s[3]:g}"
        for event, s in chosen.items()
    )
