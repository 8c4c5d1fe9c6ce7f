"""``micropush bench rig`` and ``micropush bench profiles``: the hardware seam, measured.

``bench rig`` measures the realtime target's link, over a virtual CAN bus in one process
and over loopback TCP (socketcand) to the target emulator in a second process:

- command latency: from the host putting a command on the bus to the target taking it
  (``ParamSet`` frames, stamped by both sides on the machine's monotonic clock);
- answer latency: from the target putting a frame on the bus to the host's listener
  decoding it (the ``ParamAck`` of those commands; events and telemetry ride the same
  link) and, for real contact events, from the target's ``Event`` frame to the host;
- event to stop on the target: samples from a contact event to the end of the stage's
  stop (its trajectory at rest: the guard's latency plus the deceleration), as the
  target reports them, and to the carriage standing still in the telemetry (its servo
  lags the trajectory);
- telemetry: frames lost in ``--seconds`` of streaming at the profile's 1 kHz.

``bench profiles`` runs one experiment on each built-in profile (the simulated one in
virtual time, PI against the GCS2 emulator, the target against its emulator over
loopback TCP), over the same seeds, and reports each profile's success.
"""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import can
import numpy as np

from micropush.emulate import rt_target as target_module
from micropush.emulate.rt_target import TargetEmulator
from micropush.hardware.registry import make_rig
from micropush.hardware.rt.messages import EventReport, ParamSet
from micropush.hardware.rt.rig import RtTargetRig
from micropush.loader import load_experiment, resolve_macro, resolve_profile, resolve_profile_of
from micropush.resources import builtin_file
from micropush.spec.profile import PiProfileSpec, RtProfileSpec

__all__ = [
    "PROFILES",
    "bench_profiles",
    "bench_rig",
    "cpu_load",
    "format_profiles",
    "served_rt_profile",
]


def _stats(values_s: list[float]) -> dict[str, float | int]:
    a = np.asarray(values_s, dtype=float) * 1e3
    if a.size == 0:
        return {"n": 0, "median_ms": float("nan"), "p99_ms": float("nan")}
    return {
        "n": int(a.size),
        "median_ms": round(float(np.median(a)), 3),
        "p99_ms": round(float(np.percentile(a, 99)), 3),
        "max_ms": round(float(a.max()), 3),
    }


# ---------------------------------------------------------------------- the emulator


def _emulator_process(port: int, seed: int, log: Path, scene: str) -> subprocess.Popen[bytes]:
    """``micropush emulate rt-target`` in a process of its own, logging the monotonic
    time of each command taken and each answer and event sent to ``log``."""
    code = (
        "import sys; from micropush.bench.rig import _logged_emulator; "
        "sys.exit(_logged_emulator(int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], "
        "sys.argv[4]))"
    )
    return subprocess.Popen(
        [sys.executable, "-c", code, str(port), str(seed), str(log), scene],
        stdout=subprocess.PIPE,
    )


def _stamp_taken(stamps: list[tuple[str, float, int]], msg: Any) -> None:
    """Note the time of a bench command the target takes."""
    if isinstance(msg, ParamSet) and msg.param == "fault_stall" and msg.value >= 1:
        stamps.append(("cmd", time.monotonic(), int(msg.value)))


def _stamp_sent(stamps: list[tuple[str, float, int]], msg: Any) -> None:
    """Note the time of an event or a bench answer the target sends."""
    if isinstance(msg, EventReport):
        stamps.append(("event", time.monotonic(), msg.sample))
    elif type(msg).__name__ == "ParamAck" and msg.param == "fault_stall" and msg.value >= 1:
        stamps.append(("ack", time.monotonic(), int(msg.value)))


