"""What the macro tests share: a 500 um block at a given angle, as run_macro's keywords."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest


def _part_at(
    theta_deg: float,
    *,
    objects: list[dict[str, Any]] | None = None,
    supports_seed: int | None = 7,
    **settings: Any,
) -> dict[str, Any]:
    """run_macro keywords: the block at the origin turned by ``theta_deg``, known to the
    plan at that pose, resting on the support set of ``supports_seed`` (None: drawn from
    the run's seed), the pusher 700 um before it, ``objects`` beside it and the
    experiment ``settings`` given."""
    pose = {"x": "0 um", "y": "0 um", "theta": f"{theta_deg} deg"}
    workpiece = {
        "shape": {"rectangle": {"width": "500 um", "height": "500 um"}},
        "thickness": "200 um",
        "weight": "1.1 uN",
        "nominal_pose": pose,
    }
    scene: dict[str, Any] = {
        "pose": pose,
        "supports": {"seed": supports_seed},
        "pusher_start": ["0 um", "-700 um"],
    }
    if objects:
        scene["objects"] = objects
    out: dict[str, Any] = {"workpiece": workpiece, "scene": scene}
    if settings:
        out["settings"] = settings
    return out


@pytest.fixture
def part_at() -> Callable[..., dict[str, Any]]:
    """A function of the block's angle (deg) giving run_macro's keywords."""
    return _part_at
