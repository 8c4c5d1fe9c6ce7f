"""Labelled force traces for the detector benches, made by the runtime itself.

Every trace is a real run of the runtime on the simulated profile (``run_experiment``),
with its force limit and its faults in force, recorded to a run directory and read back:
what the rig measured (force, stage, the runtime's zero), the marks a replay needs (each
tare's offset and noise, each move's force rate) and, for scoring only, the simulator's
truth. The moves are not guarded by any detector under test: a push runs its whole
distance unless the force limit ends the run, as it would on a rig.

Scenes (the block of ``Condition.size`` pushed at ``Condition.offset`` from its middle):

``free``
    tare, position 50 µm before the near edge, tare, push 300 µm along +y (through the
    touch, the break-away and the stick-slip), then slide 320 µm sideways until the tip
    leaves over the corner (loss of the object), and rest.
``obstacle``
    the same push towards a movable reference part 60–160 µm beyond the far edge, on for
    60 µm after the block would meet it (the force limit usually ends it earlier).
``free_air``
    moves back and forth far from the part at the condition's speed for a long time:
    every contact event is a false alarm.

A :class:`Condition` sets one operating point: speed, cantilever, sensor noise and drift,
friction, part size and weight, contact offset.
"""

from __future__ import annotations

import hashlib
import json
import math
import pickle
import tempfile
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.signal import lfilter

from micropush.errors import ConfigError, Issue
from micropush.events import SAFETY_EVENTS, SIGNAL_EVENTS
from micropush.facts import SensorFacts
from micropush.signals.replay import Mark, marks_from_records
from micropush.spec.machine import MAX_STATES

__all__ = [
    "CONDITIONS",
    "DEFAULT",
    "Condition",
    "RunTrace",
    "condition",
    "free_air_experiment",
    "free_air_trace",
    "run_trace",
    "traces_for",
]

#: A separation the stage closes within this much travel is part of a slip, not a loss.
LOSS_TRAVEL = 2e-6
#: A force below this pushes no part of the grid: the tip has lost it, N.
LOSS_FLOOR = 0.05e-6
REFERENCE_SIDE = 530e-6  # the reference hexagon of the pushing paper, sec. 4.3
#: The part's support set in every bench run: one fixed set, so that the runs differ by
#: the condition and the seed's friction field, start gap and noise.
FIXED_SUPPORTS_SEED = 7