def _logged_emulator(port: int, seed: int, log: str, scene: str) -> int:
    """The emulator's entry point for the bench (see :func:`_emulator_process`)."""
    import argparse

    stamps: list[tuple[str, float, int]] = []
    handle, send = TargetEmulator._handle, TargetEmulator._send

    def logged_handle(self: TargetEmulator, msg: Any) -> None:
        _stamp_taken(stamps, msg)
        handle(self, msg)

    def logged_send(self: TargetEmulator, msg: Any) -> None:
        send(self, msg)
        _stamp_sent(stamps, msg)

    TargetEmulator._handle = logged_handle  # type: ignore[method-assign]  # the bench wraps the emulator's methods to stamp them
    TargetEmulator._send = logged_send  # type: ignore[method-assign]  # the bench wraps the emulator's methods to stamp them
    args = argparse.Namespace(port=port, profile="rt_target_can", scene=scene, seed=seed)
    try:
        return target_module.run(args)
    finally:
        Path(log).write_text(json.dumps(stamps))


@contextlib.contextmanager
def served_rt_profile(
    seed: int = 0, scene: str = "push_once", stop_for_log: bool = False
) -> Iterator[tuple[Any, Any]]:
    """The built-in target profile pointed at an emulator of ``scene`` (an experiment) in
    a second process (over socketcand on 127.0.0.1), and a function that stops the
    emulator and returns the stamps it logged."""
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "stamps.json"
        proc = _emulator_process(0, seed, log, scene)

        def stamps() -> list[Any]:
            proc.terminate()
            proc.wait(10)
            return list(json.loads(log.read_text())) if log.exists() else []

        try:
            assert proc.stdout is not None
            line = proc.stdout.readline().decode()
            port = int(line.split("127.0.0.1:")[1].split()[0])
            profile = resolve_profile_of(RtProfileSpec, "rt_target_can")
            link = profile.can.model_copy(update={"port": port})
            yield profile.model_copy(update={"can": link}), stamps
        finally:
            if proc.poll() is None:
                proc.terminate()
                proc.wait(10)
            if proc.stdout is not None:
                proc.stdout.close()


@contextlib.contextmanager
def _virtual_rt_profile(seed: int = 0) -> Iterator[tuple[Any, list[tuple[str, float, int]]]]:
    """The built-in target profile on a virtual bus with an emulator in this process."""
    stamps: list[tuple[str, float, int]] = []
    profile = resolve_profile_of(RtProfileSpec, "rt_target_can")
    channel = f"bench-rig-{time.monotonic_ns()}"
    link = profile.can.model_copy(
        update={"interface": "virtual", "channel": channel, "host": None, "port": None}
    )
    # host and target share one interpreter here: the heartbeat gets room for it
    beat = profile.heartbeat.model_copy(update={"timeout": 0.2})
    local = profile.model_copy(update={"can": link, "heartbeat": beat})
    experiment = load_experiment(builtin_file("experiments", "push_once") or "")
    bus = can.Bus(interface="virtual", channel=channel, ignore_config=True)
    emu = TargetEmulator(bus, local, experiment, seed=seed)
    handle, send = emu._handle, emu._send

    def logged_handle(msg: Any) -> None:
        _stamp_taken(stamps, msg)
        handle(msg)

    def logged_send(msg: Any) -> None:
        send(msg)
        _stamp_sent(stamps, msg)

    emu._handle = logged_handle  # type: ignore[method-assign]  # the bench wraps the emulator's methods to stamp them
    emu._send = logged_send  # type: ignore[method-assign]  # the bench wraps the emulator's methods to stamp them
    try:
        with emu:
            yield local, stamps
    finally:
        bus.shutdown()


# ---------------------------------------------------------------------- measurements


def _commands(rig: RtTargetRig, n: int) -> tuple[dict[int, float], dict[int, float]]:
    """Send ``n`` numbered commands; the host's send and answer times by number."""
    sent: dict[int, float] = {}
    answered: dict[int, float] = {}
    dispatch = rig._dispatch

    def stamped(msg: Any, sent: float = 0.0) -> None:
        if type(msg).__name__ == "ParamAck" and msg.param == "fault_stall" and msg.value >= 1:
            answered.setdefault(int(msg.value), time.monotonic())
        dispatch(msg, sent)

    rig._dispatch = stamped  # type: ignore[method-assign]  # the bench wraps the rig's dispatch to stamp it
    try:
        for i in range(1, n + 1):
            sent[i] = time.monotonic()
            rig._request(ParamSet("fault_stall", float(i), 0), ("param", ("fault_stall", 0)))
            rig.read(max(1, round(0.01 * rig.sample_rate_Hz)))
    finally:
        rig._dispatch = dispatch  # type: ignore[method-assign]  # the bench wraps the rig's dispatch to stamp it
    return sent, answered


