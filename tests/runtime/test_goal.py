"""Success is judged on what the rig delivers: the camera's pose estimate against the
goal's tolerances; the simulator's truth is only reported beside it."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
from repo_paths import REPO

from micropush.loader import load_experiment, resolve_macro, resolve_profile
from micropush.runtime import run_experiment
from micropush.spec.experiment import GoalSpec

ROOT = REPO.root


def with_goal(**goal: Any) -> Any:
    e = load_experiment(ROOT / "experiments" / "push_once.yaml")
    return e.model_copy(update={"goal": GoalSpec(**goal)})


def run(experiment: Any, out: Path) -> Any:
    return run_experiment(experiment, resolve_profile("simulated"), resolve_macro, out_dir=out)


def test_the_shipped_goal_is_reached_on_the_estimate(tmp_path: Path) -> None:
    s = run(load_experiment(ROOT / "experiments" / "push_once.yaml"), tmp_path / "r").summary
    assert s.status == "succeeded" and "within the goal's tolerances" in s.reason
    assert s.error is not None and s.error_true is not None
    assert s.error.position_um <= 25.0 and s.error.angle_deg <= 5.0
    assert s.final_pose is not None and s.final_pose_true is not None
    expected = math.hypot(s.final_pose.x_um - s.goal.x_um, s.final_pose.y_um - s.goal.y_um)
    assert s.error.position_um == pytest.approx(expected)


def test_a_goal_far_away_fails(tmp_path: Path) -> None:
    s = run(with_goal(x="1 km", y="300 um"), tmp_path / "r").summary
    assert s.status == "failed"
    assert s.reason.startswith("goal missed: the estimate is 99999999")
    assert "(tolerances 10 um, 2 deg)" in s.reason


def test_the_tolerances_decide(tmp_path: Path) -> None:
    e = load_experiment(ROOT / "experiments" / "push_once.yaml")
    first = run(e, tmp_path / "a").summary
    assert first.error is not None
    # a tolerance just below the error that was reached fails the same run
    tight = e.goal.model_copy(update={"tolerance_position": first.error.position_um * 0.5e-6})
    s = run(e.model_copy(update={"goal": tight}), tmp_path / "b").summary
    assert s.status == "failed" and "goal missed" in s.reason
    assert s.error == first.error  # the same run, the same estimate
