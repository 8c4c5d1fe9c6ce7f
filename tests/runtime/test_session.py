"""Tests of one run: macros by ``use:``, seeds, callbacks and the summary's figures."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from repo_paths import REPO

from micropush.loader import load_experiment, resolve_macro, resolve_profile
from micropush.record import (
    read_events,
    read_resolved,
    read_signals,
    read_summary,
    read_transitions,
    read_truth,
)
from micropush.runtime.session import RunResult, run_experiment
from micropush.units import parse_quantity

from .zero import tare_zero

FIXTURES = REPO.fixtures


def run(name: str, out: Path, **kwargs: Any) -> tuple[RunResult, Any]:
    experiment = load_experiment(FIXTURES / f"{name}.yaml")
    result = run_experiment(
        experiment, resolve_profile("simulated"), resolve_macro, out_dir=out / name, **kwargs
    )
    return result, experiment


def push_distance(experiment: Any) -> float:
    with_ = (
        experiment.run.with_
        if hasattr(experiment.run, "with_")
        else (experiment.run.states["align"].with_)
    )
    return parse_quantity(with_["push_distance"], "length")


@pytest.fixture(scope="module")
def nested(tmp_path_factory: pytest.TempPathFactory) -> tuple[RunResult, Any]:
    return run("nested_macro", tmp_path_factory.mktemp("nested"))


def test_macro_as_a_state_succeeds(nested: tuple[RunResult, Any]) -> None:
    result, _ = nested
    assert result.summary.status == "succeeded"
    assert read_summary(result.run_dir) == result.summary
    assert result.summary.events.get("contact") == 1


def test_nested_machine_transitions_are_recorded(nested: tuple[RunResult, Any]) -> None:
    result, _ = nested
    records = read_transitions(result.run_dir)
    inner = [r for r in records if r["machine"] != "run"]
    outer = [r for r in records if r["machine"] == "run"]
    assert inner and all(r["machine"].endswith("approach_push_retract") for r in inner)
    assert len({r["machine"] for r in inner}) == 1
    assert [(r["from"], r["to"], r["event"]) for r in inner] == [
        ("approach", "push", "contact"),
        ("push", "retract", "done"),
        ("retract", "succeeded", "done"),
    ]
    assert [(r["from"], r["to"], r["event"]) for r in outer] == [
        ("tare", "align", "done"),
        ("align", "succeeded", "succeeded"),
    ]
    # In time order: the outer state ends when the inner machine does.
    assert records[-1] == outer[-1]
    assert outer[-1]["t"] == inner[-1]["t"]
    assert [r["t"] for r in records] == sorted(r["t"] for r in records)
    contact = next(e for e in read_events(result.run_dir) if e["type"] == "contact")
    assert contact["state"].endswith("approach_push_retract.approach")


def test_macro_parameter_sets_the_push(nested: tuple[RunResult, Any]) -> None:
    result, experiment = nested
    pose = read_truth(result.run_dir)["pose_workpiece"]
    pushed = pose[-1, 1] - pose[0, 1]
    distance = push_distance(experiment)
    assert distance < 150e-6  # not the macro's 300 um default
    assert distance - 10e-6 < pushed <= distance + 1e-6


def test_macro_as_the_whole_run_succeeds(tmp_path: Path) -> None:
    result, experiment = run("use_macro", tmp_path)
    assert result.summary.status == "succeeded", result.summary.reason
    records = read_transitions(result.run_dir)
    assert [(r["from"], r["to"]) for r in records] == [
        ("approach", "push"),
        ("push", "retract"),
        ("retract", "succeeded"),
    ]
    pose = read_truth(result.run_dir)["pose_workpiece"]
    distance = push_distance(experiment)
    assert distance - 10e-6 < pose[-1, 1] - pose[0, 1] <= distance + 1e-6


def test_seed_defaults_to_the_experiment_and_can_be_overridden(tmp_path: Path) -> None:
    default, experiment = run("displaced_part", tmp_path / "a")
    assert default.summary.seed == experiment.seed
    assert read_resolved(default.run_dir)[0]["seed"] == experiment.seed
    other, _ = run("displaced_part", tmp_path / "b", seed=experiment.seed + 11)
    assert other.summary.seed == experiment.seed + 11
    assert read_resolved(other.run_dir)[0]["seed"] == experiment.seed + 11
    assert not np.array_equal(
        read_signals(default.run_dir)["force"], read_signals(other.run_dir)["force"]
    )


def test_on_block_sees_virtual_time_and_state(tmp_path: Path) -> None:
    seen: list[tuple[float, str]] = []
    notices: list[str] = []
    result, _ = run(
        "approach_wait", tmp_path, on_block=lambda t, s: seen.append((t, s)), notice=notices.append
    )
    times = [t for t, _ in seen]
    assert times == sorted(times) and times[-1] == pytest.approx(result.summary.virtual_time_s)
    states = {s for _, s in seen}
    assert {"run.tare", "run.approach", "run.hold"} <= states
    assert notices == []  # nothing to say on the simulator


def test_max_force_is_the_largest_tared_force(tmp_path: Path) -> None:
    # The part is out of reach: the tip never touches anything, so the largest contact
    # force is the sensor noise about the tared zero (0.05 uN rms), not its raw offset.
    result, _ = run("displaced_part", tmp_path)
    s = result.summary
    assert "contact" not in s.events
    events = read_events(result.run_dir)
    tares = [e for e in events if e["type"] == "tare"]
    sig = read_signals(result.run_dir)
    force = sig["force"]
    # every sample after the first tare, about the zero in force when it was recorded
    # (a tare's own samples are taken about the zero before it)
    zero = tare_zero(len(force), events)
    first = tares[0]["sample"]
    tared_max = float(np.max(np.abs(force[first + 1 :] - zero[first + 1 :])))
    assert s.max_force_uN == pytest.approx(tared_max * 1e6, rel=1e-9)


def test_default_run_dirs_started_together_never_collide(tmp_path: Path) -> None:
    # runs of the same experiment and seed in the same second, in parallel: each claims
    # its own directory by creating it
    import multiprocessing

    from micropush.runtime.session import default_run_dir

    with multiprocessing.get_context("fork").Pool(4) as pool:
        dirs = pool.starmap(default_run_dir, [("same", 1, tmp_path)] * 16)
    assert len(set(dirs)) == 16
    assert all(Path(d).is_dir() and not any(Path(d).iterdir()) for d in dirs)
    assert len({Path(d).name.split("-seed1")[0] for d in dirs}) <= 2  # one stamp or two