def _events(rig: RtTargetRig, moves: int) -> tuple[dict[int, float], list[int], list[int]]:
    """Guarded moves into the part; the host's times of each contact event by sample and
    the samples from each event to the stage's stop."""
    profile = rig.profile
    received: dict[int, float] = {}
    dispatch = rig._dispatch

    def stamped(msg: Any, sent: float = 0.0) -> None:
        if isinstance(msg, EventReport):
            received.setdefault(msg.sample, time.monotonic())
        dispatch(msg, sent)

    rig._dispatch = stamped  # type: ignore[method-assign]  # the bench wraps the rig's dispatch to stamp it
    to_stop: list[int] = []
    commanded: list[int] = []
    try:
        rig.guard.configure(
            profile.detectors,
            force_limit_N=20e-6,
            fault_stall_s=float(profile.runtime.fault_stall),
            baseline=profile.baseline,
        )
        speed = 0.2e-3
        for _ in range(moves):
            tare = rig.read(100).force
            rig.guard.tare(float(np.mean(tare)), float(np.std(tare)))
            x, y = rig.stage.position()
            status = rig.guard.move((x, y + 450e-6), speed, {"contact"})
            ys: list[np.ndarray] = []
            first = rig.samples
            while not status.done:
                ys.append(rig.read(20).stage[:, 1])
            ys.append(rig.read(20).stage[:, 1])
            if status.event is not None and status.stop_sample is not None:
                commanded.append(status.stop_sample - status.event.sample)
                y_all = np.concatenate(ys)
                step = np.abs(np.diff(y_all))
                cruise = speed / rig.sample_rate_Hz
                after = status.event.sample - first
                still = np.nonzero(step[max(after, 0) :] < 0.05 * cruise)[0]
                if still.size:
                    to_stop.append(int(still[0]) + 1)
            back = rig.stage.move((x, y), 1e-3)
            while not back.done:
                rig.read(20)
    finally:
        rig._dispatch = dispatch  # type: ignore[method-assign]  # the bench wraps the rig's dispatch to stamp it
    return received, commanded, to_stop


def _link(
    rig: RtTargetRig, stamps: list[tuple[str, float, int]], n: int, moves: int, seconds: float
) -> dict[str, Any]:
    sent, answered = _commands(rig, n)
    events_at_host, commanded, to_stop = _events(rig, moves)
    rig.lost_samples = 0
    t_end = time.monotonic() + seconds
    streamed = 0
    while time.monotonic() < t_end:
        streamed += len(rig.read(round(0.05 * rig.sample_rate_Hz)))
    return {
        "stamps": stamps,
        "sent": sent,
        "answered": answered,
        "events_at_host": events_at_host,
        "to_stop": to_stop,
        "commanded": commanded,
        "streamed": streamed,
        "gaps": rig._unwrap.lost,
    }


def _figures(raw: dict[str, Any], sample_rate_Hz: float) -> dict[str, Any]:
    stamps = raw["stamps"]
    taken = {v: t for kind, t, v in stamps if kind == "cmd"}
    acked = {v: t for kind, t, v in stamps if kind == "ack"}
    events = {s: t for kind, t, s in stamps if kind == "event"}
    command = [taken[i] - t for i, t in raw["sent"].items() if i in taken]
    answer = [raw["answered"][i] - acked[i] for i in raw["answered"] if i in acked]
    event = [t - events[s] for s, t in raw["events_at_host"].items() if s in events]
    to_stop = raw["to_stop"]
    commanded = raw["commanded"]
    return {
        "command_latency": _stats(command),
        "answer_latency": _stats(answer),
        "event_latency": _stats(event),
        "event_to_stop_samples": {
            "n": len(commanded),
            "median": float(np.median(commanded)) if commanded else float("nan"),
            "max": int(max(commanded)) if commanded else -1,
        },
        "event_to_carriage_still_samples": {
            "n": len(to_stop),
            "median": float(np.median(to_stop)) if to_stop else float("nan"),
            "max": int(max(to_stop)) if to_stop else -1,
        },
        "telemetry": {
            "seconds": round(raw["streamed"] / sample_rate_Hz, 3),
            "samples": raw["streamed"],
            "lost": int(raw["gaps"]),
        },
    }