@dataclass(frozen=True)
class Condition:
    """One operating point of the detector benches.

    Attributes:
        name: how reports call it.
        speed: approach and push speed, m/s.
        stiffness: the cantilever's stiffness along its sensitive direction, N/m.
        noise: the sensor's RMS noise, times the profile's.
        drift: the sensor offset's random walk, times the profile's.
        friction: every kinetic friction coefficient of the scene, times its default.
        size: the pushed block's side, m (its weight and adhesion scale with its area).
        weight: the block's weight, times what its size gives.
        offset: where the tip touches the near edge, from its middle, m.
        force_limit: the run's force limit, N (None: the profile's).
    """

    name: str
    speed: float = 0.2e-3
    stiffness: float = 8.0
    noise: float = 1.0
    drift: float = 1.0
    friction: float = 1.0
    size: float = 500e-6
    weight: float = 1.0
    offset: float = 0.0
    force_limit: float | None = None

    def __post_init__(self) -> None:
        for name in ("speed", "stiffness", "noise", "drift", "friction", "size", "weight"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(
                    Issue(
                        "<condition>",
                        1,
                        1,
                        f"{self.name}.{name}",
                        f"expected a finite value > 0, got {value!r}",
                    )
                )


DEFAULT = Condition("default")

#: The grid of ``micropush bench detectors --conditions``: one factor at a time, then
#: some combined.
CONDITIONS: dict[str, Condition] = {
    c.name: c
    for c in (
        DEFAULT,
        Condition("speed_0.05", speed=0.05e-3),
        Condition("speed_0.5", speed=0.5e-3),
        Condition("speed_1", speed=1e-3),
        Condition("stiffness_2", stiffness=2.0),
        Condition("stiffness_32", stiffness=32.0),
        Condition("noise_3", noise=3.0),
        Condition("noise_10", noise=10.0),
        Condition("drift_5", drift=5.0),
        Condition("friction_0.3", friction=0.3),
        Condition("friction_4", friction=4.0),
        Condition("part_300", size=300e-6),
        Condition("part_1000", size=1000e-6, force_limit=60e-6),
        Condition("weight_0.3", weight=0.3),
        Condition("weight_3", weight=3.0),
        Condition("offcentre_0.2", offset=0.2e-3),
        Condition("slow_soft", speed=0.05e-3, stiffness=2.0),
        Condition("fast_stiff", speed=1e-3, stiffness=32.0),
        Condition("noisy_drifting_slow", noise=3.0, drift=5.0, speed=0.05e-3),
        Condition("light_offcentre_slippery", weight=0.3, offset=0.2e-3, friction=0.3),
        Condition("sticky_heavy_stiff", friction=2.0, weight=3.0, stiffness=32.0),
    )
}


def _bad(field: str, message: str) -> ConfigError:
    return ConfigError(Issue("command line", 0, 0, field, message))


#: What a condition written out (``noise=3,speed=0.05 mm/s``) may set: factors are plain
#: numbers, the rest quantities with units.
_FACTORS = ("noise", "drift", "friction", "weight")
_QUANTITIES = {"speed": "velocity", "stiffness": "stiffness", "size": "length", "offset": "length"}


def condition(text: str) -> Condition:
    """The grid's condition called ``text``, or one written out as comma-separated
    ``factor=value`` pairs over the default (``noise=3,speed=0.05 mm/s``: factors
    noise, drift, friction and weight are plain numbers, speed, stiffness, size and
    offset quantities with units). A located error for an unknown name, factor or value.
    """
    from micropush.units import UnitError, parse_quantity

    text = text.strip()
    if "=" not in text:
        if text not in CONDITIONS:
            raise _bad(
                "--conditions",
                f"unknown condition {text!r}; the grid has: {', '.join(CONDITIONS)}"
                ", or write one out as factor=value,...",
            )
        return CONDITIONS[text]
    values: dict[str, float] = {}
    for pair in text.split(","):
        key, _, raw = (part.strip() for part in pair.partition("="))
        field = f"--conditions {key}"
        if key in _FACTORS:
            try:
                values[key] = float(raw)
            except ValueError:
                raise _bad(field, f"expected a number, got {raw!r}") from None
        elif key in _QUANTITIES:
            try:
                values[key] = parse_quantity(raw, _QUANTITIES[key])  # type: ignore[arg-type]  # each of _QUANTITIES is a dimension parse_quantity takes
            except UnitError as e:
                raise _bad(field, str(e)) from None
        else:
            known = ", ".join((*_FACTORS, *_QUANTITIES))
            raise _bad("--conditions", f"unknown factor {key!r}; expected one of {known}")
        if key != "offset" and not (math.isfinite(values[key]) and values[key] > 0):
            raise _bad(field, f"expected a value > 0, got {raw!r}")
    return Condition(text.replace(" ", ""), **values)


@dataclass
class RunTrace:
    """One labelled run (SI units; samples run-wide from 0).

    ``windows`` maps each move's state to its (first, last) sample; ``truth`` the true
    event times (s) by type, ``loss_from`` when each loss became due (s); ``travel`` the
    stage's true path length since the start (m); ``facts`` what the rig stated;
    ``ended`` when a safety event ended the run (s), if one did; ``flags`` the
    simulator's contact, slipping and obstacle flags per sample; ``ignore`` by event
    the spans (s) where no rig could tell whether it happened, whose detections count
    neither way.
    """

    condition: str
    seed: int
    scene: str
    t: np.ndarray
    force: np.ndarray
    zero: np.ndarray
    force_true: np.ndarray
    travel: np.ndarray
    marks: list[Mark]
    windows: dict[str, tuple[int, int]]
    truth: dict[str, list[float]]
    facts: SensorFacts
    loss_from: list[float] = field(default_factory=list)
    status: str = "succeeded"
    reason: str = ""
    ended: float | None = None
    flags: dict[str, np.ndarray] = field(default_factory=dict)
    ignore: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    speed: float = 0.2e-3
    force_limit: float = 20e-6

    @property
    def zeroed(self) -> np.ndarray:
        """The force as the runtime's detectors saw it (less the zero), N."""
        return self.force - self.zero

    def window_times(self, state: str) -> tuple[float, float]:
        lo, hi = self.windows[state]
        return float(self.t[lo]), float(self.t[hi])


# ---------------------------------------------------------------------------- scenes


def _q(value: float, unit: str, scale: float) -> str:
    return f"{value / scale:.12g} {unit}"


def _experiment(cond: Condition, scene: str, seed: int) -> dict[str, Any]:
    from micropush.spec.scene import FrictionSpec

    half = cond.size / 2
    area = (cond.size / 500e-6) ** 2
    friction = FrictionSpec()
    kinetic = friction.kinetic * cond.friction
    adhesion = friction.adhesion * area
    weight = 1.1e-6 * area * cond.weight
    shape = {"rectangle": {"width": _q(cond.size, "um", 1e-6), "height": _q(cond.size, "um", 1e-6)}}
    start_y = -half - 100e-6
    states: dict[str, Any] = {
        "tare": {"action": {"kind": "tare"}, "on": {"done": "position"}},
        "position": {
            "action": {"kind": "move", "distance": "50 um", "speed": "1 mm/s"},
            "on": {"done": "tare_again"},
        },
        "tare_again": {"action": {"kind": "tare"}, "on": {"done": "push"}},
    }
    objects: list[dict[str, Any]] = []
    speed = _q(cond.speed, "mm/s", 1e-3)
    if scene == "free":
        states["push"] = {
            "action": {"kind": "move", "distance": "300 um", "speed": speed},
            "on": {"done": "side"},
        }
        states["side"] = {
            "action": {"kind": "move", "distance": "320 um", "alpha": "90 deg", "speed": speed},
            "on": {"done": "rest"},
        }
        states["rest"] = {
            "action": {"kind": "wait", "duration": "100 ms"},
            "on": {"done": "succeeded"},
        }
    elif scene == "obstacle":
        gap = float(np.random.default_rng(seed + 1000).uniform(60e-6, 160e-6))
        apothem = REFERENCE_SIDE * math.sqrt(3) / 2
        objects.append(
            {
                "kind": "part",
                "name": "reference",
                "shape": {"regular": {"sides": 6, "side": _q(REFERENCE_SIDE, "um", 1e-6)}},
                "pose": {"x": "0 um", "y": _q(half + gap + apothem, "um", 1e-6), "theta": "0 deg"},
                "weight": "6.3 uN",
                "supports": {"model": "asperities", "count": 12, "seed": 11 + seed},
                "friction": {"kinetic": kinetic, "adhesion": "33 uN"},
            }
        )
        states["push"] = {
            "action": {
                "kind": "move",
                "distance": _q(50e-6 + gap + 60e-6, "um", 1e-6),
                "speed": speed,
            },
            "on": {"done": "succeeded"},
        }
    else:
        raise ValueError(f"unknown scene {scene!r}")
    out: dict[str, Any] = {
        "name": f"bench_{scene}",
        "seed": seed,
        "workpiece": {"shape": shape, "weight": _q(weight, "uN", 1e-6)},
        "scene": {
            "supports": {"seed": FIXED_SUPPORTS_SEED},
            "friction": {"kinetic": kinetic, "adhesion": _q(adhesion, "uN", 1e-6)},
            "objects": objects,
            "pusher_start": [_q(cond.offset, "um", 1e-6), _q(start_y, "um", 1e-6)],
        },
        "run": {"initial": "tare", "states": states},
    }
    if cond.force_limit is not None:
        out["limits"] = {"force": _q(cond.force_limit, "uN", 1e-6)}
    return out


def condition_profile(base: Any, cond: Condition) -> Any:
    """The profile ``base`` at the condition: its cantilever's stiffness, its sensor's
    noise and drift."""
    p = base.model_copy(deep=True)
    p.pusher.stiffness = cond.stiffness
    p.sensor.noise_rms *= cond.noise
    p.sensor.offset_drift *= cond.drift
    return p


def _run(
    experiment: dict[str, Any], profile: Any, seed: int, cond: Condition, scene: str
) -> RunTrace:
    from micropush.loader import resolve_macro
    from micropush.record import (
        read_events,
        read_signals,
        read_summary,
        read_truth,
    )
    from micropush.runtime.session import run_experiment
    from micropush.spec.experiment import ExperimentSpec

    spec = ExperimentSpec.model_validate(experiment)
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / "run"
        run_experiment(spec, profile, resolve_macro, seed=seed, out_dir=run_dir)
        summary = read_summary(run_dir)
        sig = read_signals(run_dir)
        truth = read_truth(run_dir)
        records = read_events(run_dir)
    t = sig["t"]
    windows = _windows(records, len(t))
    limit = (spec.limits or profile.limits).force
    steps = np.diff(truth["stage_actual"], axis=0, prepend=truth["stage_actual"][:1])
    trace = RunTrace(
        condition=cond.name,
        seed=seed,
        scene=scene,
        t=t,
        force=sig["force"],
        zero=sig["zero"],
        force_true=truth["force_true"],
        travel=np.cumsum(np.hypot(steps[:, 0], steps[:, 1])),
        marks=marks_from_records(records),
        windows=windows,
        truth={e: [] for e in SIGNAL_EVENTS},
        facts=profile.sensor_facts(),
        status=summary.status,
        reason=summary.reason,
        ended=next((float(r["t"]) for r in records if r["type"] in SAFETY_EVENTS), None),
        speed=cond.speed,
        force_limit=limit,
    )
    trace.flags = {k: truth[k] > 0 for k in ("contact", "slipping", "obstacle")}
    _label(trace, trace.flags)
    return trace


def _windows(records: list[dict[str, Any]], n: int) -> dict[str, tuple[int, int]]:
    """Each move's (first, last) sample, from its ``move`` to its ``move_end`` record."""
    out: dict[str, tuple[int, int]] = {}
    start: tuple[str, int] | None = None
    for r in records:
        if r["type"] == "move":
            start = (r["state"].rsplit(".", 1)[-1], int(r["sample"]))
        elif r["type"] == "move_end" and start is not None:
            state, first = start
            out[state] = (first, min(max(int(r["sample"]), first), n - 1))
            start = None
    return out


def _label(trace: RunTrace, truth: dict[str, np.ndarray]) -> None:
    """The true events from the simulator's contact, obstacle and slip flags."""
    trace.truth = {e: [] for e in SIGNAL_EVENTS}
    trace.loss_from = []
    trace.ignore = {}
    t = trace.t
    contact = truth["contact"] > 0
    slipping = truth["slipping"] > 0
    if not contact.any():
        return
    k0 = int(np.argmax(contact))
    trace.truth["contact"].append(float(t[k0]))
    after = np.flatnonzero(slipping[k0:])
    if len(after):
        trace.truth["break_away"].append(float(t[k0 + after[0]]))
    push = trace.windows.get("push")
    met = np.flatnonzero(truth["obstacle"] > 0)
    if trace.scene == "obstacle" and len(met) and push is not None and met[0] <= push[1]:
        trace.truth["obstacle"].append(float(t[met[0]]))
    if trace.scene != "free":
        return
    tared = trace.force_true
    # what the sensor cannot tell from no force over a stretch of LOSS_TRAVEL: four
    # times the noise (as measured before the touch) averaged over that stretch, plus how
    # far the zero in use has drifted from the true one by then (the reading less the
    # true force, over 20 ms) or may have drifted as far as the rig can know (twice the
    # stated drift over the time in contact, when nothing can see the zero); never below
    # LOSS_FLOOR
    dt = float(t[1] - t[0])
    start = push[0] if push is not None else 0
    quiet = trace.zeroed[start : max(start + 1, k0 - round(5e-3 / dt))]
    sigma = (
        1.4826 * float(np.median(np.abs(quiet - np.median(quiet))))
        if len(quiet) > 10
        else trace.facts.noise_rms_N
    )
    span = min(50e-3, max(1e-3, LOSS_TRAVEL / trace.speed))
    a = 1.0 - math.exp(-dt / 20e-3)
    error = lfilter([a], [1.0, a - 1.0], trace.zeroed - tared)
    in_contact = np.clip(t - t[k0], 0.0, None)
    drift = 2.0 * trace.facts.drift_N_per_sqrt_s * np.sqrt(in_contact)
    unsure = np.maximum(
        LOSS_FLOOR, 4.0 * sigma * math.sqrt(dt / span) + np.maximum(np.abs(error), drift)
    )
    # a loss: the true force stays below that for LOSS_TRAVEL of travel (or to the end),
    # whether or not the tip still grazes the part
    travel = trace.travel
    below = tared < unsure
    n = len(t)
    pressed = np.flatnonzero(~below[k0:])
    i = k0 + int(pressed[0]) if len(pressed) else n
    losses: list[float] = []
    while i < n:
        falls = np.flatnonzero(below[i:])
        if not len(falls):
            break
        j = i + int(falls[0])
        back = np.flatnonzero(~below[j:])
        end = j + int(back[0]) if len(back) else n
        if end == n or travel[end - 1] - travel[j] >= LOSS_TRAVEL:
            losses.append(float(t[j]))
        i = end
    # where the true force is within twice that, no rig can know whether the part is
    # lost: a detection there is not held against a detector, and is on time if a loss
    # follows in the same stretch
    unclear = tared < 2.0 * unsure
    loss_from = []
    for first in losses:
        j = int(np.searchsorted(t, first))
        clear = np.flatnonzero(~unclear[k0:j])
        loss_from.append(float(t[k0 + clear[-1] + 1]) if len(clear) else first)
    edges = np.flatnonzero(np.diff(np.r_[0, unclear[k0:].astype(np.int8), 0]))
    spans = [
        (float(t[k0 + b]), float(t[min(k0 + e, n - 1)]))
        for b, e in zip(edges[::2], edges[1::2], strict=True)
    ]
    trace.ignore["loss_of_object"] = [
        (lo, hi) for lo, hi in spans if not any(lo <= f <= hi for f in losses)
    ]
    trace.truth["loss_of_object"] = losses
    trace.loss_from = loss_from


def run_trace(base_profile: Any, cond: Condition, scene: str, seed: int) -> RunTrace:
    """One labelled run of ``scene`` under ``cond`` (see the module docstring)."""
    return _run(
        _experiment(cond, scene, seed), condition_profile(base_profile, cond), seed, cond, scene
    )


#: Longest leg of a free-air run, m: its legs stay within the stages' 5 mm of travel.
FREE_AIR_MAX_LEG = 4e-3


def free_air_experiment(cond: Condition, seed: int, seconds: float) -> dict[str, Any]:
    """The experiment of :func:`free_air_trace`: legs of 1 mm, or as many equal longer
    ones (at most :data:`FREE_AIR_MAX_LEG`) as a machine may have states."""
    total = cond.speed * seconds
    leg = max(min(1e-3, total), total / (MAX_STATES - 1))
    if leg > FREE_AIR_MAX_LEG:
        raise _bad(
            "--free-air",
            f"{seconds:g} s at {cond.speed * 1e3:g} mm/s is more travel than "
            f"{MAX_STATES - 1} legs of {FREE_AIR_MAX_LEG * 1e3:g} mm",
        )
    legs = max(1, math.ceil(total / leg - 1e-9))
    states: dict[str, Any] = {"tare": {"action": {"kind": "tare"}, "on": {"done": "leg_0"}}}
    for i in range(legs):
        states[f"leg_{i}"] = {
            "action": {
                "kind": "move",
                "distance": _q(leg, "um", 1e-6),
                "alpha": "180 deg" if i % 2 == 0 else "0 deg",
                "speed": _q(cond.speed, "mm/s", 1e-3),
            },
            "on": {"done": f"leg_{i + 1}" if i + 1 < legs else "succeeded"},
        }
    return {
        "name": "bench_free_air",
        "seed": seed,
        "workpiece": {"shape": {"rectangle": {"width": "500 um", "height": "500 um"}}},
        "scene": {"supports": {"seed": FIXED_SUPPORTS_SEED}, "pusher_start": ["0 um", "-2 mm"]},
        "run": {"initial": "tare", "states": states},
    }


def free_air_trace(base_profile: Any, cond: Condition, seed: int, seconds: float) -> RunTrace:
    """Moves back and forth through free air, 2 mm from the part, at the condition's
    speed for ``seconds`` (:func:`free_air_experiment`)."""
    experiment = free_air_experiment(cond, seed, seconds)
    return _run(experiment, condition_profile(base_profile, cond), seed, cond, "free_air")


#: The settings of a detector that can change a bench run: none of its events ends a
#: move there, but while it holds a contact the drift tracking stops.
_CONTACT_FIELDS = (
    "kind",
    "k_sigma",
    "k_zero",
    "floor",
    "release",
    "hold",
    "hold_travel",
    "tau_min",
    "tau_max",
)


def _run_settings(profile: Any) -> dict[str, Any]:
    """What of ``profile`` a bench run depends on: all of it but the detectors' settings
    other than those of their contact (:data:`_CONTACT_FIELDS`)."""
    dump = profile.model_dump(mode="json")
    dump["detectors"] = {
        name: {k: v for k, v in spec.items() if k in _CONTACT_FIELDS}
        for name, spec in dump.get("detectors", {}).items()
    }
    return dump


def _cache_key(cond: Condition, scene: str, seed: int, extra: str, profile: Any) -> str:
    blob = json.dumps([asdict(cond), scene, seed, extra, _run_settings(profile)], sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:20]


def _make(job: tuple[Any, Condition, str, int, float | None]) -> RunTrace:
    base_profile, cond, scene, seed, seconds = job
    if scene == "free_air":
        return free_air_trace(base_profile, cond, seed, float(seconds or 0.0))
    return run_trace(base_profile, cond, scene, seed)


def traces_for(
    base_profile: Any,
    cond: Condition,
    seeds: Iterable[int],
    free_air_s: float = 0.0,
    cache: Path | None = None,
    jobs: int = 1,
) -> list[RunTrace]:
    """The free and obstacle runs of ``cond`` over ``seeds`` and, with ``free_air_s``, a
    free-air run; with ``cache`` (a directory), runs already made are read back. With
    ``jobs`` > 1 the missing runs are made in that many processes (each run is seeded,
    so the traces do not depend on it)."""
    todo: list[tuple[str, int, float | None]] = []
    seeds = list(seeds)
    for seed in seeds:
        todo += [("free", seed, None), ("obstacle", seed, None)]
    if free_air_s > 0:
        todo.append(("free_air", seeds[0] if seeds else 0, free_air_s))
    out: list[RunTrace | None] = [None] * len(todo)
    paths: list[Path | None] = [None] * len(todo)
    missing: list[int] = []
    for i, (scene, seed, seconds) in enumerate(todo):
        if cache is not None:
            key = _cache_key(cond, scene, seed, repr(seconds), base_profile)
            path = Path(cache) / f"{cond.name}-{scene}-{seed}-{key}.pkl"
            paths[i] = path
            if path.is_file():
                out[i] = pickle.loads(path.read_bytes())
                continue
        missing.append(i)
    work = [(base_profile, cond, *todo[i]) for i in missing]
    if jobs > 1 and len(work) > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=jobs) as pool:
            made = list(pool.map(_make, work))
    else:
        made = [_make(w) for w in work]
    for i, trace in zip(missing, made, strict=True):
        out[i] = trace
        kept = paths[i]
        if kept is not None:
            kept.parent.mkdir(parents=True, exist_ok=True)
            kept.write_bytes(pickle.dumps(trace))
    return [tr for tr in out if tr is not None]
