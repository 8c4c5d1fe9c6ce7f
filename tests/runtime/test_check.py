"""``micropush profiles`` and ``micropush check-profile``: what a lab runs before an
experiment to see which rigs there are and whether one answers."""

from __future__ import annotations

import json

import pytest
from repo_paths import REPO

from micropush.cli import main
from micropush.loader import load_experiment, resolve_profile
from micropush.runtime.check import check_profile
from micropush.spec.profile import FaultSpec

ROOT = REPO.root
EXPERIMENT = load_experiment(ROOT / "experiments" / "push_once.yaml")


def test_profiles_lists_each_built_in_profile(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["profiles", "--json"]) == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    names = {row["name"] for row in rows}
    assert "simulated" in names
    sim = next(row for row in rows if row["name"] == "simulated")
    assert sim["capabilities"] == sorted(resolve_profile("simulated").capabilities())
    assert sim["link"] == "embedded" and sim["guard"] == "device"
    assert main(["profiles"]) == 0
    text = capsys.readouterr().out
    assert "simulated (simulated): embedded; guards on the device" in text


def test_a_simulated_rig_checks_out(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check-profile", "simulated"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "profile 'simulated' (simulated): embedded"
    assert "  stage: ok: simulated stage of profile 'simulated'" in lines
    noise = next(line for line in lines if line.startswith("  force_noise_uN:"))
    measured = float(noise.split()[1])
    assert 0.03 < measured < 0.07  # the profile states 0.05 uN
    assert lines[-1] == "ok"


def test_devices_that_do_not_answer_are_each_named() -> None:
    faults = [
        FaultSpec(device="camera", kind="no_connection"),
        FaultSpec(device="stage", kind="no_connection"),
    ]
    profile = resolve_profile("simulated").model_copy(update={"faults": faults})
    report = check_profile(profile, EXPERIMENT)
    assert not report.ok
    state = {d.name: d.ok for d in report.devices}
    assert state == {"stage": False, "force": True, "guard": True, "camera": False}
    assert report.lines()[-1] == "FAILED"


def test_a_sensor_reading_nan_is_a_problem() -> None:
    faults = [FaultSpec(device="force", kind="nan", at="0.05 s")]
    profile = resolve_profile("simulated").model_copy(update={"faults": faults})
    report = check_profile(profile, EXPERIMENT)
    assert all(d.ok for d in report.devices)
    assert report.problems == ["the force reading is not finite"] and not report.ok
