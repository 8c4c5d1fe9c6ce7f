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
    # the paper's tip (as in zesch_straight_push): side pushes at 30 deg inside its cone
    start = part_at(theta0, tip_friction=0.8)
    run = micropush_lab.run_macro(macro, with_={"goal_y": "400 um"}, seed=3, **start)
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


def _rotary_profile(tmp_path) -> str:  # type: ignore[no-untyped-def]
    from micropush.resources import builtin_file

    source = builtin_file("hardware_profiles", "simulated")
    assert source is not None
    text = source.read_text().replace("name: simulated", "name: simulated_rotary", 1)
    text = text.replace("rotation_stage:\n  enabled: false", "rotation_stage:\n  enabled: true")
    assert "enabled: true" in text
    path = tmp_path / "simulated_rotary.yaml"
    path.write_text(text)
    return str(path)


def test_the_rotation_stage_turns_out_the_angle(micropush_lab, part_at, tmp_path) -> None:  # type: ignore[no-untyped-def]
    run = micropush_lab.run_macro(
        "straight_push_rotary",
        with_={"goal_y": "400 um"},
        seed=3,
        profile=_rotary_profile(tmp_path),
        **part_at(12.0, tip_friction=0.8),
    )
    assert run.status == "succeeded", run.reason
    _, y, theta = run.final_pose_true
    assert abs(y - 400e-6) <= 3e-6 and abs(math.degrees(theta)) <= 0.5
    turns = run.events_of("rotate")
    assert turns and turns[0]["value"] == pytest.approx(math.radians(-12.0), abs=math.radians(1))
    assert {"run.push", "run.turn"} <= set(run.states())


def test_a_rotation_needs_a_rotation_stage(micropush_lab, part_at) -> None:  # type: ignore[no-untyped-def]
    from micropush.errors import ConfigError

    with pytest.raises(ConfigError, match="needs the 'rotation' capability"):
        micropush_lab.run_macro("straight_push_rotary", **part_at(0.0))
