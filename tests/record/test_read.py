"""Tests of the summary contract, the run-record readers and compare_runs."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
from pydantic import ValidationError

from micropush.errors import RunError
from micropush.record import (
    Summary,
    compare_runs,
    read_events,
    read_resolved,
    read_signals,
    read_summary,
    read_transitions,
)
from micropush.runtime.recorder import Channel, Recorder

CHANNELS = [Channel("t", "s"), Channel("force", "N"), Channel("stage", "m", width=2)]


def summary_dict(**overrides: Any) -> dict[str, Any]:
    data: dict[str, Any] = {
        "status": "failed",
        "reason": "force limit",
        "seed": 3,
        "virtual_time_s": 0.05,
        "wall_time_s": 0.5,
        "final_pose": {"x_um": 0.0, "y_um": 0.0, "theta_deg": 0.0},
        "goal": None,
        "error": None,
        "max_force_uN": 21.0,
        "force_limit_uN": 20.0,
        "events": {"limit": 1},
        "experiment": "e",
        "profile": "p",
        "samples": 50,
        "frames": 0,
        "micropush_version": "0.1.0",
    }
    data.update(overrides)
    return data


def make_run(
    run_dir: Path,
    *,
    force_scale: float = 1.0,
    event_kind: str = "limit",
    wall_time_s: float = 0.5,
    seed: int = 3,
    stage_gain: float = 1.0,
) -> Path:
    """A small run record; the keyword arguments let a test change one thing."""
    with Recorder(run_dir, CHANNELS, None, deterministic=True) as rec:
        rec.write_resolved({"seed": seed}, {"k_N_per_m": 8.0})
        t = np.arange(50) / 1000.0
        rec.append(
            {
                "t": t,
                "force": force_scale * np.sin(t),
                "stage": np.column_stack([t, stage_gain * t]),
            },
            0.05,
        )
        rec.event({"kind": event_kind, "t": 0.05, "wall_time_s": wall_time_s})
        rec.transition({"source": "push", "dest": "abort"})
        rec.finish(summary_dict(wall_time_s=wall_time_s, seed=seed))
    return run_dir


# --------------------------------------------------------------------------- the model


def test_summary_accepts_the_contract() -> None:
    s = Summary.model_validate(
        summary_dict(
            goal={"x_um": 1, "y_um": 2, "theta_deg": 3},
            error={"position_um": 0.5, "angle_deg": 0.1},
        )
    )
    assert s.goal is not None and s.goal.theta_deg == 3.0
    assert s.error is not None and s.error.position_um == 0.5
    assert Summary.model_validate_json(s.model_dump_json()) == s


@pytest.mark.parametrize(
    "bad",
    [
        {"status": "done"},
        {"colour": "red"},
        {"final_pose": {"x_um": 0, "y_um": 0, "theta_deg": 0, "z_um": 0}},
        {"max_force_uN": math.nan},
        {"events": {"limit": 1.5}},
    ],
)
def test_summary_rejects(bad: dict[str, Any]) -> None:
    with pytest.raises(ValidationError):
        Summary.model_validate(summary_dict(**bad))


def test_summary_requires_every_field() -> None:
    data = summary_dict()
    del data["seed"]
    with pytest.raises(ValidationError, match="seed"):
        Summary.model_validate(data)


# --------------------------------------------------------------------------- readers


def test_readers(tmp_path: Path) -> None:
    run = make_run(tmp_path / "run")
    summary = read_summary(run)
    assert summary.status == "failed" and summary.samples == 50
    signals = read_signals(run)
    assert set(signals) == {"t", "force", "stage"}
    assert signals["stage"].shape == (50, 2)
    assert read_events(run) == [{"kind": "limit", "t": 0.05, "wall_time_s": 0.5}]
    assert read_transitions(run) == [{"source": "push", "dest": "abort"}]
    experiment, profile = read_resolved(run)
    assert experiment == {"seed": 3} and profile == {"k_N_per_m": 8.0}


def test_read_summary_missing_or_invalid(tmp_path: Path) -> None:
    with pytest.raises(RunError, match="did not finish"):
        read_summary(tmp_path)
    (tmp_path / "summary.json").write_text(json.dumps(summary_dict(status="done")))
    with pytest.raises(RunError, match="not a valid run summary"):
        read_summary(tmp_path)


def test_read_signals_without_a_file(tmp_path: Path) -> None:
    with pytest.raises(RunError, match="no signal file"):
        read_signals(tmp_path)


def test_read_events_skips_a_truncated_last_line(tmp_path: Path) -> None:
    (tmp_path / "events.jsonl").write_text('{"a": 1}\n{"b": 2}\n{"c": ')
    assert read_events(tmp_path) == [{"a": 1}, {"b": 2}]
    assert read_transitions(tmp_path) == []  # no file


def test_read_events_rejects_a_corrupt_line(tmp_path: Path) -> None:
    (tmp_path / "events.jsonl").write_text('{"a": 1}\n{"b": \n{"c": 3}\n')
    with pytest.raises(RunError, match=r"events\.jsonl:2: not valid JSON"):
        read_events(tmp_path)
    (tmp_path / "events.jsonl").write_text("[1, 2]\n")
    with pytest.raises(RunError, match=r"events\.jsonl:1: expected a JSON object"):
        read_events(tmp_path)


# --------------------------------------------------------------------------- compare_runs


def test_same_record_compares_equal(tmp_path: Path) -> None:
    a = make_run(tmp_path / "a", wall_time_s=0.5)
    b = make_run(tmp_path / "b", wall_time_s=9.0)  # wall time is not part of the record
    assert compare_runs(a, b) == []


def test_signal_difference_is_reported(tmp_path: Path) -> None:
    a = make_run(tmp_path / "a")
    b = make_run(tmp_path / "b", stage_gain=1.0 + 1e-15)
    diffs = compare_runs(a, b)
    assert len(diffs) == 1
    assert diffs[0].startswith("/samples/stage:") and "first at row" in diffs[0]


def test_tiny_force_difference_is_reported(tmp_path: Path) -> None:
    a = make_run(tmp_path / "a")
    b = make_run(tmp_path / "b", force_scale=np.nextafter(1.0, 2.0))
    assert any(d.startswith("/samples/force:") for d in compare_runs(a, b))


def test_event_and_summary_differences_are_reported(tmp_path: Path) -> None:
    a = make_run(tmp_path / "a")
    b = make_run(tmp_path / "b", event_kind="contact", seed=4)
    diffs = compare_runs(a, b)
    assert "events[0].kind: 'limit' vs 'contact'" in diffs
    assert "summary.seed: 3 vs 4" in diffs
    assert "experiment.yaml.seed: 3 vs 4" in diffs


def test_missing_parts_are_reported(tmp_path: Path) -> None:
    a = make_run(tmp_path / "a")
    b = make_run(tmp_path / "b")
    (b / "summary.json").unlink()
    with (b / "events.jsonl").open("a") as fh:
        fh.write('{"kind": "extra"}\n')
    diffs = compare_runs(a, b)
    assert any(d.startswith("summary: only one run") for d in diffs)
    assert "events: 1 records vs 2" in diffs


def test_dtype_and_attribute_differences_are_reported(tmp_path: Path) -> None:
    a = make_run(tmp_path / "a")
    b = tmp_path / "b"
    chans = [Channel("t", "s"), Channel("force", "mN"), Channel("stage", "m", np.float32, 2)]
    with Recorder(b, chans, None, deterministic=True) as rec:
        rec.write_resolved({"seed": 3}, {"k_N_per_m": 8.0})
        t = np.arange(50) / 1000.0
        rec.append({"t": t, "force": np.sin(t), "stage": np.column_stack([t, t])}, 0.05)
        rec.event({"kind": "limit", "t": 0.05})
        rec.transition({"source": "push", "dest": "abort"})
        rec.finish(summary_dict())
    diffs = compare_runs(a, b)
    assert "/samples/force attr unit: 'N' vs 'mN'" in diffs
    assert "/samples/stage: dtype float64 vs float32" in diffs
    with h5py.File(a / "signals.h5", "r") as f:
        assert "created" not in f.attrs
