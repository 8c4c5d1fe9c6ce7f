"""One run of an experiment: open the rig, record everything, write the summary.

The run's pass or fail is decided on what the rig delivers: the state machine's end and,
with a goal, the rig's pose estimate against the goal's tolerances. A simulated rig's
truth flows into the record through its own sink (:class:`TruthRelay`) and is read back
only to write ``final_pose_true`` and ``error_true`` into the summary.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from micropush.errors import ConfigError, Issue, MicropushError, RecordError
from micropush.hardware.registry import make_rig
from micropush.record import Summary
from micropush.runtime.clock import WallPacer
from micropush.runtime.executor import Abort, Executor
from micropush.runtime.interrupt import StopRequest
from micropush.runtime.recorder import Channel, Recorder
from micropush.runtime.safety import Limits
from micropush.spec.capabilities import run_problems
from micropush.spec.messages import dotted
from micropush.version import __version__

__all__ = [
    "CHANNELS",
    "RunResult",
    "TruthRelay",
    "check_capabilities",
    "default_run_dir",
    "run_experiment",
]

#: What every rig delivers, sample by sample.
CHANNELS = (
    Channel("t", "s"),
    Channel("force", "N"),
    Channel("stage", "m", width=2),
    Channel("zero", "N"),
)


@dataclass
class RunResult:
    """Where a run was recorded and what its summary says; ``record_error`` says why the
    summary could not be written, if it could not (a full disk)."""

    run_dir: Path
    summary: Summary
    record_error: str = ""


class TruthRelay:
    """The simulated rig's truth sink: keeps the channels it declares until the recorder
    exists, then hands every block of rows to it, remembering the last row of each."""

    def __init__(self) -> None:
        self.channels: list[Channel] = []
        self.recorder: Recorder | None = None
        self.last: dict[str, np.ndarray] = {}

    def declare(self, channels: list[tuple[str, str, int, str]]) -> None:
        self.channels = [Channel(n, u, dtype=np.dtype(d), width=w) for n, u, w, d in channels]

    def append(self, rows: Mapping[str, np.ndarray]) -> None:
        if self.recorder is not None:
            self.recorder.append_truth(rows)
        for name, values in rows.items():
            if len(values):
                self.last[name] = np.asarray(values[-1]).copy()


def default_run_dir(experiment_name: str, seed: int, root: Path = Path("runs")) -> Path:
    """``runs/<experiment>-<UTC timestamp>-seed<N>``, made unique with a suffix and
    claimed by creating it: two runs of the same experiment and seed started in the
    same second, in two processes, each get their own."""
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y%m%d-%H%M%S")
    base = root / f"{experiment_name}-{stamp}-seed{seed}"
    candidate, k = base, 1
    while True:
        try:
            candidate.mkdir(parents=True)
            return candidate
        except FileExistsError:
            k += 1
            candidate = Path(f"{base}-{k}")
        except OSError as e:
            reason = e.strerror or type(e).__name__
            raise ConfigError(
                Issue(
                    "command line",
                    0,
                    0,
                    "--out",
                    f"cannot create the run directory {candidate}: {reason}; name one with --out",
                )
            ) from None


def check_capabilities(
    experiment: Any, profile: Any, resolve_macro: Callable[[str], Any], file: str = ""
) -> None:
    """Raise ConfigError, naming the experiment and the profile, for everything that keeps
    the experiment from running on the profile's rig
    (:func:`~micropush.spec.capabilities.run_problems`)."""
    where = file or f"<experiment {experiment.name}>"
    issues = [
        Issue(where, 1, 1, dotted(path), text)
        for path, text in run_problems(experiment, profile, resolve_macro)
    ]
    if issues:
        raise ConfigError(issues)


def _limits(experiment: Any, profile: Any) -> Limits:
    spec = experiment.limits or profile.limits
    return Limits(force=spec.force, x=tuple(spec.travel.x), y=tuple(spec.travel.y))


def _dump(model: Any) -> dict[str, Any]:
    return model.model_dump(mode="json", by_alias=True)


def run_experiment(
    experiment: Any,
    profile: Any,
    resolve_macro: Callable[[str], Any],
    *,
    seed: int | None = None,
    out_dir: Path | None = None,
    on_block: Callable[[float, str], None] | None = None,
    notice: Callable[[str], None] | None = None,
    stop: StopRequest | None = None,
) -> RunResult:
    """Run ``experiment`` on ``profile`` and record it; the run directory is complete
    whatever happens, and its ``summary.json`` says how the run ended. A ``stop``
    request (see :func:`~micropush.runtime.interrupt.catch_signals`) stops motion and
    ends the run ``aborted``."""
    seed = experiment.seed if seed is None else seed
    check_capabilities(experiment, profile, resolve_macro)
    profile = profile.with_settings(experiment.settings.given())
    run_dir = out_dir or default_run_dir(experiment.name, seed)
    truth = TruthRelay()
    try:
        rig = make_rig(profile, experiment, seed, truth=truth)
    except BaseException:
        if out_dir is None:
            run_dir.rmdir()  # claimed above and still empty: no run began
        raise
    if not truth.channels and notice is not None:
        notice(f"the experiment's scene is simulation truth; rig {rig.name!r} ignores it")
    limits = _limits(experiment, profile)
    detectors = {**profile.detectors, **experiment.detectors}
    wall0 = time.perf_counter()
    n_vertices = len(experiment.workpiece.shape.vertices())
    recorder = Recorder(
        run_dir,
        CHANNELS,
        frame_vertices=n_vertices,
        sample_rate_Hz=rig.sample_rate_Hz,
        deterministic=True,
        truth_channels=truth.channels,
    )
    truth.recorder = recorder
    ex: Executor | None = None

    def summarise(status: str, reason: str) -> Summary:
        return _summary(
            experiment,
            profile,
            rig,
            ex,
            truth,
            status,
            reason,
            seed,
            time.perf_counter() - wall0,
            limits,
            recorder,
        )

    with recorder:
        pacer = WallPacer() if getattr(profile, "pacing", "virtual") == "wall" else None
        status, reason = "aborted", ""
        try:
            recorder.write_resolved(_dump(experiment) | {"seed": seed}, _dump(profile))
            with rig:
                ex = Executor(
                    rig,
                    recorder,
                    limits,
                    profile.runtime,
                    detectors,
                    profile.baseline,
                    experiment.workpiece,
                    profile.block_samples,
                    resolve_macro,
                    on_block=on_block,
                    pacer=pacer,
                    stop=stop,
                    tip_friction=profile.tip_friction(),
                )
                try:
                    status = ex.run_machine(experiment.top_machine(resolve_macro), "run")
                except Abort as exc:
                    status, reason = "aborted", exc.reason
                else:
                    reason = {
                        "succeeded": "reached the end of the run",
                        "failed": "the run's state machine ended in failed",
                    }.get(status, status)
                    if status == "failed" and ex.failure_detail:
                        reason = ex.failure_detail
        except RecordError:
            status, reason = "aborted", f"the run record failed: {recorder.failure}"
        except MicropushError as exc:
            status, reason = "aborted", f"{type(exc).__name__}: {exc}"
        except KeyboardInterrupt:
            asked = stop.reason if stop is not None and stop.requested else "interrupted"
            _finish_anyway(
                recorder,
                summarise("aborted", f"{asked}; the shutdown was cut short by a further SIGINT"),
            )
            raise
        except BaseException as exc:
            # the rig is closed (motion stopped); keep the record readable, say why,
            # and let the caller see the error
            _finish_anyway(
                recorder, summarise("aborted", f"internal error: {type(exc).__name__}: {exc}")
            )
            raise
        if stop is not None and stop.requested and reason.startswith("interrupted"):
            reason = stop.reason  # with any signal that came during the shutdown
        summary = summarise(status, reason)
        try:
            recorder.finish(summary)
        except RecordError as exc:
            return RunResult(run_dir, summary, record_error=str(exc))
    return RunResult(run_dir, summary)


def _finish_anyway(recorder: Recorder, summary: Summary) -> None:
    """Write the summary on the way out of an error; a failure to do so must not hide
    that error."""
    with contextlib.suppress(RecordError):
        recorder.finish(summary)


def _pose(pose: Any) -> dict[str, float] | None:
    if pose is None:
        return None
    return {
        "x_um": float(pose[0]) * 1e6,
        "y_um": float(pose[1]) * 1e6,
        "theta_deg": math.degrees(float(pose[2])),
    }


def _error(pose: Any, goal: Any) -> dict[str, float] | None:
    if pose is None or goal is None:
        return None
    dtheta = (float(pose[2]) - goal.theta + math.pi) % (2 * math.pi) - math.pi
    return {
        "position_um": math.hypot(float(pose[0]) - goal.x, float(pose[1]) - goal.y) * 1e6,
        "angle_deg": abs(math.degrees(dtheta)),
    }


def _judged(status: str, reason: str, error: dict[str, float] | None, goal: Any) -> tuple[str, str]:
    """A run that ended ``succeeded`` succeeded only if the estimate is within the goal."""
    if status != "succeeded" or goal is None:
        return status, reason
    if error is None:
        return "failed", "no pose estimate to check the goal against"
    tol_p, tol_a = goal.tolerance_position * 1e6, math.degrees(goal.tolerance_angle)
    if error["position_um"] > tol_p or error["angle_deg"] > tol_a:
        return "failed", (
            f"goal missed: the estimate is {error['position_um']:.1f} um and "
            f"{error['angle_deg']:.2f} deg from the goal (tolerances {tol_p:g} um, "
            f"{tol_a:g} deg)"
        )
    return status, f"{reason}; within the goal's tolerances"


def _stops(profile: Any, ex: Executor | None) -> dict[str, Any]:
    stops = ex.stops if ex is not None else []
    latency = [s.latency_s * 1e3 for s in stops]
    return {
        "guard_site": profile.guard.site,
        "count": len(stops),
        "latency_ms_median": float(np.median(latency)) if latency else None,
        "latency_ms_max": max(latency) if latency else None,
        "travel_um_max": max(s.travel_m * 1e6 for s in stops) if stops else None,
    }


def _summary(
    experiment: Any,
    profile: Any,
    rig: Any,
    ex: Executor | None,
    truth: TruthRelay,
    status: str,
    reason: str,
    seed: int,
    wall: float,
    limits: Limits,
    recorder: Recorder,
) -> Summary:
    goal = experiment.goal
    estimate = ex.estimated_pose() if ex is not None else None
    true_pose = truth.last.get("pose_workpiece")
    error = _error(estimate, goal)
    status, reason = _judged(status, reason, error, goal)
    return Summary.model_validate(
        {
            "status": status,
            "reason": reason,
            "seed": seed,
            "virtual_time_s": rig.time,
            "wall_time_s": wall,
            "final_pose": _pose(estimate),
            "final_pose_true": _pose(true_pose),
            "goal": None
            if goal is None
            else {
                "x_um": goal.x * 1e6,
                "y_um": goal.y * 1e6,
                "theta_deg": math.degrees(goal.theta),
            },
            "error": error,
            "error_true": _error(true_pose, goal),
            "stops": _stops(profile, ex),
            "max_force_uN": (ex.max_force if ex is not None else 0.0) * 1e6,
            "force_limit_uN": limits.force * 1e6,
            "events": dict(sorted(ex.event_counts.items())) if ex is not None else {},
            "experiment": experiment.name,
            "profile": profile.name,
            "samples": recorder.recorded_samples,
            "frames": recorder.recorded_frames,
            "micropush_version": __version__,
        }
    )
