"""Every shipped experiment runs to success on the simulated profile."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from repo_paths import REPO

from micropush.loader import load_experiment, resolve_macro, resolve_profile
from micropush.record import read_events, read_signals, read_truth
from micropush.runtime import run_experiment

ROOT = REPO.root
EXPERIMENTS = sorted((ROOT / "experiments").glob("*.yaml"))


def _run(path: Path, out: Path):  # type: ignore[no-untyped-def]
    experiment = load_experiment(path)
    return run_experiment(
        experiment,
        resolve_profile(experiment.profile),
        lambda name: resolve_macro(name),
        out_dir=out,
    )


@pytest.mark.parametrize("path", EXPERIMENTS, ids=[p.stem for p in EXPERIMENTS])
def test_experiment_succeeds(path: Path, tmp_path: Path) -> None:
    result = _run(path, tmp_path / "run")
    assert result.summary.status == "succeeded", result.summary.reason


def test_meeting_the_reference_part_steps_the_force(tmp_path: Path) -> None:
    # paper 001 Fig. 8a: about 1.5 uN while pushing the block alone, about 16 uN once it
    # pushes the reference part too
    _run(ROOT / "experiments" / "push_into_reference.yaml", tmp_path / "run")
    sig = read_signals(tmp_path / "run") | read_truth(tmp_path / "run")
    force, touch, contact = sig["force"], sig["obstacle"], sig["contact"]
    start = int(np.argmax(contact > 0))
    meet = int(np.argmax(touch > 0))
    assert start < meet, "the block must be pushed before it meets the reference"
    alone = float(np.mean(force[start + 1000 : meet]))
    both = float(np.mean(force[meet + 1000 : meet + 3000]))
    assert 1.0e-6 < alone < 4.0e-6
    assert 10e-6 < both < 25e-6


def test_the_obstacle_detector_stops_the_push_before_the_reference_moves(
    tmp_path: Path,
) -> None:
    result = _run(ROOT / "experiments" / "push_until_obstacle.yaml", tmp_path / "run")
    sig = read_signals(tmp_path / "run")
    truth = read_truth(tmp_path / "run")
    met = float(sig["t"][int(np.argmax(truth["obstacle"] > 0))])
    stop = next(e for e in read_events(tmp_path / "run") if e["type"] == "obstacle")
    assert 0.0 < stop["t"] - met < 0.03
    # the device guard stopped the stage within a few samples of the event
    assert stop["stop_sample"] - stop["sample"] <= 3
    # stopped while the force is still far below what moving the reference takes: the
    # reference part has not moved
    assert result.summary.max_force_uN < 10.0
    ref = truth["pose_reference"]
    assert float(np.max(np.hypot(*(ref[:, :2] - ref[0, :2]).T))) < 0.5e-6
