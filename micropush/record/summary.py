"""The ``summary.json`` contract: how a run ended, in the units people read.

Positions are in µm, angles in degrees and forces in µN, as the field names say.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict

from micropush.events import RunStatus

__all__ = ["Pose", "PoseError", "StopStats", "Summary"]


class _Strict(BaseModel):
    """Base of the summary models: unknown fields are errors, numbers must be finite."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class Pose(_Strict):
    """A planar pose of the workpiece: position in µm, orientation in degrees."""

    x_um: float
    y_um: float
    theta_deg: float


class PoseError(_Strict):
    """Distance between final pose and goal: position in µm, angle in degrees."""

    position_um: float
    angle_deg: float


class StopStats(_Strict):
    """The guarded moves that ended on an event: how soon motion stopped after it.

    ``latency_ms_*`` run from the event's sample to the sample on which the stage's
    motion ended; ``travel_um_max`` is the largest distance the stage, as it reports its
    position, moved after an event.
    """

    guard_site: Literal["device", "host"]
    count: int
    latency_ms_median: float | None
    latency_ms_max: float | None
    travel_um_max: float | None


class Summary(_Strict):
    """The content of ``summary.json``, written once when a run ends.

    Attributes:
        status: how the run ended; ``succeeded`` needs the machine to end there and, with
            a goal, the rig's pose estimate within the goal's tolerances.
        reason: a short human-readable explanation of the status.
        seed: the random seed the run was made with.
        virtual_time_s: run time at the end, in s (simulated time in a simulation).
        wall_time_s: wall-clock duration of the run, in s (not reproducible).
        final_pose: the rig's estimate of the part's final pose (camera frames), if any.
        final_pose_true: the simulator's true final pose (simulated rigs only).
        goal: the target pose, if the experiment had one.
        error: the estimate's distance from the goal, if there was both.
        error_true: the true pose's distance from the goal (simulated rigs only).
        stops: the guarded moves that ended on an event.
        max_force_uN: largest measured contact force, in µN.
        force_limit_uN: the force limit in effect, in µN.
        events: number of events recorded, by event kind.
        experiment: name of the experiment.
        profile: name of the hardware profile.
        samples: number of sample rows in ``signals.h5``.
        frames: number of camera frames in ``signals.h5``.
        micropush_version: version of micropush that wrote the run.
    """

    status: RunStatus
    reason: str
    seed: int
    virtual_time_s: float
    wall_time_s: float
    final_pose: Pose | None
    final_pose_true: Pose | None = None
    goal: Pose | None
    error: PoseError | None
    error_true: PoseError | None = None
    stops: StopStats | None = None
    max_force_uN: float
    force_limit_uN: float
    events: dict[str, int]
    experiment: str
    profile: str
    samples: int
    frames: int
    micropush_version: str
