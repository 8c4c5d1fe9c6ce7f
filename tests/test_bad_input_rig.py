"""Bad input at the rig seam: one located line and exit status 2 from ``validate`` and
from ``run`` alike, before anything moves.

A profile field belonging to another kind, a kind with no installed backend, a guard
latency below zero or not a whole number of samples, a bandwidth of zero, a device
guard on a rig that has none, and an experiment needing a capability its profile lacks.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from repo_paths import REPO

from micropush.cli import main

ROOT = REPO.root
SIMULATED = (ROOT / "hardware_profiles" / "simulated.yaml").read_text()


def profile(tmp_path: Path, text: str, name: str = "p.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def line_of(path: Path, needle: str) -> int:
    return next(i for i, line in enumerate(path.read_text().splitlines(), 1) if needle in line)


def both(path: Path, capsys: pytest.CaptureFixture[str], experiment: Path | None = None):
    """``validate`` on the file, and ``run`` (of the experiment, on this profile): exit 2
    with the same located lines, no traceback."""
    assert main(["validate", str(experiment or path)]) == 2
    out = capsys.readouterr()
    assert "Traceback" not in out.out + out.err
    validated = [ln for ln in out.out.splitlines() if ln.strip()]
    args = [
        "run",
        str(experiment or ROOT / "experiments" / "push_once.yaml"),
        "--no-progress",
        "--out",
        str(path.parent / "run"),
    ]
    if experiment is None:
        args += ["--profile", str(path)]
    assert main(args) == 2
    err = capsys.readouterr()
    assert "Traceback" not in err.out + err.err
    ran = [ln for ln in err.err.splitlines() if ln.strip()]
    assert not (path.parent / "run").exists()  # nothing started
    return validated, ran


def test_a_field_of_another_kind(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = profile(tmp_path, 'name: lab\nkind: simulated\ncan:\n  channel: "can0"\n')
    validated, ran = both(path, capsys)
    assert (
        validated
        == ran
        == [
            f"{path}:3:1: can: belongs to rt profiles, not to a simulated profile; a simulated "
            "profile has: baseline, block, camera, contacts, description, detectors, faults, "
            "guard, kind, limits, name, pacing, pusher, rotation_stage, runtime, sample_rate, "
            "sensor, stages"
        ]
    )


def test_a_kind_with_no_backend(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], ghost_kind: str
) -> None:
    path = profile(tmp_path, f"name: lab\nkind: {ghost_kind}\n")
    validated, ran = both(path, capsys)
    assert (
        validated
        == ran
        == [
            f"{path}:2:7: kind: no backend for kind 'ghost' is installed (its driver "
            "micropush_ghost_driver.rig is missing)"
        ]
    )


@pytest.mark.parametrize(
    ("latency", "message"),
    [
        (
            '"0.15 ms"',
            "0.15 ms is 1.5 samples at 10000 Hz; expected a whole number of "
            "samples (multiples of 0.1 ms)",
        ),
        ('"-0.1 ms"', "must not be negative"),
    ],
)
def test_a_guard_latency_that_is_no_whole_number_of_samples(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], latency: str, message: str
) -> None:
    path = profile(tmp_path, SIMULATED.replace('  latency: "0.1 ms"', f"  latency: {latency}"))
    validated, ran = both(path, capsys)
    n = line_of(path, "  latency:")
    assert len(validated) == 1 and validated == ran
    assert validated[0].startswith(f"{path}:{n}:12: guard.latency: ")
    assert message in validated[0]


def test_a_bandwidth_of_zero(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = profile(tmp_path, SIMULATED.replace('bandwidth: "100 Hz"', 'bandwidth: "0 Hz"'))
    validated, ran = both(path, capsys)
    n = line_of(path, 'bandwidth: "0 Hz"')
    assert validated == ran
    assert validated[0].startswith(f"{path}:{n}:16: stages.y.bandwidth: ")


def test_a_device_guard_on_a_host_guarded_kind(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = profile(tmp_path, "name: lab\nkind: pi\nguard:\n  site: device\n")
    assert main(["validate", str(path)]) == 2
    out = capsys.readouterr().out.splitlines()
    assert (
        f"{path}:4:9: guard.site: a pi rig has no fast loop that stops the stage itself; "
        "expected site: host" in out
    )


def test_an_experiment_needing_a_camera_the_profile_lacks(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    nocam = profile(
        tmp_path,
        SIMULATED.replace("name: simulated", "name: nocam").replace(
            'camera:\n  frame_rate: "30 Hz"\n  pixel_size: "2 um"\n  pixel_noise: 0.3\n',
            "camera: null\n",
        ),
        "nocam.yaml",
    )
    experiment = tmp_path / "e.yaml"
    text = (ROOT / "experiments" / "push_once.yaml").read_text()
    experiment.write_text(text.replace("profile: simulated", "profile: nocam.yaml"))
    validated, ran = both(nocam, capsys, experiment)
    n = line_of(experiment, "goal:")
    expected = (
        f"{experiment}:{n + 1}:3: goal: the goal (judged on the camera's pose estimate) needs "
        "the 'camera' capability; profile 'nocam' (simulated) has only: device_guard, force, "
        "stage, streaming"
    )
    assert validated == ran == [expected]
    # the same experiment on a profile given on the command line is checked against it
    assert (
        main(
            [
                "run",
                str(ROOT / "experiments" / "push_once.yaml"),
                "--profile",
                str(nocam),
                "--no-progress",
                "--out",
                str(tmp_path / "run2"),
            ]
        )
        == 2
    )
    line = capsys.readouterr().err.strip()
    assert "goal: the goal (judged on the camera's pose estimate) needs the 'camera'" in line
    assert not (tmp_path / "run2").exists()


def test_a_tip_start_the_stages_cannot_reach(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    small = profile(
        tmp_path,
        SIMULATED.replace("name: simulated", "name: small").replace(
            'travel: ["-5 mm", "5 mm"]', 'travel: ["-1 mm", "1 mm"]'
        ),
        "small.yaml",
    )
    experiment = tmp_path / "e.yaml"
    text = (ROOT / "experiments" / "push_once.yaml").read_text()
    text = text.replace("profile: simulated", "profile: small.yaml")
    experiment.write_text(
        text.replace('pusher_start: ["0 um", "-600 um"]', 'pusher_start: ["0 um", "-1.5 mm"]')
    )
    validated, ran = both(small, capsys, experiment)
    n = line_of(experiment, "pusher_start")
    assert validated == ran
    assert validated == [
        f"{experiment}:{n}:26: scene.pusher_start[1]: expected -1000 to 1000 um (the travel "
        "of stage axis y in profile 'small'), got -1500 um"
    ]


def test_friction_jumps_too_fast_to_be_jumps(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    experiment = tmp_path / "e.yaml"
    text = (ROOT / "experiments" / "push_once.yaml").read_text()
    experiment.write_text(text.replace('jump_rate: "0.12 Hz"', 'jump_rate: "1 kHz"'))
    assert main(["validate", str(experiment)]) == 2
    (line,) = capsys.readouterr().out.splitlines()
    n = line_of(experiment, "jump_rate")
    assert line == (
        f"{experiment}:{n}:16: scene.field.jump_rate: expected at most 100 Hz, got 1000 Hz"
    )


def test_a_sensor_bandwidth_the_sample_rate_cannot_carry(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = profile(tmp_path, SIMULATED.replace('sample_rate: "10 kHz"', 'sample_rate: "1 kHz"'))
    path.write_text(path.read_text().replace('latency: "0.1 ms"', 'latency: "1 ms"'))
    validated, ran = both(path, capsys)
    n = line_of(path, 'bandwidth: "2 kHz"')
    assert (
        validated
        == ran
        == [
            f"{path}:{n}:14: sensor.bandwidth: 2000 Hz is not below half the sample rate (500 Hz): "
            "the sampled chain cannot have it; expected a lower bandwidth or a higher sample_rate"
        ]
    )
