"""The straight_push macros: the paper's on probes alone, micropush's on the camera."""

from __future__ import annotations

import math

import pytest


@pytest.mark.parametrize(
    ("macro", "theta0", "um", "deg"),
    [
        ("straight_push", 3.0, 5.0, 1.0),
        ("straight_push_paper", -8.0, 10.0, 2.5),
    ],
)
def test_it_reaches_the_goal(
    micropush_lab, part_at, macro: str, theta0: float, um: float, deg: float
) -> None:  # type: ignore[no-untyped-def]
    run = micropush_lab.run_macro(macro, with_={"goal_y": "400 um"}, seed=3, **part_at(theta0))
    assert run.status == "succeeded", run.reason
    _, y, theta = run.final_pose_true
    assert abs(y - 400e-6) <= um * 1e-6
    assert abs(math.degrees(theta)) <= deg
    assert run.max_force < 20e-6
    sources = {e["detail"] for e in run.events_of("estimate")}
    assert sources == ({"probe"} if macro.endswith("_paper") else {"camera"})


def test_a_part_it_cannot_reach_fails_it(micropush_lab, part_at) -> None:  # type: ignore[no-untyped-def]
    """A part 2 mm off to the side: the first probe finds nothing."""
    start = part_at(0.0)
    start["scene"] = {
        "pose": {"x": "2 mm", "y": "0 um", "theta": "0 deg"},
        "pusher_start": ["0 um", "-700 um"],
    }
    run = micropush_lab.run_macro("straight_push_paper", **start)
    assert run.status == "failed"
