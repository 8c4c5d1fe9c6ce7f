"""``micropush bench stream``: streamed motion on every built-in profile, measured.

Each profile runs the built-in ``stream_zigzag`` experiment (the simulated one in virtual
time, PI against the GCS2 emulator, the target against its emulator in a second process
over loopback TCP): one streamed move in free air whose direction changes every 33 ms
for 2 s, 0.2 mm/s at 45 deg and at 135 deg in turn, so that the sensitive (y) axis
reverses at every change while x runs on. From the run's record:

- ``changes``: the direction changes the host commanded (the stream's commands after its
  first);
- ``follow_ms_median``, ``follow_ms_p95``: for each change, from the command (the start
  of the first sample it applies to) to the first reported stage position that has moved
  :data:`FOLLOW_STEP_M` back along y from the furthest it went after the command;
- ``stops``: stretches of :data:`STILL_S` or more within the stream in which the
  reported position moved less than :data:`FOLLOW_STEP_M` on both axes (the motion
  stopped between changes);
- ``false_events``: detector and safety events in the run (it touches nothing, so each
  is false), plus every re-arming of the detectors after the stream's start (each
  further ``move`` record).

The follow time includes everything between the host's command and the position it
reads: the link, the rig's servo and, for rigs that run ahead of the host (PI's recorder,
the target's telemetry), how far the host is behind the samples it reads.
"""

from __future__ import annotations

import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from micropush.events import MOVE_EVENTS, SAFETY_EVENTS, SIGNAL_EVENTS
from micropush.loader import load_experiment, resolve_macro, resolve_profile, resolve_profile_of
from micropush.record.read import read_events, read_signals
from micropush.resources import builtin_file
from micropush.spec.profile import PiProfileSpec

__all__ = [
    "EXPERIMENT",
    "FOLLOW_STEP_M",
    "STILL_S",
    "bench_stream",
    "follow_figures",
    "format_stream",
    "public",
]

#: The built-in experiment the bench runs.
EXPERIMENT = "stream_zigzag"
#: How far back along y the reported position must have come for a change to count as
#: followed, m (above every built-in profile's position resolution).
FOLLOW_STEP_M = 50e-9
#: How long the reported position must stay within :data:`FOLLOW_STEP_M` to count as a
#: stop, s.
STILL_S = 0.010

_FALSE = frozenset(SIGNAL_EVENTS + MOVE_EVENTS + SAFETY_EVENTS)


def follow_figures(
    stage_xy_m: np.ndarray, rate_Hz: float, events: Sequence[dict[str, Any]]
) -> dict[str, Any]:
    """The bench's figures (see the module docstring) from a run's reported stage
    positions (m, ``(n, 2)``, one row per sample from sample 0), its sample rate (Hz) and
    its event records."""
    commands = [e for e in events if e["type"] == "command" and e.get("detail") == "velocity"]
    moves = [e for e in events if e["type"] == "move"]
    false = sum(1 for e in events if e["type"] in _FALSE) + max(0, len(moves) - 1)
    ends = [e for e in events if e["type"] == "move_end"]
    y = stage_xy_m[:, 1]
    follows: list[float] = []
    for i, cmd in enumerate(commands[1:], start=1):
        first = int(cmd["sample"])
        last = int(commands[i + 1]["sample"]) if i + 1 < len(commands) else len(y)
        sign = 1.0 if cmd["velocity_um_per_s"][1] > 0 else -1.0
        ahead = sign * y[first:last]
        if ahead.size == 0:
            continue
        low = np.minimum.accumulate(ahead)
        back = np.nonzero(ahead - low >= FOLLOW_STEP_M)[0]
        if back.size:
            follows.append((int(back[0]) + 1) / rate_Hz * 1e3)
    stops = 0
    if commands:
        first = int(commands[0]["sample"])
        end = int(ends[-1]["sample"]) + 1 if ends else len(y)
        # from the first motion on: a rig whose samples run ahead of the host (PI's
        # recorder) shows the first command late, which is its follow time, not a stop
        off = np.hypot(*(stage_xy_m[first:end] - stage_xy_m[first]).T)
        start = first + int(np.argmax(off >= FOLLOW_STEP_M))
        window = max(1, round(STILL_S * rate_Hz))
        xy = stage_xy_m[start:end]
        if len(xy) > window:
            views = np.lib.stride_tricks.sliding_window_view(xy, window, axis=0)
            still = np.all(np.ptp(views, axis=2) < FOLLOW_STEP_M, axis=1)
            # skip the stream's own end: the stage comes to rest after its last command
            tail = int(commands[-1]["sample"]) - start
            still[max(0, tail) :] = False
            stops = int(np.count_nonzero(np.diff(still.astype(np.int8), prepend=0) == 1))
    a = np.asarray(follows)
    return {
        "changes": max(0, len(commands) - 1),
        "follow_ms_median": round(float(np.median(a)), 3) if a.size else float("nan"),
        "follow_ms_p95": round(float(np.percentile(a, 95)), 3) if a.size else float("nan"),
        "stops": stops,
        "false_events": false,
        "followed": int(a.size),
    }


