"""The paper's align macro: against a movable hexagonal reference R (side 530 um,
pushing paper, sec. 4.3), the part ends flat against R's front edge."""

from __future__ import annotations

import math

import numpy as np

from micropush.record import read_truth

APOTHEM = 530e-6 * math.sqrt(3) / 2


def _reference(supports_seed: int) -> dict[str, object]:
    """The movable hexagon R, its flat near edge 100 um beyond the block's far edge."""
    return {
        "kind": "part",
        "name": "reference",
        "shape": {"regular": {"sides": 6, "side": "530 um"}},
        "pose": {"x": "0 um", "y": f"{(350e-6 + APOTHEM) * 1e6:.3f} um", "theta": "0 deg"},
        "weight": "6.3 uN",
        "supports": {"seed": supports_seed},
        "friction": {"adhesion": "33 uN"},
    }


def test_the_part_ends_flat_against_the_reference(micropush_lab, part_at) -> None:  # type: ignore[no-untyped-def]
    reference = _reference(7)
    run = micropush_lab.run_macro("align_paper", seed=1, **part_at(4.0, objects=[reference]))
    assert run.status == "succeeded", run.reason
    ref = read_truth(run.path)["pose_reference"]
    _, y, theta = run.final_pose_true
    assert abs(math.degrees(theta - ref[-1, 2])) < 0.3
    gap = (ref[-1, 1] - APOTHEM) - (y + 250e-6 * math.cos(theta))
    assert abs(gap) < 3e-6
    moved = np.hypot(ref[:, 0] - ref[0, 0], ref[:, 1] - ref[0, 1])
    assert float(moved.max()) < 1e-6
    assert len(run.events_of("obstacle")) >= 7  # the meeting and three pairs of turns


def test_micropush_align_lays_the_part_flat_without_moving_the_reference(  # type: ignore[no-untyped-def]
    micropush_lab, part_at
) -> None:
    reference = _reference(11)
    keywords = part_at(-7.0, objects=[reference], supports_seed=None)
    run = micropush_lab.run_macro("align", seed=5, **keywords)
    assert run.status == "succeeded", run.reason
    ref = read_truth(run.path)["pose_reference"]
    _, y, theta = run.final_pose_true
    assert abs(math.degrees(theta - ref[-1, 2])) < 0.03
    gap = (ref[-1, 1] - APOTHEM) - (y + 250e-6 * math.cos(theta))
    assert abs(gap) < 1e-6
    moved = np.hypot(ref[:, 0] - ref[0, 0], ref[:, 1] - ref[0, 1])
    assert float(moved.max()) < 1e-6
    pressed = run.events_of("pressed")
    assert len(pressed) >= 2 and all(e["value"] < 8.5e-6 for e in pressed)
    assert run.max_force < 12e-6
