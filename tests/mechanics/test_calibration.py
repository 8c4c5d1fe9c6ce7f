"""The simulated rig against the measurements of paper 001, section 3.

Seeded 100 um pushes of the default 500 um silicon block through the whole simulated
chain (stages, cantilever, sensor), read the way the lab read them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from repo_paths import REPO

from micropush.bench.pushes import force_statistics
from micropush.loader import load_experiment, load_profile
from micropush.mechanics.quasistatic import breakaway_force
from micropush.mechanics.supports import make_supports

ROOT = REPO.root
H = 250e-6
SQUARE = np.array([[-H, -H], [H, -H], [H, H], [-H, H]])
OFFSET = 0.2e-3


@pytest.fixture(scope="module")
def rig_specs() -> tuple[Any, Any]:
    return (
        load_experiment(ROOT / "experiments" / "push_once.yaml"),
        load_profile(ROOT / "hardware_profiles" / "simulated.yaml"),
    )


@pytest.fixture(scope="module")
def central(rig_specs: tuple[Any, Any]) -> dict[str, float]:
    return force_statistics(*rig_specs, seeds=range(10))


def test_central_push_forces_match_the_paper(central: dict[str, float]) -> None:
    assert central["sequences"] == 10
    assert 1.6 <= central["mean_force_uN"] <= 2.8  # paper: about 2.2 uN
    assert 4.5 <= central["breakaway_peak_uN"] <= 7.0  # paper: about 5.8 uN
    assert 0.15 <= central["relative_std"] <= 0.35  # paper: about 25 % in a sequence
    assert central["breakaway_peak_uN"] > 1.5 * central["mean_force_uN"]


def test_central_push_shows_stick_slip(central: dict[str, float]) -> None:
    assert central["slip_events_per_push"] >= 20
    assert 0.1 <= central["stuck_fraction"] <= 0.9
    # a saw-tooth: slow rises, sudden drops
    assert central["drop_skew"] < -0.1


def test_off_centre_push_needs_about_half_the_force(
    rig_specs: tuple[Any, Any], central: dict[str, float]
) -> None:
    off = force_statistics(*rig_specs, seeds=range(5), offset=OFFSET)
    ratio = off["mean_force_uN"] / central["mean_force_uN"]
    assert 0.4 <= ratio <= 0.6


def breakaway_ratio(points: np.ndarray, a: np.ndarray) -> float:
    """Break-away force 0.2 mm off centre over that at the centre (frictionless tip)."""

    def f(d: float) -> float:
        return breakaway_force(points, a, (d, -H), (0.0, 1.0))

    return f(OFFSET) / f(0.0)


def test_support_model_choice() -> None:
    """Why the asperity model: only concentrated loads give paper 001's factor of two."""
    corners = make_supports(SQUARE, model="corners")
    assert breakaway_ratio(corners.points, corners.shares) == pytest.approx(0.82, abs=0.01)
    grid = make_supports(SQUARE, model="uniform", count=6400)
    assert breakaway_ratio(grid.points, grid.shares) == pytest.approx(0.65, abs=0.02)
    asperities = make_supports(SQUARE)  # the default: 12 asperities, concentration 3
    assert 0.4 <= breakaway_ratio(asperities.points, asperities.shares) <= 0.6
