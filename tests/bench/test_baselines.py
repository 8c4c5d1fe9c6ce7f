"""The off-the-shelf baseline benched beside micropush's detectors: river's Page-Hinkley."""

from __future__ import annotations

import numpy as np

from micropush.bench.baselines import PAGE_HINKLEY, PageHinkleyDetector, page_hinkley_set
from micropush.bench.detectors import ALPHAS, DELTAS, THRESHOLDS, tune_page_hinkley
from micropush.bench.traces import DEFAULT, run_trace
from micropush.loader import resolve_profile


def _step(
    at_s: float, size_N: float, n: int = 20_000, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 1e4
    return t, 2e-6 + 0.05e-6 * rng.standard_normal(len(t)) + np.where(t >= at_s, size_N, 0.0)


def test_page_hinkley_finds_a_lasting_shift_and_not_noise() -> None:
    det = PageHinkleyDetector("obstacle", *PAGE_HINKLEY["obstacle"])
    t, f = _step(1.0, 6e-6)
    events = det.detect(t, f)
    assert len(events) == 1 and 1.0 <= events[0].t < 1.01
    assert events[0].type == "obstacle" and events[0].detector == "page_hinkley"
    t, f = _step(5.0, 0.0)
    assert det.detect(t, f) == []
    down = PageHinkleyDetector("loss_of_object", *PAGE_HINKLEY["loss_of_object"])
    # its forgetting factor lets it see a drop smaller than delta, once its sums settled
    t, f = _step(3.0, -2e-6, n=40_000)
    found = down.detect(t, f)
    assert len(found) == 1 and 3.0 <= found[0].t < 3.05


def test_the_set_has_a_factory_per_event() -> None:
    factories = page_hinkley_set(1e4)
    assert factories is not None and set(factories) == set(PAGE_HINKLEY)
    assert factories["contact"]().mode == "up"


def test_tuning_picks_from_its_grid_on_labelled_runs() -> None:
    profile = resolve_profile("simulated")
    traces = [run_trace(profile, DEFAULT, scene, 7) for scene in ("free", "obstacle")]
    chosen = tune_page_hinkley(traces)
    assert set(chosen) == {"contact", "obstacle", "loss_of_object"}
    for mode, delta, threshold, alpha in chosen.values():
        assert mode in ("up", "down")
        assert delta in DELTAS and threshold in THRESHOLDS and alpha in ALPHAS
