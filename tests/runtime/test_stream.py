"""Streamed moves in a run: the ``stream`` action turns without stopping under the armed
guard on every built-in profile, a stream whose commands stop coming stops the stage and
aborts the run with its record intact, and a stream that reaches its box's edge does so
too."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from micropush.loader import load_experiment, resolve_macro, resolve_profile
from micropush.record import read_events, read_signals, read_summary
from micropush.resources import builtin_file, builtin_names
from micropush.runtime.session import run_experiment
from micropush.spec.profile import FaultSpec

ZIGZAG = Path(str(builtin_file("experiments", "stream_zigzag")))


@pytest.mark.parametrize("name", builtin_names("hardware_profiles"))
def test_the_zigzag_streams_as_one_move_with_no_false_event(
    name: str, serve: Any, tmp_path: Path
) -> None:
    experiment = load_experiment(ZIGZAG)
    with serve(resolve_profile(name), experiment) as profile:
        result = run_experiment(experiment, profile, resolve_macro, out_dir=tmp_path / "run")
    assert result.summary.status == "succeeded", result.summary.reason
    events = read_events(result.run_dir)
    moves = [e for e in events if e["type"] == "move"]
    assert len(moves) == 1 and moves[0]["streamed"]  # armed once
    commands = [e for e in events if e["type"] == "command"]
    assert len(commands) == pytest.approx(2.0 / 0.033, abs=2)
    assert [c["velocity_um_per_s"][1] > 0 for c in commands[:4]] == [True, False, True, False]
    end = next(e for e in events if e["type"] == "move_end")
    assert (end["detail"], end["reason"]) == ("arrived", "duration")
    detected = {"contact", "loss_of_object", "obstacle", "break_away", "force_limit", "fault"}
    assert not [e for e in events if e["type"] in detected]
    stage = read_signals(result.run_dir)["stage"]
    span = stage[commands[0]["sample"] : end["sample"]]
    assert np.ptp(span[:, 0]) > 200e-6  # 283 um to the right
    # up and down along y; on a rig that takes commands when they arrive (PI, the target)
    # the halves of a period differ by the host's jitter, so y may drift a little
    assert np.ptp(span[:, 1]) < 50e-6


def _variant(tmp_path: Path, old: str, new: str) -> Path:
    text = ZIGZAG.read_text()
    assert old in text
    path = tmp_path / "variant.yaml"
    path.write_text(text.replace(old, new))
    return path


def test_a_stream_whose_commands_are_lost_aborts_with_its_record(tmp_path: Path) -> None:
    experiment = load_experiment(ZIGZAG)
    base = resolve_profile("simulated")
    fault = FaultSpec(device="stage", kind="command_loss", at="0.5 s")
    lossy = base.model_copy(update={"faults": [fault]})
    result = run_experiment(experiment, lossy, resolve_macro, out_dir=tmp_path / "run")
    summary = read_summary(result.run_dir)
    assert summary.status == "aborted"
    assert "commands stopped coming" in summary.reason, summary.reason
    events = read_events(result.run_dir)
    end = next(e for e in events if e["type"] == "move_end")
    assert (end["detail"], end["reason"]) == ("aborted", "silence")
    lost = [c for c in events if c["type"] == "command" and c["sample"] >= 5000]
    last = max(c["sample"] for c in events if c["type"] == "command" and c["sample"] < 5000)
    # the stage stopped one timeout (100 ms) after the last command that arrived, and
    # its braking: 0.141 mm/s along x at the stepper's 20 mm/s**2
    braking = round(0.2e-3 / 2**0.5 / 0.02 * 1e4)
    assert lost and 1000 <= end["sample"] - last <= 1000 + braking + 2
    stage = read_signals(result.run_dir)["stage"]
    assert len(stage) > end["sample"] + 200  # the record runs on past the stop
    assert np.ptp(stage[end["sample"] + 100 :], axis=0).max() < 1e-9  # held


def test_a_stream_that_reaches_its_reach_aborts_the_run(tmp_path: Path) -> None:
    experiment = load_experiment(_variant(tmp_path, 'reach: "400 um"', 'reach: "50 um"'))
    result = run_experiment(
        experiment, resolve_profile("simulated"), resolve_macro, out_dir=tmp_path / "run"
    )
    assert result.summary.status == "aborted"
    assert "edge of its travel box" in result.summary.reason
    stage = read_signals(result.run_dir)["stage"]
    start = stage[0]
    assert np.abs(stage[:, 0] - start[0]).max() <= 50e-6 + 1e-6
