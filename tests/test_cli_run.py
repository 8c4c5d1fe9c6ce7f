"""End-to-end tests of ``micropush run``: closing line, exit status, the run directory."""

from __future__ import annotations

import contextlib
import io
import math
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from repo_paths import REPO

from micropush.cli import main
from micropush.loader import load_experiment, resolve_profile
from micropush.record import (
    compare_runs,
    read_events,
    read_frames,
    read_resolved,
    read_signals,
    read_summary,
    read_transitions,
    read_truth,
)

ROOT = REPO.root
PUSH_ONCE = ROOT / "experiments" / "push_once.yaml"
FIXTURES = Path(__file__).resolve().parent / "fixtures"
RUN_FILES = (
    "experiment.yaml",
    "profile.yaml",
    "signals.h5",
    "events.jsonl",
    "transitions.jsonl",
    "summary.json",
)
CHANNELS = ("t", "force", "stage", "zero")
TRUTH = ("force_true", "stage_actual", "pose_workpiece", "contact", "obstacle", "slipping")
CLOSING = re.compile(
    r"^(?P<status>succeeded|failed|aborted): (?P<reason>.+); "
    r"final pose x=(?P<x>-?\d+\.\d) um y=(?P<y>-?\d+\.\d) um theta=(?P<theta>-?\d+\.\d\d) deg; "
    r"max force (?P<force>\d+\.\d\d) uN"
)


def run_cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    status = main(["run", *args, "--no-progress"])
    out, err = capsys.readouterr()
    return status, out, err


def closing_line(out: str) -> re.Match[str]:
    lines = [line for line in out.splitlines() if line.strip()]
    assert len(lines) == 1, out
    match = CLOSING.match(lines[0])
    assert match is not None, lines[0]
    return match


@pytest.fixture(scope="module")
def push_once_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int, str]:
    run_dir = tmp_path_factory.mktemp("push_once") / "run"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = main(["run", str(PUSH_ONCE), "--out", str(run_dir), "--no-progress"])
    return run_dir, status, out.getvalue()


@pytest.fixture(scope="module")
def spec() -> Any:
    return load_experiment(PUSH_ONCE)


def test_push_once_succeeds_with_a_closing_line(push_once_run: tuple[Path, int, str]) -> None:
    run_dir, status, out = push_once_run
    assert status == 0
    m = closing_line(out)
    s = read_summary(run_dir)
    assert m["status"] == s.status == "succeeded"
    assert float(m["x"]) == pytest.approx(s.final_pose.x_um, abs=0.051)
    assert float(m["y"]) == pytest.approx(s.final_pose.y_um, abs=0.051)
    assert float(m["theta"]) == pytest.approx(s.final_pose.theta_deg, abs=0.0051)
    assert float(m["force"]) == pytest.approx(s.max_force_uN, abs=0.0051)
    assert str(run_dir) in out


def test_push_once_run_directory_is_complete(push_once_run: tuple[Path, int, str]) -> None:
    run_dir, _, _ = push_once_run
    for name in RUN_FILES:
        assert (run_dir / name).is_file(), name
        assert (run_dir / name).stat().st_size > 0, name
    experiment, profile = read_resolved(run_dir)
    assert experiment["name"] == "push_once" and experiment["seed"] == 1
    assert profile["name"] == "simulated"


def test_push_once_summary_contract(push_once_run: tuple[Path, int, str], spec: Any) -> None:
    run_dir, _, _ = push_once_run
    s = read_summary(run_dir)
    floor_uN = resolve_profile("simulated").detectors["contact"].floor * 1e6
    limit_uN = spec.limits.force * 1e6
    assert s.status == "succeeded"
    assert s.seed == spec.seed
    assert s.experiment == "push_once" and s.profile == "simulated"
    assert s.virtual_time_s > 0 and s.wall_time_s > 0
    assert s.goal is not None and s.error is not None
    assert s.goal.x_um == pytest.approx(spec.goal.x * 1e6)
    assert s.goal.y_um == pytest.approx(spec.goal.y * 1e6)
    expected_error = math.hypot(s.final_pose.x_um - s.goal.x_um, s.final_pose.y_um - s.goal.y_um)
    assert s.error.position_um == pytest.approx(expected_error)
    assert s.error.angle_deg == pytest.approx(abs(s.final_pose.theta_deg - s.goal.theta_deg))
    assert s.force_limit_uN == pytest.approx(limit_uN) == 20.0
    assert floor_uN < s.max_force_uN < limit_uN
    assert s.events.get("contact") == 1
    assert "force_limit" not in s.events and "fault" not in s.events
    assert s.frames > 0
    # the approach's guarded move stopped on the device, 2 samples after the contact
    assert s.stops is not None and s.stops.guard_site == "device" and s.stops.count == 1
    assert s.stops.latency_ms_max == pytest.approx(0.2)
    contact = next(e for e in read_events(run_dir) if e["type"] == "contact")
    assert s.stops.travel_um_max == pytest.approx(contact["travel_after_event_um"])


