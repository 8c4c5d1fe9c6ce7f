"""Slow drift of the sensor zero during a long approach: tracked or not, it fires no
contact; untracked, the detectors raise their levels for it."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from repo_paths import REPO

from micropush.loader import load_experiment, resolve_macro, resolve_profile
from micropush.record import read_events, read_signals, read_truth
from micropush.runtime.session import run_experiment
from micropush.signals.bank import UNTRACKED_ZERO_S

FIXTURES = REPO.fixtures
DRIFT = 0.05e-6  # N/sqrt(s): five times the default, 0.35 uN std over a 50 s approach
SEED = 2


def slow_approach(track: bool, out: Path) -> tuple[dict[str, np.ndarray], list[dict[str, Any]]]:
    """A 40 s approach at 10 um/s with the profile's default detectors."""
    exp = load_experiment(FIXTURES / "approach_wait.yaml")
    action = exp.run.states["approach"].action
    action.standoff, action.speed, action.max_distance = 400e-6, 10e-6, 600e-6
    exp.detectors = {}
    profile = resolve_profile("simulated").model_copy(deep=True)
    profile.sensor.offset_drift = DRIFT
    profile.baseline.track = track
    result = run_experiment(exp, profile, resolve_macro, seed=SEED, out_dir=out)
    assert result.summary.status == "succeeded"
    signals = read_signals(result.run_dir) | read_truth(result.run_dir)
    return signals, read_events(result.run_dir)


def moving_mean(x: np.ndarray, n: int) -> np.ndarray:
    c = np.concatenate([[0.0], np.cumsum(x)])
    return (c[n:] - c[:-n]) / n


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[bool, Any]:
    root = tmp_path_factory.mktemp("drift")
    return {track: slow_approach(track, root / str(track)) for track in (True, False)}


def last_tare(events: list[dict[str, Any]]) -> dict[str, Any]:
    return [e for e in events if e["type"] == "tare"][-1]


def test_tracked_zero_follows_the_offset_and_contact_is_true(runs: dict[bool, Any]) -> None:
    sig, events = runs[True]
    touch = int(np.argmax(sig["contact"] > 0))
    assert sig["contact"][touch] > 0, "the approach never touched the part"
    (contact,) = [e for e in events if e["type"] == "contact"]
    # 0.3 uN at 8 N/m x 10 um/s is 3.75 ms of loading after the touch
    assert touch < contact["sample"] < touch + 150
    # before the touch the measured force is the sensor offset plus noise
    start = last_tare(events)["sample"] + 1
    n = 2000  # 0.2 s means: the noise averaged out to 0.002 uN
    offset = moving_mean(sig["force"][start:touch], n)
    zero = sig["zero"][start + n - 1 : touch]
    assert float(np.max(np.abs(offset - zero))) < 0.12e-6
    # ... while the offset itself wandered further than the contact level
    assert float(np.ptp(offset)) > 0.3e-6


def test_untracked_drift_raises_the_contact_level_instead(runs: dict[bool, Any]) -> None:
    # without tracking, the zero taken by the tare must last a whole push: the detectors
    # add k_zero x the drift over UNTRACKED_ZERO_S to their levels, so the drift fires no
    # false contact, and the true one comes later than with tracking
    sig, events = runs[False]
    (contact,) = [e for e in events if e["type"] == "contact"]
    assert np.any(sig["contact"][: contact["sample"] + 1] > 0)
    np.testing.assert_array_equal(
        sig["zero"][last_tare(events)["sample"] + 1 :], last_tare(events)["value"]
    )
    k_zero = resolve_profile("simulated").detectors["contact"].k_zero
    assert contact["value"] >= k_zero * DRIFT * math.sqrt(UNTRACKED_ZERO_S)
    (tracked,) = [e for e in runs[True][1] if e["type"] == "contact"]
    assert contact["sample"] > tracked["sample"]