def _target_rig(profile: Any, experiment: Any) -> RtTargetRig:
    rig = make_rig(profile, experiment, 0)
    if not isinstance(rig, RtTargetRig):
        raise TypeError(f"expected the realtime target's rig, got {type(rig).__name__}")
    return rig


def bench_rig(*, n: int = 500, moves: int = 10, seconds: float = 60.0) -> dict[str, Any]:
    """The realtime target's link figures, over a virtual bus and over loopback TCP."""
    experiment = load_experiment(builtin_file("experiments", "push_once") or "")
    out: dict[str, Any] = {}
    with _virtual_rt_profile() as (profile, stamps):
        rig = _target_rig(profile, experiment)
        with rig:
            raw = _link(rig, stamps, n, moves, seconds)
        out["virtual"] = _figures(raw, rig.sample_rate_Hz)
    with served_rt_profile(stop_for_log=True) as (profile, log):
        rig = _target_rig(profile, experiment)
        with rig:
            raw = _link(rig, [], n, moves, seconds)
            rate = rig.sample_rate_Hz
        raw["stamps"] = [tuple(s) for s in log()]
    out["tcp"] = _figures(raw, rate)
    return out


def format_rig(figures: dict[str, Any]) -> str:
    """The figures as lines."""
    lines = []
    for link, f in figures.items():
        for key in ("command_latency", "answer_latency", "event_latency"):
            s = f[key]
            lines.append(
                f"{link:8s} {key:16s} median {s['median_ms']:.3f} ms  p99 "
                f"{s['p99_ms']:.3f} ms  (n {s['n']})"
            )
        e = f["event_to_stop_samples"]
        lines.append(
            f"{link:8s} event to stop     median {e['median']:g} samples, max {e['max']} "
            f"(n {e['n']}; the stage's trajectory at rest)"
        )
        c = f["event_to_carriage_still_samples"]
        lines.append(
            f"{link:8s} event to still    median {c['median']:g} samples, max {c['max']} "
            f"(n {c['n']}; the carriage, through its 100 Hz servo)"
        )
        t = f["telemetry"]
        lines.append(
            f"{link:8s} telemetry         {t['lost']} of {t['samples']} samples lost in "
            f"{t['seconds']:g} s"
        )
    return "\n".join(lines)


# ---------------------------------------------------------------------- profiles


PROFILES = ("simulated", "pi_p611_e727", "rt_target_can")


@contextlib.contextmanager
def cpu_load(processes: int) -> Iterator[None]:
    """``processes`` busy loops (one core each) while the block runs: the machine as busy
    as a lab PC doing something else, for runs whose timing follows the wall clock."""
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(processes)]
    try:
        yield
    finally:
        for hog in hogs:
            hog.kill()
        for hog in hogs:
            hog.wait(10)