def test_push_once_signals(push_once_run: tuple[Path, int, str]) -> None:
    run_dir, _, _ = push_once_run
    s = read_summary(run_dir)
    sig = read_signals(run_dir)
    truth = read_truth(run_dir)
    assert set(sig) == set(CHANNELS)  # what the rig measured, and nothing else
    assert set(truth) == set(TRUTH)
    for name in CHANNELS:
        assert len(sig[name]) == s.samples, name
    for name in TRUTH:
        assert len(truth[name]) == s.samples, name
    assert sig["stage"].shape == (s.samples, 2)
    assert truth["pose_workpiece"].shape == (s.samples, 3)
    dt = 1.0 / resolve_profile("simulated").sample_rate
    t = sig["t"]
    assert np.all(np.diff(t) > 0)
    np.testing.assert_allclose(np.diff(t), dt, rtol=1e-6)
    assert t[-1] == pytest.approx(s.virtual_time_s)
    assert s.samples == round(s.virtual_time_s / dt)
    assert np.all(np.isfinite(sig["force"]))
    # The summary's final pose is the camera's estimate, final_pose_true the last true pose.
    x, y, theta = truth["pose_workpiece"][-1]
    assert s.final_pose_true is not None and s.final_pose is not None
    assert s.final_pose_true.x_um == pytest.approx(x * 1e6)
    assert s.final_pose_true.y_um == pytest.approx(y * 1e6)
    assert s.final_pose_true.theta_deg == pytest.approx(math.degrees(theta))
    frames = read_frames(run_dir)
    est = frames["pose"][-5:]
    assert s.final_pose.x_um == pytest.approx(float(np.mean(est[:, 0])) * 1e6, abs=1e-6)
    assert s.final_pose.y_um == pytest.approx(float(np.mean(est[:, 1])) * 1e6, abs=1e-6)
    # the camera's 0.6 um pixel noise: within a few um and a few tenths of a degree
    assert abs(s.final_pose.x_um - s.final_pose_true.x_um) < 3.0
    assert abs(s.final_pose.y_um - s.final_pose_true.y_um) < 3.0
    assert abs(s.final_pose.theta_deg - s.final_pose_true.theta_deg) < 0.5


def test_push_once_pushes_the_part_about_300_um_and_it_stays(
    push_once_run: tuple[Path, int, str],
) -> None:
    run_dir, _, _ = push_once_run
    sig = read_signals(run_dir) | read_truth(run_dir)
    pose, contact, t = sig["pose_workpiece"], sig["contact"], sig["t"]
    pushed = pose[-1, 1] - pose[0, 1]
    assert 250e-6 <= pushed <= 320e-6
    assert abs(pose[-1, 0] - pose[0, 0]) < 20e-6
    # The retract pulls the tip off the part; from then on the part does not move.
    retract_t = next(r["t"] for r in read_transitions(run_dir) if r["to"] == "retract")
    k = int(np.searchsorted(t, retract_t))
    assert contact[k] == 1
    lift_off = k + int(np.flatnonzero(contact[k:] == 0)[0])
    assert lift_off - k < 50  # within 5 ms of starting the retract
    assert not contact[lift_off:].any()
    np.testing.assert_array_equal(pose[lift_off:], np.repeat(pose[-1:], len(pose) - lift_off, 0))
    # ... while the stage went back the full retract distance.
    assert sig["stage"][k, 1] - sig["stage"][-1, 1] == pytest.approx(100e-6, abs=0.1e-6)


def test_push_once_events_and_transitions(push_once_run: tuple[Path, int, str]) -> None:
    run_dir, _, _ = push_once_run
    s = read_summary(run_dir)
    events = read_events(run_dir)
    counts: dict[str, int] = {}
    for ev in events:
        counts[ev["type"]] = counts.get(ev["type"], 0) + 1
        assert 0 <= ev["sample"] < s.samples
    assert counts == s.events
    path = [(r["from"], r["to"], r["event"]) for r in read_transitions(run_dir)]
    assert path == [
        ("tare", "approach", "done"),
        ("approach", "push", "contact"),
        ("push", "retract", "done"),
        ("retract", "succeeded", "done"),
    ]


