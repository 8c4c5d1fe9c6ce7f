"""One run of an experiment: build the rig, record everything, write the summary."""

from __future__ import annotations

import datetime as _dt
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from micropush import __version__
from micropush.errors import MicropushError
from micropush.hardware.registry import make_rig
from micropush.report.summary import Summary
from micropush.runtime.clock import WallPacer
from micropush.runtime.executor import Abort, Executor, build_detectors
from micropush.runtime.recorder import Channel, Recorder
from micropush.runtime.safety import Limits, Supervisor
from micropush.signals.baseline import BaselineTracker

SIM_CHANNELS = (
    Channel("t", "s"),
    Channel("force", "N"),
    Channel("stage", "m", width=2),
    Channel("zero", "N"),
    Channel("force_true", "N"),
    Channel("stage_actual", "m", width=2),
    Channel("pose_true", "m,m,rad", width=3),
    Channel("contact", "1", dtype=np.int8),
    Channel("obstacle", "1", dtype=np.int8),
    Channel("slipping", "1", dtype=np.int8),
)
HW_CHANNELS = SIM_CHANNELS[:4]


@dataclass
class RunResult:
    """Where a run was recorded and what its summary says."""

    run_dir: Path
    summary: Summary


def default_run_dir(experiment_name: str, seed: int, root: Path = Path("runs")) -> Path:
    """``runs/<experiment>-<UTC timestamp>-seed<N>``, made unique with a suffix."""
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y%m%d-%H%M%S")
    base = root / f"{experiment_name}-{stamp}-seed{seed}"
    candidate, k = base, 1
    while candidate.exists():
        k += 1
        candidate = Path(f"{base}-{k}")
    return candidate


def _limits(experiment: Any, profile: Any) -> Limits:
    spec = experiment.limits or profile.limits
    return Limits(force=spec.force, x=tuple(spec.travel.x), y=tuple(spec.travel.y))


def _baseline(profile: Any, sample_rate_Hz: float) -> BaselineTracker | None:
    spec = profile.baseline
    if not spec.track:
        return None
    return BaselineTracker(sample_rate_Hz, tau=spec.tau, band=spec.band, limit=spec.limit)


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
) -> RunResult:
    """Run ``experiment`` on ``profile`` and record it; the run directory is complete
    whatever happens, and its ``summary.json`` says how the run ended."""
    seed = experiment.seed if seed is None else seed
    run_dir = out_dir or default_run_dir(experiment.name, seed)
    rig = make_rig(profile, experiment, seed)
    if rig.kind != "simulated" and notice is not None:
        notice("the experiment's scene is simulation truth and is ignored on hardware")
    limits = _limits(experiment, profile)
    supervisor = Supervisor(limits)
    det_specs = {**profile.detectors, **experiment.detectors}
    detectors = build_detectors(det_specs, float(profile.sample_rate))
    channels = SIM_CHANNELS if rig.kind == "simulated" else HW_CHANNELS
    block = max(1, round(profile.block * rig.sample_rate_Hz))
    wall0 = time.perf_counter()
    n_vertices = len(experiment.workpiece.shape.vertices())
    recorder = Recorder(
        run_dir,
        channels,
        frame_vertices=n_vertices,
        sample_rate_Hz=rig.sample_rate_Hz,
        deterministic=True,
    )
    with recorder:
        recorder.write_resolved(_dump(experiment) | {"seed": seed}, _dump(profile))
        pacer = WallPacer() if profile.pacing == "wall" else None
        ex = Executor(
            rig,
            recorder,
            supervisor,
            detectors,
            experiment.workpiece,
            block,
            resolve_macro,
            on_block=on_block,
            pacer=pacer,
            baseline=_baseline(profile, rig.sample_rate_Hz),
        )
        reason = ""
        try:
            status = ex.run_machine(_machine(experiment, resolve_macro), "run")
            reason = {
                "succeeded": "reached the end of the run",
                "failed": "the run's state machine ended in failed",
            }.get(status, status)
            if status == "failed" and ex.failure_detail:
                reason = ex.failure_detail
        except Abort as exc:
            status, reason = "aborted", exc.reason
            rig.stop()
        except MicropushError as exc:
            status, reason = "aborted", f"{type(exc).__name__}: {exc}"
            rig.stop()
        except BaseException as exc:
            # stop, keep the record readable, say why, and let the caller see the error
            rig.stop()
            recorder.finish(
                _summary(
                    experiment,
                    profile,
                    rig,
                    ex,
                    "aborted",
                    f"internal error: {type(exc).__name__}: {exc}",
                    seed,
                    time.perf_counter() - wall0,
                    limits,
                    recorder,
                )
            )
            raise
        summary = _summary(
            experiment,
            profile,
            rig,
            ex,
            status,
            reason,
            seed,
            time.perf_counter() - wall0,
            limits,
            recorder,
        )
        recorder.finish(summary)
    return RunResult(run_dir, summary)


def _machine(experiment: Any, resolve_macro: Callable[[str], Any]) -> Any:
    run = experiment.run
    if getattr(run, "use", None) is not None and not hasattr(run, "states"):
        return resolve_macro(run.use).bind(dict(run.with_))
    return run


def _summary(
    experiment: Any,
    profile: Any,
    rig: Any,
    ex: Executor,
    status: str,
    reason: str,
    seed: int,
    wall: float,
    limits: Limits,
    recorder: Recorder,
) -> Summary:
    pose = rig.true_pose() if rig.kind == "simulated" else rig.estimated_pose()
    final = {
        "x_um": float(pose[0]) * 1e6,
        "y_um": float(pose[1]) * 1e6,
        "theta_deg": math.degrees(float(pose[2])),
    }
    goal = error = None
    if experiment.goal is not None:
        g = experiment.goal
        goal = {"x_um": g.x * 1e6, "y_um": g.y * 1e6, "theta_deg": math.degrees(g.theta)}
        dtheta = (pose[2] - g.theta + math.pi) % (2 * math.pi) - math.pi
        error = {
            "position_um": math.hypot(pose[0] - g.x, pose[1] - g.y) * 1e6,
            "angle_deg": abs(math.degrees(dtheta)),
        }
    return Summary(
        status=status,
        reason=reason,
        seed=seed,
        virtual_time_s=rig.time,
        wall_time_s=wall,
        final_pose=final,
        goal=goal,
        error=error,
        max_force_uN=ex.max_force * 1e6,
        force_limit_uN=limits.force * 1e6,
        events=dict(sorted(ex.event_counts.items())),
        experiment=experiment.name,
        profile=profile.name,
        samples=recorder.samples,
        frames=recorder.frames,
        micropush_version=__version__,
    )
