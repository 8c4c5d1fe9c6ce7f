"""The find macro: the pushed edge from three probes, without vision."""

from __future__ import annotations

import math

import numpy as np
import pytest

from micropush.mechanics import fit_edge


def _scene(theta_deg: float, x_um: float = 0.0) -> dict[str, object]:
    return {
        "pose": {"x": f"{x_um} um", "y": "0 um", "theta": f"{theta_deg} deg"},
        "pusher_start": ["0 um", "-600 um"],
    }


@pytest.mark.parametrize("theta_deg", [-4.0, 0.0, 2.5])
def test_find_measures_the_edge_of_a_turned_part(micropush_lab, theta_deg: float) -> None:  # type: ignore[no-untyped-def]
    run = micropush_lab.run_macro("find", scene=_scene(theta_deg))
    assert run.status == "succeeded", run.reason
    (probe,) = run.events_of("probe")
    true_theta = run.poses[probe["sample"], 2]
    assert math.degrees(probe["value"] - true_theta) == pytest.approx(0.0, abs=0.3)
    assert probe["touches"] == 3
    assert probe["extent_um"] == pytest.approx(300.0, abs=5.0)
    half = 250e-6
    near_y = run.poses[probe["sample"], 1] - half / math.cos(true_theta)
    assert probe["y_um"] * 1e-6 == pytest.approx(near_y, abs=2e-6)
    assert run.max_force < 5.8e-6  # below the break-away: the probes leave the part


def test_find_fails_when_a_probe_misses_the_part(micropush_lab) -> None:  # type: ignore[no-untyped-def]
    run = micropush_lab.run_macro("find", scene=_scene(0.0, x_um=200.0))
    assert run.status == "failed"
    (probe,) = run.events_of("probe")
    assert probe["touches"] == 2


def test_fit_edge_is_a_total_least_squares_line() -> None:
    theta = math.radians(3.0)
    along = np.array([-150e-6, 0.0, 150e-6])
    pts = np.stack([along * math.cos(theta), -250e-6 + along * math.sin(theta)], axis=1)
    centre, angle, extent = fit_edge(pts, 0.0)
    assert angle == pytest.approx(theta, abs=1e-9)
    assert extent == pytest.approx(300e-6, rel=1e-9)
    assert centre == pytest.approx([0.0, -250e-6], abs=1e-12)
    _, flipped, _ = fit_edge(pts[::-1], math.pi)
    assert flipped == pytest.approx(theta + math.pi, abs=1e-9)


def test_find_keeps_its_probes_on_a_smaller_part(micropush_lab) -> None:  # type: ignore[no-untyped-def]
    small = {
        "shape": {"rectangle": {"width": "300 um", "height": "300 um"}},
        "weight": "0.4 uN",
        "nominal_pose": {"x": "0 um", "y": "0 um", "theta": "0 deg"},
    }
    run = micropush_lab.run_macro("find", scene=_scene(1.5), workpiece=small)
    assert run.status == "succeeded", run.reason
    (probe,) = run.events_of("probe")
    assert probe["touches"] == 3
    assert probe["extent_um"] == pytest.approx(0.6 * 300.0, abs=5.0)  # 0.3 of it each side