def test_push_once_as_a_subprocess(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "micropush",
            "run",
            str(PUSH_ONCE),
            "--out",
            str(run_dir),
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    m = closing_line(proc.stdout)
    assert m["status"] == "succeeded"
    assert "Traceback" not in proc.stderr
    assert read_summary(run_dir).status == "succeeded"
    for name in RUN_FILES:
        assert (run_dir / name).is_file(), name


def test_same_seed_same_record(
    push_once_run: tuple[Path, int, str],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    first, _, _ = push_once_run
    second = tmp_path / "again"
    status, _, _ = run_cli(capsys, str(PUSH_ONCE), "--out", str(second), "--seed", "1")
    assert status == 0
    assert compare_runs(first, second) == []


def test_other_seed_other_record(
    push_once_run: tuple[Path, int, str],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    first, _, _ = push_once_run
    other = tmp_path / "other"
    status, _, _ = run_cli(capsys, str(PUSH_ONCE), "--out", str(other), "--seed", "2")
    assert status in (0, 1)
    assert read_summary(other).seed == 2
    diffs = compare_runs(first, other)
    assert any(d.startswith("/samples/force:") for d in diffs), diffs
    a, b = read_signals(first)["force"], read_signals(other)["force"]
    n = min(len(a), len(b))
    assert not np.array_equal(a[:n], b[:n])


def test_no_contact_within_max_distance_fails(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    # The part truly lies 150 um beyond its nominal pose: the approach runs out of travel.
    run_dir = tmp_path / "run"
    status, out, err = run_cli(capsys, str(FIXTURES / "displaced_part.yaml"), "--out", str(run_dir))
    assert status == 1, err
    m = closing_line(out)
    assert m["status"] == "failed"
    assert "max_distance" in m["reason"]
    s = read_summary(run_dir)
    assert s.status == "failed" and "max_distance" in s.reason
    assert "contact" not in s.events
    last = read_transitions(run_dir)[-1]
    assert (last["from"], last["to"], last["event"]) == ("approach", "failed", "distance")


def test_max_distance_is_the_advance_from_the_standoff(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    # ApproachAction: "The advance stops after max_distance (m) with the distance event".
    # Standoff 50 um, max_distance 30 um: the advance ends 20 um short of the part.
    fixture = FIXTURES / "short_approach.yaml"
    spec = load_experiment(fixture)
    approach = spec.run.states["approach"].action
    near_edge_y = spec.workpiece.nominal_pose.y + float(
        np.min(spec.workpiece.shape.vertices()[:, 1])
    )
    start_y = near_edge_y - approach.standoff
    run_dir = tmp_path / "run"
    status, out, _ = run_cli(capsys, str(fixture), "--out", str(run_dir))
    stage_y = read_signals(run_dir)["stage"][:, 1]
    contacts = [e for e in read_events(run_dir) if e["type"] == "contact"]
    advance = stage_y[contacts[0]["sample"]] - start_y if contacts else float("nan")
    assert not contacts, (
        f"contact after advancing {advance * 1e6:.1f} um from the standoff "
        f"point; max_distance is {approach.max_distance * 1e6:.0f} um"
    )
    assert status == 1
    assert closing_line(out)["status"] == "failed"
    assert stage_y.max() - start_y == pytest.approx(approach.max_distance, abs=1e-6)


@pytest.mark.parametrize(
    "profile",
    [
        "simulated",
        "hardware_profiles/simulated.yaml",
        str(ROOT / "hardware_profiles" / "simulated.yaml"),
    ],
)
def test_profile_by_name_or_file(
    profile: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.chdir(ROOT)
    run_dir = tmp_path / "run"
    status, out, err = run_cli(
        capsys, str(FIXTURES / "approach_wait.yaml"), "--out", str(run_dir), "--profile", profile
    )
    assert status == 0, err
    assert closing_line(out)["status"] == "succeeded"
    assert read_summary(run_dir).profile == "simulated"
    assert read_resolved(run_dir)[1]["name"] == "simulated"


def test_unknown_profile_is_a_one_line_error(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    run_dir = tmp_path / "run"
    status, out, err = run_cli(capsys, str(PUSH_ONCE), "--out", str(run_dir), "--profile", "nosuch")
    assert status == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "nosuch" in lines[0]
    assert "Traceback" not in err
    assert not (run_dir / "summary.json").exists()


def test_out_dir_that_holds_files_is_refused(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "keep.txt").write_text("mine")
    status, _, err = run_cli(capsys, str(PUSH_ONCE), "--out", str(run_dir))
    assert status == 2
    assert "--out" in err and "Traceback" not in err
    assert sorted(p.name for p in run_dir.iterdir()) == ["keep.txt"]


def test_missing_experiment_file_is_exit_2(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    status, _, err = run_cli(capsys, str(tmp_path / "nope.yaml"), "--out", str(tmp_path / "r"))
    assert status == 2
    assert "nope.yaml" in err and "Traceback" not in err