def _measure(run_dir: Path, rate_Hz: float) -> dict[str, Any]:
    signals = read_signals(run_dir)
    return follow_figures(np.asarray(signals["stage"]), rate_Hz, read_events(run_dir))


def bench_stream(
    profiles: Sequence[str] = ("simulated", "pi_p611_e727", "rt_target_can"),
    *,
    seed: int = 0,
    experiment: str = EXPERIMENT,
) -> dict[str, dict[str, Any]]:
    """The figures of one zigzag on each built-in profile of ``profiles``, by profile.

    Raises:
        ValueError: a profile that is not built in.
    """
    from micropush.bench.rig import PROFILES, served_rt_profile
    from micropush.emulate.pi_gcs import GcsEmulator
    from micropush.runtime.session import run_experiment

    unknown = sorted(set(profiles) - set(PROFILES))
    if unknown or not profiles:
        raise ValueError(f"profiles: expected some of {', '.join(PROFILES)}, got {unknown}")
    source = builtin_file("experiments", experiment) or experiment
    spec = load_experiment(source)
    base = Path(source).resolve().parent

    def resolve(name: str) -> Any:
        return resolve_macro(name, base_dir=base)

    out: dict[str, dict[str, Any]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)

        def run(name: str, profile: Any) -> None:
            result = run_experiment(spec, profile, resolve, seed=seed, out_dir=root / name)
            figures = _measure(root / name, float(profile.sample_rate))
            figures["status"] = str(result.summary.status)
            out[name] = figures

        for name in profiles:
            if name == "simulated":
                run(name, resolve_profile(name))
            elif name == "pi_p611_e727":
                with GcsEmulator(0) as emu:
                    pi = resolve_profile_of(PiProfileSpec, name)
                    link = pi.controller.model_copy(update={"port": emu.port})
                    run(name, pi.model_copy(update={"controller": link}))
            else:
                with served_rt_profile(seed=seed, scene=str(source)) as (profile, _):
                    run(name, profile)
    return out


def public(figures: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The figures the ``--json`` line carries, by profile."""
    keys = ("changes", "follow_ms_median", "follow_ms_p95", "stops", "false_events")
    return {name: {k: f[k] for k in keys} for name, f in figures.items()}


def format_stream(figures: dict[str, dict[str, Any]]) -> str:
    """A table of :func:`bench_stream`'s figures, one line per profile."""
    lines = [
        f"{'profile':<16}{'status':>11}{'changes':>9}{'followed':>10}{'median ms':>11}"
        f"{'p95 ms':>9}{'stops':>7}{'false':>7}"
    ]
    for name, f in figures.items():
        lines.append(
            f"{name:<16}{f['status']:>11}{f['changes']:>9}{f['followed']:>10}"
            f"{f['follow_ms_median']:>11.2f}{f['follow_ms_p95']:>9.2f}{f['stops']:>7}"
            f"{f['false_events']:>7}"
        )
    return "\n".join(lines)