def bench_profiles(
    experiment_name: str = "zesch_straight_push",
    *,
    runs: int = 10,
    first_seed: int = 0,
    macros: Sequence[str] = (),
    profiles: Sequence[str] = PROFILES,
    load: int = 0,
) -> dict[str, Any]:
    """The experiment on each built-in profile of ``profiles`` over the same seeds:
    successes. With ``macros``, the experiment once with each of them as its ``run`` (its
    arguments kept) instead of its own; the targets' worlds are the experiment's scene
    with each seed. ``load`` busy processes run meanwhile (see :func:`cpu_load`)."""
    from micropush.emulate.pi_gcs import GcsEmulator
    from micropush.loader import read_document
    from micropush.runtime.session import run_experiment
    from micropush.spec import ExperimentSpec

    unknown = sorted(set(profiles) - set(PROFILES))
    if unknown or not profiles:
        raise ValueError(f"profiles: expected some of {', '.join(PROFILES)}, got {unknown}")
    if load < 0:
        raise ValueError(f"load: expected 0 or more busy processes, got {load}")
    source = builtin_file("experiments", experiment_name) or experiment_name
    data: dict[str, Any] = read_document(source).data
    base = Path(source).resolve().parent
    own = data["run"]
    variants: dict[str, Any] = {}
    if not macros:
        variants[str(own.get("use", "its own run"))] = ExperimentSpec.model_validate(data)
    for name in macros:
        resolve_macro(name, base_dir=base)  # a name that is no macro fails before any run
        run_spec = {"use": name, "with": own.get("with", {})} if "use" in own else {"use": name}
        variants[name] = ExperimentSpec.model_validate({**data, "run": run_spec})
    out: dict[tuple[str, str], list[tuple[str, str]]] = {}

    def resolve(name: str) -> Any:
        return resolve_macro(name, base_dir=base)

    def run(experiment: Any, profile: Any, seed: int, tmp: Path) -> tuple[str, str]:
        result = run_experiment(experiment, profile, resolve, seed=seed, out_dir=tmp / str(seed))
        return str(result.summary.status), str(result.summary.reason)

    seeds = range(first_seed, first_seed + runs)
    with tempfile.TemporaryDirectory() as tmp, cpu_load(load):
        root = Path(tmp)
        for m, (macro, experiment) in enumerate(variants.items()):
            if "simulated" in profiles:
                sim = resolve_profile("simulated")
                out[("simulated", macro)] = [
                    run(experiment, sim, s, root / f"sim{m}") for s in seeds
                ]
            if "pi_p611_e727" in profiles:
                with GcsEmulator(0) as emu:
                    pi = resolve_profile_of(PiProfileSpec, "pi_p611_e727")
                    pi = pi.model_copy(
                        update={"controller": pi.controller.model_copy(update={"port": emu.port})}
                    )
                    out[("pi_p611_e727", macro)] = [
                        run(experiment, pi, s, root / f"pi{m}") for s in seeds
                    ]
            if "rt_target_can" in profiles:
                rt: list[tuple[str, str]] = []
                for s in seeds:
                    # a fresh target per run: its world is the experiment's scene with this seed
                    with served_rt_profile(seed=s, scene=str(source)) as (profile, _):
                        rt.append(run(experiment, profile, s, root / f"rt{m}"))
                out[("rt_target_can", macro)] = rt
    return {
        "experiment": experiment_name,
        "seeds": [first_seed, first_seed + runs - 1],
        "load": load,
        "rows": [_row(profile, macro, ends, seeds) for (profile, macro), ends in out.items()],
    }


def _row(profile: str, macro: str, ends: list[tuple[str, str]], seeds: range) -> dict[str, Any]:
    """One profile's and macro's figures from its runs' (status, reason), seed by seed."""
    statuses = [status for status, _ in ends]
    return {
        "profile": profile,
        "macro": macro,
        "runs": len(ends),
        "succeeded": statuses.count("succeeded"),
        "success_rate": round(statuses.count("succeeded") / len(ends), 3),
        "aborted": statuses.count("aborted"),
        "statuses": statuses,
        "reasons": {
            str(seed): why
            for seed, (status, why) in zip(seeds, ends, strict=True)
            if status != "succeeded"
        },
    }


def format_profiles(figures: dict[str, Any]) -> str:
    """The lines ``micropush bench profiles`` prints: each profile's and macro's
    successes, and why each other run ended as it did."""
    busy = f", {figures['load']} busy processes" if figures["load"] else ""
    lines = []
    for row in figures["rows"]:
        lines.append(
            f"{figures['experiment']} with {row['macro']} on {row['profile']}: "
            f"{row['succeeded']} of {row['runs']} succeeded, {row['aborted']} aborted "
            f"(seeds {figures['seeds'][0]}-{figures['seeds'][1]}{busy})"
        )
        lines += [f"  seed {seed}: {why}" for seed, why in row["reasons"].items()]
    return "\n".join(lines)
