"""The orient macros: the paper's open-loop side push, and micropush's closed loop on
the camera's estimate (pushing paper, sec. 4; Table 1's setting: theta0 = -30 deg in
micropush's frame, d = 0.2 mm, dy = d sin theta0 = 0.1 mm, a tip friction in the paper's
0.5-2.5)."""

from __future__ import annotations

import math

import pytest


def _final_deg(run) -> float:  # type: ignore[no-untyped-def]
    return math.degrees(run.final_pose_true[2])


def test_a_larger_alpha_turns_the_part_further_towards_zero(micropush_lab, part_at) -> None:  # type: ignore[no-untyped-def]
    finals = []
    for alpha in (0, 30, 45):
        run = micropush_lab.run_macro(
            "orient_paper", with_={"alpha": f"{alpha} deg"}, **part_at(-30.0, tip_friction=0.8)
        )
        assert run.status == "succeeded", run.reason
        assert len(run.events_of("probe")) == 1  # open loop: it looks once
        finals.append(_final_deg(run))
    assert -30.0 < finals[0] < finals[1] < finals[2] < 0.0


def test_the_mirror_image_turns_the_other_way(micropush_lab, part_at) -> None:  # type: ignore[no-untyped-def]
    run = micropush_lab.run_macro("orient_paper", **part_at(30.0, tip_friction=0.8))
    assert run.status == "succeeded", run.reason
    assert 0.0 < _final_deg(run) < 30.0


@pytest.mark.parametrize("theta0", [-30.0, 12.0])
def test_the_closed_loop_reaches_its_tolerance(micropush_lab, part_at, theta0: float) -> None:  # type: ignore[no-untyped-def]
    run = micropush_lab.run_macro("orient", **part_at(theta0, tip_friction=0.8))
    assert run.status == "succeeded", run.reason
    assert abs(_final_deg(run)) < 1.0
    estimates = run.events_of("estimate")
    assert abs(math.degrees(estimates[-1]["value"])) <= 0.5
    assert len(estimates) >= 2
    assert run.max_force < 20e-6
