"""A sensor that fails at run time stops motion and ends the run aborted, record intact."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from repo_paths import REPO

from micropush.loader import load_experiment, resolve_macro, resolve_profile
from micropush.record import read_events, read_signals, read_summary, read_truth
from micropush.runtime import run_experiment
from micropush.spec.profile import FaultSpec

ROOT = REPO.root


def _run(tmp_path: Path, kind: str, at: float):  # type: ignore[no-untyped-def]
    experiment = load_experiment(ROOT / "experiments" / "push_once.yaml")
    profile = resolve_profile("simulated").model_copy(
        update={"faults": [FaultSpec(device="force", kind=kind, at=f"{at} s")]}
    )
    return run_experiment(experiment, profile, resolve_macro, out_dir=tmp_path / "run")


@pytest.mark.parametrize("how", ["nan", "stall"])
def test_sensor_fault_aborts_and_stops(tmp_path: Path, how: str) -> None:
    after = 8000  # during the push (contact is at about 0.66 s = 6600 samples)
    result = _run(tmp_path, how, after / 10_000.0)
    s = read_summary(result.run_dir)
    assert s.status == "aborted"
    assert "fault" in s.reason
    assert s.events.get("fault") == 1
    fault = next(e for e in read_events(result.run_dir) if e["type"] == "fault")
    expected = after if how == "nan" else after + 100 - 1  # 10 ms of one repeated value
    assert abs(fault["sample"] - expected) <= 1
    # the device guard stopped the stage right after the fault; the run ended once
    # motion had stopped, with the record complete up to then
    assert fault["stop_sample"] - fault["sample"] <= 3
    sig = read_signals(result.run_dir)
    assert len(sig["t"]) == s.samples > fault["stop_sample"]
    y = read_truth(result.run_dir)["stage_actual"][:, 1]
    lag = 0.2e-3 / (2 * np.pi * 100.0)  # the carriage catching up with the stopped setpoint
    assert y[-1] - y[fault["stop_sample"]] < lag + 0.05e-6
    assert s.final_pose_true is not None and s.final_pose_true.y_um < 300.0


def test_devices_that_do_not_answer_abort_the_run_naming_each(tmp_path: Path) -> None:
    experiment = load_experiment(ROOT / "experiments" / "push_once.yaml")
    faults = [
        FaultSpec(device="camera", kind="no_connection"),
        FaultSpec(device="stage", kind="no_connection"),
    ]
    profile = resolve_profile("simulated").model_copy(update={"faults": faults})
    result = run_experiment(experiment, profile, resolve_macro, out_dir=tmp_path / "run")
    s = read_summary(result.run_dir)
    assert s.status == "aborted" and s.samples == 0
    assert "2 device(s) could not be reached" in s.reason
    assert "camera: simulated camera: no answer" in s.reason
    assert "stage: simulated stage: no answer" in s.reason
