"""Tests of the safety supervisor and of runs that break a force or travel limit."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from repo_paths import REPO

from micropush.errors import HardwareError, SafetyViolation
from micropush.loader import load_experiment, resolve_macro, resolve_profile
from micropush.record import (
    read_events,
    read_resolved,
    read_signals,
    read_summary,
    read_transitions,
    read_truth,
)
from micropush.runtime.safety import Limits, Supervisor
from micropush.runtime.session import run_experiment
from micropush.signals.bank import DetectorBank

from .zero import tare_zero

FIXTURES = REPO.fixtures
RUN_FILES = (
    "experiment.yaml",
    "profile.yaml",
    "signals.h5",
    "events.jsonl",
    "transitions.jsonl",
    "summary.json",
)
LIMITS = Limits(force=20e-6, x=(-1e-3, 2e-3), y=(-5e-3, 100e-6))


# --------------------------------------------------------------- supervisor


@pytest.mark.parametrize("target", [(0.0, 0.0), (-1e-3, -5e-3), (2e-3, 100e-6)])
def test_targets_inside_the_box_pass(target: tuple[float, float]) -> None:
    Supervisor(LIMITS).check_target(target)


@pytest.mark.parametrize(
    ("target", "axis"),
    [
        ((0.0, 100.1e-6), "y"),
        ((0.0, -5.1e-3), "y"),
        ((2.1e-3, 0.0), "x"),
        ((-1.2e-3, 0.0), "x"),
        ((float("nan"), 0.0), "x"),
    ],
)
def test_targets_outside_the_box_are_refused(target: tuple[float, float], axis: str) -> None:
    with pytest.raises(SafetyViolation) as info:
        Supervisor(LIMITS).check_target(target)
    assert isinstance(info.value, HardwareError)
    message = str(info.value)
    assert "travel" in message and f"{axis} target" in message


def test_the_bank_watches_the_force_limit_on_the_tared_force() -> None:
    bank = DetectorBank([], 10_000.0, force_limit=LIMITS.force, fault_stall=10e-3)
    bank.tare(1e-6)
    det = bank.force_limit
    assert det.event == "force_limit" and det.threshold == LIMITS.force
    force = 1e-6 + np.array([1e-6, 19.9e-6, -20e-6, 25e-6])
    t = np.arange(4) * 1e-4
    rows, _ = bank.scan(t, force)
    events = [bank.event(r, t) for r in rows]
    assert [(e.type, e.sample) for e in events] == [("force_limit", 2)]


# --------------------------------------------------------------- whole runs


def run_fixture(name: str, tmp_path: Path) -> tuple[Path, Any]:
    experiment = load_experiment(FIXTURES / f"{name}.yaml")
    result = run_experiment(
        experiment, resolve_profile("simulated"), resolve_macro, out_dir=tmp_path / name
    )
    return result.run_dir, experiment


def assert_complete(run_dir: Path) -> None:
    for name in RUN_FILES:
        assert (run_dir / name).is_file(), name
    s = read_summary(run_dir)
    sig = read_signals(run_dir)
    assert all(len(v) == s.samples for v in sig.values())
    experiment, profile = read_resolved(run_dir)
    assert experiment and profile


@pytest.fixture(scope="module")
def force_limit_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Any]:
    return run_fixture("force_limit", tmp_path_factory.mktemp("force_limit"))


def test_force_limit_aborts_the_run(force_limit_run: tuple[Path, Any]) -> None:
    run_dir, experiment = force_limit_run
    s = read_summary(run_dir)
    assert s.status == "aborted"
    assert "force limit" in s.reason
    assert s.force_limit_uN == pytest.approx(experiment.limits.force * 1e6)
    assert s.events.get("force_limit") == 1
    assert s.max_force_uN >= s.force_limit_uN
    assert_complete(run_dir)


def test_force_limit_event_is_the_first_sample_over_the_limit(
    force_limit_run: tuple[Path, Any],
) -> None:
    run_dir, experiment = force_limit_run
    events = read_events(run_dir)
    tare = next(e for e in events if e["type"] == "tare")
    contact = next(e for e in events if e["type"] == "contact")
    event = next(e for e in events if e["type"] == "force_limit")
    assert event["state"].endswith("push")
    sig = read_signals(run_dir)
    # the force limit is taken about the tare alone, never the tracked drift
    tared = np.abs(sig["force"] - tare_zero(len(sig["force"]), events))
    over = np.flatnonzero(tared[tare["sample"] + 1 :] >= experiment.limits.force)
    assert event["sample"] == tare["sample"] + 1 + int(over[0])
    assert event["sample"] > contact["sample"]
    # The device guard stopped the stage on the sample after the event (0.2 mm/s stops
    # within 2 samples at 1 m/s**2); the run aborted once motion had ended.
    assert event["stop_sample"] == event["sample"] + 2
    assert event["t"] == pytest.approx(sig["t"][event["sample"]])
    truth = read_truth(run_dir)
    y = truth["stage_actual"][:, 1]
    assert np.ptp(y[event["stop_sample"] + 200 :]) < 0.01e-6  # still: motion stopped
    # No transition into the push's successors: the push ends in aborted, on the event.
    transitions = read_transitions(run_dir)
    assert all(r["to"] != "retract" for r in transitions)
    assert (transitions[-1]["from"], transitions[-1]["to"]) == ("push", "aborted")
    assert transitions[-1]["event"] == "force_limit"


@pytest.fixture(scope="module")
def travel_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Any]:
    return run_fixture("travel_limit", tmp_path_factory.mktemp("travel_limit"))


def test_travel_limit_aborts_before_the_push_moves(travel_run: tuple[Path, Any]) -> None:
    run_dir, experiment = travel_run
    s = read_summary(run_dir)
    assert s.status == "aborted"
    assert "travel" in s.reason
    y_max = experiment.limits.travel.y[1]
    sig = read_signals(run_dir)
    assert sig["stage"][:, 1].max() <= y_max
    assert read_truth(run_dir)["stage_actual"][:, 1].max() <= y_max
    # The push never started: the record ends with the block the contact stopped in.
    contact = next(e for e in read_events(run_dir) if e["type"] == "contact")
    assert contact["stop_sample"] < len(sig["t"]) <= contact["stop_sample"] + 500
    assert "force_limit" not in s.events
    assert_complete(run_dir)


def test_travel_limit_is_an_event_and_the_machine_ends_aborted(
    travel_run: tuple[Path, Any],
) -> None:
    run_dir, experiment = travel_run
    (refused,) = [e for e in read_events(run_dir) if e["type"] == "travel_limit"]
    assert "travel limit: y target" in refused["detail"]
    assert refused["target_um"][1] > experiment.limits.travel.y[1] * 1e6
    assert refused["state"].endswith("push")
    last = read_transitions(run_dir)[-1]
    assert (last["from"], last["to"], last["event"]) == ("push", "aborted", "travel_limit")
    assert last["t"] == pytest.approx(refused["t"])
